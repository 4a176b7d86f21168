# %% [markdown]
# # Basins, foot scuffing and chaos
#
# A gait's Floquet multipliers say how it answers an infinitesimal push. Three
# questions they do not answer:
#
# 1. **How large a push does the walker survive?** Its basin of attraction: release
#    the walker from a grid of states around the gait and see where each walk goes.
# 2. **Does the swing foot go through the floor?** The paper checks the foot only
#    at knee lock and heel strike. In between, the rigid swing foot of its model
#    passes through the slope.
# 3. **Is the paper's 1.42 m/s a gait at all?** At slope 0.2 the GB/T walker walks
#    chaotically; the largest Lyapunov exponent says how chaotic, and separates
#    chaos from quasi-periodic motion and slow convergence.
#
# Set `JAXWALK_QUICK=1` for the short version (what CI runs).

# %%
import dataclasses
import os

import jax

jax.config.update("jax_enable_x64", True)

import matplotlib.pyplot as plt
import numpy as np

import jaxwalk as jw
from jaxwalk._apps._figures import FIGURES, READINGS, curve_axis

QUICK = os.environ.get("JAXWALK_QUICK") == "1"
walker = jw.presets.gb_female()


def at_slope(slope):
    return dataclasses.replace(walker, slope=slope)


stable = jw.find_gait(at_slope(0.15))
print(stable)

# %% [markdown]
# ## 1. The basin of the stable gait
#
# At slope 0.15 the GB/T walker has a stable period-1 gait (ρ = 0.59). Each start
# below is a section state just after heel strike, `(q1, q̇1)` varied by ±60 %
# around the gait's and `q̇2` at the gait's; each walks 60 steps (`vmap`-batched). It
# *settles* when it ends within 1e-3 (relative) of the gait and still closing in.

# %%
n = 7 if QUICK else 41
slice_ = jw.basin(at_slope(0.15), n=n, span=0.6)
print(slice_)
ax = jw.plot.basin(slice_)
plt.show()

# %% [markdown]
# The basin is a narrow band through the gait, with thin fingers off it: a larger
# step angle must come with a faster (more negative) stance rate. Everywhere else in
# the slice the walker falls within 60 steps; no start goes to another attractor. The same count over the
# whole box `x* (1 ± 0.5)` (all three coordinates, uniform random starts, with a 95 %
# Wilson interval), at the two slopes of the issue and, in the full run, across the
# stable window:

# %%
samples = 32 if QUICK else 512
fractions = {}
for slope in (0.15, 0.18):
    fractions[slope] = jw.basin_fraction(at_slope(slope), samples=samples)
    p, lo, hi = fractions[slope]
    print(f"slope {slope}: basin fraction {p:.3f} (95 % CI {lo:.3f} - {hi:.3f})")

if not QUICK:
    window = np.linspace(0.125, 0.18, 12)
    along = np.array([jw.basin_fraction(at_slope(s), samples=256) for s in window])
    fig, ax = plt.subplots(figsize=(5.5, 3))
    ax.fill_between(window, along[:, 1], along[:, 2], alpha=0.3)
    ax.plot(window, along[:, 0], "o-")
    ax.set_xlabel("slope (rad)")
    ax.set_ylabel("basin fraction of the box ±50 %")
    ax.set_title("basin size across the stable window", fontsize=9)
    plt.show()

# %% [markdown]
# ## 2. The swing foot in mid-swing
#
# Every step record and gait carries the swing foot's lowest mid-swing height above
# the slope (`swing_clearance`, m; negative: through the ground) and when. The foot
# is the arc the walker rolls on in stance (`± foot_arc` about the shank), or, with
# `Integrator(swing_foot_arc=0.0)`, the leg's end only (a foot whose toes lift in
# swing). Below: one step of the paper's gait (slope 0.2) and of the stable one
# (0.15), from a dense trajectory.

