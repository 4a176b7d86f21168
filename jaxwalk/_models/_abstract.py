"""The interface every walker provides, and the geometry it shares.

Conventions (used by every model, in one place)
------------------------------------------------
* Frame: the *slope frame*. `x` runs down the slope (the walking direction), `y` is
  normal to the slope, pointing away from it. Gravity is `g (sin γ, -cos γ)`.
  World coordinates (horizontal X forward, vertical Y up) are
  `X = x cos γ + y sin γ`, `Y = -x sin γ + y cos γ`.
* Angles: every generalised coordinate is an *absolute* segment angle measured from
  the slope normal, counter-clockwise positive, of the vector pointing from the
  segment's distal end up to its proximal end: `e(q) = (-sin q, cos q)`. So a stance
  leg that leans back (hip behind the foot) has `q > 0`, and walking forward makes
  `q` decrease. This matches Garcia et al. (1998) for the stance angle and the
  paper's θ1, θ2, θ2s.
* Coordinates: `q[0]` stance leg, `q[1]` swing leg (swing thigh for the kneed
  walker), `q[2]` swing shank (kneed walker, knee free).
* Round feet: the foot is a circular arc whose centre lies on the leg axis at
  distance `foot_radius` from the leg's end. The stance foot rolls without slipping:
  its arc centre is at `(-r q1, r)` (an anchor chosen per step, so only differences of
  `x` carry meaning). The swing foot touches the ground when its arc centre is at
  height `r`.
* Section state (the Poincaré section just after heel strike, knee straight):
  `x = (q1, q̇1, q̇2)`; there the swing leg mirrors the stance leg, `q2 = q3 = -q1`,
  and `q̇3 = q̇2`. Two impacts lose no information about it, and it carries no
  trivial unit multiplier.
"""

import abc

import equinox as eqx
import jax
import jax.numpy as jnp

from ._guards import ARM_ANGLE
from ._validate import check_concrete

__all__ = ["AbstractWalker", "up", "rolling_center"]


def segment_changes(model, prefix, length):
    """Changes that stretch segment `prefix` (`thigh`, `shank`, `leg`) of `model` to
    `length`: its mass and CoM fraction kept, its inertia × (scale)²."""
    s = length / getattr(model, f"{prefix}_length")
    return {
        f"{prefix}_length": length,
        f"{prefix}_com": getattr(model, f"{prefix}_com") * s,
        f"{prefix}_inertia": getattr(model, f"{prefix}_inertia") * s**2,
    }


def up(q):
    """Unit vector from a segment's distal end to its proximal end, shape `(..., 2)`."""
    return jnp.stack([-jnp.sin(q), jnp.cos(q)], axis=-1)


def rolling_center(q1, radius):
    """Arc centre of a stance foot rolling without slipping, slope frame, `(2,)`."""
    return jnp.stack([-radius * q1, radius + 0.0 * q1])


