"""Long walks: what a released walker actually does (falls, settles on a period-k
gait, or wanders on an aperiodic attractor), and its long-run speed."""

import itertools

import equinox as eqx
import jax
import jax.numpy as jnp
import jax.tree_util as jtu
import numpy as np
from jaxtyping import Array, ArrayLike, Bool, Float, Int

from ._arguments import as_guess, canonical_model
from ._batch import progress_bar, run_chunked, stack_models
from ._cache import cached
from ._config import entry_point
from ._hybrid import step
from ._integrator import WALKING, Integrator, check_integrator
from ._misc import nan_where, next_power_of_two, on_host
from ._models._abstract import AbstractWalker
from ._results import RESULTS
from ._stride import horizontal_speed

__all__ = [
    "LYAPUNOV_BATCHES",
    "RELEASE",
    "Walk",
    "lyapunov_exponent",
    "release_state",
    "walk",
]

#: Relative displacement of a gait state that a walk is released from. Far above
#: the fixed point's accuracy (~1e-10), so a walk from it shows whether the gait
#: attracts (an unstable gait's error grows ~|λ|^n and leaves within tens of
#: steps); far below the size of the basins measured (~1e-2), so a stable gait
#: is never knocked out of its own basin.
RELEASE = 1e-4


def release_state(
    # A Gait is accepted by its `state` (duck typing): the gait layer sits above.
    state: "Float[ArrayLike, '*batch 3'] | Gait",  # noqa: F821
    perturbation: float = RELEASE,
) -> Float[np.ndarray, "*batch 3"]:
    """A section state (or stacked states, `(..., 3)`) displaced from `state` by the
    relative `perturbation` in every component: where to release a walker to watch
    a gait attract or repel. Accepts a `Gait`. Returns a NumPy array."""
    state = getattr(state, "state", state)
    return np.asarray(state) * (1 + perturbation)


class Walk(eqx.Module):
    """`N` steps from a start, and what the walker settled into.

    Per step (NaN after a fall): `sections` `(N, 3)` section state after each heel
    strike (rad, rad/s); `step_time` (s), `step_length` (m, along the slope),
    `speed` (m/s, horizontal). `alive` `(N,)`: the step completed.

    Summary (over the *kept* steps, after `transient`):

    - `steps_walked`: completed steps before a fall (`N` if none).
    - `fell`: the walker fell (or its gait became non-physical) within `N` steps.
    - `period`: `k >= 1` if the kept section states repeat with period `k` to
      `tol`; `0` if they never do (aperiodic: chaotic, quasi-periodic, or still
      converging slowly); `-1` if the walker fell.
    - `mean_speed`: horizontal distance / time over the kept steps, m/s (NaN if the
      walker fell).
    - `result`: the first step's failure code, or successful.

    With `walk(..., lyapunov=True)` (else `None`):

    - `stretch` `(N,)`: each step's log stretch `ln |J_n v_n|` of a unit tangent
      vector carried along the walk (`J_n` the step map's autodiff Jacobian at step
      `n`, `v_{n+1} = J_n v_n / |J_n v_n|`).
    - `lyapunov`: the largest Lyapunov exponent, the mean stretch over the kept
      steps, per step (nats; divide by the mean step time for per second). On a
      stable period-1 gait it is `ln ρ` (ρ the spectral radius); positive on a
      chaotic attractor.
    - `lyapunov_band`: half-width of its 95 % confidence interval, from the means
      of 10 consecutive batches of the kept steps (Student's t; the stretches are
      correlated over a few steps, the batch means much less).

    Batched walks have a leading batch dimension on every field; `kind()` describes
    each in words.
    """

    sections: Float[Array, "*batch N 3"]
    step_time: Float[Array, "*batch N"]
    step_length: Float[Array, "*batch N"]
    speed: Float[Array, "*batch N"]
    alive: Bool[Array, "*batch N"]
    steps_walked: Int[Array, "*batch"]
    fell: Bool[Array, "*batch"]
    period: Int[Array, "*batch"]
    mean_speed: Float[Array, "*batch"]
    result: RESULTS
    transient: int = eqx.field(static=True)
    tol: float = eqx.field(static=True)
    stretch: Float[Array, "*batch N"] | None = None
    lyapunov: np.ndarray | None = None
    lyapunov_band: np.ndarray | None = None

    def kind(self):
        """What the walker does, in words (a list for a batched walk). An aperiodic
        walk with a Lyapunov exponent is chaotic (the exponent's band above 0),
        converging slowly (below 0) or quasi-periodic (the band holds 0)."""
        period = np.asarray(self.period)
        walked = np.asarray(self.steps_walked)
        lam = np.full(period.shape, np.nan) if self.lyapunov is None else self.lyapunov
        band = (
            np.full(period.shape, np.nan)
            if self.lyapunov is None
            else (self.lyapunov_band)
        )
        if period.ndim:
            return [
                _kind(int(p), int(w), float(x), float(b))
                for p, w, x, b in zip(period, walked, lam, band, strict=True)
            ]
        return _kind(int(period), int(walked), float(lam), float(band))

    def __str__(self):
        try:
            if np.ndim(self.period):
                return f"Walk (batch of {np.shape(self.period)[0]}): {self.kind()}"
            lines = [
                f"Walk of {self.sections.shape[0]} steps (transient {self.transient}): "
                f"{self.kind()}",
                f"  mean speed (kept steps)  {float(self.mean_speed):.6f} m/s",
            ]
            if not bool(self.fell):
                st = np.asarray(self.step_time)[self.transient :]
                lines.append(
                    f"  step time on attractor   {st.min():.6f} - {st.max():.6f} s"
                )
                if self.lyapunov is not None:
                    lam, band = float(self.lyapunov), float(self.lyapunov_band)
                    lines.append(
                        f"  Lyapunov exponent        {lam:+.4f} ± {band:.4f} per step "
                        f"({lam / st.mean():+.4f} per s)"
                    )
            return "\n".join(lines)
        except Exception:
            return eqx.Module.__repr__(self)


