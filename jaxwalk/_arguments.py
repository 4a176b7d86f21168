"""The arguments every gait entry point shares: the walker as float64 arrays, the
guess, the solve options, and how a failed gait is raised."""

import functools

import equinox as eqx
import jax
import jax.numpy as jnp
import jax.tree_util as jtu
import numpy as np
import optimistix as optx

from ._config import callers_error_mode
from ._integrator import Integrator, check_integrator
from ._misc import positive_int
from ._models._abstract import AbstractWalker
from ._results import RESULTS

__all__ = [
    "NO_GUESS",
    "Prepared",
    "SolveOptions",
    "as_guess",
    "canonical_model",
    "prepare",
    "raise_if_failed",
]


def canonical_model(model):
    """Every float leaf as a float64 JAX array, so jit traces (never bakes in) it."""
    if not isinstance(model, AbstractWalker):
        raise TypeError(
            f"expected a walker model (e.g. jaxwalk.KneedWalker()), got {type(model)!r}"
        )

    def conv(x):
        if isinstance(x, jax.core.Tracer):
            return x
        if isinstance(x, float | int | np.ndarray | np.floating | jax.Array):
            return jnp.asarray(x, dtype=jnp.float64)
        return x

    return jtu.tree_map(conv, model)


#: The section state `prepare` passes for "no guess" (see `gait_at`): the largest
#: float64, never a state (a NaN guess must stay a failure, not become the
#: default).
NO_GUESS = np.full(3, np.finfo(np.float64).max)


def as_guess(model, guess):
    """A section-state guess `(3,)` float64 from `None` (the model's default), an
    array, a gait (anything with a `state`, e.g. a `Gait`) or a simulation
    (anything with a `final_state`).

    **Raises:** `ValueError` for an array that is not of shape `(3,)`.
    """
    if guess is None:
        return jnp.asarray(model.default_guess(), dtype=jnp.float64)
    for attribute in ("state", "final_state"):
        state = getattr(guess, attribute, None)
        if state is not None:
            return jnp.asarray(state, dtype=jnp.float64)
    guess = jnp.asarray(guess, dtype=jnp.float64)
    if guess.shape != (3,):
        raise ValueError(
            "guess must be a section state (q1, q1dot, q2dot) of shape (3,), a Gait, "
            f"or a Simulation; got shape {guess.shape}."
        )
    return guess


def _tolerance(t):
    if (
        isinstance(t, bool)
        or not isinstance(t, int | float | np.integer | np.floating)
        or not 0 < t < float("inf")
    ):
        raise ValueError(
            f"tol must be a positive finite number (Newton's tolerance on the section "
            f"state, e.g. 1e-10), got {t!r}"
        )
    return float(t)


class SolveOptions(eqx.Module):
    """How the gait programs solve for a fixed point: the arguments they all share.

    - `period`: `k`, the strides in the map `P^k`.
    - `tol`: Newton's absolute and relative tolerance on the section state, and the
      verification's residual threshold.
    - `max_steps`: Newton iterations.
    - `integrator`: the continuous phases' `Integrator`.
    - `root_finder`: an optimistix root finder; `None` is `DampedNewton(tol, tol)`.

    `integrator`'s tolerances are arguments of the compiled programs; the rest is
    part of the program, as plain Python numbers (`prepare` builds it from an entry
    point's arguments)."""

    period: int = eqx.field(
        static=True, converter=functools.partial(positive_int, "period")
    )
    tol: float = eqx.field(static=True, converter=_tolerance)
    max_steps: int = eqx.field(
        static=True,
        converter=functools.partial(positive_int, "max_steps (Newton iterations)"),
    )
    integrator: Integrator
    root_finder: optx.AbstractRootFinder | None = eqx.field(static=True, default=None)

    def __check_init__(self):
        check_integrator(self.integrator)
        if self.root_finder is not None and not isinstance(
            self.root_finder, optx.AbstractRootFinder
        ):
            raise TypeError(
                "root_finder must be None (jaxwalk.DampedNewton) or an optimistix "
                "root finder, e.g. optimistix.Newton(rtol=1e-10, atol=1e-10); got "
                f"{self.root_finder!r}"
            )


class Prepared(eqx.Module):
    """A gait entry point's checked arguments: the float64 `model`, the guess `x0`
    (`NO_GUESS` for none) and the `SolveOptions` `opts`."""

    model: AbstractWalker
    x0: jax.Array | np.ndarray
    opts: SolveOptions


def prepare(
    model, guess, period, tol, max_steps, integrator, root_finder=None
) -> Prepared:
    """Check and canonicalise the arguments shared by the gait entry points.

    **Raises:** `ValueError` or `TypeError` for bad options, a batched walker or a
    bad guess.
    """
    opts = SolveOptions(period, tol, max_steps, integrator, root_finder)
    model = canonical_model(model)
    batched = [n for n in model.__dataclass_fields__ if np.ndim(getattr(model, n))]
    if batched:
        raise ValueError(
            f"one walker at a time: {type(model).__name__}.{batched[0]} has shape "
            f"{np.shape(getattr(model, batched[0]))}; for many walkers use "
            "jaxwalk.sweep, or jax.vmap over scalar walkers with throw=False"
        )
    # No guess: `NO_GUESS`, which the compiled program replaces by the default
    # (as eager operations it would cost a dozen tiny compilations in a new
    # process; as `None` it would be a second program to compile).
    x0 = NO_GUESS if guess is None else as_guess(model, guess)
    return Prepared(model, x0, opts)


def raise_if_failed(gait):
    """`gait` itself if it is verified; else a `RuntimeError` with its failure's
    message (concrete), or equinox's runtime error in the caller's error mode
    (inside the caller's `jit`/`vmap`, as diffrax's `throw`: if any member failed).
    """
    ok = gait.ok
    if isinstance(ok, jax.core.Tracer):
        # jaxwalk traces its own programs' checks as NaN (`errors_as_nan`), which
        # would turn this one into a NaN speed: the caller's mode instead.
        with callers_error_mode():
            speed = gait.result.error_if(gait.speed, ~ok)
        return eqx.tree_at(lambda g: g.speed, gait, speed)
    if np.ndim(ok) == 0 and not bool(ok):
        # Concrete: a plain exception that also says how close Newton got.
        raise RuntimeError(
            f"find_gait found no verified gait: {RESULTS[gait.result]} "
            f"(residual {float(gait.residual):.2e})."
        )
    return gait
