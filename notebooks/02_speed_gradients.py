# %% [markdown]
# # Speed gradients of the GB/T walker
#
# Which body measure makes a faster walker? `jaxwalk.sensitivity` differentiates the
# walking speed of the period-1 gait with respect to every model field, exactly:
# implicit differentiation through the fixed point `x* = P(x*, p)` of the stride map,
# `dx*/dp = (I - ∂P/∂x)⁻¹ ∂P/∂p`, with the partials by forward-mode autodiff through
# the integrator and its events. Here we rank the fields and check every derivative
# against central finite differences of re-solved gaits.

# %%
import dataclasses

import jax

jax.config.update("jax_enable_x64", True)

import matplotlib.pyplot as plt

import jaxwalk as jw

walker = jw.presets.gb_female()
gait = jw.find_gait(walker)
sens = jw.sensitivity(walker, "speed", guess=gait)
print(sens)

# %% [markdown]
# The elasticity is the percentage change of speed per percent change of the field.
# The foot radius dominates, then gravity (speed ∝ √g for a fixed shape, elasticity
# exactly 1/2: a check in itself), then the thigh length.

# %%
ax = jw.plot.sensitivity(sens)
ax.set_title("elasticity of walking speed, GB/T female walker")
ax.figure.tight_layout()
plt.show()
e_g = float(sens.elasticity.gravity)
print(f"gravity elasticity: {e_g:.10f} (theory 0.5; off by {abs(e_g - 0.5):.1e})")

# %% [markdown]
# ## The check: central differences of re-solved gaits
#
# For each field, re-solve the gait at `p ± h` (warm-started from the gait; Newton
# tolerance 1e-10) and difference the speeds. With a relative step `h = 1e-5 |p|`
# the truncation error is `O(h²) ≈ 1e-10` and the solver's error contributes
# `~1e-10 / h`: agreement to about 1e-5 relative is what finite differences can
# confirm; the exact derivative is better than that. A field at zero (the GB/T
# walker has no hip mass) cannot go negative: there a one-sided second-order
# difference with `h = 1e-4` kg.


# %%
def speed_at(name, value):
    return float(jw.find_gait(dataclasses.replace(walker, **{name: value}), gait).speed)


rows = []
for name, derivative, _ in sens.table():
    value = float(getattr(walker, name))
    if value:
        h = 1e-5 * abs(value)
        fd = (speed_at(name, value + h) - speed_at(name, value - h)) / (2 * h)
    else:
        h = 1e-4
        f0, f1, f2 = (speed_at(name, value + k * h) for k in (0, 1, 2))
        fd = (-3 * f0 + 4 * f1 - f2) / (2 * h)
    rows.append(
        (name, derivative, fd, abs(fd - derivative) / max(abs(derivative), 1e-3))
    )
print(f"{'field':<15}{'exact':>14}{'finite diff':>14}{'rel. diff':>11}")
for name, exact, fd, rel in rows:
    print(f"{name:<15}{exact:>14.6g}{fd:>14.6g}{rel:>11.1e}")
worst = max(r[3] for r in rows)
print(f"worst relative difference: {worst:.1e}")
assert worst < 1e-4, "exact and finite-difference gradients disagree"

# %% [markdown]
# ## Per unit of body measure
#
# A biomechanist thinks in centimetres and kilograms: the change of speed for +1 cm
# of each length and +1 kg of each mass (linear prediction from the gradient).

# %%
per_cm = {
    n: 0.01 * float(getattr(sens.gradient, n))
    for n in ("thigh_length", "shank_length", "foot_radius", "thigh_com", "shank_com")
}
per_kg = {
    n: float(getattr(sens.gradient, n))
    for n in ("thigh_mass", "shank_mass", "hip_mass")
}
for n, v in per_cm.items():
    print(f"+1 cm {n:<13} {1000 * v:+7.2f} mm/s")
for n, v in per_kg.items():
    print(f"+1 kg {n:<13} {1000 * v:+7.2f} mm/s")
