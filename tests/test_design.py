"""The fastest stable walker (`fastest_stable`): its gradients against finite
differences of re-solved gaits, its KKT point with those differences, its gait
against a brute-force walk, and the stability margins against the eigenvalues."""

import equinox as eqx
import numpy as np
import pytest

import jaxwalk as jw
from jaxwalk._design import radius_gradient, stability_margins
from jaxwalk._gait import multiplier_derivatives
from jaxwalk._stride import flatten_fields

# Notebook 05's box (round numbers), at slope 0.17 in the GB/T walker's stable
# window, with a radius limit of 0.5 that binds there (the box's fastest corner
# has ρ 0.56).
BOX = {
    "leg_length": (0.77, 0.87),
    "shank_ratio": (0.42, 0.46),
    "foot_radius_fraction": (0.38, 0.42),
}
SLOPE, LIMIT = 0.17, 0.5


@pytest.fixture(scope="module")
def walker(gbt):
    return eqx.tree_at(lambda m: m.slope, gbt, SLOPE)


@pytest.fixture(scope="module")
def design(walker):
    return jw.fastest_stable(walker, BOX, max_radius=LIMIT)


def _at(walker, values):
    """The walker at a design `(L, ρ, f)`, built through the public axes."""
    m = jw.axes.leg_length([values[0]]).apply(walker, values[0])
    m = jw.axes.shank_ratio([values[1]]).apply(m, values[1])
    return jw.axes.foot_radius_fraction([values[2]]).apply(m, values[2])


def test_stability_margins_are_the_jury_conditions():
    rng = np.random.default_rng(0)
    agree = 0
    for _ in range(400):
        jac = rng.normal(size=(3, 3)) * rng.uniform(0.1, 0.6)
        rho = np.max(np.abs(np.linalg.eigvals(jac)))
        g, dg = stability_margins(jac, rng.normal(size=(3, 3, 2)), 0.9)
        if abs(rho - 0.9) > 1e-6:
            # All margins ≥ 0 exactly when every |λ| ≤ 0.9.
            assert np.all(g >= 0) == (rho <= 0.9)
            agree += 1
    assert agree > 350
    # Their derivatives, and the radius's, against central differences.
    jac, dj = rng.normal(size=(3, 3)) * 0.4, rng.normal(size=(3, 3, 1))
    h = 1e-6
    g_p, _ = stability_margins(jac + h * dj[..., 0], dj, 0.9)
    g_m, _ = stability_margins(jac - h * dj[..., 0], dj, 0.9)
    np.testing.assert_allclose(
        stability_margins(jac, dj, 0.9)[1][:, 0], (g_p - g_m) / (2 * h), atol=1e-8
    )

    def radius(a):
        return np.max(np.abs(np.linalg.eigvals(a)))

    fd = (radius(jac + h * dj[..., 0]) - radius(jac - h * dj[..., 0])) / (2 * h)
    np.testing.assert_allclose(radius_gradient(jac, dj)[0], fd, rtol=1e-6)


def test_multiplier_derivatives_give_the_radius_gradient(gbt, gbt_gait):
    """The multipliers' program gives the gait's multipliers, and `sensitivity`'s
    spectral-radius gradient is its eigenvalue perturbation (`radius_gradient`):
    in concrete calls `sensitivity` runs that program (with the first-order one)
    and no second-order program of its own. (Against central differences of
    re-solved gaits: tests/test_sensitivity.py; the traced route under `jit`,
    autodiff through the eigenvalues, there too.)"""
    jac, djac = multiplier_derivatives(gbt, gbt_gait.state, 1, jw.Integrator())
    np.testing.assert_allclose(
        np.sort_complex(np.linalg.eigvals(np.asarray(jac))),
        np.sort_complex(np.asarray(gbt_gait.multipliers)),
        atol=1e-10,
    )
    want = flatten_fields(
        jw.sensitivity(gbt, "spectral_radius", guess=gbt_gait).gradient
    )
    np.testing.assert_allclose(
        radius_gradient(jac, djac), np.asarray(want[0]), rtol=1e-12, atol=1e-14
    )


