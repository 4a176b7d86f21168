# %% [markdown]
# # Design with exact gradients: the fastest walker within anthropometric bounds
#
# The paper selects race walkers by indicators read off its sweeps: longer shanks,
# a larger shank/leg ratio, longer legs and larger (rounder) feet walk faster. Here
# we ask the question directly: over leg length `L`, shank/leg ratio `ρ` and foot
# radius fraction `f = r / L`, within bounds, which walker is fastest? Projected
# gradient ascent with the exact `dv/dp` (implicit differentiation through the gait,
# chain rule through the body-scaling maps), then a check of the optimum.
#
# Bounds (illustrative, state your own):
# - `L`: statures 1.55-1.75 m at the GB/T proportions (L = 0.498 × stature).
# - `ρ`: ±5 % about the GB/T value 0.4396 (shank incl. foot height / leg).
# - `f`: 0.38-0.42, about the paper's 0.40-0.42.

# %%
import os

import jax

jax.config.update("jax_enable_x64", True)

import jax.numpy as jnp
import matplotlib.pyplot as plt
import numpy as np

import jaxwalk as jw
from jaxwalk import axes

QUICK = os.environ.get("JAXWALK_QUICK") == "1"
base = jw.presets.gb_female()
L0 = float(base.thigh_length + base.shank_length)
rho0 = float(base.shank_length) / L0
names = ("leg_length", "shank_ratio", "foot_radius_fraction")
units = ("m", "1", "1")
lo = np.array([0.498 * 1.55, 0.95 * rho0, 0.38])
hi = np.array([0.498 * 1.75, 1.05 * rho0, 0.42])
leg, ratio, frac = (
    axes.leg_length([L0]),
    axes.shank_ratio([rho0]),
    axes.foot_radius_fraction([0.4]),
)


def build(p):
    """The walker at design p = (L m, ρ, f): leg scaled, shank ratio set, foot last."""
    m = leg.apply(base, p[0])
    m = ratio.apply(m, p[1])
    return frac.apply(m, p[2])


def speed_and_gradient(p, guess):
    """Speed (m/s) of the period-1 gait at p and its exact gradient dv/dp."""
    model = build(jnp.asarray(p))
    sens = jw.sensitivity(model, "speed", guess=guess)
    # dv/dp = Σ_fields dv/dfield · dfield/dp: one jvp of the body map per variable.
    grad = np.empty(3)
    for i in range(3):
        _, tangent = jax.jvp(build, (jnp.asarray(p),), (jnp.eye(3)[i],))
        grad[i] = sum(
            float(getattr(sens.gradient, n)) * float(getattr(tangent, n))
            for n in sens.gradient.__dataclass_fields__
        )
    return float(sens.value), grad, sens.gait


p0 = np.array([L0, rho0, 0.40])
v0, g0, gait0 = speed_and_gradient(p0, None)
print(
    f"GB/T walker: {v0:.4f} m/s; dv/dp =",
    dict(zip(names, np.round(g0, 4), strict=True)),
)

# %% [markdown]
# The gradient is checked against central differences of re-solved gaits through
# the same body map before we trust it with the optimisation.

# %%
for i, name in enumerate(names):
    h = 1e-5 * p0[i]
    e = np.eye(3)[i] * h
    fd = (
        float(jw.find_gait(build(jnp.asarray(p0 + e)), gait0).speed)
        - float(jw.find_gait(build(jnp.asarray(p0 - e)), gait0).speed)
    ) / (2 * h)
    print(f"{name:<22} exact {g0[i]:+.6f}  finite difference {fd:+.6f}")
    assert abs(fd - g0[i]) < 1e-5 * max(1.0, abs(g0[i]))

# %% [markdown]
# Projected gradient ascent in the scaled box `u = (p - lo) / (hi - lo) ∈ [0, 1]³`,
# each step warm-started from the last gait: move along the gradient of the free
# variables (those not held by an active bound), a fixed length 0.5 in `u`, clipped
# to the box. A step that loses the gait (no verified period-1 gait) is halved.
# It stops when every variable is held by a bound or the free gradient vanishes.

# %%
u = (p0 - lo) / (hi - lo)
gait, v = gait0, v0
history = [v0]
rate = 0.5
for it in range(20):
    v, g, gait = speed_and_gradient(lo + u * (hi - lo), gait)
    gu = g * (hi - lo)  # gradient in scaled coordinates (m/s per unit of u)
    held = ((u >= 1) & (gu > 0)) | ((u <= 0) & (gu < 0))
    d = np.where(held, 0.0, gu)
    if np.linalg.norm(d) < 1e-9:
        break
    while True:
        trial = np.clip(u + rate * d / np.linalg.norm(d), 0.0, 1.0)
        test = jw.find_gait(
            build(jnp.asarray(lo + trial * (hi - lo))), gait, throw=False
        )
        if test.result == jw.RESULTS.successful:
            break
        rate /= 2
    u = trial
    history.append(float(test.speed))
    print(f"step {it + 1}: u = {np.round(u, 3)}, speed {float(test.speed):.4f} m/s")

p_opt = lo + u * (hi - lo)
v_opt, g_opt, gait_opt = speed_and_gradient(p_opt, gait)
print(
    f"optimum: {dict(zip(names, np.round(p_opt, 4), strict=True))}, speed {v_opt:.4f} m/s (+{100 * (v_opt / v0 - 1):.1f} %)"
)

# %% [markdown]
# **Optimality check (KKT).** At a box optimum every component of the gradient must
# push out of the box where the bound is active and vanish where it is not.

# %%
at_hi, at_lo = np.isclose(u, 1.0), np.isclose(u, 0.0)
for i, name in enumerate(names):
    state = "upper bound" if at_hi[i] else "lower bound" if at_lo[i] else "interior"
    print(f"{name:<22} {p_opt[i]:.4f} {units[i]:<2} ({state}); dv/dp = {g_opt[i]:+.4f}")
assert np.all(g_opt[at_hi] > 0) and np.all(g_opt[at_lo] < 0)
assert np.all(np.abs(g_opt[~(at_hi | at_lo)]) < 1e-3)

# %% [markdown]
# **Against the paper's selection indicators.** The optimum sits where the paper's
# indicators point (all three at their upper bounds: longer legs, a longer shank for
# the leg, a rounder foot). What the gradient adds is the ranking: the speed gained
# across each bound's range, to first order.

# %%
gain = g0 * (hi - lo)
for i in np.argsort(-np.abs(gain)):
    print(f"{names[i]:<22} range {lo[i]:.3f}-{hi[i]:.3f}: {gain[i]:+.3f} m/s")
print(
    "stability at the optimum:",
    "stable" if bool(gait_opt.stable) else "unstable",
    f"(spectral radius {float(gait_opt.spectral_radius):.3f})",
)

# %%
fig, ax = plt.subplots(figsize=(5, 3.5))
ax.plot(history, "o-")
ax.set_xlabel("iteration")
ax.set_ylabel("speed (m/s)")
ax.set_title("projected gradient ascent")
fig.tight_layout()
plt.show()
