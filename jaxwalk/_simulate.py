"""Forward simulation over many steps, with a dense trajectory for plots and films."""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, ArrayLike, Bool, Float

from ._arguments import as_guess, canonical_model
from ._cache import cached
from ._config import entry_point
from ._hybrid import StepRecord, step
from ._integrator import Integrator, check_integrator
from ._misc import nan_where, next_power_of_two, on_host
from ._models import AbstractWalker
from ._results import RESULTS, first_failure
from ._stride import horizontal_speed

__all__ = ["Simulation", "simulate", "to_world"]

POINTS = ("hip", "stance_knee", "swing_knee", "stance_center", "swing_center")


def to_world(xy, slope):
    """Slope-frame points `(..., 2)` to world `(X forward, Y up)`, m."""
    c, s = jnp.cos(slope), jnp.sin(slope)
    x, y = xy[..., 0], xy[..., 1]
    return jnp.stack([x * c + y * s, -x * s + y * c], axis=-1)


class Simulation(eqx.Module):
    """A simulated walk of `N` steps, each of `P` phases sampled at `S` times.

    - `t`: `(N, P, S)` time, s. `q`, `qd`: `(N, P, S, 3)` coordinates (rad) and rates
      (rad/s) `(stance, swing thigh, swing shank)`; a knee-less or locked-knee phase
      repeats the swing angle in the last slot. The legs swap roles every step.
    - `points`: dict of world-frame joint positions `(N, P, S, 2)`, m: `hip`,
      `stance_knee`, `swing_knee`, `stance_center`, `swing_center` (foot arc centres).
    - `steps`: per-step `StepRecord`, `(N, ...)`; `speed`: per-step horizontal speed
      (step length × cos γ / step time), m/s.
    - `alive`: `(N,)` the step completed; `final_state`: section state after the last
      completed step (a `find_gait` guess); `result`: first failure, or successful.
    - Entries after a failure are NaN.
    """

    t: Float[Array, "N P S"]
    q: Float[Array, "N P S 3"]
    qd: Float[Array, "N P S 3"]
    points: dict
    steps: StepRecord
    speed: Float[Array, " N"]
    alive: Bool[Array, " N"]
    final_state: Float[Array, "3"]
    result: RESULTS

    def table(self):
        """Per-step table as a dict of NumPy columns (units in the keys)."""
        s = self.steps
        return {
            "step": np.arange(1, len(np.asarray(self.alive)) + 1),
            "step_time_s": np.asarray(s.step_time),
            "step_length_m": np.asarray(s.step_length),
            "speed_m_per_s": np.asarray(self.speed),
            "swing_clearance_m": np.asarray(s.swing_clearance),
            "swing_clearance_time_s": np.asarray(s.swing_clearance_time),
            "event_times_s": np.asarray(s.event_times),
            "result": [
                RESULTS[
                    jax.tree_util.tree_map(lambda a, i=i: np.asarray(a[i]), s.result)
                ]
                or "ok"
                for i in range(len(np.asarray(self.alive)))
            ],
        }


def _pad3(a):
    return a if a.shape[-1] == 3 else jnp.concatenate([a, a[..., -1:]], axis=-1)


#: `simulate`'s buffers: samples per phase in one of at least 64 (the next power
#: of two), and steps in one of at least `MIN_CELLS // sample buffer` (128 steps
#: at up to 64 samples, a few MB). Simulations whose counts fit the same buffers
#: run one compiled program: the counts are arguments (the loop runs that many
#: steps), and the padding is cut off.
MIN_SAMPLES, MIN_CELLS = 64, 128 * 64


