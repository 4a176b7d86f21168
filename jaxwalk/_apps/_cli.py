"""The `jaxwalk` command: gaits, sensitivities and walks from a terminal.

pandas and matplotlib are imported by the commands that write tables and plots, not
here: pandas alone is 0.3 s of every command's start.
"""

import argparse
import contextlib
import dataclasses
import json
import logging
import os
import sys

import numpy as np

from .._axes import DERIVED
from .._boundary import BOUNDARY_KINDS
from .._io import PRESETS, base_model
from .._models import MODELS
from .._sensitivity import OUTPUTS
from .._strategies import STRATEGIES, STRATEGY_NAMES

__all__ = ["main"]


#: The derived axes, for the help of the options that take an axis name.
_DERIVED = ", ".join(DERIVED)


class UserError(Exception):
    """Bad input from the user: exit code 2, a message, no traceback."""


def _build_model(args):
    import jaxwalk as jw

    if args.params is not None and args.body is not None:
        raise UserError("pass either --params FILE or --body HEIGHT,MASS,SEX, not both")
    if args.body is not None and args.model != "kneed":
        raise UserError(
            f"--body builds a kneed walker; it cannot be used with --model {args.model}"
        )
    if args.params is not None:
        model = jw.load_model(args.params)
    elif args.body is not None:
        model = jw.presets.from_body(*_parse_body(args.body), table=args.table)
    else:
        # The kneed walker's preset; each other class's anchor walker (Bhounsule's
        # compass walker, Garcia's simplest walker at slope 0.009).
        preset = args.preset if args.model == "kneed" else None
        model = base_model(args.model, preset)
    fields = [f.name for f in dataclasses.fields(model)]
    changes = {}
    for item in args.set or []:
        if "=" not in item:
            raise UserError(f"--set expects FIELD=VALUE, got {item!r}")
        name, value = item.split("=", 1)
        name = name.strip()
        if name not in fields:
            raise UserError(
                f"unknown field {name!r} for {type(model).__name__}; valid fields: "
                + ", ".join(fields)
            )
        try:
            changes[name] = float(value)
        except ValueError:
            raise UserError(f"--set {name}: {value!r} is not a number") from None
    return dataclasses.replace(model, **changes) if changes else model


def _parse_body(text):
    """`HEIGHT,MASS,SEX` (m, kg, female|male) for `presets.from_body`."""
    parts = [p.strip() for p in text.split(",")]
    if len(parts) != 3:
        raise UserError(
            f"--body expects HEIGHT,MASS,SEX (m, kg, female|male), e.g. "
            f"1.70,60,female; got {text!r}"
        )
    try:
        height, mass = float(parts[0]), float(parts[1])
    except ValueError:
        raise UserError(
            f"--body: height and mass must be numbers (m, kg); got {text!r}"
        ) from None
    return height, mass, parts[2].lower()


def _jsonable(x):
    a = np.asarray(x)
    if np.iscomplexobj(a):
        return [[float(v.real), float(v.imag)] for v in a.ravel()]
    return a.tolist()


def _finite_or_none(x):
    x = float(x)
    return x if np.isfinite(x) else None


def _gait_dict(gait):
    import jaxwalk as jw

    return {
        "result": jw.RESULTS[gait.result] or "verified",
        "period": gait.period,
        "speed_m_per_s": float(gait.speed),
        "slope_speed_m_per_s": float(gait.slope_speed),
        "step_time_s": float(gait.step_time),
        "step_length_m": float(gait.step_length),
        "froude": float(gait.froude),
        "state": _jsonable(gait.state),
        "multipliers": _jsonable(gait.multipliers),
        "spectral_radius": float(gait.spectral_radius),
        "stable": bool(gait.stable),
        "foot_arc_rad": float(gait.foot_arc),
        "min_hip_height_m": float(gait.min_hip_height),
        # null when the foot has no mid-swing dip (+inf is not JSON)
        "swing_clearance_m": _finite_or_none(gait.swing_clearance),
        "swing_clearance_time_s": _finite_or_none(gait.swing_clearance_time),
        "residual": float(gait.residual),
        "strategy": STRATEGY_NAMES[int(gait.strategy)],
        "strides": int(gait.strides),
    }


@contextlib.contextmanager
def _writing(path):
    """An unwritable or existing output file is the user's error (exit 2)."""
    try:
        yield
    except FileExistsError as e:
        raise UserError(str(e)) from None
    except OSError as e:
        raise UserError(
            f"cannot write {str(path)!r}: {e.strerror or e}; choose a writable path"
        ) from None


def _write_out(args, data):
    import jaxwalk as jw

    if args.out is None:
        return
    with _writing(args.out):
        jw.write_json(args.out, data, force=args.force)


