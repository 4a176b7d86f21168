"""Bad parameters: a ValueError naming field, value and rule; a code under jit."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxwalk as jw


@pytest.mark.parametrize(
    "field, value, rule",
    [
        ("thigh_mass", -1.0, "thigh_mass > 0"),
        ("hip_mass", -0.1, "hip_mass >= 0"),
        ("shank_length", 0.0, "shank_length > 0"),
        ("thigh_com", 0.5, "CoM within the thigh"),
        ("shank_inertia", 1.0, "attainable"),
        ("foot_radius", 0.9, "foot_radius < thigh_length"),
        ("slope", 2.0, "|slope| < π/2"),
        ("gravity", 0.0, "gravity > 0"),
        ("thigh_length", float("nan"), "not finite"),
    ],
)
def test_kneed_walker_rejects_unphysical_fields(gbt, field, value, rule):
    with pytest.raises(ValueError, match=field) as info:
        dataclasses.replace(gbt, **{field: value})
    assert rule in str(info.value)


def test_compass_and_simplest_reject_unphysical_fields():
    with pytest.raises(ValueError, match="leg_com"):
        jw.CompassWalker(leg_com=2.0)
    with pytest.raises(ValueError, match="slope"):
        jw.SimplestWalker(-1.6)


def test_traced_invalid_parameters_become_a_result_code():
    # Inside vmap the rules cannot raise; the point gets RESULTS.invalid_parameters
    # (or a fall), never a silent success, and the valid point is unaffected.
    def solve(mass):
        model = jw.CompassWalker(leg_mass=mass)
        return jw.find_gait(model, throw=False)

    gaits = jax.vmap(solve)(jnp.array([0.5, -0.5]))
    codes = np.asarray(gaits.result._value)
    assert codes[0] == 0
    assert codes[1] != 0
    assert np.isnan(float(gaits.speed[1])) and np.isfinite(float(gaits.speed[0]))
