"""Implicit sensitivities against finite differences of whole re-solved gaits, and
against exact scaling laws."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxwalk as jw

from .helpers import field_derivative

FIELDS = (
    "thigh_mass thigh_length thigh_com thigh_inertia shank_mass shank_length "
    "shank_com shank_inertia hip_mass foot_radius slope gravity"
).split()


@pytest.fixture(scope="module")
def gbt_speed_sensitivity(gbt, gbt_gait):
    return jw.sensitivity(gbt, "speed", guess=gbt_gait)


@pytest.mark.smoke
def test_sensitivity_matches_finite_differences_for_every_field(
    gbt, gbt_gait, gbt_speed_sensitivity
):
    # Central differences of the full find_gait solve (second order, one-sided for
    # hip_mass = 0). Relative step 1e-4: truncation error ~1e-8, and the solves are
    # converged to ~1e-12 with the integrator at 1e-11, so the difference quotient
    # is good to ~1e-7 relative. Required: 1e-6 relative.
    def speed(m):
        return jw.find_gait(m, guess=gbt_gait).speed

    for name in FIELDS:
        exact = float(getattr(gbt_speed_sensitivity.gradient, name))
        fd = field_derivative(speed, gbt, name, 1e-4)
        scale = max(
            abs(fd),
            1e-3 * float(gbt_gait.speed) / max(abs(float(getattr(gbt, name))), 1e-2),
        )
        assert abs(exact - fd) <= 1e-6 * scale, (name, exact, fd)


def test_scaling_laws(gbt_speed_sensitivity):
    # Dimensional analysis gives exact identities (Euler's theorem on homogeneous
    # functions), independent of any solver: v ∝ sqrt(g) at fixed angles, so the
    # elasticity in gravity is 1/2; masses and inertias scaled together leave the
    # gait unchanged; lengths scaled by λ (inertias by λ²) scale v by sqrt(λ).
    e = gbt_speed_sensitivity.elasticity
    assert abs(float(e.gravity) - 0.5) < 1e-8
    masses = (
        e.thigh_mass + e.shank_mass + e.hip_mass + e.thigh_inertia + e.shank_inertia
    )
    assert abs(float(masses)) < 1e-8
    lengths = (
        e.thigh_length + e.thigh_com + e.shank_length + e.shank_com + e.foot_radius
        + 2 * (e.thigh_inertia + e.shank_inertia)
    )  # fmt: skip
    assert abs(float(lengths) - 0.5) < 1e-8


@pytest.mark.parametrize("output", ["step_time", "step_length", "spectral_radius"])
def test_other_outputs_match_finite_differences(gbt, gbt_gait, output):
    sens = jw.sensitivity(gbt, output, guess=gbt_gait)
    attr = "spectral_radius" if output == "spectral_radius" else output

    def value(m):
        return getattr(jw.find_gait(m, guess=gbt_gait), attr)

    for name in ("foot_radius", "slope", "shank_length"):
        exact = float(getattr(sens.gradient, name))
        fd = field_derivative(value, gbt, name, 1e-4)
        assert abs(exact - fd) <= 1e-5 * max(abs(fd), 1e-2), (output, name, exact, fd)
    assert abs(float(sens.value) - float(getattr(gbt_gait, attr))) < 1e-10


def test_vmap_over_16_slopes_matches_a_python_loop():
    # find_gait and sensitivity batched over 16 slopes with throw=False, under jit:
    # each row equals the single (unbatched) call. Batched members take their own
    # adaptive steps (and extra masked Newton iterations); event times come from
    # Dopri8's dense interpolant, whose error (~1e-10 here) differs between step
    # sequences. So values agree to ~1e-9 relative and derivatives to ~1e-7, not
    # bit for bit.
    slopes = jnp.linspace(0.004, 0.0115, 16)

    def one(s):
        return jw.sensitivity(jw.SimplestWalker(s), "speed", throw=False)

    batched = jax.jit(jax.vmap(one))(slopes)
    assert np.all(np.asarray(jw.is_successful(batched.gait.result)))
    for i, s in enumerate(np.asarray(slopes)):
        single = one(float(s))
        assert np.allclose(batched.gait.state[i], single.gait.state, rtol=0, atol=1e-8)
        v_b, v_s = float(batched.value[i]), float(single.value)
        assert abs(v_b - v_s) < 1e-8 * v_s
        g_b, g_s = float(batched.gradient.slope[i]), float(single.gradient.slope)
        assert abs(g_b - g_s) < 1e-6 * abs(g_s)


def test_sensitivity_rejects_unknown_output(gbt):
    with pytest.raises(ValueError, match="unknown output 'sped'"):
        jw.sensitivity(gbt, "sped")


def test_sensitivity_without_a_gait_is_nan_with_the_code():
    sens = jw.sensitivity(
        jw.SimplestWalker(0.009), guess=[0.6, -0.1, 0.5], strategy="newton", throw=False
    )
    assert sens.gait.result != jw.RESULTS.successful
    assert np.isnan(float(sens.value)) and np.isnan(float(sens.gradient.slope))


def test_reverse_mode_equals_forward_mode_equals_sensitivity(
    gbt, gbt_gait, gbt_speed_sensitivity
):
    # `find_gait` outputs are differentiable in the model by the implicit rule of
    # `gait_point` (a custom JVP whose tangent map is linear, so JAX transposes it):
    # jax.grad (reverse), jax.jacfwd (forward) and `sensitivity` must agree to
    # round-off (one set of Jacobians, three contractions).
    model = jw._arguments.canonical_model(gbt)

    def speed(m):
        return jw.find_gait(m, guess=gbt_gait, throw=False).speed

    # Both modes in one compiled program: the Newton solve and the rule's
    # Jacobians are traced once for the two (126 against 198 CPU-s as two eager
    # transformations, which compile a program each).
    with jax.enable_x64(True):
        rev, fwd = jax.jit(lambda m: (jax.grad(speed)(m), jax.jacfwd(speed)(m)))(model)
    for name in FIELDS:
        s = float(getattr(gbt_speed_sensitivity.gradient, name))
        for other in (rev, fwd):
            assert abs(float(getattr(other, name)) - s) <= 1e-12 * (1 + abs(s)), name
