"""The batched gait programs and how points are fed to them (padded chunks, devices)."""

import equinox as eqx
import jax
import jax.numpy as jnp
import jax.tree_util as jtu
import numpy as np

from .._batch import run_chunked, take
from .._cache import cached
from .._gait import gait_derivatives, solve_gait
from .._strategies import as_plan

__all__ = ["solve_many", "gradients_many", "device_count", "round_up", "SERIAL_MAX"]


# Stored like the other entry points (`_cache`): a new process's first sweep loads
# them. (The batched spectral-radius gradient is not among them: jaxlib fails to
# serialise it, so it runs point by point, `_gradients`.)
@cached("gait-batch")
@eqx.filter_jit
def _solve_batch(models, x0s, opts, plan):
    return jax.vmap(lambda m, x: solve_gait(m, x, opts, plan))(models, x0s)


@cached("derivative-batch")
@eqx.filter_jit
def _derivative_batch(models, x0s, outputs, opts):
    # Gradients at verified gait states: no Newton (`at_guess`), one forward pass
    # over `(x, fields)` a point.
    plan = as_plan("newton")
    return jax.vmap(
        lambda m, x: gait_derivatives(m, x, outputs, opts, plan, at_guess=True)
    )(models, x0s)


def device_count(devices):
    if devices is None:
        return len(jax.devices())
    if not isinstance(devices, int) or devices < 1:
        raise ValueError(f"devices must be a positive integer or None, got {devices!r}")
    if devices > len(jax.devices()):
        raise ValueError(
            f"devices={devices} but JAX sees {len(jax.devices())} device(s); on a CPU "
            "set XLA_FLAGS=--xla_force_host_platform_device_count=N before importing jax."
        )
    return devices


def round_up(n, k):
    return ((n + k - 1) // k) * k


#: Up to this many points are solved one by one with the unbatched (shared) solver;
#: more go through the fixed-size batched one. Every batch has the same shape, so a
#: sweep compiles once whatever its front sizes.
SERIAL_MAX = 2


def solve_many(
    models, x0s, opts, *, batch_size, n_devices=1, progress=None, strategy="auto"
):
    """Gaits for stacked `models` from guesses `x0s` `(n, 3)` (`SolveOptions` `opts`):
    a NumPy `Gait` `(n, ...)`.

    One point runs the unbatched solver (shared with `find_gait`); more run in
    padded chunks of `batch_size` under one compiled `vmap`.
    """
    n = len(x0s)
    if n <= SERIAL_MAX:
        outs = []
        for i in range(n):
            out = solve_gait(take(models, i), jnp.asarray(x0s[i]), opts, strategy)
            outs.append(jtu.tree_map(lambda a: np.asarray(a)[None], out))
            if progress is not None:
                progress.update(1)
        return jtu.tree_map(lambda *xs: np.concatenate(xs), *outs)
    return run_chunked(
        lambda m, x: _solve_batch(m, x, opts, as_plan(strategy)),
        (models, x0s),
        n,
        batch_size=round_up(batch_size, n_devices),
        n_devices=n_devices,
        progress=progress,
    )


def gradients_many(models, x0s, outputs, opts, *, batch_size, n_devices=1):
    """The `Derivatives` of `gait_derivatives` at stacked models (first-order
    outputs), NumPy, in padded batches."""
    return run_chunked(
        lambda m, x: _derivative_batch(m, x, outputs, opts),
        (models, x0s),
        len(x0s),
        batch_size=round_up(batch_size, n_devices),
        n_devices=n_devices,
    )