def _no_gait(gait, args):
    import jaxwalk as jw

    print(
        f"No verified gait: {jw.RESULTS[gait.result]}\n"
        f"Tried strategy {args.strategy!r} from "
        f"{'the default guess' if args.guess is None else args.guess}"
        f" (period {args.period}). Next: pass --guess Q1,Q1DOT,Q2DOT (e.g. a state "
        "from `jaxwalk walk`), try a nearby slope with --set slope=..., "
        "--strategy auto, or --period 2.",
        file=sys.stderr,
    )
    return 1


def _parse_guess(text):
    if text is None:
        return None
    try:
        values = [float(v) for v in text.split(",")]
    except ValueError:
        raise UserError(
            f"--guess expects three numbers Q1,Q1DOT,Q2DOT, got {text!r}"
        ) from None
    if len(values) != 3:
        raise UserError(f"--guess expects three numbers Q1,Q1DOT,Q2DOT, got {text!r}")
    return np.array(values)


def _integrator(args, base=None):
    """`base` (default `Integrator()`) with the foot-clearance options given; the
    same object when none is (so the stored programs are the same)."""
    import jaxwalk as jw

    base = jw.Integrator() if base is None else base
    changes = {}
    if args.min_swing_clearance is not None:
        changes["min_swing_clearance"] = args.min_swing_clearance
    if args.swing_foot_arc is not None:
        changes["swing_foot_arc"] = args.swing_foot_arc
    if not changes:
        return base
    try:
        return dataclasses.replace(base, **changes)
    except ValueError as e:
        raise UserError(str(e)) from None


def _cmd_gait(args, model):
    import jaxwalk as jw

    gait = jw.find_gait(
        model,
        _parse_guess(args.guess),
        period=args.period,
        strategy=args.strategy,
        integrator=_integrator(args),
        throw=False,
    )
    _write_out(args, {"model": jw.model_to_dict(model), "gait": _gait_dict(gait)})
    if args.json:
        print(json.dumps(_gait_dict(gait), indent=2))
    else:
        print(_header(args, model))
        print(gait)
    return 0 if gait.result == jw.RESULTS.successful else _no_gait(gait, args)


def _cmd_sensitivity(args, model):
    import jaxwalk as jw

    sens = jw.sensitivity(
        model,
        args.output,
        guess=_parse_guess(args.guess),
        period=args.period,
        strategy=args.strategy,
        integrator=_integrator(args),
        throw=False,
    )
    if sens.gait.result != jw.RESULTS.successful:
        return _no_gait(sens.gait, args)
    rows = [{"field": f, "derivative": d, "elasticity": e} for f, d, e in sens.table()]
    data = {"output": args.output, "value": float(sens.value), "rows": rows}
    _write_out(args, {"model": jw.model_to_dict(model), **data})
    _print(args, data, f"{_header(args, model)}\n{sens}")
    return 0


def _cmd_simulate(args, model):
    import jaxwalk as jw

    sim = jw.simulate(
        model, _parse_guess(args.guess), steps=args.steps, integrator=_integrator(args)
    )
    table = sim.table()
    if args.json:
        print(
            json.dumps(
                {k: _jsonable(v) if k != "result" else v for k, v in table.items()}
            )
        )
    else:
        print(
            f"{'step':>5}{'time s':>12}{'length m':>12}{'speed m/s':>12}"
            f"{'clear. mm':>11}  result"
        )
        for i in range(len(table["step"])):
            print(
                f"{table['step'][i]:>5}{table['step_time_s'][i]:>12.6f}"
                f"{table['step_length_m'][i]:>12.6f}{table['speed_m_per_s'][i]:>12.6f}"
                f"{table['swing_clearance_m'][i] * 1e3:>11.3f}  {table['result'][i]}"
            )
    return 0 if bool(np.all(np.asarray(sim.alive))) else 1


def _parse_values(text, flag):
    """`START:STOP:N` (inclusive linspace) or `V1,V2,...` as a float array."""
    try:
        if ":" in text:
            start, stop, n = text.split(":")
            n = int(n)
            if n < 1:
                raise ValueError
            return np.linspace(float(start), float(stop), n)
        return np.array([float(v) for v in text.split(",")])
    except ValueError:
        raise UserError(
            f"{flag} expects START:STOP:N or V1,V2,...; got {text!r}"
        ) from None


def _write_csv(args, frame):
    """`--csv FILE`: a pandas DataFrame as CSV, atomically (an existing file needs
    `--force`)."""
    from .._io import write_text

    if getattr(args, "csv", None) is None:
        return
    with _writing(args.csv):
        write_text(args.csv, frame.to_csv(index=False), force=args.force)


