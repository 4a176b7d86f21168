"""The attempts: Newton on the stride map, deflated retries, and the homotopy, run
in one compiled loop until one reaches a verified gait."""

import equinox as eqx
import jax
import jax.numpy as jnp
import jax.tree_util as jtu
import numpy as np
import optimistix as optx
from jaxtyping import Array, Bool, Float, Int

from .._arguments import canonical_model
from .._hybrid import StepRecord
from .._newton import DampedNewton
from .._results import RESULTS
from .._strategies import Found, as_plan
from .._stride import finite_residual, stride_ended, stride_jacobian, stride_steps
from ._verify import verify_gait

__all__ = [
    "BESIDE",
    "HOMOTOPY_STAGES",
    "NO_DEFLATION",
    "RETRIES",
    "STALLED_RETRIES",
    "Attempt",
    "Deflation",
    "FixedPoint",
    "Retry",
    "find_fixed_point",
    "newton",
]


class Retry(eqx.Module):
    """One retry after Newton from the guess failed (`RETRIES`, `STALLED_RETRIES`):
    from the guess, the previous attempt's end, or beside the root it converged to."""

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

    @property
    def found(self) -> Found:
        """How a gait this retry reaches was found."""
        if self.beside != 0:
            return Found.BESIDE_ROOT
        if self.power == 0 and not self.chained:
            return Found.SMALL_REGION
        return Found.CAUTIOUS if self.radius < Retry().radius else Found.DEFLATED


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
#: rejecting non-physical strides instead keeps the solve stuck at the boundary of
#: the physical region); then p = 2 in a small region once more, restarted in the
#: default one; last, plain Newton from the guess in a small scaled region (it
#: keeps to the gait nearest the guess where the full step jumps past it). Each
#: retry reaches gaits on `benchmarks/find_rate.py`'s tuning walkers that the ones
#: before it miss (docs/reliability.md).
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
    Retry(power=2.0, radius=0.1),
    Retry(chained=True),
    Retry(radius=0.1, scaled=True),
)
#: When Newton from the guess does not converge (it stalls, or runs out of
#: iterations), there is no root to deflate: these attempts follow instead. Plain
#: Newton in a small trust region in MINPACK's variable scaling from the guess (a
#: full Newton step from a poor start overshoots into strides that break a check;
#: the scaled region keeps each step to what the residual's least sensitive
#: coordinate allows), then a plain restart from its end. One that converges to a
#: root that is not a gait hands that root to the `RETRIES`.
STALLED_RETRIES = (
    Retry(radius=0.1, scaled=True),
    Retry(chained=True),
)
#: How far beside its root a retry starts (relative; `RETRIES`): well outside the
#: root's noise (~1e-10), close enough that the deflated solve starts on its side.
BESIDE = 1e-6
_TINY_DISTANCE = 1e-150
#: Homotopy stages: the walker moves from its class's anchor walker to the asked
#: one along a straight line in parameter space, in this many equal steps, each
#: Newton solve starting from the previous stage's gait.
HOMOTOPY_STAGES = 4


class Deflation(eqx.Module):
    """The deflation `M(x) = 1 + 1/d^p` of a residual away from `root` (`RETRIES`):
    `d` the relative distance to `root`, `p` the `power`; `M = 1` unless `on`."""

    root: Float[Array, " 3"]
    power: Float[Array, ""]
    on: Bool[Array, ""]

    def __call__(self, x):
        # Masked before the square root (whose derivative at 0 is infinite: a
        # masked NaN tangent would still poison the Jacobian when `x` is the root).
        diff = jnp.where(self.on, (x - self.root) / (1 + jnp.abs(self.root)), 1.0)
        d = jnp.maximum(jnp.sqrt(jnp.sum(diff**2)), _TINY_DISTANCE)
        return 1.0 + jnp.where(self.on, d ** (-self.power), 0.0)


#: The deflation of an attempt that deflates nothing: `M = 1` exactly.
NO_DEFLATION = Deflation(np.zeros(3), 1.0, False)


class Attempt(eqx.Module):
    """One Newton solve's outcome, all at its end point `x`.

    - `x`: the end point `(3,)`; `jacobian`: `∂P^k/∂x` there `(3, 3)` (of the
      stride map, whatever the deflation or the root finder).
    - `image`: `P^k(x)`; `records`: the stride's `StepRecord`s `(k, ...)`.
    - `result`: the root finder's optimistix result; `strides`: stride maps it
      evaluated.
    """

    x: Float[Array, " 3"]
    jacobian: Float[Array, "3 3"]
    image: Float[Array, " 3"]
    records: StepRecord
    result: optx.RESULTS
    strides: Int[Array, ""]


class FixedPoint(eqx.Module):
    """What the attempts loop hands back: the `attempt` kept (the one that
    verified, else the first), how its point was `found` (`Found`) and the
    `strides` all attempts evaluated."""

    attempt: Attempt
    found: Int[Array, ""]
    strides: Int[Array, ""]


