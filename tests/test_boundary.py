"""Two-parameter boundaries (`bifurcation_curve`), checked against one-parameter
continuation at fixed values of the second parameter, and the test functions
against the multipliers they stand for."""

import equinox as eqx
import numpy as np
import pytest

import jaxwalk as jw
from jaxwalk._continuation import test_function as g_of  # (not a pytest test)

# The GB/T walker at slope 0.15, inside its stable window (0.1230, 0.1843).
SLOPE = 0.15


@pytest.fixture(scope="module")
def walker(gbt):
    return eqx.tree_at(lambda m: m.slope, gbt, SLOPE)


@pytest.fixture(scope="module")
def flip_curve(walker):
    """The period-doubling (flip) boundary in (slope, foot radius), from the flip
    that continuation in the slope meets at 0.1843."""
    return jw.bifurcation_curve(
        walker,
        "period_doubling",
        ("slope", "foot_radius"),
        search=0.2,
        max_points=3,
    )


def test_period_doubling_curve_matches_one_parameter_continuation(walker, flip_curve):
    c = flip_curve
    assert c.kind == "period_doubling" and c.family == "bifurcation"
    assert c.parameters == ("slope", "foot_radius")
    assert c.points.shape == (7, 2) and c.states.shape == (7, 3)
    # Along the whole curve one multiplier is -1 (from the eigenvalues, not from the
    # test function the curve solves), the others inside the unit circle.
    lam = np.sort_complex(c.multipliers)
    np.testing.assert_allclose(lam[:, 0], -1.0, atol=1e-8)
    assert np.all(np.abs(lam[:, 1:]) < 1)
    # It is a curve, not a point: both parameters move, monotonically together.
    assert np.ptp(c.points[:, 1]) > 0.01 and np.all(np.diff(c.points[:, 0]) > 0)
    # The gait at a curve point is the gait find_gait solves there (its speed,
    # multipliers and state from a second solve).
    a, b = c.points[0]
    g = jw.find_gait(
        eqx.tree_at(lambda m: (m.slope, m.foot_radius), walker, (float(a), float(b))),
        guess=c.states[0],
    )
    np.testing.assert_allclose(g.state, c.states[0], rtol=0, atol=1e-8)
    np.testing.assert_allclose(g.speed, c.speed[0], rtol=1e-9)
    np.testing.assert_allclose(g.spectral_radius, 1.0, atol=1e-7)
    # At each end's foot radius, plain continuation in the slope finds its flip at
    # the curve's slope (both located to their correctors' 1e-10).
    for a, b in c.points[[0, -1]]:
        m = eqx.tree_at(lambda m: m.foot_radius, walker, float(b))
        branch = jw.continuation(m, "slope", stop=0.2)
        (flip,) = branch.period_doublings()
        assert abs(flip - a) <= 1e-8, (b, flip, a)


def test_constraint_boundary_is_where_continuation_ends(walker):
    """The foot-arc limit (`Integrator.max_contact_angle`): past it the walker rolls
    so far along its round foot that it lies down, and the gait stops existing (a
    check, not a bifurcation). At slope 0.15 it is what ends the gaits as the foot
    radius grows."""
    c = jw.bifurcation_curve(
        walker,
        "contact_angle",
        ("foot_radius", "slope"),
        search=0.45,
        max_points=2,
    )
    assert c.family == "constraint" and c.points.shape == (5, 2)
    assert np.ptp(c.points[:, 1]) > 0.003
    for r, slope in c.points[[0, -1]]:
        m = eqx.tree_at(lambda m: m.slope, walker, float(slope))
        # One-parameter continuation in the foot radius at this slope ends there
        # (its step bisected down to ds_min = 1e-6 of the edge) ...
        branch = jw.continuation(m, "foot_radius", stop=0.45)
        assert branch.stopped.startswith("no verified gait")
        assert abs(branch.values[-1] - r) <= 1e-5 * r, (slope, branch.values[-1], r)
        # ... and just past the curve the gait fails that very check.
        past = jw.find_gait(
            eqx.tree_at(lambda m: m.foot_radius, m, float(r) * (1 + 1e-4)),
            guess=branch.states[-1],
            strategy="newton",
            throw=False,
        )
        assert past.result == jw.RESULTS.lies_down


def test_test_functions_are_the_products_of_the_multipliers():
    # det(DP - I) = Π(λ - 1), det(DP + I) = Π(λ + 1), and the
    # Neimark–Sacker function is the bialternate product Π_{i<j}(λ_i λ_j - 1).
    rng = np.random.default_rng(0)
    for _ in range(20):
        dp = rng.normal(size=(3, 3))
        lam = np.linalg.eigvals(dp)
        pairs = np.prod([lam[i] * lam[j] - 1 for i, j in ((0, 1), (0, 2), (1, 2))])
        np.testing.assert_allclose(
            float(g_of("fold", dp)), np.prod(lam - 1).real, rtol=1e-10
        )
        np.testing.assert_allclose(
            float(g_of("period_doubling", dp)),
            np.prod(1 + lam).real,
            rtol=1e-10,
        )
        np.testing.assert_allclose(
            float(g_of("neimark_sacker", dp)), pairs.real, rtol=1e-9
        )
    # Zero on a complex pair on the unit circle, whatever the third multiplier.
    c, s = np.cos(0.7), np.sin(0.7)
    v = rng.normal(size=(3, 3))
    dp = v @ np.array([[c, -s, 0], [s, c, 0], [0, 0, 0.4]]) @ np.linalg.inv(v)
    assert abs(float(g_of("neimark_sacker", dp))) < 1e-12


