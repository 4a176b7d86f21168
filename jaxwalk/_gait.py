"""Periodic gaits: Newton on the stride map, Floquet multipliers, physical checks."""

import functools
from typing import NamedTuple

import equinox as eqx
import jax
import jax.flatten_util
import jax.numpy as jnp
import jax.tree_util as jtu
import numpy as np
import optimistix as optx
from jaxtyping import Array, Bool, Complex, Float, Int

from ._cache import cached
from ._config import callers_error_mode
from ._hybrid import (
    Integrator,
    StepRecord,
    check_integrator,
    ground_reaction,
    section_to_state,
)
from ._misc import nan_where, positive_int
from ._models._abstract import AbstractWalker
from ._models._validate import rules_ok
from ._newton import DampedNewton
from ._results import RESULTS, code, first_failure, is_successful
from ._stride import stride_power

__all__ = [
    "FIRST_ORDER",
    "PROGRAMS",
    "STRATEGY_NAMES",
    "SolveOptions",
    "as_plan",
    "Gait",
    "as_guess",
    "canonical_model",
    "finite_residual",
    "flatten_fields",
    "gait_at",
    "gait_point",
    "multiplier_derivatives",
    "newton",
    "prepare",
    "raise_if_failed",
    "solve_gait",
    "spectral_radius",
    "stride_outputs",
    "verify_gait",
]

#: Relative tolerance of the energy balance "impact losses = potential energy
#: released" over one period. Integration at rtol 1e-11 conserves energy to ~1e-10;
#: 1e-6 leaves room for stiff gaits while catching any modelling error.
ENERGY_RTOL = 1e-6
#: Two section states closer than this many Newton tolerances are the same state
#: (a period-k gait that repeats after d | k strides is a period-d gait): Newton's
#: end point is accurate to ~tol, the states of its strides to ~10-100 tol.
_SAME_STATE = 1e3
_TINY = 1e-300


