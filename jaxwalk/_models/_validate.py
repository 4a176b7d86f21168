"""Parameter rules: ValueError for concrete values, a boolean for traced ones."""

import jax
import jax.numpy as jnp
import numpy as np

__all__ = ["check_concrete", "rules_ok"]


def _is_concrete(x):
    return not isinstance(x, jax.core.Tracer)


def check_concrete(model):
    """Raise `ValueError` naming the field, value and rule of the first broken rule.

    Only rules whose values are all concrete are checked; traced values are checked
    inside `jit`/`vmap` by `rules_ok` and reported as `RESULTS.invalid_parameters`.
    """
    for name in model.__dataclass_fields__:
        value = getattr(model, name)
        if _is_concrete(value) and np.ndim(value) == 0:
            if not np.isfinite(np.asarray(value)):
                raise ValueError(
                    f"{type(model).__name__}.{name} = {value!r} is not finite; every "
                    "parameter must be a finite number."
                )
    for field, ok, rule in model.validation_errors():
        if _is_concrete(ok) and np.ndim(ok) == 0 and not bool(ok):
            value = getattr(model, field)
            raise ValueError(
                f"{type(model).__name__}.{field} = {float(value)!r} breaks the rule: "
                f"{rule}."
            )


def rules_ok(model):
    """Scalar boolean array: all parameter rules hold (usable under `jit`/`vmap`)."""
    oks = [jnp.asarray(ok) for _, ok, _ in model.validation_errors()]
    finite = [
        jnp.all(jnp.isfinite(jnp.asarray(getattr(model, n))))
        for n in model.__dataclass_fields__
    ]
    return jnp.all(jnp.stack(oks + finite)) if oks or finite else jnp.asarray(True)
