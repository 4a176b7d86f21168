"""The stride map on the section just after heel strike, and its powers."""

import equinox as eqx
import jax
import jax.numpy as jnp

from ._hybrid import step
from ._results import RESULTS

__all__ = ["stride_power"]


@eqx.filter_jit
def stride_power(model, x, period, integrator):
    """`P^k(x)` and the stacked per-step records, shape `(k, ...)`."""

    def body(carry, _):
        x_, ok = carry
        record, _ = step(model, x_, integrator)
        ok = ok & (record.result == RESULTS.successful)
        return (record.section, ok), record

    (x_end, _), records = jax.lax.scan(
        body, (x, jnp.asarray(True)), None, length=period
    )
    return x_end, records
