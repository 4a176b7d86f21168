"""Draw docs/images/gbt_atlas.png: the GB/T walker's stability atlas in (slope, foot
radius) (left), and in (slope, leg length) with the foot radius held in metres
(middle) or scaled with the leg (right). Run: `python docs/images/make_atlas.py`
(~12 min on 2 cores)."""

import json
from pathlib import Path

import jax

jax.config.update("jax_enable_x64", True)

import matplotlib  # noqa: E402

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import jaxwalk as jw  # noqa: E402

HERE = Path(__file__).parent
walker = jw.presets.gb_female()
slopes = np.linspace(0.10, 0.24, 15)
planes = {
    "foot radius": ("foot_radius", np.linspace(0.20, 0.46, 14)),
    "leg length": ("leg_length", np.linspace(0.70, 1.00, 13)),
    "leg length, foot scaled": (
        "leg_length_scaled_foot",
        np.linspace(0.70, 1.00, 7),
    ),
}
fig, axs = plt.subplots(1, 3, figsize=(16, 4.4))
summary = {}
for ax, (reading, b) in zip(axs, planes.items(), strict=True):
    a = jw.atlas(walker, ("slope", slopes), b, max_points=60, progress=True)
    print(a, flush=True)
    jw.plot.atlas(a, ax=ax)
    ax.set_title(f"GB/T walker: slope and {reading}", fontsize=9)
    fa, fb, fv = a.fastest_stable()
    summary[reading] = dict(
        stable_fraction=a.stable_fraction(),
        fastest_stable=(fa, fb, fv),
        curves=[str(c) for c in a.curves],
    )
fig.tight_layout()
fig.savefig(HERE / "gbt_atlas.png", dpi=110)
print(json.dumps(summary, indent=1))
