"""One step of the hybrid system: continuous phases with diffrax events, then impacts."""

from collections.abc import Callable

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import jax.tree_util as jtu

from ._event import EventNewton
from ._mechanics import (
    accelerations,
    energy,
    energy_weights,
    impact,
    kinetic_energy,
)
from ._results import RESULTS

__all__ = [
    "StepRecord",
    "ground_reaction",
    "section_to_state",
    "step",
]


class StepRecord(eqx.Module):
    """What happened in one step (one stride of one leg). SI units (model units for
    `SimplestWalker`); batched records carry leading axes.

    - `section`: section state `(q1, q̇1, q̇2)` after the step's heel strike, rad and
      rad/s. `step_time`: s. `step_length`: along the slope between successive foot
      contacts, m.
    - `event_times` `(n_phases,)`: the time of each phase's ending impact (knee
      lock, heel strike) from the step's start, s.
    - `impact_losses` `(n_phases,)`: kinetic-energy change at each impact, J
      (negative: plastic impacts lose energy). `energy_drift`: the change of total
      energy over the continuous phases, J (zero up to the integrator's error).
    - `heel_clearance`: swing foot centre height minus the foot radius at heel strike,
      m; `knee_clearance`: the same at knee lock, m (+inf: no knee lock).
    - `contact_angle`: the largest |stance angle| over the step, rad (the foot arc
      rolled on). `min_hip_height`: the lowest hip height above the slope, m.
    - `swing_clearance`: the swing foot's lowest mid-swing height above the slope, m
      (the lowest local minimum between lift-off and heel strike; +inf if none;
      negative: it passes through the ground), and `swing_clearance_time`, when,
      s from the step's start (NaN if none).
    - `result`: the step's `RESULTS` code.
    """

    section: jax.Array
    step_time: jax.Array
    step_length: jax.Array
    event_times: jax.Array
    impact_losses: jax.Array
    energy_drift: jax.Array
    heel_clearance: jax.Array
    knee_clearance: jax.Array
    contact_angle: jax.Array
    min_hip_height: jax.Array
    swing_clearance: jax.Array
    swing_clearance_time: jax.Array
    result: RESULTS


#: Relative tolerance of the trailing foot's "not into the ground" check after an
#: impact (times the leg length and the rate scale): the event locates impacts to
#: `event_tol` = 1e-13 in time, so velocities are resolved to ~1e-10; 1e-9 leaves
#: a margin above that round-off without admitting a real penetration.
_CONTACT_TOL = 1e-9


def section_to_state(model, x):
    """Full phase-0 state `(q, q̇)` from a section state `x = (q1, q̇1, q̇2)`
    (`AbstractWalker.state_from_section`)."""
    return model.state_from_section(x)


def _vector_field(model, phase, n):
    def vf(t, y, args):
        q, qd = y[:n], y[n:]
        return jnp.concatenate([qd, accelerations(model, phase, q, qd)])

    return vf


def lowest_foot_point(center, knee, radius, cos_arc, sin_arc):
    """Height above the slope of the lowest point of a foot: the arc `± arc` of the
    circle of `radius` about `center`, centred on the shank's axis (from `knee`
    through `center`), slope frame, m. `cos_arc`, `sin_arc`: of the arc's half-angle.

    With `u` the unit axis, the shank is `θ` from the slope normal, `cos θ = -u_y`,
    `|sin θ| = |u_x|`. Within the arc (`cos θ >= cos arc`) the circle's bottom is on
    the foot: `center_y - r`; beyond it, the arc's end nearest the ground:
    `center_y - r cos(|θ| - arc)`."""
    axis = center - knee
    u = axis / jnp.sqrt(jnp.sum(axis * axis))
    cos_theta = -u[1]
    reach = jnp.where(
        cos_theta >= cos_arc, 1.0, cos_theta * cos_arc + jnp.abs(u[0]) * sin_arc
    )
    return center[1] - radius * reach


