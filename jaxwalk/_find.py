"""Finding gaits: `find_gait` and its strategies.

Inside the compiled gait program (`_gait.find_fixed_point`, traceable, per point
under `vmap`): Newton from the guess, the retries from the guess (`_gait.RETRIES`),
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
import jax.tree_util as jtu
import numpy as np
import optimistix as optx

from ._config import entry_point
from ._gait import NO_GUESS, Gait, prepare, raise_if_failed, solve_gait
from ._hybrid import Integrator
from ._walk import walk

__all__ = [
    "STRATEGIES",
    "WALK_STEPS",
    "check_strategy",
    "closest_returns",
    "credit_walk",
    "find_gait",
    "is_traced",
    "solve_with_strategy",
    "walk_fallback",
    "walk_starts",
]

#: `strategy=` of `find_gait`, `sensitivity`, `sweep` and `continuation`: the
#: compiled program's attempts (`_gait.PROGRAMS`; `None`: skip the program) and
#: whether the host-level walk fallback follows when they find no verified gait.
STRATEGIES = {
    "auto": ("auto", True),
    "nearby": ("nearby", True),
    "newton": ("newton", False),
    "homotopy": ("homotopy", False),
    "walk": (None, True),
}
#: The walk fallback's walk: steps from the released start, and the steps it
#: discards before classifying the attractor (what is left, 20 > 2 × the longest
#: period looked for, 8, is what `walk` needs to tell a period). A stable gait's
#: error shrinks like |λ|^n: 40 steps settle anything with |λ| < ~0.7 to 1e-6,
#: which Newton finishes in 2-3 iterations.
WALK_STEPS = 40
WALK_TRANSIENT = 20
#: `Gait.strategy` codes of the walk fallback (`STRATEGY_NAMES`).
FROM_WALK, PERIOD_FROM_WALK = 4, 5


def check_strategy(strategy):
    """`(program attempts or None, walk fallback)` of a strategy name.

    **Raises:** `ValueError` for an unknown name.
    """
    if strategy not in STRATEGIES:
        raise ValueError(
            f"unknown strategy {strategy!r}; choose one of {', '.join(STRATEGIES)}"
        )
    return STRATEGIES[strategy]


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


def walk_starts(models, starts, *, period, integrator, batch_size=16):
    """Restarts for Newton from walks of the released walkers.

    `models` one walker or stacked walkers (`(n,)` leaves), `starts` `(n, 3)`.
    Returns `(closest (n, 3), settled (n,), last (n, 3), walked (n,))`: each walk's
    closest return for period `period`, the period of the attractor it settled on
    (`Walk.period`: 0 aperiodic, -1 fell), its last section state and the steps it
    completed.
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
    return closest, np.asarray(w.period).reshape(-1), last, walked


def credit_walk(gait, code, walked):
    """`gait` (one or stacked) with its `strategy` set to `code` and the `walked`
    steps added to its `strides`."""
    strategy = np.broadcast_to(np.asarray(code), np.shape(gait.strategy))
    gait = eqx.tree_at(lambda g: g.strategy, gait, strategy)
    return eqx.tree_at(lambda g: g.strides, gait, np.asarray(gait.strides) + walked)


def walk_fallback(model, x0, opts, program, solve):
    """The walk fallback for one walker (concrete): `(gait, extra)` of the first
    restart that verifies, or `None`.

    `opts` are `prepare`'s `SolveOptions`; `program` the compiled program's
    attempts for the restarts (`"newton"` if `None`); `solve` runs a restart:
    `solve(model, x, period, program)` returns `(Gait, extra)` (`extra`: whatever
    else the caller's program computed). The returned gait's `strategy` and
    `strides` count the walk.
    """
    period, integrator = opts.period, opts.integrator
    program = program or "newton"
    start = np.asarray(model.default_guess()) if x0 is NO_GUESS else np.asarray(x0)
    if not np.all(np.isfinite(start)):
        return None
    closest, settled, last, walked = walk_starts(
        model, start[None], period=period, integrator=integrator
    )
    walked = int(walked[0])
    # The attractor the walk settled on first (what the walker does); then the
    # closest return, for an unstable gait the walk passed on its way.
    k = int(settled[0])
    tries = []
    if k == period:
        tries.append((last[0], period, FROM_WALK))
    elif period == 1 and k > 1:
        tries.append((last[0], k, PERIOD_FROM_WALK))
    tries.append((closest[0], period, FROM_WALK))
    for x, p, code in tries:
        gait, extra = solve(model, x, p, program)
        if bool(gait.ok):
            return credit_walk(gait, code, walked), extra
    return None


def solve_with_strategy(model, x0, opts, strategy, solve):
    """Run `strategy` for one walker: the compiled attempts, then (concrete
    inputs only) the walk fallback. `solve(model, x, period, program)` runs the
    caller's compiled program and returns `(Gait, extra)`; so does this.

    **Raises:** `ValueError` for an unknown strategy, or `"walk"` under tracing.
    """
    program, fallback = check_strategy(strategy)
    traced = is_traced(model, x0)
    if program is None and traced:
        raise ValueError(
            'strategy="walk" needs concrete inputs (it walks on the host); under '
            'jit/vmap use strategy="auto", or sweep() for many walkers'
        )
    out = None if program is None else solve(model, x0, opts.period, program)
    if fallback and not traced and (out is None or not bool(out[0].ok)):
        rescued = walk_fallback(model, x0, opts, program, solve)
        if rescued is not None:
            return rescued
        if out is None:
            # Report why the plain attempt from the start fails.
            out = solve(model, x0, opts.period, "newton")
    return out


@entry_point
def find_gait(
    model,
    guess=None,
    *,
    period: int = 1,
    tol: float = 1e-10,
    max_steps: int = 40,
    integrator: Integrator = Integrator(),
    root_finder: optx.AbstractRootFinder | None = None,
    strategy: str = "auto",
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
    - `integrator`: `jaxwalk.Integrator` options of the continuous phases (its
      `solver` and `stepsize_controller` are diffrax objects).
    - `root_finder`: an optimistix root finder for `P^k(x) - x = 0`; `None` is
      `jaxwalk.DampedNewton(rtol=tol, atol=tol)` (Newton in a trust region that
      also rejects failed strides). With another root finder `tol` still sets the
      verification threshold.
    - `strategy`: `"auto"`: Newton from the guess; if it converges to a root
      that is not a gait, the retries (`_gait.RETRIES`: deflated Newton, which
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
      (`jaxwalk.STRATEGY_NAMES`), `strides` how many stride maps the solve
      evaluated. The walk fallback runs in concrete
      calls; under `jit`/`vmap` the compiled attempts run (`sweep` applies the
      fallback batched).
    - `throw`: raise if no verified gait is found (under your own `jit`/`vmap`:
      equinox's runtime error, raised if any member failed, as diffrax's `throw`);
      with `throw=False` (for `vmap`) the failure is in `Gait.result` and the
      gait's float fields are NaN.

    **Returns:** a `Gait`. Float64 is used inside whatever the global JAX setting.

    **Raises:** `ValueError` for a bad `period`, `guess` or `strategy`;
    `RuntimeError` with the failure's message if `throw=True` and no verified gait
    was found.
    """
    model, x0, opts = prepare(
        model, guess, period, tol, max_steps, integrator, root_finder
    )

    def solve(m, x, p, prog):
        return solve_gait(m, x, replace(opts, period=p), prog), None

    gait, _ = solve_with_strategy(model, x0, opts, strategy, solve)
    if throw:
        gait = raise_if_failed(gait)
    return gait
