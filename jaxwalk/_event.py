"""The root finder that locates a phase's event time."""

from collections.abc import Callable
from typing import Any

import equinox as eqx
import jax
import jax.numpy as jnp
import jax.tree_util as jtu
import optimistix as optx
from jaxtyping import Array, PyTree, Scalar

__all__ = ["EventNewton"]


class _EventState(eqx.Module):
    f: PyTree[Array]
    diff: Scalar


class EventNewton(optx.AbstractRootFinder):
    """`optimistix.Newton` for the one unknown of a diffrax event, the time `t`.

    diffrax root-finds all of an event's conditions at once (all but the first one
    that triggered read exactly zero), so the residual has as many outputs as
    conditions and one input: `optimistix.Newton` then builds a matrix and solves it
    by QR at every iteration. Its least-squares step is, with one unknown,
    `δ = Σ jᵢ fᵢ / Σ jᵢ²` (`j` the conditions' rates), which with one nonzero row
    is `f / j`, as QR gives it. Computed so, the iteration is `optimistix.Newton`'s
    (the same clipping to the bracket, the same Cauchy termination) without the
    matrix or the linear solver; it traces and compiles to less.

    `rtol`, `atol`: as `optimistix.Newton`'s (the time's and, `atol` only, the
    conditions' tolerances)."""

    rtol: float
    atol: float
    norm: Callable[[PyTree], Scalar] = optx.max_norm

    def init(self, fn, y, args, options, f_struct, aux_struct, tags) -> _EventState:
        del fn, args, options, aux_struct, tags
        if jnp.ndim(y) != 0:
            raise ValueError(
                f"EventNewton finds one scalar (an event's time); got y of shape "
                f"{jnp.shape(y)}: use optimistix.Newton for a vector unknown"
            )
        return _EventState(
            f=jtu.tree_map(lambda s: jnp.full(s.shape, jnp.inf, s.dtype), f_struct),
            diff=jnp.full(jnp.shape(y), jnp.inf, jnp.result_type(y)),
        )

    def step(self, fn, y, args, options: dict[str, Any], state, tags):
        del state, tags
        fx, lin_fn, aux = jax.linearize(lambda t: fn(t, args), y, has_aux=True)
        f = jtu.tree_leaves(fx)
        j = jtu.tree_leaves(lin_fn(jnp.ones_like(y)))
        num = sum(jnp.sum(a * b) for a, b in zip(j, f, strict=True))
        den = sum(jnp.sum(a * a) for a in j)
        new_y = y - num / den
        lower, upper = options.get("lower"), options.get("upper")
        if lower is not None:
            new_y = jnp.clip(new_y, min=lower)
        if upper is not None:
            new_y = jnp.clip(new_y, max=upper)
        return new_y, _EventState(f=fx, diff=y - new_y), aux

    def terminate(self, fn, y, args, options, state, tags):
        del fn, args, options, tags
        y_small = self.norm(jnp.abs(state.diff) / (self.atol + self.rtol * jnp.abs(y)))
        f_small = self.norm(jtu.tree_map(lambda a: jnp.abs(a) / self.atol, state.f))
        return (y_small < 1) & (f_small < 1), optx.RESULTS.successful

    def postprocess(self, fn, y, aux, args, options, state, tags, result):
        del fn, args, options, state, tags, result
        return y, aux, {}