def _swing_foot(model, phase, q, qd, cos_arc, sin_arc):
    """The swing foot's lowest point `(height, rate)`, m and m/s (`lowest_foot_point`)."""

    def height(s):
        pts = model.points(phase, s)
        return lowest_foot_point(
            pts["swing_center"], pts["swing_knee"], model.foot_radius, cos_arc, sin_arc
        )

    return jax.jvp(height, (q,), (qd,))


def hermite_min(t0, c0, d0, t1, c1, d1):
    """The minimum of a height over `[t0, t1]` where its rate turns from negative
    (`d0 < 0`) to non-negative (`d1 >= 0`), from the cubic Hermite interpolant of
    the ends' heights `c` and rates `d`: `(value, time)`; `(+inf, NaN)` where the rate
    does not turn (elementwise).

    On an adaptive solver's accepted steps the interpolant is accurate to `O(h⁴)`:
    ~3e-7 m on the GB/T walker's mid-swing dip with Dopri8 at 1e-11
    (tests/test_scuff.py checks it against a dense trajectory)."""
    h = t1 - t0
    cand = jnp.isfinite(t1) & (h > 0) & (d0 < 0) & (d1 >= 0)
    # Harmless values where there is no minimum, so neither the value nor its
    # derivative is NaN there.
    h = jnp.where(cand, h, 1.0)
    c0, c1 = jnp.where(cand, c0, 0.0), jnp.where(cand, c1, 0.0)
    d0, d1 = jnp.where(cand, d0, -1.0), jnp.where(cand, d1, 1.0)
    # p(s) = c0 + a1 s + a2 s² + a3 s³ on s in [0, 1]; p'(0) = a1 < 0 <= p'(1), so p'
    # has one root in (0, 1]: the stable form of the quadratic's root.
    a1 = h * d0
    a2 = 3 * (c1 - c0) - h * (2 * d0 + d1)
    a3 = 2 * (c0 - c1) + h * (d0 + d1)
    disc = jnp.maximum(4 * a2 * a2 - 12 * a3 * a1, 1e-300)
    s = jnp.clip(2 * a1 / (-2 * a2 - jnp.sqrt(disc)), 0.0, 1.0)
    value = jnp.where(cand, c0 + s * (a1 + s * (a2 + s * a3)), jnp.inf)
    return value, jnp.where(cand, t0 + s * h, jnp.nan)


def _lower(a, b):
    """The lower of two `(value, time)` minima."""
    first = a[0] <= b[0]
    return jnp.where(first, a[0], b[0]), jnp.where(first, a[1], b[1])


