"""Parameter rules: ValueError for concrete values, a boolean for traced ones."""

import jax
import jax.numpy as jnp
import jax.tree_util as jtu
import numpy as np

__all__ = ["check_concrete", "rule_errors", "rules_ok"]


def _is_concrete(x):
    return not isinstance(x, jax.core.Tracer)


def check_concrete(model):
    """Raise `ValueError` naming the field, value and rule of the first broken rule.

    Only rules whose values are all concrete are checked; traced values are checked
    inside `jit`/`vmap` by `rules_ok` and reported as `RESULTS.invalid_parameters`.
    """
    if all(_is_concrete(x) for x in jtu.tree_leaves(model)):
        # On NumPy scalars (a sweep builds hundreds of walkers; JAX dispatch per
        # comparison cost a millisecond a walker). Unflattening bypasses
        # `__check_init__`.
        model = jtu.tree_map(_as_numpy, model)
    for name in model.__dataclass_fields__:
        value = getattr(model, name)
        if _is_concrete(value) and np.ndim(value) == 0:
            if not np.isfinite(np.asarray(value)):
                raise ValueError(_not_finite(model, name, value))
    for field, ok, rule in model.validation_errors():
        if _is_concrete(ok) and np.ndim(ok) == 0 and not bool(ok):
            raise ValueError(_broken(model, field, getattr(model, field), rule))


def rule_errors(model):
    """The message of the first broken rule of each walker in `model`, whose leaves
    are NumPy arrays of one shape (a batch of walkers; unflattened, never
    constructed, so no `__check_init__`): an array of that shape, `""` where every
    rule holds."""
    fields = list(model.__dataclass_fields__)
    shape = np.shape(getattr(model, fields[0]))
    out = np.full(shape, "", dtype=object)

    checks = [(name, ~np.isfinite(getattr(model, name)), None) for name in fields] + [
        (field, ~np.asarray(ok), rule) for field, ok, rule in model.validation_errors()
    ]
    for name, bad, rule in checks:
        value = np.broadcast_to(getattr(model, name), shape)
        mask = np.broadcast_to(bad & (out == ""), shape).ravel()
        for flat in np.flatnonzero(mask):
            i = np.unravel_index(flat, shape)
            if rule is None:
                out[i] = _not_finite(model, name, value[i])
            else:
                out[i] = _broken(model, name, value[i], rule)
    return out


def _as_numpy(x):
    if isinstance(x, bool | np.bool_):
        return x
    if isinstance(x, int | float | np.number | np.ndarray | jax.Array):
        a = np.asarray(x)
        return a[()] if a.ndim == 0 else a
    return x


def _not_finite(model, name, value):
    return (
        f"{type(model).__name__}.{name} = {float(value)!r} is not finite; every "
        "parameter must be a finite number."
    )


def _broken(model, field, value, rule):
    return f"{type(model).__name__}.{field} = {float(value)!r} breaks the rule: {rule}."


def rules_ok(model):
    """Scalar boolean array: all parameter rules hold (usable under `jit`/`vmap`)."""
    oks = [jnp.asarray(ok) for _, ok, _ in model.validation_errors()]
    finite = [
        jnp.all(jnp.isfinite(jnp.asarray(getattr(model, n))))
        for n in model.__dataclass_fields__
    ]
    return jnp.all(jnp.stack(oks + finite)) if oks or finite else jnp.asarray(True)
