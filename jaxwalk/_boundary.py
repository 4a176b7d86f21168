"""Two-parameter continuation of stability and constraint boundaries.

A boundary is a curve in a plane of two parameters `(a, b)` along which a gait is
on the edge: a multiplier on the unit circle, or a physical check at its limit. In
the scaled unknowns `z = (x, a / s_a, b / s_b)` (`x` the section state) it is the
solution curve of four equations in five unknowns,

    P^k(x; a, b) - x = 0,    g(x; a, b) = 0,

a problem (`BoundaryCurve`) for the arclength engine that follows branches
(`_arclength`). The kind's equation `g` (`_kinds.KINDS`) says which boundary:

- `"fold"`: `det(DP - I)` (a multiplier through +1, where two gaits meet);
- `"period_doubling"`: `det(DP + I)` (a multiplier through -1);
- `"neimark_sacker"`: `det² - tr·det + m₂ - 1` (`m₂` the sum of the principal 2×2
  minors of `DP`), which vanishes when two multipliers have product 1: a complex
  pair on the unit circle (the third multiplier is then `det DP`). On a real pair
  `λ, 1/λ` it vanishes too (a neutral saddle, not a bifurcation); `Curve.complex`
  says which each point is;
- `"knee_clearance"`: the swing foot's height above the slope at knee lock (m), the
  check whose failure is `RESULTS.foot_below_ground_at_knee_lock`;
- `"contact_angle"`: `Integrator.max_contact_angle` minus the largest stance angle
  (rad), the check whose failure is `RESULTS.lies_down`.

`DP` is the autodiff Jacobian of the stride map, and the Jacobian of the whole
system (for Newton and the tangent) is its forward-mode derivative again, so second
derivatives of the stride map enter exactly.
"""

from typing import ClassVar

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import ArrayLike, Float

from ._arclength import (
    ArclengthProblem,
    correct,
    follow,
    null_tangent,
    scale_of,
)
from ._arguments import canonical_model
from ._axes import as_axis, measure, program_apply
from ._config import entry_point
from ._continuation import BranchPoint, continuation, gait_record
from ._gait import Gait
from ._integrator import Integrator, twice_differentiable
from ._kinds import (
    BOUNDARY_KINDS,
    KINDS,
    Bifurcation,
    boundary_kind,
    has_knee_lock,
)
from ._models import AbstractWalker
from ._results import RESULTS, is_successful
from ._simulate import Simulation
from ._stride import stride_steps

__all__ = [
    "BOUNDARY_KINDS",
    "BoundaryCurve",
    "Curve",
    "bifurcation_curve",
    "has_knee_lock",
]

#: The start's correction onto the curve may move `a` by at most this fraction of
#: its scale (a constraint start is the last point of a branch, ~1e-6 from the edge;
#: further means the branch ended at another check).
_START_GAP = 1e-2


class BoundaryCurve(ArclengthProblem):
    """The `kind` boundary: `F(z) = [P^k(x; a, b) - x; g(x; a, b)] = 0` in `z = (x,
    a / s_a, b / s_b)`, `g` the kind's `equation`. The kind enters the program as
    its position in `KINDS` (`which`, an array), so one program serves every kind;
    field parameters enter as indices (`program_apply`), so a walker class's curves
    in any two fields share it."""

    model: eqx.Module
    applies: tuple
    scales: jax.Array
    which: jax.Array
    period: int = eqx.field(static=True)
    tol: float = eqx.field(static=True)
    integrator: Integrator
    newton_steps: ClassVar[int] = 12

    def walker(self, z):
        (apply_a, apply_b), (s_a, s_b) = self.applies, self.scales
        return apply_b(apply_a(self.model, z[-2] * s_a), z[-1] * s_b)

    def residual(self, z):
        m = self.walker(z)
        x = z[:-2]

        # Newton differentiates this residual, which holds the stride's
        # Jacobian: a second derivative.
        integrator = twice_differentiable(self.integrator)

        def stride(x_):
            xk, records = stride_steps(m, x_, self.period, integrator)
            return xk, (xk, records)

        dp, (xk, records) = jax.jacfwd(stride, has_aux=True)(x)
        g = jnp.stack([k.equation(dp, records, self.integrator) for k in KINDS])
        return jnp.concatenate([xk - x, g[self.which][None]]), (dp, records, m)

    def record(self, z, f, jacobian, aux):
        dp, records, m = aux
        residual = jnp.max(jnp.abs(f[:-1]))
        return gait_record(m, z[:-2], records, dp, residual, self.tol, self.period)