class _LowestPoint(diffrax.AbstractWrappedSolver):
    """`solver`, also finding the lowest minimum of `height(y) -> (c, ċ)` over its
    accepted steps. Its state: `(solver's state, track)`, the track the accepted
    step (`(t, c, ċ)` at both ends) whose rate turns from falling to rising and
    whose lower end is the lowest so far, and the last accepted step's start. The
    last step is still open when the solve ends (an event cuts it): `close` ends it
    at the solution's end and minimises the bracket's cubic (`hermite_min`). With
    `lift_off`, the foot rises at `t = 0` whatever the round-off in its rate (a
    swing starts at the ground: its first step is the lift-off, not a dip).

    Saving the heights at every step (`SaveAt(steps=True)`, a `max_steps` buffer
    through the loop) or minimising a cubic at every step costs far more on a long
    walk; this bracket costs one kinematics evaluation and a few selects per step,
    and nothing where the clearance is not used (XLA removes it). (Of two dips whose lowest samples differ by less than the
    interpolation's error, ~1e-7 m, it may report the other.)"""

    solver: diffrax.AbstractSolver
    height: Callable
    lift_off: bool = eqx.field(static=True)

    def __init__(self, solver, height, lift_off):
        # `ForwardMode` gives a Runge-Kutta solver `scan_kind="lax"` (for forward-mode
        # autodiff); the wrapper forwards isinstance checks, so it does that here.
        if getattr(solver, "scan_kind", "") is None:
            solver = eqx.tree_at(
                lambda s: s.scan_kind, solver, "lax", is_leaf=lambda x: x is None
            )
        self.solver, self.height, self.lift_off = solver, height, lift_off

    @property
    def scan_kind(self):
        return getattr(self.solver, "scan_kind", None)

    @property
    def term_structure(self):
        return self.solver.term_structure

    @property
    def interpolation_cls(self):  # pyright: ignore
        return self.solver.interpolation_cls

    @property
    def term_compatible_contr_kwargs(self):
        return self.solver.term_compatible_contr_kwargs

    def order(self, terms):
        return self.solver.order(terms)

    def strong_order(self, terms):
        return self.solver.strong_order(terms)

    def error_order(self, terms):
        return self.solver.error_order(terms)

    # The tracking state is one array (a few scalar leaves cost a select each per
    # step attempt, more than the arithmetic): `[bracket (t0, c0, ċ0,
    # t1, c1, ċ1), the bracket's lower end, last start (t, c, ċ)]`.
    def _start(self, t, y):
        c, cd = self.height(y)
        if self.lift_off:
            # At the lift-off the foot leaves the ground: rising, whatever the
            # round-off in its rate says.
            cd = jnp.where(t > 0, cd, jnp.maximum(cd, 0.0))
        return jnp.stack([jnp.asarray(t, c.dtype), c, cd])

    def init(self, terms, t0, t1, y0, args):
        start = self._start(t0, y0)
        inf = jnp.full(1, jnp.inf, start.dtype)
        track = jnp.concatenate([start, start, inf, start])
        return self.solver.init(terms, t0, t1, y0, args), track

    def step(self, terms, t0, t1, y0, args, solver_state, made_jump):
        state, track = solver_state
        y1, y_error, dense_info, state, result = self.solver.step(
            terms, t0, t1, y0, args, state, made_jump
        )
        # The previous accepted step `[last t, t0]` is complete now.
        track = self._add(track, self._start(t0, y0))
        return y1, y_error, dense_info, (state, track), result

    @staticmethod
    def _add(track, b):
        a = track[7:]
        low = jnp.minimum(a[1], b[1])
        lower = (b[0] > a[0]) & (a[2] < 0) & (b[2] >= 0) & (low < track[6])
        kept = jnp.where(lower, jnp.concatenate([a, b, low[None]]), track[:7])
        return jnp.concatenate([kept, b])

    def close(self, solver_state, t_end, y_end):
        """The lowest `(value, time)` over the whole solve, ending at `(t_end, y_end)`;
        `(+inf, NaN)` if the height has no minimum in it."""
        track = self._add(solver_state[1], self._start(t_end, y_end))
        return hermite_min(*track[:6])

    def func(self, terms, t0, y0, args):
        return self.solver.func(terms, t0, y0, args)


class _PhaseEnd(eqx.Module):
    """A continuous phase at its event: the duration `t` (s), the coordinates `q`
    and rates `qd` there, its `RESULTS` code, the diffrax `solution`, and `lowest`,
    the swing foot's lowest mid-swing `(height, time)` in it."""

    t: jax.Array
    q: jax.Array
    qd: jax.Array
    result: RESULTS
    solution: diffrax.Solution | None
    lowest: tuple


def _phase_event(model, phase, n, opts):
    """The phase's `diffrax.Event`: its guard's down-crossing, or the stance leg
    lying flat."""

    # diffrax calls a condition by keyword: `y` is the solver's state, a tuple
    # `(y, ẏ)` in the augmented solve.
    def main(t, y, args, **kwargs):
        y = y[0] if isinstance(y, tuple) else y
        return model.guard(phase, y[:n], y[n:])

    def fell(t, y, args, **kwargs):
        # The stance leg parallel to the slope: the walker lies on the ground.
        y = y[0] if isinstance(y, tuple) else y
        return jnp.cos(y[0])

    return diffrax.Event(
        (main, fell),
        root_finder=EventNewton(rtol=opts.event_tol, atol=opts.event_tol),
        direction=(model.guard_direction(phase), False),
    )


