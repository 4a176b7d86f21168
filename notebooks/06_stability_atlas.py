# %% [markdown]
# # The stability atlas and the fastest stable walker
#
# The paper asks which body walks fastest. Notebook 05 answered for the period-1
# gait, but its fastest design is flip-unstable, and at the paper's slope 0.2 the
# GB/T walker itself is chaotic. The question a coach or a robot designer can use
# is: where in body space does a *stable* gait exist, and what is the fastest stable
# one? This notebook draws that region (the atlas), with its boundaries traced as
# exact curves and labelled by kind, then finds the fastest walker whose gait has
# spectral radius ≤ 0.9, with exact gradients of both speed and stability.

# %%
import os

import jax

jax.config.update("jax_enable_x64", True)

import matplotlib.pyplot as plt
import numpy as np

import jaxwalk as jw

QUICK = os.environ.get("JAXWALK_QUICK") == "1"
walker = jw.presets.gb_female()
L0 = float(walker.length())
print(f"GB/T walker: leg {L0:.4f} m, foot radius {float(walker.foot_radius):.4f} m")

# %% [markdown]
# ## 1. The stable window at the paper's foot radius, under both readings
#
# The paper's base case is `r = 0.4 × leg length = 0.3127 m`; its figures use
# `r = 0.40 m`. Continuation in the slope from 0.15, both ways, gives each reading's
# window of stable period-1 gaits: a fold (where the gait is born) below, and above
# either a period doubling or the end of the family at a physical check.


# %%
def window(model):
    """`(low, high, why high)` of the stable slope window, and the branch."""
    up = jw.continuation(model, "slope", stop=0.24)
    down = jw.continuation(model, "slope", stop=0.10)
    fold = next(p for p in down.special if p.kind == "fold")
    flips = [p for p in up.special if p.kind == "period_doubling"]
    if flips:
        return float(fold.value), float(flips[0].value), "period doubling", up
    # The branch ends while stable: which check ends it?
    end = jw.find_gait(
        jw.axes.field("slope", [0]).apply(model, up.values[-1]), guess=up.states[-1]
    )
    clearance = float(np.min(end.steps.knee_clearance))
    return (
        float(fold.value),
        float(up.values[-1]),
        f"knee clearance {clearance:.1e} m",
        up,
    )


windows = {}
for label, r in (("r = 0.4 L = 0.3127 m", None), ("r = 0.40 m", 0.40)):
    lo, hi, why, up = window(jw.presets.gb_female(foot_radius=r, slope=0.15))
    inside = (up.values > lo) & (up.values < hi)
    rho = np.max(np.abs(up.multipliers), axis=1)
    assert np.all(rho[inside] < 1)  # stable all the way across the window
    windows[label] = (lo, hi, why)
    print(
        f"{label}: stable for {lo:.4f} < slope < {hi:.4f} (above: {why}); "
        f"speed {np.interp(hi, up.values, up.speed):.4f} m/s at the top"
    )

# %% [markdown]
# With the round-number foot the window is wider and ends differently: no period
# doubling, but at slope ≈ 0.193 the swing foot touches the ground at knee lock
# (a *constraint* boundary, not a bifurcation). Past it Newton finds a different,
# violently unstable gait. A stability map that ignored the constraint would show a
# jump there instead of a boundary.
#
# ## 2. The atlas in (slope, foot radius)
#
# A sweep on the grid, then every boundary the grid crosses followed across the
# plane by `bifurcation_curve` (fold: `det(DP − I) = 0`; period doubling:
# `det(DP + I) = 0`; the constraint margins = 0). The dashed lines are the two
# readings of the paper's foot radius.

# %%
# (The quick run, in the tests, leaves the atlases to tests/test_boundary.py.)
if not QUICK:
    slopes, radii = np.linspace(0.10, 0.24, 15), np.linspace(0.20, 0.46, 14)
    foot_atlas = jw.atlas(
        walker, ("slope", slopes), ("foot_radius", radii), max_points=60
    )
    print(foot_atlas)
    fig, ax = plt.subplots(figsize=(6, 4.4))
    jw.plot.atlas(foot_atlas, ax=ax)
    ax.set_xlabel("slope (rad)")
    ax.set_ylabel("foot radius (m)")
    for r, label in ((0.4 * L0, "r = 0.4 L"), (0.40, "r = 0.40 m")):
        ax.axhline(r, color="k", ls="--", lw=0.7)
        ax.annotate(label, (slopes[0], r), fontsize=7, va="bottom")
    fig.tight_layout()
    plt.show()

# %% [markdown]
# ## 3. The atlas in (slope, leg length), under both readings
#
# Left: the foot radius held in metres while the leg scales. Right: the foot
# scaled with the leg (`r / L` fixed, the axis `leg_length_scaled_foot`). The
# right-hand walker is the same walker at every leg length, only larger: its
# multipliers are dimensionless and cannot depend on the size, so its boundaries
# must be vertical lines at the slopes of section 1. That is an independent check
# of the traced curves (dimensional analysis), asserted below.

