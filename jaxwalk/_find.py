"""Finding gaits: `find_gait` and its strategies.

Inside the compiled gait program (`find_fixed_point`, traceable, per point
under `vmap`): Newton from the guess, the retries (`RETRIES`, `STALLED_RETRIES`),
then the homotopy from the class's anchor walker. On the host, when those end in
no verified gait, the walk fallback (`solve_with_strategy`):

1. release the walker at the start and let it walk `WALK_STEPS` steps (the stored
   `walk` program);
2. if the walk settled on a period-k attractor, Newton from its last state for
   that gait: period `k` when `k` is the period asked for, or when a period-1 gait
   was asked for and the attractor has a longer period (the gait returned then
   has `period = k`);
3. else Newton from the walk's *closest return*: the section state `x_i` with the
   smallest relative `|x_{i+k} - x_i|` (a walk near a gait, even an unstable one,
   passes close to it before it leaves).

`sweep` runs the same fallback batched on its failed points (`walk_starts`; only
walks that did not fall), and `sensitivity` and `continuation` find their gaits
through the same strategies.
"""

from dataclasses import replace

import equinox as eqx
import jax
import jax.numpy as jnp
import jax.tree_util as jtu
import numpy as np
import optimistix as optx
from jaxtyping import ArrayLike, Float

from ._arguments import NO_GUESS, prepare, raise_if_failed
from ._config import entry_point
from ._gait import Gait, derivatives_at, solve_gait
from ._integrator import Integrator
from ._models import AbstractWalker
from ._outputs import FIRST_ORDER
from ._simulate import Simulation
from ._strategies import STRATEGIES, Found, Strategy, as_strategy
from ._stride import flat_tangent, flatten_fields
from ._walk import walk

__all__ = [
    "WALK_STEPS",
    "WalkStarts",
    "closest_returns",
    "credit_walk",
    "differentiable_gait",
    "find_gait",
    "is_traced",
    "solve_with_strategy",
    "walk_fallback",
    "walk_starts",
]

#: The walk fallback's walk: steps from the released start, and the steps it
#: discards before classifying the attractor (what is left, 20 > 2 × the longest
#: period looked for, 8, is what `walk` needs to tell a period). A stable gait's
#: error shrinks like |λ|^n: 40 steps settle anything with |λ| < ~0.7 to 1e-6,
#: which Newton finishes in 2-3 iterations.
WALK_STEPS = 40
WALK_TRANSIENT = 20


def is_traced(*trees):
    """Whether any leaf of `trees` is a JAX tracer (inside jit/vmap/grad)."""
    return any(isinstance(x, jax.core.Tracer) for x in jtu.tree_leaves(trees))


def closest_returns(starts, sections, alive, period):
    """Per walk, the section state with the smallest relative return distance
    `max |x_{i+k} - x_i| / (1 + |x_i|)` over the walk (the start included):
    `(states (n, 3), distances (n,))`, `inf` distance where no `k` steps completed.

    `starts` `(n, 3)`, `sections` `(n, N, 3)` and `alive` `(n, N)` are a batched
    `Walk`'s start and per-step records; `period` is `k`.
    """
    s = np.concatenate([np.asarray(starts)[:, None], np.asarray(sections)], axis=1)
    ok = np.concatenate(
        [np.ones((len(s), 1), bool), np.asarray(alive, dtype=bool)], axis=1
    )
    k = int(period)
    if s.shape[1] <= k:
        return s[:, 0], np.full(len(s), np.inf)
    dist = np.max(np.abs(s[:, k:] - s[:, :-k]) / (1 + np.abs(s[:, :-k])), axis=-1)
    dist = np.where(ok[:, k:] & ok[:, :-k], dist, np.inf)
    i = np.argmin(dist, axis=1)
    rows = np.arange(len(s))
    return s[rows, i], dist[rows, i]


