"""One step of the hybrid system: continuous phases with diffrax events, then impacts."""

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import optimistix as optx

from ._mechanics import (
    accelerations,
    energy,
    energy_weights,
    impact,
    kinetic_energy,
)
from ._results import RESULTS

__all__ = [
    "WALKING",
    "Integrator",
    "StepRecord",
    "ground_reaction",
    "section_to_state",
    "step",
]


_SOLVERS = {"dopri8": diffrax.Dopri8, "tsit5": diffrax.Tsit5, "dopri5": diffrax.Dopri5}


def _as_solver(solver):
    if isinstance(solver, str):
        if solver not in _SOLVERS:
            raise ValueError(
                f"unknown solver {solver!r}; pass a diffrax solver instance "
                f"(e.g. diffrax.Tsit5()) or one of {', '.join(_SOLVERS)}"
            )
        return _SOLVERS[solver]()
    if not isinstance(solver, diffrax.AbstractSolver):
        raise TypeError(f"solver must be a diffrax solver, got {type(solver)!r}")
    return solver


class Integrator(eqx.Module):
    """Options of the continuous-phase integration.

    - `solver`: a diffrax solver instance (default `diffrax.Dopri8()`; an explicit
      adaptive Runge-Kutta method with a dense interpolant, which events need). The
      names `"dopri8"`, `"tsit5"`, `"dopri5"` are accepted too.
    - `rtol`, `atol`: tolerances of the default step-size controller
      (`diffrax.PIDController(rtol, atol)`). 1e-11 keeps the stride map accurate to
      ~1e-10, so Newton can reach 1e-9 and finite differences of whole gait solves
      (step ~1e-5) resolve gradients to ~1e-6 relative.
    - `stepsize_controller`: a diffrax step-size controller instance instead of the
      default (then `rtol`, `atol` are its business).
    - `max_steps`: solver steps per phase (Dopri8 takes ~20-60 at 1e-11).
    - `time_bound`: a phase longer than this many `sqrt(L/g)` is a fall.
    - `event_tol`: tolerance of the Newton root find that locates events.
    - `max_contact_angle`: the largest angle (rad) between the stance leg and the
      slope normal that a step may reach, i.e. how far along its round foot the
      walker may roll (the foot arc is ± this angle about the leg's axis). A step
      beyond it is `RESULTS.lies_down`. Default 1.2 rad (69°): see docs/model.md
      ("Plausible gaits") for why; `jnp.pi / 2` turns the check off.
    """

    solver: diffrax.AbstractSolver = eqx.field(
        static=True, default=diffrax.Dopri8(), converter=_as_solver
    )
    rtol: float = eqx.field(static=True, default=1e-11)
    atol: float = eqx.field(static=True, default=1e-11)
    stepsize_controller: diffrax.AbstractStepSizeController | None = eqx.field(
        static=True, default=None
    )
    max_steps: int = eqx.field(static=True, default=1024)
    time_bound: float = eqx.field(static=True, default=20.0)
    event_tol: float = eqx.field(static=True, default=1e-13)
    max_contact_angle: float = eqx.field(static=True, default=1.2)

    def controller(self):
        """The step-size controller the phases are integrated with."""
        if self.stepsize_controller is not None:
            return self.stepsize_controller
        return diffrax.PIDController(rtol=self.rtol, atol=self.atol)


#: The integrator `walk` uses by default: Tsit5 at rtol = atol = 1e-9, about twice
#: as fast a step as the default Dopri8 at 1e-11 (GB/T walker, 500-step walk: 288
#: against 656 ms on a 2-core CPU). Measured against Dopri8 at 1e-13 on five
#: walkers (GB/T at slopes 0.15 and 0.2, Hsu Chen, compass, simplest), the period-1
#: gait of its stride map lies within 8e-9 rad (rad/s) of the true one and its speed
#: within 4e-10 m/s: far below what a walk resolves (its "repeats" tolerance is 1e-7
#: relative, its release 1e-4), so a walk's attractor sits ~1e-8 from `find_gait`'s. Fixed points and gradients keep `Integrator()`: their
#: Newton tolerance is 1e-9 and their finite-difference checks need the 1e-10 map.
WALKING = Integrator(solver=diffrax.Tsit5(), rtol=1e-9, atol=1e-9)


class StepRecord(eqx.Module):
    """What happened in one step (one stride of one leg). Times in model units (s)."""

    section: jax.Array  # (3,) section state after the heel strike
    step_time: jax.Array
    step_length: jax.Array  # along the slope, m
    event_times: jax.Array  # (n_phases,) time of each phase's ending impact
    impact_losses: jax.Array  # (n_phases,) kinetic energy change at each impact, J
    energy_drift: jax.Array  # continuous-phase energy change, J (should be ~0)
    heel_clearance: jax.Array  # swing foot centre height minus r at heel strike, m
    knee_clearance: jax.Array  # the same at knee lock, m (+inf: no knee lock)
    contact_angle: jax.Array  # largest |stance angle| over the step (foot arc), rad
    min_hip_height: jax.Array  # lowest hip height above the slope over the step, m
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


def _solve_phase(model, phase, q, qd, opts, *, dense):
    n = q.shape[0]
    t_bound = opts.time_bound * model.time_scale()

    def main(t, y, args, **kwargs):
        return model.guard(phase, y[:n], y[n:])

    def fell(t, y, args, **kwargs):
        # The stance leg parallel to the slope: the walker lies on the ground.
        return jnp.cos(y[0])

    event = diffrax.Event(
        (main, fell),
        root_finder=optx.Newton(rtol=opts.event_tol, atol=opts.event_tol),
        direction=(model.guard_direction(phase), False),
    )
    sol = diffrax.diffeqsolve(
        diffrax.ODETerm(_vector_field(model, phase, n)),
        opts.solver,
        0.0,
        t_bound,
        None,
        jnp.concatenate([q, qd]),
        stepsize_controller=opts.controller(),
        event=event,
        saveat=diffrax.SaveAt(t1=True, dense=dense),
        adjoint=diffrax.ForwardMode(),
        max_steps=opts.max_steps,
        throw=False,
    )
    hit, fall = sol.event_mask
    sol_result = RESULTS.promote(sol.result)
    plan = model.impact_plan(phase)
    no_event = (
        RESULTS.no_knee_strike
        if plan is not None and not plan[1]
        else RESULTS.no_heel_strike
    )
    result = RESULTS.where(
        hit,
        RESULTS.successful,
        RESULTS.where(
            fall,
            RESULTS.fell_stance_leg_down,
            RESULTS.where(sol_result == RESULTS.successful, no_event, sol_result),
        ),
    )
    y = sol.ys[-1]
    return sol.ts[-1], y[:n], y[n:], result, sol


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
    for phase in range(model.n_phases):
        t_end, q_end, qd_end, res, sol = _solve_phase(
            model, phase, q, qd, opts, dense=dense
        )
        result = RESULTS.where(result == RESULTS.successful, res, result)
        sols.append(sol)
        t_total = t_total + t_end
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
        result=result,
    )
    return record, sols
