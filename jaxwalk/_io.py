"""Parameter files in, results out: clear errors, no silent overwrites, atomic writes."""

import dataclasses
import json
import math
import tomllib
from pathlib import Path

from ._misc import write_text
from ._models import MODELS, AbstractWalker
from ._presets import gb_female

__all__ = [
    "PRESETS",
    "base_model",
    "load_model",
    "model_to_dict",
    "with_fields",
    "write_json",
    "write_text",
]

#: Preset names of `base_model` and parameter files (kneed walker only).
PRESETS = ("gb-female", "none")


def model_to_dict(model: AbstractWalker) -> dict:
    """`{"model": kind, field: value, ...}` (floats, SI units), loadable by
    `load_model`."""
    kind = type(model).kind
    out = {"model": kind}
    for f in dataclasses.fields(model):
        out[f.name] = float(getattr(model, f.name))
    return out


def load_model(path: str | Path) -> AbstractWalker:
    """Build a walker from a JSON or TOML parameter file.

    The file holds `model` (`"kneed"` default, `"compass"`, `"simplest"`), for the
    kneed walker optionally `preset` (`"gb-female"` default, or `"none"` for the
    class defaults), and any model fields as numbers in SI units; fields not given
    keep the preset's (or class default's) values.

    **Raises:** `ValueError` naming the problem: an unreadable or malformed file, an
    unknown key (with the valid ones), a value that is not a finite number, a field
    without a value, or a value that breaks a physical rule.
    """
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as e:
        raise ValueError(
            f"cannot read parameter file {str(path)!r}: {e.strerror}"
        ) from None
    suffix = path.suffix.lower()
    try:
        if suffix == ".toml":
            data = tomllib.loads(text)
        elif suffix == ".json":
            data = json.loads(text)
        else:
            raise ValueError(f"parameter file {str(path)!r}: use a .json or .toml file")
    except (json.JSONDecodeError, tomllib.TOMLDecodeError) as e:
        raise ValueError(
            f"parameter file {str(path)!r} is not valid {suffix[1:].upper()}: {e}"
        ) from None
    if not isinstance(data, dict):
        raise ValueError(
            f"parameter file {str(path)!r} must hold a table/object of keys"
        )
    data = dict(data)
    kind = data.pop("model", "kneed")
    base = base_model(kind, data.pop("preset", None))
    model = with_fields(base, data, extra=("model", "preset"), noun="key")
    if kind == "simplest" and "slope" not in data:
        raise ValueError(
            "'slope' has no value: the simplest walker needs a slope (rad)"
        )
    return model


def with_fields(model, values: dict, *, extra=(), noun: str = "field"):
    """`model` with the fields in `values` (`{name: number}`, SI units) changed: the
    checks every way of giving a walker's parameters shares (a parameter file,
    the CLI's `--set`).

    **Raises:** `ValueError` naming the problem: an unknown name (with the valid
    ones, after `extra`, the other keys its source accepts; `noun` says what the
    source calls them), a value that is not a finite number or has none, or a value
    that breaks a physical rule of the walker.
    """
    names = [f.name for f in dataclasses.fields(model)]
    unknown = sorted(set(values) - set(names))
    if unknown:
        what = (
            f"the {type(model).kind} model" if noun == "key" else type(model).__name__
        )
        raise ValueError(
            f"unknown {noun}(s) {', '.join(map(repr, unknown))} for {what}; "
            f"valid {noun}s: {', '.join([*extra, *names])}"
        )
    changes = {}
    for name, value in values.items():
        if value is None or value == "":
            raise ValueError(f"{name!r} has no value; give a number (SI units)")
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ValueError(
                f"{name!r} must be a number (SI units), got {type(value).__name__} "
                f"{value!r}"
            )
        if not math.isfinite(value):
            raise ValueError(f"{name!r} must be finite, got {value!r}")
        changes[name] = float(value)
    return dataclasses.replace(model, **changes) if changes else model


def base_model(kind="kneed", preset=None):
    """The walker that a model kind and preset name stand for, before any changes:
    the kneed walker's `"gb-female"` preset (its default) or `"none"` (the class
    defaults), and each other class's anchor walker (`AbstractWalker.anchor`).

    **Raises:** `ValueError` for an unknown kind or preset.
    """
    if not isinstance(kind, str) or kind not in MODELS:
        raise ValueError(f"'model' must be one of {', '.join(MODELS)}; got {kind!r}")
    if preset is None:
        preset = "gb-female" if kind == "kneed" else "none"
    if preset not in PRESETS or (kind != "kneed" and preset != "none"):
        raise ValueError(
            f"'preset' must be one of {', '.join(PRESETS)} (gb-female only for the "
            f"kneed model); got {preset!r}"
        )
    if kind == "kneed":
        return gb_female() if preset == "gb-female" else MODELS[kind]()
    return MODELS[kind].anchor()[0]


def write_json(path: str | Path, data: dict, *, force: bool = False) -> None:
    """Write `data` as JSON to `path` atomically (a temporary file then a rename).

    **Raises:** `FileExistsError` if `path` exists and `force` is false; the old
    file is left untouched if anything fails.
    """
    text = json.dumps(data, indent=2)  # fails before anything is written
    write_text(path, text + "\n", force=force)
