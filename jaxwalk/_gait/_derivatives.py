"""The stored derivative program: `d output / d field` of gait outputs, and of the
fixed point itself, at a gait (or from a guess), from the implicit rules; and
`derivatives_at`, the stored programs' route at a gait."""

import equinox as eqx
import jax
import jax.numpy as jnp
import jax.tree_util as jtu
import numpy as np
from jaxtyping import Array, Float

from .._cache import cached
from .._misc import nan_where
from .._outputs import FIRST_ORDER
from .._results import RESULTS
from .._strategies import as_plan
from .._stride import flatten_fields
from ._implicit import (
    joint_derivatives,
    multiplier_derivatives,
    point_at,
    radius_gradient,
)
from ._program import fail_where, gait_at, gait_from_point
from ._record import Gait

__all__ = ["Derivatives", "derivatives_at", "gait_derivatives", "radius_gradient_at"]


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


def derivatives_at(model, x, outputs, opts) -> Derivatives:
    """`gait_derivatives`' `Derivatives` of `outputs` at the verified gait state
    `x` (`at_guess`), by the stored programs.

    Called with concrete arguments, the spectral radius's gradient (a second
    derivative of the stride map) comes from the multipliers' program
    (`multiplier_derivatives`: `∂P/∂x` and its total derivative along the fixed
    point) by eigenvalue perturbation (`radius_gradient`), beside the first-order
    program's gait and `dx*/dp`: the programs `sensitivity` and `fastest_stable`
    store anyway, so no third program compiles. Under `jit`/`vmap` (traced
    arguments), `gait_derivatives`' own traced program, which differentiates the
    eigenvalues by autodiff."""
    plan = as_plan("auto")
    traced = any(
        isinstance(a, jax.core.Tracer) for a in jtu.tree_leaves((model, x, opts))
    )
    if traced or "spectral_radius" not in outputs:
        return gait_derivatives(model, x, outputs, opts, plan, at_guess=True)
    first = gait_derivatives(model, x, FIRST_ORDER, opts, plan, at_guess=True)
    gait = first.gait
    if bool(gait.ok):
        radius, finite = radius_gradient_at(model, x, opts)
        if not finite:
            # (A NaN from a failed check inside the second-order pass, as in
            # `gait_derivatives`: the gait fails with the reason.)
            gait = fail_where(gait, True, RESULTS.nonfinite_derivative)
    ok = bool(gait.ok)
    if not ok:
        radius = _like_fields(model, np.nan)
    value = gait.spectral_radius
    grads = {
        o: first.gradients[o] if o != "spectral_radius" else radius for o in outputs
    }
    values = {o: first.values[o] if o != "spectral_radius" else value for o in outputs}
    elasticities = {
        o: first.elasticities[o]
        if o != "spectral_radius"
        else _elasticity(radius, model, value)
        for o in outputs
    }
    if not ok:
        grads, values, elasticities = nan_where(False, (grads, values, elasticities))
    return Derivatives(
        gradients=grads,
        values=values,
        elasticities=elasticities,
        state=first.state if ok else nan_where(False, first.state),
        gait=gait,
    )


def radius_gradient_at(model, x, opts):
    """`(dρ/d field, finite)` at the verified gait state `x`: the spectral radius's
    gradient as a model-shaped pytree (NaN unless `finite`), from the multipliers'
    program (`multiplier_derivatives`) by eigenvalue perturbation
    (`radius_gradient`)."""
    jac, djac = multiplier_derivatives(model, x, opts.period, opts.integrator)
    jac, djac = np.asarray(jac), np.asarray(djac)
    finite = bool(np.all(np.isfinite(jac)) and np.all(np.isfinite(djac)))
    grad = radius_gradient(jac, djac) if finite else np.nan
    finite = finite and bool(np.all(np.isfinite(grad)))
    return _like_fields(model, grad if finite else np.nan), finite


def _like_fields(model, flat):
    """The `flatten_fields` vector `flat` (NumPy; a scalar fills every field) as a
    model-shaped pytree of arrays (`rebuild` without tracing JAX's unravel: no
    program to compile)."""
    params, static = eqx.partition(model, eqx.is_inexact_array)
    leaves, tree = jtu.tree_flatten(params)
    sizes = [int(np.size(a)) for a in leaves]
    flat = np.broadcast_to(np.asarray(flat, dtype=np.float64), (sum(sizes),))
    ends = np.cumsum(sizes)
    parts = [
        flat[e - k : e].reshape(np.shape(a))
        for a, k, e in zip(leaves, sizes, ends, strict=True)
    ]
    return eqx.combine(jtu.tree_unflatten(tree, jax.device_put(parts)), static)


def _elasticity(grad, model, value):
    """`d log output / d log field` (NumPy arithmetic, arrays back)."""
    v = float(value)
    return jax.device_put(
        jtu.tree_map(lambda g, p: np.asarray(g) * np.asarray(p) / v, grad, model)
    )