def _cmd_sweep(args, model):
    import jaxwalk as jw

    axes = {}
    for item in args.axis or []:
        if "=" not in item:
            raise UserError(
                f"--axis expects NAME=START:STOP:N or NAME=V1,V2; got {item!r}"
            )
        name, values = item.split("=", 1)
        axes[name.strip()] = _parse_values(values, "--axis")
    if not axes:
        raise UserError("sweep needs at least one --axis NAME=START:STOP:N")
    sw = jw.sweep(
        model,
        guess=_parse_guess(args.guess),
        period=args.period,
        gradients=("speed",) if args.gradients else False,
        integrator=_integrator(args),
        progress=None,
        **axes,
    )
    df = sw.to_dataframe()
    _write_csv(args, df)
    if args.json:
        print(df.to_json(orient="records", indent=2))
    else:
        cols = [c for c in df.columns if c.split(" [")[0] in axes]
        cols += ["speed [m/s]", "step_time [s]", "spectral_radius [1]", "stable"]
        if args.gradients:
            cols += [
                c
                for c in df.columns
                if c.startswith("d_speed/d_") and c.split("d_speed/d_")[1] in axes
            ]
        cols += ["result"]
        print(sw)
        print(df[cols].to_string(index=False, float_format=lambda v: f"{v:.6g}"))
    return 0 if sw.ok.any() else 1


#: The longest period a walk looks for (`walk`'s default `max_period`).
_MAX_PERIOD = 8


