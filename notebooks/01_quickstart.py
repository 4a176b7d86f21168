# %% [markdown]
# # jaxwalk quick start: the GB/T 17245-2004 female walker
#
# The paper's walker: a kneed passive walker with GB/T adult-female legs, round feet
# (radius 0.4 × leg length) on a 0.2 rad slope. We find its period-1 gait, look at its
# stability, rank the body parameters by how much they move the walking speed, and
# draw a few steps.
#
# (`01_quickstart.ipynb` and `01_quickstart.py` are a jupytext pair: the notebook
# holds the outputs, the script the same cells as plain Python; `jupytext --sync`
# brings either up to date with the other.)

# %%
import jax

jax.config.update("jax_enable_x64", True)

import matplotlib.pyplot as plt
import numpy as np

import jaxwalk as jw

walker = jw.presets.gb_female()
gait = jw.find_gait(walker)
print(gait)

# %% [markdown]
# The period-1 gait has a multiplier below −1: it is unstable through a period
# doubling. A walker released near it keeps walking, on an aperiodic attractor around
# it. Six steps from a small perturbation:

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
plt.show()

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
fig = jw.plot.snapshots(walk, walker, count=10)
plt.show()

# %% [markdown]
# A film is a file: `animate` writes a GIF into `out/` next to the notebook (a
# folder git ignores) that you can share or put in a slide, and the notebook shows
# it.

# %%
import base64
from pathlib import Path

from IPython.display import display

GIF = Path("out") / "quickstart_walk.gif"
GIF.parent.mkdir(exist_ok=True)
anim = jw.plot.animate(walk, walker, GIF, fps=15)
plt.close("all")  # the film is shown below, not its first frame
print("film frames:", len(jw.plot.frames(walk, walker, fps=15)))
# One output in two forms: image/gif, and an HTML <img> for viewers that render
# no image/gif (the docs site's notebook converter).
gif = base64.b64encode(GIF.read_bytes()).decode()
img = f'<img src="data:image/gif;base64,{gif}" alt="The walk as a film">'
display({"image/gif": gif, "text/html": img}, raw=True)
