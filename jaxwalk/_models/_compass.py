"""Compass-gait walker: two rigid legs with round feet and a hip mass."""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .._misc import as_field
from ._abstract import rolling_center, segment_changes, up
from ._rolling import RollingConstants, rolling_equations
from ._stiff import AbstractStiffLegWalker

__all__ = ["CompassWalker"]


class CompassWalker(AbstractStiffLegWalker):
    """Two identical rigid legs joined at a frictionless hip, round (or point) feet.

    Defaults are the round-foot walker of Bhounsule's `passivewalker.m` (Cornell,
    2009): M = 1, m = 0.5, I = 0.02, hip-to-foot-centre 1, c = 0.5, r = 0.2, g = 1,
    γ = 0.01 (his `l` is measured to the foot's arc centre, so the leg length here is
    `l + r = 1.2`). Units are whatever you use consistently; SI in the docs.

    **Fields:**

    - `hip_mass`: point mass at the hip, kg.
    - `leg_mass`: mass of each leg, kg.
    - `leg_length`: hip to the end of the leg (foot bottom), m.
    - `leg_com`: distance of each leg's centre of mass from the hip, m.
    - `leg_inertia`: each leg's moment of inertia about its own CoM, kg m².
    - `foot_radius`: radius of the foot arc, m (0 = point foot). The arc centre is on
      the leg axis at this distance from the leg's end.
    - `slope`: slope angle, rad.
    - `gravity`: gravitational acceleration, m/s².
    """

    hip_mass: jax.Array = eqx.field(converter=as_field, default=1.0)
    leg_mass: jax.Array = eqx.field(converter=as_field, default=0.5)
    leg_length: jax.Array = eqx.field(converter=as_field, default=1.2)
    leg_com: jax.Array = eqx.field(converter=as_field, default=0.5)
    leg_inertia: jax.Array = eqx.field(converter=as_field, default=0.02)
    foot_radius: jax.Array = eqx.field(converter=as_field, default=0.2)
    slope: jax.Array = eqx.field(converter=as_field, default=0.01)
    gravity: jax.Array = eqx.field(converter=as_field, default=1.0)

    kind = "compass"
    n_phases = 2
    phase_names = ("early swing", "late swing")
    n_dof_per_phase = (2, 2)

    def length(self):
        return self.leg_length

    def masses(self):
        m = jnp.stack([self.hip_mass, self.leg_mass, self.leg_mass])
        inertia = jnp.stack([0.0 * self.hip_mass, self.leg_inertia, self.leg_inertia])
        return m, inertia

    def pose(self, phase, q):
        q1, q2 = q[0], q[1]
        r, L, c = self.foot_radius, self.leg_length, self.leg_com
        hip = rolling_center(q1, r) + (L - r) * up(q1)
        pos = jnp.stack([hip, hip - c * up(q1), hip - c * up(q2)])
        return pos, jnp.stack([0.0 * q1, q1, q2])

    def equations_of_motion(self, phase, q, qd):
        mh, m, c = self.hip_mass, self.leg_mass, self.leg_com
        r = self.foot_radius
        D = self.leg_length - r
        mass = mh + 2.0 * m
        W = mh * D + m * (D - c) + m * D
        A0 = mass * r * r + mh * D * D + m * (D - c) ** 2 + m * D * D + self.leg_inertia
        links = ((m * c, m * c * c + self.leg_inertia),)
        consts = RollingConstants(r, D, A0, W, mass, links)
        return rolling_equations(consts, self.gravity, self.slope, q, qd)

    def points(self, phase, q):
        q1, q2 = q[0], q[1]
        r, L = self.foot_radius, self.leg_length
        center = rolling_center(q1, r)
        hip = center + (L - r) * up(q1)
        return dict(
            hip=hip,
            stance_center=center,
            swing_center=hip - (L - r) * up(q2),
            stance_knee=hip - 0.5 * L * up(q1),
            swing_knee=hip - 0.5 * L * up(q2),
        )

    def default_guess(self):
        # Bhounsule's stable round-foot gait (γ = 0.01), in absolute swing rate.
        return jnp.array([0.19, -0.24, -0.185])

    @classmethod
    def anchor(cls):
        # The default (Bhounsule's) walker's stable gait (find_gait, tol 1e-10).
        return cls(), (0.1894382834, -0.2390109878, -0.1876139812)

    def leg_scaling(self, s):
        return segment_changes(self, "leg", self.leg_length * s)

    def validation_errors(self):
        return [
            ("hip_mass", self.hip_mass >= 0, "hip_mass >= 0"),
            ("leg_mass", self.leg_mass > 0, "leg_mass > 0"),
            ("leg_length", self.leg_length > 0, "leg_length > 0"),
            (
                "leg_com",
                (self.leg_com >= 0) & (self.leg_com <= self.leg_length),
                "0 <= leg_com <= leg_length (the CoM lies on the leg)",
            ),
            ("leg_inertia", self.leg_inertia >= 0, "leg_inertia >= 0"),
            (
                "foot_radius",
                (self.foot_radius >= 0) & (self.foot_radius < self.leg_length),
                "0 <= foot_radius < leg_length",
            ),
            ("slope", abs(self.slope) < np.pi / 2, "|slope| < π/2"),
            ("gravity", self.gravity > 0, "gravity > 0"),
        ]