# %%
# (The quick run, in the tests, leaves the atlases to tests/test_boundary.py.)
if not QUICK:
    slopes2, legs, legs_scaled = (
        np.linspace(0.10, 0.24, 15),
        np.linspace(0.70, 1.00, 13),
        np.linspace(0.70, 1.00, 7),
    )
    planes = {"foot radius in metres": ("leg_length", legs)}
    planes["foot radius scaled with the leg"] = ("leg_length_scaled_foot", legs_scaled)
    # The axes' labels, with units, for the sweep axes' identifiers.
    LABELS = {
        "leg_length": "leg length, foot radius fixed (m)",
        "leg_length_scaled_foot": "leg length, foot scaled (m)",
    }
    leg_atlases = {
        title: jw.atlas(walker, ("slope", slopes2), b, max_points=40)
        for title, b in planes.items()
    }
    scaled_atlas = leg_atlases["foot radius scaled with the leg"]
    print(*leg_atlases.values(), sep="\n")
    fig, axs = plt.subplots(
        1, len(planes), figsize=(5.5 * len(planes), 4.2), squeeze=False
    )
    for ax, (title, a) in zip(axs[0], leg_atlases.items(), strict=True):
        jw.plot.atlas(a, ax=ax)
        ax.set_xlabel("slope (rad)")
        ax.set_ylabel(LABELS[a.parameters[1]])
        ax.set_title(f"slope and leg length, {title}", fontsize=9)
    fig.tight_layout()
    plt.show()
    lo, hi, _ = windows["r = 0.4 L = 0.3127 m"]
    for c in scaled_atlas.curves:
        expected = {"fold": lo, "period_doubling": hi}[c.kind]
        np.testing.assert_allclose(c.points[:, 0], expected, atol=1e-7)
        print(
            f"{c.kind}: slope {c.points[:, 0].min():.7f}-{c.points[:, 0].max():.7f} "
            f"over leg {c.points[:, 1].min():.3f}-{c.points[:, 1].max():.3f} m "
            f"(section 1: {expected:.7f})"
        )

# %% [markdown]
# ## 4. The fastest stable walker
#
# `jaxwalk.fastest_stable` maximises the speed over a box of body measures subject
# to a spectral radius ≤ 0.9, by SciPy's SLSQP fed exact gradients: `dv/dp` by
# implicit differentiation of the fixed point, and the stability constraint as the
# Jury conditions on the multipliers' characteristic polynomial, differentiated
# through the second derivatives of the stride map. It returns the design, its
# gait, the active constraints and a KKT check.
#
# Two boxes: notebook 05's (statures 1.55-1.75 m, shank ratio ±5 %, `r / L`
# 0.38-0.42) and a wider one (statures 1.45-1.85 m, ±10 %, `r / L` 0.30-0.50).
# Each at the paper's slope 0.2, and with the slope free in 0.10-0.25, which finds
# the slope where the stable speed is greatest.

# %%
rho0 = float(walker.shank_length) / L0
boxes = {
    "notebook 05": {
        "leg_length": (0.498 * 1.55, 0.498 * 1.75),
        "shank_ratio": (0.95 * rho0, 1.05 * rho0),
        "foot_radius_fraction": (0.38, 0.42),
    },
    "wide": {
        "leg_length": (0.498 * 1.45, 0.498 * 1.85),
        "shank_ratio": (0.90 * rho0, 1.10 * rho0),
        "foot_radius_fraction": (0.30, 0.50),
    },
}
runs = [("notebook 05", "free", 0.9), ("notebook 05", "free", None)]
if not QUICK:
    runs = [
        (box, slope, limit)
        for box in boxes
        for slope in ("0.2", "free")
        for limit in (0.9, None)
    ]
designs = {}
for box, slope, limit in runs:
    bounds = dict(boxes[box])
    if slope == "free":
        bounds["slope"] = (0.10, 0.25)
    designs[box, slope, limit] = jw.fastest_stable(
        walker,
        bounds,
        max_radius=limit,
        start={"slope": 0.15} if slope == "free" else None,
    )

