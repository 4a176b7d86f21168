# %% [markdown]
# # jaxwalk quick start: the GB/T 17245-2004 female walker
#
# The paper's walker: a kneed passive walker with GB/T adult-female legs, round feet
# (radius 0.4 × leg length) on a 0.2 rad slope. We find its period-1 gait, look at its
# stability, rank the body parameters by how much they move the walking speed, and
# draw a few steps.
#
# (A jupytext `py:percent` file: open it in Jupyter with jupytext, or run it as a
# script.)

# %%
import jax

jax.config.update("jax_enable_x64", True)

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

import jaxwalk as jw

walker = jw.presets.gb_female()
gait = jw.find_gait(walker)
print(gait)

# %% [markdown]
# The period-1 gait has a multiplier below −1: it is unstable through a period
# doubling. A walker released near it keeps walking, on an aperiodic attractor around
# it. Twenty steps from a small perturbation:

# %%
walk = jw.simulate(walker, gait.state + 1e-3, steps=20, samples=30)
speeds = np.asarray(walk.speed)
print("step speeds (m/s):", np.round(speeds, 3))
print(f"mean over the walk: {speeds.mean():.3f} m/s")

# %% [markdown]
# Exact speed gradients (implicit differentiation through the fixed point), ranked
# by elasticity:

# %%
sens = jw.sensitivity(walker, "speed", guess=gait)
print(sens)

# %% [markdown]
# A stick figure of the walk (world frame: slope descending to the right).

# %%
fig, ax = plt.subplots(figsize=(9, 3))
pts = {k: np.asarray(v) for k, v in walk.points.items()}
for i in range(0, 6):
    for phase in range(walker.n_phases):
        for j in (0, 15):
            hip = pts["hip"][i, phase, j]
            for side in ("stance", "swing"):
                knee = pts[f"{side}_knee"][i, phase, j]
                foot = pts[f"{side}_center"][i, phase, j]
                ax.plot(*np.stack([hip, knee, foot]).T, "-", lw=1, alpha=0.6)
x = np.array([pts["hip"][0, 0, 0, 0] - 1, pts["hip"][5, -1, -1, 0] + 1])
ax.plot(x, -np.tan(float(walker.slope)) * x, "k-", lw=0.8)
ax.set_aspect("equal")
ax.set_title("GB/T female walker, 6 steps")
fig.savefig("quickstart_walk.png", dpi=80)
