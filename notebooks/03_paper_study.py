# %% [markdown]
# # The paper's study, with gradient tangents
#
# The paper sweeps shank length (its Fig. 4), shank/leg ratio (Fig. 5), leg length
# (Fig. 6) and foot radius (Fig. 7) for three foot radii (three slopes in Fig. 7),
# one brute-force simulation per point, and reads the speed off the settled walk.
# jaxwalk does each figure as one batched `sweep` of period-1 gaits with the exact
# `dv/dx` at every point (the black tangents), plus a batched `walk` from each gait
# for what a released walker actually does (crosses: long-run mean speed).
#
# Foot radius is read as a fraction of the leg length (r = 0.40, 0.41, 0.42 × L);
# `jaxwalk reproduce --out-dir DIR` runs both readings (metres too) and writes a report.
#
# Set `JAXWALK_QUICK=1` for a 3-point, 40-step version (what CI runs).

# %%
import os

import jax

jax.config.update("jax_enable_x64", True)

import matplotlib.pyplot as plt
import numpy as np

import jaxwalk as jw
from jaxwalk import axes

QUICK = os.environ.get("JAXWALK_QUICK") == "1"
POINTS, STEPS, TRANSIENT = (3, 40, 20) if QUICK else (11, 300, 200)

base = jw.presets.gb_female()
RADII = [0.40, 0.41, 0.42]
SLOPES = [0.20, 0.21, 0.22]
FIGS = {
    "Fig. 4: shank length (thigh fixed)": (axes.shank_length, 0.38, 0.48, "m"),
    "Fig. 5: shank / leg ratio (leg fixed)": (axes.shank_ratio, 0.50, 0.56, "ratio"),
    "Fig. 6: leg length (whole leg scaled)": (axes.leg_length, 0.71, 1.00, "m"),
    "Fig. 7: foot radius / leg length": (
        axes.foot_radius_fraction,
        0.395,
        0.435,
        "ratio",
    ),
}

# %%
results = {}
for title, (make, lo, hi, unit) in FIGS.items():
    x_axis = make(np.linspace(lo, hi, POINTS))
    if make is axes.foot_radius_fraction:
        curves, label = axes.field("slope", SLOPES), "slope {:.2f}"
    else:
        curves, label = axes.foot_radius_fraction(RADII), "r = {:.2f} L"
    sw = jw.sweep(base, x_axis, curves, gradients=("speed",))
    dvdx = sw.derivative("speed", x_axis.name)
    start = np.where(
        sw.ok[..., None], np.asarray(sw.gait.state), np.asarray(base.default_guess())
    )
    flat = jax.tree_util.tree_map(lambda a: np.asarray(a).reshape(-1), sw.models)
    walks = jw.walk(
        flat,
        jw.release_state(start.reshape(-1, 3)),
        steps=STEPS,
        transient=TRANSIENT,
    )
    results[title] = (sw, dvdx, walks, curves, label, unit)
    print(title, "--", sw)

# %% [markdown]
# Speed against each parameter, one colour a curve: the solid line and its circles
# are the period-1 gait's speed (filled: stable, open: unstable), the black segments
# the exact gradients dv/dx, and the dashed line with crosses the long-run speed of
# the walker released next to the gait (the mean over its steps after the
# transient). The legend under the plots says the same.

# %%
from matplotlib.lines import Line2D

KEY = [
    Line2D([], [], color="0.4", lw=1, label="period-1 gait speed (solid line)"),
    Line2D([], [], color="0.4", ls="none", marker="o", label="stable gait (filled o)"),
    Line2D(
        [],
        [],
        color="0.4",
        ls="none",
        marker="o",
        mfc="none",
        label="unstable (open o)",
    ),
    Line2D([], [], color="k", lw=1.5, alpha=0.7, label="exact gradient dv/dx"),
    Line2D(
        [],
        [],
        color="0.4",
        ls="--",
        marker="x",
        lw=0.8,
        label="long-run speed (x, dashed)",
    ),
]
fig, axs = plt.subplots(2, 2, figsize=(11, 8))
for ax, (title, (sw, dvdx, walks, curves, label, unit)) in zip(
    axs.ravel(), results.items(), strict=True
):
    x = sw.axes[0].values
    long_run = np.asarray(walks.mean_speed).reshape(sw.shape)
    for j, c in enumerate(curves.values):
        jw.plot.speed_curve(
            x,
            np.asarray(sw.gait.speed)[:, j],
            np.asarray(sw.gait.stable)[:, j],
            dvdx[:, j],
            ax=ax,
            label=label.format(c),
            long_run=long_run[:, j],
        )
    ax.set_title(title, fontsize=10)
    ax.set_xlabel(f"{sw.axes[0].name.replace('_', ' ')} ({unit})")
    ax.legend(fontsize=8)
fig.legend(handles=KEY, loc="lower center", ncol=5, fontsize=8, frameon=False)
fig.tight_layout(rect=(0, 0.04, 1, 1))
plt.show()

# %% [markdown]
# The paper's statistic: Pearson's r between the parameter and the (long-run)
# speed, and alongside it the mean exact slope dv/dx (m/s per unit of x).

# %%
print(
    f"{'figure':<40}{'curve':>14}{'r (period-1)':>14}{'r (long run)':>14}{'mean dv/dx':>12}"
)
for title, (sw, dvdx, walks, curves, label, _) in results.items():
    x = sw.axes[0].values
    long_run = np.asarray(walks.mean_speed).reshape(sw.shape)
    for j, c in enumerate(curves.values):
        v = np.asarray(sw.gait.speed)[:, j]
        ok = np.isfinite(v)
        r1 = np.corrcoef(x[ok], v[ok])[0, 1] if ok.sum() > 2 else np.nan
        okl = np.isfinite(long_run[:, j])
        r2 = np.corrcoef(x[okl], long_run[okl, j])[0, 1] if okl.sum() > 2 else np.nan
        print(
            f"{title[:38]:<40}{label.format(c):>14}{r1:>14.3f}{r2:>14.3f}{np.nanmean(dvdx[:, j]):>12.3f}"
        )

# %% [markdown]
# The tangents are checked: along each curve, the secant slope between neighbouring
# points equals the mean of the exact slopes at its ends up to the trapezoid rule's
# error, of order (step)² × the third derivative: a few 1e-4 relative with 3 points
# a curve, less with 11.

# %%
TANGENT_GAP = 1e-2
for title, (sw, dvdx, *_rest) in results.items():
    x = sw.axes[0].values
    v = np.asarray(sw.gait.speed)
    fd = np.diff(v, axis=0) / np.diff(x)[:, None]
    mid = 0.5 * (dvdx[1:] + dvdx[:-1])
    ok = np.isfinite(fd) & np.isfinite(mid)
    err = np.max(np.abs(fd[ok] - mid[ok]) / np.maximum(np.abs(mid[ok]), 1e-2))
    print(f"{title[:38]:<40} secant vs exact slope, worst relative gap {err:.1e}")
    assert err < TANGENT_GAP, "tangents disagree with the curve"
