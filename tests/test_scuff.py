"""The swing foot's mid-swing clearance (`StepRecord.swing_clearance`) and the strict
foot-clearance rule, against a dense trajectory and closed forms."""

import dataclasses
import json

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxwalk as jw
from jaxwalk._arguments import canonical_model
from jaxwalk._hybrid import _swing_foot, hermite_min, lowest_foot_point

#: Samples per phase of the dense reference trajectory (Dopri8's own interpolant):
#: ~1.6e-5 s apart on the GB/T step, so the grid's lowest sample is within ~1e-9 m
#: of the trajectory's lowest point.
DENSE = 20001
#: The clearance interpolates the accepted solver steps (cubic Hermite, O(h⁴)):
#: measured 2-3e-7 m from the dense minimum on the GB/T walker (Dopri8 at 1e-11);
#: 1e-6 m is far below the millimetres the clearance is read in.
CLEARANCE_TOL = 1e-6
TIME_TOL = 1e-4


def _dense_lowest(model, integrator, gait, arc):
    """`(height, time)` of the lowest interior local minimum of the swing foot's
    lowest point over one step of a dense `simulate` trajectory."""
    sim = jw.simulate(model, gait, steps=1, samples=DENSE, integrator=integrator)
    m = canonical_model(model)
    best = (np.inf, np.nan)
    for phase in range(m.n_phases):
        n = 3 - phase  # the kneed walker: a free knee, then a locked one
        q, qd = sim.q[0, phase, :, :n], sim.qd[0, phase, :, :n]
        h = np.asarray(
            jax.vmap(
                lambda a, b, p=phase: _swing_foot(m, p, a, b, np.cos(arc), np.sin(arc))[
                    0
                ]
            )(q, qd)
        )
        t = np.asarray(sim.t[0, phase])
        inner = np.flatnonzero((h[1:-1] < h[:-2]) & (h[1:-1] <= h[2:])) + 1
        for i in inner:
            if h[i] < best[0]:
                best = (float(h[i]), float(t[i]))
    return best


def test_gait_clearance_is_the_dense_trajectorys_lowest_point(gbt, gbt_gait):
    """On the paper's gait (slope 0.2) the rigid foot (the arc it rolls on in stance)
    passes 43.8 mm through the slope in mid-swing, before the knee locks."""
    g = gbt_gait
    height, time = _dense_lowest(gbt, jw.Integrator(), g, float(g.foot_arc))
    assert abs(float(g.swing_clearance) - height) < CLEARANCE_TOL
    assert abs(float(g.swing_clearance_time) - time) < TIME_TOL
    assert -0.045 < float(g.swing_clearance) < -0.042
    assert float(g.swing_clearance_time) < float(g.steps.event_times[0, 0])
    np.testing.assert_allclose(g.steps.swing_clearance[0], g.swing_clearance)


def test_leg_end_clearance_and_the_strict_rule(gbt, gbt_gait):
    """`swing_foot_arc=0`: the leg's end dips 1.8 mm below the slope on the paper's
    gait (the SciPy baseline's author measured 1.8 mm, issue 6); with
    `min_swing_clearance=0` that step is `swing_foot_scuffs`. At slope 0.15 the
    leg's end clears the slope by 2 cm and the same rule passes it."""
    strict = jw.Integrator(swing_foot_arc=0.0, min_swing_clearance=0.0)
    sim = jw.simulate(gbt, gbt_gait, steps=1, integrator=strict)
    rec = sim.steps
    # (The dense trajectory with the plain integrator: the strict one stops it.)
    height, time = _dense_lowest(gbt, jw.Integrator(), gbt_gait, 0.0)
    assert abs(float(rec.swing_clearance[0]) - height) < CLEARANCE_TOL
    assert abs(float(rec.swing_clearance_time[0]) - time) < TIME_TOL
    assert -0.0019 < height < -0.0017
    assert sim.result == jw.RESULTS.swing_foot_scuffs
    assert not bool(sim.alive[0])

    gentle = dataclasses.replace(gbt, slope=0.15)
    g = jw.find_gait(gentle)
    sim = jw.simulate(gentle, g, steps=1, integrator=strict)
    height, time = _dense_lowest(gentle, jw.Integrator(), g, 0.0)
    assert abs(float(sim.steps.swing_clearance[0]) - height) < CLEARANCE_TOL
    assert 0.019 < height < 0.022
    assert sim.result == jw.RESULTS.successful
    # The default (rigid foot) still dips at 0.15: the rule measures that foot.
    assert float(g.swing_clearance) < 0


