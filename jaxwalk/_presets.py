"""Preset walkers from published body-segment data.

Two sources of segment masses, lengths, centres of mass and inertias:

- GB/T 17245-2004 (the paper's reference: "Human Body Inertia Parameters for
  Adults"), the Chinese national standard of body-segment inertial parameters of
  adults, men and women. The paper this project starts from builds its walker from
  the standard's adult-female thigh and shank, its Table 1 (`gb_female`,
  `GBT_FEMALE`; `from_body(..., table="gbt17245")` scales them to a body).
- de Leva P. (1996), "Adjustments to Zatsiorsky-Seluyanov's segment inertia
  parameters", *Journal of Biomechanics* 29(9): 1223-1230: segment parameters as
  fractions of stature and body mass, male and female, so that a walker can be
  built for any person from their height and mass (`from_body`, `DE_LEVA`).
"""

import equinox as eqx

from ._models._kneed import GBT_FEMALE, KneedWalker

__all__ = ["gb_female", "from_body", "leg_properties", "LegProperties", "DE_LEVA"]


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


# de Leva P (1996) "Adjustments to Zatsiorsky-Seluyanov's segment inertia
# parameters", J Biomech 29(9):1223-1230, Table 4. Thigh: hip joint centre to knee
# joint centre; shank: knee joint centre to lateral malleolus. Mass: % of body mass;
# CoM: % of segment length from the proximal joint; gyration: sagittal radius of
# gyration about the CoM, % of segment length; length: mean segment length of the
# reference sample (mm), whose mean stature was 1741 mm (male) / 1735 mm (female).
# Cross-checked against BMClab/BMC data/BSP_ZdeLeva.txt, pyomeca/biobuddy de_leva.py
# and the Visual3D documentation of the adjusted Zatsiorsky-Seluyanov parameters.
# (Some authors read de Leva's "transverse" column as the flexion axis: thigh F
# 36.4 %, shank M 24.9 % / F 26.7 %, at most 4 % in inertia.)
DE_LEVA = {
    "male": dict(
        stature=1741.0,
        thigh=dict(mass=14.16, com=40.95, gyration=32.9, length=422.2),
        shank=dict(mass=4.33, com=44.59, gyration=25.5, length=434.0),
        foot_mass=1.37,
    ),
    "female": dict(
        stature=1735.0,
        thigh=dict(mass=14.78, com=36.12, gyration=36.9, length=368.5),
        shank=dict(mass=4.81, com=44.16, gyration=27.1, length=432.3),
        foot_mass=1.29,
    ),
}

#: Ankle (malleolus) height above the sole as a fraction of stature: Winter,
#: Biomechanics and Motor Control of Human Movement (Fig 4.1, after Drillis & Contini
#: 1966): 0.039 H.
ANKLE_HEIGHT = 0.039


