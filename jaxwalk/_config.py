"""What every jaxwalk entry point runs under: float64, and equinox's runtime checks
as NaN."""

import contextlib
import functools
import os

import jax

__all__ = ["entry_point", "errors_as_nan"]


@contextlib.contextmanager
def errors_as_nan():
    """Trace with equinox's `EQX_ON_ERROR=nan` behaviour, unless you chose one.

    equinox's runtime checks (`eqx.error_if`, e.g. lineax's inside the derivative
    of an event time) are host callbacks, which cannot be stored as compiled
    programs (`jaxwalk._cache`). jaxwalk reports failures as result codes, and a
    NaN from a failed check becomes one (the gait verification rejects it), so its
    programs are traced with checks as NaN. All of them: jit caches inner traces,
    so a program traced one way would otherwise leak into one traced the other.
    equinox reads `EQX_ON_ERROR` once, at import, into `equinox._errors`, with no
    public switch; it is read again whenever a check is traced, so setting it for
    the duration of a trace is enough. If you set `EQX_ON_ERROR` yourself, jaxwalk
    leaves it alone (and does not use the program cache).
    """
    if "EQX_ON_ERROR" in os.environ:
        yield
        return
    from equinox import _errors

    old = getattr(_errors, "EQX_ON_ERROR", "raise")
    _errors.EQX_ON_ERROR = "nan"
    try:
        yield
    finally:
        _errors.EQX_ON_ERROR = old


def entry_point(fn):
    """Run `fn` with float64 enabled and equinox's checks as NaN (`errors_as_nan`),
    without touching the global JAX config.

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
        with ctx, errors_as_nan():
            return fn(*args, **kwargs)

    return wrapper
