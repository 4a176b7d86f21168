"""What every jaxwalk entry point runs under: float64, and equinox's runtime checks
as NaN."""

import contextlib
import functools
import importlib.metadata
import os
import re
import warnings

import jax
import jax.tree_util as jtu

__all__ = ["callers_error_mode", "entry_point", "errors_as_nan"]

#: The equinox releases `_swap_equinox_mode` was written for (pyproject's range):
#: at least the first, below the second.
EQUINOX_RANGE = ((0, 13, 8), (0, 14))


def _swap_equinox_mode(mode=None):
    """Set the mode in which equinox traces its runtime checks to `mode` (`"raise"`,
    `"nan"`, `"breakpoint"`, `"off"`; `None` leaves it) and return the mode it
    replaced.

    equinox has no public switch for this. It reads the environment variable
    `EQX_ON_ERROR` once, at import, into the module global
    `equinox._errors.EQX_ON_ERROR`, and reads that global whenever a check with the
    default `on_error` is traced. The checks in jaxwalk's programs are not
    jaxwalk's own (lineax, optimistix and diffrax call `eqx.error_if` with the
    default), so `error_if`'s public `on_error=` cannot reach them, and the
    environment variable is read before jaxwalk could set it (and would change the
    caller's checks too). So this one function writes the private global. It was
    written for the equinox releases in `EQUINOX_RANGE` (outside them it warns,
    once); `tests/test_config.py` fails should equinox stop reading the global,
    and without it this raises `RuntimeError`.
    """
    from equinox import _errors

    _check_equinox_version()
    old = getattr(_errors, "EQX_ON_ERROR", None)
    if not isinstance(old, str):
        raise RuntimeError(
            "this equinox no longer keeps its error mode in "
            "equinox._errors.EQX_ON_ERROR; jaxwalk needs equinox>=0.13.8,<0.14"
        )
    if mode is not None:
        _errors.EQX_ON_ERROR = mode
    return old


@functools.cache
def _check_equinox_version():
    # Once a process: warn when equinox is outside the releases that
    # `_swap_equinox_mode` was written for.
    version = importlib.metadata.version("equinox")
    found = tuple(int(p) for p in re.findall(r"\d+", version)[:3])
    low, high = EQUINOX_RANGE
    if not low <= found < high:
        warnings.warn(
            "jaxwalk sets equinox's error mode as equinox >=0.13.8,<0.14 keeps it; "
            f"equinox {version} is installed",
            RuntimeWarning,
            stacklevel=2,
        )


#: equinox's error mode as jaxwalk found it (before any `errors_as_nan`).
_CALLERS_MODE = _swap_equinox_mode()


@contextlib.contextmanager
def errors_as_nan():
    """Trace with equinox's `EQX_ON_ERROR=nan` behaviour, unless you chose one.

    equinox's runtime checks (`eqx.error_if`, e.g. lineax's inside the derivative
    of an event time) are host callbacks, which cannot be stored as compiled
    programs (`jaxwalk._cache`). jaxwalk reports failures as result codes, and a
    NaN from a failed check becomes one (the gait verification rejects it), so its
    programs are traced with checks as NaN. All of them: jit caches inner traces,
    so a program traced one way would otherwise leak into one traced the other.
    equinox has no public switch for the mode of checks it did not write
    (`_swap_equinox_mode` says why); the mode is read whenever a check is traced,
    so setting it for the duration of a trace is enough. If you set `EQX_ON_ERROR`
    yourself, jaxwalk leaves it alone (and does not use the program cache).
    """
    if "EQX_ON_ERROR" in os.environ:
        yield
        return
    old = _swap_equinox_mode("nan")
    try:
        yield
    finally:
        _swap_equinox_mode(old)


def entry_point(fn):
    """Run `fn` with float64 enabled and equinox's checks as NaN (`errors_as_nan`),
    without touching the global JAX config.

    Fixed-point solves need float64 (in float32 Newton stalls above 1e-7). If the
    user has already enabled x64 (`jax.config.update("jax_enable_x64", True)` or
    `JAX_ENABLE_X64=1`), nothing changes; otherwise the call runs inside the scoped
    `jax.enable_x64(True)` context, so array leaves are float64 inside and the
    returned arrays are float64. A scope cannot reach a caller's own `jit`, `grad`
    or `vmap` (they lower, or run the backward pass, after the call returns), so
    traced arguments with x64 off are refused with a `ValueError`.
    """

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        if jax.config.read("jax_enable_x64"):
            ctx = contextlib.nullcontext()
        else:
            if any(
                isinstance(x, jax.core.Tracer) for x in jtu.tree_leaves((args, kwargs))
            ):
                raise ValueError(
                    f"jaxwalk.{fn.__name__} was called inside jax.jit, jax.grad or "
                    "jax.vmap with float64 off; jaxwalk needs float64 there too. Turn "
                    'it on first: jax.config.update("jax_enable_x64", True) (or '
                    "JAX_ENABLE_X64=1)."
                )
            ctx = jax.enable_x64(True)
        with ctx, errors_as_nan():
            return fn(*args, **kwargs)

    return wrapper


@contextlib.contextmanager
def callers_error_mode():
    """Trace equinox's checks in the caller's mode (`EQX_ON_ERROR` as equinox read
    it: `raise` unless set), inside an entry point's `errors_as_nan`: for a check
    traced into the caller's own program (`throw=True` under `jit`/`vmap`), never
    into one of jaxwalk's stored programs."""
    old = _swap_equinox_mode(_CALLERS_MODE)
    try:
        yield
    finally:
        _swap_equinox_mode(old)