@eqx.filter_jit
def newton(model, x0, opts, deflate=None, radius=100.0, scaled=False) -> Attempt:
    """Solve `P^k(x) = x` from `x0` with the `SolveOptions` `opts`.

    `opts.root_finder` is any optimistix root finder; `None` is `DampedNewton(tol,
    tol)`, whose solution carries the Jacobian and the stride's records at the
    returned point (one stride evaluation per iteration, none after). Another root
    finder costs one more evaluation (with the Jacobian) at its solution.
    `deflate`: a `Deflation` of the residual (`RETRIES`). `radius`: the default
    solver's initial trust radius, `scaled` its variable scaling (`DampedNewton`).
    Not differentiable itself: `gait_point` gives the fixed point its derivative.

    **Returns:** an `Attempt` at the end point.
    """
    deflate = NO_DEFLATION if deflate is None else deflate
    period, tol, integrator = opts.period, opts.tol, opts.integrator
    # `DampedNewton` takes the Jacobian from the residual function, which is
    # then traced once, with its derivative (`DampedNewton.own_jacobian`).
    # Another root finder differentiates the plain residual itself.
    own = opts.root_finder is None

    def residual(x, model_, deflate_):
        xk, records = stride_steps(model_, x, period, integrator)
        # A stride with no real end (the walker fell, never struck, or the solver
        # failed) has no residual: the stand-in makes the solver reject the point,
        # so the section a fall happens to stop in is never converged on. A stride
        # that ends but breaks a physical check (foot below ground, scuffing, ...)
        # keeps its residual, a smooth function of `x` that leads Newton through
        # such regions to the gait; the verification judges the end point.
        ended = jnp.all(stride_ended(records.result))
        r = finite_residual(jnp.where(ended, xk - x, jnp.nan))
        return r * deflate_(x), (xk, records)

    def residual_fn(x, args):
        if not own:
            return residual(x, *args)

        def with_aux(y):
            g, aux = residual(y, *args)
            return g, (g, aux)

        jac, (g, aux) = jax.jacfwd(with_aux, has_aux=True)(x)
        return g, (jac, aux)

    if own:
        solver = DampedNewton(
            rtol=tol, atol=tol, initial_radius=radius, scaled=scaled, own_jacobian=True
        )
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
        jac = sol.stats["jacobian"]
        xk, records = sol.aux[1] if solver.own_jacobian else sol.aux
        # The solver's Jacobian is that of `G = M F` (`F = P^k(x) - x`): `G' = M F'
        # + F ∇Mᵀ`, so `F' = (G' - F ∇Mᵀ) / M` exactly (`M = 1`, `∇M = 0` without
        # deflation).
        m, grad_m = jax.value_and_grad(lambda y: deflate(y))(x)
        f = finite_residual(xk - x)
        jac = (jac - jnp.outer(f, grad_m)) / m
    else:
        jac, (xk, records) = stride_jacobian(model, x, period, integrator)
        jac = jac - jnp.eye(x.shape[0])
    return Attempt(
        x=x,
        jacobian=jac + jnp.eye(x.shape[0]),
        image=xk,
        records=records,
        result=sol.result,
        strides=sol.stats["num_steps"],
    )


def _lerp(a, b, s):
    return jtu.tree_map(lambda u, v: u + s * (v - u), a, b)


def _where(pred, a, b):
    return jtu.tree_map(lambda u, v: jnp.where(pred, u, v), a, b)


class _Carry(eqx.Module):
    """The attempts loop's state: the next attempt's `index`, the last attempt's
    end (`start` of a chained retry), the `root` Newton from the guess converged
    to, the `kept` attempt, whether to `stop`, the `strides` so far and how the
    kept point was `found`."""

    index: Int[Array, ""]
    start: Float[Array, " 3"]
    root: Float[Array, " 3"]
    kept: Attempt
    stop: Bool[Array, ""]
    strides: Int[Array, ""]
    found: Int[Array, ""]