def _phase_result(model, phase, sol):
    """The phase's `RESULTS` code from its diffrax solution."""
    hit, fall = sol.event_mask
    sol_result = RESULTS.promote(sol.result)
    plan = model.impact_plan(phase)
    no_event = (
        RESULTS.no_knee_strike
        if plan is not None and not plan[1]
        else RESULTS.no_heel_strike
    )
    return RESULTS.where(
        hit,
        RESULTS.successful,
        RESULTS.where(
            fall,
            RESULTS.fell_stance_leg_down,
            RESULTS.where(sol_result == RESULTS.successful, no_event, sol_result),
        ),
    )


def _diffeqsolve(model, phase, n, opts, field, y0, height, controller, *, dense):
    """`(solver, solution)`: the phase's diffrax solve of `field` from `y0` (its
    state of `n` coordinates and their rates first) to its event, the solver
    tracking the swing foot's lowest point by `height`."""
    solver = _LowestPoint(opts.solver, height, lift_off=phase == 0)
    sol = diffrax.diffeqsolve(
        diffrax.ODETerm(field),
        solver,
        0.0,
        opts.time_bound * model.time_scale(),
        None,
        y0,
        stepsize_controller=controller,
        event=_phase_event(model, phase, n, opts),
        saveat=diffrax.SaveAt(t1=True, dense=dense, solver_state=True),
        adjoint=diffrax.ForwardMode(),
        max_steps=opts.max_steps,
        throw=False,
    )
    return solver, sol


def _integrate_phase(model, phase, q, qd, opts, arc, *, dense) -> _PhaseEnd:
    """One continuous phase to its event, integrated as it stands (`_PhaseEnd`; the
    swing foot's lowest point is that of the arc `± arc` = `(cos, sin)`,
    `lowest_foot_point`). Derivatives of it differentiate the solver."""
    n = q.shape[0]

    def height(y):
        return _swing_foot(model, phase, y[:n], y[n:], *arc)

    solver, sol = _diffeqsolve(
        model,
        phase,
        n,
        opts,
        _vector_field(model, phase, n),
        jnp.concatenate([q, qd]),
        height,
        opts.controller(),
        dense=dense,
    )
    y = sol.ys[-1]
    lowest = solver.close(sol.solver_state, sol.ts[-1], y)
    return _PhaseEnd(
        t=sol.ts[-1],
        q=y[:n],
        qd=y[n:],
        result=_phase_result(model, phase, sol),
        solution=sol,
        lowest=lowest,
    )


def _jvp(fn, primals, tangents):
    """`jax.jvp(fn, primals, tangents)` where `tangents` may hold `None` for a zero
    (a leaf nobody differentiates)."""
    leaves, tree = jtu.tree_flatten(primals)
    t_leaves = tree.flatten_up_to(tangents)
    live = [i for i, t in enumerate(t_leaves) if t is not None]

    def moved(*values):
        full = list(leaves)
        for i, v in zip(live, values, strict=True):
            full[i] = v
        return fn(*jtu.tree_unflatten(tree, full))

    return jax.jvp(moved, [leaves[i] for i in live], [t_leaves[i] for i in live])


def _state_norm(norm):
    """A controller norm that sees the state `z[0]` only, not its tangent."""
    return lambda z: norm(z[0])


@eqx.filter_custom_jvp
def _flow(model, q, qd, opts, arc, *, phase):
    """`(t, q, q̇, result, lowest)` of one phase at its event (`_integrate_phase`).

    Its derivative is that of the continuous flow (the variational equations,
    `_flow_jvp`), not of the solver's discretisation."""
    end = _integrate_phase(model, phase, q, qd, opts, arc, dense=False)
    return end.t, end.q, end.qd, end.result, end.lowest


