"""Equations of motion and impact maps, derived by autodiff from a model's kinematics.

The derived functions are `eqx.filter_jit`-wrapped so that each is traced once per
model type and phase and reused (a stride traces the vector field a dozen times).

Nothing here is typed in per model: the kinetic energy comes from the body
velocities (a JVP of `model.pose`), the mass matrix is its Hessian in the velocities,
the Coriolis/centrifugal and gravity terms follow from the Euler-Lagrange equations,
and a plastic impact conserves the generalised momenta of the post-impact model. The
integrator evaluates the same equations in manipulator form (body Jacobians by
forward mode), which the tests check against the energy route to round-off. A
model may hand over a closed form instead (`AbstractWalker.equations_of_motion`),
which the tests check against the derived one.
"""

import numbers
from typing import TYPE_CHECKING

import equinox as eqx
import jax
import jax.numpy as jnp
from jaxtyping import Array, ArrayLike, Float

if TYPE_CHECKING:
    # For the annotations only: the mechanics take any model that has the
    # walker's methods and import no part of jaxwalk at run time.
    from ._models import AbstractWalker

__all__ = [
    "accelerations",
    "derived_equations",
    "energy",
    "energy_weights",
    "impact",
    "kinetic_energy",
    "mass_matrix",
    "potential_energy",
    "solve_symmetric",
]


def _check(model, phase, *states):
    """`ValueError` unless `phase` is one of the model's and each state has its
    coordinates (static facts: checked once, when traced)."""
    n_phases = model.n_phases
    if (
        isinstance(phase, bool)
        or not isinstance(phase, numbers.Integral)
        or not 0 <= phase < n_phases
    ):
        raise ValueError(
            f"phase must be a Python int in [0, {n_phases}) for {type(model).__name__} "
            f"({', '.join(model.phase_names)}), got {phase!r}"
        )
    n = model.n_dof_per_phase[phase]
    for x in states:
        if jnp.shape(x) != (n,):
            raise ValueError(
                f"phase {phase} ({model.phase_names[phase]}) of "
                f"{type(model).__name__} has {n} coordinates: q and q̇ must have "
                f"shape ({n},), got {jnp.shape(x)}"
            )


def _gravity(model):
    # Slope frame: x down the slope, y normal to it.
    return model.gravity * jnp.stack([jnp.sin(model.slope), -jnp.cos(model.slope)])


def kinetic_energy(model, phase, q, qd, weights=None):
    """Kinetic energy `½ Σ m |v|² + ½ Σ I ω²` of the bodies, J (model units)."""
    m, inertia = model.masses()
    if weights is not None:
        m, inertia = m * weights, inertia * weights
    _, (v, w) = jax.jvp(lambda q_: model.pose(phase, q_), (q,), (qd,))
    return 0.5 * jnp.sum(m * jnp.sum(v**2, axis=-1)) + 0.5 * jnp.sum(inertia * w**2)


def potential_energy(model, phase, q, weights=None):
    """Gravitational potential energy `-Σ m g·r` in the slope frame, J."""
    m, _ = model.masses()
    if weights is not None:
        m = m * weights
    pos, _ = model.pose(phase, q)
    return -jnp.sum(m * (pos @ _gravity(model)))


def energy_weights(model, phase):
    w = model.row_weights(phase)
    return None if w is None else w[0]


@eqx.filter_jit
def energy(
    model: "AbstractWalker",
    phase: int,
    q: Float[ArrayLike, " n"],
    qd: Float[ArrayLike, " n"],
) -> Float[Array, ""]:
    """Total mechanical energy `T + V`, J. Conserved in every continuous phase."""
    _check(model, phase, q, qd)
    w = energy_weights(model, phase)
    return kinetic_energy(model, phase, q, qd, w) + potential_energy(model, phase, q, w)


def _lagrange_rows(model, phase, q, qd, weights):
    # Euler-Lagrange from the energies: M = ∂²T/∂q̇², f = ∂L/∂q - (∂/∂q ∂T/∂q̇) q̇.
    t = lambda q_, qd_: kinetic_energy(model, phase, q_, qd_, weights)  # noqa: E731
    mass = jax.hessian(t, argnums=1)(q, qd)
    momentum = lambda q_: jax.grad(t, argnums=1)(q_, qd)  # noqa: E731
    _, mdot_qd = jax.jvp(momentum, (q,), (qd,))
    lagrangian = lambda q_: t(q_, qd) - potential_energy(model, phase, q_, weights)  # noqa: E731
    force = jax.grad(lagrangian)(q) - mdot_qd
    return mass, force


