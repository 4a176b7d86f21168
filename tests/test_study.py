"""Sweeps, walks, continuation and bifurcation diagrams (issue 4)."""

import dataclasses
import types

import jax
import numpy as np
import pytest

import jaxwalk as jw

# GB/T sweep: walking points, a foot below ground at knee lock (r = 0.40 m > the
# 0.344 m shank) and a rejected radius (0.9 m > the 0.78 m leg).
RADII = [0.30, 0.312728, 0.33, 0.40, 0.9]
SLOPES = [0.20, 0.21]


@pytest.fixture(scope="module")
def gbt_sweep(gbt):
    return jw.sweep(gbt, foot_radius=RADII, slope=SLOPES, gradients=("speed",))


@pytest.fixture(scope="module")
def garcia_branch():
    return jw.continuation(jw.SimplestWalker(0.009), "slope", stop=0.0165, ds_max=0.2)


def test_sweep_returns_every_point_with_a_code(gbt_sweep):
    s = gbt_sweep
    assert s.shape == (5, 2)
    ok = s.ok
    assert ok[:3].all()
    assert (np.asarray(s.gait.strategy)[:3] == jw.Found.GUESS).all()  # warm-started
    # Never NaN with success, always NaN with failure.
    assert np.isfinite(np.asarray(s.gait.speed)[ok]).all()
    assert np.isnan(np.asarray(s.gait.speed)[~ok]).all()
    below = s.gait.result == jw.RESULTS.foot_below_ground_at_knee_lock
    assert np.asarray(below)[3].all()
    assert np.asarray(s.gait.result == jw.RESULTS.invalid_parameters)[4].all()
    msgs = np.asarray(s.messages()).reshape(5, 2)
    assert all(
        "foot_radius" in m and "thigh_length + shank_length" in m for m in msgs[4]
    )


@pytest.mark.smoke
def test_sweep_auto_strategy_may_leave_the_family(gbt, gbt_gait):
    # The sweep's default ("nearby") follows the gait family from point to point:
    # at r = 0.40 m it ends (above). With strategy="auto" the retries from the
    # guess find another gait there: fast, a saddle (|λ| ≈ 7), and marked so.
    s = jw.sweep(gbt, foot_radius=[0.40], guess=gbt_gait, strategy="auto")
    assert s.ok.all() and np.asarray(s.gait.strategy)[0] in (
        jw.Found.DEFLATED,
        jw.Found.CAUTIOUS,
    )
    assert float(s.gait.speed[0]) > 2.3 and float(s.gait.spectral_radius[0]) > 5


def test_sweep_equals_find_gait_point_by_point(gbt, gbt_sweep, gbt_gait):
    s = gbt_sweep
    for i, r in enumerate(RADII[:3]):
        for j, gamma in enumerate(SLOPES):
            model = dataclasses.replace(gbt, foot_radius=r, slope=gamma)
            g = jw.find_gait(model, gbt_gait)
            np.testing.assert_allclose(s.gait.state[i, j], g.state, rtol=0, atol=1e-9)
            np.testing.assert_allclose(s.gait.speed[i, j], g.speed, rtol=1e-10)
            np.testing.assert_allclose(
                s.gait.multipliers[i, j], g.multipliers, rtol=0, atol=1e-7
            )


def test_sweep_gradients_equal_sensitivity(gbt, gbt_sweep, gbt_gait):
    s = gbt_sweep
    model = dataclasses.replace(gbt, foot_radius=0.33, slope=0.21)
    sens = jw.sensitivity(model, guess=gbt_gait)
    for name in ("foot_radius", "slope", "thigh_length", "shank_mass"):
        np.testing.assert_allclose(
            getattr(s.gradients["speed"], name)[2, 1],
            getattr(sens.gradient, name),
            rtol=1e-7,
        )
    assert np.isnan(s.gradients["speed"].foot_radius[3:]).all()


