"""find_gait's fallbacks and plausibility on real walkers (from
benchmarks/find_rate.py, seed 1), batched and not."""

import dataclasses

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import optimistix as optx
import pytest

import jaxwalk as jw
from jaxwalk._find import WALK_STEPS

from .helpers import field_derivative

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


#: Draw 179 of benchmarks/find_rate.py (seed 1): Newton from its start converges to
#: a fixed point with the stance leg past the plausibility limit (q1 = 1.36 rad);
#: SciPy's hybr finds a plausible gait (q1 = 1.068 rad) from the same start.
DEFLATE = jw.KneedWalker(
    thigh_mass=9.491433370955953,
    thigh_length=0.32922898631520625,
    thigh_com=0.18806810192244733,
    thigh_inertia=0.12998635732526703,
    shank_mass=1.7281495242001697,
    shank_length=0.3344622341708909,
    shank_com=0.16776542966550242,
    shank_inertia=0.019847976910339078,
    hip_mass=0.12721546452836185,
    foot_radius=0.37888174548970743,
    slope=0.15642664356156405,
)
DEFLATE_START = np.array([0.6751483242309307, -2.3425927611601467, 0.91296666470891])


def test_deflation_rescues_a_walker_whose_newton_finds_a_non_gait():
    from jaxwalk._arguments import SolveOptions, canonical_model
    from jaxwalk._gait import newton, verify_gait

    model = canonical_model(DEFLATE)
    # Plain Newton (attempt 0) converges, to a root that is not a gait.
    opts = SolveOptions(1, 1e-10, 40, jw.Integrator())
    out = newton(model, jnp.asarray(DEFLATE_START), opts)
    x = out.x
    assert out.result == optx.RESULTS.successful
    residual = jnp.max(jnp.abs(out.image - x))
    code, _ = verify_gait(model, x, out.records, residual, 1e-10, 1)
    assert code == jw.RESULTS.lies_down and float(x[0]) > 1.2
    g = jw.find_gait(DEFLATE, DEFLATE_START)
    assert g.strategy == jw.Found.DEFLATED
    # SciPy's gait (benchmarks/scipy_baseline.py, hybr from the same start).
    np.testing.assert_allclose(
        g.state, [1.06777083, -4.67087844, 1.70961874], atol=1e-7
    )
    # The multipliers come from the stride map's Jacobian, not the deflated one:
    # the same as Newton started at the gait itself (no deflation there).
    again = jw.find_gait(DEFLATE, g.state, strategy="newton")
    assert again.strategy == jw.Found.GUESS
    np.testing.assert_allclose(
        np.sort_complex(g.multipliers), np.sort_complex(again.multipliers), atol=1e-8
    )