class Curve(eqx.Module):
    """A boundary in a plane of two parameters (`bifurcation_curve`).

    - `kind`: `"fold"`, `"period_doubling"`, `"neimark_sacker"`, `"knee_clearance"`
      or `"contact_angle"`; `family`: `"bifurcation"` or `"constraint"`
      (`BOUNDARY_KINDS`).
    - `parameters`: the two axis names; `points` `(n, 2)`: their values along the
      curve, in that order.
    - `states` `(n, 3)`: section states (rad, rad/s); `multipliers` `(n, 3)`
      complex; `speed` (m/s), `step_time` (s) `(n,)`.
    - `complex` `(n,)`: a Neimark–Sacker point's unit-modulus pair is complex
      (`False` there means a neutral saddle); `True` for the other kinds.
    - `stopped`: why each end of the curve ended, in words, `(backward, forward)`.
    - `period`: `k` of the gaits.
    """

    kind: str = eqx.field(static=True)
    family: str = eqx.field(static=True)
    parameters: tuple = eqx.field(static=True)
    points: np.ndarray
    states: np.ndarray
    multipliers: np.ndarray
    speed: np.ndarray
    step_time: np.ndarray
    complex: np.ndarray
    stopped: tuple = eqx.field(static=True)
    period: int = eqx.field(static=True)

    def __str__(self):
        a, b = self.parameters
        return (
            f"{self.kind} curve ({self.family}) in ({a}, {b}), period {self.period}: "
            f"{len(self.points)} points, {a} {self.points[:, 0].min():.6g} .. "
            f"{self.points[:, 0].max():.6g}, {b} {self.points[:, 1].min():.6g} .. "
            f"{self.points[:, 1].max():.6g}; ends: {self.stopped[0]} / "
            f"{self.stopped[1]}"
        )