def test_sweep_table_and_csv(gbt_sweep, tmp_path):
    df = gbt_sweep.to_dataframe()
    assert len(df) == 10
    assert {"foot_radius [m]", "slope [rad]", "speed [m/s]", "stable", "result"} <= set(
        df.columns
    )
    assert "d_speed/d_foot_radius" in df.columns
    assert "elasticity_speed_foot_radius" in df.columns
    np.testing.assert_allclose(df["foot_radius [m]"].to_numpy()[::2], RADII)
    path = tmp_path / "sweep.csv"
    gbt_sweep.to_csv(path)
    assert path.read_text().startswith("foot_radius [m],slope [rad]")
    with pytest.raises(FileExistsError, match="force"):
        gbt_sweep.to_csv(path)
    gbt_sweep.to_csv(path, force=True)


def test_sweep_bad_input(gbt):
    with pytest.raises(ValueError, match="no field 'foot_size'.*derived axes"):
        jw.sweep(gbt, foot_size=[0.3])
    with pytest.raises(ValueError, match="at least one axis"):
        jw.sweep(gbt)
    with pytest.raises(TypeError, match="jaxwalk.axes"):
        jw.sweep(gbt, [0.3, 0.31])
    with pytest.raises(ValueError, match="devices"):
        jw.sweep(gbt, slope=[0.2], devices=64)
    with pytest.raises(ValueError, match="unknown gradient output"):
        jw.sweep(gbt, slope=[0.2], gradients=("sped",))
    # A value twice (the warm starts extrapolate along the axis: 0/0 there).
    with pytest.raises(ValueError, match="'slope' has the value 0.2 more than once"):
        jw.sweep(gbt, slope=[0.19, 0.2, 0.2])
    with pytest.raises(ValueError, match="'leg_length' has the value"):
        jw.axes.leg_length([0.8, 0.8])


# ------------------------------------------------------------------ derived axes
def test_derived_axes_keep_the_body_consistent(gbt):
    leg = float(gbt.thigh_length + gbt.shank_length)
    a = jw.axes.shank_length([0.45]).apply(gbt, 0.45)
    assert float(a.thigh_length) == float(gbt.thigh_length)
    np.testing.assert_allclose(
        a.shank_com / a.shank_length, gbt.shank_com / gbt.shank_length
    )
    np.testing.assert_allclose(
        a.shank_inertia, gbt.shank_inertia * (0.45 / gbt.shank_length) ** 2
    )
    b = jw.axes.shank_length([0.45], keep="leg").apply(gbt, 0.45)
    np.testing.assert_allclose(b.thigh_length + b.shank_length, leg)
    c = jw.axes.shank_ratio([0.5]).apply(gbt, 0.5)
    np.testing.assert_allclose(c.shank_length, 0.5 * leg)
    np.testing.assert_allclose(c.thigh_length, 0.5 * leg)
    d = jw.axes.leg_length([0.9]).apply(gbt, 0.9)
    s = 0.9 / leg
    np.testing.assert_allclose(d.thigh_length + d.shank_length, 0.9)
    np.testing.assert_allclose(d.thigh_inertia, gbt.thigh_inertia * s**2)
    np.testing.assert_allclose(d.thigh_mass, gbt.thigh_mass)
    assert float(d.foot_radius) == float(gbt.foot_radius)
    e = jw.axes.leg_length([0.9], scale_foot=True).apply(gbt, 0.9)
    np.testing.assert_allclose(e.foot_radius, gbt.foot_radius * s)
    with pytest.raises(ValueError, match="KneedWalker"):
        jw.axes.shank_ratio([0.5]).apply(jw.CompassWalker(), 0.5)


def test_foot_radius_fraction_applies_after_leg_scaling(gbt):
    from jaxwalk._sweep._scheduler import _build

    axes = (jw.axes.foot_radius_fraction([0.4]), jw.axes.leg_length([0.9]))
    m, errors = _build(gbt, axes, (1, 1))
    assert errors == [""]
    np.testing.assert_allclose(m.foot_radius, [0.36])


def test_each_axis_measures_what_it_applies(gbt):
    # `axes.measure` asks the axis (`Axis.read`, the inverse of `apply`): a walker
    # changed to a value along an axis measures that value on the axis, to
    # round-off, and an axis the walker has not got is refused.
    from jaxwalk._axes import DERIVED

    for name, make in {**DERIVED, "shank_length": jw.axes.shank_length}.items():
        value = 1.05 * jw.axes.measure(gbt, name)
        axis = make([value])
        assert axis.measure(axis.apply(gbt, value)) == pytest.approx(value, rel=1e-12)
    assert jw.axes.measure(gbt, "slope") == float(gbt.slope)
    with pytest.raises(ValueError, match="thigh and a shank"):
        jw.axes.measure(jw.CompassWalker(), "shank_ratio")


