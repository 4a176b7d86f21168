"""Implicit sensitivities against finite differences of whole re-solved gaits, and
against exact scaling laws."""

import logging

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxwalk as jw
from jaxwalk._arguments import prepare
from jaxwalk._gait import derivatives_at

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


def test_spectral_radius_gradient_under_jit_matches_finite_differences(garcia_gait):
    # Under `jit` the radius's gradient comes from the traced derivative program
    # (autodiff through the eigenvalues of the autodiff Jacobian); concrete calls
    # take it from the multipliers' program (test_design.py). The simplest
    # walker: the route is its class's, and its second-order program the
    # smallest. Central differences on a relative step of 3e-3: the radius of a
    # re-solved gait carries ~1e-9 of integration noise (its Jacobian's), which a
    # smaller step amplifies past the 1e-5 asserted; at this step the noise and
    # the truncation both stay below it.
    walker = jw.SimplestWalker(0.009)
    args = prepare(walker, garcia_gait, 1, 1e-10, 40, jw.Integrator(), None)

    @jax.jit
    def radius(m, x):
        return derivatives_at(m, x, ("spectral_radius",), args.opts)

    traced = radius(args.model, garcia_gait.state)
    assert bool(traced.gait.ok)
    rho = float(traced.values["spectral_radius"])
    assert abs(rho - float(garcia_gait.spectral_radius)) < 1e-12
    exact = float(traced.gradients["spectral_radius"].slope)
    fd = field_derivative(
        lambda m: jw.find_gait(m, guess=garcia_gait).spectral_radius,
        walker,
        "slope",
        3e-3,
    )
    assert abs(exact - fd) <= 1e-5 * abs(fd), (exact, fd)


def test_vmap_over_16_slopes_matches_a_python_loop():
    # sensitivity batched over 16 slopes with throw=False, under jit:
    # each row equals the single (unbatched) call. Batched members take their own
    # adaptive steps (and extra masked Newton iterations); event times come from
    # Dopri8's dense interpolant, whose error (~1e-10 here) differs between step
    # sequences. So values agree to ~1e-9 relative and derivatives to ~1e-7, not
    # bit for bit.
    # In the same program, `jax.grad` of `find_gait`'s speed: reverse mode through
    # the traced gait program's implicit rule (`gait_point`, transposed), a
    # second Newton solve a member, equal to the sensitivity's as closely.
    slopes = jnp.linspace(0.004, 0.0115, 16)

    def one(s):
        return jw.sensitivity(jw.SimplestWalker(s), "speed", throw=False)

    def speed(s):
        return jw.find_gait(jw.SimplestWalker(s), throw=False).speed

    batched, rev = jax.jit(jax.vmap(lambda s: (one(s), jax.grad(speed)(s))))(slopes)
    assert np.all(np.asarray(jw.is_successful(batched.gait.result)))
    assert np.allclose(rev, batched.gradient.slope, rtol=1e-6, atol=0)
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


def test_grad_and_jvp_at_top_level_run_the_stored_programs(
    gbt, gbt_gait, gbt_speed_sensitivity, caplog
):
    # Outside any jit/vmap, `jax.grad`, `jax.jacfwd` and `jax.jvp` of a `find_gait`
    # output hand its implicit rule concrete primals: it runs the stored gait
    # program and `sensitivity`'s derivative programs at the gait, and contracts
    # their Jacobians with the tangent (a linear map, which reverse mode
    # transposes). So the three agree with `sensitivity` to round-off, and no gait
    # program is traced or compiled for them (the traced path compiles
    # jvp(_gait_program)).
    model = jw._arguments.canonical_model(gbt)
    radius = jw.sensitivity(gbt, "spectral_radius", guess=gbt_gait)

    def speed(m):
        return jw.find_gait(m, guess=gbt_gait, throw=False).speed

    with jax.enable_x64(True):
        caplog.set_level(logging.WARNING)
        with jax.log_compiles(True):
            rev = jax.grad(speed)(model)
            fwd = jax.jacfwd(speed)(model)
            tangent = jax.tree_util.tree_map(jnp.zeros_like, model)
            tangent = eqx.tree_at(lambda m: m.slope, tangent, jnp.asarray(1.0))
            _, dot = jax.jvp(
                lambda m: jw.find_gait(m, guess=gbt_gait), (model,), (tangent,)
            )
    compiled = [r.getMessage() for r in caplog.records if "Compiling" in r.msg]
    assert not [m for m in compiled if "gait" in m or "sensitivity" in m], compiled
    for name in FIELDS:
        s = float(getattr(gbt_speed_sensitivity.gradient, name))
        for other in (rev, fwd):
            assert abs(float(getattr(other, name)) - s) <= 1e-12 * (1 + abs(s)), name
    r = float(radius.gradient.slope)
    assert abs(float(dot.spectral_radius) - r) <= 1e-12 * (1 + abs(r))
    assert float(dot.speed) == pytest.approx(float(rev.slope), rel=1e-12)
    # dx*/d slope against central differences of re-solved gaits (relative step
    # 1e-4: truncation ~1e-8 of the state's scale, the solves converged to 1e-12).
    h = 1e-4 * float(gbt.slope)
    up, down = (
        jw.find_gait(eqx.tree_at(lambda m: m.slope, gbt, gbt.slope + d), guess=gbt_gait)
        for d in (h, -h)
    )
    fd = (np.asarray(up.state) - np.asarray(down.state)) / (2 * h)
    assert np.allclose(np.asarray(dot.state), fd, rtol=1e-6, atol=1e-6), (dot.state, fd)
