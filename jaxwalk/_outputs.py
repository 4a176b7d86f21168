"""The names and units of what jaxwalk reports: every gait output and walker field,
declared once, and the one convention that turns a name and unit into a table
column (`speed [m/s]`), a JSON key (`speed_m_per_s`) or a text label.

Depends on nothing in jaxwalk, so every layer may read it.
"""

import dataclasses
import math

import numpy as np

__all__ = [
    "FIRST_ORDER",
    "GAIT",
    "SENSITIVE",
    "STATE",
    "Quantity",
    "column",
    "derivative_unit",
    "field_unit",
    "gait_dict",
    "json_key",
    "jsonable",
    "finite_or_none",
    "walker_inputs",
]


@dataclasses.dataclass(frozen=True)
class Quantity:
    """A reported quantity: `name` (the attribute of its result), `unit` (`"1"`:
    dimensionless, `""`: none, such as a flag or a count), `description`, and
    `detail`, the few words that qualify its unit in a label
    (`"m/s (horizontal)"`)."""

    name: str
    unit: str
    description: str
    detail: str = ""

    @property
    def label(self) -> str:
        """The unit and its qualifier: `"m/s (horizontal)"`."""
        return f"{self.unit} ({self.detail})" if self.detail else self.unit


def _table(*items):
    return {q.name: q for q in items}


#: Every scalar output of a gait (`Gait`'s fields of the same names), SI units
#: (model units for a walker whose `units` are not SI).
GAIT = _table(
    Quantity("speed", "m/s", "mean horizontal speed", "horizontal"),
    Quantity("slope_speed", "m/s", "mean speed along the slope", "along the slope"),
    Quantity("step_time", "s", "mean time of a step"),
    Quantity(
        "step_length",
        "m",
        "mean step length between foot contacts, along the slope",
        "along the slope",
    ),
    Quantity("froude", "1", "Froude number speed² / (g L)"),
    Quantity(
        "spectral_radius",
        "1",
        "largest |Floquet multiplier| of the stride map",
        "max |Floquet multiplier|",
    ),
    Quantity("foot_arc", "rad", "largest stance-leg angle to the slope normal"),
    Quantity("min_hip_height", "m", "lowest hip height above the slope"),
    Quantity("swing_clearance", "m", "swing foot's lowest mid-swing height"),
    Quantity(
        "swing_clearance_time", "s", "time of that lowest height after heel strike"
    ),
    Quantity("residual", "", "max |P^k(x) - x| of the section state"),
    Quantity("energy_error", "1", "the period's relative energy balance"),
)

#: The gait outputs that are smooth functions of the fixed point and the walker
#: through one stride (`_stride.stride_outputs`), in that order.
FIRST_ORDER = ("speed", "slope_speed", "step_time", "step_length", "froude")

#: The outputs that `sensitivity` differentiates, in `jaxwalk.OUTPUTS`' order.
SENSITIVE = tuple(GAIT[n] for n in (*FIRST_ORDER, "spectral_radius"))

#: The section state `(q1, q̇1, q̇2)` just after heel strike.
STATE = (
    Quantity("q1", "rad", "stance leg angle"),
    Quantity("q1dot", "rad/s", "stance leg angular velocity"),
    Quantity("q2dot", "rad/s", "swing leg angular velocity"),
)

#: Walker fields whose unit their name's ending does not tell.
_FIELD_UNITS = {"slope": "rad", "gravity": "m/s²", "foot_radius": "m"}


def field_unit(name: str) -> str:
    """The SI unit of a walker field from its name (`thigh_mass`: `"kg"`), `""` if
    the name does not say."""
    if name in _FIELD_UNITS:
        return _FIELD_UNITS[name]
    if name.endswith("_mass"):
        return "kg"
    if name.endswith("_inertia"):
        return "kg m²"
    if name.endswith(("_length", "_com")):
        return "m"
    return ""


def column(name: str, unit: str | None = None) -> str:
    """A table column: `"speed [m/s]"` (the unit of `GAIT[name]` by default; no
    brackets where there is no unit)."""
    unit = GAIT[name].unit if unit is None else unit
    return f"{name} [{unit}]" if unit else name


def json_key(name: str, unit: str | None = None) -> str:
    """A JSON key: `"speed_m_per_s"`, `"step_time_s"`; a dimensionless or unitless
    quantity keeps its bare name (`"froude"`)."""
    unit = GAIT[name].unit if unit is None else unit
    if unit in ("", "1"):
        return name
    return f"{name}_{unit.replace('/', '_per_').replace(' ', '_')}"


def derivative_unit(output_unit: str, field: str) -> str:
    """The unit of `d output / d field`: `"m/s per m"`, `"per rad"` for a
    dimensionless output, the output's unit for a field without one."""
    per = field_unit(field)
    if not per or per == "1":
        return output_unit
    return f"per {per}" if output_unit in ("", "1") else f"{output_unit} per {per}"


def jsonable(x):
    """An array as nested lists (a complex array as `[real, imag]` pairs)."""
    a = np.asarray(x)
    if np.iscomplexobj(a):
        return [[float(v.real), float(v.imag)] for v in a.ravel()]
    return a.tolist()


def finite_or_none(x):
    """`float(x)`, or `None` where it is not finite (JSON has no inf or NaN)."""
    x = float(x)
    return x if math.isfinite(x) else None


def walker_inputs(model) -> dict:
    """`{field: {"value": v, "unit": u}}` of a walker's float fields (its own
    units where they are not SI)."""
    return {
        f.name: {"value": float(getattr(model, f.name)), "unit": field_unit(f.name)}
        for f in dataclasses.fields(model)
    }


def gait_dict(gait, *, result: str, strategy: str) -> dict:
    """One gait as JSON-ready values, units in the keys (`speed_m_per_s`).

    `result` and `strategy` are the result code and the attempt that found the gait
    in words (this module knows names and units, not codes). A clearance that does
    not exist (+inf: no mid-swing dip) is `None`."""
    out = {"result": result, "period": gait.period}
    for name in FIRST_ORDER:
        out[json_key(name)] = float(getattr(gait, name))
    out["state"] = jsonable(gait.state)
    out["multipliers"] = jsonable(gait.multipliers)
    out["spectral_radius"] = float(gait.spectral_radius)
    out["stable"] = bool(gait.stable)
    out[json_key("foot_arc")] = float(gait.foot_arc)
    out[json_key("min_hip_height")] = float(gait.min_hip_height)
    for name in ("swing_clearance", "swing_clearance_time"):
        out[json_key(name)] = finite_or_none(getattr(gait, name))
    out["residual"] = float(gait.residual)
    out["strategy"] = strategy
    out["strides"] = int(gait.strides)
    return out
