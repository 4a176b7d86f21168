"""Result codes: the upstream diffrax/optimistix enumeration extended with walker outcomes."""

import diffrax
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Bool

__all__ = ["RESULTS", "code", "first_failure", "from_code", "is_successful"]


class RESULTS(diffrax.RESULTS):  # pyright: ignore[reportGeneralTypeIssues]
    """Outcome of a step, a stride or a gait solve.

    `RESULTS.successful` means a verified gait (or a completed step). Every other
    member says, in words a person understands, what went wrong. Extends
    `diffrax.RESULTS` (and so `optimistix.RESULTS`), so solver failures such as
    `nonlinear_max_steps_reached` (Newton did not converge) keep their upstream codes.
    """

    no_knee_strike = (
        "No step: the knee never locked (no knee strike within the time bound; the "
        "walker fell or stood still). Try a steeper slope, a different guess, or "
        "`jaxwalk.walk` first."
    )
    no_heel_strike = (
        "The walker fell: no heel strike within the time bound. "
        "Try another guess or a nearby slope."
    )
    fell_stance_leg_down = (
        "The walker fell: the stance leg reached the ground (parallel to the slope)."
    )
    scuffing = (
        "The swing foot met the ground near mid-stance (scuffing), not at a heel "
        "strike ahead of the stance foot."
    )
    foot_below_ground_at_knee_lock = (
        "Non-physical: the swing foot was below the ground when the knee locked."
    )
    stance_foot_lifts = (
        "Non-physical: the stance foot is not loaded after heel strike (the ground "
        "would have to pull it down), or the trailing foot does not leave the ground."
    )
    lies_down = (
        "Implausible gait: the stance leg tilts further from the slope normal than "
        "Integrator.max_contact_angle over the step (the walker rolls far along its "
        "round foot and lies down instead of walking). Raise the limit to accept it."
    )
    backward_step = (
        "Non-physical: the step goes backwards (step length or forward speed <= 0)."
    )
    energy_imbalance = (
        "Non-physical: the energy lost in impacts does not equal the potential energy "
        "released over the step."
    )
    not_converged = (
        "Newton's method did not converge to a fixed point of the stride map. Try "
        "another guess (e.g. from `jaxwalk.simulate`), a nearby parameter value, or "
        "continuation."
    )
    nonfinite_derivative = (
        "The stride map's derivative is not finite at this point: an event met "
        "tangentially (a grazing knee or heel strike) or a model expression with no "
        "derivative there (e.g. sqrt or a norm at exactly 0). The multipliers and "
        "gradients do not exist, and Newton cannot step from it. Move a parameter "
        "or the guess slightly, or rewrite the model's expression smoothly."
    )
    shorter_period = (
        "A period-k gait was requested but the solution repeats with a shorter period."
    )
    invalid_parameters = "The model parameters are not physical (a mass, length or inertia out of range)."
    nonphysical_state = (
        "Non-physical gait: the post-impact state is not a valid start of a step "
        "(stance leg must lean back, move forward, and the swing leg be behind)."
    )
    swing_foot_scuffs = (
        "The swing foot dips below Integrator.min_swing_clearance (below the slope "
        "for 0) in mid-swing: the foot would scuff the ground. The paper's rule, "
        "which checks the foot only at knee lock and heel strike, lets this pass; "
        "`min_swing_clearance=None` (the default) reports the clearance only."
    )


def is_successful(result: RESULTS) -> Bool[Array, "*batch"]:
    """Boolean array: `result` is `RESULTS.successful` (elementwise when batched).

    The public test for a result code, like `diffrax.is_successful`; works on
    concrete, traced and batched results."""
    return jnp.asarray(result == RESULTS.successful)


def first_failure(results, ok=None):
    """The result of a sequence of steps: `RESULTS.successful` if every step in
    `results` (stacked, `(n,)`) is `ok` (default: successful), else the code of
    the first step that is not. Traceable."""
    if ok is None:
        ok = is_successful(results)
    first_bad = jnp.argmin(ok)
    return RESULTS.where(
        jnp.all(ok),
        RESULTS.successful,
        jax.tree_util.tree_map(lambda a: a[first_bad], results),
    )


def code(result) -> np.ndarray:
    """The integer code(s) of a concrete `result`, as a NumPy array (its one pytree
    leaf; `RESULTS.successful` is 0)."""
    (value,) = jax.tree_util.tree_leaves(result)
    return np.asarray(value)


def from_code(codes) -> RESULTS:
    """The (batched) `RESULTS` item with integer `codes`, the inverse of `code`."""
    treedef = jax.tree_util.tree_structure(RESULTS.successful)
    return jax.tree_util.tree_unflatten(treedef, [np.asarray(codes, dtype=np.int32)])