def _kind(period, walked, lam=np.nan, band=np.nan):
    if period < 0 and walked == 0:
        return "no step completed (see result)"
    if period < 0:
        return f"fell after {walked} steps"
    if period == 0:
        if not np.isfinite(lam):
            return "aperiodic (no period up to the limit)"
        exponent = f"largest Lyapunov exponent {lam:+.4f} ± {band:.4f} per step"
        if lam - band > 0:
            return f"chaotic ({exponent})"
        if lam + band < 0:
            return f"converging slowly, aperiodic so far ({exponent})"
        return f"quasi-periodic ({exponent})"
    return f"period-{period}"


#: Batches of the kept steps for the Lyapunov exponent's confidence band.
LYAPUNOV_BATCHES = 10


def lyapunov_exponent(stretch, transient):
    """`(exponent, 95 % half-width)` per step from the per-step log stretches `(...,
    N)`: their mean over the kept steps, and Student's t times the standard error
    of `LYAPUNOV_BATCHES` batch means. NaN where a stretch is NaN (a fall)."""
    from scipy import stats

    kept = np.asarray(stretch)[..., transient:]
    n = kept.shape[-1] // LYAPUNOV_BATCHES * LYAPUNOV_BATCHES
    means = (
        kept[..., kept.shape[-1] - n :]
        .reshape(*kept.shape[:-1], LYAPUNOV_BATCHES, -1)
        .mean(axis=-1)
    )
    se = means.std(axis=-1, ddof=1) / np.sqrt(LYAPUNOV_BATCHES)
    return kept.mean(axis=-1), stats.t.ppf(0.975, LYAPUNOV_BATCHES - 1) * se


# Progress bars of the walks running now, by id. A walk with a visible bar passes
# its id into the compiled scan as an argument (so one program serves every bar,
# and walks in several threads each report to their own); the callback looks it up.
_METERS: dict = {}
_METER_IDS = itertools.count()


def _tick(meter):
    bar = _METERS.get(int(meter))
    if bar is not None:
        bar.update(1)


#: Walks of up to this many steps share one compiled program; a longer walk gets a
#: buffer of the next power of two (`walk_capacity`). The number of steps, the
#: transient, the longest period and the tolerance are arguments of the program,
#: not part of it, so walks of 6 and 500 steps (or 600 and 1000: a 1024-step buffer)
#: run one program (a new one costs tens of seconds to trace and compile; a step,
#: a millisecond). The loop runs `steps` steps whatever the buffer, so a larger
#: buffer costs memory only (512 steps: 512 × 7 floats a walker).
MIN_CAPACITY = 512