class WalkStarts(eqx.Module):
    """Restarts from walks, per walk (NumPy): its `closest` return `(n, 3)`, the
    period of the attractor it `settled` on `(n,)` (`Walk.period`: 0 aperiodic,
    -1 fell), its `last` section state `(n, 3)` and the steps it `walked` `(n,)`."""

    closest: np.ndarray
    settled: np.ndarray
    last: np.ndarray
    walked: np.ndarray


def walk_starts(models, starts, *, period, integrator, batch_size=16) -> WalkStarts:
    """Restarts for Newton from walks of the released walkers: `WalkStarts`, the
    closest returns for period `period`.

    `models` one walker or stacked walkers (`(n,)` leaves), `starts` `(n, 3)`.
    """
    starts = np.asarray(starts, dtype=np.float64).reshape(-1, 3)
    w = walk(
        models,
        starts if len(starts) > 1 else starts[0],
        steps=WALK_STEPS,
        transient=WALK_TRANSIENT,
        integrator=integrator,
        batch_size=batch_size,
    )
    sections = np.asarray(w.sections).reshape(len(starts), WALK_STEPS, 3)
    alive = np.asarray(w.alive).reshape(len(starts), WALK_STEPS)
    closest, _ = closest_returns(starts, sections, alive, period)
    walked = np.asarray(w.steps_walked).reshape(-1)
    last = sections[np.arange(len(starts)), np.maximum(walked - 1, 0)]
    last = np.where((walked > 0)[:, None], last, starts)
    return WalkStarts(
        closest=closest,
        settled=np.asarray(w.period).reshape(-1),
        last=last,
        walked=walked,
    )


def credit_walk(gait, code, walked):
    """`gait` (one or stacked) with its `strategy` set to `code` (a `Found`) and
    the `walked` steps added to its `strides`."""
    strategy = np.broadcast_to(np.asarray(int(code)), np.shape(gait.strategy))
    gait = eqx.tree_at(lambda g: g.strategy, gait, strategy)
    return eqx.tree_at(lambda g: g.strides, gait, np.asarray(gait.strides) + walked)


def walk_fallback(model, x0, opts, strategy, solve):
    """The walk fallback for one walker (concrete): `(gait, extra)` of the first
    restart that verifies, or `None`.

    `opts` are `prepare`'s `SolveOptions`; `strategy` the `Strategy` whose
    compiled attempts run the restarts (`Strategy.plan`); `solve` runs a restart:
    `solve(model, x, period, plan)` returns `(Gait, extra)` (`extra`: whatever
    else the caller's program computed). The returned gait's `strategy` and
    `strides` count the walk.
    """
    period, integrator = opts.period, opts.integrator
    start = np.asarray(model.default_guess()) if x0 is NO_GUESS else np.asarray(x0)
    if not np.all(np.isfinite(start)):
        return None
    walks = walk_starts(model, start[None], period=period, integrator=integrator)
    walked = int(walks.walked[0])
    # The attractor the walk settled on first (what the walker does); then the
    # closest return, for an unstable gait the walk passed on its way.
    k = int(walks.settled[0])
    tries = []
    if k == period:
        tries.append((walks.last[0], period, Found.WALK))
    elif period == 1 and k > 1:
        tries.append((walks.last[0], k, Found.WALK_PERIOD))
    tries.append((walks.closest[0], period, Found.WALK))
    for x, p, found in tries:
        gait, extra = solve(model, x, p, strategy.plan)
        if bool(gait.ok):
            return credit_walk(gait, found, walked), extra
    return None


