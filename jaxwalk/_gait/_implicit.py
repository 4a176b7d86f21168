"""The implicit rules: derivatives of the fixed point, of its outputs and of its
multipliers with respect to the walker's fields, from the stride map at the gait."""

import equinox as eqx
import jax
import jax.numpy as jnp
import jax.tree_util as jtu
import numpy as np
import optimistix as optx
from jaxtyping import Array, Float

from .._cache import cached
from .._integrator import twice_differentiable
from .._strategies import Found
from .._stride import (
    flat_tangent,
    flatten_fields,
    output_values,
    stride_jacobian,
    stride_steps,
)
from ._attempts import Attempt, FixedPoint, find_fixed_point

__all__ = [
    "GaitPoint",
    "JointDerivatives",
    "gait_point",
    "joint_derivatives",
    "multiplier_derivatives",
    "point_at",
    "radius_gradient",
    "spectral_radius",
]


class GaitPoint(eqx.Module):
    """The fixed point `x*` `(3,)` of `P^k`, the `FIRST_ORDER` outputs there
    `values` `(5,)`, and the solve that found it (`FixedPoint`, no derivative)."""

    x: Float[Array, " 3"]
    values: Float[Array, " 5"]
    solve: FixedPoint


def _fixed_point(model, x0, plan, opts, at_guess) -> FixedPoint:
    """`find_fixed_point`, or with `at_guess` the stride evaluated at `x0` taken as
    the fixed point (no Newton: `x0` is a gait already verified, e.g. a sweep's;
    the verification of `gait_at` still judges it)."""
    if not at_guess:
        return find_fixed_point(model, x0, opts, plan)
    jac, (xk, records) = stride_jacobian(model, x0, opts.period, opts.integrator)
    return _at_guess(x0, jac, xk, records)


def _at_guess(x0, jac, xk, records) -> FixedPoint:
    attempt = Attempt(
        x=x0,
        jacobian=jac,
        image=xk,
        records=records,
        result=optx.RESULTS.successful,
        strides=jnp.asarray(1),
    )
    return FixedPoint(
        attempt=attempt, found=jnp.asarray(Found.GUESS), strides=jnp.asarray(1)
    )


@eqx.filter_custom_jvp
def gait_point(model, x0, plan, *, opts, at_guess=False) -> GaitPoint:
    """The fixed point of `P^k` from `x0` (`plan`: the attempts, `as_plan`) and
    the first-order outputs there, as a `GaitPoint`.

    Differentiable in `model` (forward and reverse mode) by the implicit function
    theorem, from one forward pass at the converged point: the rule takes the
    Jacobian of `(P^k, outputs)` over `(x, every model field)` (3 + n tangents) and
    solves `(I - P_x) ẋ = P_p ṗ`, `v̇ = v_x ẋ + v_p ṗ`. The Jacobians are primal
    values, so the tangent map is a matrix product and a 3 × 3 solve: linear, hence
    transposable, so `jax.grad` works too. `x0` and `plan` carry no derivative.
    """
    solve = _fixed_point(model, x0, plan, opts, at_guess)
    values = output_values(model, solve.attempt.records)
    return GaitPoint(x=solve.attempt.x, values=values, solve=solve)


class JointDerivatives(eqx.Module):
    """The stride at `x` and its derivatives over `(x, every field)`: `px`
    `∂P^k/∂x` `(3, 3)`, `pp` `∂P^k/∂p` `(3, n_fields)`, `vx`, `vp` the same of the
    `FIRST_ORDER` outputs `(5, ...)`, the image `xk` and the stride's `records`."""

    px: Float[Array, "3 3"]
    pp: Float[Array, "3 n"]
    vx: Float[Array, "5 3"]
    vp: Float[Array, "5 n"]
    xk: Float[Array, " 3"]
    records: eqx.Module

    def fixed_point(self, dp):
        """`(ẋ*, v̇)` along the field tangent `dp` (`(n_fields, ...)`): the implicit
        function theorem, `(I - P_x) ẋ = P_p ṗ`, `v̇ = v_x ẋ + v_p ṗ`."""
        n = self.px.shape[0]
        dx = jnp.linalg.solve(jnp.eye(n) - self.px, self.pp @ dp)
        return dx, self.vx @ dx + self.vp @ dp


def joint_derivatives(model, x, opts) -> JointDerivatives:
    """One forward pass of the stride and its outputs over `(x, every field)` at
    `x` (3 + n_fields tangents, `flatten_fields` order)."""
    period, integrator = opts.period, opts.integrator
    flat, rebuild = flatten_fields(model)
    n = x.shape[0]

    def joint(z):
        m = rebuild(z[n:])
        xk, records = stride_steps(m, z[:n], period, integrator)
        return (xk, output_values(m, records)), (xk, records)

    (jp, jv), (xk, records) = jax.jacfwd(joint, has_aux=True)(
        jnp.concatenate([x, flat])
    )
    return JointDerivatives(
        px=jp[:, :n], pp=jp[:, n:], vx=jv[:, :n], vp=jv[:, n:], xk=xk, records=records
    )