# %%
from jaxwalk._arguments import canonical_model  # noqa: E402
from jaxwalk._hybrid import _swing_foot  # noqa: E402


def foot_track(model, gait, arc):
    """Time (s) and the swing foot's lowest point (m) over one dense step."""
    sim = jw.simulate(model, gait, steps=1, samples=2001)
    m = canonical_model(model)
    ts, hs = [], []
    for phase in range(m.n_phases):
        k = 3 - phase  # free knee, then locked
        q, qd = sim.q[0, phase, :, :k], sim.qd[0, phase, :, :k]
        h = jax.vmap(
            lambda a, b, p=phase: _swing_foot(m, p, a, b, np.cos(arc), np.sin(arc))[0]
        )(q, qd)
        ts.append(np.asarray(sim.t[0, phase]))
        hs.append(np.asarray(h))
    return np.concatenate(ts), np.concatenate(hs)


paper = jw.find_gait(walker)
fig, axs = plt.subplots(1, 2, figsize=(10, 3.2), sharey=True)
scuff = {}
for ax, (label, model, g) in zip(
    axs,
    [
        ("slope 0.2 (the paper's)", walker, paper),
        ("slope 0.15", at_slope(0.15), stable),
    ],
    strict=True,
):
    for name, arc in (
        ("rigid foot, ± foot arc", float(g.foot_arc)),
        ("leg's end", 0.0),
    ):
        t, h = foot_track(model, g, arc)
        ax.plot(t, 1e3 * h, label=name)
    ax.axhline(0, color="k", lw=0.8)
    ax.axvline(
        float(g.steps.event_times[0, 0]), color="grey", ls=":", label="knee lock"
    )
    ax.plot(float(g.swing_clearance_time), 1e3 * float(g.swing_clearance), "kv", ms=7)
    ax.set_title(
        f"{label}: rigid foot dips {1e3 * float(g.swing_clearance):+.1f} mm",
        fontsize=9,
    )
    ax.set_xlabel("time after heel strike (s)")
    scuff[label] = float(g.swing_clearance)
axs[0].set_ylabel("swing foot's lowest point above the slope (mm)")
axs[0].set_ylim(-60, 120)
axs[0].legend(fontsize=7)
plt.show()

# %% [markdown]
# The rigid foot passes **43.8 mm** through the slope on the paper's gait, just
# before mid-swing, and 18.6 mm at slope 0.15; the leg's end dips 1.8 mm at 0.2 and
# clears the slope by 2 cm at 0.15. The paper's rule (knee lock and heel strike only)
# accepts both. `Integrator(min_swing_clearance=0.0)` makes such a step a failure
# (`RESULTS.swing_foot_scuffs`).
#
# **How much of the paper's parameter range scuffs?** Its four studies (Figs 4-7,
# under both readings of its foot radius), gait by gait:

# %%
points = 3 if QUICK else 11
keys = ["fig4"] if QUICK else list(FIGURES)
readings = ["fraction"] if QUICK else list(READINGS)
leg_end = jw.Integrator(swing_foot_arc=0.0)
census = []
for key in keys:
    spec = FIGURES[key]
    for reading in readings:
        x_axis = spec["axis"](np.linspace(*spec["x"], points), reading)
        c_axis = curve_axis(spec["curves"], reading)
        rigid = jw.sweep(walker, x_axis, c_axis, progress=None)
        ok = np.asarray(rigid.ok)
        row = dict(
            study=f"{key} ({reading})",
            gaits=int(ok.sum()),
            rigid=np.asarray(rigid.gait.swing_clearance)[ok],
        )
        if not QUICK:
            end = jw.sweep(walker, x_axis, c_axis, integrator=leg_end, progress=None)
            row["leg_end"] = np.asarray(end.gait.swing_clearance)[ok]
        census.append(row)

