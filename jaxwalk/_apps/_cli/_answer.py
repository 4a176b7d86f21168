"""How a command answers: the text or the JSON on stdout (with its inputs and
versions), the files it writes, and the one message of a gait that was not found."""

import json
import os
import sys

from ._arguments import UserError, writing
from ._serialise import inputs, versions

__all__ = [
    "document",
    "emit",
    "header",
    "no_gait",
    "save_plot",
    "write_csv",
    "write_out",
]


def header(args, model):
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


def document(args, model, data: dict) -> dict:
    """`data` with what it was computed from: `inputs` (the walker's fields with
    their units, the options given) and `versions`."""
    return {**data, "inputs": inputs(args, model), "versions": versions()}


def emit(args, model, data: dict, text):
    """The command's answer on stdout: `data` as JSON (with its inputs and
    versions) with `--json`, else `text`."""
    if args.json:
        print(json.dumps(document(args, model, data), indent=2))
    else:
        print(text)


def write_out(args, model, data: dict):
    """`--out FILE`: `data`, its inputs and versions as JSON (an existing file needs
    `--force`)."""
    import jaxwalk as jw

    if args.out is None:
        return
    with writing(args.out):
        jw.write_json(args.out, document(args, model, data), force=args.force)


def write_csv(args, frame):
    """`--csv FILE`: a pandas DataFrame as CSV, atomically (an existing file needs
    `--force`)."""
    from ..._io import write_text

    if getattr(args, "csv", None) is None:
        return
    with writing(args.csv):
        write_text(args.csv, frame.to_csv(index=False), force=args.force)


def save_plot(args, draw):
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


def _hints(args):
    # What to try next, never what was just tried.
    hints = []
    if args.strategy != "auto":
        hints.append(
            "--strategy auto (Newton, then homotopy from the anchor walker, then "
            "a walk of the released walker)"
        )
    if args.guess is None:
        hints.append("--guess Q1,Q1DOT,Q2DOT (e.g. a state from `jaxwalk walk`)")
    if args.period == 1:
        hints.append("--period 2 (a period-doubled gait)")
    hints.append("a nearby walker (e.g. --set slope=...)")
    return hints[:2]


def no_gait(args, model, gait):
    """Exit code 1 and one message on stderr: the result code in words, what was
    tried, and what to try next. With `--json`, the same as a JSON object on
    stdout; no table of NaN."""
    import jaxwalk as jw

    why = jw.RESULTS[gait.result] or f"a period-{gait.period} gait, not period 1"
    start = "the walker's own guess" if args.guess is None else f"--guess {args.guess}"
    tried = f"--strategy {args.strategy} from {start}, --period {args.period}"
    hints = _hints(args)
    print(
        f"No verified gait: {why}. Tried {tried}. Next: {' or '.join(hints)}.",
        file=sys.stderr,
    )
    if args.json:
        data = {"result": why, "tried": tried, "next": hints}
        print(json.dumps(document(args, model, data), indent=2))
    return 1