def _manipulator_rows(model, phase, q, qd, weights):
    # The same Euler-Lagrange equations in manipulator form, forward mode only:
    # with body Jacobians J = ∂(r, θ)/∂q (one jacfwd of the pose) and the
    # velocity-product accelerations J̇q̇ = d²/ds² pose(q + s q̇) (a jvp of a jvp),
    # T = ½ q̇ᵀ (Jᵀ Mb J) q̇ gives M = Jᵀ Mb J and f = Jᵀ (m g) - Jᵀ Mb J̇q̇ (the
    # symmetric second derivatives of r cancel between d/dt ∂T/∂q̇ and ∂T/∂q). About
    # a third of the arithmetic of the Hessian route and no reverse mode inside the
    # integrator; `_lagrange_rows` is kept as the reference the tests compare with.
    m, inertia = model.masses()
    if weights is not None:
        m, inertia = m * weights, inertia * weights

    def pose(q_):
        return model.pose(phase, q_)

    jv, jw = jax.jacfwd(pose)(q)  # (nb, 2, n), (nb, n)

    def velocity(q_):
        return jax.jvp(pose, (q_,), (qd,))[1]

    _, (av, aw) = jax.jvp(velocity, (q,), (qd,))  # (nb, 2), (nb,)
    mass = jnp.einsum("b,bki,bkj->ij", m, jv, jv) + jnp.einsum(
        "b,bi,bj->ij", inertia, jw, jw
    )
    force = (
        jnp.einsum("b,bki,k->i", m, jv, _gravity(model))
        - jnp.einsum("b,bki,bk->i", m, jv, av)
        - jnp.einsum("b,bi,b->i", inertia, jw, aw)
    )
    return mass, force


def mass_matrix(
    model: "AbstractWalker", phase: int, q: Float[ArrayLike, " n"]
) -> Float[Array, "n n"]:
    """Mass matrix `M(q) = ∂²T/∂q̇²`, shape `(n, n)`."""
    _check(model, phase, q)
    mass, _ = _equations(model, phase, q, jnp.zeros_like(q))
    return mass


def derived_equations(model, phase, q, qd):
    """`(M, f)` with `M q̈ = f`, derived by autodiff from the model's kinematics."""
    return _rows(_manipulator_rows, model, phase, q, qd)


@eqx.filter_jit
def _equations(model, phase, q, qd):
    """`(M, f)` with `M q̈ = f`: the model's closed form if it has one, else derived."""
    closed = model.equations_of_motion(phase, q, qd)
    if closed is not None:
        return closed
    return derived_equations(model, phase, q, qd)


def solve_mass(model, phase, mass, force):
    """`M⁻¹ f` for phase `phase`'s mass matrix."""
    # Rows from separate Lagrangians (singular-perturbation limits) make `M`
    # unsymmetric: those go through LU.
    if model.row_weights(phase) is None:
        return solve_symmetric(mass, force)
    return jnp.linalg.solve(mass, force)


def solve_symmetric(mass, force):
    """`M⁻¹ f` for a symmetric positive-definite `M`; explicit cofactors for n ≤ 3.

    A 2 × 2 or 3 × 3 LU through LAPACK costs more than the whole closed-form
    right-hand side (and batches poorly under `vmap`); the mass matrices here are
    well conditioned (positive definite, entries of one scale), so Cramer's rule
    loses nothing measurable (the tests compare it with `jnp.linalg.solve`).
    """
    n = mass.shape[-1]
    if n == 1:
        return force / mass[0, 0]
    if n == 2:
        a, b, d = mass[0, 0], mass[0, 1], mass[1, 1]
        det = a * d - b * b
        return (
            jnp.stack([d * force[0] - b * force[1], a * force[1] - b * force[0]]) / det
        )
    if n == 3:
        a, b, c, d, e, f = (
            mass[0, 0],
            mass[0, 1],
            mass[0, 2],
            mass[1, 1],
            mass[1, 2],
            mass[2, 2],
        )
        k11, k12, k13 = d * f - e * e, c * e - b * f, b * e - c * d
        k22, k23, k33 = a * f - c * c, b * c - a * e, a * d - b * b
        det = a * k11 + b * k12 + c * k13
        y1, y2, y3 = force[0], force[1], force[2]
        return (
            jnp.stack(
                [
                    k11 * y1 + k12 * y2 + k13 * y3,
                    k12 * y1 + k22 * y2 + k23 * y3,
                    k13 * y1 + k23 * y2 + k33 * y3,
                ]
            )
            / det
        )
    return jnp.linalg.solve(mass, force)


