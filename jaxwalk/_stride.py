"""The stride map on the section just after heel strike, and its powers."""

import equinox as eqx
import jax

from ._hybrid import step

__all__ = ["stride_power"]


@eqx.filter_jit
def stride_power(model, x, period, integrator):
    """`P^k(x)` and the stacked per-step records, shape `(k, ...)`."""

    def body(x_, _):
        record, _ = step(model, x_, integrator)
        return record.section, record

    x_end, records = jax.lax.scan(body, x, None, length=period)
    return x_end, records
