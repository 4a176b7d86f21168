"""Small shared test helpers (finite differences, comparisons)."""

import dataclasses

import numpy as np


def central_difference(fn, x, h):
    """Central finite-difference Jacobian of `fn: R^n -> R^m` at `x`, step `h`."""
    x = np.asarray(x, dtype=float)
    cols = []
    for i in range(x.size):
        e = np.zeros_like(x)
        e[i] = h
        cols.append((np.asarray(fn(x + e)) - np.asarray(fn(x - e))) / (2 * h))
    return np.stack(cols, axis=-1)


def field_derivative(fn, model, name, rel_step):
    """d fn(model) / d field by a second-order difference on a relative step.

    Central where the field can move both ways; a second-order one-sided
    (forward) difference for a field at zero (e.g. `hip_mass = 0`, whose negative
    values are not physical).
    """
    p = float(getattr(model, name))
    h = rel_step * (abs(p) if p != 0 else 1.0)

    def at(v):
        return float(fn(dataclasses.replace(model, **{name: v})))

    if p == 0:
        return (-3 * at(p) + 4 * at(p + h) - at(p + 2 * h)) / (2 * h)
    return (at(p + h) - at(p - h)) / (2 * h)


#: Fields varied by the random-walker tests (and benchmarks/random_walkers.py).
VARIED = ("thigh_mass", "shank_mass", "shank_length", "foot_radius", "slope")


def scaled(model, scales):
    """`model` with each of `VARIED` multiplied by the matching scale."""
    return dataclasses.replace(
        model, **{f: getattr(model, f) * s for f, s in zip(VARIED, scales, strict=True)}
    )
