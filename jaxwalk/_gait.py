"""Periodic gaits: Newton on the stride map, Floquet multipliers, physical checks."""

import equinox as eqx
import jax
import jax.numpy as jnp
import jax.tree_util as jtu
import numpy as np
import optimistix as optx

from ._config import float64
from ._hybrid import Integrator, StepRecord, ground_reaction, section_to_state
from ._models._abstract import AbstractWalker
from ._models._validate import rules_ok
from ._results import RESULTS
from ._stride import stride_power

__all__ = ["Gait", "find_gait", "fixed_point", "canonical_model", "as_guess", "prepare"]

#: Relative tolerance of the energy balance "impact losses = potential energy
#: released" over one period. Integration at rtol 1e-11 conserves energy to ~1e-10;
#: 1e-6 leaves room for stiff gaits while catching any modelling error.
ENERGY_RTOL = 1e-6


class Gait(eqx.Module):
    """A periodic gait (a fixed point of `P^k`) and its stability.

    Fields (times in s, lengths in m, speeds in m/s; model units for
    `SimplestWalker`):

    - `state`: section state `(q1, q̇1, q̇2)` just after heel strike, rad and rad/s.
    - `period`: `k`, number of steps before the state repeats.
    - `step_time`, `step_length`: means over the `k` steps; the length is measured
      along the slope between successive foot contacts.
    - `speed`: mean *horizontal* speed (the paper's measure).
    - `slope_speed`: mean speed along the slope. `froude`: `speed² / (g L)`.
    - `multipliers`: eigenvalues of the Jacobian of `P^k` (autodiff), complex `(3,)`.
    - `spectral_radius`, `stable` (all |λ| < 1).
    - `residual`: `max |P^k(x) - x|`. `steps`: the per-step `StepRecord`s, `(k, ...)`.
    - `result`: `RESULTS.successful` for a verified gait; otherwise why not. Float
      fields of a failed gait are NaN.
    """

    state: jax.Array
    period: int = eqx.field(static=True)
    step_time: jax.Array
    step_length: jax.Array
    speed: jax.Array
    slope_speed: jax.Array
    froude: jax.Array
    multipliers: jax.Array
    spectral_radius: jax.Array
    stable: jax.Array
    residual: jax.Array
    energy_error: jax.Array
    steps: StepRecord
    result: RESULTS

    def __str__(self):
        try:
            return _summary(self)
        except Exception:  # traced or batched: fall back to the dataclass repr
            return eqx.Module.__repr__(self)


def _summary(g):
    res = g.result
    msg = RESULTS[res] if np.ndim(res._value) == 0 else "batched"
    ok = "verified" if msg == "" else f"FAILED: {msg}"
    mult = ", ".join(
        f"{complex(m).real:+.4f}{complex(m).imag:+.4f}j"
        for m in np.asarray(g.multipliers)
    )
    lines = [
        f"Gait (period {g.period}, {ok})",
        f"  speed (horizontal)  {float(g.speed):.6f} m/s",
        f"  speed (along slope) {float(g.slope_speed):.6f} m/s",
        f"  step time           {float(g.step_time):.6f} s",
        f"  step length         {float(g.step_length):.6f} m",
        f"  Froude number       {float(g.froude):.6f}",
        f"  state (q1, q1', q2') {np.array2string(np.asarray(g.state), precision=8)}",
        f"  Floquet multipliers {mult}",
        f"  spectral radius     {float(g.spectral_radius):.6f} "
        f"({'stable' if bool(g.stable) else 'UNSTABLE'})",
        f"  residual            {float(g.residual):.2e}",
    ]
    return "\n".join(lines)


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


def as_guess(model, guess):
    """A section-state guess `(3,)` from `None`, an array, a `Gait` or a simulation."""
    if guess is None:
        return jnp.asarray(model.default_guess(), dtype=jnp.float64)
    if isinstance(guess, Gait):
        return guess.state
    state = getattr(guess, "final_state", None)
    if state is not None:
        return jnp.asarray(state, dtype=jnp.float64)
    guess = jnp.asarray(guess, dtype=jnp.float64)
    if guess.shape != (3,):
        raise ValueError(
            "guess must be a section state (q1, q1dot, q2dot) of shape (3,), a Gait, "
            f"or a Simulation; got shape {guess.shape}."
        )
    return guess


def _verify(model, x, records, residual, tol, period):
    ok = records.result == RESULTS.successful
    first_bad = jnp.argmin(ok)
    result = RESULTS.where(
        jnp.all(ok),
        RESULTS.successful,
        jtu.tree_map(lambda a: a[first_bad], records.result),
    )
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
    energy_error = (lost - released) / jnp.maximum(jnp.abs(released), 1e-300)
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
                shorter = shorter | (jnp.max(jnp.abs(xd - x)) <= 1e3 * tol)
        result = RESULTS.where(
            (result == RESULTS.successful) & shorter, RESULTS.shorter_period, result
        )
    return result, energy_error


def _with_aux(out):
    xk, records = out
    return xk, (xk, records)


#: Stand-in residual where the stride map is not finite (the walker fell, the ODE
#: blew up): large, finite, with zero derivative, so Newton fails with a result code
#: instead of handing NaN to the linear solver (lineax raises on non-finite input,
#: whatever `throw` says).
_FAILED_RESIDUAL = 1e6