#: `Gait.strategy`: which attempt found the gait (see `find_gait`).
STRATEGY_NAMES = (
    "Newton from the guess",
    "deflated Newton from the guess",
    "deflated Newton from the guess in a small trust region",
    "homotopy from the anchor walker",
    "Newton from a walk of the released walker",
    "the period-k attractor of a walk",
    "deflated Newton from beside the root Newton converged to",
)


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
    - `foot_arc`: the largest angle between the stance leg and the slope normal
      over the period, rad: the walker rolls on `± foot_arc` of its foot circle.
      `min_hip_height`: the lowest hip height above the slope, m.
    - `swing_clearance`: the swing foot's lowest mid-swing height above the slope
      over the period, m (negative: it passes through the ground, which the paper's
      rule, checking knee lock and heel strike only, allows; +inf if the foot has no
      mid-swing minimum), and `swing_clearance_time`, when, s from that step's
      heel strike. `Integrator(min_swing_clearance=...)` makes a dip a failure.
    - `strategy`: which attempt found it, an index into `STRATEGY_NAMES` (0:
      Newton from the guess, 1: Newton from the guess deflated away from a root
      that is not a gait, 2: the same in a small trust region, 3:
      homotopy from the anchor walker, 4: Newton from a walk of the released
      walker (its attractor or closest return), 5: that walk's period-k
      attractor, 6: deflated Newton from just beside that root; see
      `find_gait`); `strides`: stride maps evaluated by the solve
      (each `P^k` with its Jacobian, and each step walked).
    - `residual`: `max |P^k(x) - x|`. `energy_error`: the period's energy balance,
      `(impact losses - M g sin γ × distance) / (M g sin γ × distance)`, relative
      (a verified gait is below `ENERGY_RTOL`). `steps`: the per-step
      `StepRecord`s, `(k, ...)`.
    - `result`: `RESULTS.successful` for a verified gait; otherwise why not. Float
      fields of a failed gait are NaN.
    """

    state: Float[Array, "*batch 3"]
    period: int = eqx.field(static=True)
    step_time: Float[Array, "*batch"]
    step_length: Float[Array, "*batch"]
    speed: Float[Array, "*batch"]
    slope_speed: Float[Array, "*batch"]
    froude: Float[Array, "*batch"]
    multipliers: Complex[Array, "*batch 3"]
    spectral_radius: Float[Array, "*batch"]
    stable: Bool[Array, "*batch"]
    foot_arc: Float[Array, "*batch"]
    min_hip_height: Float[Array, "*batch"]
    swing_clearance: Float[Array, "*batch"]
    swing_clearance_time: Float[Array, "*batch"]
    strategy: Int[Array, "*batch"]
    strides: Int[Array, "*batch"]
    residual: Float[Array, "*batch"]
    energy_error: Float[Array, "*batch"]
    steps: StepRecord
    result: RESULTS

    @property
    def ok(self) -> jax.Array:
        """Boolean array: a verified gait (elementwise for a batch of gaits)."""
        return is_successful(self.result)

    def __str__(self):
        try:
            return _summary(self)
        except Exception:  # traced or batched: fall back to the dataclass repr
            return eqx.Module.__repr__(self)


def _summary(g):
    res = g.result
    msg = RESULTS[res] if np.ndim(code(res)) == 0 else "batched"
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
        f"  foot arc used       ±{float(g.foot_arc):.4f} rad, lowest hip "
        f"{float(g.min_hip_height):.4f} m",
        f"  swing clearance     {_clearance(g)}",
        f"  found by            {STRATEGY_NAMES[int(g.strategy)]} "
        f"({int(g.strides)} strides)",
        f"  residual            {float(g.residual):.2e}",
    ]
    return "\n".join(lines)


def _clearance(g):
    c = float(g.swing_clearance)
    if not np.isfinite(c):
        return "no mid-swing dip" if c > 0 else "n/a"
    where = "below" if c < 0 else "above"
    return (
        f"{c * 1e3:+.3f} mm ({where} the slope) at "
        f"{float(g.swing_clearance_time):.4f} s"
    )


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


def verify_gait(model, x, records, residual, tol, period):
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
                close = jnp.max(jnp.abs(xd - x)) <= _SAME_STATE * tol
                shorter = shorter | close
        result = RESULTS.where(
            (result == RESULTS.successful) & shorter, RESULTS.shorter_period, result
        )
    return result, energy_error


def _stride_jacobian(model, x, period, integrator):
    """`(∂P^k/∂x, (P^k(x), records))` at `x`: one forward pass, 3 tangents."""
    return jax.jacfwd(
        lambda y: _with_aux(stride_power(model, y, period, integrator)),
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
    return jnp.where(jnp.isfinite(r), r, _FAILED_RESIDUAL)


@finite_residual.defjvp
def _finite_jvp(primals, tangents):
    (r,), (t,) = primals, tangents
    ok = jnp.isfinite(r) & jnp.isfinite(t)
    return finite_residual(r), jnp.where(ok, t, 0.0)


#: The gait outputs that are smooth functions of `(x*, model)` through one stride,
#: in the order of `_values`.
FIRST_ORDER = ("speed", "slope_speed", "step_time", "step_length", "froude")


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


def _values(model, records):
    out = stride_outputs(model, records)
    return jnp.stack([out[name] for name in FIRST_ORDER])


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


def _stride_ended(result):
    ended = jnp.zeros(jnp.shape(result == RESULTS.successful), bool)
    for r in _ENDED:
        ended = ended | (result == r)
    return ended


class Retry(NamedTuple):
    """One retry after Newton converged to a non-gait (`RETRIES`): from the guess,
    the previous attempt's end, or beside that root."""

    #: Deflation power `p` (0: none).
    power: float = 0.0
    #: Start from the previous attempt's end (else from the guess).
    chained: bool = False
    #: Initial trust radius (relative; `DampedNewton.initial_radius`).
    radius: float = 100.0
    #: The trust region in MINPACK's variable scaling (`DampedNewton.scaled`).
    scaled: bool = False
    #: `±(k + 1)`: start at the root with its coordinate `k` moved by
    #: `± BESIDE (1 + |root_k|)` (0: not beside the root).
    beside: int = 0


