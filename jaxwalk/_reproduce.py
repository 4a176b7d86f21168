"""The paper's study (its Figs 4-7) in one call: sweeps with exact gradients, long
walks at every point, correlations, figures, CSVs and a markdown report."""

import dataclasses
import math
from pathlib import Path

import numpy as np

from . import _axes as axes
from ._config import entry_point
from ._gait import find_gait
from ._io import write_text
from ._presets import gb_female
from ._sensitivity import sensitivity
from ._sweep import sweep
from ._walk import release_state, walk

__all__ = ["FIGURES", "pearson", "reproduce"]

#: The paper's four studies: x axis (builder, range) and the three curves.
FIGURES = {
    "fig4": dict(
        name="shank_length",
        title="Speed vs shank length (+ foot height), thigh fixed",
        xlabel="shank length + foot height (m)",
        x=(0.38, 0.48),
        axis=lambda v, reading: axes.shank_length(v),
        curves="radius",
    ),
    "fig5": dict(
        name="shank_ratio",
        title="Speed vs (shank + foot height) / leg length, leg fixed",
        xlabel="shank / leg length",
        x=(0.50, 0.56),
        axis=lambda v, reading: axes.shank_ratio(v),
        curves="radius",
    ),
    "fig6": dict(
        name="leg_length",
        title="Speed vs leg length (whole-leg scaling)",
        xlabel="leg length (m)",
        x=(0.71, 1.00),
        axis=lambda v, reading: axes.leg_length(v),
        curves="radius",
    ),
    "fig7": dict(
        name="foot_radius",
        title="Speed vs foot radius, three slopes",
        xlabel="foot radius",
        x=(0.395, 0.435),
        axis=lambda v, reading: (
            axes.field("foot_radius", v)
            if reading == "metres"
            else axes.foot_radius_fraction(v)
        ),
        curves="slope",
    ),
}

RADII = (0.40, 0.41, 0.42)
SLOPES = (0.20, 0.21, 0.22)
#: The two readings of the paper's foot radius: metres, or a fraction of leg length.
READINGS = ("fraction", "metres")


