"""Exact gradients of gait outputs at a sweep's verified points."""

import jax.numpy as jnp
import jax.tree_util as jtu
import numpy as np

from .._batch import take
from .._gait import radius_gradient_at
from .._outputs import FIRST_ORDER
from ._kernels import gradients_many

__all__ = ["grid_gradients"]


def grid_gradients(stacked, gait, ok, outputs, opts, batch_size, n_dev):
    """d output / d field at every verified point (NaN elsewhere).

    First-order outputs: one batched (`vmap`) program over the verified points.
    The spectral radius (a second derivative of the stride map): point by point,
    from the multipliers' program, as `sensitivity(model, "spectral_radius",
    guess=gait)` (`radius_gradient_at`); XLA 0.10.2 crashed (SIGSEGV/SIGABRT)
    compiling a batched second-order program.
    """
    template = jtu.tree_map(lambda a: np.full(np.shape(a), np.nan), stacked)
    grads = dict.fromkeys(outputs, template)
    idx = np.flatnonzero(ok)
    if len(idx) == 0:
        return grads
    states = np.asarray(gait.state)[idx]
    first = [o for o in outputs if o in FIRST_ORDER]
    if first:
        g = gradients_many(
            take(stacked, idx),
            states,
            FIRST_ORDER,
            opts,
            batch_size=batch_size,
            n_devices=n_dev,
        )
        for o in first:
            grads[o] = _scatter(template, idx, g.gradients[o])
    if "spectral_radius" in outputs:
        parts = [
            radius_gradient_at(take(stacked, int(i)), jnp.asarray(x), opts)[0]
            for i, x in zip(idx, states, strict=True)
        ]
        part = jtu.tree_map(lambda *xs: np.stack([np.asarray(x) for x in xs]), *parts)
        grads["spectral_radius"] = _scatter(template, idx, part)
    return grads


def _scatter(template, idx, part):
    """`template` (NaN, `(n, ...)` leaves) with rows `idx` set from `part`."""

    def put(full, rows):
        full = np.array(full, copy=True)
        full[idx] = rows
        return full

    return jtu.tree_map(put, template, part)