def test_grid_of_fields_is_built_as_one_walker_by_walker(gbt):
    """The vectorised build of field axes (rules checked as arrays) gives the
    walkers and the rejection messages that building them one by one does."""
    from jaxwalk._batch import stack_models
    from jaxwalk._sweep._scheduler import _build

    axes = (
        jw.axes.field("slope", [0.2, 2.0, -1.6]),
        jw.axes.field("thigh_com", [0.1, -1.0]),
    )
    stacked, errors = _build(gbt, axes, (3, 2))
    one_by_one, expected = [], []
    for s in (0.2, 2.0, -1.6):
        for c in (0.1, -1.0):
            try:
                one_by_one.append(dataclasses.replace(gbt, slope=s, thigh_com=c))
                expected.append("")
            except ValueError as e:
                one_by_one.append(gbt)
                expected.append(f"{jw.RESULTS[jw.RESULTS.invalid_parameters]} {e}")
    assert errors == expected
    assert sum(e == "" for e in errors) == 1
    for a, b in zip(
        jax.tree_util.tree_leaves(stacked),
        jax.tree_util.tree_leaves(stack_models(one_by_one)),
        strict=True,
    ):
        np.testing.assert_array_equal(a, b)


# ------------------------------------------------------------------ walks
def test_walk_classifies_period_1_and_period_2(garcia_gait, garcia_branch):
    w = jw.walk(jw.SimplestWalker(0.009), garcia_gait, steps=200)
    assert w.kind() == "period-1"
    # The walk's default integrator (`jw.WALKING`, Tsit5 at 1e-9) is not the one
    # `find_gait` solves with: its attractor lies within the 1e-8 it states, its
    # speed within 4e-10 (3e-9 relative on this walker's ~0.1 units).
    np.testing.assert_allclose(w.sections[-1], garcia_gait.state, rtol=0, atol=1e-8)
    np.testing.assert_allclose(w.mean_speed, garcia_gait.speed, rtol=1e-8)
    pd = garcia_branch.special[0]
    m2, g2 = jw.switch_branch(garcia_branch, pd)
    w2 = jw.walk(m2, g2, steps=200)
    assert w2.kind() == "period-2"
    np.testing.assert_allclose(w2.mean_speed, g2.speed, rtol=1e-8)


def test_walks_of_other_lengths_share_one_program(garcia_gait):
    """The step count, the transient and the tolerance are arguments of the walk's
    program: walks of 150 and 200 steps (one 512-step buffer) run one compiled
    program, and the shorter is the longer's first steps, to the bit."""
    from jaxwalk import _cache

    long = jw.walk(jw.SimplestWalker(0.009), garcia_gait, steps=200)
    before = dict(_cache.COUNTS)
    short = jw.walk(
        jw.SimplestWalker(0.009), garcia_gait, steps=150, transient=50, tol=1e-6
    )
    assert _cache.COUNTS == before  # neither compiled nor loaded: already in memory
    assert short.sections.shape == (150, 3) and short.alive.shape == (150,)
    np.testing.assert_array_equal(short.sections, long.sections[:150])
    np.testing.assert_array_equal(short.step_time, long.step_time[:150])
    assert int(short.steps_walked) == 150 and short.kind() == "period-1"
    # Its own transient: the mean over steps 50-149, not the longer walk's 100-199.
    kept = slice(50, 150)
    v = np.sum(np.asarray(long.step_length)[kept]) / np.sum(
        np.asarray(long.step_time)[kept]
    )
    assert abs(float(short.mean_speed) - v * float(np.cos(0.009))) < 1e-12


