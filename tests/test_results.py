"""Each failure code, produced by a real parameter set or start (not a mock)."""

import jax
import jax.numpy as jnp
import numpy as np
import optimistix as optx
import pytest

import jaxwalk as jw
from jaxwalk._arguments import raise_if_failed
from jaxwalk._config import errors_as_nan

from .helpers import scaled

R = jw.RESULTS
SIMPLEST = jw.SimplestWalker(0.009)


@pytest.mark.parametrize(
    "model, start, code",
    [
        # Rotating backwards from the start: it falls back onto the slope.
        (SIMPLEST, [0.2, 0.3, 0.0], R.fell_stance_leg_down),
        # Released upright at rest: it balances, no heel strike in 20 sqrt(L/g).
        (SIMPLEST, [0.009, 0.0, 0.0], R.no_heel_strike),
        # Swing leg thrown forward hard: the trailing foot would have to be pulled
        # into the ground at heel strike.
        (SIMPLEST, [0.1, -0.3, 1.0], R.stance_foot_lifts),
        # GB/T walker, too slow a stance leg: the knee locks with the foot underground.
        (jw.presets.gb_female(), [0.77, -0.3, 1.3], R.foot_below_ground_at_knee_lock),
        # GB/T walker: the swing foot meets the ground before the legs separate.
        (jw.presets.gb_female(), [0.6, -1.0, 1.3], R.scuffing),
        # GB/T walker leaning forward but rotating backwards at the start: gravity
        # turns it round and it completes a step, which is not a forward step.
        (jw.presets.gb_female(), [0.1, 0.5, 2.0], R.backward_step),
    ],
)
def test_simulated_failures_have_their_codes(model, start, code):
    sim = jw.simulate(model, start, steps=1, samples=2)
    assert sim.result == code, R[sim.result]
    assert np.isnan(float(sim.speed[0]))  # NaN only together with a failure code


def test_newton_failure_code():
    gait = jw.find_gait(
        SIMPLEST, guess=[0.6, -0.1, 0.5], strategy="newton", throw=False
    )
    assert gait.result == R.not_converged
    assert np.isnan(float(gait.speed))
    with pytest.raises(RuntimeError, match="no verified gait: Newton"):
        raise_if_failed(gait)
    # Traced (the caller's own jit/vmap), `throw=True` is equinox's runtime error
    # with the code's message, as diffrax's `throw`, even though jaxwalk traces its
    # own programs' checks as NaN; under vmap, if any member failed.
    with errors_as_nan(), pytest.raises(Exception, match="did not converge"):
        jax.block_until_ready(jax.jit(lambda g: raise_if_failed(g).speed)(gait))
    ok = jw.find_gait(SIMPLEST)
    both = jax.tree_util.tree_map(lambda a, b: jnp.stack([a, b]), ok, gait)
    with errors_as_nan(), pytest.raises(Exception, match="did not converge"):
        jax.block_until_ready(jax.vmap(lambda g: raise_if_failed(g).speed)(both))
    with errors_as_nan():
        speed = jax.jit(lambda g: raise_if_failed(g).speed)(ok)
    assert float(speed) == float(ok.speed)


def test_transformations_with_float64_off_are_refused():
    # An entry point scopes float64 on for its own call; a caller's jit lowers, and
    # grad runs its backward pass, after the call returns: refused, with the fix.
    def speed(s):
        return jw.find_gait(jw.SimplestWalker(s), throw=False).speed

    with jax.enable_x64(False):
        for transform in (jax.jit, jax.grad, jax.vmap):
            with pytest.raises(ValueError, match="jax_enable_x64"):
                transform(speed)(
                    jnp.asarray([0.009]) if transform is jax.vmap else 0.009
                )


def test_energy_imbalance_flags_a_too_loose_integrator():
    # At rtol = atol = 1e-5 Newton still converges on the (inaccurate) stride map,
    # but the energy balance is off by ~2e-5 > 1e-6: not reported as a gait.
    # The tolerances are arguments of the gait program: the loose solve runs the
    # program the default integrator compiled (or loaded), and compiles nothing.
    # (Plain Newton: under "auto" the walk fallback would run too, and whether its
    # walk program is loaded from the store or already in memory depends on which
    # tests ran before in this worker.)
    from jaxwalk import _cache

    assert jw.find_gait(SIMPLEST).ok
    before = dict(_cache.COUNTS)
    loose = jw.Integrator(rtol=1e-5, atol=1e-5)
    gait = jw.find_gait(SIMPLEST, integrator=loose, strategy="newton", throw=False)
    assert _cache.COUNTS == before
    assert gait.result == R.energy_imbalance
    assert abs(float(gait.energy_error)) > 1e-6


@pytest.mark.parametrize("guess", [[np.nan, np.nan, np.nan], [0.2, -1e3, 1e3]])
def test_non_finite_strides_fail_with_a_code_not_an_exception(guess):
    # A stride map that returns NaN (a NaN guess, a blown-up integration) must not
    # reach lineax, which raises on non-finite input even with throw=False.
    gait = jw.find_gait(SIMPLEST, guess=guess, strategy="newton", throw=False)
    assert gait.result == R.not_converged
    assert np.isnan(float(gait.speed))