def test_fastest_stable_is_a_kkt_point_by_finite_differences(walker, design):
    d = design
    assert d.feasible and d.converged and d.kkt_ok
    assert d.parameters == tuple(BOX)
    np.testing.assert_allclose(d.spectral_radius, LIMIT, atol=1e-8)
    # The longest leg, the smallest shank ratio, and the foot set by the limit.
    assert set(d.active) == {"leg_length upper", "shank_ratio lower", "spectral_radius"}
    assert BOX["foot_radius_fraction"][0] < d.values[2] < BOX["foot_radius_fraction"][1]
    # The design's walker is the one the axes build, and its gait find_gait's.
    g = jw.find_gait(_at(walker, d.values), guess=d.gait.state)
    np.testing.assert_allclose(g.speed, d.speed, rtol=1e-10)
    np.testing.assert_allclose(g.spectral_radius, d.spectral_radius, rtol=1e-8)
    # Exact gradients against central differences of re-solved gaits (h = 1e-5 of
    # each parameter; the gaits are solved to 1e-10, so the differences are good
    # to ~1e-5 relative).
    fd_v, fd_r = np.empty(3), np.empty(3)
    for i in range(3):
        h = 1e-5 * d.values[i]
        e = np.eye(3)[i] * h
        up = jw.find_gait(_at(walker, d.values + e), guess=d.gait.state)
        dn = jw.find_gait(_at(walker, d.values - e), guess=d.gait.state)
        fd_v[i] = float(up.speed - dn.speed) / (2 * h)
        fd_r[i] = float(up.spectral_radius - dn.spectral_radius) / (2 * h)
    np.testing.assert_allclose(d.speed_gradient, fd_v, rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(d.radius_gradient, fd_r, rtol=1e-4, atol=1e-5)
    # The KKT conditions hold with the differences too: dv/dp = μ_L e_L - μ_s e_s
    # + μ_ρ dρ/dp, every μ positive.
    a = np.stack([np.eye(3)[0], -np.eye(3)[1], fd_r], axis=1)
    mu, *_ = np.linalg.lstsq(a, fd_v, rcond=None)
    assert np.all(mu > 0)
    assert np.linalg.norm(fd_v - a @ mu) < 1e-4 * np.linalg.norm(fd_v)
    np.testing.assert_allclose(
        d.multipliers[[d.active.index(k) for k in ("spectral_radius",)]],
        mu[2:],
        rtol=1e-3,
    )
    # Without the limit the box's corner is fastest, and faster.
    free = jw.fastest_stable(walker, BOX, max_radius=None)
    assert free.kkt_ok and set(free.active) == {f"{n} upper" for n in BOX}
    assert free.speed > d.speed and free.spectral_radius > LIMIT


def test_fastest_stable_gait_is_the_walk_attractor(design):
    # Released next to the gait, the walker walks onto it (|λ| ≤ 0.5).
    w = jw.walk(design.model, design.gait.state + 1e-3, steps=40, transient=20)
    assert w.period == 1
    np.testing.assert_allclose(w.sections[-1], design.gait.state, atol=1e-7)
    np.testing.assert_allclose(w.speed[-1], design.speed, rtol=1e-7)


def test_no_stable_design_in_the_box_is_reported(gbt):
    # At the paper's slope 0.2 no design in the box has ρ ≤ 0.9: the answer is the
    # least radius, at the box's corner of longest shank and roundest foot (ρ does
    # not depend on the leg length at a fixed r / L).
    d = jw.fastest_stable(gbt, BOX, max_iterations=15)
    assert not d.feasible and "no design in the bounds" in d.message
    corner = jw.find_gait(_at(gbt, [0.82, 0.46, 0.42]))
    assert d.spectral_radius > 1.4
    np.testing.assert_allclose(d.spectral_radius, corner.spectral_radius, rtol=1e-6)


def test_bad_requests_say_what_is_wrong(walker):
    with pytest.raises(ValueError, match="bounds must be a dict"):
        jw.fastest_stable(walker, [("slope", 0.1, 0.2)])
    with pytest.raises(ValueError, match="lower < upper"):
        jw.fastest_stable(walker, {"slope": (0.2, 0.1)})
    with pytest.raises(ValueError, match="no field 'slop'"):
        jw.fastest_stable(walker, {"slop": (0.1, 0.2)})
    with pytest.raises(ValueError, match="not in bounds"):
        jw.fastest_stable(walker, {"slope": (0.1, 0.2)}, start={"leg_length": 0.8})
    with pytest.raises(ValueError, match="max_radius"):
        jw.fastest_stable(walker, {"slope": (0.1, 0.2)}, max_radius=-1)


def test_cli_design_is_the_library(design, capsys):
    from jaxwalk._apps._cli import main

    argv = ["design", "--set", f"slope={SLOPE}", "--max-radius", str(LIMIT), "--json"]
    for name, (lo, hi) in BOX.items():
        argv += ["--bound", f"{name}={lo}:{hi}"]
    assert main(argv) == 0
    out = __import__("json").loads(capsys.readouterr().out)
    assert out["feasible"] and out["kkt_ok"]
    assert set(out["active"]) == set(design.active)
    np.testing.assert_allclose(out["speed_m_per_s"], design.speed, rtol=1e-10)
    np.testing.assert_allclose(list(out["values"].values()), design.values, rtol=1e-8)
    assert main(["design"]) == 2
    assert "--bound" in capsys.readouterr().err
