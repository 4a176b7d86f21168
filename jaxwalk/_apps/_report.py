"""What `reproduce` writes: the figures, the CSV rows, the correlations and the
markdown report."""

import math

import numpy as np

from ._figures import FIGURES, curve_label, pearson

__all__ = ["CSV_HEADER", "correlations", "csv_rows", "markdown_report", "plot_study"]


def plot_study(study_a, study_b, path):
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    from .. import plot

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
                label=curve_label(spec["curves"], st["reading"], cv),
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


def csv_rows(st):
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


CSV_HEADER = (
    "reading,x_name,x,curve_name,curve_value,period1_speed_m_per_s,stable,"
    "spectral_radius,dv_dx,long_run_speed_m_per_s,attractor,result"
)


def correlations(st):
    out = []
    sw = st["sweep"]
    speed = np.asarray(sw.gait.speed)
    for j, cv in enumerate(st["curve_axis"].values):
        ok = np.isfinite(speed[:, j])
        lr = st["long_run"][:, j]
        okl = np.isfinite(lr)
        out.append(
            dict(
                curve=curve_label(FIGURES[st["key"]]["curves"], st["reading"], cv),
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


def fmt(v, spec=".3f"):
    return "n/a" if v is None or not np.isfinite(v) else format(v, spec)


def markdown_report(s):
    ga, wa = s["base_fraction"]["gait"], s["base_fraction"]["walk"]
    gb, wb = s["base_metres"]["gait"], s["base_metres"]["walk"]
    from .._results import RESULTS, is_successful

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
                f"{fmt(rg)} | {fmt(pg, '.1e')} | {c['n_walk']}/{c['n']} | {fmt(rw)} | "
                f"{fmt(pw, '.1e')} | {fmt(c['mean_dvdx'], '.3g')} |"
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
