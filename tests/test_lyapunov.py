"""The largest Lyapunov exponent of a walk (`walk(..., lyapunov=True)`): against
ln ρ of stable gaits, against finite differences of two walks along a chaotic one,
and the classification it gives an aperiodic walk."""

import equinox as eqx
import numpy as np
import pytest

import jaxwalk as jw
from jaxwalk._walk import lyapunov_exponent

# One walk shape for every tangent walk here (one compiled program).
STEPS, TRANSIENT = 120, 60


def _tangent_walk(model, state):
    return jw.walk(model, state, steps=STEPS, transient=TRANSIENT, lyapunov=True)


@pytest.fixture(scope="module")
def chaotic(gbt):
    """The GB/T walker at the paper's slope 0.2, released next to its (unstable)
    period-1 gait: aperiodic."""
    return _tangent_walk(gbt, jw.release_state(jw.find_gait(gbt)))


def test_stable_gaits_have_the_exponent_ln_rho(gbt):
    # Period 1 at slope 0.15: the dominant multipliers are a complex pair of
    # modulus ρ = 0.59; the mean stretch over 60 steps is ln ρ to within its band.
    m = eqx.tree_at(lambda m: m.slope, gbt, 0.15)
    g = jw.find_gait(m)
    w = _tangent_walk(m, jw.release_state(g))
    assert w.period == 1 and w.kind() == "period-1"
    assert w.lyapunov_band < 0.02
    assert abs(w.lyapunov - np.log(float(g.spectral_radius))) < w.lyapunov_band
    # Period 2 at slope 0.19 (past the flip): per step, half of ln ρ of the
    # two-step map. Its dominant pair rotates, so each step's stretch oscillates
    # and a 60-step mean carries a bias ~ amplitude / 60 that the batch band does
    # not see (measured 0.010 against a band of 0.008): 0.02.
    m = eqx.tree_at(lambda m: m.slope, gbt, 0.19)
    g2 = jw.find_gait(m, period=2)
    w = _tangent_walk(m, g2.state * (1 + 1e-4))
    assert w.period == 2 and g2.stable
    np.testing.assert_allclose(
        w.lyapunov, np.log(float(g2.spectral_radius)) / 2, atol=0.02
    )


def test_exponent_matches_two_nearby_walks(gbt, chaotic):
    # Along the chaotic walk, the tangent's total stretch over n steps is the log
    # growth of a small separation along the same start direction (v₀ = (1,1,1)/√3):
    # two plain walks from x ± ε v₀, a central difference. (A one-sided difference
    # carries the separation's second-order growth, an error linear in ε: 4e-3 at
    # ε = 1e-7 at one such x; the central one cancels it, leaving O(ε² e^{2λn}) and
    # the walks' integration noise: 3e-6 measured, 1e-4 asserted.)
    x = np.asarray(chaotic.sections[TRANSIENT])
    later = _tangent_walk(gbt, x)
    n, eps = 20, 1e-7
    v0 = np.ones(3) / np.sqrt(3)
    a = jw.walk(gbt, x - eps * v0, steps=40, transient=20)
    b = jw.walk(gbt, x + eps * v0, steps=40, transient=20)
    fd = np.log(np.linalg.norm(b.sections[n - 1] - a.sections[n - 1]) / (2 * eps))
    tangent = float(np.sum(later.stretch[:n]))
    # The separation grows (more than e-fold). How much over these 20 steps depends
    # on where along the chaotic walk they fall, which moves with the gait's last
    # digits (60 chaotic steps amplify 1e-11 to 1e-4); the exponent's sign is
    # test_chaos_is_told_apart's.
    assert tangent > 1
    np.testing.assert_allclose(tangent, fd, atol=1e-4)


def test_chaos_is_told_apart(gbt, chaotic):
    w = chaotic
    assert w.period == 0 and not w.fell
    assert w.lyapunov - w.lyapunov_band > 0
    assert w.kind().startswith("chaotic (largest Lyapunov exponent +")
    assert "Lyapunov exponent" in str(w)
    # The classification and the band, on stretches whose answer is known.
    from jaxwalk._walk import _kind

    assert _kind(0, 100, 0.001, 0.01).startswith("quasi-periodic")
    assert _kind(0, 100, -0.05, 0.01).startswith("converging slowly")
    assert _kind(0, 100) == "aperiodic (no period up to the limit)"
    lam, band = lyapunov_exponent(np.full(80, -0.3), 20)
    assert lam == pytest.approx(-0.3) and band == pytest.approx(0, abs=1e-15)
    rng = np.random.default_rng(1)
    lam, band = lyapunov_exponent(rng.normal(0.2, 1.0, size=(400, 220)), 20)
    # A 95 % interval: it holds the true 0.2 about 95 % of the time.
    assert 0.9 < np.mean(np.abs(lam - 0.2) < band) < 0.99
    with pytest.raises(ValueError, match="steps after the transient"):
        jw.walk(gbt, steps=30, transient=20, max_period=2, lyapunov=True)


def test_cli_walk_lyapunov_is_the_library(chaotic, capsys):
    from jaxwalk._apps._cli import main

    argv = ["walk", "--steps", str(STEPS), "--transient", str(TRANSIENT)]
    assert main([*argv, "--lyapunov", "--json"]) == 0
    out = __import__("json").loads(capsys.readouterr().out)
    np.testing.assert_allclose(out["lyapunov_per_step"], chaotic.lyapunov, rtol=1e-9)
    np.testing.assert_allclose(
        out["lyapunov_band_95"], chaotic.lyapunov_band, rtol=1e-6
    )
    assert out["attractor"].startswith("chaotic")