@jax.custom_jvp
def _finite(r):
    return jnp.where(jnp.isfinite(r), r, _FAILED_RESIDUAL)


@_finite.defjvp
def _finite_jvp(primals, tangents):
    (r,), (t,) = primals, tangents
    ok = jnp.isfinite(r) & jnp.isfinite(t)
    return _finite(r), jnp.where(ok, t, 0.0)


def fixed_point(model, x0, period, tol, max_steps, integrator):
    """Newton (optimistix) on `P^k(x) - x`; differentiable by the implicit function
    theorem (`optimistix.ImplicitAdjoint`): returns `(x*, optimistix result)`."""

    def residual_fn(x, model_):
        xk, records = stride_power(model_, x, period, integrator)
        return _finite(xk - x), records

    sol = optx.root_find(
        residual_fn,
        optx.Newton(rtol=tol, atol=tol),
        jax.lax.stop_gradient(x0),
        args=model,
        has_aux=True,
        max_steps=max_steps,
        throw=False,
    )
    return sol.value, sol.result


@eqx.filter_jit
def _solve(model, x0, period, tol, max_steps, integrator):
    x, newton_result = fixed_point(model, x0, period, tol, max_steps, integrator)
    # One forward-mode pass gives P^k(x), the per-step records and the Jacobian.
    jac, (xk, records) = jax.jacfwd(
        lambda y: _with_aux(stride_power(model, y, period, integrator)), has_aux=True
    )(x)
    residual = jnp.max(jnp.abs(xk - x))
    multipliers = jnp.linalg.eigvals(jac)
    radius = jnp.max(jnp.abs(multipliers))
    result, energy_error = _verify(model, x, records, residual, tol, period)
    # Newton's failure comes first: the physical checks of a point that is not a
    # fixed point say nothing about a gait.
    result = RESULTS.where(
        RESULTS.promote(newton_result) != RESULTS.successful,
        RESULTS.not_converged,
        result,
    )
    step_time = jnp.mean(records.step_time)
    step_length = jnp.mean(records.step_length)
    slope_speed = jnp.sum(records.step_length) / jnp.sum(records.step_time)
    speed = slope_speed * jnp.cos(model.slope)
    froude = speed**2 / (model.gravity * model.length())
    good = result == RESULTS.successful
    nan = lambda a: jnp.where(good, a, jnp.nan)  # noqa: E731
    return Gait(
        state=nan(x),
        period=period,
        step_time=nan(step_time),
        step_length=nan(step_length),
        speed=nan(speed),
        slope_speed=nan(slope_speed),
        froude=nan(froude),
        multipliers=jnp.where(good, multipliers, jnp.nan + 0j),
        spectral_radius=nan(radius),
        stable=good & (radius < 1),
        residual=residual,
        energy_error=energy_error,
        steps=records,
        result=result,
    )


@float64
def find_gait(
    model,
    guess=None,
    *,
    period: int = 1,
    tol: float = 1e-10,
    max_steps: int = 40,
    integrator: Integrator = Integrator(),
    throw: bool = True,
) -> Gait:
    """Solve `x = P^k(x)` for a periodic gait with optimistix Newton.

    **Arguments:**

    - `model`: a walker (`SimplestWalker`, `CompassWalker`, `KneedWalker`).
    - `guess`: section state `(q1, q̇1, q̇2)`, a `Gait`, or a `Simulation` (its final
      state); `None` uses `model.default_guess()`.
    - `period`: `k`; period-2, 4, ... gaits are found as fixed points of `P^k`.
    - `tol`: Newton's absolute and relative tolerance on the section state.
    - `max_steps`: Newton iterations.
    - `integrator`: `jaxwalk.Integrator` options of the continuous phases.
    - `throw`: raise if no verified gait is found; with `throw=False` (for `vmap`) the
      failure is in `Gait.result` and the gait's float fields are NaN.

    **Returns:** a `Gait`. Float64 is used inside whatever the global JAX setting.

    **Raises:** `ValueError` for a bad `period` or `guess`; `RuntimeError` with the
    failure's message if `throw=True` and no verified gait was found.
    """
    model, x0, args = prepare(model, guess, period, tol, max_steps, integrator)
    gait = _solve(model, x0, *args)
    if throw:
        gait = _raise_if_failed(gait)
    return gait


def prepare(model, guess, period, tol, max_steps, integrator):
    """Check and canonicalise the arguments shared by the gait entry points:
    returns `(model, x0, (period, tol, max_steps, integrator))`."""
    if not isinstance(period, int | np.integer) or period < 1:
        raise ValueError(f"period must be a positive integer, got {period!r}")
    model = canonical_model(model)
    x0 = as_guess(model, guess)
    return model, x0, (int(period), float(tol), int(max_steps), integrator)


def _raise_if_failed(gait):
    res = gait.result
    if isinstance(res._value, jax.core.Tracer):
        return _traced_throw(gait)
    if np.ndim(res._value) == 0 and int(res._value) != int(RESULTS.successful._value):
        raise RuntimeError(
            f"find_gait found no verified gait: {RESULTS[res]} "
            f"(residual {float(gait.residual):.2e})."
        )
    return gait


def _traced_throw(gait):
    speed = gait.result.error_if(gait.speed, gait.result != RESULTS.successful)
    return eqx.tree_at(lambda g: g.speed, gait, speed)
