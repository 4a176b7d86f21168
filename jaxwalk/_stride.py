"""The stride map on the section just after heel strike: its powers, its Jacobian,
and the outputs that are smooth functions of one stride."""

import equinox as eqx
import jax
import jax.flatten_util
import jax.numpy as jnp
import jax.tree_util as jtu

from ._hybrid import step
from ._outputs import FIRST_ORDER
from ._results import RESULTS

__all__ = [
    "finite_residual",
    "flat_tangent",
    "flatten_fields",
    "horizontal_speed",
    "output_values",
    "stride_ended",
    "stride_jacobian",
    "stride_outputs",
    "stride_power",
    "stride_steps",
]


def stride_steps(model, x, period, integrator):
    """`P^k(x)` and the stacked per-step records, shape `(k, ...)` (traceable; what
    the programs call: a `jit` inside them would be traced once as it stands and
    again under each derivative taken of it)."""
    if period == 1:
        record, _ = step(model, x, integrator)
        return record.section, jtu.tree_map(lambda a: a[None], record)

    def body(x_, _):
        record, _ = step(model, x_, integrator)
        return record.section, record

    x_end, records = jax.lax.scan(body, x, None, length=period)
    return x_end, records


#: `stride_steps` compiled, for calls on concrete arguments.
stride_power = eqx.filter_jit(stride_steps)


def stride_jacobian(model, x, period, integrator):
    """`(∂P^k/∂x, (P^k(x), records))` at `x`: one forward pass, 3 tangents."""
    return jax.jacfwd(
        lambda y: _with_aux(stride_steps(model, y, period, integrator)),
        has_aux=True,
    )(x)


def _with_aux(out):
    xk, records = out
    return xk, (xk, records)


#: Stand-in residual where the stride map is not finite (the walker fell, the ODE
#: blew up): large, finite, with zero derivative, so Newton fails with a result code
#: instead of handing NaN to the linear solver (lineax raises on non-finite input,
#: whatever `throw` says).
_FAILED_RESIDUAL = 1e6


@jax.custom_jvp
def finite_residual(r):
    """`r` where finite, else a large finite stand-in with zero derivative.

    Where `r` is finite its tangent passes unchanged, non-finite too: a stride
    whose derivative does not exist (a grazing event) must not look smooth to
    Newton, which rejects such a point, nor give finite multipliers
    (`RESULTS.nonfinite_derivative`)."""
    return jnp.where(jnp.isfinite(r), r, _FAILED_RESIDUAL)


@finite_residual.defjvp
def _finite_jvp(primals, tangents):
    (r,), (t,) = primals, tangents
    return finite_residual(r), jnp.where(jnp.isfinite(r), t, 0.0)


#: Step outcomes after which the step did end in a heel strike (its section is a
#: smooth function of the start), although it may break a physical check.
_ENDED = (
    RESULTS.successful,
    RESULTS.scuffing,
    RESULTS.foot_below_ground_at_knee_lock,
    RESULTS.stance_foot_lifts,
    RESULTS.backward_step,
    RESULTS.lies_down,
)


def stride_ended(result):
    """Boolean array: each step of `result` ended in a heel strike."""
    ended = jnp.zeros(jnp.shape(result == RESULTS.successful), bool)
    for r in _ENDED:
        ended = ended | (result == r)
    return ended


def horizontal_speed(model, length, time):
    """Walking speed (m/s, horizontal) of `length` metres along the slope in `time`
    seconds."""
    return length * jnp.cos(model.slope) / time


def stride_outputs(model, records):
    """Mean outputs of the steps in `records` (stacked `StepRecord`s): a dict of
    `speed` (horizontal, m/s), `slope_speed` (m/s), `step_time` (s), `step_length`
    (m, along the slope) and `froude` (`speed² / (g L)`)."""
    time = jnp.sum(records.step_time, axis=-1)
    length = jnp.sum(records.step_length, axis=-1)
    k = records.step_time.shape[-1]
    slope_speed = length / time
    speed = horizontal_speed(model, length, time)
    return dict(
        speed=speed,
        slope_speed=slope_speed,
        step_time=time / k,
        step_length=length / k,
        froude=speed**2 / (model.gravity * model.length()),
    )


def output_values(model, records):
    """The `FIRST_ORDER` outputs of `records` stacked, `(5,)`."""
    out = stride_outputs(model, records)
    return jnp.stack([out[name] for name in FIRST_ORDER])


def flatten_fields(model):
    """`(flat, rebuild)`: the model's float fields as one vector (the order every
    `(..., n_fields)` derivative here uses) and its inverse."""
    params, static = eqx.partition(model, eqx.is_inexact_array)
    flat, unravel = jax.flatten_util.ravel_pytree(params)
    return flat, lambda p: eqx.combine(unravel(p), static)


def flat_tangent(model, t_model):
    """A model tangent (`None` for zero fields) as a `flatten_fields` vector."""
    params = eqx.filter(model, eqx.is_inexact_array)
    filled = jtu.tree_map(
        lambda p, t: jnp.zeros_like(p) if t is None else t,
        params,
        t_model,
        is_leaf=lambda a: a is None,
    )
    return jax.flatten_util.ravel_pytree(filled)[0]