@_flow.def_jvp
def _flow_jvp(primals, tangents, *, phase):
    """The tangent of the phase's end from one augmented solve.

    Along the phase the state's tangent `ẏ` obeys the variational equations
    `d ẏ/dt = ∂f/∂y ẏ + ∂f/∂p ṗ` (`ṗ` the walker's field tangent), integrated
    beside the state `y` with the step-size controller's norm on `y` alone, so the
    state's steps, and hence `y`, are those of the plain solve. At the event
    `g(y(t*), p) = 0` the end time moves by `ṫ* = -(∂g/∂y ẏ + ∂g/∂p ṗ) / (∂g/∂y f)`
    and the end state by `ẏ + f ṫ*`: with the impact's own derivative (the closed
    form `impact`, differentiated outside) this is the saltation matrix. The next
    phase starts its clock at zero from the post-impact state, so the `f⁺` term of
    the saltation matrix on a common time axis is not needed."""
    model, q, qd, opts, arc = primals
    t_model, t_q, t_qd, _, _ = tangents
    n = q.shape[0]
    zeros = jnp.zeros_like(q)
    y0 = jnp.concatenate([q, qd])
    ydot0 = jnp.concatenate(
        [zeros if t_q is None else t_q, zeros if t_qd is None else t_qd]
    )
    field = _vector_field(model, phase, n)

    def augmented(t, z, args):
        y, ydot = z
        return _jvp(
            lambda m, y_: _vector_field(m, phase, n)(t, y_, None),
            (model, y),
            (t_model, ydot),
        )

    def height(z):
        return _swing_foot(model, phase, z[0][:n], z[0][n:], *arc)

    controller = opts.controller()
    if isinstance(controller, diffrax.PIDController):
        controller = eqx.tree_at(
            lambda c: c.norm, controller, _state_norm(controller.norm)
        )
    solver, sol = _diffeqsolve(
        model, phase, n, opts, augmented, (y0, ydot0), height, controller, dense=False
    )
    t_end = sol.ts[-1]
    y, ydot = sol.ys[0][-1], sol.ys[1][-1]
    hit, fall = sol.event_mask
    f = field(t_end, y, None)

    def guard(m, y_):
        return m.guard(phase, y_[:n], y_[n:])

    # The guard's rate along the flow and its change with the start and fields;
    # the fall's guard `cos y₀` likewise.
    rate = jax.jvp(lambda y_: guard(model, y_), (y,), (f,))[1]
    moved = _jvp(guard, (model, y), (t_model, ydot))[1]
    fall_rate, fall_moved = -jnp.sin(y[0]) * f[0], -jnp.sin(y[0]) * ydot[0]
    dt = jnp.where(
        hit,
        -moved / jnp.where(hit, rate, 1.0),
        jnp.where(fall, -fall_moved / jnp.where(fall, fall_rate, 1.0), 0.0),
    )
    ydot = ydot + f * dt
    lowest = solver.close(sol.solver_state, t_end, (y, ydot))
    result = _phase_result(model, phase, sol)
    out = (t_end, y[:n], y[n:], result, lowest)
    t_out = (dt, ydot[:n], ydot[n:], jtu.tree_map(lambda _: None, result), (None, None))
    return out, t_out


def _solve_phase(model, phase, q, qd, opts, arc, *, dense) -> _PhaseEnd:
    """One continuous phase to its event (`_PhaseEnd`; the swing foot's lowest
    point is that of the arc `± arc` = `(cos, sin)`, `lowest_foot_point`).

    With `dense` (a trajectory to draw) or `Integrator(derivatives="solver")` it
    is `_integrate_phase`; otherwise `_flow`, whose derivatives are the
    variational ones, and `solution` is `None`."""
    if dense or opts.derivatives == "solver":
        return _integrate_phase(model, phase, q, qd, opts, arc, dense=dense)
    t, q_end, qd_end, result, lowest = _flow(model, q, qd, opts, arc, phase=phase)
    return _PhaseEnd(
        t=t, q=q_end, qd=qd_end, result=result, solution=None, lowest=lowest
    )