every = np.concatenate([r["rigid"] for r in census])
print(f"{'study':<22}{'gaits':>6}  rigid foot: scuff, dip (mm)      leg's end: scuff")
for r in census:
    if not r["gaits"]:
        print(f"{r['study']:<22}{0:>6}  (no verified gait)")
        continue
    dips = -1e3 * r["rigid"][r["rigid"] < 0]
    span = f"({dips.min():5.1f} - {dips.max():5.1f})" if dips.size else ""
    line = f"{r['study']:<22}{r['gaits']:>6}  {dips.size:>3} {span:<15}"
    if "leg_end" in r:
        e = r["leg_end"]
        line += f"       {np.sum(e < 0):>3} (up to {max(0.0, -1e3 * e.min()):.1f} mm)"
    print(line)
scuffs = -1e3 * every[every < 0]
print(
    f"all: {scuffs.size} of {every.size} verified gaits scuff with the rigid foot, "
    f"by {scuffs.min():.1f} - {scuffs.max():.1f} mm (median {np.median(scuffs):.1f})"
)
if not QUICK:
    ends = np.concatenate([r["leg_end"] for r in census])
    print(
        f"     {np.sum(ends < 0)} of {ends.size} with the leg's end, by up to "
        f"{-1e3 * ends.min():.1f} mm"
    )

# %% [markdown]
# ## 3. Chaos, told apart
#
# `walk(..., lyapunov=True)` carries a tangent vector along the walk through the
# autodiff Jacobian of each step and reports the largest Lyapunov exponent per step
# with a 95 % band. On a stable period-1 gait it equals `ln ρ`; on the paper's
# walk at slope 0.2 it is positive: chaos. Below, next to the bifurcation diagram.

# %%
if QUICK:
    diagram = jw.bifurcation(
        walker, "slope", np.linspace(0.13, 0.22, 6), steps=40, transient=20
    )
    lyap_slopes = np.array([0.15, 0.19, 0.195, 0.2])
    steps, transient = 120, 60
else:
    diagram = jw.bifurcation(
        walker, "slope", np.linspace(0.13, 0.22, 91), steps=600, transient=400
    )
    lyap_slopes = np.linspace(0.13, 0.21, 33)
    steps, transient = 2000, 1000


def released(slope):
    g = jw.find_gait(at_slope(slope))
    return jw.release_state(g), g


exponents = []
for s in lyap_slopes:
    start, g = released(float(s))
    w = jw.walk(
        at_slope(float(s)), start, steps=steps, transient=transient, lyapunov=True
    )
    exponents.append((float(w.lyapunov), float(w.lyapunov_band), w.kind()))
    if float(s) in (0.15, 0.19, 0.2):
        lam_s, band_s = exponents[-1][:2]
        print(f"slope {s}: {w.kind()}; exponent {lam_s:+.4f} ± {band_s:.4f} per step")
lam = np.array([e[0] for e in exponents])
band = np.array([e[1] for e in exponents])
rho15 = float(stable.spectral_radius)
print(f"ln ρ at 0.15: {np.log(rho15):+.4f}")

fig, (top, bottom) = plt.subplots(2, 1, figsize=(7, 6), sharex=True)
jw.plot.bifurcation(diagram, ax=top)
top.set_xlabel("")
bottom.fill_between(lyap_slopes, lam - band, lam + band, alpha=0.3)
bottom.plot(lyap_slopes, lam, "o-", ms=3)
bottom.axhline(0, color="k", lw=0.8)
bottom.set_xlabel("slope (rad)")
bottom.set_ylabel("largest Lyapunov exponent (per step)")
plt.show()

# %% [markdown]
# Below the flip (0.184) the exponent follows `ln ρ` of the stable gait; it climbs to
# 0 at each period doubling (a multiplier at -1) and drops in between, where the
# period-2 and period-4 gaits are stable; beyond the cascade (≈ 0.197) it is
# positive. At the paper's slope 0.2 a small error in the state grows by e^0.39 ≈
# 1.5 a step: the speed the paper reports is the average of a chaotic walk. Above
# 0.2 the released walker falls (no exponent).
