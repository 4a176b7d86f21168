"""Float64 handling for entry points that solve for fixed points."""

import contextlib
import functools

import jax

__all__ = ["float64"]


def float64(fn):
    """Run `fn` with float64 enabled, without touching the global JAX config.

    Fixed-point solves need float64 (in float32 Newton stalls above 1e-7). If the
    user has already enabled x64 (`jax.config.update("jax_enable_x64", True)` or
    `JAX_ENABLE_X64=1`), nothing changes; otherwise the call runs inside the scoped
    `jax.enable_x64(True)` context, so array leaves are float64 inside and the
    returned arrays are float64.
    """

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        if jax.config.read("jax_enable_x64"):
            ctx = contextlib.nullcontext()
        else:
            ctx = jax.enable_x64(True)
        with ctx:
            return fn(*args, **kwargs)

    return wrapper