class _Stretch(eqx.Module):
    """A step's action on the tangent vector: the renormalised `direction` and
    the `log` of its stretch."""

    direction: jax.Array
    log: jax.Array


class _WalkCarry(eqx.Module):
    """The walk loop's state: the section state `x`, the tangent vector `v`,
    whether the walk is still `alive`, the first `failure` (`RESULTS`), and the
    per-step `buffers` (sections, step times, step lengths, alive, stretches)."""

    x: jax.Array
    v: jax.Array
    alive: jax.Array
    failure: RESULTS
    buffers: tuple


def walk_capacity(steps):
    """The step buffer of a walk of `steps` steps: `MIN_CAPACITY` or the next power
    of two above it."""
    return max(MIN_CAPACITY, next_power_of_two(steps))


def _walk_one(
    model,
    x0,
    steps,
    transient,
    max_period,
    tol,
    integrator,
    meter=None,
    tangent=False,
    *,
    capacity,
):
    """`steps` steps from `x0` (a traced count: the loop runs that many), recorded in
    buffers of `capacity` steps; entries from `steps` on are padding (not alive)."""

    def advance(x, v):
        # One step: the new state (and, when `tangent`, the renormalised tangent
        # vector and its log stretch: the step map's Jacobian applied to `v`,
        # forward mode through the events).
        if not tangent:
            record, _ = step(model, x, integrator)
            return record, None
        (record, _), (moved, _) = jax.jvp(
            lambda y: step(model, y, integrator), (x,), (v,)
        )
        norm = jnp.linalg.norm(moved.section)
        return record, _Stretch(direction=moved.section / norm, log=jnp.log(norm))

    def body(i, c):
        if meter is not None:
            jax.debug.callback(_tick, meter)
        record, stretch = advance(c.x, c.v)
        ok = c.alive & (record.result == RESULTS.successful)
        new = (record.section, record.step_time, record.step_length, ok)
        v = c.v
        if tangent:
            new = (*new, stretch.log)
            v = jnp.where(ok, stretch.direction, v)
        buffers = tuple(b.at[i].set(n) for b, n in zip(c.buffers, new, strict=True))
        return _WalkCarry(
            x=jnp.where(ok, record.section, c.x),
            v=v,
            alive=ok,
            # The first step that fails gives the walk's result.
            failure=RESULTS.where(c.alive & ~ok, record.result, c.failure),
            buffers=buffers,
        )

    n = x0.shape[0]
    buffers = (
        jnp.zeros((capacity, n), x0.dtype),
        jnp.zeros(capacity, x0.dtype),
        jnp.zeros(capacity, x0.dtype),
        jnp.zeros(capacity, bool),
    )
    if tangent:
        buffers = (*buffers, jnp.zeros(capacity, x0.dtype))
    v0 = jnp.ones_like(x0) / jnp.sqrt(n)
    start = _WalkCarry(
        x=x0, v=v0, alive=jnp.asarray(True), failure=RESULTS.successful, buffers=buffers
    )
    end = jax.lax.fori_loop(0, steps, body, start)
    result, buffers = end.failure, end.buffers
    sections, step_time, step_length, alive = buffers[:4]
    sections, step_time, step_length = nan_where(
        alive, (sections, step_time, step_length)
    )
    extra = dict(stretch=nan_where(alive, buffers[4])) if tangent else {}
    speed = horizontal_speed(model, step_length, step_time)
    walked = jnp.sum(alive)
    fell = walked < steps
    # The kept steps, `transient <= i < steps`: a NaN among them (a fall) makes the
    # scale NaN and no period repeat, as for any fall.
    index = jnp.arange(capacity)
    kept = (index >= transient) & (index < steps)
    top = jnp.max(jnp.where(kept[:, None], jnp.abs(sections), 0.0), axis=0)
    scale = tol * (1.0 + top)

    def shortest(j, period):
        # k = max_period, ..., 1 (a traced count): the shortest repeating k wins.
        k = max_period - j
        pairs = (index >= transient + k) & (index < steps)
        close = jnp.abs(sections - jnp.roll(sections, k, axis=0)) <= scale
        repeats = jnp.all(jnp.where(pairs[:, None], close, True))
        return jnp.where(repeats, k, period)

    period = jax.lax.fori_loop(0, max_period, shortest, jnp.asarray(0))
    period = jnp.where(fell, -1, period)
    kt = jnp.sum(jnp.where(kept, step_time, 0.0))
    kl = jnp.sum(jnp.where(kept, step_length, 0.0))
    mean_speed = nan_where(~fell, horizontal_speed(model, kl, kt))
    return dict(
        **extra,
        sections=sections,
        step_time=step_time,
        step_length=step_length,
        speed=speed,
        alive=alive,
        steps_walked=walked,
        fell=fell,
        period=period,
        mean_speed=mean_speed,
        result=result,
    )