def from_body(
    height: float,
    mass: float,
    sex: str,
    *,
    table: str = "de_leva",
    thigh_length: float | None = None,
    shank_length: float | None = None,
    include_foot: bool = False,
    foot_radius: float | None = None,
    slope: float = 0.2,
    gravity: float = 9.8,
    reference_height: float = 1.570,
    reference_mass: float = 52.0,
) -> KneedWalker:
    """A kneed walker built from a person's height (m), mass (kg) and sex.

    **Arguments:**

    - `table`: `"de_leva"` (de Leva 1996, male or female) or `"gbt17245"` (the
      paper's Table 1, female only, scaled: lengths by `height / reference_height`,
      masses by `mass / reference_mass`, inertias by mass × length²).
    - `thigh_length`, `shank_length`: measured lengths (m) that override the table
      (hip to knee; knee to sole, i.e. shank + foot height). The segment's CoM
      fraction and radius of gyration are kept.
    - `include_foot`: add the foot's mass (de Leva) as a point mass at the ankle.
    - `foot_radius`: m, default `0.4 × leg length` (the paper's base case).
    - `reference_height`, `reference_mass`: the stature and mass the GB/T Table 1
      values belong to. The paper does not give them; the defaults (1.570 m, 52 kg)
      are the GB 10000-88 adult female medians as commonly quoted, *not verified
      against the standard*: with them, `from_body(1.57, 52, "female",
      table="gbt17245")` is exactly `gb_female()`.

    For de Leva the shank runs knee → lateral malleolus, so the walker's shank (knee
    to sole) adds the ankle height `0.039 × height` below it; the segment's mass,
    CoM (from the knee) and inertia are those of the shank proper.

    **Returns:** a `KneedWalker` with `hip_mass = 0` (the paper's choice).

    **Raises:** `ValueError` for a non-positive height or mass, an unknown sex or
    table, or a table without that sex.
    """
    for name, v in (("height", height), ("mass", mass)):
        if not (isinstance(v, int | float) and v > 0 and v == v):
            raise ValueError(f"{name} must be a positive number (m, kg), got {v!r}")
    sex = str(sex).lower()
    if sex not in ("male", "female"):
        raise ValueError(f"sex must be 'male' or 'female', got {sex!r}")
    if table == "de_leva":
        t = DE_LEVA[sex]
        scale = 1000.0 * height / t["stature"]  # mm of the table -> m of this body
        seg = {}
        for name in ("thigh", "shank"):
            p = t[name]
            length = p["length"] * scale / 1000.0
            seg[name] = dict(
                mass=p["mass"] / 100 * mass,
                length=length,
                com=p["com"] / 100 * length,
                inertia=p["mass"] / 100 * mass * (p["gyration"] / 100 * length) ** 2,
            )
        ankle = ANKLE_HEIGHT * height
        if include_foot:
            s = seg["shank"]
            mf = t["foot_mass"] / 100 * mass
            at = s["length"]  # the ankle, measured from the knee
            total = s["mass"] + mf
            com = (s["mass"] * s["com"] + mf * at) / total
            inertia = (
                s["inertia"] + s["mass"] * (s["com"] - com) ** 2 + mf * (at - com) ** 2
            )
            seg["shank"] = dict(
                mass=total, length=s["length"], com=com, inertia=inertia
            )
        seg["shank"]["length"] += ankle
    elif table == "gbt17245":
        if sex != "female":
            raise ValueError(
                "table 'gbt17245' holds only the adult female values of the paper's "
                "Table 1; use table='de_leva' for a male body"
            )
        if include_foot:
            raise ValueError(
                "table 'gbt17245' has no foot segment; use include_foot=False"
            )
        ls, ms = height / reference_height, mass / reference_mass
        g = GBT_FEMALE
        seg = {
            name: dict(
                mass=g[f"{name}_mass"] * ms,
                length=g[f"{name}_length"] * ls,
                com=g[f"{name}_com"] * ls,
                inertia=g[f"{name}_inertia"] * ms * ls**2,
            )
            for name in ("thigh", "shank")
        }
    else:
        raise ValueError(f"table must be 'de_leva' or 'gbt17245', got {table!r}")
    for name, measured in (("thigh", thigh_length), ("shank", shank_length)):
        if measured is not None:
            if not measured > 0:
                raise ValueError(
                    f"{name}_length must be positive (m), got {measured!r}"
                )
            s = measured / seg[name]["length"]
            seg[name] = dict(
                mass=seg[name]["mass"],
                length=measured,
                com=seg[name]["com"] * s,
                inertia=seg[name]["inertia"] * s**2,
            )
    leg = seg["thigh"]["length"] + seg["shank"]["length"]
    fields = {f"{n}_{k}": v for n, p in seg.items() for k, v in p.items()}
    return KneedWalker(
        **fields,
        hip_mass=0.0,
        foot_radius=0.4 * leg if foot_radius is None else foot_radius,
        slope=slope,
        gravity=gravity,
    )