#: Draws 83 and 496 of benchmarks/find_rate.py (seed 1), and two of seed 2: plain
#: Newton converges to a root that is not a gait; the deflated solves in the small
#: trust region (83: p = 1; 496: p = 2 and the restart from its end) or from
#: beside the root reach SciPy's gait (hybr from the same start).
RETRIED = {
    83: (
        dict(
            thigh_mass=8.839166680473491,
            thigh_length=0.3123593875595456,
            thigh_com=0.1400972155388669,
            thigh_inertia=0.10331577865124518,
            shank_mass=2.4637420018706813,
            shank_length=0.3655775650137162,
            shank_com=0.17900105545365577,
            shank_inertia=0.02488835164903699,
            hip_mass=4.968146564691839,
            foot_radius=0.4045376412705491,
            slope=0.1467090794077066,
        ),
        [0.581393035136898, -2.0680111030369903, 0.9051219280939435],
        [1.0743241417868103, -4.081149333646228, 0.9847743298445635],
        jw.Found.CAUTIOUS,
    ),
    496: (
        dict(
            thigh_mass=9.353734171189211,
            thigh_length=0.326974496476768,
            thigh_com=0.24073912678523549,
            thigh_inertia=0.09685647673072907,
            shank_mass=2.631932378929007,
            shank_length=0.3324195136310825,
            shank_com=0.1623067441795971,
            shank_inertia=0.01908240098600498,
            hip_mass=0.0,
            foot_radius=0.3431672919702102,
            slope=0.1943913442626959,
        ),
        [0.6992582210557857, -2.2795908404569403, 1.3173801733256794],
        [1.1439198331763107, -5.521001051778368, 2.857199022466169],
        jw.Found.CAUTIOUS,
    ),
    # Seed 2, draw 356: the deflated solve in the small *scaled* trust region
    # (MINPACK's variable scaling) ends near SciPy's gait; the restart from its end
    # converges there (`Found.DEFLATED`, a restart from the guess's retries).
    "s2-356": (
        dict(
            thigh_mass=6.8698401012324055,
            thigh_length=0.3670439252002887,
            thigh_com=0.15838982143202576,
            thigh_inertia=0.12982578215025622,
            shank_mass=2.864355417848657,
            shank_length=0.30969311912404696,
            shank_com=0.17625570901598867,
            shank_inertia=0.01564558072902673,
            hip_mass=3.5164783962381962,
            foot_radius=0.33427397644728457,
            slope=0.2161509498127834,
        ),
        [0.8069214948866991, -2.754280573059734, 1.745543497045781],
        [0.9541763696461186, -3.4529385707021287, 0.5081620702286023],
        jw.Found.DEFLATED,
    ),
    # Seed 2, draw 435: every retry from the guess fails; deflated Newton started
    # just beside the non-gait root (below it in q1) reaches SciPy's gait (`Found.BESIDE_ROOT`).
    "s2-435": (
        dict(
            thigh_mass=7.5099903587989525,
            thigh_length=0.5250651186238771,
            thigh_com=0.21295322795354435,
            thigh_inertia=0.1323956053409921,
            shank_mass=2.923639715040909,
            shank_length=0.36492743839971714,
            shank_com=0.17146122212770573,
            shank_inertia=0.016716265443628687,
            hip_mass=1.3176781852653279,
            foot_radius=0.3916115827605183,
            slope=0.1660813857857678,
        ),
        [0.5854139107044165, -2.098990009330952, 0.9604825744536364],
        [0.7155425310013754, -2.5694244147502925, 0.05651645922300857],
        jw.Found.BESIDE_ROOT,
    ),
    # Seed 1, draw 150: the retries up to the ones beside the root fail; p = 2 in
    # a small region again, restarted in the default one, reaches SciPy's gait.
    "s1-150": (
        dict(
            thigh_mass=6.907384099597149,
            thigh_length=0.44605535520287964,
            thigh_com=0.13602969466845913,
            thigh_inertia=0.07981688832845123,
            shank_mass=2.047204329857266,
            shank_length=0.2502126177537207,
            shank_com=0.12311136978660196,
            shank_inertia=0.01914079190523909,
            hip_mass=2.2994908809446035,
            foot_radius=0.3799329791387753,
            slope=0.22866578600351586,
        ),
        [0.8731578149400833, -2.646173525012722, 1.7120193885199175],
        [1.1278368200253734, -4.077129689843183, 1.1687677005772774],
        jw.Found.DEFLATED,
    ),
    # Seed 3, draw 88: Newton from the guess does not converge; in the small
    # scaled region it converges to a root that is not a gait, and deflated Newton
    # from the guess away from that root reaches SciPy's gait.
    "s3-88": (
        dict(
            thigh_mass=5.646410674803618,
            thigh_length=0.4139543019552939,
            thigh_com=0.25120411289180955,
            thigh_inertia=0.12474969180470835,
            shank_mass=1.8396205117497004,
            shank_length=0.258424453765739,
            shank_com=0.14453200701789096,
            shank_inertia=0.022321736556545704,
            hip_mass=2.2613367397906665,
            foot_radius=0.3711290451652423,
            slope=0.12788283532839165,
        ),
        [0.5329385556993996, -1.9500655903527018, 0.7053347371707864],
        [1.007032393433089, -3.590015143575518, 0.08275229884031832],
        jw.Found.DEFLATED,
    ),
}

#: Seed 2, draw 401: every deflated retry fails; plain Newton from the guess in a
#: small scaled region reaches a gait (SciPy's hybr converged to a root that is
#: not one, from which jaxwalk's retries reach the same gait).
SECOND_GAIT = dict(
    thigh_mass=8.01529207095387,
    thigh_length=0.44918930479869246,
    thigh_com=0.20443987838298,
    thigh_inertia=0.09192827806199041,
    shank_mass=2.3912315073958132,
    shank_length=0.2494315181452256,
    shank_com=0.1745193370729413,
    shank_inertia=0.02338245968018054,
    hip_mass=3.9536354140076186,
    foot_radius=0.35647675723902067,
    slope=0.21633709165202816,
)
SECOND_GAIT_START = [0.7485465088527512, -2.428912617245108, 1.7062753184911639]
SECOND_GAIT_SCIPY = [1.2736834406275543, -3.3952583128249176, 1.4501902773386963]


@pytest.mark.parametrize("draw", list(RETRIED))
def test_retries_from_the_guess_reach_scipys_gait(draw):
    fields, start, scipy_state, code = RETRIED[draw]
    model = jw.KneedWalker(**fields)
    g = jw.find_gait(model, np.array(start))
    assert g.strategy == code, jw.STRATEGY_NAMES[int(g.strategy)]
    np.testing.assert_allclose(g.state, scipy_state, atol=1e-7)