@entry_point
def bifurcation_curve(
    model: AbstractWalker,
    kind: str,
    parameters: tuple[str, str],
    *,
    start: BranchPoint | None = None,
    search: float | None = None,
    value_b: float | None = None,
    max_shift: float | None = None,
    bounds: tuple[tuple[float, float], tuple[float, float]] | None = None,
    guess: Float[ArrayLike, " 3"] | Gait | Simulation | None = None,
    period: int = 1,
    ds: float = 0.02,
    ds_min: float = 1e-5,
    ds_max: float = 0.1,
    max_points: int = 100,
    tol: float = 1e-10,
    integrator: Integrator = Integrator(),
) -> Curve:
    """Follow the `kind` boundary of the gait in the plane of `parameters = (a, b)`.

    **Arguments:**

    - `kind`: one of `BOUNDARY_KINDS` (module notes).
    - `parameters`: two model fields or derived axes (`"slope"`, `"foot_radius"`,
      `"leg_length"`, ...); `model` gives `b`'s value at the start (and `a`'s, for
      the search).
    - `start`: a `BranchPoint` of this kind from `continuation(model, a, ...)`; or
      `None` and `search`: a value of `a`, and the start is the first boundary of
      this kind that `continuation` meets going from the model's `a` towards it.
      For a constraint kind, the start is where the branch ends because that check
      fails, located by bisection.
    - `value_b`: `b`'s value at the start (default the model's own,
      `axes.measure`). `max_shift`: how far (in `a`'s units) Newton may move the
      start onto the curve, `b` held (default 1 % of `a`'s scale; a start from a
      coarse grid needs about a grid cell).
    - `bounds`: `((a_lo, a_hi), (b_lo, b_hi))`; the curve is followed both ways from
      the start until it leaves this box (default: ±50 % of the start).
    - `guess`, `period`, `tol`, `integrator`: as in `find_gait` / `continuation`;
      `ds`, `ds_min`, `ds_max`, `max_points` (per direction): arclength steps in the
      scaled unknowns `(x, a / s_a, b / s_b)`, `s = max(|start value|, 1e-3)`.

    **Returns:** a [`Curve`][jaxwalk.Curve], its points ordered along the curve.

    **Raises:** `ValueError` for an unknown kind or parameter, a start of another
    kind, or no boundary of this kind before `search`.
    """
    kind = boundary_kind(kind)
    if len(parameters) != 2 or parameters[0] == parameters[1]:
        raise ValueError(f"parameters must be two different names, got {parameters!r}")
    model = canonical_model(model)
    a_name, b_name = parameters
    applies = tuple(as_axis(model, n, [0.0]).apply for n in parameters)
    lacks = kind.missing(model)
    if lacks is not None:
        raise ValueError(f"{type(model).__name__} has no {lacks}")
    b0 = measure(model, b_name) if value_b is None else float(value_b)
    if start is None:
        if search is None:
            raise ValueError("give start= (a BranchPoint) or search= (a value of a)")
        at_b = canonical_model(applies[1](model, b0))
        start = _find_start(at_b, kind, a_name, search, guess, period, tol, integrator)
    elif start.kind != kind.name:
        raise ValueError(f"start is a {start.kind} point, not a {kind.name} point")
    a0 = float(start.value)
    scales = (scale_of(a0), scale_of(b0))
    if bounds is None:
        bounds = tuple(
            tuple(sorted((v * 0.5, v * 1.5))) if v else (-1.0, 1.0) for v in (a0, b0)
        )
    box = np.asarray(bounds, dtype=float)
    problem = BoundaryCurve(
        model=model,
        applies=tuple(program_apply(model, a) for a in applies),
        scales=np.asarray(scales),
        which=np.asarray([k.name for k in KINDS].index(kind.name)),
        period=int(period),
        tol=tol,
        integrator=integrator,
    )

    z0 = np.concatenate([np.asarray(start.state), [a0 / scales[0], b0 / scales[1]]])
    # The start lies on the curve up to the 1-D locator's tolerance: correct it
    # across the curve (orthogonal to b).
    across = np.eye(5)[-1]
    first = correct(problem, z0, across)
    shift = _START_GAP * scales[0] if max_shift is None else float(max_shift)
    near = abs(first.y[-2] * scales[0] - a0) <= shift
    if not (first.verified and near):
        ok = first.converged
        raise ValueError(
            f"no {kind.name} boundary at {a_name} = {a0:.6g} ({b_name} = {b0:.6g}): "
            f"Newton from the start {'converged' if ok else 'did not converge'}"
            f"{'' if near else ' far from it'}; the gait there: {_explain(first)}"
        )
    t0 = null_tangent(first.jacobian, across)

    def outside(point):
        ab = point.y[-2:] * np.asarray(scales)
        if np.any(ab < box[:, 0]) or np.any(ab > box[:, 1]):
            return "left the bounds"
        return None

    def half(tangent):
        path = follow(
            problem,
            first,
            tangent,
            ds=ds,
            ds_min=ds_min,
            ds_max=ds_max,
            max_points=max_points,
            until=outside,
        )
        if path.reason is not None:
            why = path.reason
        elif path.stalled:
            why = (
                f"no boundary point beyond (step below ds_min = {ds_min:g}): "
                f"{_explain(path.last_try)}"
            )
        else:
            why = f"reached max_points = {max_points}"
        return path.points, why

    back, why_back = half(-t0)
    fwd, why_fwd = half(t0)
    points = [*back[::-1], first, *fwd]
    zs = np.stack([p.y for p in points])
    mult = np.stack([np.asarray(p.record.multipliers) for p in points])
    return Curve(
        kind=kind.name,
        family=kind.family,
        parameters=(a_name, b_name),
        points=zs[:, -2:] * np.asarray(scales),
        states=zs[:, :-2],
        multipliers=mult,
        speed=np.array([float(p.record.speed) for p in points]),
        step_time=np.array([float(p.record.step_time) for p in points]),
        complex=np.array([kind.genuine(m) for m in mult]),
        stopped=(why_back, why_fwd),
        period=int(period),
    )


def _explain(point):
    if point is None or bool(is_successful(point.record.result)):
        return "the corrector did not converge near the curve"
    return RESULTS[point.record.result]


def _find_start(model, kind, a_name, search, guess, period, tol, integrator):
    """The first `kind` point of the branch from the model's `a` towards `search`."""
    branch = continuation(
        model,
        a_name,
        stop=search,
        guess=guess,
        period=period,
        tol=tol,
        integrator=integrator,
    )
    if isinstance(kind, Bifurcation):
        for p in branch.special:
            if p.kind == kind.name:
                return p
        raise ValueError(
            f"no {kind.name} on the branch from {a_name} = {branch.values[0]:.6g} to "
            f"{branch.values[-1]:.6g} ({branch.stopped})"
        )
    if branch.stopped.startswith(("passed", "reached")):
        raise ValueError(
            f"the branch from {a_name} = {branch.values[0]:.6g} reaches "
            f"{branch.values[-1]:.6g} without ending: no {kind.name} boundary before "
            f"search = {search:g}"
        )
    # The branch ends where its gaits stop verifying: the bisection of its step
    # leaves the last point within ~ds_min of that edge, where Newton with `b`
    # fixed puts it on the margin's zero (`bifurcation_curve` checks the kind).
    return BranchPoint(
        kind=kind.name,
        value=np.asarray(branch.values[-1]),
        state=np.asarray(branch.states[-1]),
        multipliers=np.asarray(branch.multipliers[-1]),
        index=len(branch.values) - 1,
    )