def point_at(model, x, joint) -> GaitPoint:
    """The `GaitPoint` of a verified gait state `x` from its `JointDerivatives`
    (no Newton: `x` taken as the fixed point, as `at_guess`)."""
    solve = _at_guess(x, joint.px, joint.xk, joint.records)
    return GaitPoint(x=x, values=output_values(model, joint.records), solve=solve)


@gait_point.def_jvp
def _gait_point_jvp(primals, tangents, *, opts, at_guess=False):
    model, x0, plan = primals
    t_model = tangents[0]
    if at_guess:
        # The joint Jacobian below holds everything the evaluation at `x0` gives.
        x = x0
    else:
        found = find_fixed_point(model, x0, opts, plan)
        x = found.attempt.x
    joint = joint_derivatives(model, x, opts)
    if at_guess:
        primal = point_at(model, x, joint)
    else:
        # The stride at `x` as the joint pass evaluated it.
        solve = eqx.tree_at(
            lambda f: (f.attempt.jacobian, f.attempt.image, f.attempt.records),
            found,
            (joint.px, joint.xk, joint.records),
        )
        values = output_values(model, joint.records)
        primal = GaitPoint(x=x, values=values, solve=solve)
    dx, dv = joint.fixed_point(flat_tangent(model, t_model))
    tangent = GaitPoint(
        x=dx, values=dv, solve=jtu.tree_map(lambda _: None, primal.solve)
    )
    return primal, tangent


def radius_of(jac):
    """`max |eig(jac)|`: the spectral radius of a stride Jacobian."""
    return jnp.max(jnp.abs(jnp.linalg.eigvals(jac)))


@eqx.filter_custom_jvp
def spectral_radius(model, x, jac, *, period, integrator):
    """`max |eig(∂P^k/∂x)|` at `x`, with `jac` the Jacobian already computed there.

    Differentiable in `(model, x)`: the rule takes the gradient of the radius of the
    autodiff Jacobian (a second derivative of the stride map) over `(x, fields)` in
    one forward pass; `jac`'s own tangent is not used."""
    return radius_of(jac)


@spectral_radius.def_jvp
def _spectral_radius_jvp(primals, tangents, *, period, integrator):
    model, x, jac = primals
    t_model, t_x, _ = tangents
    integrator = twice_differentiable(integrator)
    flat, rebuild = flatten_fields(model)
    n = x.shape[0]

    def radius(z):
        m = rebuild(z[n:])
        j = jax.jacfwd(lambda y: stride_steps(m, y, period, integrator)[0])(z[:n])
        return radius_of(j)

    grad = jax.jacfwd(radius)(jnp.concatenate([x, flat]))
    dx = jnp.zeros_like(x) if t_x is None else t_x
    dp = jnp.zeros_like(flat) if t_model is None else flat_tangent(model, t_model)
    return radius_of(jac), grad[:n] @ dx + grad[n:] @ dp


@cached("multipliers")
@eqx.filter_jit
def multiplier_derivatives(model, x, period, integrator):
    """`(DP, dDP)` at a gait state `x`: the Jacobian `∂P^k/∂x` `(3, 3)` of the stride
    map, and its total derivative along the fixed point with respect to each float
    field, `(3, 3, n_fields)` in `flatten_fields` order,

        dDP/dp = ∂DP/∂x · dx*/dp + ∂DP/∂p,   dx*/dp = (I - ∂P/∂x)⁻¹ ∂P/∂p,

    from one forward pass over `(x, fields)` of the Jacobian (second derivatives of
    the stride map, exact). Any smooth function of the multipliers (an eigenvalue,
    the characteristic polynomial's coefficients) differentiates from these."""
    integrator = twice_differentiable(integrator)
    flat, rebuild = flatten_fields(model)
    n = x.shape[0]

    def stride(y, fields):
        xk = stride_steps(rebuild(fields), y, period, integrator)[0]
        return xk, xk

    def both(z):
        # `(∂P/∂x, P)` from one trace of the solve (its primal is the forward
        # pass's own), not a second copy beside it.
        y, fields = z[:n], z[n:]
        return jax.jacfwd(lambda y_: stride(y_, fields), has_aux=True)(y)

    (djac, dstride), (jac, _) = jax.jacfwd(
        lambda z: ((out := both(z)), out), has_aux=True
    )(jnp.concatenate([x, flat]))
    dx = jnp.linalg.solve(jnp.eye(n) - jac, dstride[:, n:])
    return jac, djac[:, :, n:] + jnp.einsum("ijk,kl->ijl", djac[:, :, :n], dx)


def radius_gradient(jac, djac):
    """`d ρ / dp` `(k,)` (NumPy) of `ρ = max |λ(DP)|` from `DP` `(3, 3)` and its
    derivatives `(3, 3, k)` (`multiplier_derivatives`): first-order eigenvalue
    perturbation, `dλ = (V⁻¹ dDP V)_ii`, what autodiff through the eigenvalues
    computes. Where a complex pair is largest, both have this gradient."""
    lam, v = np.linalg.eig(np.asarray(jac))
    i = int(np.argmax(np.abs(lam)))
    dlam = np.einsum("j,jkp,k->p", np.linalg.inv(v)[i], np.asarray(djac), v[:, i])
    return np.real(np.conj(lam[i]) * dlam) / np.abs(lam[i])
