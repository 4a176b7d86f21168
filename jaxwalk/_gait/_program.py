"""Program entry: the verified `Gait` from a guess (`gait_at`, traceable) and the
compiled, stored gait program every caller shares (`solve_gait`)."""

import equinox as eqx
import jax
import jax.numpy as jnp

from .._arguments import NO_GUESS
from .._cache import LOOP_OPTIONS, cached
from .._misc import nan_where
from .._models._validate import rules_ok
from .._outputs import FIRST_ORDER
from .._results import RESULTS
from .._strategies import as_plan
from ._implicit import gait_point, radius_of, spectral_radius
from ._record import Gait
from ._verify import verify_gait

__all__ = ["fail_where", "gait_at", "gait_from_point", "solve_gait"]


def gait_at(
    model, x0, opts, strategy="auto", *, radius_tangent=True, at_guess=False
) -> Gait:
    """The verified `Gait` from guess `x0`, solved with the `SolveOptions` `opts`
    (traceable; see `find_gait`).

    Its `state` and outputs are differentiable in `model` (`gait_point`); its
    `spectral_radius` too when `radius_tangent` (the rule costs a second-order pass
    to compile, so callers that never differentiate it turn it off). `multipliers`
    carry no derivative (differentiate `spectral_radius`). `at_guess`: `x0` is a
    gait already found (a sweep's): no Newton, the stride at `x0` is verified and
    differentiated as it stands (what Newton from that state returns anyway: its
    first step is below `tol`)."""
    default = jnp.asarray(model.default_guess(), dtype=jnp.float64)
    # `NO_GUESS` (what `prepare` passes for "no guess") is the model's default:
    # the same compiled program serves calls with and without a guess.
    if x0 is None:
        x0 = default
    else:
        x0 = jnp.where(jnp.all(x0 == NO_GUESS), default, x0)
    point = gait_point(
        model, x0, jnp.asarray(as_plan(strategy)), opts=opts, at_guess=at_guess
    )
    return gait_from_point(model, point, opts, radius_tangent=radius_tangent)


def gait_from_point(model, point, opts, *, radius_tangent=True) -> Gait:
    """The verified `Gait` of a `GaitPoint` (`gait_at`; traceable)."""
    x, solve = point.x, point.solve
    jac, records = solve.attempt.jacobian, solve.attempt.records
    period, tol, integrator = opts.period, opts.tol, opts.integrator
    residual = jnp.max(jnp.abs(solve.attempt.image - x))
    multipliers = jnp.linalg.eigvals(jax.lax.stop_gradient(jac))
    if radius_tangent:
        radius = spectral_radius(model, x, jac, period=period, integrator=integrator)
    else:
        radius = radius_of(jax.lax.stop_gradient(jac))
    result, energy_error = verify_gait(model, x, records, residual, tol, period)
    # Newton's failure comes first: the physical checks of a point that is not a
    # fixed point say nothing about a gait.
    result = RESULTS.where(
        RESULTS.promote(solve.attempt.result) != RESULTS.successful,
        RESULTS.not_converged,
        result,
    )
    # A stride that ends (a finite residual) with a derivative that is not finite
    # has no multipliers: say so before Newton's failure (Newton stops at such a
    # start) ...
    no_derivative = jnp.isfinite(residual) & ~jnp.all(jnp.isfinite(jac))
    result = RESULTS.where(no_derivative, RESULTS.nonfinite_derivative, result)
    # ... and a broken parameter rule before anything else.
    result = RESULTS.where(rules_ok(model), result, RESULTS.invalid_parameters)
    good = result == RESULTS.successful
    out = nan_where(good, dict(zip(FIRST_ORDER, point.values, strict=True)))
    lowest = jnp.argmin(records.swing_clearance)
    masked = nan_where(
        good,
        dict(
            state=x,
            multipliers=multipliers,
            spectral_radius=radius,
            foot_arc=jnp.max(records.contact_angle),
            min_hip_height=jnp.min(records.min_hip_height),
            swing_clearance=records.swing_clearance[lowest],
            swing_clearance_time=records.swing_clearance_time[lowest],
        ),
    )
    return Gait(
        period=period,
        **out,
        **masked,
        stable=good & (masked["spectral_radius"] < 1),
        strategy=solve.found,
        strides=solve.strides,
        residual=residual,
        energy_error=energy_error,
        steps=records,
        result=result,
    )


def fail_where(gait, bad, code) -> Gait:
    """`gait` with `result` `code` and its numbers NaN where `bad` (a verified
    gait whose derivatives turned out not to exist, say), as `gait_from_point`
    masks a failure: all but the residual, the energy error and the steps."""
    bad = jnp.asarray(bad) & gait.ok
    kept = (gait.residual, gait.energy_error, gait.steps)
    masked = nan_where(~bad, gait)

    def fields(g):
        return (g.residual, g.energy_error, g.steps, g.stable, g.result)

    return eqx.tree_at(
        fields,
        masked,
        (*kept, gait.stable & ~bad, RESULTS.where(bad, code, gait.result)),
    )


@cached("gait", compiler_options=LOOP_OPTIONS)
@eqx.filter_jit
def _gait_program(model, x0, opts, strategy="auto"):
    return gait_at(model, x0, opts, strategy)


def solve_gait(model, x0, opts, strategy="auto") -> Gait:
    """The verified `Gait` from `x0` with the `SolveOptions` `opts`, by the compiled
    (stored) gait program.

    Every caller reaches the program through here with the same four arguments:
    a call that left `strategy` to its default would otherwise bind a different
    signature, and `jit` (and the store) would trace and compile the same program
    a second time. The strategy enters as its attempts array (`as_plan`): every
    strategy runs the same program."""
    return _gait_program(model, x0, opts, as_plan(strategy))


def _solve_gait_ahead(model, x0, opts, strategy="auto") -> bool:
    """Start compiling the program `solve_gait` runs for these arguments'
    structure in the background (`ProgramStore.ahead`); whether it started."""
    return _gait_program.ahead(model, x0, opts, as_plan(strategy))


solve_gait.uncached = _gait_program.uncached
solve_gait.ahead = _solve_gait_ahead
