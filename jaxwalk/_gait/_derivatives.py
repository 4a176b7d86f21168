"""The stored derivative program: `d output / d field` of gait outputs, and of the
fixed point itself, at a gait (or from a guess), from the implicit rules."""

import equinox as eqx
import jax
import jax.numpy as jnp
import jax.tree_util as jtu
from jaxtyping import Array, Float

from .._cache import cached
from .._misc import nan_where
from .._outputs import FIRST_ORDER
from .._results import RESULTS
from .._stride import flatten_fields
from ._implicit import joint_derivatives, point_at
from ._program import fail_where, gait_at, gait_from_point
from ._record import Gait

__all__ = ["Derivatives", "gait_derivatives"]


class Derivatives(eqx.Module):
    """What the derivative program hands back, per output name: `gradients` and
    `elasticities` (model-shaped pytrees), `values` (scalars); `state`, the
    fixed point's `dx*/dp` `(3, n_fields)` in `flatten_fields` order; all NaN
    without a gait; and the `gait` they are taken at."""

    gradients: dict
    values: dict
    elasticities: dict
    state: Float[Array, "3 n"]
    gait: Gait


@cached("sensitivity")
@eqx.filter_jit
def gait_derivatives(
    model, x0, outputs, opts, strategy="auto", *, at_guess=False
) -> Derivatives:
    """`d output / d field` for each of `outputs`, `dx*/dp`, and the `Gait` from
    `x0` (`SolveOptions` `opts`), in one program (`at_guess`: `x0` is a verified
    gait, as in `gait_at`).

    Forward mode over the fields through `gait_at`'s implicit rule: Newton runs once
    (a primal value), the Jacobian of the stride over `(x, fields)` once, and each
    field's tangent is a matrix product and a 3 × 3 solve. At a verified gait
    (`at_guess`) the first-order outputs take that one pass directly."""
    if at_guess and "spectral_radius" not in outputs:
        grads, values, state, gait = _at_gait(model, x0, outputs, opts)
    else:
        radius = "spectral_radius" in outputs

        def f(m):
            gait = gait_at(
                m, x0, opts, strategy, radius_tangent=radius, at_guess=at_guess
            )
            values = {o: getattr(gait, o) for o in outputs}
            return (values, gait.state), (values, gait)

        (grads, state), (values, gait) = jax.jacfwd(f, has_aux=True)(model)
        # Model-shaped, leaves `(3, *field)`: as `(3, n_fields)` rows.
        leaves = jtu.tree_leaves(eqx.filter(state, eqx.is_inexact_array))
        state = jnp.concatenate([a.reshape(3, -1) for a in leaves], axis=1)
    # Gradients that do not exist fail the gait with the reason; NaN where there
    # is no gait (never a number with a failure code), and the elasticities, here
    # rather than as eager operations after the call.
    finite = jnp.all(
        jnp.stack([jnp.all(jnp.isfinite(g)) for g in jtu.tree_leaves(grads)])
    )
    gait = fail_where(gait, ~finite, RESULTS.nonfinite_derivative)
    grads, values, state = nan_where(gait.ok, (grads, values, state))
    elasticities = {
        o: jtu.tree_map(lambda g, p, v=values[o]: g * p / v, grads[o], model)
        for o in outputs
    }
    return Derivatives(
        gradients=grads,
        values=values,
        elasticities=elasticities,
        state=state,
        gait=gait,
    )


def _at_gait(model, x, outputs, opts):
    """`(gradients, values, dx*/dp, gait)` of the first-order `outputs` at the
    verified gait state `x`: the implicit rule's one forward pass, taken directly
    (what `jax.jacfwd` of `gait_at` computes, without its per-field machinery)."""
    joint = joint_derivatives(model, x, opts)
    gait = gait_from_point(model, point_at(model, x, joint), opts, radius_tangent=False)
    flat, rebuild = flatten_fields(model)
    dx, dv = joint.fixed_point(jnp.eye(flat.shape[0], dtype=flat.dtype))
    rows = {o: FIRST_ORDER.index(o) for o in outputs}
    grads = {o: rebuild(dv[i]) for o, i in rows.items()}
    values = {o: getattr(gait, o) for o in outputs}
    return grads, values, dx, gait
