"""Basins of attraction (`basin`, `basin_fraction`): the batched slice against
brute-force single walks from the same starts, and the box fraction's interval
against SciPy's."""

import equinox as eqx
import numpy as np
import pytest

import jaxwalk as jw
from jaxwalk._basin import (
    ELSEWHERE,
    FELL,
    IN_BASIN,
)

# The GB/T walker at slope 0.15: a stable gait (ρ = 0.59).
SLOPE = 0.15


@pytest.fixture(scope="module")
def walker(gbt):
    return eqx.tree_at(lambda m: m.slope, gbt, SLOPE)


@pytest.fixture(scope="module")
def basin_slice(walker):
    return jw.basin(walker, n=7, span=0.6)


def test_basin_slice_is_the_single_walks(walker, basin_slice):
    b = basin_slice
    assert b.outcome.shape == (7, 7) and b.coordinates == (0, 1)
    np.testing.assert_allclose(b.starts[3, 3], b.gait.state)
    assert b.outcome[3, 3] == IN_BASIN  # the gait itself
    # Both a basin and its edge: some starts settle, some fall.
    assert 0 < b.fraction() < 1 and np.any(b.outcome == FELL)
    # Brute force: one plain walk per start, unbatched and 200 steps long, judged
    # by hand: it fell, or it has settled on the gait to 1e-6, or neither.
    x = np.asarray(b.gait.state)
    for i, j in [(0, 0), (0, 6), (6, 0), (6, 6), (3, 0), (1, 4), (5, 2), (2, 3)]:
        w = jw.walk(walker, b.starts[i, j], steps=200, transient=100)
        if bool(w.fell):
            want = FELL
        elif np.max(np.abs(np.asarray(w.sections[-1]) - x)) < 1e-6:
            want = IN_BASIN
        else:
            want = ELSEWHERE
        assert b.outcome[i, j] == want, (i, j)
    assert "settle on the gait" in str(b)


def test_basin_fraction_and_its_interval(walker, basin_slice):
    from scipy import stats

    p, lo, hi = jw.basin_fraction(walker, gait=basin_slice.gait, samples=48, seed=1)
    k = round(p * 48)
    ci = stats.binomtest(k, 48).proportion_ci(confidence_level=0.95, method="wilson")
    np.testing.assert_allclose([lo, hi], [ci.low, ci.high], rtol=1e-12)
    assert lo <= p <= hi and 0 < p < 1


def test_bad_requests_say_what_is_wrong(walker, basin_slice):
    g = basin_slice.gait
    with pytest.raises(ValueError, match="coordinates"):
        jw.basin(walker, gait=g, coordinates=(1, 1))
    with pytest.raises(ValueError, match="span"):
        jw.basin(walker, gait=g, span=-0.1)
    with pytest.raises(ValueError, match="n must be"):
        jw.basin(walker, gait=g, n=1)
    with pytest.raises(ValueError, match="period-1 gait"):
        jw.basin(
            walker, gait=eqx.tree_at(lambda g: g.result, g, jw.RESULTS.no_heel_strike)
        )
    with pytest.raises(ValueError, match="samples"):
        jw.basin_fraction(walker, gait=g, samples=0)


def test_cli_basin_is_the_library(basin_slice, tmp_path, capsys):
    from jaxwalk._apps._cli import main

    png = tmp_path / "basin.png"
    argv = ["basin", "--set", f"slope={SLOPE}", "--n", "7", "--span", "0.6"]
    assert main([*argv, "--json", "--plot", str(png)]) == 0
    out = __import__("json").loads(capsys.readouterr().out)
    assert out["fraction"] == basin_slice.fraction()
    np.testing.assert_array_equal(out["outcome"], basin_slice.outcome)
    assert png.stat().st_size > 0
    assert main(["basin", "--coordinates", "0"]) == 2