def test_bad_requests_say_what_is_wrong(walker):
    with pytest.raises(ValueError, match="unknown boundary kind"):
        jw.bifurcation_curve(walker, "hopf", ("slope", "foot_radius"), search=0.2)
    with pytest.raises(ValueError, match="two different names"):
        jw.bifurcation_curve(walker, "fold", ("slope", "slope"), search=0.2)
    with pytest.raises(ValueError, match="start= .* or search="):
        jw.bifurcation_curve(walker, "fold", ("slope", "foot_radius"))
    with pytest.raises(ValueError, match="no knee lock"):
        jw.bifurcation_curve(
            jw.CompassWalker(), "knee_clearance", ("slope", "hip_mass"), search=0.1
        )
    point = jw.BranchPoint(
        kind="fold",
        value=np.asarray(0.12),
        state=np.zeros(3),
        multipliers=np.ones(3),
        index=0,
    )
    with pytest.raises(ValueError, match="fold point, not a period_doubling"):
        jw.bifurcation_curve(
            walker, "period_doubling", ("slope", "foot_radius"), start=point
        )


def test_atlas_boundaries_separate_the_grid_and_plot(walker):
    slopes = np.linspace(0.11, 0.21, 6)
    radii = np.linspace(0.27, 0.35, 3)
    a = jw.atlas(walker, ("slope", slopes), ("foot_radius", radii), max_points=8)
    kinds = {c.kind for c in a.curves}
    assert {"fold", "period_doubling"} <= kinds, a
    assert a.stable.shape == (6, 3) and 0 < a.stable_fraction() < 1
    np.testing.assert_array_equal(a.stable, a.exists & (a.spectral_radius < 1))
    flip = next(c for c in a.curves if c.kind == "period_doubling")
    order = np.argsort(flip.points[:, 1])
    for j, r in enumerate(radii):
        # The grid's own last stable slope and first flip-unstable one (two
        # independent gait solves) bracket the traced flip curve at this radius.
        stable = np.flatnonzero(a.stable[:, j])
        above = stable[-1] + 1
        assert a.exists[above, j] and a.spectral_radius[above, j] > 1
        at = np.interp(r, flip.points[order, 1], flip.points[order, 0])
        assert slopes[stable[-1]] < at < slopes[above], (r, at)
    fa, fb, fv = a.fastest_stable()
    assert fv == np.nanmax(np.where(a.stable, a.speed, np.nan))
    np.testing.assert_allclose(a.base, [SLOPE, float(walker.foot_radius)])
    ax = jw.plot.atlas(a)
    assert len(ax.lines) >= len(a.curves) + 1  # each curve, and the walker's star
    import matplotlib.pyplot as plt

    plt.close(ax.figure)


def test_cli_boundary_and_atlas(flip_curve, tmp_path, capsys):
    from jaxwalk._apps._cli import main

    csv = tmp_path / "flip.csv"
    argv = ["boundary", "period_doubling", "--parameters", "slope,foot_radius"]
    argv += ["--search", "0.2", "--set", f"slope={SLOPE}", "--max-points", "1"]
    assert main([*argv, "--csv", str(csv)]) == 0
    import pandas as pd

    table = pd.read_csv(csv)
    # The same curve as the library's, its three middle points.
    np.testing.assert_allclose(
        table[["slope", "foot_radius"]].to_numpy(), flip_curve.points[2:5], rtol=1e-10
    )
    capsys.readouterr()
    argv = ["atlas", "--a", "slope=0.13:0.21:3", "--b", "foot_radius=0.29,0.33"]
    assert main([*argv, "--set", f"slope={SLOPE}", "--max-points", "2", "--json"]) == 0
    out = __import__("json").loads(capsys.readouterr().out)
    lib = jw.atlas(
        eqx.tree_at(lambda m: m.slope, jw.presets.gb_female(), SLOPE),
        ("slope", np.linspace(0.13, 0.21, 3)),
        ("foot_radius", [0.29, 0.33]),
        max_points=2,
    )
    assert out["parameters"] == ["slope", "foot_radius"]
    assert out["stable_fraction"] == lib.stable_fraction() > 0
    assert [c["kind"] for c in out["curves"]] == [c.kind for c in lib.curves]
    for got, want in zip(out["curves"], lib.curves, strict=True):
        np.testing.assert_allclose(
            [[p["slope"], p["foot_radius"]] for p in got["points"]], want.points
        )
    assert main([*argv[:2], "slope", "--b", "foot_radius=0.3:0.2:2"]) == 2