def solve_with_strategy(model, x0, opts, strategy: "str | Strategy", solve):
    """Run `strategy` for one walker: the compiled attempts, then (concrete
    inputs only) the walk fallback. `solve(model, x, period, plan)` runs the
    caller's compiled program with the attempts `plan` (`Strategy.plan`) and
    returns `(Gait, extra)`; so does this.

    **Raises:** `ValueError` for an unknown strategy, or `"walk"` under tracing.
    """
    strategy = as_strategy(strategy)
    traced = is_traced(model, x0)
    if not strategy.compiled and traced:
        raise ValueError(
            'strategy="walk" needs concrete inputs (it walks on the host); under '
            'jit/vmap use strategy="auto", or sweep() for many walkers'
        )
    out = solve(model, x0, opts.period, strategy.plan) if strategy.compiled else None
    if strategy.walk and not traced and (out is None or not bool(out[0].ok)):
        rescued = walk_fallback(model, x0, opts, strategy, solve)
        if rescued is not None:
            return rescued
        if out is None:
            # Report why the plain attempt from the start fails.
            out = solve(model, x0, opts.period, STRATEGIES["newton"].plan)
    return out


@entry_point
def find_gait(
    model: AbstractWalker,
    guess: Float[ArrayLike, " 3"] | Gait | Simulation | None = None,
    *,
    period: int = 1,
    tol: float = 1e-10,
    max_steps: int = 40,
    integrator: Integrator = Integrator(),
    root_finder: optx.AbstractRootFinder | None = None,
    strategy: "str | Strategy" = "auto",
    throw: bool = True,
) -> Gait:
    """Solve `x = P^k(x)` for a periodic gait with optimistix Newton.

    **Arguments:**

    - `model`: a walker ([`SimplestWalker`][jaxwalk.SimplestWalker],
      [`CompassWalker`][jaxwalk.CompassWalker], [`KneedWalker`][jaxwalk.KneedWalker]).
    - `guess`: section state `(q1, q̇1, q̇2)`, a [`Gait`][jaxwalk.Gait], or a
      [`Simulation`][jaxwalk.Simulation] (its final state); `None` uses `model.default_guess()`.
    - `period`: `k`; period-2, 4, ... gaits are found as fixed points of `P^k`.
    - `tol`: Newton's absolute and relative tolerance on the section state.
    - `max_steps`: Newton iterations.
    - `integrator`: [`Integrator`][jaxwalk.Integrator] options of the continuous phases (its
      `solver` and `stepsize_controller` are diffrax objects).
    - `root_finder`: an optimistix root finder for `P^k(x) - x = 0`; `None` is
      [`DampedNewton(rtol=tol, atol=tol)`][jaxwalk.DampedNewton] (Newton in a trust region that
      also rejects failed strides). With another root finder `tol` still sets the
      verification threshold.
    - `strategy`: `"auto"`: Newton from the guess; if it converges to a root
      that is not a gait, the retries (deflated Newton, which
      repels that root, from the guess in the default, a small and a small
      scaled trust region, then from just beside the root); if still no
      verified gait, the homotopy from the model class's anchor walker
      (`AbstractWalker.anchor`); if that fails too, the walk fallback: the
      walker released at the guess walks 40 steps, and Newton starts from the
      attractor it settled on (for `period=1`, a period-k attractor gives the
      period-k gait: the returned gait's `period` is then `k`), else from the
      walk's closest return. `"nearby"`: the same without the retries from the
      guess (their deflation can find a gait of another family; `sweep`'s
      default); `"newton"` (plain Newton from the guess), `"homotopy"`, or
      `"walk"` (the walk fallback only: the gait the released walker walks).
      The gait's `strategy` field says which attempt found it
      (a [`Found`][jaxwalk.Found]; [`STRATEGY_NAMES`][jaxwalk.STRATEGY_NAMES] in words), `strides` how many stride maps the solve
      evaluated. The walk fallback runs in concrete
      calls; under `jit`/`vmap` the compiled attempts run (`sweep` applies the
      fallback batched).
    - `throw`: raise if no verified gait is found (under your own `jit`/`vmap`:
      equinox's runtime error, raised if any member failed, as diffrax's `throw`);
      with `throw=False` (for `vmap`) the failure is in `Gait.result` (a [`RESULTS`][jaxwalk.RESULTS] code) and the
      gait's float fields are NaN.

    **Returns:** a [`Gait`][jaxwalk.Gait]. Float64 is used inside whatever the global JAX setting.
    Its `state`, first-order outputs and `spectral_radius` are differentiable in
    `model` (`jax.grad`, `jax.jvp`, `jax.jacfwd`; with x64 on), by the implicit
    function theorem at the gait. Taken outside any `jit`/`vmap`, a derivative runs
    the stored gait program and `sensitivity`'s stored derivative programs, and
    compiles nothing else.

    **Raises:** `ValueError` for a bad `period`, `guess` or `strategy`;
    `RuntimeError` with the failure's message if `throw=True` and no verified gait
    was found.
    """
    args = prepare(model, guess, period, tol, max_steps, integrator, root_finder)
    model, x0, opts = args.model, args.x0, args.opts

    def solve(m, x, p, plan):
        return solve_gait(m, x, replace(opts, period=p), plan), None

    if is_traced(model) and not is_traced(x0):
        gait = differentiable_gait(model, x0, opts, strategy, solve)
    else:
        gait, _ = solve_with_strategy(model, x0, opts, strategy, solve)
    if throw:
        gait = raise_if_failed(gait)
    return gait