def ground_reaction(model, phase, q, qd):
    """Force of the ground on the stance foot `(F_x, F_y)`, slope frame, N.

    Newton's second law for the whole walker: `F = Σ m a - Σ m g`. `F_y > 0` means the
    stance foot is loaded.
    """
    m, _ = model.masses()
    w = energy_weights(model, phase)
    if w is not None:
        m = m * w
    qdd = accelerations(model, phase, q, qd)

    def velocity(q_, qd_):
        return jax.jvp(lambda s: model.pose(phase, s)[0], (q_,), (qd_,))[1]

    _, acc = jax.jvp(velocity, (q, qd), (qd, qdd))
    g = model.gravity * jnp.stack([jnp.sin(model.slope), -jnp.cos(model.slope)])
    return jnp.sum(m[:, None] * (acc - g), axis=0)


def _impact_is_unilateral(model, pre, post, q, qd, nu, nud, weights):
    """The ground can only push: the heel-strike impulse on the new stance foot has a
    positive normal component, and the trailing foot leaves the ground (its arc
    centre moves away from the slope, or at most slides along it)."""
    m, _ = model.masses()
    if weights is not None:
        m = m * weights
    _, (v_pre, _) = jax.jvp(lambda s: model.pose(pre, s), (q,), (qd,))
    _, (v_post, _) = jax.jvp(lambda s: model.pose(post, s), (nu,), (nud,))
    impulse_y = jnp.sum(m * v_post[:, 1]) - jnp.sum(m * v_pre[:, 1])
    _, trailing = jax.jvp(
        lambda s: model.points(post, s)["swing_center"], (nu,), (nud,)
    )
    scale = _CONTACT_TOL * (1.0 + jnp.max(jnp.abs(nud))) * model.length()
    return (impulse_y >= 0) & (trailing[1] >= -scale)


def _impact_minimum(before, after, t):
    """A minimum at an impact that turns the swing foot from falling to rising:
    `(height, time)` from the foot's `(height, rate)` before and after, else
    `(+inf, NaN)`."""
    kink = (before[1] < 0) & (after[1] >= 0)
    return jnp.where(kink, after[0], jnp.inf), jnp.where(kink, t, jnp.nan)


