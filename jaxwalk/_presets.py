"""Preset walkers from published body-segment data."""

import equinox as eqx

from ._models._kneed import KneedWalker

__all__ = ["gb_female", "leg_properties", "LegProperties"]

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


def gb_female(
    *, foot_radius: float | None = None, slope: float = 0.2, gravity: float = 9.8
) -> KneedWalker:
    """The paper's walker: GB/T 17245-2004 adult female legs, `hip_mass = 0`.

    **Arguments:**

    - `foot_radius`: m; default `0.4 × leg length` (= 0.312728 m), the paper's base
      case. (Its figures use r = 0.40-0.42 m instead; pass `foot_radius=0.40`.)
    - `slope`: rad (paper: 0.2). `gravity`: m/s² (paper: 9.8).

    **Returns:** a `KneedWalker`.
    """
    leg = GBT_FEMALE["thigh_length"] + GBT_FEMALE["shank_length"]
    r = 0.4 * leg if foot_radius is None else foot_radius
    return KneedWalker(
        **GBT_FEMALE, hip_mass=0.0, foot_radius=r, slope=slope, gravity=gravity
    )


class LegProperties(eqx.Module):
    """The whole (straight) leg as one rigid body, as the paper computes it.

    `length` (m), `mass` (kg), `com` (m from the hip), `inertia` (kg m², about the
    leg's own CoM, by the parallel-axis theorem).
    """

    length: float
    mass: float
    com: float
    inertia: float


def leg_properties(model: KneedWalker) -> LegProperties:
    """Length, mass, CoM (from the hip) and CoM inertia of the straight leg."""
    mt, ms = model.thigh_mass, model.shank_mass
    lt = model.thigh_length
    ct, cs = model.thigh_com, model.shank_com
    mass = mt + ms
    com = (mt * ct + ms * (lt + cs)) / mass
    inertia = (
        model.thigh_inertia
        + model.shank_inertia
        + mt * (ct - com) ** 2
        + ms * (lt + cs - com) ** 2
    )
    return LegProperties(
        length=model.thigh_length + model.shank_length,
        mass=mass,
        com=com,
        inertia=inertia,
    )
