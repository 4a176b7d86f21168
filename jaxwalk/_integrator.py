"""The continuous phases' integration options: the diffrax solver, its step-size
controller, tolerances and limits (`Integrator`), and the walk's default."""

import dataclasses

import diffrax
import equinox as eqx
import jax.numpy as jnp
import numpy as np

from ._misc import as_field, positive_int

__all__ = ["WALKING", "Integrator", "check_integrator", "twice_differentiable"]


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


_POSITIVE = {
    "rtol": "a positive relative tolerance (e.g. 1e-11)",
    "atol": "a positive absolute tolerance (e.g. 1e-11)",
    "time_bound": "a positive number of time units sqrt(L/g) (e.g. 20.0)",
    "event_tol": "a positive tolerance of the event root find (e.g. 1e-13)",
}


_DERIVATIVES = ("variational", "solver")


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
    - `swing_foot_arc`: the swing foot whose mid-swing clearance is measured
      (`StepRecord.swing_clearance`): the arc `± swing_foot_arc` (rad) of the foot
      circle about the shank's axis. `None` (default): the angle this foot had
      rolled to when it was lifted (`|q1|` at the heel strike that began the step;
      on a periodic gait the arc the gait rolls on, `Gait.foot_arc`), i.e. a rigid
      foot with just the arc the gait needs. `0.0`: the leg's end only (a foot that
      lifts its toes in swing).
    - `min_swing_clearance`: the strict foot-clearance rule, m. `None` (default,
      the paper's rule): the swing foot is checked only at knee lock and heel
      strike, and its mid-swing clearance is only reported. A number: a step whose
      swing foot dips below it is `RESULTS.swing_foot_scuffs` (`0.0`: the foot may
      not pass below the slope; a positive margin for a robot that must clear
      bumps).
    - `derivatives`: how the stride map is differentiated (Newton's Jacobian, the
      multipliers, every gradient). `"variational"` (default): the variational
      equations integrated beside the state, with the event time's correction at
      each impact (the saltation matrix), i.e. the exact derivative of the
      continuous flow, to the integration tolerance. `"solver"`: forward-mode
      autodiff through the adaptive, event-located solve, i.e. the derivative of
      its discretisation. The two agree to about the tolerance
      (`tests/test_variational.py`). Second derivatives take the solver route
      (`twice_differentiable`).

    `rtol`, `atol`, `time_bound`, `event_tol` and `max_contact_angle` are stored as
    float64 NumPy scalars: they are arguments of the compiled programs, so changing
    one compiles nothing again; `solver`, `stepsize_controller`, `max_steps`,
    `swing_foot_arc`, `min_swing_clearance` and `derivatives` are part of the
    program.
    """

    solver: diffrax.AbstractSolver = eqx.field(
        static=True, default=diffrax.Dopri8(), converter=_as_solver
    )
    rtol: float = eqx.field(converter=as_field, default=1e-11)
    atol: float = eqx.field(converter=as_field, default=1e-11)
    stepsize_controller: diffrax.AbstractStepSizeController | None = eqx.field(
        static=True, default=None
    )
    max_steps: int = eqx.field(static=True, default=1024)
    time_bound: float = eqx.field(converter=as_field, default=20.0)
    event_tol: float = eqx.field(converter=as_field, default=1e-13)
    max_contact_angle: float = eqx.field(converter=as_field, default=1.2)
    swing_foot_arc: float | None = eqx.field(static=True, default=None)
    min_swing_clearance: float | None = eqx.field(static=True, default=None)
    derivatives: str = eqx.field(static=True, default="variational")

    def __check_init__(self):
        for name, what in _POSITIVE.items():
            value = getattr(self, name)
            if isinstance(value, np.ndarray) and not (
                value.shape == () and 0 < value < float("inf")
            ):
                raise ValueError(f"{name} must be {what}, got {value.tolist()!r}")
        angle = self.max_contact_angle
        if isinstance(angle, np.ndarray) and not (
            angle.shape == () and 0 < angle <= np.pi / 2
        ):
            raise ValueError(
                f"max_contact_angle must be an angle in (0, pi/2] rad (pi/2 turns the "
                f"check off), got {angle.tolist()!r}"
            )
        positive_int("max_steps", self.max_steps, " (solver steps per phase)")
        arc = self.swing_foot_arc
        if arc is not None and not (
            isinstance(arc, int | float) and 0 <= arc <= jnp.pi / 2
        ):
            raise ValueError(
                f"swing_foot_arc must be None (the arc the step rolls on) or an "
                f"angle in [0, pi/2] rad, got {arc!r}"
            )
        if self.derivatives not in _DERIVATIVES:
            raise ValueError(
                f"derivatives must be one of {', '.join(map(repr, _DERIVATIVES))} "
                f"(the variational equations, or autodiff through the solver), got "
                f"{self.derivatives!r}"
            )
        clear = self.min_swing_clearance
        if clear is not None and not (
            isinstance(clear, int | float) and abs(clear) < float("inf")
        ):
            raise ValueError(
                f"min_swing_clearance must be None (report only) or a finite height "
                f"in m (0.0: the foot may not pass below the slope), got {clear!r}"
            )

    def controller(self):
        """The step-size controller the phases are integrated with."""
        if self.stepsize_controller is not None:
            return self.stepsize_controller
        return diffrax.PIDController(rtol=self.rtol, atol=self.atol)


def twice_differentiable(integrator):
    """`integrator` for a map that is differentiated twice (the multipliers'
    derivatives, a boundary's bordered Newton): autodiff through the solver
    (`derivatives="solver"`), whose derivative is itself differentiable. A second
    derivative through the variational rule would differentiate its augmented
    solve under the first derivative's `vmap`, which jax 0.10 fails to lower (an
    ill-typed operation in the event root find's batched `cond`)."""
    return dataclasses.replace(integrator, derivatives="solver")


def check_integrator(integrator):
    """`TypeError` unless `integrator` is an `Integrator` (a solver object or name
    goes inside one)."""
    if not isinstance(integrator, Integrator):
        raise TypeError(
            "integrator must be a jaxwalk.Integrator, e.g. "
            f"jaxwalk.Integrator(solver=diffrax.Tsit5()); got {integrator!r}"
        )


#: The integrator `walk` uses by default: Tsit5 at rtol = atol = 1e-9, about twice
#: as fast a step as the default Dopri8 at 1e-11 (benchmarks/README.md). Against
#: Dopri8 at 1e-13 its stride map's period-1 gait lies within ~1e-8 of the true one
#: (tests/test_study.py checks a walk's attractor against `find_gait`'s): far below
#: what a walk resolves (its "repeats" tolerance is 1e-7 relative, its release
#: 1e-4). Fixed points and gradients keep `Integrator()`: their Newton tolerance is
#: 1e-9 and their finite-difference checks need the 1e-10 map.
WALKING = Integrator(solver=diffrax.Tsit5(), rtol=1e-9, atol=1e-9)