def _rows(rows, model, phase, q, qd):
    w = model.row_weights(phase)
    if w is None:
        return rows(model, phase, q, qd, None)
    # Singular-perturbation limit: row i from the Lagrangian of its own bodies.
    masses, forces = jax.vmap(lambda wi: rows(model, phase, q, qd, wi))(jnp.asarray(w))
    idx = jnp.arange(q.shape[0])
    return masses[idx, idx], forces[idx, idx]


def accelerations(
    model: "AbstractWalker",
    phase: int,
    q: Float[ArrayLike, " n"],
    qd: Float[ArrayLike, " n"],
) -> Float[Array, " n"]:
    """Generalised accelerations `q̈ = M⁻¹ f`, rad/s²."""
    _check(model, phase, q, qd)
    mass, force = _equations(model, phase, q, qd)
    return solve_mass(model, phase, mass, force)


@eqx.filter_jit
def impact(
    model: "AbstractWalker",
    pre_phase: int,
    q: Float[ArrayLike, " n"],
    qd: Float[ArrayLike, " n"],
) -> tuple[Float[Array, " m"], Float[Array, " m"]]:
    """Plastic impact ending `pre_phase`: returns post-impact `(q⁺, q̇⁺)`.

    The impulses act only where the post-impact model has constraints (the new
    contact point, a locking knee), so they do no work on any motion that the
    post-impact model allows: its generalised momenta are conserved,
    `M⁺ q̇⁺ = J⁺ᵀ Mb v⁻`, where `v⁻` are the pre-impact body velocities and `J⁺` the
    post-impact body Jacobians. This is the angular-momentum balance of every
    sub-chain about its post-impact pivot (the new contact point for the whole
    walker, the hip for the swing leg), derived rather than written out.
    """
    _check(model, pre_phase, q, qd)
    plan = model.impact_plan(pre_phase)
    if plan is None:
        ends = [p for p in range(model.n_phases) if model.impact_plan(p) is not None]
        raise ValueError(
            f"phase {pre_phase} of {type(model).__name__} ends without an impact; "
            f"impacts end phases {ends}"
        )
    post_phase, swap, to_post = plan
    nu = to_post(q)
    _, (v, w) = jax.jvp(lambda q_: model.pose(pre_phase, q_), (q,), (qd,))
    if swap:
        perm = jnp.asarray(model.swap_permutation())
        v, w = v[perm], w[perm]
    m, inertia = model.masses()

    def mixed(nud, weights):
        # Bilinear kinetic form between the pre-impact velocities and a post-impact
        # velocity `nud`; its gradient is the post-impact generalised momentum.
        _, (vp, wp) = jax.jvp(lambda n_: model.pose(post_phase, n_), (nu,), (nud,))
        mm, ii = (m, inertia) if weights is None else (m * weights, inertia * weights)
        return jnp.sum(mm * jnp.sum(v * vp, axis=-1)) + jnp.sum(ii * w * wp)

    zeros = jnp.zeros_like(nu)
    rows = model.row_weights(post_phase)
    if rows is None:
        momentum = jax.grad(mixed)(zeros, None)
    else:
        rows = jnp.asarray(rows)
        grads = jax.vmap(lambda wi: jax.grad(mixed)(zeros, wi))(rows)
        momentum = grads[jnp.arange(nu.shape[0]), jnp.arange(nu.shape[0])]
    mass = mass_matrix(model, post_phase, nu)
    nud = solve_mass(model, post_phase, mass, momentum)
    return nu, nud