def test_garcia_bifurcation_landmarks():
    """Garcia et al. (1998): stable period-1 for small slopes, period doubling near
    0.015, a cascade to chaos near 0.0184-0.0189, falls above about 0.019."""
    values = [0.010, 0.0125, 0.0149, 0.0153, 0.0165, 0.0177, 0.0186, 0.0188, 0.0193]
    b = jw.bifurcation(
        jw.SimplestWalker(0.009), "slope", values, steps=600, transient=400
    )
    kinds = b.kinds()
    assert kinds[:3] == ["period-1"] * 3
    assert kinds[3] == "period-2"  # just past the doubling at 0.01509
    assert kinds[4] == "period-2"
    assert kinds[5] == "period-4"
    assert kinds[6].startswith("aperiodic") and kinds[7].startswith("aperiodic")
    assert kinds[8].startswith("fell")
    stable = np.asarray(b.branch.gait.stable)
    assert stable[:3].all() and not stable[3:].any()
    x, y = b.visited("step_time")
    assert len(np.unique(np.round(y[x == 0.0186], 9))) > 50  # many distinct steps
    assert "period-1 gait: stable" in str(b)


# ------------------------------------------------------------------ continuation
def test_continuation_period_doubling_matches_brute_force(garcia_branch):
    pds = garcia_branch.period_doublings()
    assert len(pds) == 1
    # Brute force: a 1e-4 scan of the smallest real multiplier through -1.
    grid = np.round(np.arange(0.0146, 0.01561, 1e-4), 6)
    scan = jw.sweep(jw.SimplestWalker(0.0146), slope=grid)
    assert scan.ok.all()
    lam = np.min(np.real(np.asarray(scan.gait.multipliers)), axis=1)
    k = np.flatnonzero((lam[:-1] + 1) * (lam[1:] + 1) < 0)
    assert len(k) == 1
    assert grid[k[0]] <= pds[0] <= grid[k[0] + 1]
    pd = garcia_branch.special[0]
    np.testing.assert_allclose(np.min(np.real(pd.multipliers)), -1.0, atol=1e-6)


def test_period_2_branch_doubles_again(garcia_branch):
    m2, g2 = jw.switch_branch(garcia_branch, garcia_branch.special[0])
    b2 = jw.continuation(m2, "slope", stop=0.0180, guess=g2, period=2, ds=0.02)
    (pd4,) = b2.period_doublings()
    # The walk above sees period 2 at 0.0165 and period 4 at 0.0177.
    assert 0.0165 < pd4 < 0.0177
    assert b2.stable[0] and not b2.stable[-1]


def test_continuation_bad_input(garcia_gait):
    with pytest.raises(ValueError, match="no field 'slop'"):
        jw.continuation(jw.SimplestWalker(0.009), "slop", stop=0.01)
    # A derived axis starts at the walker's own value (`axes.measure`), and one the
    # walker does not have is refused before anything runs.
    gbt = jw.presets.gb_female()
    assert jw.axes.measure(gbt, "leg_length") == float(
        gbt.thigh_length + gbt.shank_length
    )
    assert jw.axes.measure(gbt, "foot_radius_fraction") == pytest.approx(0.4)
    with pytest.raises(ValueError, match="thigh and a shank"):
        jw.continuation(jw.SimplestWalker(0.009), "shank_ratio", stop=0.5)
    with pytest.raises(ValueError, match="no field 'knee'"):
        jw.axes.measure(gbt, "knee")


def test_gbt_fold_matches_brute_force(gbt):
    """The GB/T period-1 branch in slope: a period doubling near 0.1843 (stable
    below it) and a fold near 0.1230 (the branch turns back to the faster gait).
    A 1e-4 brute-force scan across the fold finds gaits exactly above it."""
    b = jw.continuation(gbt, "slope", stop=0.11, ds_max=0.3, max_points=30)
    (fold,) = b.folds()
    pd = b.period_doublings()[0]
    assert 0.1835 < pd < 0.1850 and 0.1225 < fold < 0.1235
    point = b.special[[p.kind for p in b.special].index("fold")]
    idx = np.arange(len(b.values))
    before = idx <= point.index  # the first pass, down to the fold
    between = (b.values > fold + 1e-3) & (b.values < pd - 1e-3)
    assert between[before].any() and b.stable[before & between].all()
    assert not b.stable[before & (b.values > pd + 1e-3)].any()
    assert not b.stable[~before].any()  # the second gait beyond the fold
    grid = np.round(np.arange(0.1226, 0.12345, 1e-4), 6)
    top = dataclasses.replace(gbt, slope=float(grid[-1]))
    scan = jw.sweep(top, guess=point.state, slope=grid)
    ok = scan.ok
    assert ok[-1] and not ok[0]
    k = np.flatnonzero(ok)[0]
    assert ok[k:].all()
    assert grid[k - 1] <= fold <= grid[k]
    # A continuation in another field of the walker runs the same compiled
    # programs (the field is an argument, `program_apply`): no compile, no load.
    from jaxwalk import _cache

    counts = dict(_cache.COUNTS)
    r = jw.continuation(gbt, "foot_radius", stop=0.33, ds_max=0.3, max_points=3)
    assert _cache.COUNTS == counts
    assert r.parameter == "foot_radius" and len(r.values) >= 2
    assert r.values[-1] > r.values[0] and np.isfinite(r.speed).all()