def test_diverging_newton_on_a_real_walker_fails_cleanly_and_damping_rescues_it(gbt):
    # Found by benchmarks/random_walkers.py (seed 0, point 887): plain Newton
    # diverges to rates of 1e40 rad/s; such states are not integrated (they
    # overflowed in the event root finder, which raised through throw=False), so it
    # ends in a code. The line search of the default DampedNewton finds the gait.
    s = [1.08356039, 1.03633025, 0.95291252, 1.07849675, 1.09739838]
    model = scaled(gbt, s)
    guess = [0.68302427, -2.18549975, 1.38481867]
    plain = optx.Newton(rtol=1e-10, atol=1e-10)
    gait = jw.find_gait(
        model, guess=guess, root_finder=plain, strategy="newton", throw=False
    )
    assert gait.result == R.not_converged
    damped = jw.find_gait(model, guess=guess, strategy="newton", throw=False)
    assert bool(damped.ok), R[damped.result]
    # The rescued gait is the walker's own: a released walker's stride returns it.
    again = jw.simulate(model, damped.state, steps=1, samples=2)
    np.testing.assert_allclose(again.final_state, damped.state, atol=1e-9)


def test_standing_walker_and_absurd_start_give_their_codes(gbt):
    """Two real starts through `walk` (batched, so it shares the compiled walk of the
    reproduce test): a walker at rest upright on level ground never takes a step
    (`no_knee_strike`); a start with the stance leg past horizontal is refused
    (`nonphysical_state`)."""
    import dataclasses

    level = dataclasses.replace(gbt, slope=0.0)
    w = jw.walk(
        [level, gbt],
        np.array([[0.0, 0.0, 0.0], [2.0, -1.0, 1.0]]),
        steps=40,
        transient=20,
    )
    assert bool((w.result == jw.RESULTS.no_knee_strike)[0])
    assert bool((w.result == jw.RESULTS.nonphysical_state)[1])
    assert w.kind() == ["no step completed (see result)"] * 2
    assert np.isnan(np.asarray(w.mean_speed)).all()


class _KinkedRelease(jw.SimplestWalker):
    """Garcia's walker whose step starts through `|w|` written as `sqrt(w²)` at
    `w = 0` exactly (`w` the swing leg's rate less itself): the same stride map as
    the plain walker, whose derivative JAX cannot take there (`0/0`). Every stride
    passes through it, so every stride derivative has non-finite entries, the
    gait included."""

    def enter(self, phase, q, qd):
        if phase == 0:
            w = qd[1] - qd[1]
            qd = qd.at[1].add(jnp.sqrt(w * w))
        return q, qd


def test_a_gait_without_a_finite_derivative_says_so(garcia_gait):
    """At a gait whose stride derivative is not finite, the multipliers and the
    gradients do not exist: a result code says why and every number is NaN,
    whichever way the gait is reached (Newton from it, or the derivative program
    at a given gait). `finite_residual` once zeroed such tangents and the
    derivative program returned NaN gradients with `successful`."""
    kinked = _KinkedRelease(0.009)
    g = jw.find_gait(kinked, garcia_gait.state, strategy="newton", throw=False)
    assert g.result == R.nonfinite_derivative, R[g.result]
    # The same stride map: the stride from the plain walker's gait returns to it.
    assert float(g.residual) < 1e-9
    assert np.all(np.isnan(g.multipliers)) and np.isnan(g.speed) and not g.stable
    # (Plain Newton after the derivative program: the walk fallback would compile
    # a walk program for this class only to fail the same way.)
    s = jw.sensitivity(kinked, guess=garcia_gait, strategy="newton", throw=False)
    assert s.gait.result == R.nonfinite_derivative, R[s.gait.result]
    assert np.isnan(s.value) and np.isnan(s.gradient.slope)
    with pytest.raises(RuntimeError, match="derivative is not finite"):
        jw.find_gait(kinked, garcia_gait.state, strategy="newton")


def test_newton_stops_at_a_start_without_a_finite_jacobian():
    """DampedNewton takes no step from a start whose Jacobian is not finite (it
    has no direction), and a non-finite tangent of a finite residual reaches it
    (`finite_residual` passes it on; a non-finite residual's stand-in has none)."""
    from jaxwalk._stride import finite_residual

    def fn(y, args):
        zero = y[0] - y[0]
        return finite_residual(y - 1.0 + jnp.sqrt(zero * zero)), None

    sol = optx.root_find(
        fn, jw.DampedNewton(1e-10, 1e-10), jnp.zeros(2), has_aux=True, throw=False
    )
    assert sol.stats["num_steps"] == 1
    assert sol.result == optx.RESULTS.nonlinear_divergence
    assert not np.all(np.isfinite(sol.stats["jacobian"]))
    t = jax.jvp(finite_residual, (jnp.array([jnp.inf, 1.0]),), (jnp.ones(2),))[1]
    np.testing.assert_array_equal(t, [0.0, 1.0])


def test_fail_where_masks_a_gait_as_a_failure_does(garcia_gait):
    """`sensitivity`'s check on its gradients fails a verified gait the way
    `gait_from_point` masks a failure: the code, every number NaN, not stable;
    the residual and energy error kept (they say how close the solve came)."""
    from jaxwalk._gait import fail_where

    kept = fail_where(garcia_gait, False, R.nonfinite_derivative)
    assert kept.result == R.successful and float(kept.speed) == garcia_gait.speed
    failed = fail_where(garcia_gait, True, R.nonfinite_derivative)
    assert failed.result == R.nonfinite_derivative and not failed.stable
    for name in ("speed", "step_time", "state", "multipliers", "foot_arc"):
        assert np.all(np.isnan(np.asarray(getattr(failed, name)))), name
    assert float(failed.residual) == float(garcia_gait.residual)
    assert float(failed.energy_error) == float(garcia_gait.energy_error)
    assert int(failed.strides) == int(garcia_gait.strides)
