"""The paper's study (its Figs 4-7) in one call: sweeps with exact gradients, long
walks at every point, correlations, figures, CSVs and a markdown report."""

import dataclasses
from pathlib import Path

import numpy as np

from .._config import entry_point
from .._find import find_gait
from .._io import write_text
from .._presets import gb_female
from .._sensitivity import sensitivity
from .._sweep import sweep
from .._walk import release_state, walk
from ._figures import FIGURES, READINGS, curve_axis
from ._report import CSV_HEADER, correlations, csv_rows, markdown_report, plot_study

__all__ = ["reproduce"]


def _release_states(sw):
    """Start of each long walk: the point's period-1 gait (displaced 1e-4), else the
    nearest verified gait along the x axis of the same curve."""
    ok = sw.ok
    states = np.asarray(sw.gait.state)
    out = np.full(states.shape, np.nan)
    for j in range(sw.shape[1]):
        good = np.flatnonzero(ok[:, j])
        if len(good) == 0:
            good_all = np.argwhere(ok)
            if len(good_all) == 0:
                continue
            fallback = states[tuple(good_all[0])]
            out[:, j] = fallback
            continue
        for i in range(sw.shape[0]):
            nearest = good[np.argmin(np.abs(good - i))]
            out[i, j] = states[nearest, j]
    return release_state(out)


def _study(base, key, reading, points, steps, transient, batch_size, progress):
    spec = FIGURES[key]
    x = np.linspace(*spec["x"], points)
    x_axis = spec["axis"](x, reading)
    c_axis = curve_axis(spec["curves"], reading)
    sw = sweep(
        base,
        x_axis,
        c_axis,
        gradients=("speed",),
        batch_size=batch_size,
        progress=progress,
    )
    dvdx = sw.derivative("speed", x_axis.name)
    starts = _release_states(sw)
    flat_models = _flatten(sw.models)
    flat_starts = starts.reshape(-1, 3)
    missing = ~np.isfinite(flat_starts).all(axis=1)
    flat_starts[missing] = np.asarray(base.default_guess())
    w = walk(
        flat_models,
        flat_starts,
        steps=steps,
        transient=transient,
        batch_size=batch_size,
        progress=progress,
    )
    shape = sw.shape
    invalid = np.array([bool(e) for e in sw.errors]).reshape(shape)
    return dict(
        key=key,
        reading=reading,
        x=x,
        x_axis=x_axis,
        curve_axis=c_axis,
        sweep=sw,
        dvdx=dvdx,
        long_run=np.where(invalid, np.nan, np.asarray(w.mean_speed).reshape(shape)),
        kinds=np.asarray(w.kind(), dtype=object).reshape(shape),
        invalid=invalid,
    )


def _flatten(models):
    import jax.tree_util as jtu

    return jtu.tree_map(lambda a: np.asarray(a).reshape(-1), models)


@entry_point
def reproduce(
    out: str | Path,
    *,
    points: int = 11,
    steps: int = 300,
    transient: int = 200,
    batch_size: int = 16,
    force: bool = False,
    progress: bool | None = None,
) -> dict:
    """Run the paper's Figs 4-7 study under both readings of its foot radius and
    write `figN_*.png`, `figN_*.csv` and `report.md` into the folder `out`.

    For every point: the period-1 gait (speed, Floquet stability), the exact
    gradient `dv/dx` along the figure's axis (implicit differentiation and the chain
    rule through the derived axis), and a `steps`-step walk whose mean speed after
    `transient` steps is what a released walker does. Each curve gets Pearson's r
    with its p-value, for the period-1 speeds and for the long-run speeds.

    **Arguments:** `points` per curve; `steps`, `transient` of each walk;
    `batch_size`; `force`: overwrite existing files; `progress`: progress bars.

    **Returns:** a dict with the base speeds, correlations and file paths.
    **Raises:** `FileExistsError` if a file exists and `force` is false.
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    files = [out / "report.md"] + [
        out / f"{k}_{FIGURES[k]['name']}.{ext}"
        for k in FIGURES
        for ext in ("png", "csv")
    ]
    if not force:
        for f in files:
            if f.exists():
                raise FileExistsError(
                    f"{str(f)!r} exists; pass force=True (CLI: --force)"
                )
    base = gb_female()
    leg = float(base.thigh_length + base.shank_length)
    # The base case under both readings.
    gait_a = find_gait(base)
    walk_a = walk(base, release_state(gait_a), steps=steps, transient=transient)
    base_b = dataclasses.replace(base, foot_radius=0.40)
    gait_b = find_gait(base_b, gait_a, throw=False)
    walk_b = walk(base_b, gait_a.state, steps=steps, transient=transient)
    sens = sensitivity(base, guess=gait_a)
    studies = {}
    for key in FIGURES:
        for reading in READINGS:
            studies[key, reading] = _study(
                base, key, reading, points, steps, transient, batch_size, progress
            )
    for key in FIGURES:
        stem = out / f"{key}_{FIGURES[key]['name']}"
        plot_study(studies[key, "fraction"], studies[key, "metres"], f"{stem}.png")
        rows = csv_rows(studies[key, "fraction"]) + csv_rows(studies[key, "metres"])
        write_text(
            f"{stem}.csv",
            "\n".join([CSV_HEADER] + [",".join(r) for r in rows]) + "\n",
            force=True,
        )
    corr = {k: correlations(v) for k, v in studies.items()}
    summary = dict(
        base_fraction=dict(radius=float(base.foot_radius), gait=gait_a, walk=walk_a),
        base_metres=dict(radius=0.40, gait=gait_b, walk=walk_b),
        sensitivity=sens,
        correlations=corr,
        studies=studies,
        leg_length=leg,
        points=points,
        steps=steps,
        transient=transient,
    )
    write_text(out / "report.md", markdown_report(summary), force=True)
    summary["files"] = [str(f) for f in files]
    return summary