def test_the_last_retry_keeps_to_a_gait_near_the_guess():
    model = jw.KneedWalker(**SECOND_GAIT)
    g = jw.find_gait(model, np.array(SECOND_GAIT_START))
    assert g.strategy == jw.Found.SMALL_REGION, jw.STRATEGY_NAMES[int(g.strategy)]
    # The released walker's stride returns the state.
    again = jw.simulate(model, g.state, steps=1, samples=2)
    np.testing.assert_allclose(again.final_state, g.state, atol=1e-9)
    # SciPy's root is not a gait (the swing foot under the ground at knee lock);
    # the retries from it reach the same gait.
    root = jw.find_gait(
        model, np.array(SECOND_GAIT_SCIPY), strategy="newton", throw=False
    )
    assert root.result == jw.RESULTS.foot_below_ground_at_knee_lock
    from_root = jw.find_gait(model, np.array(SECOND_GAIT_SCIPY))
    np.testing.assert_allclose(from_root.state, g.state, atol=1e-7)


def test_homotopy_rescues_a_walker_newton_cannot_reach(gbt):
    from jaxwalk._arguments import SolveOptions, canonical_model
    from jaxwalk._gait import newton, verify_gait

    # Plain Newton from the start ends at a root whose swing foot is under ground.
    model = canonical_model(HARD)
    opts = SolveOptions(1, 1e-10, 40, jw.Integrator())
    out = newton(model, jnp.asarray(HARD_START), opts)
    residual = jnp.max(jnp.abs(out.image - out.x))
    code, _ = verify_gait(model, out.x, out.records, residual, 1e-10, 1)
    n = out.strides
    assert code == jw.RESULTS.foot_below_ground_at_knee_lock
    g = jw.find_gait(HARD, HARD_START, strategy="homotopy")
    assert bool(g.ok) and g.strategy == jw.Found.HOMOTOPY
    assert int(g.strides) > int(n)
    # (The retries from the guess, first in "auto", reach the same gait.)
    retried = jw.find_gait(HARD, HARD_START)
    assert retried.strategy in (jw.Found.DEFLATED, jw.Found.CAUTIOUS)
    np.testing.assert_allclose(retried.state, g.state, atol=1e-8)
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
    # With the limit lifted, the fixed point is there, at the leg's 89.7°. (The
    # limit is an argument of the gait program: nothing is compiled again.)
    from jaxwalk import _cache

    before = dict(_cache.COUNTS)
    lax = jw.Integrator(max_contact_angle=np.pi / 2)
    g = jw.find_gait(LYING, integrator=lax)
    assert _cache.COUNTS == before
    assert 1.5 < float(g.foot_arc) < np.pi / 2
    assert float(g.speed) > 2.3  # 2.385 m/s from a 0.70 m leg
    # The reported arc and lowest hip are the geometry of that state: the stance
    # leg at ±foot_arc puts the hip at r + (L - r) cos(foot_arc) above the slope.
    r, L = float(LYING.foot_radius), float(LYING.length())
    assert abs(float(g.foot_arc) - abs(float(g.state[0]))) < 1e-12
    hip = r + (L - r) * np.cos(float(g.foot_arc))
    assert abs(float(g.min_hip_height) - hip) < 1e-12


def test_gbt_gait_reports_its_foot_arc(gbt, gbt_gait, gbt_film):
    # Against a dense simulation (the film: 6 steps from the gait, 30 samples per
    # phase, ends included): the largest |q1| over the steps, and the lowest hip
    # above the slope, agree with the reported extremes.
    sim = gbt_film
    q1 = np.asarray(sim.q)[..., 0]
    # World (X forward, Y up) back to the slope frame: y = X sin γ + Y cos γ.
    hip = np.asarray(sim.points["hip"])
    g = float(gbt.slope)
    hip_y = hip[..., 0] * np.sin(g) + hip[..., 1] * np.cos(g)
    assert abs(np.nanmax(np.abs(q1)) - float(gbt_gait.foot_arc)) < 1e-6
    assert abs(np.nanmin(hip_y) - float(gbt_gait.min_hip_height)) < 1e-6