#: When Newton from the guess converges to a root of `P^k(x) - x` that is not a
#: gait (it breaks a physical check, or lies down), these attempts follow.
#: Deflation (Farrell, Birkisson & Funke 2015): Newton on `M(x) (P^k(x) - x)`,
#: `M = 1 + 1/d^p`, `d` the relative distance to that root, which repels it. Each
#: deflated solve may end near a gait without converging: plain Newton restarts
#: from its end. The sequence: p = 2, p = 1 and its restart, with the default trust
#: region (initial radius 100, relative); then p = 1, and p = 2 with its restart,
#: in a small one (radius 0.1: the steps follow the Newton direction less far, so
#: the solve keeps nearer the guess); then p = 2 in a small scaled region and a
#: restart from its end; then p = 2 from just beside the root, below it in q1 and
#: in q̇1 (the repelled solve then sets off from the root itself, on that side;
#: rejecting non-physical strides instead kept the solve stuck at the boundary of
#: the physical region on all 8 seed-2 misses). On benchmarks/find_rate.py the
#: first six reach gaits that plain Newton from the same start misses (seed 1,
#: draws 179; 364; 83; 496, in that order) and SciPy's hybr finds; the last four
#: (chosen on seed 2's misses: draws 253, 356; 215, 216, 342, 369, 435) reach
#: gaits of the walker that SciPy's hybr, or jaxwalk from another start, finds.
RETRIES = (
    Retry(power=2.0),
    Retry(power=1.0),
    Retry(chained=True),
    Retry(power=1.0, radius=0.1),
    Retry(power=2.0, radius=0.1),
    Retry(chained=True, radius=0.1),
    Retry(power=2.0, radius=0.1, scaled=True),
    Retry(chained=True),
    Retry(power=2.0, beside=-1),
    Retry(power=2.0, beside=-2),
)
#: How far beside its root a retry starts (relative; `RETRIES`): well outside the
#: root's noise (~1e-10), close enough that the deflated solve starts on its side.
BESIDE = 1e-6
_TINY_DISTANCE = 1e-150
#: The deflation of an attempt that deflates nothing: `M = 1` exactly.
NO_DEFLATION = (np.zeros(3), 1.0, False)


def _deflation(x, deflate):
    """`M(x)` of the deflated residual (module notes): 1 when `deflate` is off."""
    root, power, on = deflate
    # Masked before the square root (whose derivative at 0 is infinite: a masked
    # NaN tangent would still poison the Jacobian when `x` is the root).
    diff = jnp.where(on, (x - root) / (1 + jnp.abs(root)), 1.0)
    d = jnp.maximum(jnp.sqrt(jnp.sum(diff**2)), _TINY_DISTANCE)
    return 1.0 + jnp.where(on, d ** (-power), 0.0)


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