def step(model, x, opts, *, dense=False):
    """Run one step from the section state `x`; returns `(StepRecord, phase_solutions)`."""
    # An absurd start (a diverging Newton iterate: non-finite, the stance leg past
    # horizontal, rates of many radians per natural time unit) is not integrated:
    # that overflows inside the event root finder. A harmless stand-in runs instead
    # and the step is marked failed, with a NaN section.
    rate = jnp.abs(x[1:]) * model.time_scale()
    sane = jnp.all(jnp.isfinite(x)) & (jnp.abs(x[0]) < jnp.pi / 2) & jnp.all(rate < 50)
    ts = model.time_scale()
    standin = jnp.stack([jnp.asarray(0.2), -0.2 / ts, -0.2 / ts])
    x_input = x
    x = jnp.where(sane, x, standin)
    q, qd = section_to_state(model, x)
    anchor = model.points(0, q)["stance_center"][0]
    result = RESULTS.successful
    section = x  # replaced at the heel strike that ends the last phase
    t_total = jnp.asarray(0.0)
    times, losses, sols = [], [], []
    drift = jnp.asarray(0.0)
    clearance = jnp.asarray(0.0)
    knee_clearance = jnp.asarray(jnp.inf)
    step_length = jnp.asarray(0.0)
    # The swing foot's lowest mid-swing point: the foot is `± arc` about the shank,
    # by default the angle it had rolled to when it was lifted (`|q1|` at the heel
    # strike that began this step; on a periodic gait the arc the gait rolls on).
    arc = jnp.abs(x[0]) if opts.swing_foot_arc is None else opts.swing_foot_arc
    arc = (jnp.cos(arc), jnp.sin(arc))
    lowest = (jnp.asarray(jnp.inf), jnp.asarray(jnp.nan))
    foot_before = None
    for phase in range(model.n_phases):
        if foot_before is not None:
            foot_after = _swing_foot(model, phase, q, qd, *arc)
            lowest = _lower(lowest, _impact_minimum(foot_before, foot_after, t_total))
        t_start = t_total
        end = _solve_phase(model, phase, q, qd, opts, arc, dense=dense)
        q_end, qd_end = end.q, end.qd
        lowest = _lower(lowest, (end.lowest[0], t_start + end.lowest[1]))
        foot_before = _swing_foot(model, phase, q_end, qd_end, *arc)
        result = RESULTS.where(result == RESULTS.successful, end.result, result)
        sols.append(end.solution)
        t_total = t_total + end.t
        times.append(t_total)
        drift = (
            drift + energy(model, phase, q_end, qd_end) - energy(model, phase, q, qd)
        )
        plan = model.impact_plan(phase)
        if plan is None:
            # The phase ends without an impact (e.g. a guard is armed).
            losses.append(jnp.asarray(0.0))
            q, qd = q_end, qd_end
            continue
        post_phase, swap, _ = plan
        pts = model.points(phase, q_end)
        if swap:
            clearance = pts["swing_center"][1] - model.foot_radius
            step_length = pts["swing_center"][0] - anchor
            result = RESULTS.where(
                (result == RESULTS.successful) & model.scuffs_at_heel_strike(q_end),
                RESULTS.scuffing,
                result,
            )
        else:
            knee_clearance = pts["swing_center"][1] - model.foot_radius
            result = RESULTS.where(
                (result == RESULTS.successful) & (knee_clearance < 0),
                RESULTS.foot_below_ground_at_knee_lock,
                result,
            )
        nu, nud = impact(model, phase, q_end, qd_end)
        w_pre, w_post = (
            energy_weights(model, phase),
            energy_weights(model, post_phase),
        )
        loss = kinetic_energy(model, post_phase, nu, nud, w_post) - kinetic_energy(
            model, phase, q_end, qd_end, w_pre
        )
        losses.append(loss)
        if swap:
            section = model.section_state(nu, nud)
            lifts = _impact_is_unilateral(
                model, phase, post_phase, q_end, qd_end, nu, nud, w_pre
            )
            result = RESULTS.where(
                (result == RESULTS.successful) & ~lifts,
                RESULTS.stance_foot_lifts,
                result,
            )
        next_phase = (phase + 1) % model.n_phases
        q, qd = model.enter(next_phase, nu, nud)
    # The stance leg's angle is monotonic over a step (it rotates forward, rigid,
    # on its rolling foot), so its extremes are at the two heel strikes: the start
    # `x[0]` and the end, where the new stance leg mirrors it (`-section[0]`).
    contact = jnp.maximum(jnp.abs(x[0]), jnp.abs(section[0]))
    hip_low = jnp.minimum(
        model.points(0, section_to_state(model, x)[0])["hip"][1],
        model.points(0, section_to_state(model, section)[0])["hip"][1],
    )
    result = RESULTS.where(
        (result == RESULTS.successful) & (contact > opts.max_contact_angle),
        RESULTS.lies_down,
        result,
    )
    swing_clearance, swing_clearance_time = lowest
    if opts.min_swing_clearance is not None:
        result = RESULTS.where(
            (result == RESULTS.successful)
            & (swing_clearance < opts.min_swing_clearance),
            RESULTS.swing_foot_scuffs,
            result,
        )
    result = RESULTS.where(sane, result, RESULTS.nonphysical_state)
    section = jnp.where(sane, section, jnp.nan)
    x = x_input
    forward = (step_length > 0) & (x[1] < 0)
    result = RESULTS.where(
        (result == RESULTS.successful) & ~forward, RESULTS.backward_step, result
    )
    record = StepRecord(
        section=section,
        step_time=t_total,
        step_length=step_length,
        event_times=jnp.stack(times),
        impact_losses=jnp.stack(losses),
        energy_drift=drift,
        heel_clearance=clearance,
        knee_clearance=knee_clearance,
        contact_angle=jnp.where(sane, contact, jnp.nan),
        min_hip_height=jnp.where(sane, hip_low, jnp.nan),
        swing_clearance=jnp.where(sane, swing_clearance, jnp.nan),
        swing_clearance_time=jnp.where(sane, swing_clearance_time, jnp.nan),
        result=result,
    )
    return record, sols