nominal = jw.fastest_stable(walker, {"slope": (0.10, 0.25)}, start={"slope": 0.15})
print(
    f"the GB/T walker itself, slope free: {nominal.speed:.4f} m/s at slope "
    f"{nominal.values[0]:.4f} (ρ {nominal.spectral_radius:.3f})"
)
print(
    f"{'box':<12}{'slope':<6}{'limit':<7}{'speed':>8}{'ρ':>8}{'slope':>8}"
    f"{'L (m)':>8}{'shank/L':>9}{'r/L':>7}  active"
)
for (box, slope, limit), d in designs.items():
    v = dict(zip(d.parameters, d.values, strict=True))
    print(
        f"{box:<12}{slope:<6}{limit or '-'!s:<7}{d.speed:>8.4f}{d.spectral_radius:>8.3f}"
        f"{v.get('slope', 0.2):>8.4f}{v['leg_length']:>8.4f}{v['shank_ratio']:>9.4f}"
        f"{v['foot_radius_fraction']:>7.3f}  "
        + (", ".join(d.active) if d.feasible else "no stable design: least ρ shown")
    )
    assert d.kkt_ok or not d.feasible
best = designs["notebook 05", "free", 0.9]
print(best)

# %% [markdown]
# **Checks of the optimum.** Its gradients against central differences of
# re-solved gaits; its gait against a brute-force walk from a nearby release (a
# stable gait attracts it, at the rate of its spectral radius); and the radius multiplier, the speed gained per unit of
# `ρ_max`, against re-solving the whole problem at `ρ_max = 0.9 ± 0.005`.


# %%
def build(values, names=best.parameters):
    m = walker
    for name, v in zip(names, values, strict=True):
        m = jw.axes.as_axis(m, name, [v]).apply(m, v)
    return m


fd_v = np.empty(len(best.values))
fd_r = np.empty(len(best.values))
for i in range(len(best.values)):
    h = 1e-5 * best.values[i]
    e = np.eye(len(best.values))[i] * h
    up = jw.find_gait(build(best.values + e), guess=best.gait.state)
    dn = jw.find_gait(build(best.values - e), guess=best.gait.state)
    fd_v[i] = float(up.speed - dn.speed) / (2 * h)
    fd_r[i] = float(up.spectral_radius - dn.spectral_radius) / (2 * h)
for name, a, b, c, d in zip(
    best.parameters, best.speed_gradient, fd_v, best.radius_gradient, fd_r, strict=True
):
    print(f"{name:<22} dv/dp {a:+.6f} (FD {b:+.6f})   dρ/dp {c:+.5f} (FD {d:+.5f})")
gradient_error = float(np.max(np.abs(best.speed_gradient - fd_v) / np.abs(fd_v)))
assert gradient_error < 1e-4

# Released 1e-4 from the gait, the walker returns to it, and the distance shrinks
# by the spectral radius each step (the rate measured over steps 10-40).
w = jw.walk(best.model, best.gait.state + 1e-4, steps=40, transient=20)
gap = np.linalg.norm(np.asarray(w.sections) - np.asarray(best.gait.state), axis=1)
rate = float((gap[39] / gap[9]) ** (1 / 30))
print(
    f"walk from a release 1e-4 away: distance {gap[0]:.1e} -> {gap[39]:.1e} "
    f"in 40 steps, {rate:.4f} a step (spectral radius {best.spectral_radius:.4f})"
)
assert abs(rate - best.spectral_radius) < 0.01

bounds = dict(boxes["notebook 05"], slope=(0.10, 0.25))
near = [
    jw.fastest_stable(walker, bounds, max_radius=0.9 + s, start={"slope": 0.15})
    for s in (-0.005, 0.005)
]
shadow = (near[1].speed - near[0].speed) / 0.01
mu = float(best.multipliers[best.active.index("spectral_radius")])
print(
    f"speed per unit of ρ_max: KKT multiplier {mu:.5f} m/s, re-solved {shadow:.5f} m/s"
)

# %% [markdown]
# ## 5. What stability costs
#
# The fastest stable speed as the stability margin is relaxed (slope free,
# notebook 05's box): the price of a margin is small until `ρ_max` nears the
# flip, where the multipliers move fastest with the slope.

# %%
limits = [0.5, 0.9] if QUICK else [0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 0.95, 0.99]
front = [
    jw.fastest_stable(walker, bounds, max_radius=r, start={"slope": 0.15})
    for r in limits
]
fig, ax = plt.subplots(figsize=(5.5, 3.6))
ax.plot(limits, [d.speed for d in front], "o-")
for r, d in zip(limits, front, strict=True):
    ax.annotate(
        f"{dict(zip(d.parameters, d.values, strict=True))['slope']:.3f}",
        (r, d.speed),
        fontsize=7,
        textcoords="offset points",
        xytext=(0, 5),
    )
ax.axhline(
    designs["notebook 05", "free", None].speed,
    color="0.5",
    ls=":",
    label="unconstrained (flip-unstable)",
)
ax.set_xlabel("stability limit ρ_max")
ax.set_ylabel("fastest stable speed (m/s)")
ax.set_title(
    "fastest stable walker vs the stability margin (labels: slope)", fontsize=9
)
ax.legend(fontsize=7)
fig.tight_layout()
plt.show()