@eqx.filter_jit
def newton(model, x0, opts, deflate=None, radius=100.0, scaled=False):
    """Solve `P^k(x) = x` from `x0` with the `SolveOptions` `opts`: `(x, ∂P/∂x,
    (P^k(x), records), result)`, all at the returned `x`, with `result` an
    optimistix result.

    `opts.root_finder` is any optimistix root finder; `None` is `DampedNewton(tol,
    tol)`, whose solution carries the Jacobian and the stride's records at the returned
    point (one stride evaluation per iteration, none after). Another root finder
    costs one more evaluation (with the Jacobian) at its solution. `deflate`:
    `(root, power, on)` deflates the residual away from `root` (`RETRIES`);
    `∂P/∂x` is that of the stride map whatever the deflation. `radius`: the
    default solver's initial trust radius, `scaled` its variable scaling
    (`DampedNewton`). Not differentiable
    itself: `gait_point` gives the fixed point its derivative.
    """
    deflate = NO_DEFLATION if deflate is None else deflate
    period, tol, integrator = opts.period, opts.tol, opts.integrator

    def residual_fn(x, args):
        model_, deflate_ = args
        xk, records = stride_power(model_, x, period, integrator)
        # A stride with no real end (the walker fell, never struck, or the solver
        # failed) has no residual: the stand-in makes the solver reject the point,
        # so the section a fall happens to stop in is never converged on. A stride
        # that ends but breaks a physical check (foot below ground, scuffing, ...)
        # keeps its residual, a smooth function of `x` that leads Newton through
        # such regions to the gait; the verification judges the end point.
        ended = jnp.all(_stride_ended(records.result))
        r = finite_residual(jnp.where(ended, xk - x, jnp.nan))
        return r * _deflation(x, deflate_), (xk, records)

    if opts.root_finder is None:
        solver = DampedNewton(rtol=tol, atol=tol, initial_radius=radius, scaled=scaled)
    else:
        solver = opts.root_finder
    sol = optx.root_find(
        residual_fn,
        solver,
        jax.lax.stop_gradient(x0),
        args=jax.lax.stop_gradient((model, deflate)),
        has_aux=True,
        max_steps=opts.max_steps,
        throw=False,
    )
    x = sol.value
    if isinstance(solver, DampedNewton):
        jac, aux = sol.stats["jacobian"], sol.aux
        # The solver's Jacobian is that of `G = M F` (`F = P^k(x) - x`): `G' = M F'
        # + F ∇Mᵀ`, so `F' = (G' - F ∇Mᵀ) / M` exactly (`M = 1`, `∇M = 0` without
        # deflation).
        m, grad_m = jax.value_and_grad(_deflation)(x, deflate)
        f = finite_residual(aux[0] - x)
        jac = (jac - jnp.outer(f, grad_m)) / m
    else:
        jac, aux = _stride_jacobian(model, x, period, integrator)
        jac = jac - jnp.eye(x.shape[0])
    return x, jac + jnp.eye(x.shape[0]), aux, sol.result, sol.stats["num_steps"]


#: The compiled gait program's attempts, by strategy name: `(Newton from the
#: guess, the retries from the guess, the homotopy)`, run in that order until one
#: verifies (`find_gait`'s strategies add the host-level walk fallback,
#: `_find.STRATEGIES`). They enter the program as a boolean array (`as_plan`),
#: not as static options, so every strategy runs one compiled program.
PROGRAMS = {
    "auto": (True, True, True),
    # Without the retries, whose deflation can leave the gait family of the start
    # (a sweep's default: it follows families from point to point).
    "nearby": (True, False, True),
    "newton": (True, False, False),
    "homotopy": (False, False, True),
}


def as_plan(strategy):
    """The attempts array `(3,)` bool of a strategy name (`PROGRAMS`); an array
    passes through."""
    if isinstance(strategy, str):
        return np.asarray(PROGRAMS[strategy])
    return strategy


#: Homotopy stages: the walker moves from its class's anchor walker to the asked
#: one along a straight line in parameter space, in this many equal steps, each
#: Newton solve starting from the previous stage's gait.
HOMOTOPY_STAGES = 4
#: `Gait.strategy` codes of the compiled attempts (`STRATEGY_NAMES`).
FROM_GUESS, DEFLATED, CAUTIOUS, HOMOTOPY = 0, 1, 2, 3
#: ... and of the retries that start beside the root (`RETRIES`; after the walk
#: fallback's codes 4 and 5, `_find.FROM_WALK`).
BESIDE_ROOT = 6


def _lerp(a, b, s):
    return jtu.tree_map(lambda u, v: u + s * (v - u), a, b)


