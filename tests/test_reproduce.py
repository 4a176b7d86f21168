"""The paper's study end to end (small sizes), the correlation statistics and the
exact derivative along derived axes."""

import warnings

import equinox as eqx
import jax
import numpy as np
import pytest
import scipy.stats

import jaxwalk as jw
from jaxwalk._apps._cli import main
from jaxwalk._apps._figures import FIGURES, pearson


def test_pearson_matches_scipy():
    rng = np.random.default_rng(0)
    for n in (3, 5, 11, 40):
        x = rng.normal(size=n)
        y = 0.3 * x + rng.normal(size=n)
        r, p = pearson(x, y)
        ref = scipy.stats.pearsonr(x, y)
        np.testing.assert_allclose(r, ref.statistic, rtol=1e-12)
        np.testing.assert_allclose(p, ref.pvalue, rtol=1e-9)
    assert np.isnan(pearson([1, 2], [3, 4])[0])


def test_derivative_along_a_derived_axis_matches_finite_differences(gbt):
    """`Sweep.derivative` through whole-leg scaling with r = 0.4 × L: the chain rule
    moves every length, inertia and the radius. Central difference, h = 1e-4 m
    (truncation ~1e-8 of the speed)."""
    h, L = 1e-4, 0.8
    sw = jw.sweep(
        gbt,
        jw.axes.leg_length([L - h, L, L + h]),
        foot_radius_fraction=[0.4],
        gradients=("speed",),
    )
    assert sw.ok.all()
    v = np.asarray(sw.gait.speed)[:, 0]
    fd = (v[2] - v[0]) / (2 * h)
    # Float64 all through, whatever the caller's JAX setting (the suite enables x64
    # globally; a user need not): a float32 base walker would warn, and its fields
    # would be truncated to ~1e-7 relative, below this test's rtol.
    with jax.enable_x64(False), warnings.catch_warnings():
        warnings.simplefilter("error")
        exact_grid = sw.derivative("speed", "leg_length", base=gbt)
    exact = exact_grid[1, 0]
    np.testing.assert_allclose(exact, fd, rtol=1e-6)
    # The sweep keeps its base walker: base= is optional.
    np.testing.assert_array_equal(sw.derivative("speed", "leg_length"), exact_grid)
    with pytest.raises(ValueError, match="base="):
        eqx.tree_at(lambda s: s.base, sw, None).derivative("speed", "leg_length")
    with pytest.raises(ValueError, match="no gradients"):
        sw.derivative("slope_speed", "leg_length", base=gbt)


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    out = tmp_path_factory.mktemp("reproduce")
    code = main(
        [
            "reproduce",
            "--out",
            str(out),
            "--points",
            "3",
            "--steps",
            "40",
            "--transient",
            "20",
        ]
    )
    return code, out


def test_reproduce_writes_figures_tables_and_report(study):
    code, out = study
    assert code == 0
    for key, spec in FIGURES.items():
        png = out / f"{key}_{spec['name']}.png"
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        rows = (out / f"{key}_{spec['name']}.csv").read_text().strip().splitlines()
        assert rows[0].startswith("reading,x_name,x,")
        assert len(rows) == 1 + 2 * 3 * 3  # two readings x 3 points x 3 curves
    report = (out / "report.md").read_text()
    assert "r = 0.4 × leg = 0.312728 m" in report
    assert "UNSTABLE" in report  # the paper's nominal gait is flip-unstable
    # Under the metres reading the preset's gait family ends (swing foot under the
    # ground at knee lock); the retries find a fast saddle gait instead.
    assert "r = 0.40 m**: period-1 gait" in report
    assert "reproduced by the reading **r = 0.4 × leg**" in report
    assert "| foot_radius |" in report


def test_reproduce_refuses_to_overwrite(study):
    _, out = study
    assert main(["reproduce", "--out", str(out), "--points", "3"]) == 2