def find_fixed_point(model, x0, opts, plan="auto") -> FixedPoint:
    """`newton` (`SolveOptions` `opts`) with fallbacks.

    Attempt 0 is Newton from `x0`. If it converges to a point that is not a
    verified gait, the `RETRIES` run (deflated away from that point, restarted,
    in a small trust region); if it does not converge, the `STALLED_RETRIES` run
    (and the `RETRIES` from the first root one of them converges to).
    If none verifies and the model has an anchor
    (`AbstractWalker.anchor`: a walker of its class with a known period-1 gait),
    the homotopy runs: stage `k = 0 .. HOMOTOPY_STAGES` solves the walker
    `anchor + k/K (model - anchor)` from the previous stage's state, and stops at
    the first stage that does not converge. `plan` (a strategy or its attempts,
    `as_plan`) says which of the three run. All attempts are one
    `lax.while_loop` around one Newton solve, so the program traces Newton once
    and an attempt that succeeds first costs nothing more (under `vmap`, the
    batch runs as many attempts as its hardest member).

    **Returns:** a `FixedPoint`: the attempt that verified (else the first one).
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
    # Per attempt index: 0 the first attempt, 1 .. n_retry the retries after a
    # converged attempt 0, then the retries after a stalled one, then the homotopy.
    table = (Retry(), *RETRIES, *STALLED_RETRIES)
    s0 = 1 + n_retry  # attempt index of the first retry after a stalled attempt 0
    n_table = len(table)

    def column(name):
        return jnp.asarray([getattr(r, name) for r in table])

    power, chained, radius = column("power"), column("chained"), column("radius")
    scaled, beside = column("scaled"), column("beside")
    # A stalled retry's restart continues the small-region solve before it.
    found_by = jnp.asarray(
        [Found.GUESS]
        + [r.found for r in RETRIES]
        + [Found.SMALL_REGION for _ in STALLED_RETRIES]
    )
    h0 = n_table  # attempt index of the homotopy's first stage
    last = h0 + HOMOTOPY_STAGES if has_anchor else n_table - 1
    first = jnp.where(direct, 0, h0)
    if has_anchor:
        anchor_model, anchor_x = anchor
        anchor_model = canonical_model(anchor_model)
        anchor_x = jnp.asarray(anchor_x, x0.dtype)
    else:
        anchor_model, anchor_x = model, x0

    def attempt(i, start, root):
        s = jnp.clip((i - h0) / HOMOTOPY_STAGES, 0.0, 1.0)
        m = _where(i < h0, model, _lerp(anchor_model, model, s))
        j = jnp.minimum(i, n_table - 1)
        deflate = Deflation(root, power[j], (i < h0) & (power[j] > 0))
        r = jnp.where(i < h0, radius[j], radius[0])
        d = (i < h0) & scaled[j]
        return newton(m, start, opts, deflate, r, d)

    def verified(out):
        residual = jnp.max(jnp.abs(out.image - out.x))
        code, _ = verify_gait(model, out.x, out.records, residual, tol, period)
        converged = RESULTS.promote(out.result) == RESULTS.successful
        return converged & (code == RESULTS.successful)

    # The outputs' structure, for the loop carry (a cached trace of `newton`).
    shapes = jax.eval_shape(attempt, jnp.asarray(0), x0, x0)
    blank = jtu.tree_map(lambda a: jnp.zeros(a.shape, a.dtype), shapes)

    def body(c):
        i, root = c.index, c.root
        j = jnp.minimum(i, n_table - 1)
        kick = jnp.where(
            jnp.arange(x0.shape[0]) == jnp.abs(beside[j]) - 1,
            jnp.sign(beside[j]) * BESIDE * (1.0 + jnp.abs(root)),
            0.0,
        )
        start = jnp.where(
            i < h0,
            jnp.where(chained[j], c.start, jnp.where(beside[j] != 0, root + kick, x0)),
            jnp.where(i == h0, anchor_x, c.start),
        )
        out = attempt(i, start, root)
        in_homotopy = i >= h0
        ok = (~in_homotopy | (i == last)) & verified(out)
        converged = RESULTS.promote(out.result) == RESULTS.successful
        # The first attempt's outputs, unless a later one verifies (which ends
        # the loop): one carried copy, one select per leaf.
        kept = _where(ok | (i == first), out, c.kept)
        found = jnp.where(in_homotopy, Found.HOMOTOPY, found_by[j])
        # After attempt 0 the retries for a root it converged to, or those for a
        # stall, which hand the first root they converge to to the former; the
        # end of either sequence goes on to the homotopy.
        stalled = (i >= s0) & (i < h0)
        new_root = (i == 0) | (stalled & converged)
        root = jnp.where(new_root, out.x, root)
        nxt = jnp.where(
            i == 0,
            jnp.where(retries, jnp.where(converged, 1, s0), h0),
            jnp.where(stalled & converged & ~ok, 1, jnp.where(i == s0 - 1, h0, i + 1)),
        )
        # A homotopy stage that does not converge ends it.
        stop = (
            ok | (in_homotopy & ~converged) | (nxt > last) | ((nxt >= h0) & ~homotopy)
        )
        return _Carry(
            index=nxt,
            start=out.x,
            root=root,
            kept=kept,
            stop=stop,
            strides=c.strides + out.strides,
            found=jnp.where(ok, found, c.found),
        )

    init = _Carry(
        index=first,
        start=x0,
        root=x0,
        kept=blank,
        stop=jnp.asarray(False),
        strides=jnp.asarray(0),
        found=jnp.asarray(0),
    )
    end = jax.lax.while_loop(lambda c: ~c.stop, body, init)
    return FixedPoint(attempt=end.kept, found=end.found, strides=end.strides)
