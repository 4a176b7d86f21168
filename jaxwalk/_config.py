"""What every jaxwalk entry point runs under: float64, and equinox's runtime checks
as NaN."""

import contextlib
import functools
import os

import jax
import jax.tree_util as jtu

__all__ = ["callers_error_mode", "entry_point", "errors_as_nan"]


def _equinox_mode():
    from equinox import _errors

    return getattr(_errors, "EQX_ON_ERROR", "raise")


#: equinox's error mode as jaxwalk found it (before any `errors_as_nan`).
_CALLERS_MODE = _equinox_mode()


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

    old = _equinox_mode()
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
    from equinox import _errors

    old = _errors.EQX_ON_ERROR
    _errors.EQX_ON_ERROR = _CALLERS_MODE
    try:
        yield
    finally:
        _errors.EQX_ON_ERROR = old
