"""Small helpers shared across the core (as optimistix's `_misc.py`): tree masks,
field converters, option checks, atomic file writes."""

import os
import tempfile
from pathlib import Path

import jax
import jax.numpy as jnp
import jax.tree_util as jtu
import numpy as np

__all__ = [
    "as_field",
    "nan_where",
    "next_power_of_two",
    "on_host",
    "positive_int",
    "write_text",
]


def as_field(x):
    """Converter for numeric fields (a walker's, an `Integrator`'s): concrete numbers
    become float64 NumPy scalars.

    NumPy float64 keeps full precision whatever the JAX x64 setting, and (unlike a
    Python float) is traced by `eqx.filter_jit`, so changing a value never recompiles.
    Traced values (inside `jit`/`vmap`/`grad`) pass through unchanged.
    """
    if isinstance(x, jax.Array | jax.core.Tracer):
        return x
    return np.asarray(x, dtype=np.float64)


def next_power_of_two(n):
    """The smallest power of two `>= n` (a buffer size)."""
    return 1 << (int(n) - 1).bit_length()


def on_host(a):
    """A concrete array as NumPy (slicing it then compiles nothing; an eager slice of
    a jax array compiles a small program per shape); a traced one as it is."""
    return a if isinstance(a, jax.core.Tracer) else np.asarray(a)


def nan_where(ok, tree):
    """`tree` with NaN in its floating (real or complex) leaves where `ok` is false.

    `ok` broadcasts over each leaf's leading axes (a per-step mask over `(steps, 3)`
    leaves, a scalar over anything); integer and boolean leaves are left as they
    are. Used wherever a value without a verified result must read NaN, never a
    number next to a failure code.
    """
    ok = jnp.asarray(ok)

    def mask(a):
        a = jnp.asarray(a)
        if not jnp.issubdtype(a.dtype, jnp.inexact):
            return a
        o = jnp.reshape(ok, ok.shape + (1,) * (a.ndim - ok.ndim))
        return jnp.where(o, a, jnp.nan)

    return jtu.tree_map(mask, tree)


def positive_int(name, k, note=""):
    """`k` as a Python int if it is a positive integer (not a bool), else a
    `ValueError`: "`name` must be a positive integer`note`, got `k`"."""
    if isinstance(k, bool) or not isinstance(k, int | np.integer) or k < 1:
        raise ValueError(f"{name} must be a positive integer{note}, got {k!r}")
    return int(k)


def write_text(path, text: str, *, force: bool = False):
    """Write `text` to `path` atomically; an existing file needs `force=True`."""
    path = Path(path)
    if path.exists() and not force:
        raise FileExistsError(
            f"{str(path)!r} exists; pass force=True (CLI: --force) to overwrite it"
        )
    fd, tmp = tempfile.mkstemp(dir=path.parent or ".", prefix=f".{path.name}.")
    try:
        with os.fdopen(fd, "w") as f:
            f.write(text)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