def find_fixed_point(model, x0, opts, plan="auto"):
    """`newton` (`SolveOptions` `opts`) with fallbacks: `(x, ∂P/∂x, (P^k(x),
    records), result, strategy code (`STRATEGY_NAMES`), strides evaluated)`.

    Attempt 0 is Newton from `x0`. If it converges to a point that is not a
    verified gait, the `RETRIES` run (deflated away from that point, restarted,
    in a small trust region). If none verifies and the model has an anchor
    (`AbstractWalker.anchor`: a walker of its class with a known period-1 gait),
    the homotopy runs: stage `k = 0 .. HOMOTOPY_STAGES` solves the walker
    `anchor + k/K (model - anchor)` from the previous stage's state, and stops at
    the first stage that does not converge. `plan` (`as_plan`) says which of the
    three run. All attempts are one `lax.while_loop` around one Newton solve, so
    the program traces Newton once and an attempt that succeeds first costs
    nothing more (under `vmap`, the batch runs as many attempts as its hardest
    member).
    """
    plan = jnp.asarray(as_plan(plan))
    period, tol = opts.period, opts.tol
    anchor = model.anchor() if period == 1 else None
    has_anchor = anchor is not None
    retries = plan[1]
    homotopy = plan[2] & has_anchor
    # Without the homotopy's anchor, "homotopy" alone is Newton from the guess.
    direct = plan[0] | ~homotopy
    n_retry = len(RETRIES)
    # Per attempt index 0 .. n_retry (0: the first attempt; beyond: the homotopy).
    table = (Retry(), *RETRIES)  # attempt 0 (plain Newton), then the retries
    power, chained, radius, scaled, beside = (
        jnp.asarray(c) for c in zip(*table, strict=True)
    )
    h0 = 1 + n_retry  # attempt index of the homotopy's first stage
    last = h0 + HOMOTOPY_STAGES if has_anchor else n_retry
    first = jnp.where(direct, 0, h0)
    if has_anchor:
        anchor_model, anchor_x = anchor
        anchor_model = canonical_model(anchor_model)
        anchor_x = jnp.asarray(anchor_x, x0.dtype)
    else:
        anchor_model, anchor_x = model, x0

    def attempt(i, start, root):
        s = jnp.clip((i - h0) / HOMOTOPY_STAGES, 0.0, 1.0)
        m = jtu.tree_map(
            lambda a, b: jnp.where(i < h0, a, b), model, _lerp(anchor_model, model, s)
        )
        j = jnp.minimum(i, n_retry)
        deflate = (root, power[j], (i < h0) & (power[j] > 0))
        r = jnp.where(i < h0, radius[j], radius[0])
        d = (i < h0) & scaled[j]
        return newton(m, start, opts, deflate, r, d)

    def verified(out):
        x, _, (xk, records), result, _ = out
        code, _ = verify_gait(model, x, records, jnp.max(jnp.abs(xk - x)), tol, period)
        converged = RESULTS.promote(result) == RESULTS.successful
        return converged & (code == RESULTS.successful)

    def where(pred, a, b):
        return jtu.tree_map(lambda u, v: jnp.where(pred, u, v), a, b)

    # The outputs' structure, for the loop carry (a cached trace of `newton`).
    shapes = jax.eval_shape(attempt, jnp.asarray(0), x0, x0)
    blank = jtu.tree_map(lambda a: jnp.zeros(a.shape, a.dtype), shapes)

    def body(carry):
        i, start, root, kept, stop, strides, used = carry
        j = jnp.minimum(i, n_retry)
        kick = jnp.where(
            jnp.arange(x0.shape[0]) == jnp.abs(beside[j]) - 1,
            jnp.sign(beside[j]) * BESIDE * (1.0 + jnp.abs(root)),
            0.0,
        )
        start = jnp.where(
            i < h0,
            jnp.where(chained[j], start, jnp.where(beside[j] != 0, root + kick, x0)),
            jnp.where(i == h0, anchor_x, start),
        )
        out = attempt(i, start, root)
        in_homotopy = i >= h0
        ok = (~in_homotopy | (i == last)) & verified(out)
        converged = RESULTS.promote(out[3]) == RESULTS.successful
        # The first attempt's outputs, unless a later one verifies (which ends
        # the loop): one carried copy, one select per leaf.
        kept = where(ok | (i == first), out, kept)
        code = jnp.where(
            i == 0,
            FROM_GUESS,
            jnp.where(
                in_homotopy,
                HOMOTOPY,
                jnp.where(
                    beside[j] != 0,
                    BESIDE_ROOT,
                    jnp.where(radius[j] < radius[0], CAUTIOUS, DEFLATED),
                ),
            ),
        )
        used = jnp.where(ok, code, used)
        # Retry only from a root Newton converged to: otherwise on to the homotopy.
        root = jnp.where(i == 0, out[0], root)
        nxt = jnp.where(i == 0, jnp.where(converged & retries, 1, h0), i + 1)
        # A homotopy stage that does not converge ends it.
        stop = (
            ok | (in_homotopy & ~converged) | (nxt > last) | ((nxt >= h0) & ~homotopy)
        )
        return (
            nxt,
            out[0],
            root,
            kept,
            stop,
            strides + out[4],
            used,
        )

    init = (
        first,
        x0,
        x0,
        blank,
        jnp.asarray(False),
        jnp.asarray(0),
        jnp.asarray(0),
    )
    _, _, _, kept, _, strides, used = jax.lax.while_loop(lambda c: ~c[4], body, init)
    x, jac, aux, result, _ = kept
    return x, jac, aux, result, used, strides


