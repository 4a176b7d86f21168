"""The paper's kneed walker: rigid stance leg, swing thigh and shank, round feet."""

import math

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .._misc import as_field
from ._abstract import AbstractWalker, rolling_center, segment_changes, up
from ._guards import heel_strike_guard
from ._rolling import RollingConstants, rolling_equations

__all__ = ["GBT_FEMALE", "KneedWalker"]

KNEE_FREE, KNEE_LOCKED = 0, 1

# GB/T 17245-2004 adult female lower limb, as in the paper's Table 1. The table's
# columns are shuffled: 438.17 mm and 343.65 mm are the thigh and shank lengths,
# 44.2 % and 42.5 % the CoM fractions from the proximal joint (0.442 x 438.17 =
# 193.67 mm from the hip; 0.425 x 343.65 = 146.05 mm from the knee), and 244.5 mm /
# 197.6 mm the same CoMs measured from the distal joint (438.17 - 193.67 = 244.50,
# 343.65 - 146.05 = 197.60). Inertias are about each segment's own CoM.
GBT_FEMALE = dict(
    thigh_mass=7.52,  # kg
    thigh_length=0.43817,  # m
    thigh_com=0.19367,  # m from the hip
    thigh_inertia=102537e-6,  # kg m² (102537 kg mm²)
    shank_mass=2.36,  # kg
    shank_length=0.34365,  # m, knee to sole (includes foot height)
    shank_com=0.14605,  # m from the knee
    shank_inertia=20092e-6,  # kg m² (20092 kg mm²)
)


def _shank_angle(phase, q):
    """The swing shank's angle `q3`: the thigh's `q2` with the knee locked."""
    return q[2] if phase == KNEE_FREE else q[1]


class _Joints(eqx.Module):
    """The joints in the slope frame: the stance foot's arc `center`, the `hip`,
    the swing `knee` and the swing foot's arc centre `swing_center`."""

    center: jax.Array
    hip: jax.Array
    knee: jax.Array
    swing_center: jax.Array