_walk_single = eqx.filter_jit(_walk_one)
# Without the progress callback (a host callback cannot be stored), from the cache.
_walk_quiet = cached("walk")(_walk_single)


@cached("walk-batch")
@eqx.filter_jit
def _walk_batch(models, x0s, *args, capacity):
    """`_walk_one` over a batch: `args` are `(steps, transient, max_period, tol,
    integrator, tangent)`, with no progress meter."""
    *walk, tangent = args
    return jax.vmap(
        lambda m, x: _walk_one(m, x, *walk, None, tangent, capacity=capacity)
    )(models, x0s)


def _batched_models(model):
    """`(stacked model, n)` for a list of walkers or a walker with `(n,)` leaves;
    `(model, None)` for a single walker."""
    if isinstance(model, list | tuple):
        models = [canonical_model(m) for m in model]
        if not models:
            raise ValueError("walk needs at least one model")
        return stack_models(models), len(models)
    model = canonical_model(model)
    shapes = {np.shape(x) for x in jtu.tree_leaves(model)}
    if shapes == {()}:
        return model, None
    if len(shapes) != 1 or len(next(iter(shapes))) != 1:
        raise ValueError(
            "a batched walker needs every field of the same shape (n,); got "
            f"{sorted(shapes)}"
        )
    return model, next(iter(shapes))[0]


