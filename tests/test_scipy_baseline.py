"""The SciPy baseline (`benchmarks/scipy_baseline.py`) computes jaxwalk's GB/T gait.

The baseline is an independent hand-derived NumPy/SciPy implementation (solve_ivp
events, scipy root, finite differences); these tests pin it to jaxwalk so the
benchmark compares like with like. They reuse the test run's `gbt_gait` and the
`sensitivity(gbt, "speed", guess=gbt_gait)` call of `test_sensitivity.py`, so they add
no JAX compile of their own in a full run.
"""

import importlib.util
import math
import pathlib

import numpy as np
import pytest

import jaxwalk as jw

_PATH = (
    pathlib.Path(__file__).resolve().parent.parent / "benchmarks" / "scipy_baseline.py"
)
_spec = importlib.util.spec_from_file_location("scipy_baseline", _PATH)
sb = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(sb)


@pytest.fixture(scope="module")
def scipy_gait(gbt):
    params = sb.params_from_model(gbt)
    return params, sb.find_gait(params, method="DOP853")


def test_parameters_match_the_preset(gbt):
    assert sb.params_from_model(gbt) == sb.GB_FEMALE


def test_fixed_point_matches_jaxwalk(scipy_gait, gbt_gait):
    # Both stride maps are good to ~1e-10 (jaxwalk Dopri8 at 1e-11, the baseline
    # DOP853 at 1e-10; tightened to 1e-13 both agree to 1e-11), so the fixed points
    # agree to ~1e-9: required 1e-8, absolute.
    params, g = scipy_gait
    assert g.success, g.message
    assert g.residual < 1e-12
    assert np.max(np.abs(g.state - np.asarray(gbt_gait.state))) < 1e-8
    assert abs(g.speed - float(gbt_gait.speed)) < 1e-8
    assert abs(g.step_time - float(gbt_gait.step_time)) < 1e-8
    assert abs(g.step_length - float(gbt_gait.step_length)) < 1e-8


def test_step_matches_jaxwalk_and_balances_energy(scipy_gait, gbt_gait):
    # Event times, impact losses, and the energy balance of the hand-written impact
    # maps: what the two impacts dissipate is what the descent releases.
    params, g = scipy_gait
    s = sb.stride(params, g.state)
    steps = gbt_gait.steps
    assert np.allclose(s.event_times, np.asarray(steps.event_times)[0], atol=1e-9)
    assert np.allclose(s.impact_losses, np.asarray(steps.impact_losses)[0], atol=1e-7)
    mass = params["hip_mass"] + 2 * (params["thigh_mass"] + params["shank_mass"])
    released = mass * params["gravity"] * math.sin(params["slope"]) * s.step_length
    assert abs(-sum(s.impact_losses) - released) < 1e-9 * released


def test_multipliers_match_jaxwalk(scipy_gait, gbt_gait):
    # Central differences with h = 1e-5 (`JAC_STEP`) are good to ~1e-8 here.
    params, g = scipy_gait
    lam = sb.multipliers(params, g.state)
    ref = np.asarray(gbt_gait.multipliers)
    ref = ref[np.argsort(-np.abs(ref))]
    assert np.max(np.abs(lam - ref)) < 1e-5


@pytest.fixture(scope="module")
def gbt_speed_sensitivity(gbt, gbt_gait):
    # The same call as tests/test_sensitivity.py, so the compiled derivative is shared.
    return jw.sensitivity(gbt, "speed", guess=gbt_gait)


@pytest.mark.parametrize("method", ["resolve", "implicit"])
def test_speed_gradient_matches_jaxwalk(scipy_gait, gbt_speed_sensitivity, method):
    # Central differences on a relative step of 1e-5 (`PARAM_STEP`) are good to ~1e-8
    # relative for these fields (6e-8 for the worst of all 12); required 1e-6.
    params, g = scipy_gait
    fields = ("foot_radius", "slope")
    if method == "resolve":
        grad = sb.speed_gradient_resolve(params, fields, guess=g.state)
    else:
        grad = sb.speed_gradient_implicit(params, g.state, fields)
    for name in fields:
        exact = float(getattr(gbt_speed_sensitivity.gradient, name))
        assert abs(grad[name] - exact) <= 1e-6 * abs(exact), (name, grad[name], exact)