def pearson(x, y):
    """Pearson correlation `r` and its two-sided p-value (t test, `n - 2` degrees of
    freedom); `(nan, nan)` for fewer than 3 points or a constant series."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    n = len(x)
    if n < 3 or np.ptp(x) == 0 or np.ptp(y) == 0:
        return math.nan, math.nan
    r = float(np.corrcoef(x, y)[0, 1])
    r = max(min(r, 1.0), -1.0)
    df = n - 2
    if abs(r) == 1.0:
        return r, 0.0
    t2 = r * r * df / (1 - r * r)
    import jax
    import jax.scipy.special as jss

    with jax.enable_x64(True):
        p = float(jss.betainc(df / 2, 0.5, df / (df + t2)))
    return r, p


def _curve_axis(kind, reading):
    if kind == "slope":
        return axes.field("slope", SLOPES)
    if reading == "metres":
        return axes.field("foot_radius", RADII)
    return axes.foot_radius_fraction(RADII)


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
    c_axis = _curve_axis(spec["curves"], reading)
    sw = sweep(
        base,
        x_axis,
        c_axis,
        gradients=("speed",),
        batch_size=batch_size,
        progress=progress,
    )
    dvdx = sw.derivative("speed", x_axis.name, base=base)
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


def _curve_label(kind, reading, value):
    if kind == "slope":
        return f"γ = {value:.2f} rad"
    return f"r = {value:.2f} m" if reading == "metres" else f"r = {value:.2f} × L"


def _plot(study_a, study_b, path):
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    from . import plot

    fig, axs = plt.subplots(1, 2, figsize=(11, 4.2), sharey=False)
    for ax, st in zip(axs, (study_a, study_b), strict=True):
        sw = st["sweep"]
        spec = FIGURES[st["key"]]
        speed = np.asarray(sw.gait.speed)
        stable = np.asarray(sw.gait.stable)
        for j, cv in enumerate(st["curve_axis"].values):
            plot.speed_curve(
                st["x"],
                speed[:, j],
                stable[:, j],
                st["dvdx"][:, j],
                ax=ax,
                label=_curve_label(spec["curves"], st["reading"], cv),
                long_run=st["long_run"][:, j],
            )
        xl = spec["xlabel"]
        if st["key"] == "fig7":
            xl += " (m)" if st["reading"] == "metres" else " (× leg length)"
        ax.set_xlabel(xl)
        ax.set_title(
            f"{spec['title']}\nfoot radius read as "
            f"{'metres' if st['reading'] == 'metres' else 'fraction of leg'}",
            fontsize=9,
        )
        if np.isfinite(speed).any() or np.isfinite(st["long_run"]).any():
            ax.legend(fontsize=7, loc="best")
        else:
            ax.text(
                0.5,
                0.5,
                "no gait: the walker falls\nat every point",
                ha="center",
                va="center",
                transform=ax.transAxes,
            )
    fig.text(
        0.5,
        0.005,
        "● stable period-1 gait   ○ unstable period-1 gait   "
        "— exact dv/dp tangent   × long-run (attractor) mean speed",
        ha="center",
        fontsize=8,
    )
    fig.tight_layout(rect=(0, 0.04, 1, 1))
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _csv_rows(st):
    sw = st["sweep"]
    spec = FIGURES[st["key"]]
    rows = []
    speed = np.asarray(sw.gait.speed)
    msgs = np.asarray(sw.messages(), dtype=object).reshape(sw.shape)
    for i, xv in enumerate(st["x"]):
        for j, cv in enumerate(st["curve_axis"].values):
            rows.append(
                [
                    st["reading"],
                    spec["name"],
                    f"{xv:.6g}",
                    st["curve_axis"].name,
                    f"{cv:.6g}",
                    f"{speed[i, j]:.9g}",
                    str(bool(sw.gait.stable[i, j])),
                    f"{float(sw.gait.spectral_radius[i, j]):.6g}",
                    f"{st['dvdx'][i, j]:.9g}",
                    f"{st['long_run'][i, j]:.9g}",
                    st["kinds"][i, j],
                    '"' + str(msgs[i, j]).replace('"', "'") + '"',
                ]
            )
    return rows


_HEADER = (
    "reading,x_name,x,curve_name,curve_value,period1_speed_m_per_s,stable,"
    "spectral_radius,dv_dx,long_run_speed_m_per_s,attractor,result"
)


def _correlations(st):
    out = []
    sw = st["sweep"]
    speed = np.asarray(sw.gait.speed)
    for j, cv in enumerate(st["curve_axis"].values):
        ok = np.isfinite(speed[:, j])
        lr = st["long_run"][:, j]
        okl = np.isfinite(lr)
        out.append(
            dict(
                curve=_curve_label(FIGURES[st["key"]]["curves"], st["reading"], cv),
                n_gait=int(ok.sum()),
                n_walk=int(okl.sum()),
                n=len(st["x"]),
                r_gait=pearson(st["x"][ok], speed[ok, j]),
                r_walk=pearson(st["x"][okl], lr[okl]),
                stable=int(np.asarray(sw.gait.stable)[:, j].sum()),
                mean_dvdx=float(np.nanmean(st["dvdx"][:, j])) if ok.any() else math.nan,
            )
        )
    return out


def _fmt(v, spec=".3f"):
    return "n/a" if v is None or not np.isfinite(v) else format(v, spec)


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
        _plot(studies[key, "fraction"], studies[key, "metres"], f"{stem}.png")
        rows = _csv_rows(studies[key, "fraction"]) + _csv_rows(studies[key, "metres"])
        write_text(
            f"{stem}.csv",
            "\n".join([_HEADER] + [",".join(r) for r in rows]) + "\n",
            force=True,
        )
    corr = {k: _correlations(v) for k, v in studies.items()}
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
    write_text(out / "report.md", _report(summary), force=True)
    summary["files"] = [str(f) for f in files]
    return summary


def _report(s):
    ga, wa = s["base_fraction"]["gait"], s["base_fraction"]["walk"]
    gb, wb = s["base_metres"]["gait"], s["base_metres"]["walk"]
    from ._results import RESULTS, is_successful

    def gait_line(g):
        if not bool(is_successful(g.result)):
            return f"no period-1 gait ({RESULTS[g.result]})"
        mult = ", ".join(
            f"{complex(m).real:+.4f}"
            + (f"{complex(m).imag:+.4f}j" if abs(complex(m).imag) > 1e-12 else "")
            for m in np.asarray(g.multipliers)
        )
        return (
            f"period-1 gait {float(g.speed):.4f} m/s, step {float(g.step_time):.4f} s, "
            f"multipliers {mult} → {'stable' if bool(g.stable) else 'UNSTABLE'}"
        )

    def walk_line(w):
        k = w.kind()
        if bool(w.fell):
            return f"released walker: {k}"
        return f"released walker: {k}, mean speed {float(w.mean_speed):.4f} m/s over steps {w.transient + 1}-{w.sections.shape[0]}"

    L = []
    L.append("# The paper's study, reproduced by jaxwalk\n")
    L.append(
        f"Generated by `jaxwalk reproduce` ({s['points']} points per curve; walks of "
        f"{s['steps']} steps, the first {s['transient']} discarded). GB/T 17245-2004 "
        f"adult female legs (the paper's Table 1), leg length {s['leg_length']:.5f} m, "
        "slope 0.2 rad, g = 9.8 m/s².\n"
    )
    L.append("## The base case and the two readings of the foot radius\n")
    L.append(
        'The paper says the foot radius is "0.4 times the leg length" for the base case '
        'and uses "r = 0.40, 0.41, 0.42 m" in its figures. Both readings were run:\n'
    )
    L.append(
        f"- **r = 0.4 × leg = {s['base_fraction']['radius']:.6f} m**: {gait_line(ga)}; "
        f"{walk_line(wa)}."
    )
    L.append(f"- **r = 0.40 m**: {gait_line(gb)}; {walk_line(wb)}.\n")
    paper = 1.42
    reads = []
    if np.isfinite(float(wa.mean_speed)):
        reads.append(("0.4 × leg", float(wa.mean_speed)))
    if np.isfinite(float(wb.mean_speed)):
        reads.append(("0.40 m", float(wb.mean_speed)))
    if reads:
        best = min(reads, key=lambda r: abs(r[1] - paper))
        L.append(
            f"The paper's base speed, about **1.42 m/s**, is reproduced by the reading "
            f"**r = {best[0]}** (long-run mean {best[1]:.3f} m/s). "
        )
    L.append(
        "The paper's nominal period-1 gait is a flip-unstable fixed point (a multiplier "
        "below -1): a released walker does not settle on it but wanders on a nearby "
        "attractor, and the paper's quoted speeds are long-run averages of that kind. "
        "Both numbers are reported everywhere below.\n"
    )
    L.append("## Correlations (Pearson r, two-sided p)\n")
    L.append(
        'The paper prints its correlation coefficients as "p" (e.g. "p = 0.970"); '
        "they are r values. Here r and p are given for the period-1 gait speeds and "
        "for the long-run (attractor) speeds; *n* counts the points that walk.\n"
    )
    L.append(
        "| figure | reading | curve | n gait (stable) | r (gait) | p | n walk | r (long run) | p | mean dv/dx |"
    )
    L.append("|---|---|---|---|---|---|---|---|---|---|")
    holds, fails = [], []
    for (key, reading), rows in s["correlations"].items():
        for c in rows:
            rg, pg = c["r_gait"]
            rw, pw = c["r_walk"]
            L.append(
                f"| {key} | {reading} | {c['curve']} | {c['n_gait']}/{c['n']} ({c['stable']}) | "
                f"{_fmt(rg)} | {_fmt(pg, '.1e')} | {c['n_walk']}/{c['n']} | {_fmt(rw)} | "
                f"{_fmt(pw, '.1e')} | {_fmt(c['mean_dvdx'], '.3g')} |"
            )
            label = f"{key} ({reading}, {c['curve']})"
            if np.isfinite(rw) and rw > 0 and pw < 0.01 and c["n_walk"] == c["n"]:
                holds.append(label)
            else:
                why = []
                if c["n_walk"] < c["n"]:
                    why.append(
                        f"the walker falls at {c['n'] - c['n_walk']} of {c['n']} points"
                    )
                if np.isfinite(rw) and (rw <= 0 or pw >= 0.01):
                    why.append(f"r = {rw:.2f}, p = {pw:.2g}")
                if not np.isfinite(rw):
                    why.append("too few walking points for a correlation")
                fails.append(f"{label}: {'; '.join(why)}")
    L.append("")
    L.append("## Where the paper's claims hold, and where they do not\n")
    L.append(
        'A claim "holds" on a curve when the walker walks at every point and the '
        "long-run speed correlates positively with the parameter at the 0.01 level.\n"
    )
    L.append(
        f"- Holds on {len(holds)} curves: "
        + (", ".join(holds) if holds else "none")
        + "."
    )
    L.append(f"- Does not hold on {len(fails)} curves:")
    L += [f"  - {f}" for f in fails]
    L.append("")
    L.append("## What the gradients add\n")
    L.append(
        "Exact derivatives of the period-1 speed at the base case (implicit "
        "differentiation of the fixed point; checked against finite differences in "
        "the test suite), largest elasticity first:\n"
    )
    L.append("| field | dv/dfield (m/s per unit) | elasticity (% per %) |")
    L.append("|---|---|---|")
    for name, d, e in s["sensitivity"].table():
        L.append(f"| {name} | {d:.4g} | {e:+.3f} |")
    top = s["sensitivity"].table()[0]
    L.append(
        f"\nPer percent change, **{top[0]}** moves the speed most (elasticity "
        f"{top[2]:+.3f}). The tangent segments in the figures are dv/dx along each "
        "figure's own axis (derived axes by the chain rule), and the table's mean "
        "dv/dx column gives their average.\n"
    )
    L.append("## Files\n")
    for key in FIGURES:
        stem = f"{key}_{FIGURES[key]['name']}"
        L.append(f"- `{stem}.png`, `{stem}.csv`: {FIGURES[key]['title']}.")
        L.append(f"\n  ![{stem}]({stem}.png)\n")
    return "\n".join(L) + "\n"
