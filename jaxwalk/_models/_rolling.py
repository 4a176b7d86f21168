"""Closed-form equations of motion of a rigid stance leg rolling on a round foot.

The kneed and compass walkers share one structure: a rigid stance leg whose foot
arc (radius `r`, centre at distance `D = L - r` below the hip) rolls without
slipping, and a swing chain hung at the hip. Their Euler-Lagrange equations
`M q̈ = f` then take the closed form below (the paper's Sec. 2.1, with the two
misprints of docs/model.md corrected), in terms of a few inertial constants:

- `A0`: `Σ m |r_b - C|²`-type constant of `M11` (whole walker about the foot centre,
  plus the stance inertias), `W`: first moment of the whole walker about the foot
  centre along the stance leg (swing bodies counted at the hip), `M M_tot`.
- per swing link `i`: `B_i` its first moment about its proximal joint as seen from
  the hip, `J_i` its diagonal entry; `E` the thigh-shank coupling of the kneed leg.

    M11 = A0 + 2 r W cos q1,   M1i = -B_i (r cos qi + D cos(q1 - qi))
    f1  = r W sin q1 q̇1² - Σ B_i (r sin qi - D sin(q1 - qi)) q̇i²
          - g M_tot r sin γ + g W sin(q1 - γ)
    fi  = -B_i D sin(q1 - qi) q̇1² - g B_i sin(qi - γ)   (+ the E terms, 3 links)

Each sine and cosine of an angle is taken once and the differences formed by the
angle-sum identities (f64 `sin`/`cos` dominate the cost under `vmap`). The models
hand these to `jaxwalk` through `AbstractWalker.equations_of_motion`; the tests
check them against the equations that `jaxwalk` derives by autodiff from the same
kinematics, to round-off.
"""

import jax.numpy as jnp

__all__ = ["RollingConstants", "rolling_equations"]


class RollingConstants:
    """Inertial constants of a rolling stance leg with a swing chain (see module doc).

    `swing` holds `(B_i, J_i)` per swing link, hip to foot; `coupling` is the
    thigh-shank coupling `E` of a two-link swing leg (ignored for one link).
    """

    __slots__ = ("r", "D", "A0", "W", "mass", "swing", "coupling")

    def __init__(self, r, D, A0, W, mass, swing, coupling=None):
        self.r, self.D, self.A0, self.W, self.mass = r, D, A0, W, mass
        self.swing, self.coupling = tuple(swing), coupling


def rolling_equations(c, gravity, slope, q, qd):
    """`(M, f)` of `M q̈ = f` for stance angle `q[0]` and swing links `q[1:]`.

    Returns `M` of shape `(n, n)` and `f` of shape `(n,)`, with `n = 1 + len(c.swing)`
    (2 or 3); SI units (kg m², N m).
    """
    n = 1 + len(c.swing)
    s = jnp.sin(q)
    co = jnp.cos(q)
    sg, cg = jnp.sin(slope), jnp.cos(slope)
    r, D, W = c.r, c.D, c.W
    u2 = qd * qd
    m11 = c.A0 + 2.0 * r * W * co[0]
    f1 = (
        r * W * s[0] * u2[0]
        - gravity * c.mass * r * sg
        + gravity * W * (s[0] * cg - co[0] * sg)
    )
    row1, rest, f_rest = [m11], [], []
    for i, (b, j) in enumerate(c.swing, start=1):
        c1i = co[0] * co[i] + s[0] * s[i]
        s1i = s[0] * co[i] - co[0] * s[i]
        row1.append(-b * (r * co[i] + D * c1i))
        f1 = f1 - b * (r * s[i] - D * s1i) * u2[i]
        f_rest.append(-b * D * s1i * u2[0] - gravity * b * (s[i] * cg - co[i] * sg))
        rest.append(j)
    if n == 2:
        mass = jnp.stack([jnp.stack([row1[0], row1[1]]), jnp.stack([row1[1], rest[0]])])
        return mass, jnp.stack([f1, f_rest[0]])
    c23 = co[1] * co[2] + s[1] * s[2]
    s23 = s[1] * co[2] - co[1] * s[2]
    m23 = c.coupling * c23
    f2 = f_rest[0] - c.coupling * s23 * u2[2]
    f3 = f_rest[1] + c.coupling * s23 * u2[1]
    mass = jnp.stack(
        [
            jnp.stack([row1[0], row1[1], row1[2]]),
            jnp.stack([row1[1], rest[0], m23]),
            jnp.stack([row1[2], m23, rest[1]]),
        ]
    )
    return mass, jnp.stack([f1, f2, f3])
