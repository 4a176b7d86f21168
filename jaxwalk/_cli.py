"""The `jaxwalk` command: gaits, sensitivities and walks from a terminal."""

import argparse
import dataclasses
import json
import os
import sys

import numpy as np

__all__ = ["main"]

MODELS = ("kneed", "compass", "simplest")
PRESETS = ("gb-female", "none")


class UserError(Exception):
    """Bad input from the user: exit code 2, a message, no traceback."""


def _build_model(args):
    import jaxwalk as jw

    if args.params is not None:
        try:
            model = jw.load_model(args.params)
        except ValueError as e:
            raise UserError(str(e)) from None
    elif args.model == "kneed":
        model = (
            jw.presets.gb_female() if args.preset == "gb-female" else jw.KneedWalker()
        )
    elif args.model == "compass":
        model = jw.CompassWalker()
    else:
        model = jw.SimplestWalker(0.009)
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
    try:
        return dataclasses.replace(model, **changes) if changes else model
    except ValueError as e:
        raise UserError(str(e)) from None


def _jsonable(x):
    a = np.asarray(x)
    if np.iscomplexobj(a):
        return [[float(v.real), float(v.imag)] for v in a.ravel()]
    return a.tolist()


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
        "residual": float(gait.residual),
    }


def _write_out(args, data):
    import jaxwalk as jw

    if args.out is None:
        return
    try:
        jw.write_json(args.out, data, force=args.force)
    except FileExistsError as e:
        raise UserError(str(e)) from None


def _no_gait(gait, args):
    import jaxwalk as jw

    print(
        f"No verified gait: {jw.RESULTS[gait.result]}\n"
        f"Tried Newton from {'the default guess' if args.guess is None else args.guess}"
        f" (period {args.period}). Next: pass --guess Q1,Q1DOT,Q2DOT (e.g. a state "
        "from `jaxwalk walk`), try a nearby slope with --set slope=..., or "
        "--period 2.",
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


def _cmd_gait(args, model):
    import jaxwalk as jw

    gait = jw.find_gait(
        model, _parse_guess(args.guess), period=args.period, throw=False
    )
    _write_out(args, {"model": jw.model_to_dict(model), "gait": _gait_dict(gait)})
    if args.json:
        print(json.dumps(_gait_dict(gait), indent=2))
    else:
        source = args.params or (args.preset if args.model == "kneed" else args.model)
        print(f"{type(model).__name__} ({source})")
        print(gait)
    return 0 if gait.result == jw.RESULTS.successful else _no_gait(gait, args)


def _cmd_sensitivity(args, model):
    import jaxwalk as jw

    sens = jw.sensitivity(
        model,
        args.output,
        guess=_parse_guess(args.guess),
        period=args.period,
        throw=False,
    )
    if sens.gait.result != jw.RESULTS.successful:
        return _no_gait(sens.gait, args)
    rows = [{"field": f, "derivative": d, "elasticity": e} for f, d, e in sens.table()]
    _write_out(
        args,
        {
            "model": jw.model_to_dict(model),
            "output": args.output,
            "value": float(sens.value),
            "rows": rows,
        },
    )
    if args.json:
        print(
            json.dumps(
                {
                    "output": args.output,
                    "value": float(sens.value),
                    "rows": [
                        {"field": f, "derivative": d, "elasticity": e}
                        for f, d, e in sens.table()
                    ],
                },
                indent=2,
            )
        )
    else:
        print(sens)
    return 0


def _cmd_simulate(args, model):
    import jaxwalk as jw

    sim = jw.simulate(model, _parse_guess(args.guess), steps=args.steps)
    table = sim.table()
    if args.json:
        print(
            json.dumps(
                {k: _jsonable(v) if k != "result" else v for k, v in table.items()}
            )
        )
    else:
        print(f"{'step':>5}{'time s':>12}{'length m':>12}{'speed m/s':>12}  result")
        for i in range(len(table["step"])):
            print(
                f"{table['step'][i]:>5}{table['step_time_s'][i]:>12.6f}"
                f"{table['step_length_m'][i]:>12.6f}{table['speed_m_per_s'][i]:>12.6f}"
                f"  {table['result'][i]}"
            )
    return 0 if bool(np.all(np.asarray(sim.alive))) else 1


def _parser():
    p = argparse.ArgumentParser(
        prog="jaxwalk",
        description="Passive dynamic walkers: gaits, stability and exact sensitivities.",
    )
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
    common.add_argument("--json", action="store_true", help="machine-readable output")
    common.add_argument(
        "--params", metavar="FILE", help="a .json/.toml parameter file (see load_model)"
    )
    common.add_argument(
        "--out", metavar="FILE", help="also write the result as JSON to FILE"
    )
    common.add_argument("--force", action="store_true", help="overwrite --out FILE")
    sub = p.add_subparsers(dest="command", required=True)
    sub.add_parser("gait", parents=[common], help="find a periodic gait")
    s = sub.add_parser("sensitivity", parents=[common], help="d output / d field")
    s.add_argument(
        "--output",
        default="speed",
        choices=(
            "speed",
            "slope_speed",
            "step_time",
            "step_length",
            "froude",
            "spectral_radius",
        ),
    )
    w = sub.add_parser("simulate", parents=[common], help="simulate steps from a state")
    w.add_argument("--steps", type=int, default=10)
    return p


def main(argv=None):
    """Entry point of the `jaxwalk` console script; returns the exit code."""
    args = _parser().parse_args(argv)
    if args.period < 1:
        print("jaxwalk: error: --period must be >= 1", file=sys.stderr)
        return 2
    os.environ.setdefault("JAX_ENABLE_X64", "1")
    import jax

    # An application may set global config: fixed points need float64. (JAX's
    # persistent compilation cache does not help here: executables holding
    # equinox error callbacks are not cached.)
    jax.config.update("jax_enable_x64", True)
    try:
        model = _build_model(args)
        command = {
            "gait": _cmd_gait,
            "sensitivity": _cmd_sensitivity,
            "simulate": _cmd_simulate,
        }[args.command]
        return command(args, model)
    except UserError as e:
        print(f"jaxwalk: error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