def test_batched_hard_and_easy_walkers_give_per_point_strategies(gbt):
    # Under vmap: the easy GB/T walker (Newton), the hard one (a retry), the one
    # lying down (a code) and one with a negative hip mass: no exception, a
    # strategy and a code per point. Inside vmap the parameter rules cannot raise:
    # the broken one is `invalid_parameters` although its stride is nearly the
    # GB/T walker's and Newton converges (a broken rule is the first thing to
    # report), never a silent success, and the valid points are unaffected.
    # (`tree_at` builds it without `__check_init__`'s refusal.)
    broken = eqx.tree_at(lambda m: m.hip_mass, gbt, -0.01)
    models = [gbt, HARD, LYING, broken]
    starts = [
        np.asarray(gbt.default_guess()),
        HARD_START,
        np.asarray(LYING.default_guess()),
        np.asarray(gbt.default_guess()),
    ]
    stacked = jax.tree_util.tree_map(lambda *xs: jnp.stack(xs), *models)

    def one(m, x):
        return jw.find_gait(m, x, throw=False)

    gaits = jax.vmap(one)(stacked, jnp.asarray(np.stack(starts)))
    assert np.asarray(gaits.ok).tolist() == [True, True, False, False]
    assert bool((gaits.result == jw.RESULTS.lies_down)[2])
    assert bool((gaits.result == jw.RESULTS.invalid_parameters)[3])
    assert np.isnan(float(gaits.speed[3])) and np.isfinite(float(gaits.speed[0]))
    single = jw.find_gait(HARD, HARD_START)
    # The hard walker needs a retry (not plain Newton); each point its own.
    assert single.strategy in (jw.Found.DEFLATED, jw.Found.CAUTIOUS)
    assert np.asarray(gaits.strategy)[:2].tolist() == [jw.Found.GUESS, single.strategy]
    np.testing.assert_allclose(gaits.state[1], single.state, atol=1e-8)


def test_unknown_strategy_is_refused(gbt):
    with pytest.raises(ValueError, match="unknown strategy .bisect."):
        jw.find_gait(gbt, strategy="bisect")


def test_walk_strategy_returns_the_attractor_the_walker_settles_on(gbt):
    # GB/T at slope 0.19, past the period doubling (0.1843): the period-1 gait is
    # unstable (ρ = 1.26). Released at the default guess the walker settles within
    # 40 steps on a stable period-2 gait: strategy="walk" returns that gait.
    model = dataclasses.replace(gbt, slope=0.19)
    p1 = jw.find_gait(model)
    assert p1.period == 1 and not bool(p1.stable)
    g = jw.find_gait(model, strategy="walk")
    assert g.period == 2 and bool(g.stable) and g.strategy == jw.Found.WALK_PERIOD
    assert jw.STRATEGY_NAMES[int(g.strategy)] == "the period-k attractor of a walk"
    # Independent: the plain walk alternates between the gait's two states.
    w = jw.walk(model, np.asarray(model.default_guess()), steps=40, transient=20)
    assert int(w.period) == 2
    last = np.asarray(w.sections)[-2:]
    assert np.min(np.max(np.abs(last - np.asarray(g.state)), axis=1)) < 1e-6
    # ... and P²(x) = x by simulation, one step at a time.
    one = jw.simulate(model, g.state, steps=1, samples=2)
    two = jw.simulate(model, one.final_state, steps=1, samples=2)
    assert np.max(np.abs(np.asarray(one.final_state) - np.asarray(g.state))) > 0.05
    np.testing.assert_allclose(two.final_state, g.state, atol=1e-9)


def test_walk_strategy_finds_the_stable_gait_where_newton_finds_another(gbt):
    # GB/T at slope 0.13 has two period-1 gaits. From this start Newton converges
    # to the fast unstable one; the released walker walks into the stable one.
    model = dataclasses.replace(gbt, slope=0.13)
    start = np.array([0.607508, -2.597013, 0.131208])
    fast = jw.find_gait(model, start, strategy="newton")
    assert abs(float(fast.speed) - 1.45496) < 1e-4 and not bool(fast.stable)
    g = jw.find_gait(model, start, strategy="walk")
    assert g.strategy == jw.Found.WALK and bool(g.stable) and g.period == 1
    # The same gait as Newton from the preset's default guess.
    ref = jw.find_gait(model)
    np.testing.assert_allclose(g.state, ref.state, atol=1e-8)
    assert int(g.strides) > WALK_STEPS  # the walk's steps are counted


def test_sensitivity_goes_through_the_same_strategies():
    # Garcia's simplest walker at γ = 0.016, past its period doubling: released
    # near the unstable period-1 gait, the walker settles on period 2, and
    # `sensitivity(strategy="walk")` differentiates that gait.
    model = jw.SimplestWalker(0.016)
    start = jw.release_state(jw.find_gait(model), 1e-2)
    sens = jw.sensitivity(model, guess=start, strategy="walk")
    assert sens.gait.period == 2 and sens.gait.strategy == jw.Found.WALK_PERIOD
    fd = field_derivative(
        lambda m: jw.find_gait(m, sens.gait, period=2).speed, model, "slope", 1e-4
    )
    assert abs(float(sens.gradient.slope) - fd) <= 1e-5 * max(abs(fd), 1e-2)
