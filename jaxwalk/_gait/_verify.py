"""Verification: whether a fixed point of the stride map is a gait (converged,
physical, energy-balanced, of the period asked for)."""

import jax.numpy as jnp

from .._hybrid import ground_reaction, section_to_state
from .._models._validate import rules_ok
from .._results import RESULTS, first_failure

__all__ = ["ENERGY_RTOL", "SAME_STATE", "verify_gait"]

#: Relative tolerance of the energy balance "impact losses = potential energy
#: released" over one period. Integration at rtol 1e-11 conserves energy to ~1e-10;
#: 1e-6 leaves room for stiff gaits while catching any modelling error.
ENERGY_RTOL = 1e-6
#: Two section states closer than this many Newton tolerances are the same state
#: (a period-k gait that repeats after d | k strides is a period-d gait): Newton's
#: end point is accurate to ~tol, the states of its strides to ~10-100 tol.
SAME_STATE = 1e3
_TINY = 1e-300


def verify_gait(model, x, records, residual, tol, period):
    """`(result, energy_error)` of the candidate gait `x` with the stride's
    `records` and `residual` `max |P^k(x) - x|`: a `RESULTS` code
    (`successful`, or the first check it breaks) and the period's relative energy
    balance (`Gait.energy_error`)."""
    result = first_failure(records.result)
    result = RESULTS.where(rules_ok(model), result, RESULTS.invalid_parameters)
    converged = residual <= 100 * tol * (1 + jnp.max(jnp.abs(x)))
    result = RESULTS.where(
        (result == RESULTS.successful) & ~converged, RESULTS.not_converged, result
    )
    # Energy balance over the period: impact losses = M g sin(γ) × distance.
    released = (
        model.total_mass()
        * model.gravity
        * jnp.sin(model.slope)
        * jnp.sum(records.step_length)
    )
    lost = -jnp.sum(records.impact_losses)
    # (The floor only keeps a walker on level ground, which releases nothing, from
    # dividing by zero; its error is then the loss itself, a failure.)
    energy_error = (lost - released) / jnp.maximum(jnp.abs(released), _TINY)
    result = RESULTS.where(
        (result == RESULTS.successful) & (jnp.abs(energy_error) > ENERGY_RTOL),
        RESULTS.energy_imbalance,
        result,
    )
    # A valid start of a step: stance leg leans back and rotates forward, the stance
    # foot is loaded.
    q, qd = section_to_state(model, x)
    load = ground_reaction(model, 0, q, qd)[1]
    valid = (x[0] > 0) & (x[1] < 0) & (load > 0)
    result = RESULTS.where(
        (result == RESULTS.successful) & ~valid, RESULTS.nonphysical_state, result
    )
    if period > 1:
        # A shorter period d | k would make x a fixed point of P^d too.
        shorter = jnp.asarray(False)
        for d in range(1, period):
            if period % d == 0:
                xd = records.section[d - 1]
                close = jnp.max(jnp.abs(xd - x)) <= SAME_STATE * tol
                shorter = shorter | close
        result = RESULTS.where(
            (result == RESULTS.successful) & shorter, RESULTS.shorter_period, result
        )
    return result, energy_error
