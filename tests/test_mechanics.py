"""Derived mechanics against the paper's printed equations, a second derivation
(Newton-Euler from the same kinematics), conservation laws and impact balances."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxwalk as jw
from jaxwalk._mechanics import (
    _equations,
    _lagrange_rows,
    _rows,
    derived_equations,
    kinetic_energy,
    solve_symmetric,
)

sin, cos = np.sin, np.cos


def _paper_terms(model, t, d):
    """The paper's M and f (Sec. 2.1), with its two misprints corrected (see docs):

    - f1, θ̇2² term: printed `(l_l l_l - l_t r) m_s`; derived `(l_l l_t - l_t r) m_s`.
    - f2, θ̇1² term: printed `(m_l l_l + m_t c_t) r`; derived `(m_s l_t + m_t c_t) r`.
    """
    leg = jw.presets.leg_properties(model)
    ll, ml, cl, Jl = leg.length, leg.mass, leg.com, leg.inertia
    mt, ms = model.thigh_mass, model.shank_mass
    lt, ct, cs = model.thigh_length, model.thigh_com, model.shank_com
    Jt, Js = model.thigh_inertia, model.shank_inertia
    r, g, gam = model.foot_radius, model.gravity, model.slope
    t1, t2, t3 = t
    d1, d2, d3 = d
    M11 = (
        ((4 * ll - 2 * cl) - 4 * r) * ml * r * cos(t1)
        + (4 * r**2 + (-4 * ll + 2 * cl) * r + cl**2 - 2 * ll * cl + 2 * ll**2) * ml
        + Jl
    )
    M22 = mt * ct**2 + ms * lt**2 + Jt
    M33 = ms * cs**2 + Js
    M12 = ((mt * ct + ms * lt) * r - mt * ct * ll - ms * lt * ll) * cos(t2 - t1) - (
        mt * ct + ms * lt
    ) * r * cos(t2)
    M13 = (-ll + r) * ms * cs * cos(t3 - t1) - ms * cs * r * cos(t3)
    M23 = ms * cs * lt * cos(t2 - t3)
    M = np.array([[M11, M12, M13], [M12, M22, M23], [M13, M23, M33]])

    def f(misprinted):
        a = ll * ll if misprinted else ll * lt
        b = ml * ll if misprinted else ms * lt
        f1 = (
            (
                (-(r**2) + r * ll) * ms
                + (-mt - ml) * r**2
                + ((ll - cl) * ml + mt * ll) * r
            )
            * d1**2
            * sin(t1)
            + (
                (-ms * lt - mt * ct) * r * sin(t2)
                + ((a - lt * r) * ms + mt * ct * ll - mt * ct * r) * sin(t1 - t2)
            )
            * d2**2
            + ((-cs * r + cs * ll) * ms * sin(t1 - t3) - ms * cs * r * sin(t3)) * d3**2
            + (2 * ll - cl - 2 * r) * ml * g * sin(t1 - gam)
            - 2 * ml * g * r * sin(gam)
        )
        f2 = (
            (ms * lt * ll + mt * ct * ll - (b + mt * ct) * r) * d1**2 * sin(t2 - t1)
            - ms * cs * lt * d3**2 * sin(t2 - t3)
            - (mt * ct + ms * lt) * g * sin(t2 - gam)
        )
        f3 = (
            (ll - r) * ms * cs * d1**2 * sin(t3 - t1)
            + ms * cs * lt * d2**2 * sin(t2 - t3)
            - ms * cs * g * sin(t3 - gam)
        )
        return np.array([f1, f2, f3])

    return M, f(False), f(True)


@pytest.mark.parametrize("seed", range(4))
def test_kneed_walker_reproduces_the_papers_equations(gbt, seed):
    rng = np.random.default_rng(seed)
    t, d = rng.normal(size=3) * 0.6, rng.normal(size=3) * 2.0
    M, f_corrected, f_printed = _paper_terms(gbt, t, d)
    mass, force = _equations(
        jw._arguments.canonical_model(gbt), 0, jnp.asarray(t), jnp.asarray(d)
    )
    # The mass matrix agrees exactly (to rounding) at random states ...
    assert np.max(np.abs(np.asarray(mass) - M)) < 1e-13
    # ... f3 as printed, f1 and f2 once the two misprints are corrected ...
    assert np.max(np.abs(np.asarray(force) - f_corrected)) < 1e-12
    # ... and the printed f1, f2 do differ (the misprints are real).
    assert np.all(np.abs(np.asarray(force)[:2] - f_printed[:2]) > 1e-6)
    assert abs(float(force[2]) - f_printed[2]) < 1e-12


def _newton_euler(model, phase, q, qd):
    """A second derivation of M q̈ = f: Kane / Newton-Euler from body Jacobians,
    `Σ m Jᵀ(J q̈ + J̇ q̇ - g) + I Jωᵀ(Jω q̈ + J̇ω q̇) = 0` (no energies involved)."""
    m, inertia = model.masses()
    pose = lambda s: model.pose(phase, s)  # noqa: E731
    Jp, Jw = jax.jacfwd(pose)(q)

    def vel(s):
        return jax.jvp(pose, (s,), (qd,))[1]

    _, (bias_p, bias_w) = jax.jvp(vel, (q,), (qd,))
    g = model.gravity * jnp.stack([jnp.sin(model.slope), -jnp.cos(model.slope)])
    mass = jnp.einsum("b,bin,bim->nm", m, Jp, Jp) + jnp.einsum(
        "b,bn,bm->nm", inertia, Jw, Jw
    )
    force = jnp.einsum("b,bin,bi->n", m, Jp, g - bias_p) - jnp.einsum(
        "b,bn,b->n", inertia, Jw, bias_w
    )
    return jnp.linalg.solve(mass, force)


@pytest.mark.parametrize(
    "model, phase",
    [
        (jw.CompassWalker(), 0),
        (jw.CompassWalker(foot_radius=0.2), 0),
        (jw.SimplestWalker(0.009), 0),
        (jw.KneedWalker(), 0),
        (jw.KneedWalker(), 1),
        (jw.presets.gb_female(), 0),
        (jw.presets.gb_female(), 1),
    ],
)
def test_lagrange_matches_newton_euler(model, phase):
    model = jw._arguments.canonical_model(model)
    n = model.n_dof_per_phase[phase]
    rng = np.random.default_rng(phase)

    # The three routes compiled, once a walker: op by op, each of their many small
    # operations would be dispatched (and compiled) on its own.
    @jax.jit
    def routes(q, qd):
        a = jw.accelerations(model, phase, q, qd)  # the integrator's route
        b = _newton_euler(model, phase, q, qd)
        c = jnp.linalg.solve(*_rows(_lagrange_rows, model, phase, q, qd))  # energies
        return a, b, c

    for _ in range(3):
        q, qd = jnp.asarray(rng.normal(size=n) * 0.5), jnp.asarray(rng.normal(size=n))
        a, b, c = routes(q, qd)
        if model.row_weights(phase) is None:  # (b knows no singular perturbation)
            assert np.max(np.abs(np.asarray(a - b))) < 1e-11 * (1 + np.max(np.abs(b)))
        assert np.max(np.abs(np.asarray(a - c))) < 1e-11 * (1 + np.max(np.abs(c)))


@pytest.mark.parametrize(
    "fixture", ["garcia_gait", "compass_gait", "hsu_chen_gait", "gbt_gait"]
)
def test_energy_conserved_in_continuous_phases(fixture, request):
    # Integrated at rtol = atol = 1e-11: energy drifts by < 1e-9 of the energy scale.
    g = request.getfixturevalue(fixture)
    scale = float(np.max(np.abs(np.asarray(g.steps.impact_losses)))) * 1e3 + 1.0
    assert abs(float(g.steps.energy_drift[0])) < 1e-9 * scale


def _angular_momentum(model, phase, q, qd, point, bodies):
    pos, _ = model.pose(phase, q)
    _, (v, w) = jax.jvp(lambda s: model.pose(phase, s), (q,), (qd,))
    m, inertia = model.masses()
    rel = pos - point
    h = m * (rel[:, 0] * v[:, 1] - rel[:, 1] * v[:, 0]) + inertia * w
    return float(jnp.sum(h[jnp.asarray(bodies)]))


def test_heel_strike_conserves_angular_momenta():
    # Plastic heel strike (compass, round feet): the whole walker's angular momentum
    # about the new contact point, and the trailing leg's about the hip.
    model = jw._arguments.canonical_model(jw.CompassWalker())
    q = jnp.array([-0.2, 0.2])
    qd = jnp.array([-0.3, 0.25])
    contact = model.points(1, q)["swing_center"] - jnp.array([0.0, model.foot_radius])
    nu, nud = jw.impact(model, 1, q, qd)
    contact_post = model.points(1, nu)["stance_center"] - jnp.array(
        [0.0, model.foot_radius]
    )
    h_pre = _angular_momentum(model, 1, q, qd, contact, [0, 1, 2])
    h_post = _angular_momentum(model, 1, nu, nud, contact_post, [0, 1, 2])
    assert abs(h_pre - h_post) < 1e-13
    hip, hip_post = model.pose(1, q)[0][0], model.pose(1, nu)[0][0]
    trailing_pre = _angular_momentum(model, 1, q, qd, hip, [1])  # old stance leg
    trailing_post = _angular_momentum(model, 1, nu, nud, hip_post, [2])  # new swing
    assert abs(trailing_pre - trailing_post) < 1e-13
    # Kinetic energy is lost, never gained (the configuration does not change).
    t_pre = kinetic_energy(model, 1, q, qd)
    assert kinetic_energy(model, 1, nu, nud) < t_pre


def test_knee_strike_conserves_angular_momenta(gbt):
    # Knee strike: the walker's angular momentum about the stance contact point and
    # the swing leg's (thigh + shank) about the hip; the stance foot keeps rolling.
    model = jw._arguments.canonical_model(gbt)
    q = jnp.array([-0.1, 0.35, 0.35])
    qd = jnp.array([-2.0, 1.5, 4.0])
    nu, nud = jw.impact(model, 0, q, qd)
    contact = model.points(0, q)["stance_center"] - jnp.array([0.0, model.foot_radius])
    assert (
        abs(
            _angular_momentum(model, 0, q, qd, contact, range(5))
            - _angular_momentum(model, 1, nu, nud, contact, range(5))
        )
        < 1e-12
    )
    hip = model.pose(0, q)[0][0]
    assert (
        abs(
            _angular_momentum(model, 0, q, qd, hip, [3, 4])
            - _angular_momentum(model, 1, nu, nud, hip, [3, 4])
        )
        < 1e-12
    )
    # The knee locks: the post-impact state has one swing angle.
    assert nu.shape == (2,) and float(nud[1]) != float(qd[1])


def test_rolling_foot_contact_point_has_zero_velocity(gbt):
    # Rolling without slipping: the stance foot's lowest point is at rest.
    model = jw._arguments.canonical_model(gbt)
    q, qd = jnp.array([0.3, -0.2, -0.5]), jnp.array([-2.0, 1.0, 3.0])
    r = model.foot_radius

    def contact_material_velocity(q_, qd_):
        center = lambda s: model.points(0, s)["stance_center"]  # noqa: E731
        _, vc = jax.jvp(center, (q_,), (qd_,))
        omega = qd_[0]
        # v_point = v_center + ω × (0, -r) = v_center + ω (r, 0)
        return vc + omega * jnp.array([r, 0.0])

    assert np.max(np.abs(np.asarray(contact_material_velocity(q, qd)))) < 1e-14


@pytest.mark.parametrize(
    "model",
    [
        jw.presets.gb_female(),
        jw.KneedWalker(),
        jw.CompassWalker(),
        jw.CompassWalker(foot_radius=0.0, hip_mass=0.0),
    ],
    ids=["gbt", "hsu-chen", "compass", "compass-point-feet"],
)
def test_closed_form_equals_the_derived_equations(model):
    # The integrator's closed form (AbstractWalker.equations_of_motion) against the
    # equations jaxwalk derives by autodiff from the same kinematics, at random
    # states and at random parameters near the model's: equal to round-off
    # (1e-13 of the entries' scale; the two differ only in operation order).
    model = jw._arguments.canonical_model(model)
    rng = np.random.default_rng(7)
    for trial in range(4):
        scale = {
            f: float(getattr(model, f)) * rng.uniform(0.8, 1.2)
            for f in model.__dataclass_fields__
            if f not in ("slope", "gravity")
        }
        m = (
            model
            if trial == 0
            else jw._arguments.canonical_model(
                type(model)(**{**model_fields(model), **scale})
            )
        )
        for phase in range(m.n_phases):
            n = m.n_dof_per_phase[phase]
            q, qd = jnp.asarray(rng.normal(size=n)), jnp.asarray(rng.normal(size=n) * 3)
            mass, force = _equations(m, phase, q, qd)
            ref_mass, ref_force = derived_equations(m, phase, q, qd)
            tol = 1e-13 * (1 + float(jnp.max(jnp.abs(ref_mass))))
            assert float(jnp.max(jnp.abs(mass - ref_mass))) < tol
            tol = 1e-13 * (1 + float(jnp.max(jnp.abs(ref_force))))
            assert float(jnp.max(jnp.abs(force - ref_force))) < tol
            # The cofactor solve the integrator uses equals LU.
            a = solve_symmetric(mass, force)
            b = jnp.linalg.solve(mass, force)
            assert float(jnp.max(jnp.abs(a - b))) < 1e-12 * (
                1 + float(jnp.max(jnp.abs(b)))
            )


def model_fields(model):
    return {f: getattr(model, f) for f in model.__dataclass_fields__}


def test_building_blocks_check_phase_and_coordinates():
    # The public mechanics functions take a phase and its coordinates; a phase the
    # model lacks, or coordinates of another phase, are errors that say which (they
    # silently returned an energy before).
    m = jw.SimplestWalker(0.009)
    q = jnp.array([0.2, -0.2])
    with pytest.raises(ValueError, match=r"phase must be a Python int in \[0, 2\)"):
        jw.energy(m, 5, q, q)
    with pytest.raises(ValueError, match=r"has 2 coordinates.*got \(3,\)"):
        jw.energy(m, 0, jnp.zeros(3), jnp.zeros(3))
    with pytest.raises(ValueError, match=r"has 2 coordinates"):
        jw.mass_matrix(m, 1, jnp.zeros(1))
    with pytest.raises(ValueError, match=r"ends without an impact; impacts end"):
        jw.impact(m, 0, q, q)
    assert np.isfinite(float(jw.energy(m, 0, q, q)))
