"""Published and independently computed gaits (the issue's 'truth' list)."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxwalk as jw
from jaxwalk._hybrid import _solve_phase, section_to_state
from jaxwalk._integrator import Integrator

from .helpers import central_difference

# Tolerance on fixed-point coordinates: Newton stops at 1e-10 and the stride map is
# integrated at rtol = atol = 1e-11, so agreement to 1e-8 leaves a factor of 100.
TOL = 1e-8


def test_garcia_stable_gait(garcia_gait):
    # Garcia, Chatterjee, Ruina, Coleman (1998), γ = 0.009, long-period gait.
    theta, theta_dot, q2_dot = np.asarray(garcia_gait.state)
    assert abs(theta - 0.20031090049483) < TOL
    assert abs(theta_dot - -0.19983247291764) < TOL
    # Garcia's φ = θ - q2 (swing relative to stance). His printed φ̇* is inconsistent
    # with θ*, θ̇*; the heel-strike relation φ̇⁺ = (1 - cos 2θ) θ̇⁺ (from
    # θ̇⁺ = cos 2θ θ̇⁻, φ̇⁺ = cos 2θ (1 - cos 2θ) θ̇⁻) is the check instead.
    phi_dot = theta_dot - q2_dot
    assert abs(phi_dot - (1 - np.cos(2 * theta)) * theta_dot) < 1e-10
    # |λ| ≈ 0.59, a complex pair; the third multiplier is 0 (the massless swing
    # leg's post-impact rate is fixed by θ).
    lam = np.sort_complex(np.asarray(garcia_gait.multipliers))
    pair = lam[np.abs(lam.imag) > 1e-6]
    assert pair.size == 2 and abs(np.abs(pair[0]) - 0.59) < 0.005
    assert garcia_gait.stable


def test_garcia_multipliers_match_finite_differences(garcia_gait):
    # A second method for the Floquet multipliers: central differences of the
    # stride map (h = 1e-5: truncation ~h² = 1e-10, integration noise
    # ~1e-11/1e-5 = 1e-6) against the autodiff Jacobian.
    from jaxwalk._stride import stride_power

    model = jw._arguments.canonical_model(jw.SimplestWalker(0.009))
    x = garcia_gait.state
    pmap = jax.jit(lambda y: stride_power(model, y, 1, Integrator())[0])
    jac_fd = central_difference(pmap, np.asarray(x), 1e-5)
    jac_ad = np.asarray(jax.jacfwd(pmap)(x))
    assert np.max(np.abs(jac_fd - jac_ad)) < 1e-5
    lam_fd = np.sort(np.abs(np.linalg.eigvals(jac_fd)))
    assert np.allclose(lam_fd, np.sort(np.abs(garcia_gait.multipliers)), atol=1e-4)


def test_garcia_short_period_gait_is_unstable():
    # The other period-1 gait at γ = 0.009 (Garcia et al. 1998): a saddle.
    theta, theta_dot = 0.19393736960624, -0.20386692731962
    guess = [theta, theta_dot, theta_dot * np.cos(2 * theta)]
    gait = jw.find_gait(jw.SimplestWalker(0.009), guess=guess)
    assert abs(gait.state[0] - theta) < TOL
    assert abs(gait.state[1] - theta_dot) < TOL
    assert not gait.stable
    assert abs(gait.spectral_radius - 4.0) < 0.1


# Bhounsule's passivewalker.m (Cornell, 2009), round-foot walker: M = 1, m = 0.5,
# I = 0.02, l = 1 (hip to the foot's arc centre), c = 0.5 (CoM from the hip), w = 0,
# r = 0.2, g = 1, γ = 0.01. Its state is (q1, u1, q2, u2) with q2 = q1 - (absolute
# swing angle) and u2 = u1 - (absolute swing rate). Its published root:
BHOUNSULE_Z = (0.189472782205104, -0.239124222551699, 0.378945564410209,
               -0.053691703909393)  # fmt: skip
# Its `heelstrike` adds -I*v2 (v2 = the pre-impact relative rate) to the trailing
# leg's angular momentum about the hip, although that leg's angular velocity is v1:
# an error of I*v2. With that term removed, the same MATLAB-equivalent code (run in
# SciPy: DOP853 rtol = atol = 1e-13, fsolve xtol 1e-13) gives this root, which is the
# physically correct gait that jaxwalk must match:
BHOUNSULE_Z_CORRECTED = (0.18943828333, -0.23901098780, 0.37887656666,
                         -0.05139700634)  # fmt: skip


def _to_bhounsule(x):
    q1, u1, swing_rate = np.asarray(x)
    return np.array([q1, u1, 2 * q1, u1 - swing_rate])


def test_bhounsule_round_foot_gait(compass_gait):
    z = _to_bhounsule(compass_gait.state)
    assert np.max(np.abs(z - np.array(BHOUNSULE_Z_CORRECTED))) < 1e-8
    assert compass_gait.stable


def test_bhounsule_published_root_is_explained_by_its_extra_term():
    # Rebuild the stride map from jaxwalk's own phase solve and impact, then add the
    # published code's extra -I*v2 to the trailing leg's momentum about the hip
    # (and +I*v2 to the other generalised momentum, so that the whole walker's
    # angular momentum about the contact, which that code gets right, is unchanged).
    # Newton on this map lands on the published root to 1e-8: the only difference
    # between the published root and ours is that term.
    model = jw._arguments.canonical_model(jw.CompassWalker())

    @jax.jit
    def stride(x):
        q, qd = section_to_state(model, x)
        for phase in range(model.n_phases):  # early swing, then late swing
            end = _solve_phase(
                model, phase, q, qd, Integrator(), (1.0, 0.0), dense=False
            )
            q, qd = end.q, end.qd
        qe, qde = q, qd
        nu, nud = jw.impact(model, 1, qe, qde)
        v2 = qde[0] - qde[1]
        dp = jnp.array([1.0, -1.0]) * model.leg_inertia * v2
        nud = nud + jnp.linalg.solve(jw.mass_matrix(model, 0, nu), dp)
        return jnp.stack([nu[0], nud[0], nud[1]])

    x = jnp.array([0.19, -0.24, -0.185])
    jac = jax.jit(jax.jacfwd(stride))
    for _ in range(8):
        x = x - jnp.linalg.solve(jac(x) - jnp.eye(3), stride(x) - x)
    assert np.max(np.abs(_to_bhounsule(x) - np.array(BHOUNSULE_Z))) < 1e-8


# Hsu Chen (2007) kneed point-mass walker as in Tedrake's kneedCompassGait.m. The
# widely quoted fixed point of that code is of its forward-Euler scheme (dt = 1e-3);
# the exact flow's fixed point (after heel strike, angles from the vertical):
HSU_CHEN = dict(
    q1=0.188165653505085,
    q2=-0.288902700542126,
    q1_dot=-1.108947291144110,
    q2_dot=-0.057717826580139,
    step_time=0.564578069570,
    speed=0.835947812457,
)


def test_hsu_chen_kneed_gait(hsu_chen_gait):
    g = hsu_chen_gait
    gamma = float(np.arcsin(7.25 / 144))
    q1, q1_dot, q2_dot = np.asarray(g.state)
    # slope-normal angles -> vertical-referenced: subtract the slope.
    assert abs((q1 - gamma) - HSU_CHEN["q1"]) < TOL
    # At a heel strike with equal straight legs q1 + q2 = -2γ exactly (vertical
    # reference). The independent q1 + q2 is -2 × 0.0503685235, 6.6e-9 more than
    # asin(7.25/144): its event was located to ~1e-8. So q2 is checked to 2e-8.
    assert abs((-q1 - gamma) - HSU_CHEN["q2"]) < 2e-8
    assert abs(q1_dot - HSU_CHEN["q1_dot"]) < TOL
    assert abs(q2_dot - HSU_CHEN["q2_dot"]) < TOL
    assert abs(float(g.step_time) - HSU_CHEN["step_time"]) < TOL
    assert abs(float(g.speed) - HSU_CHEN["speed"]) < TOL
    assert g.stable
    assert abs(float(g.spectral_radius) - 0.6554) < 5e-4


@pytest.mark.parametrize("fixture", ["garcia_gait", "compass_gait", "hsu_chen_gait"])
def test_energy_balance_over_a_step(fixture, request):
    # Impact losses equal the potential energy released descending the slope.
    g = request.getfixturevalue(fixture)
    assert abs(float(g.energy_error)) < 1e-8