def _cmd_walk(args, model):
    import pandas as pd

    import jaxwalk as jw

    start = _parse_guess(args.guess)
    if start is None:
        g = jw.find_gait(model, integrator=_integrator(args), throw=False)
        start = jw.release_state(g) if g.ok else None
    if args.animate is not None:
        if not args.animate.lower().endswith((".gif", ".mp4")):
            raise UserError(
                f"--animate {args.animate!r}: the film must be .gif or .mp4"
            )
        if os.path.exists(args.animate) and not args.force:
            raise UserError(f"{args.animate!r} exists; pass --force to overwrite it")
        if args.animate_steps < 1:
            raise UserError("--animate-steps must be >= 1")
    # A short walk (a film of a few steps) still gets a classification: the
    # longest period looked for shrinks to what the kept steps can show (walk
    # needs more than 2 x max_period of them).
    transient = args.steps // 2 if args.transient is None else args.transient
    max_period = max(1, min(_MAX_PERIOD, (args.steps - transient - 1) // 2))
    w = jw.walk(
        model,
        start,
        steps=args.steps,
        transient=transient,
        max_period=max_period,
        lyapunov=args.lyapunov,
        integrator=_integrator(args, jw.WALKING),
        progress=None,
    )
    if args.animate is not None:
        import matplotlib

        matplotlib.use("Agg")
        sim = jw.simulate(
            model,
            start,
            steps=args.animate_steps,
            samples=30,
            integrator=_integrator(args),
        )
        if not bool(np.asarray(sim.alive)[0]):
            print(
                f"jaxwalk: no film: the walker fell on its first step "
                f"({jw.RESULTS[sim.result]})",
                file=sys.stderr,
            )
        else:
            jw.plot.animate(sim, model, args.animate, fps=args.fps)
            n = len(jw.plot.frames(sim, model, fps=args.fps))
            steps = int(np.sum(np.asarray(sim.alive)))
            print(f"wrote {args.animate} ({steps} steps, {n} frames)", file=sys.stderr)
    attractor = w.kind()
    if max_period < _MAX_PERIOD and int(w.period) == 0:
        # No repeat within the few periods a short walk can show: say so rather
        # than call it aperiodic.
        attractor = (
            f"too short to classify ({args.steps - transient} steps after the "
            f"transient; {2 * _MAX_PERIOD + 1} show periods up to {_MAX_PERIOD})"
        )
    data = {
        "attractor": attractor,
        "steps_walked": int(w.steps_walked),
        "mean_speed_m_per_s": float(w.mean_speed),
        "final_state": _jsonable(np.asarray(w.sections)[int(w.steps_walked) - 1])
        if int(w.steps_walked)
        else None,
    }
    if args.lyapunov:
        data["lyapunov_per_step"] = float(w.lyapunov)
        data["lyapunov_band_95"] = float(w.lyapunov_band)
    _write_out(args, data)
    if args.csv is not None:
        sections = np.asarray(w.sections)
        _write_csv(
            args,
            pd.DataFrame(
                {
                    "step": np.arange(1, len(sections) + 1),
                    "completed": np.asarray(w.alive),
                    "step_time [s]": np.asarray(w.step_time),
                    "step_length [m]": np.asarray(w.step_length),
                    "speed [m/s]": np.asarray(w.speed),
                    "q1 [rad]": sections[:, 0],
                    "q1dot [rad/s]": sections[:, 1],
                    "q2dot [rad/s]": sections[:, 2],
                }
            ),
        )
    _print(args, data, w if attractor == w.kind() else f"{w}\n  attractor: {attractor}")
    return 1 if bool(w.fell) else 0


def _cmd_bifurcation(args, model):
    import pandas as pd

    import jaxwalk as jw

    values = _parse_values(args.values, "--values")
    b = jw.bifurcation(
        model,
        args.parameter,
        values,
        steps=args.steps,
        transient=args.transient,
        guess=_parse_guess(args.guess),
        progress=None,
    )
    from .. import plot

    _save_plot(args, lambda: plot.bifurcation(b))
    data = [
        {
            "value": float(v),
            "period1_stable": bool(s),
            "period1_exists": bool(ok),
            "attractor": k,
            "mean_speed_m_per_s": float(m),
        }
        for v, s, ok, k, m in zip(
            b.values,
            np.asarray(b.branch.gait.stable),
            b.branch.ok,
            b.kinds(),
            np.asarray(b.attractor.mean_speed),
            strict=True,
        )
    ]
    _write_out(args, data)
    if args.csv is not None:
        _write_csv(
            args,
            pd.DataFrame(
                {
                    args.parameter: [r["value"] for r in data],
                    "period1_exists": [r["period1_exists"] for r in data],
                    "period1_stable": [r["period1_stable"] for r in data],
                    "attractor": [r["attractor"] for r in data],
                    "mean_speed [m/s]": [r["mean_speed_m_per_s"] for r in data],
                }
            ),
        )
    _print(args, data, b)
    return 0


def _header(args, model):
    """The walker a text answer is about: its class, where it came from, and its
    units when they are not SI."""
    if args.params:
        source = args.params
    elif args.body:
        source = f"body {args.body}"
    else:
        source = args.preset if args.model == "kneed" else args.model
    line = f"{type(model).__name__} ({source})"
    if model.units != "SI":
        line += f"\nunits: {model.units} (read m, s and m/s below in these)"
    return line


def _print(args, data, text):
    """The command's answer: `data` as JSON with `--json`, else `text`."""
    print(json.dumps(data, indent=2) if args.json else text)


def _save_plot(args, draw):
    """`--plot FILE.png`: `draw()` returns an Axes, saved at 120 dpi (an existing
    file needs `--force`)."""
    if not args.plot:
        return
    if os.path.exists(args.plot) and not args.force:
        raise UserError(f"{args.plot!r} exists; pass --force to overwrite it")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ax = draw()
    ax.figure.savefig(args.plot, dpi=120)
    plt.close(ax.figure)


def _axis_arg(text, flag):
    """`NAME=START:STOP:N` (or `NAME=V1,V2,...`): `(name, values)`."""
    name, sep, values = text.partition("=")
    if not sep or not name:
        raise UserError(f"{flag} expects NAME=START:STOP:N; got {text!r}")
    return name.strip(), _parse_values(values, flag)


def _curve_rows(c):
    a, b = c.parameters
    radius = np.max(np.abs(c.multipliers), axis=1)
    return [
        {
            a: float(p[0]),
            b: float(p[1]),
            "speed_m_per_s": float(v),
            "spectral_radius": float(r),
            "state": [float(s) for s in x],
        }
        for p, v, r, x in zip(c.points, c.speed, radius, c.states, strict=True)
    ]


def _curve_dict(c):
    return {
        "kind": c.kind,
        "family": c.family,
        "parameters": list(c.parameters),
        "stopped": list(c.stopped),
        "points": _curve_rows(c),
    }


def _cmd_atlas(args, model):
    import pandas as pd

    import jaxwalk as jw

    from .. import plot

    a = _axis_arg(args.a, "--a")
    b = _axis_arg(args.b, "--b")
    atlas = jw.atlas(model, a, b, max_points=args.max_points, progress=None)
    _save_plot(args, lambda: plot.atlas(atlas))
    fa, fb, fv = atlas.fastest_stable()
    data = {
        "parameters": list(atlas.parameters),
        "stable_fraction": atlas.stable_fraction(),
        "fastest_stable_grid_point": {a[0]: fa, b[0]: fb, "speed_m_per_s": fv},
        "curves": [_curve_dict(c) for c in atlas.curves],
    }
    _write_out(args, data)
    if args.csv is not None:
        grid_a, grid_b = np.meshgrid(*atlas.values, indexing="ij")
        _write_csv(
            args,
            pd.DataFrame(
                {
                    a[0]: grid_a.ravel(),
                    b[0]: grid_b.ravel(),
                    "gait": atlas.exists.ravel(),
                    "stable": atlas.stable.ravel(),
                    "speed [m/s]": atlas.speed.ravel(),
                    "spectral_radius": atlas.spectral_radius.ravel(),
                }
            ),
        )
    print(json.dumps(data, indent=2) if args.json else atlas)
    return 0


def _cmd_boundary(args, model):
    import pandas as pd

    import jaxwalk as jw

    from .. import plot

    names = tuple(n.strip() for n in args.parameters.split(","))
    if len(names) != 2:
        raise UserError(
            "--parameters takes two names A,B (e.g. slope,foot_radius); got "
            f"{args.parameters!r}"
        )
    bounds = None
    if args.bounds is not None:
        try:
            bounds = tuple(
                tuple(float(v) for v in part.split(":"))
                for part in args.bounds.split(",")
            )
            if len(bounds) != 2 or any(len(x) != 2 for x in bounds):
                raise ValueError
        except ValueError:
            raise UserError(
                "--bounds takes A_LO:A_HI,B_LO:B_HI (e.g. 0.1:0.3,0.25:0.4); got "
                f"{args.bounds!r}"
            ) from None
    c = jw.bifurcation_curve(
        model,
        args.kind,
        names,
        search=args.search,
        bounds=bounds,
        guess=_parse_guess(args.guess),
        period=args.period,
        max_points=args.max_points,
    )
    _save_plot(args, lambda: plot.boundary(c))
    data = _curve_dict(c)
    _write_out(args, data)
    if args.csv is not None:
        _write_csv(
            args,
            pd.DataFrame(
                {
                    names[0]: c.points[:, 0],
                    names[1]: c.points[:, 1],
                    "speed [m/s]": c.speed,
                    "spectral_radius": np.max(np.abs(c.multipliers), axis=1),
                }
            ),
        )
    if args.json:
        print(json.dumps(data, indent=2))
    else:
        print(c)
        for r in data["points"]:
            print(
                f"  {names[0]} {r[names[0]]:.8g}  {names[1]} {r[names[1]]:.8g}  "
                f"speed {r['speed_m_per_s']:.6f} m/s  |λ|max "
                f"{r['spectral_radius']:.4f}"
            )
    return 0


def _bound_arg(text):
    """`NAME=LO:HI`: `(name, (lo, hi))`."""
    name, sep, values = text.partition("=")
    parts = values.split(":")
    try:
        if not sep or not name.strip() or len(parts) != 2:
            raise ValueError
        return name.strip(), (float(parts[0]), float(parts[1]))
    except ValueError:
        raise UserError(
            f"--bound expects NAME=LOWER:UPPER (e.g. leg_length=0.77:0.87); got "
            f"{text!r}"
        ) from None


def _design_dict(d):
    def per(a):
        return dict(zip(d.parameters, (float(v) for v in a), strict=True))

    return {
        "speed_m_per_s": float(d.speed),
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
        "gait": _gait_dict(d.gait),
    }


def _cmd_design(args, model):
    import jaxwalk as jw

    if not args.bound:
        raise UserError(
            "give the design's box with --bound NAME=LOWER:UPPER (repeatable), e.g. "
            "--bound leg_length=0.77:0.87 --bound foot_radius_fraction=0.38:0.42"
        )
    bounds = dict(_bound_arg(b) for b in args.bound)
    start = {}
    for item in args.start or []:
        name, sep, value = item.partition("=")
        try:
            if not sep:
                raise ValueError
            start[name.strip()] = float(value)
        except ValueError:
            raise UserError(f"--start expects NAME=VALUE; got {item!r}") from None
    d = jw.fastest_stable(
        model,
        bounds,
        max_radius=None if args.unconstrained else args.max_radius,
        start=start,
        guess=_parse_guess(args.guess),
        max_iterations=args.max_iterations,
    )
    data = _design_dict(d)
    _write_out(args, {"model": jw.model_to_dict(d.model), **data})
    print(json.dumps(data, indent=2) if args.json else d)
    return 0


def _cmd_basin(args, model):
    import jaxwalk as jw

    from .. import plot

    try:
        coordinates = tuple(int(c) for c in args.coordinates.split(","))
    except ValueError:
        raise UserError(
            f"--coordinates takes two of 0,1,2 (q1, q1dot, q2dot); got "
            f"{args.coordinates!r}"
        ) from None
    gait = jw.find_gait(model, _parse_guess(args.guess), throw=False)
    if not bool(gait.ok) or gait.period != 1:
        return _no_gait(gait, args)
    b = jw.basin(model, gait=gait, coordinates=coordinates, span=args.span, n=args.n)
    _save_plot(args, lambda: plot.basin(b))
    names = ("q1", "q1dot", "q2dot")
    data = {
        "coordinates": [names[i] for i in b.coordinates],
        "values": [v.tolist() for v in b.values],
        "gait_state": _jsonable(b.gait.state),
        "fraction": b.fraction(),
        "outcome": np.asarray(b.outcome).tolist(),
        "outcome_codes": {"0": "fell", "1": "settles on the gait", "2": "elsewhere"},
    }
    if args.samples:
        p, lo, hi = jw.basin_fraction(
            model, gait=gait, span=args.span, samples=args.samples, seed=args.seed
        )
        data["box_fraction"] = {"fraction": p, "low_95": lo, "high_95": hi}
    _write_out(args, data)
    if args.json:
        print(json.dumps(data, indent=2))
    else:
        print(b)
        if args.samples:
            print(
                f"  box x*(1 ± {args.span:g}), {args.samples} random starts: "
                f"{100 * p:.1f} % settle (95 %: {100 * lo:.1f}-{100 * hi:.1f} %)"
            )
    return 0


def _cmd_reproduce(args):
    import jaxwalk as jw

    with _writing(args.out):
        s = jw.reproduce(
            args.out,
            points=args.points,
            steps=args.steps,
            transient=args.transient,
            force=args.force,
            progress=None,
        )
    print(f"wrote {len(s['files'])} files to {args.out}; see {args.out}/report.md")
    return 0


def _cmd_cache(args):
    from .. import _cache

    if args.action == "clear":
        n = _cache.clear_cache(stale=args.stale)
        which = " of other builds" if args.stale else ""
        print(f"removed {n} stored program(s){which} from {_cache.cache_dir()}")
        return 0
    entries = _cache.cache_entries()
    state = (
        "on"
        if _cache.cache_enabled()
        else "off (JAXWALK_CACHE=0, EQX_ON_ERROR, or JAX's compilation cache is on)"
    )
    print(f"program cache: {_cache.cache_dir()} ({state})")
    total = sum(size for _, size in entries)
    print(f"{len(entries)} program(s), {total / 2**20:.1f} MiB")
    for path, size in entries:
        print(f"  {path.name}  {size / 2**20:.1f} MiB")
    stale = _cache.stale_entries()
    if stale:
        days = _cache.STALE_AGE / 86400
        print(
            f"{len(stale)} of them ({sum(s for _, s in stale) / 2**20:.1f} MiB) from "
            "other builds (another jaxwalk, jax or jaxlib, or edited source), never "
            f"loaded by this one: deleted once unused for {days:.0f} days, or now "
            "by `jaxwalk cache clear --stale`"
        )
    return 0


def _parser():
    p = argparse.ArgumentParser(
        prog="jaxwalk",
        description="Passive dynamic walkers: gaits, stability and exact sensitivities.",
    )
    from .. import __version__

    p.add_argument("--version", action="version", version=f"jaxwalk {__version__}")
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument("--model", choices=MODELS, default="kneed")
    common.add_argument(
        "--preset",
        choices=PRESETS,
        default="gb-female",
        help="kneed walker preset (gb-female: the paper's GB/T 17245-2004 walker; "
        "none: the Hsu Chen defaults)",
    )
    common.add_argument(
        "--set",
        action="append",
        metavar="FIELD=VALUE",
        help="change a model field (repeatable)",
    )
    common.add_argument("--guess", metavar="Q1,Q1DOT,Q2DOT")
    common.add_argument("--period", type=int, default=1)
    common.add_argument(
        "--strategy",
        choices=STRATEGIES,
        default="auto",
        help="how find_gait searches: Newton from the guess, then homotopy from "
        "the anchor walker, then Newton from a walk of the released walker (auto), "
        "or only one of them",
    )
    common.add_argument(
        "--min-swing-clearance",
        type=float,
        metavar="M",
        help="strict foot-clearance rule: a step whose swing foot dips below M "
        "metres in mid-swing fails (0: not below the slope); default: report only",
    )
    common.add_argument(
        "--swing-foot-arc",
        type=float,
        metavar="RAD",
        help="the swing foot whose clearance is measured: ± RAD about the shank "
        "(0: the leg's end); default: the arc the step rolls on in stance",
    )
    common.add_argument("--json", action="store_true", help="machine-readable output")
    common.add_argument(
        "--params", metavar="FILE", help="a .json/.toml parameter file (see load_model)"
    )
    common.add_argument(
        "--body",
        metavar="HEIGHT,MASS,SEX",
        help="a kneed walker built from a body: height (m), mass (kg), female|male "
        "(presets.from_body), e.g. 1.70,60,female",
    )
    common.add_argument(
        "--table",
        choices=("de_leva", "gbt17245"),
        default="de_leva",
        help="segment table for --body (gbt17245: the paper's adult female table)",
    )
    common.add_argument(
        "--out", metavar="FILE", help="also write the result as JSON to FILE"
    )
    common.add_argument("--force", action="store_true", help="overwrite --out FILE")
    sub = p.add_subparsers(dest="command", required=True)

    def axis_option(parser, flag, metavar, what):
        # A repeatable option naming a model field or derived axis.
        parser.add_argument(
            flag,
            action="append",
            metavar=metavar,
            help=f"a model field or derived axis ({_DERIVED}){what}; repeatable",
        )

    def plot_and_table(parser, what):
        # The figure and the CSV file of a study's result.
        parser.add_argument("--plot", metavar="FILE.png")
        parser.add_argument("--csv", metavar="FILE", help=f"write the {what} as CSV")

    def command(name, help, example, shared=True):
        # A subcommand: its one-line help, an example, the shared options.
        return sub.add_parser(
            name,
            help=help,
            epilog=f"example: jaxwalk {example}",
            parents=[common] if shared else [],
        )

    command("gait", "find a periodic gait", "gait --set foot_radius=0.3 --json")
    s = command(
        "sensitivity",
        "d output / d field",
        "sensitivity --output spectral_radius --body 1.70,60,female",
    )
    s.add_argument(
        "--output",
        default="speed",
        choices=tuple(OUTPUTS),
    )
    w = command(
        "simulate", "simulate steps from a state", "simulate --steps 4 --out sim.json"
    )
    w.add_argument("--steps", type=int, default=10)
    sw = command(
        "sweep",
        "gaits on a parameter grid",
        "sweep --axis foot_radius=0.30:0.33:4 --axis slope=0.19,0.2 --gradients --csv sweep.csv",
    )
    axis_option(sw, "--axis", "NAME=START:STOP:N", "")
    sw.add_argument("--gradients", action="store_true", help="exact d speed / d field")
    sw.add_argument("--csv", metavar="FILE", help="write the table as CSV")
    wk = command(
        "walk",
        "walk many steps; classify the attractor",
        "walk --steps 6 --animate walk.gif --csv steps.csv",
    )
    wk.add_argument("--steps", type=int, default=300)
    wk.add_argument("--transient", type=int, default=None)
    wk.add_argument(
        "--animate", metavar="FILE.gif", help="film the first steps (GIF, or MP4)"
    )
    wk.add_argument("--animate-steps", type=int, default=6, help="steps in the film")
    wk.add_argument("--fps", type=float, default=20.0, help="film frames per second")
    wk.add_argument("--csv", metavar="FILE", help="write the per-step table as CSV")
    wk.add_argument(
        "--lyapunov",
        action="store_true",
        help="the largest Lyapunov exponent (tells chaos from quasi-periodic motion)",
    )
    bf = command(
        "bifurcation",
        "attractors along a parameter",
        "bifurcation --values 0.17:0.21:9 --plot bif.png --csv bif.csv",
    )
    bf.add_argument("--parameter", default="slope")
    bf.add_argument("--values", required=True, metavar="START:STOP:N")
    bf.add_argument("--steps", type=int, default=400)
    bf.add_argument("--transient", type=int, default=None)
    plot_and_table(bf, "table")
    bd = command(
        "boundary",
        "follow a stability or constraint boundary in two parameters",
        "boundary period_doubling --parameters slope,foot_radius --search 0.2 --set slope=0.15 --csv flip.csv",
    )
    bd.add_argument("kind", choices=tuple(BOUNDARY_KINDS))
    bd.add_argument(
        "--parameters",
        required=True,
        metavar="A,B",
        help="the plane: model fields or derived axes",
    )
    bd.add_argument(
        "--search",
        type=float,
        required=True,
        metavar="VALUE",
        help="continue in A from the walker's value towards VALUE to find the start",
    )
    bd.add_argument("--bounds", metavar="A_LO:A_HI,B_LO:B_HI")
    bd.add_argument("--max-points", type=int, default=40, help="per direction")
    plot_and_table(bd, "curve")
    at = command(
        "atlas",
        "where stable gaits exist in a plane of two parameters, and what bounds them",
        "atlas --a slope=0.1:0.24:15 --b foot_radius=0.2:0.45:11 --plot atlas.png",
    )
    at.add_argument("--a", required=True, metavar="NAME=START:STOP:N")
    at.add_argument("--b", required=True, metavar="NAME=START:STOP:N")
    at.add_argument("--max-points", type=int, default=60, help="per curve direction")
    plot_and_table(at, "grid")
    ds = command(
        "design",
        "the fastest walker in a box of body measures whose gait is stable",
        "design --bound leg_length=0.77:0.87 --bound shank_ratio=0.42:0.46 --bound slope=0.1:0.25 --max-radius 0.9",
    )
    axis_option(ds, "--bound", "NAME=LOWER:UPPER", " and its range")
    ds.add_argument(
        "--max-radius",
        type=float,
        default=0.9,
        help="the limit on the spectral radius of the gait (default 0.9)",
    )
    ds.add_argument(
        "--unconstrained", action="store_true", help="no stability limit: fastest only"
    )
    ds.add_argument(
        "--start", action="append", metavar="NAME=VALUE", help="the first design"
    )
    ds.add_argument("--max-iterations", type=int, default=60)
    bs = command(
        "basin",
        "where walks released around the gait go: its basin of attraction",
        "basin --set slope=0.15 --n 21 --span 0.5 --samples 256 --plot basin.png",
    )
    bs.add_argument(
        "--coordinates",
        default="0,1",
        metavar="I,J",
        help="the two section coordinates of the slice (0: q1, 1: q1dot, 2: q2dot)",
    )
    bs.add_argument("--n", type=int, default=21, help="grid points per coordinate")
    bs.add_argument(
        "--span", type=float, default=0.5, help="the box x*(1 ± span) (relative)"
    )
    bs.add_argument(
        "--samples",
        type=int,
        default=0,
        help="also the box's fraction from N random starts",
    )
    bs.add_argument("--seed", type=int, default=0)
    bs.add_argument("--plot", metavar="FILE.png")
    rp = command(
        "reproduce",
        "the paper's Figs 4-7 study, figures and report",
        "reproduce --out study --points 5",
        shared=False,
    )
    rp.add_argument("--out", required=True, metavar="DIR")
    rp.add_argument("--points", type=int, default=11)
    rp.add_argument("--steps", type=int, default=300)
    rp.add_argument("--transient", type=int, default=200)
    rp.add_argument("--force", action="store_true", help="overwrite existing files")
    ch = command(
        "cache",
        "the stored compiled programs: info (default) or clear",
        "cache clear",
        shared=False,
    )
    ch.add_argument("action", nargs="?", choices=("info", "clear"), default="info")
    ch.add_argument(
        "--stale",
        action="store_true",
        help="clear: only the programs of other builds (old versions, edited source)",
    )
    for command in sub.choices.values():
        # The example under each command's --help stays one copyable line.
        command.formatter_class = argparse.RawDescriptionHelpFormatter
    return p


def _announce_compiles(stream):
    """Print the program store's notes (a program compiled for want of a stored
    one, and how long it took) on `stream`: a first run waits 15-50 s on a compile
    and should say so. Once a process."""
    log = logging.getLogger("jaxwalk._cache")
    if any(getattr(h, "_jaxwalk_cli", False) for h in log.handlers):
        return
    handler = logging.StreamHandler(stream)
    handler.setFormatter(logging.Formatter("jaxwalk: %(message)s"))
    handler._jaxwalk_cli = True
    log.addHandler(handler)
    log.setLevel(logging.INFO)


def main(argv=None):
    """Entry point of the `jaxwalk` console script; returns the exit code."""
    args = _parser().parse_args(argv)
    # On a terminal, as the progress bars (`JAXWALK_NO_PROGRESS` silences both).
    if sys.stderr.isatty() and not os.environ.get("JAXWALK_NO_PROGRESS"):
        _announce_compiles(sys.stderr)
    if getattr(args, "period", 1) < 1:
        print("jaxwalk: error: --period must be >= 1", file=sys.stderr)
        return 2
    os.environ.setdefault("JAX_ENABLE_X64", "1")
    import jax

    # An application may set global config: fixed points need float64.
    jax.config.update("jax_enable_x64", True)
    try:
        if args.command == "reproduce":
            return _cmd_reproduce(args)
        if args.command == "cache":
            return _cmd_cache(args)
        model = _build_model(args)
        command = {
            "gait": _cmd_gait,
            "sensitivity": _cmd_sensitivity,
            "simulate": _cmd_simulate,
            "sweep": _cmd_sweep,
            "walk": _cmd_walk,
            "bifurcation": _cmd_bifurcation,
            "boundary": _cmd_boundary,
            "atlas": _cmd_atlas,
            "design": _cmd_design,
            "basin": _cmd_basin,
        }[args.command]
        return command(args, model)
    except (UserError, ValueError) as e:
        # jaxwalk's functions raise ValueError only for bad input, with a message
        # that says what to change: the command reports it without a traceback.
        print(f"jaxwalk: error: {e}", file=sys.stderr)
        return 2


def console():
    """The `jaxwalk` console script."""
    raise SystemExit(main())


if __name__ == "__main__":
    console()
