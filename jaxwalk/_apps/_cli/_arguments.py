"""The command line's words turned into a walker and values, refused before anything
is computed when they make no sense: the walker (`--model`, `--preset`, `--params`,
`--body`, `--set`), ranges, bounds, the guess, and the files the command will write.
"""

import contextlib
import dataclasses
import math
import os
import tempfile
from pathlib import Path

import numpy as np

from ..._io import base_model, load_model, with_fields

__all__ = [
    "UserError",
    "axis_arg",
    "bound_arg",
    "build_model",
    "check_outputs",
    "integrator",
    "parse_guess",
    "parse_values",
    "writing",
]


class UserError(Exception):
    """Bad input from the user: exit code 2, a message, no traceback."""


def build_model(args):
    """The walker the options name, checked: the parameter file or body or preset,
    then `--set` (through `_io.with_fields`, the parameter files' checks), then the
    rules of a passive walk on a slope.

    **Raises:** `UserError` or `ValueError` with one line naming the problem."""
    import jaxwalk as jw

    if args.params is not None and args.body is not None:
        raise UserError("pass either --params FILE or --body HEIGHT,MASS,SEX, not both")
    if args.body is not None and args.model != "kneed":
        raise UserError(
            f"--body builds a kneed walker; it cannot be used with --model {args.model}"
        )
    if args.params is not None:
        model = load_model(args.params)
    elif args.body is not None:
        model = jw.presets.from_body(**_parse_body(args.body), table=args.table)
    else:
        # The kneed walker's preset; each other class's anchor walker (Bhounsule's
        # compass walker, Garcia's simplest walker at slope 0.009).
        preset = args.preset if args.model == "kneed" else None
        model = base_model(args.model, preset)
    changes = {}
    for item in args.set or []:
        name, sep, value = item.partition("=")
        if not sep:
            raise UserError(f"--set expects FIELD=VALUE, got {item!r}")
        try:
            changes[name.strip()] = float(value)
        except ValueError:
            raise UserError(
                f"--set {name.strip()}: {value!r} is not a number"
            ) from None
    model = with_fields(model, changes)
    _refuse_impossible(model)
    return model


def _refuse_impossible(model):
    # The walker's own rules (`validation_errors`) ran when it was built; a passive
    # walker also needs a downhill slope: gravity is its only power source, and
    # beyond π/2 the slope is a wall.
    if "slope" in model.__dataclass_fields__:
        slope = float(model.slope)
        if not 0 < slope < math.pi / 2:
            raise UserError(
                f"{type(model).__name__}.slope = {slope!r} rad: a passive walker "
                "needs a downhill slope, 0 < slope < π/2 (1.5708)"
            )


def _parse_body(text):
    """`HEIGHT,MASS,SEX` (m, kg, female|male) as `presets.from_body`'s keywords."""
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
    if not (height > 0 and mass > 0 and math.isfinite(height + mass)):
        raise UserError(f"--body: height and mass must be positive; got {text!r}")
    return dict(height=height, mass=mass, sex=parts[2].lower())


def parse_guess(text):
    """`Q1,Q1DOT,Q2DOT` (rad, rad/s, rad/s) as an array, `None` for none."""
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
    if not all(math.isfinite(v) for v in values):
        raise UserError(f"--guess: every number must be finite, got {text!r}")
    return np.array(values)


def parse_values(text, flag):
    """`START:STOP:N` (inclusive linspace) or `V1,V2,...` as a float array."""
    try:
        if ":" in text:
            start, stop, n = text.split(":")
            n = int(n)
            if n < 1:
                raise ValueError
            values = np.linspace(float(start), float(stop), n)
        else:
            values = np.array([float(v) for v in text.split(",")])
        if not np.all(np.isfinite(values)):
            raise ValueError
        return values
    except ValueError:
        raise UserError(
            f"{flag} expects START:STOP:N or V1,V2,...; got {text!r}"
        ) from None


def axis_arg(text, flag):
    """`NAME=START:STOP:N` (or `NAME=V1,V2,...`): `(name, values)`."""
    name, sep, values = text.partition("=")
    if not sep or not name.strip():
        raise UserError(f"{flag} expects NAME=START:STOP:N; got {text!r}")
    return name.strip(), parse_values(values, flag)


def bound_arg(text, flag="--bound"):
    """`NAME=LOW:HIGH`: `(name, (low, high))`."""
    name, sep, values = text.partition("=")
    parts = values.split(":")
    try:
        if not sep or not name.strip() or len(parts) != 2:
            raise ValueError
        low, high = float(parts[0]), float(parts[1])
        if not (math.isfinite(low) and math.isfinite(high)):
            raise ValueError
    except ValueError:
        raise UserError(
            f"{flag} expects NAME=LOW:HIGH (e.g. leg_length=0.77:0.87); got {text!r}"
        ) from None
    if not low < high:
        raise UserError(f"{flag} {text!r}: LOW must be below HIGH")
    return name.strip(), (low, high)


def integrator(args, base=None):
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


#: The options that name a file the command writes, and the endings they take.
_FILES = {"out": None, "csv": None, "plot": None, "animate": (".gif", ".mp4")}


def check_outputs(args):
    """Refuse, before anything is computed, a file option (`--out`, `--csv`,
    `--plot`, `--animate`) that names a folder, an existing file without `--force`,
    or a place that cannot be written; and an `--out-dir` that cannot be made or
    written."""
    force = getattr(args, "force", False)
    for option, endings in _FILES.items():
        value = getattr(args, option, None)
        if value is None or (option == "out" and args.command == "reproduce"):
            continue
        flag = f"--{option}"
        path = Path(value)
        if endings and not value.lower().endswith(endings):
            raise UserError(
                f"{flag} {value!r}: the file must end in {' or '.join(endings)}"
            )
        if path.is_dir():
            raise UserError(f"{flag} {value!r} is a folder; {flag} takes a file name")
        if path.exists() and not force:
            raise UserError(f"{value!r} exists; pass --force to overwrite it")
        _probe(path.parent, value)
    folder = getattr(args, "out_dir", None)
    if folder is not None:
        path = Path(folder)
        if path.exists() and not path.is_dir():
            raise UserError(f"--out-dir {folder!r} is a file; give a folder")
        while not path.exists():
            path = path.parent
        _probe(path, folder)


def _probe(folder, value):
    # Make and remove a file where the result will go: the only test of
    # writability that also holds for root, read-only mounts and /proc.
    try:
        if not folder.is_dir():
            raise FileNotFoundError(2, "no such folder")
        fd, tmp = tempfile.mkstemp(dir=folder, prefix=".jaxwalk-probe-")
        os.close(fd)
        os.unlink(tmp)
    except OSError as e:
        raise UserError(
            f"cannot write {str(value)!r}: {e.strerror or e}; choose a writable path"
        ) from None


@contextlib.contextmanager
def writing(path):
    """An unwritable or existing output file is the user's error (exit 2)."""
    try:
        yield
    except FileExistsError as e:
        raise UserError(str(e)) from None
    except OSError as e:
        raise UserError(
            f"cannot write {str(path)!r}: {e.strerror or e}; choose a writable path"
        ) from None