def flatten_fields(model):
    """`(flat, rebuild)`: the model's float fields as one vector (the order every
    `(..., n_fields)` derivative here uses) and its inverse."""
    params, static = eqx.partition(model, eqx.is_inexact_array)
    flat, unravel = jax.flatten_util.ravel_pytree(params)
    return flat, lambda p: eqx.combine(unravel(p), static)


def _flat_tangent(model, t_model):
    params = eqx.filter(model, eqx.is_inexact_array)
    filled = jtu.tree_map(
        lambda p, t: jnp.zeros_like(p) if t is None else t,
        params,
        t_model,
        is_leaf=lambda a: a is None,
    )
    return jax.flatten_util.ravel_pytree(filled)[0]


def _fixed_point(model, x0, plan, opts, at_guess):
    """`find_fixed_point`, or with `at_guess` the stride evaluated at `x0` taken as
    the fixed point (no Newton: `x0` is a gait already verified, e.g. a sweep's;
    the verification of `gait_at` still judges it)."""
    if not at_guess:
        return find_fixed_point(model, x0, opts, plan)
    jac, aux = _stride_jacobian(model, x0, opts.period, opts.integrator)
    return (
        x0,
        jac,
        aux,
        optx.RESULTS.successful,
        jnp.asarray(FROM_GUESS),
        jnp.asarray(1),
    )


@eqx.filter_custom_jvp
def gait_point(model, x0, plan, *, opts, at_guess=False):
    """The fixed point `x*` of `P^k` from `x0`, the first-order outputs there and the
    evaluation of the stride at `x*`: `(x*, values (5,), (∂P/∂x, P^k(x*), records,
    optimistix result))`.

    Differentiable in `model` (forward and reverse mode) by the implicit function
    theorem, from one forward pass at the converged point: the rule takes the
    Jacobian of `(P^k, outputs)` over `(x, every model field)` (3 + n tangents) and
    solves `(I - P_x) ẋ = P_p ṗ`, `v̇ = v_x ẋ + v_p ṗ`. The Jacobians are primal
    values, so the tangent map is a matrix product and a 3 × 3 solve: linear, hence
    transposable, so `jax.grad` works too. `x0` and `plan` (the attempts,
    `as_plan`) carry no derivative.
    """
    x, jac, (xk, records), result, strategy, strides = _fixed_point(
        model, x0, plan, opts, at_guess
    )
    return x, _values(model, records), (jac, xk, records, result, strategy, strides)