def differentiable_gait(model, x0, opts, strategy, solve) -> Gait:
    """`solve_with_strategy`'s `Gait` for a traced `model`, with the implicit rule
    for its derivative taken in the calls that can serve it concretely.

    A `jax.grad`, `jax.jvp` or `jax.jacfwd` taken outside any `jit`/`vmap` hands
    the rule concrete primals: it runs the stored gait program (the walk fallback
    included) and the stored derivative programs at its state (`sensitivity`'s,
    first-order and spectral radius), and the tangent is their matrix times the
    fields' tangent (linear, so reverse mode transposes it). Nothing is traced
    or compiled beyond those. Under a caller's `jit` or `vmap` the primals are
    traced, and the derivative is that of the traced gait program (`gait_point`'s
    rule): the same implicit-function theorem, within the caller's program.

    The tangent carries `state`, the first-order outputs and `spectral_radius`;
    the other fields (the multipliers, the checks' numbers) carry none, as in
    `gait_at`."""

    def plain(m):
        return solve_with_strategy(m, x0, opts, strategy, solve)[0]

    @eqx.filter_custom_jvp
    def gait_of(m):
        return plain(m)

    @gait_of.def_jvp
    def _jvp(primals, tangents):
        (m,), (t,) = primals, tangents
        if is_traced(m):
            t = flat_tangent(m, t)
            flat, rebuild = flatten_fields(m)
            return jax.jvp(lambda p: plain(rebuild(p)), (flat,), (t,))
        gait = plain(m)
        return gait, _gait_tangent(m, gait, flat_tangent(m, t), opts)

    return gait_of(model)


def _gait_tangent(model, gait, dp, opts) -> Gait:
    """The tangent of the concrete `gait` of `model` along the flat field tangent
    `dp` (`flatten_fields` order), from the stored derivative programs at its
    state; zero in the fields `gait_at` gives no derivative."""
    opts = replace(opts, period=gait.period)
    first = derivatives_at(model, gait.state, (*FIRST_ORDER, "spectral_radius"), opts)
    radius = first.gradients["spectral_radius"]

    def dot(grad):
        return flatten_fields(grad)[0] @ dp

    moving = dict(
        state=first.state @ dp,
        spectral_radius=dot(radius),
        **{o: dot(first.gradients[o]) for o in FIRST_ORDER},
    )
    zero = jtu.tree_map(
        lambda a: jnp.zeros_like(a) if eqx.is_inexact_array(a) else None, gait
    )
    names = tuple(moving)
    return eqx.tree_at(
        lambda g: tuple(getattr(g, n) for n in names),
        zero,
        tuple(moving[n] for n in names),
    )
