"""Small tree helpers shared across the core (as optimistix's `_misc.py`)."""

import jax.numpy as jnp
import jax.tree_util as jtu

__all__ = ["nan_where"]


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