def simulate_capacity(steps, samples):
    """`(step buffer, sample buffer)` of a simulation of `steps` steps sampled
    `samples` times a phase."""
    s = max(MIN_SAMPLES, next_power_of_two(samples))
    return max(next_power_of_two(steps), max(1, MIN_CELLS // s)), s


class _Sample(eqx.Module):
    """One step sampled (`sample` in `_simulate`): times `t`, coordinates `q`,
    rates `qd` and named `points` per phase and sample (NaN where the step failed),
    the step's `record` and whether it is `alive`."""

    t: jax.Array
    q: jax.Array
    qd: jax.Array
    points: dict
    record: StepRecord
    alive: jax.Array


class _Carry(eqx.Module):
    """The simulation loop's state: the section state `x`, the stance foot's
    `position` along the slope (m), the time `t0` (s), whether the walk is still
    `alive`, and the per-step `buffers` (`_Sample`s)."""

    x: jax.Array
    position: jax.Array
    t0: jax.Array
    alive: jax.Array
    buffers: _Sample


@cached("simulate")
@eqx.filter_jit
def _simulate(model, x0, steps, samples, integrator, *, capacity):
    """`steps` steps (a traced count) sampled `samples` times a phase (traced), in
    buffers of `capacity = (steps, samples)`; entries past the counts are padding."""
    n_phases = model.n_phases
    cap_steps, cap_samples = capacity
    # `linspace(0, 1, samples)`, then the end repeated to fill the buffer.
    u = jnp.minimum(jnp.arange(cap_samples, dtype=x0.dtype) / (samples - 1), 1.0)

    def sample(x, position, t0, alive):
        record, sols = step(model, x, integrator, dense=True)
        ok = alive & (record.result == RESULTS.successful)
        q0 = model.state_from_section(x)[0]
        anchor = model.points(0, q0)["stance_center"][0]
        ts, qs, qds, pts = [], [], [], {k: [] for k in POINTS}
        start = jnp.asarray(0.0)
        for phase in range(n_phases):
            sol = sols[phase]
            end = record.event_times[phase]
            local = u * (end - start)
            ys = jax.vmap(sol.evaluate)(local)
            n = ys.shape[-1] // 2
            q, qd = ys[:, :n], ys[:, n:]
            p = jax.vmap(lambda qq, ph=phase: model.points(ph, qq))(q)
            for k in POINTS:
                xy = p[k] + jnp.stack([position - anchor, 0.0])
                pts[k].append(to_world(xy, model.slope))
            ts.append(t0 + start + local)
            qs.append(_pad3(q))
            qds.append(_pad3(qd))
            start = end
        t, q, qd, points = nan_where(
            ok,
            (
                jnp.stack(ts),
                jnp.stack(qs),
                jnp.stack(qds),
                {k: jnp.stack(v) for k, v in pts.items()},
            ),
        )
        return _Sample(t=t, q=q, qd=qd, points=points, record=record, alive=ok)

    def body(i, c):
        out = sample(c.x, c.position, c.t0, c.alive)
        record, ok = out.record, out.alive
        return _Carry(
            x=jnp.where(ok, record.section, c.x),
            position=jnp.where(ok, c.position + record.step_length, c.position),
            t0=jnp.where(ok, c.t0 + record.step_time, c.t0),
            alive=ok,
            buffers=jax.tree_util.tree_map(lambda b, v: b.at[i].set(v), c.buffers, out),
        )

    zero = jnp.asarray(0.0)
    shapes = jax.eval_shape(lambda: sample(x0, zero, zero, jnp.asarray(True)))
    # Padding steps are not alive (the `alive` buffer starts all False).
    buffers = jax.tree_util.tree_map(
        lambda a: jnp.zeros((cap_steps, *a.shape), a.dtype), shapes
    )
    init = _Carry(
        x=x0, position=zero, t0=zero, alive=jnp.asarray(True), buffers=buffers
    )
    end = jax.lax.fori_loop(0, steps, body, init)
    x_end, buf = end.x, end.buffers
    t, q, qd, pts, records, alive = (
        buf.t,
        buf.q,
        buf.qd,
        buf.points,
        buf.record,
        buf.alive,
    )
    speed = nan_where(
        alive, horizontal_speed(model, records.step_length, records.step_time)
    )
    # The first real step that failed (padding counts as fine).
    padding = jnp.arange(cap_steps) >= steps
    result = first_failure(records.result, alive | padding)
    return Simulation(
        t=t,
        q=q,
        qd=qd,
        points=pts,
        steps=records,
        speed=speed,
        alive=alive,
        final_state=x_end,
        result=result,
    )


def _trim(sim, steps, samples):
    """The simulation without its buffers' padding: `steps` steps, `samples` samples."""

    def cut(a, dense):
        a = on_host(a)  # (eager slices of each would compile one program each)
        return a[:steps, :, :samples] if dense else a[:steps]

    dense = (sim.t, sim.q, sim.qd, sim.points)
    per_step = (sim.steps, sim.speed, sim.alive)
    dense = jax.tree_util.tree_map(lambda a: cut(a, True), dense)
    per_step = jax.tree_util.tree_map(lambda a: cut(a, False), per_step)
    t, q, qd, points = dense
    records, speed, alive = per_step
    return Simulation(
        t=t,
        q=q,
        qd=qd,
        points=points,
        steps=records,
        speed=speed,
        alive=alive,
        final_state=sim.final_state,
        result=sim.result,
    )


@entry_point
def simulate(
    model: AbstractWalker,
    # A Gait is accepted by its `state` (duck typing): the gait layer sits above.
    state: "Float[ArrayLike, ' 3'] | Gait | Simulation | None" = None,  # noqa: F821
    *,
    steps: int = 10,
    samples: int = 40,
    integrator: Integrator = Integrator(),
) -> Simulation:
    """Simulate `steps` steps from a section state, with a dense trajectory.

    **Arguments:**

    - `model`: a walker.
    - `state`: section state `(q1, q̇1, q̇2)` just after a heel strike (rad, rad/s),
      a [`Gait`][jaxwalk.Gait], or `None` for `model.default_guess()`.
    - `steps`: number of steps; `samples`: points per phase in the trajectory.
    - `integrator`: [`Integrator`][jaxwalk.Integrator] options.

    **Returns:** a [`Simulation`][jaxwalk.Simulation] (trajectory, world-frame joints, per-step table). It
    never raises for a fall: the fall is in `result` and `alive`.
    """
    if not isinstance(steps, int | np.integer) or steps < 1:
        raise ValueError(f"steps must be a positive integer, got {steps!r}")
    if not isinstance(samples, int | np.integer) or samples < 2:
        raise ValueError(f"samples must be an integer >= 2, got {samples!r}")
    check_integrator(integrator)
    model = canonical_model(model)
    x0 = as_guess(model, state)
    steps, samples = int(steps), int(samples)
    sim = _simulate(
        model,
        x0,
        np.int32(steps),
        np.int32(samples),
        integrator,
        capacity=simulate_capacity(steps, samples),
    )
    return _trim(sim, steps, samples)