@gait_point.def_jvp
def _gait_point_jvp(primals, tangents, *, opts, at_guess=False):
    model, x0, plan = primals
    t_model = tangents[0]
    if at_guess:
        # The joint Jacobian below holds everything the evaluation at `x0` gives.
        x, result = x0, optx.RESULTS.successful
        strategy, strides = jnp.asarray(FROM_GUESS), jnp.asarray(1)
    else:
        x, _, _, result, strategy, strides = find_fixed_point(model, x0, opts, plan)
    period, integrator = opts.period, opts.integrator
    flat, rebuild = flatten_fields(model)
    n = x.shape[0]

    def joint(z):
        m = rebuild(z[n:])
        xk, records = stride_power(m, z[:n], period, integrator)
        return (xk, _values(m, records)), (xk, records)

    (jp, jv), (xk, records) = jax.jacfwd(joint, has_aux=True)(
        jnp.concatenate([x, flat])
    )
    px, pp = jp[:, :n], jp[:, n:]
    aux = (px, xk, records, result, strategy, strides)
    dp = _flat_tangent(model, t_model)
    dx = jnp.linalg.solve(jnp.eye(n) - px, pp @ dp)
    dv = jv[:, :n] @ dx + jv[:, n:] @ dp
    no_tangent = jtu.tree_map(lambda _: None, aux)
    return (x, _values(model, records), aux), (dx, dv, no_tangent)


def _radius_of(jac):
    return jnp.max(jnp.abs(jnp.linalg.eigvals(jac)))


@eqx.filter_custom_jvp
def spectral_radius(model, x, jac, *, period, integrator):
    """`max |eig(∂P^k/∂x)|` at `x`, with `jac` the Jacobian already computed there.

    Differentiable in `(model, x)`: the rule takes the gradient of the radius of the
    autodiff Jacobian (a second derivative of the stride map) over `(x, fields)` in
    one forward pass; `jac`'s own tangent is not used."""
    return _radius_of(jac)


@spectral_radius.def_jvp
def _spectral_radius_jvp(primals, tangents, *, period, integrator):
    model, x, jac = primals
    t_model, t_x, _ = tangents
    flat, rebuild = flatten_fields(model)
    n = x.shape[0]

    def radius(z):
        m = rebuild(z[n:])
        j = jax.jacfwd(lambda y: stride_power(m, y, period, integrator)[0])(z[:n])
        return _radius_of(j)

    grad = jax.jacfwd(radius)(jnp.concatenate([x, flat]))
    dx = jnp.zeros_like(x) if t_x is None else t_x
    dp = jnp.zeros_like(flat) if t_model is None else _flat_tangent(model, t_model)
    return _radius_of(jac), grad[:n] @ dx + grad[n:] @ dp


@cached("multipliers")
@eqx.filter_jit
def multiplier_derivatives(model, x, period, integrator):
    """`(DP, dDP)` at a gait state `x`: the Jacobian `∂P^k/∂x` `(3, 3)` of the stride
    map, and its total derivative along the fixed point with respect to each float
    field, `(3, 3, n_fields)` in `flatten_fields` order,

        dDP/dp = ∂DP/∂x · dx*/dp + ∂DP/∂p,   dx*/dp = (I - ∂P/∂x)⁻¹ ∂P/∂p,

    from one forward pass over `(x, fields)` of the Jacobian (second derivatives of
    the stride map, exact). Any smooth function of the multipliers (an eigenvalue,
    the characteristic polynomial's coefficients) differentiates from these."""
    flat, rebuild = flatten_fields(model)
    n = x.shape[0]

    def stride(y, fields):
        return stride_power(rebuild(fields), y, period, integrator)[0]

    def both(z):
        y, fields = z[:n], z[n:]
        return jax.jacfwd(lambda y_: stride(y_, fields))(y), stride(y, fields)

    (djac, dstride), (jac, _) = jax.jacfwd(
        lambda z: ((out := both(z)), out), has_aux=True
    )(jnp.concatenate([x, flat]))
    dx = jnp.linalg.solve(jnp.eye(n) - jac, dstride[:, n:])
    return jac, djac[:, :, n:] + jnp.einsum("ijk,kl->ijl", djac[:, :, :n], dx)