class AbstractWalker(eqx.Module):
    """A planar passive walker on a slope.

    A concrete walker is a final `equinox.Module` whose fields are physical
    parameters in SI units (or Garcia's dimensionless units for `SimplestWalker`).
    It describes *what it is* (bodies and their kinematics in each phase, guards,
    which impact ends each phase); `jaxwalk` derives the equations of motion, impact
    maps, stride map and gait from that description.

    Phases are static Python integers `0 .. n_phases - 1`; a stride runs them in
    order, and the impact that ends the last phase swaps the legs.
    """

    slope: eqx.AbstractVar[jax.Array]
    gravity: eqx.AbstractVar[jax.Array]
    foot_radius: eqx.AbstractVar[jax.Array]

    # --- what a model must provide -------------------------------------------------
    #: The walker's name in the registry (`jaxwalk._models.MODELS`), the CLI's
    #: `--model` and parameter files' `"model"` key.
    kind: eqx.AbstractClassVar[str]
    n_phases: eqx.AbstractClassVar[int]
    phase_names: eqx.AbstractClassVar[tuple[str, ...]]
    n_dof_per_phase: eqx.AbstractClassVar[tuple[int, ...]]
    #: The units of the fields and of every result: `"SI"`, or what a dimensionless
    #: walker measures lengths, times and speeds in.
    units = "SI"

    def __check_init__(self):
        # Every walker: concrete parameters are checked at construction (a clear
        # ValueError); traced ones inside programs (`RESULTS.invalid_parameters`).
        check_concrete(self)

    @abc.abstractmethod
    def length(self) -> jax.Array:
        """Hip to the end of the (straight) leg, m."""

    @abc.abstractmethod
    def masses(self) -> tuple[jax.Array, jax.Array]:
        """Body masses (kg) and inertias about each body's CoM (kg m²), `(nb,)` each."""

    @abc.abstractmethod
    def pose(self, phase: int, q: jax.Array) -> tuple[jax.Array, jax.Array]:
        """Body CoM positions `(nb, 2)` (slope frame, m) and body angles `(nb,)` (rad).

        Bodies are listed stance-leg first, then swing leg, in the same order in every
        phase, so an impact can match a body before and after.
        """

    @abc.abstractmethod
    def points(self, phase: int, q: jax.Array) -> dict[str, jax.Array]:
        """Named joint points for drawing, slope frame, each `(2,)`.

        Always contains `hip`, `stance_center`, `swing_center` (foot arc centres) and
        `stance_knee`, `swing_knee` (equal to the midpoint for knee-less legs).
        """

    @abc.abstractmethod
    def guard(self, phase: int, q: jax.Array, qd: jax.Array) -> jax.Array:
        """Real-valued event function ending `phase`; the event is its down-crossing."""

    def guard_direction(self, phase: int):
        """Crossing that ends `phase`: `False` down-crossing, `None` either way."""
        return False

    @abc.abstractmethod
    def impact_plan(self, phase: int):
        """`(post_phase, swap, to_post)` for the impact that ends `phase`, or `None`
        when the phase ends without an impact (the state carries on).

        `post_phase` is the phase whose kinematics describe the post-impact model,
        `swap` whether the legs exchange roles, and `to_post(q)` maps the pre-impact
        coordinates to the post-impact ones at the impact configuration.
        """

    @abc.abstractmethod
    def enter(self, phase: int, q: jax.Array, qd: jax.Array):
        """Embed the post-impact coordinates of the impact model into `phase`."""

    @abc.abstractmethod
    def default_guess(self) -> jax.Array:
        """A section state `(q1, q̇1, q̇2)` from which Newton finds the default gait."""

    @abc.abstractmethod
    def swap_permutation(self) -> tuple[int, ...]:
        """Body order after a leg swap, in terms of the pre-swap order."""

    def state_from_section(self, x: jax.Array):
        """Phase 0's full state `(q, q̇)` at a section state `x = (q1, q̇1, q̇2)`.

        The section is the instant after heel strike, where (for the two-legged
        walkers here) the legs are symmetric about the slope normal, so the swing
        leg's angle is `-q1` and `x` holds the stance angle and both legs' rates.
        A walker with another section overrides this and `section_state`.
        """
        q = jnp.stack([x[0], -x[0]])
        qd = jnp.stack([x[1], x[2]])
        return self.enter(0, q, qd)

    def section_state(self, q: jax.Array, qd: jax.Array) -> jax.Array:
        """The section state `(q1, q̇1, q̇2)` of the post-heel-strike coordinates
        `(q, q̇)` of the impact model (the inverse of `state_from_section`)."""
        return jnp.stack([q[0], qd[0], qd[1]])

    def equations_of_motion(self, phase: int, q: jax.Array, qd: jax.Array):
        """`(M, f)` of `M q̈ = f` in closed form, or `None` to derive them.

        Optional. By default (`None`) `jaxwalk` derives the equations by autodiff
        from `pose` and `masses`. A model may type in a closed form instead, which
        is cheaper to integrate (the kneed walker's is ~100 operations against
        ~900 for the derived route); it must equal the derived equations to
        round-off (`jaxwalk._mechanics.derived_equations`; tested per model).
        Shapes `(n, n)` and `(n,)` with `n = n_dof_per_phase[phase]`.
        """
        return None

    @classmethod
    def anchor(cls):
        """A walker of this class with a known period-1 gait, `(walker, section
        state)`, or `None`: where `find_gait`'s homotopy fallback starts, and the
        walker the CLI's `--model KIND` uses."""
        return None

    def scuffs_at_heel_strike(self, q):
        """Whether a heel strike at configuration `q` is a scuff (the swing foot
        meets the ground before the legs are `ARM_ANGLE` apart: a mid-stance
        crossing, not a step). Default: `q[1] - q[0] < ARM_ANGLE`, swing minus
        stance angle."""
        return q[1] - q[0] < ARM_ANGLE

    def leg_scaling(self, s) -> dict:
        """Field changes that scale the leg length by `s` (segment masses and CoM
        fractions kept, inertias × s²; the foot radius is the caller's choice), for
        the `leg_length` axis. Raises `ValueError` if the walker has no leg length."""
        raise ValueError(
            f"axis 'leg_length' needs a walker with a physical leg length; "
            f"{type(self).__name__} has none."
        )

    def row_weights(self, phase: int):
        """Per-equation body weights `(n_dof, nb)`, or `None` for one Lagrangian.

        Only singular-perturbation limits need this (`SimplestWalker`): row `i` of the
        equations of motion comes from the Lagrangian of the bodies weighted by
        `row_weights[i]`.
        """
        return None

    def time_scale(self) -> jax.Array:
        """`sqrt(length / gravity)`, the natural time unit, s."""
        return jnp.sqrt(self.length() / self.gravity)

    def total_mass(self) -> jax.Array:
        """Mass that descends the slope in the energy balance, kg."""
        m, _ = self.masses()
        w = self.row_weights(0)
        if w is not None:
            m = m * w[0]
        return jnp.sum(m)

    def validation_errors(self) -> list[tuple[str, bool, str]]:
        """`(field, ok, rule)` triples checked at construction and inside jit."""
        return []