@entry_point
def walk(
    model: AbstractWalker,
    # A Gait is accepted by its `state` (duck typing): the gait layer sits above.
    state: "Float[ArrayLike, '*batch 3'] | Gait | None" = None,  # noqa: F821
    *,
    steps: int = 500,
    transient: int | None = None,
    max_period: int = 8,
    tol: float = 1e-7,
    batch_size: int = 16,
    integrator: Integrator = WALKING,
    lyapunov: bool = False,
    progress: bool | None = False,
) -> Walk:
    """Release the walker and let it walk `steps` steps; classify where it goes.

    This is the paper's own method (simulate, then read the speed off the settled
    walk), batched: `model` may be one walker, a list of walkers or a walker with
    `(n,)` fields, and `state` one section state `(3,)` (or a `Gait`) or `(n, 3)`
    starts; every combination broadcasts to a batch of `n`.

    **Arguments:**

    - `state`: section state `(q1, q̇1, q̇2)` just after heel strike (rad, rad/s);
      `None` uses the model's default guess.
    - `steps`: steps to walk; `transient`: steps discarded before classifying
      (default `steps // 2`).
    - `max_period`: longest period looked for; `tol`: relative tolerance on section
      states for "repeats" (1e-7 ≫ the ~1e-8 integration error, ≪ any real motion).
    - `integrator`: default [`WALKING`][jaxwalk.WALKING] (Tsit5 at 1e-9: twice as fast as
      `Integrator()`, its attractors within ~1e-8 of `find_gait`'s); pass
      `Integrator()` to walk on exactly the stride map `find_gait` solves.
    - `lyapunov`: also carry a tangent vector along the walk (forward mode through
      every step, about twice the cost) for the largest Lyapunov exponent and its
      confidence band (`Walk.lyapunov`); an aperiodic walk is then told apart as
      chaotic, quasi-periodic or converging slowly (`Walk.kind`).
    - `batch_size`: walks per compiled batch; `progress`: a progress bar, by step
      for one walker, by walker for a batch (`None`: only on a terminal).

    **Returns:** a [`Walk`][jaxwalk.Walk] (batched if the inputs were).
    """
    check_integrator(integrator)
    for name, v, lo in (("steps", steps, 2), ("max_period", max_period, 1)):
        if not isinstance(v, int | np.integer) or v < lo:
            raise ValueError(f"{name} must be an integer >= {lo}, got {v!r}")
    transient = steps // 2 if transient is None else transient
    if not isinstance(transient, int | np.integer) or not 0 <= transient < steps:
        raise ValueError(
            f"transient must be an integer in [0, steps), got {transient!r}"
        )
    if steps - transient <= 2 * max_period:
        raise ValueError(
            f"keep more than 2 x max_period = {2 * max_period} steps after the "
            f"transient to classify a period; got {steps - transient}."
        )
    if lyapunov and steps - transient < 2 * LYAPUNOV_BATCHES:
        raise ValueError(
            f"the Lyapunov exponent's band needs at least {2 * LYAPUNOV_BATCHES} "
            f"steps after the transient; got {steps - transient}."
        )
    stacked, n = _batched_models(model)
    if state is not None and not isinstance(state, AbstractWalker):
        arr = getattr(state, "state", state)
        arr = np.asarray(arr, dtype=np.float64)
        if arr.ndim == 2:
            if arr.shape[1] != 3 or (n is not None and arr.shape[0] != n):
                raise ValueError(
                    f"states must have shape (n, 3) matching the models; got {arr.shape}"
                )
            n = arr.shape[0] if n is None else n
    # The counts and the tolerance enter the program as arrays (one program for
    # every walk up to `walk_capacity(steps)` steps).
    args = (
        np.int32(steps),
        np.int32(transient),
        np.int32(max_period),
        np.float64(tol),
        integrator,
    )
    capacity = walk_capacity(steps)
    if n is None:
        x0 = as_guess(stacked, state)
        bar = progress_bar(progress, steps, desc="walk", unit="step")
        # Only a visible bar compiles the walk with a per-step host callback.
        meter = None
        if bar is not None and not bar.disable:
            meter = next(_METER_IDS)
            _METERS[meter] = bar
        try:
            if meter is None:
                out = _walk_quiet(
                    stacked, x0, *args, None, bool(lyapunov), capacity=capacity
                )
            else:
                out = _walk_single(
                    stacked,
                    x0,
                    *args,
                    np.int32(meter),
                    bool(lyapunov),
                    capacity=capacity,
                )
            jax.block_until_ready(out)
        finally:
            _METERS.pop(meter, None)
            if bar is not None:
                bar.close()
        return _walk_result(out, steps, transient, tol)
    if (
        n is not None
        and not isinstance(model, list | tuple)
        and np.ndim(jtu.tree_leaves(stacked)[0]) == 0
    ):
        stacked = jtu.tree_map(lambda a: np.repeat(np.asarray(a)[None], n, 0), stacked)
    x0s = _states(stacked, state, n)
    bar = progress_bar(progress, n, desc="walk", unit="walker")
    try:
        out = run_chunked(
            lambda m, x: _walk_batch(m, x, *args, bool(lyapunov), capacity=capacity),
            (stacked, x0s),
            n,
            batch_size=batch_size,
            progress=bar,
        )
    finally:
        if bar is not None:
            bar.close()
    return _walk_result(out, steps, transient, tol)


#: The `Walk` fields with a step axis (the last axis but for `sections`).
_PER_STEP = ("sections", "step_time", "step_length", "speed", "alive", "stretch")


def _walk_result(out, steps, transient, tol):
    # The buffers hold `walk_capacity(steps)` steps: keep the `steps` walked.
    out = dict(out)
    for name in _PER_STEP:
        if name in out:
            a = on_host(out[name])
            out[name] = a[..., :steps, :] if name == "sections" else a[..., :steps]
    if "stretch" in out:
        lam, band = lyapunov_exponent(out["stretch"], transient)
        out = dict(out, lyapunov=lam, lyapunov_band=band)
    return Walk(**out, transient=int(transient), tol=float(tol))


def _states(stacked, state, n):
    if state is None:
        return np.stack(
            [
                np.asarray(jtu.tree_map(lambda a, i=i: a[i], stacked).default_guess())
                for i in range(n)
            ]
        )
    arr = np.asarray(getattr(state, "state", state), dtype=np.float64)
    if arr.shape == (3,):
        return np.repeat(arr[None], n, 0)
    return arr
