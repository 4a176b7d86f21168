"""The command line's results as JSON-ready dicts, names and units from `_outputs`:
the gait, curves, designs, and what every answer carries (its inputs and the
versions that computed it)."""

import importlib.metadata

import numpy as np

from ..._outputs import json_key, walker_inputs

__all__ = ["curve_dict", "design_dict", "inputs", "versions"]

#: The packages whose versions a result names.
PACKAGES = ("jaxwalk", "jax", "jaxlib", "diffrax", "optimistix", "equinox")


def versions() -> dict:
    """`{package: version}` of jaxwalk and the libraries that compute its results."""
    from ... import __version__

    out = {}
    for name in PACKAGES:
        if name == "jaxwalk":
            out[name] = __version__
            continue
        try:
            out[name] = importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:
            out[name] = None
    return out


def inputs(args, model) -> dict:
    """What a result was computed from: the walker (its class, where it came from,
    every field with its unit) and the solve's options that were given."""
    if args.params:
        source = f"params {args.params}"
    elif args.body:
        source = f"body {args.body} ({args.table})"
    else:
        source = f"preset {args.preset}" if args.model == "kneed" else "anchor"
    out = {
        "model": type(model).kind,
        "source": source,
        "units": model.units,
        "fields": walker_inputs(model),
    }
    for option in ("guess", "period", "strategy", "output", "steps"):
        value = getattr(args, option, None)
        if value is not None:
            out[option] = value
    return out


def _curve_rows(c):
    a, b = c.parameters
    radius = np.max(np.abs(c.multipliers), axis=1)
    speed = json_key("speed")
    return [
        {
            a: float(p[0]),
            b: float(p[1]),
            speed: float(v),
            "spectral_radius": float(r),
            "state": [float(s) for s in x],
        }
        for p, v, r, x in zip(c.points, c.speed, radius, c.states, strict=True)
    ]


def curve_dict(c) -> dict:
    """A `Curve` (a boundary in two parameters): its kind, family, why it stopped,
    and its points."""
    return {
        "kind": c.kind,
        "family": c.family,
        "parameters": list(c.parameters),
        "stopped": list(c.stopped),
        "points": _curve_rows(c),
    }


def design_dict(d) -> dict:
    """A `Design` (the fastest stable walker in a box): its optimum, the box, the
    gradients, the optimality check and its gait."""

    def per(a):
        return dict(zip(d.parameters, (float(v) for v in a), strict=True))

    return {
        json_key("speed"): float(d.speed),
        "spectral_radius": float(d.spectral_radius),
        "max_radius": d.max_radius,
        "feasible": d.feasible,
        "converged": d.converged,
        "values": per(d.values),
        "lower": per(d.lower),
        "upper": per(d.upper),
        "speed_gradient": per(d.speed_gradient),
        "radius_gradient": per(d.radius_gradient),
        "active": dict(zip(d.active, (float(m) for m in d.multipliers), strict=True)),
        "kkt_residual": float(d.kkt_residual),
        "kkt_ok": d.kkt_ok,
        "iterations": int(d.iterations),
        "evaluations": int(d.evaluations),
        "message": d.message,
        "gait": d.gait.to_dict(),
    }