def lowest_dip(t, c, cd):
    """The lowest local minimum of `c(t)` sampled with its rate `cd` at times `t`
    (`hermite_min` on every interval): `(value, time)`, `(+inf, NaN)` if none."""
    value, when = hermite_min(t[:-1], c[:-1], cd[:-1], t[1:], c[1:], cd[1:])
    i = jnp.argmin(value)
    return value[i], when[i]


def test_lowest_dip_is_exact_on_polynomials():
    """The Hermite interpolant reproduces any cubic exactly, so the lowest of two
    dips is found to round-off from a few irregular samples; no dip: `(inf, nan)`."""

    def c(t):
        return (t - 0.3) ** 2 - 0.01

    t = jnp.array([0.0, 0.07, 0.22, 0.41, 0.5, jnp.inf, jnp.inf])
    value, when = jax.jit(lowest_dip)(t, c(t), jax.vmap(jax.grad(c))(t))
    assert abs(float(value) + 0.01) < 1e-15 and abs(float(when) - 0.3) < 1e-12

    def two(t):  # minima at t = 1 (0.5) and t = 3 (-0.5): a cubic spline's pieces
        return jnp.where(t < 2, (t - 1) ** 2 + 0.5, (t - 3) ** 2 - 0.5)

    t = jnp.array([0.0, 0.6, 1.3, 2.0, 2.0, 2.8, 3.5, 4.0])
    value, when = lowest_dip(t, two(t), jax.vmap(jax.grad(two))(t))
    assert abs(float(value) + 0.5) < 1e-14 and abs(float(when) - 3.0) < 1e-12

    t = jnp.linspace(0.0, 1.0, 6)
    value, when = lowest_dip(t, jnp.sin(t), jnp.cos(t))
    assert np.isinf(float(value)) and np.isnan(float(when))


def test_lowest_foot_point_is_the_arcs_lowest_point():
    """The closed form against the lowest of 20001 points along the arc, for shank
    angles inside and outside the arc."""
    rng = np.random.default_rng(0)
    r = 0.34
    for _ in range(50):
        theta, arc = rng.uniform(-1.2, 1.2), rng.uniform(0, 0.8)
        center = np.array([rng.uniform(-1, 1), r + rng.uniform(-0.05, 0.1)])
        knee = center - rng.uniform(0.1, 0.3) * np.array(
            [np.sin(theta), -np.cos(theta)]
        )
        phi = theta + np.linspace(-arc, arc, 20001)
        brute = np.min(center[1] - r * np.cos(phi))
        got = lowest_foot_point(
            jnp.asarray(center), jnp.asarray(knee), r, np.cos(arc), np.sin(arc)
        )
        assert abs(float(got) - brute) < 1e-9


def test_sweep_reports_the_clearance(gbt_gait):
    """The sweep's table carries the same per-gait number as `find_gait`."""
    sweep = jw.sweep(jw.presets.gb_female(), slope=[0.2], progress=None)
    df = sweep.to_dataframe()
    np.testing.assert_allclose(
        df["swing_clearance [m]"], [float(gbt_gait.swing_clearance)], atol=1e-9
    )


@pytest.mark.parametrize(
    ("options", "match"),
    [
        (dict(swing_foot_arc=-0.1), "swing_foot_arc must be None"),
        (dict(swing_foot_arc="wide"), "swing_foot_arc must be None"),
        (dict(min_swing_clearance=float("nan")), "min_swing_clearance must be"),
    ],
)
def test_bad_clearance_options(options, match):
    with pytest.raises(ValueError, match=match):
        jw.Integrator(**options)


def test_cli_reports_the_clearance_and_applies_the_strict_rule(capsys, gbt_gait):
    from jaxwalk._apps._cli import main

    assert main(["gait", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    np.testing.assert_allclose(out["swing_clearance_m"], gbt_gait.swing_clearance)
    guess = ",".join(f"{v:.17g}" for v in np.asarray(gbt_gait.state))
    strict = ["--min-swing-clearance", "0", "--swing-foot-arc", "0"]
    argv = ["simulate", "--steps", "1", "--guess", guess, *strict, "--json"]
    assert main(argv) == 1  # the step fails: the leg's end dips 1.8 mm
    table = json.loads(capsys.readouterr().out)
    assert -0.0019 < table["swing_clearance_m"][0] < -0.0017
    assert "scuff" in table["result"][0]
    assert main(["gait", "--swing-foot-arc", "3"]) == 2
    assert "swing_foot_arc must be None" in capsys.readouterr().err
