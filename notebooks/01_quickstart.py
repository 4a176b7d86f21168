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
walk = jw.simulate(walker, gait.state + 1e-3, steps=6, samples=30)
speeds = np.asarray(walk.speed)
print("step speeds (m/s):", np.round(speeds, 4))
print(
    f"gait speed {float(gait.speed):.4f} m/s; mean over the walk {speeds.mean():.4f} m/s"
)

# %% [markdown]
# The multipliers on the unit circle: one outside, on the negative real axis.

# %%
ax = jw.plot.multipliers(gait)
ax.figure.savefig("quickstart_multipliers.png", dpi=80)

# %% [markdown]
# Exact speed gradients (implicit differentiation through the fixed point), ranked
# by elasticity (% change of speed per % change of the field):

# %%
sens = jw.sensitivity(walker, "speed", guess=gait)
print(sens)

# %% [markdown]
# The walk as the paper's Fig. 3 draws it, a strip of poses down the slope (legs
# coloured by leg, round feet as arcs), and as a film.

# %%
fig = jw.plot.snapshots(walk, walker, count=10, path="quickstart_walk.png")
anim = jw.plot.animate(walk, walker, "quickstart_walk.gif", fps=15)
print("film frames:", len(jw.plot.frames(walk, walker, fps=15)))
