"""Guards shared by the models."""

import jax.numpy as jnp

__all__ = ["ARM_ANGLE", "arming_guard", "heel_strike_guard", "leg_sum"]

#: The heel-strike guard is armed once the swing leg is this far (rad) ahead of the
#: stance leg. Rigid legs pass through the ground near mid-stance (the "scuff" that
#: Garcia et al. 1998 ignore); arming on leg separation rejects that crossing, as
#: Bhounsule's `passivewalker.m` does with the same 0.05 rad.
ARM_ANGLE = 0.05


def arming_guard(q1, q2):
    """Ends the early swing of a knee-less walker: down-crosses zero when the swing
    leg gets `ARM_ANGLE` ahead of the stance leg (strictly positive at the start)."""
    return ARM_ANGLE - (q2 - q1)


def leg_sum(q1, q2):
    """`q1 + q2`: zero exactly when equal straight legs both touch the slope.

    The swing foot's arc centre is at height `r + (L - r)(cos q1 - cos q2)`, so with
    the swing leg ahead (`q2 > q1`) the foot is on the ground iff `q1 + q2 = 0`,
    above it iff `q1 + q2 > 0`. After arming, its first *down*-crossing is Garcia's
    heel strike `φ = 2θ`. A swing foot that passes under the ground after mid-stance
    (Garcia's short-period gait: the scuffing these models ignore) comes back up
    through zero first; that up-crossing is not a heel strike.
    """
    return q1 + q2


def heel_strike_guard(q1, q2):
    """Heel-strike event function for equal straight legs; zero at `q2 = -q1`.

    With both legs straight and of equal length, the swing foot's arc centre is at
    height `r + (L - r)(cos q1 - cos q2)`, so it touches the slope when `q2 = ±q1`;
    `q2 = q1` is the mid-stance pass, `q2 = -q1` the heel strike. `q1 + q2` is the
    heel-strike branch: positive while the swing foot is ahead and above the ground,
    and it decreases through zero at the strike. Until the legs are `ARM_ANGLE` apart
    the guard is lifted by a continuous ramp, so it is strictly positive at the start
    of a step (where `q1 + q2 = 0`) and through the mid-stance pass.
    """
    separation = q2 - q1
    return q1 + q2 + jnp.maximum(ARM_ANGLE - separation, 0.0)