class KneedWalker(AbstractWalker):
    """Kneed passive walker (McGeer 1990; Hsu Chen 2007; the paper's Fig. 2).

    The stance leg is rigid (knee locked). A stride has two phases: phase 0, the swing
    knee is free (3 degrees of freedom) until the *knee strike* (the shank reaches the
    thigh, a plastic impact that locks the knee); phase 1, the swing leg is straight
    (2 degrees of freedom) until the *heel strike*, a plastic impact at the new foot
    during which both knees are locked, after which the legs swap roles.

    Defaults are Hsu Chen's point-mass walker as in Tedrake's `kneedCompassGait.m`
    (hip 0.5, thigh 0.5, shank 0.05, a1 = 0.375, b1 = 0.125, a2 = 0.175, b2 = 0.325,
    slope asin(7.25/144), g = 9.8, point feet). `jaxwalk.presets.gb_female()` gives the
    paper's GB/T 17245-2004 walker.

    **Fields** (SI units):

    - `thigh_mass`, `shank_mass`, `hip_mass`: kg (`hip_mass` may be 0).
    - `thigh_length`: hip to knee, m. `shank_length`: knee to the end of the leg, m
      (includes the foot height, as in the paper).
    - `thigh_com`: thigh CoM distance from the hip, m. `shank_com`: shank CoM distance
      from the knee, m.
    - `thigh_inertia`, `shank_inertia`: moments of inertia about each segment's own
      CoM, kg m².
    - `foot_radius`: foot arc radius, m (arc centre on the shank axis, this far from
      the leg's end). `slope`: rad. `gravity`: m/s².
    """

    thigh_mass: jax.Array = eqx.field(converter=as_field, default=0.5)
    thigh_length: jax.Array = eqx.field(converter=as_field, default=0.5)
    thigh_com: jax.Array = eqx.field(converter=as_field, default=0.325)
    thigh_inertia: jax.Array = eqx.field(converter=as_field, default=0.0)
    shank_mass: jax.Array = eqx.field(converter=as_field, default=0.05)
    shank_length: jax.Array = eqx.field(converter=as_field, default=0.5)
    shank_com: jax.Array = eqx.field(converter=as_field, default=0.125)
    shank_inertia: jax.Array = eqx.field(converter=as_field, default=0.0)
    hip_mass: jax.Array = eqx.field(converter=as_field, default=0.5)
    foot_radius: jax.Array = eqx.field(converter=as_field, default=0.0)
    slope: jax.Array = eqx.field(converter=as_field, default=math.asin(7.25 / 144.0))
    gravity: jax.Array = eqx.field(converter=as_field, default=9.8)

    kind = "kneed"
    n_phases = 2
    phase_names = ("knee free", "knee locked")
    n_dof_per_phase = (3, 2)

    def length(self):
        return self.thigh_length + self.shank_length

    def masses(self):
        mt, ms = self.thigh_mass, self.shank_mass
        m = jnp.stack([self.hip_mass, mt, ms, mt, ms])
        it, is_ = self.thigh_inertia, self.shank_inertia
        return m, jnp.stack([0.0 * it, it, is_, it, is_])

    def _joints(self, phase, q) -> "_Joints":
        q1, q2, q3 = q[0], q[1], _shank_angle(phase, q)
        lt, ls, r = self.thigh_length, self.shank_length, self.foot_radius
        center = rolling_center(q1, r)
        hip = center + (self.length() - r) * up(q1)
        knee = hip - lt * up(q2)
        return _Joints(center, hip, knee, knee - (ls - r) * up(q3))

    def pose(self, phase, q):
        q1, q2, q3 = q[0], q[1], _shank_angle(phase, q)
        joints = self._joints(phase, q)
        hip, knee = joints.hip, joints.knee
        ct, cs, lt = self.thigh_com, self.shank_com, self.thigh_length
        pos = jnp.stack(
            [
                hip,
                hip - ct * up(q1),
                hip - (lt + cs) * up(q1),
                hip - ct * up(q2),
                knee - cs * up(q3),
            ]
        )
        return pos, jnp.stack([0.0 * q1, q1, q1, q2, q3])

    def equations_of_motion(self, phase, q, qd):
        mh, mt, ms = self.hip_mass, self.thigh_mass, self.shank_mass
        lt, ct, cs = self.thigh_length, self.thigh_com, self.shank_com
        it, is_ = self.thigh_inertia, self.shank_inertia
        r = self.foot_radius
        D = self.length() - r
        # Stance bodies (hip, thigh CoM, shank CoM) at these distances from the foot
        # centre along the stance leg; the swing bodies ride on the hip.
        dh, dt, ds = D, D - ct, D - lt - cs
        swing = mt + ms
        mass = mh + 2.0 * swing
        W = mh * dh + mt * dt + ms * ds + swing * D
        A0 = mass * r * r + mh * dh * dh + mt * dt * dt + ms * ds * ds
        A0 = A0 + swing * D * D + it + is_
        b2, b3 = mt * ct + ms * lt, ms * cs
        if phase == KNEE_FREE:
            links = ((b2, mt * ct * ct + ms * lt * lt + it), (b3, ms * cs * cs + is_))
            consts = RollingConstants(r, D, A0, W, mass, links, ms * lt * cs)
        else:
            leg = mt * ct * ct + ms * (lt + cs) ** 2 + it + is_
            consts = RollingConstants(r, D, A0, W, mass, ((b2 + b3, leg),))
        return rolling_equations(consts, self.gravity, self.slope, q, qd)

    def points(self, phase, q):
        joints = self._joints(phase, q)
        return dict(
            hip=joints.hip,
            stance_center=joints.center,
            swing_center=joints.swing_center,
            stance_knee=joints.hip - self.thigh_length * up(q[0]),
            swing_knee=joints.knee,
        )

    def guard(self, phase, q, qd):
        if phase == KNEE_FREE:
            # Knee flexion (thigh minus shank angle): zero with the knee straight at
            # the start of the swing, positive while flexed; the knee strike is its
            # down-crossing (a crossing from zero does not count).
            return q[1] - q[2]
        return heel_strike_guard(q[0], q[1])

    def impact_plan(self, phase):
        if phase == KNEE_FREE:
            return KNEE_LOCKED, False, lambda q: q[:2]
        return KNEE_LOCKED, True, lambda q: q[::-1]

    def enter(self, phase, q, qd):
        if phase == KNEE_FREE:
            # After heel strike the new swing knee is released, straight and at rest
            # relative to the thigh.
            return jnp.stack([q[0], q[1], q[1]]), jnp.stack([qd[0], qd[1], qd[1]])
        return q, qd

    def swap_permutation(self):
        return (0, 3, 4, 1, 2)

    def default_guess(self):
        # Two anchor gaits, in dimensionless rates (× sqrt(L/g)): Hsu Chen's stable
        # gait at slope 0.0504 and the GB/T walker's period-1 gait at slope 0.2 (the
        # one its long-run walk stays near; its other period-1 gait, q1 ≈ 0.676, is
        # a saddle from which the walker falls within a few steps). Between and
        # beyond them the guess is interpolated in slope; far from both, take a guess
        # from `jaxwalk.simulate` or follow a branch by continuation.
        s0, s1 = 0.0504, 0.2
        g0 = jnp.array([0.238534, -0.354240, -0.018437])
        g1 = jnp.array([0.771108, -0.648875, 0.379990])
        w = jnp.clip((self.slope - s0) / (s1 - s0), -0.5, 1.5)
        scale = jnp.array([1.0, 1.0, 1.0]) / jnp.array(
            [1.0, self.time_scale(), self.time_scale()]
        )
        return (g0 + w * (g1 - g0)) * scale

    @classmethod
    def anchor(cls):
        # The GB/T 17245-2004 female walker (`jaxwalk.presets.gb_female()`: foot
        # radius 0.4 x leg length, slope 0.2, g = 9.8) and its period-1 gait
        # (find_gait, tol 1e-10).
        leg = GBT_FEMALE["thigh_length"] + GBT_FEMALE["shank_length"]
        walker = cls(
            **GBT_FEMALE, hip_mass=0.0, foot_radius=0.4 * leg, slope=0.2, gravity=9.8
        )
        return walker, (0.7711081033, -2.2973146264, 1.3453405562)

    def leg_scaling(self, s):
        return {
            **segment_changes(self, "thigh", self.thigh_length * s),
            **segment_changes(self, "shank", self.shank_length * s),
        }

    def validation_errors(self):
        lt, ls = self.thigh_length, self.shank_length
        mt, ms = self.thigh_mass, self.shank_mass
        ct, cs = self.thigh_com, self.shank_com
        # Attainable inertia: any mass distribution on a segment [0, l] with its CoM
        # at c has a CoM inertia of at most m c (l - c) (all mass at the two ends);
        # zero (a point mass) is attainable.
        return [
            ("thigh_mass", mt > 0, "thigh_mass > 0"),
            ("shank_mass", ms > 0, "shank_mass > 0"),
            ("hip_mass", self.hip_mass >= 0, "hip_mass >= 0"),
            ("thigh_length", lt > 0, "thigh_length > 0"),
            ("shank_length", ls > 0, "shank_length > 0"),
            (
                "thigh_com",
                (ct >= 0) & (ct <= lt),
                "0 <= thigh_com <= thigh_length (CoM within the thigh)",
            ),
            (
                "shank_com",
                (cs >= 0) & (cs <= ls),
                "0 <= shank_com <= shank_length (CoM within the shank)",
            ),
            (
                "thigh_inertia",
                (self.thigh_inertia >= 0)
                & (self.thigh_inertia <= mt * ct * (lt - ct) * (1 + 1e-12)),
                "0 <= thigh_inertia <= thigh_mass*thigh_com*(thigh_length-thigh_com) "
                "(attainable by mass on the segment)",
            ),
            (
                "shank_inertia",
                (self.shank_inertia >= 0)
                & (self.shank_inertia <= ms * cs * (ls - cs) * (1 + 1e-12)),
                "0 <= shank_inertia <= shank_mass*shank_com*(shank_length-shank_com) "
                "(attainable by mass on the segment)",
            ),
            (
                "foot_radius",
                (self.foot_radius >= 0) & (self.foot_radius < lt + ls),
                "0 <= foot_radius < thigh_length + shank_length",
            ),
            ("slope", abs(self.slope) < np.pi / 2, "|slope| < π/2"),
            ("gravity", self.gravity > 0, "gravity > 0"),
        ]
