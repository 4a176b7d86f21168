# %% [markdown]
# # Stability: Floquet multipliers, period doubling, the bifurcation diagram
#
# A gait is a fixed point of the stride map `P` (heel strike to heel strike); its
# Floquet multipliers are the eigenvalues of the autodiff Jacobian `∂P/∂x` there. The
# gait is stable when all lie inside the unit circle. For a robot designer this is
# *the* question: which designs walk, and how robustly?
#
# Set `JAXWALK_QUICK=1` for the short version (what CI runs).

# %%
import os

import jax

jax.config.update("jax_enable_x64", True)

import matplotlib.pyplot as plt
import numpy as np

import jaxwalk as jw

QUICK = os.environ.get("JAXWALK_QUICK") == "1"
walker = jw.presets.gb_female()
gait = jw.find_gait(walker)
print(gait)
print("multipliers:", np.round(np.asarray(gait.multipliers), 5))

# %% [markdown]
# One multiplier is below -1: the paper's walker at slope 0.2 is *flip* unstable (a
# perturbation alternates sign and grows step to step). Check it against the walk
# itself: released 1e-6 from the gait, the deviation of the stance angle at each heel
# strike grows by that multiplier per step.

# %%
sim = jw.simulate(walker, gait.state + np.array([1e-6, 0, 0]), steps=6, samples=30)
q1 = np.asarray(sim.q)[:, 0, 0, 0]
dev = q1 - float(gait.state[0])
ratios = dev[2:] / dev[1:-1]
print("deviation ratios step to step:", np.round(ratios, 3))
lam = float(np.real(gait.multipliers[np.argmax(np.abs(gait.multipliers))]))
print(f"dominant multiplier {lam:.4f}")
assert np.all(np.abs(ratios - lam) < 0.05 * abs(lam))

# %% [markdown]
# ## The period-1 branch in slope
#
# Pseudo-arclength continuation follows the gait down the slope and detects where a
# multiplier crosses -1 (period doubling) or +1 (a fold, where this gait meets a
# second, faster one and both disappear).

# %%
branch = jw.continuation(walker, "slope", stop=0.11, ds_max=0.3, max_points=30)
print(branch)
pd = branch.period_doublings()[0]
(fold,) = branch.folds()
print(
    f"stable between the fold at slope {fold:.5f} and the period doubling at {pd:.5f}"
)

# %%
fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(11, 4))
s = branch.stable
ax1.plot(branch.values, branch.speed, "-", color="0.6", lw=1)
ax1.plot(branch.values[s], branch.speed[s], "o", ms=4, label="stable")
ax1.plot(branch.values[~s], branch.speed[~s], "o", mfc="none", ms=4, label="unstable")
for p in branch.special:
    ax1.axvline(p.value, ls=":", color="k", lw=0.8)
    ax1.text(
        p.value, ax1.get_ylim()[1], f" {p.kind}", rotation=90, va="top", fontsize=8
    )
ax1.set_xlabel("slope (rad)")
ax1.set_ylabel("walking speed (m/s)")
ax1.legend(fontsize=8)
for k in range(3):
    ax2.plot(branch.values, np.abs(branch.multipliers[:, k]), ".", ms=3)
ax2.axhline(1, color="k", lw=0.8)
ax2.set_xlabel("slope (rad)")
ax2.set_ylabel("|multiplier|")
ax2.set_yscale("log")
fig.tight_layout()
plt.show()

# %% [markdown]
# ## The period-2 gait born at the doubling
#
# Past the doubling, the walker alternates a long and a short step. `switch_branch`
# finds that period-2 gait next to the doubling; a released walker settles on it.

# %%
point = next(p for p in branch.special if p.kind == "period_doubling")
m2, g2 = jw.switch_branch(branch, point)
print(f"slope {float(m2.slope):.5f}:", g2)
w2 = jw.walk(m2, g2, steps=40, transient=20)
print("released on it:", w2.kind(), f"mean speed {float(w2.mean_speed):.5f} m/s")
assert g2.period == 2 and w2.kind() == "period-2"
ax = jw.plot.multipliers(g2, label="period-2 gait")
jw.plot.multipliers(gait, ax=ax, label="period-1 gait, slope 0.2")
ax.legend(fontsize=8)
plt.show()

# %% [markdown]
# ## The bifurcation diagram
#
# For each slope: the period-1 gait, and where a walker released next to it goes
# (the kept step times of a long walk). Period-1 where the gait is stable, then
# period-2, then aperiodic walking (the paper's slope 0.2) and falls.

# %%
slopes = np.linspace(0.13, 0.22, 6 if QUICK else 46)
steps, transient = (40, 20) if QUICK else (600, 400)
diagram = jw.bifurcation(walker, "slope", slopes, steps=steps, transient=transient)
print(diagram)
ax = jw.plot.bifurcation(diagram)
ax.set_title("GB/T female walker")
plt.show()