def test_sweep_stability_gradient_equals_sensitivity(gbt, gbt_gait):
    # The GB/T walker (the programs test_sensitivity and gbt_sweep compile).
    s = jw.sweep(
        gbt,
        slope=[0.19, 0.20, 0.21],
        guess=gbt_gait,
        gradients=("speed", "spectral_radius"),
    )
    assert s.ok.all()
    ref = jw.sensitivity(gbt, "spectral_radius", guess=gbt_gait)
    for name in ("slope", "foot_radius", "shank_length"):
        np.testing.assert_allclose(
            getattr(s.gradients["spectral_radius"], name)[1],
            getattr(ref.gradient, name),
            rtol=1e-7,
        )
    assert "d_spectral_radius/d_slope" in s.to_dataframe().columns


def test_walk_progress_bar_reports_steps(capsys, garcia_gait):
    quiet = jw.walk(jw.SimplestWalker(0.009), garcia_gait, steps=200)
    loud = jw.walk(jw.SimplestWalker(0.009), garcia_gait, steps=200, progress=True)
    err = capsys.readouterr().err
    assert "/200" in err and "step" in err
    assert loud.kind() == quiet.kind() == "period-1"
    np.testing.assert_array_equal(loud.sections, quiet.sections)


def test_progress_bar_only_where_one_is_shown(monkeypatch):
    # `progress=None` shows a bar on a terminal only; elsewhere (a notebook kernel,
    # pytest's captured stderr) there is no bar object at all, so `tqdm.auto` is not
    # imported (in a kernel without ipywidgets its import prints a warning).
    from jaxwalk._batch import progress_bar

    assert progress_bar(None, 5, desc="walk", unit="step") is None
    assert progress_bar(False, 5, desc="walk", unit="step") is None
    bar = progress_bar(True, 5, desc="walk", unit="step")
    assert bar.total == 5 and not bar.disable
    bar.close()
    monkeypatch.setenv("JAXWALK_NO_PROGRESS", "1")
    assert progress_bar(True, 5, desc="walk", unit="step") is None


def test_locating_a_bifurcation_keeps_only_corrected_points(monkeypatch):
    # The secant along the arc re-corrects each trial point onto the branch; a trial
    # whose correction fails (twice: at the secant point, then the bisection point)
    # is not a branch point, and must not be reported as the bifurcation. (Fakes for
    # the engine's corrector: a test function f = parameter - 0.3 on a straight
    # branch.)
    from jaxwalk import _continuation as c
    from jaxwalk._arclength import Point

    def fake(y, converged=True):
        y = np.asarray(y, dtype=float)
        record = c.GaitRecord(
            multipliers=np.zeros(3),
            tests=np.full(3, y[3] - 0.3),
            speed=np.nan,
            step_time=np.nan,
            result=jw.RESULTS.successful,
        )
        return Point(y, converged, 1, np.zeros((3, 4)), record)

    corrected = lambda problem, y, t: fake(y)  # noqa: E731
    monkeypatch.setattr(c, "correct", corrected)
    y, y_end, t = np.zeros(4), np.array([0.0, 0.0, 0.0, 1.0]), np.eye(4)[3]
    problem = types.SimpleNamespace(scale=2.0)  # the parameter's scale

    def locate():
        return c._locate(problem, 0, fake(y), t, fake(y_end), 7)

    assert float(locate().value) == pytest.approx(0.6)  # 0.3 x scale 2
    failed = lambda problem, y, t: fake(np.full(4, np.nan), converged=False)  # noqa: E731
    monkeypatch.setattr(c, "correct", failed)
    point = locate()
    assert float(point.value) == 2.0 and np.all(np.isfinite(point.state))
