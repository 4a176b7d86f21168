"""find_gait's fallbacks and plausibility on real walkers (from
benchmarks/find_rate.py, seed 1), batched and not."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxwalk as jw

#: Draw 111 of benchmarks/find_rate.py (seed 1): Newton from its start converges to
#: a fixed point whose swing foot is under the ground at knee lock; the homotopy
#: from the GB/T walker reaches a verified gait (which SciPy's hybr also finds).
HARD = jw.KneedWalker(
    thigh_mass=7.20279,
    thigh_length=0.368145,
    thigh_com=0.137268,
    thigh_inertia=0.108788,
    shank_mass=1.970338,
    shank_length=0.24155,
    shank_com=0.135099,
    shank_inertia=0.017369,
    hip_mass=3.619564,
    foot_radius=0.347016,
    slope=0.141691,
)
HARD_START = np.array([0.56353, -2.141055, 0.900855])

#: The walker of issue 16 that "walks" lying down: a period-1 fixed point exists with
#: the stance leg at 1.565 rad (89.7°) from the slope normal at heel strike.
LYING = jw.KneedWalker(
    thigh_mass=6.840,
    thigh_length=0.4184,
    thigh_com=0.2220,
    thigh_inertia=0.1083,
    shank_mass=2.761,
    shank_length=0.2862,
    shank_com=0.1761,
    shank_inertia=0.01473,
    foot_radius=0.4042,
    slope=0.1471,
    hip_mass=0.992,
    gravity=9.81,
)


def test_homotopy_rescues_a_walker_newton_cannot_reach(gbt):
    direct = jw.find_gait(HARD, HARD_START, strategy="newton", throw=False)
    assert direct.result == jw.RESULTS.foot_below_ground_at_knee_lock
    g = jw.find_gait(HARD, HARD_START)
    assert bool(g.ok) and int(g.strategy) == 1
    assert int(g.strides) > int(direct.strides)
    # Independent check: the released walker's stride returns the state.
    again = jw.simulate(HARD, g.state, steps=1, samples=2)
    np.testing.assert_allclose(again.final_state, g.state, atol=1e-9)
    # The gait the homotopy found is reachable by Newton from close by.
    again = jw.find_gait(HARD, g.state * (1 + 1e-3), strategy="newton")
    np.testing.assert_allclose(again.state, g.state, atol=1e-8)


def test_walker_lying_down_is_not_a_gait():
    g = jw.find_gait(LYING, throw=False)
    assert g.result == jw.RESULTS.lies_down
    assert np.isnan(float(g.speed))
    # With the limit lifted, the fixed point is there, at the leg's 89.7°.
    lax = jw.Integrator(max_contact_angle=np.pi / 2)
    g = jw.find_gait(LYING, integrator=lax)
    assert 1.5 < float(g.foot_arc) < np.pi / 2
    assert float(g.speed) > 2.3  # 2.385 m/s from a 0.70 m leg
    # The reported arc and lowest hip are the geometry of that state: the stance
    # leg at ±foot_arc puts the hip at r + (L - r) cos(foot_arc) above the slope.
    r, L = float(LYING.foot_radius), float(LYING.length())
    assert abs(float(g.foot_arc) - abs(float(g.state[0]))) < 1e-12
    hip = r + (L - r) * np.cos(float(g.foot_arc))
    assert abs(float(g.min_hip_height) - hip) < 1e-12


def test_gbt_gait_reports_its_foot_arc(gbt, gbt_gait):
    # Against a dense simulation: the largest |q1| over the step, and the lowest
    # hip above the slope, sampled finely, agree with the reported extremes.
    sim = jw.simulate(gbt, gbt_gait, steps=1, samples=400)
    q1 = np.asarray(sim.q)[..., 0]
    # World (X forward, Y up) back to the slope frame: y = X sin γ + Y cos γ.
    hip = np.asarray(sim.points["hip"])
    g = float(gbt.slope)
    hip_y = hip[..., 0] * np.sin(g) + hip[..., 1] * np.cos(g)
    assert abs(np.nanmax(np.abs(q1)) - float(gbt_gait.foot_arc)) < 1e-6
    assert abs(np.nanmin(hip_y) - float(gbt_gait.min_hip_height)) < 1e-6


def test_batched_hard_and_easy_walkers_give_per_point_strategies(gbt):
    # Under vmap: the easy GB/T walker (Newton), the hard one (homotopy) and the one
    # lying down (a code): no exception, a strategy and a code per point.
    models = [gbt, HARD, LYING]
    starts = [
        np.asarray(gbt.default_guess()),
        HARD_START,
        np.asarray(LYING.default_guess()),
    ]
    stacked = jax.tree_util.tree_map(lambda *xs: jnp.stack(xs), *models)

    def one(m, x):
        return jw.find_gait(m, x, throw=False)

    gaits = jax.vmap(one)(stacked, jnp.asarray(np.stack(starts)))
    assert np.asarray(gaits.ok).tolist() == [True, True, False]
    assert np.asarray(gaits.strategy)[:2].tolist() == [0, 1]
    assert bool((gaits.result == jw.RESULTS.lies_down)[2])
    single = jw.find_gait(HARD, HARD_START)
    np.testing.assert_allclose(gaits.state[1], single.state, atol=1e-8)


def test_unknown_strategy_is_refused(gbt):
    with pytest.raises(ValueError, match="unknown strategy 'walk'"):
        jw.find_gait(gbt, strategy="walk")