def gait_at(model, x0, opts, strategy="auto", *, radius_tangent=True, at_guess=False):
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
    x, values, (jac, xk, records, newton_result, used, strides) = gait_point(
        model,
        x0,
        jnp.asarray(as_plan(strategy)),
        opts=opts,
        at_guess=at_guess,
    )
    period, tol, integrator = opts.period, opts.tol, opts.integrator
    residual = jnp.max(jnp.abs(xk - x))
    multipliers = jnp.linalg.eigvals(jax.lax.stop_gradient(jac))
    if radius_tangent:
        radius = spectral_radius(model, x, jac, period=period, integrator=integrator)
    else:
        radius = _radius_of(jax.lax.stop_gradient(jac))
    result, energy_error = verify_gait(model, x, records, residual, tol, period)
    # Newton's failure comes first: the physical checks of a point that is not a
    # fixed point say nothing about a gait.
    result = RESULTS.where(
        RESULTS.promote(newton_result) != RESULTS.successful,
        RESULTS.not_converged,
        result,
    )
    # ... and a broken parameter rule before anything else.
    result = RESULTS.where(rules_ok(model), result, RESULTS.invalid_parameters)
    good = result == RESULTS.successful
    out = nan_where(good, dict(zip(FIRST_ORDER, values, strict=True)))
    lowest = jnp.argmin(records.swing_clearance)
    x, multipliers, radius, foot_arc, min_hip, clearance, clearance_time = nan_where(
        good,
        (
            x,
            multipliers,
            radius,
            jnp.max(records.contact_angle),
            jnp.min(records.min_hip_height),
            records.swing_clearance[lowest],
            records.swing_clearance_time[lowest],
        ),
    )
    return Gait(
        state=x,
        period=period,
        step_time=out["step_time"],
        step_length=out["step_length"],
        speed=out["speed"],
        slope_speed=out["slope_speed"],
        froude=out["froude"],
        multipliers=multipliers,
        spectral_radius=radius,
        stable=good & (radius < 1),
        foot_arc=foot_arc,
        min_hip_height=min_hip,
        swing_clearance=clearance,
        swing_clearance_time=clearance_time,
        strategy=used,
        strides=strides,
        residual=residual,
        energy_error=energy_error,
        steps=records,
        result=result,
    )


@cached("gait")
@eqx.filter_jit
def _gait_program(model, x0, opts, strategy="auto"):
    return gait_at(model, x0, opts, strategy)


def solve_gait(model, x0, opts, strategy="auto"):
    """The verified `Gait` from `x0` with the `SolveOptions` `opts`, by the compiled
    (stored) gait program.

    Every caller reaches the program through here with the same four arguments:
    a call that left `strategy` to its default would otherwise bind a different
    signature, and `jit` (and the store) would trace and compile the same program
    a second time (a 20-40 s compile; `sweep` then `find_gait` did exactly that).
    The strategy enters as its attempts array (`as_plan`): every strategy runs the
    same program."""
    return _gait_program(model, x0, opts, as_plan(strategy))


solve_gait.uncached = _gait_program.uncached


def prepare(model, guess, period, tol, max_steps, integrator, root_finder=None):
    """Check and canonicalise the arguments shared by the gait entry points:
    returns `(model, x0, SolveOptions)`."""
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
    return model, x0, opts


def raise_if_failed(gait):
    ok = gait.ok
    if isinstance(ok, jax.core.Tracer):
        # Inside the caller's jit/vmap: equinox's runtime error with the result's
        # message (as diffrax's `throw`: under vmap, if any member failed), in the
        # caller's error mode: jaxwalk traces its own programs' checks as NaN
        # (`errors_as_nan`), which would turn this one into a NaN speed.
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
