"""Bad parameters: a ValueError naming field, value and rule. (Under `vmap` they
are a result code: tests/test_strategies.py's batched walkers.)"""

import dataclasses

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


def test_leg_properties_parallel_axis_matches_the_derived_mass_matrix(gbt):
    # The straight swing leg's inertia about the hip, read off the derived mass
    # matrix (M22 + 2 M23 + M33 at q2 = q3), equals m_l c_l² + J_l from the
    # parallel-axis helper; mass and length are sums.
    leg = jw.presets.leg_properties(gbt)
    assert abs(leg.mass - (7.52 + 2.36)) < 1e-12
    assert abs(leg.length - (0.43817 + 0.34365)) < 1e-12
    mass = np.asarray(jw.mass_matrix(gbt, 0, jnp.array([0.1, 0.3, 0.3])))
    about_hip = mass[1, 1] + 2 * mass[1, 2] + mass[2, 2]
    assert abs(about_hip - (leg.mass * leg.com**2 + leg.inertia)) < 1e-12
    # The paper's base foot radius: 0.4 x leg length.
    assert abs(float(gbt.foot_radius) - 0.4 * leg.length) < 1e-12
