"""Gait branches in one parameter, with their bifurcations.

A branch is the curve `F(x, p) = P^k(x; p) - x = 0` in `y = (x, p / scale)`, a
problem (`GaitBranch`) for the arclength engine (`_arclength`): it predicts along
the tangent (the null vector of `[∂F/∂x  ∂F/∂p]`, the implicit derivative `dx*/dp`
up to scale) and corrects with Newton on `F = 0` plus `t · (y - y_pred) = 0`, so
it passes through folds where `p` turns back. The test functions of the
bifurcation kinds (`_kinds.BIFURCATIONS`) mark bifurcations: `det(DP - I)` changes
sign at a fold (a multiplier through +1), `det(DP + I)` at a period doubling
(through -1), and a third at a Neimark–Sacker point (a complex pair through the
unit circle; a real pair with product 1 changes its sign too, and is not kept).
Each is located by the secant method along the branch to the corrector's
tolerance.
"""

import itertools
from typing import ClassVar

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import ArrayLike, Float

from ._arclength import (
    ArclengthProblem,
    correct,
    evaluate,
    follow,
    null_tangent,
    scale_of,
)
from ._arguments import canonical_model
from ._axes import DERIVED, SetField, measure, program_apply
from ._config import entry_point
from ._find import find_gait
from ._gait import Gait, verify_gait
from ._integrator import Integrator
from ._kinds import BIFURCATIONS, complex_pair, test_function
from ._models import AbstractWalker
from ._results import is_successful
from ._simulate import Simulation
from ._stride import stride_outputs, stride_steps

__all__ = [
    "Branch",
    "BranchPoint",
    "GaitBranch",
    "GaitRecord",
    "complex_pair",
    "continuation",
    "gait_record",
    "null_tangent",
    "switch_branch",
    "test_function",
]


class BranchPoint(eqx.Module):
    """A bifurcation on a branch: `kind` (`"fold"`, `"period_doubling"` or
    `"neimark_sacker"`: a complex pair of multipliers through the unit circle), the
    parameter `value`, section `state`, `multipliers` there, and `index` (it lies
    between branch points `index` and `index + 1`)."""

    kind: str = eqx.field(static=True)
    value: np.ndarray
    state: np.ndarray
    multipliers: np.ndarray
    index: int = eqx.field(static=True)

    def __str__(self):
        return f"{self.kind} at {self.value:.8g}"


class Branch(eqx.Module):
    """A continued gait branch.

    - `parameter`: the axis name; `values` `(n,)` its value along the branch.
    - `states` `(n, 3)`; `speed` (m/s, horizontal), `step_time` (s) `(n,)`.
    - `multipliers` `(n, 3)` complex; `stable` `(n,)`; `arclength` `(n,)` (in the
      scaled `(x, p / scale)` coordinates).
    - `special`: the `BranchPoint`s found, in order along the branch.
    - `period`: `k`; `stopped`: why the continuation ended, in words.
    """

    parameter: str = eqx.field(static=True)
    period: int = eqx.field(static=True)
    values: np.ndarray
    states: np.ndarray
    speed: np.ndarray
    step_time: np.ndarray
    multipliers: np.ndarray
    stable: np.ndarray
    arclength: np.ndarray
    special: tuple
    stopped: str = eqx.field(static=True)
    model: eqx.Module
    apply: object = eqx.field(static=True)
    scale: float = eqx.field(static=True)

    def folds(self):
        """Parameter values of the folds found."""
        return [p.value for p in self.special if p.kind == "fold"]

    def period_doublings(self):
        """Parameter values of the period doublings found."""
        return [p.value for p in self.special if p.kind == "period_doubling"]

    def model_at(self, value):
        """The walker at parameter `value` on this branch's axis."""
        return self.apply(self.model, value)

    def __str__(self):
        lines = [
            f"Branch in {self.parameter} (period {self.period}), {len(self.values)} "
            f"points, {self.values.min():.6g} .. {self.values.max():.6g}; "
            f"stopped: {self.stopped}"
        ]
        lines += [f"  {p}" for p in self.special]
        return "\n".join(lines)


# ------------------------------------------------------------------ the problem
class GaitRecord(eqx.Module):
    """What a point of a branch or a boundary keeps: `multipliers` `(3,)` complex;
    `tests` `(3,)`, the test functions of `BIFURCATIONS` at the stride Jacobian;
    `speed` (m/s, horizontal), `step_time` (s); `result`: the gait's verification."""

    multipliers: jax.Array
    tests: jax.Array
    speed: jax.Array
    step_time: jax.Array
    result: jax.Array


def gait_record(model, x, records, dp, residual, tol, period) -> GaitRecord:
    """The `GaitRecord` of the period-`period` gait `x` of `model`: `records` its
    stacked steps, `dp` its stride Jacobian, `residual` `max |P^k(x) - x|`."""
    result, _ = verify_gait(model, x, records, residual, tol, period)
    out = stride_outputs(model, records)
    return GaitRecord(
        multipliers=jnp.linalg.eigvals(dp),
        tests=jnp.stack([k.test(dp) for k in BIFURCATIONS]),
        speed=out["speed"],
        step_time=out["step_time"],
        result=result,
    )


class GaitBranch(ArclengthProblem):
    """The branch `F(y) = P^k(x; p) - x = 0` in `y = (x, p / scale)`: `apply(model,
    p)` the walker at `p` (`program_apply`: a field goes in as its index, so a
    walker class's branches in any field share one program)."""

    model: eqx.Module
    apply: object
    scale: jax.Array
    period: int = eqx.field(static=True)
    tol: float = eqx.field(static=True)
    integrator: Integrator
    newton_steps: ClassVar[int] = 20

    def residual(self, y):
        m = self.apply(self.model, y[3] * self.scale)
        xk, records = stride_steps(m, y[:3], self.period, self.integrator)
        return xk - y[:3], (m, records)

    def record(self, y, f, jacobian, aux):
        m, records = aux
        dp = jacobian[:, :3] + jnp.eye(3)
        residual = jnp.max(jnp.abs(f))
        return gait_record(m, y[:3], records, dp, residual, self.tol, self.period)


def _problem(model, apply, scale, period, tol, integrator):
    # The scale goes into the compiled program as an array, not a Python float (a
    # static value): every start value would otherwise compile it again.
    return GaitBranch(
        model=model,
        apply=program_apply(model, apply),
        scale=np.asarray(scale, dtype=float),
        period=int(period),
        tol=tol,
        integrator=integrator,
    )


def _resolve(model, parameter):
    """`(apply, name)` of a continuation parameter: a field name or a derived axis."""
    if parameter in model.__dataclass_fields__:
        return SetField(parameter), parameter
    if parameter in DERIVED:
        return DERIVED[parameter]([0.0]).apply, parameter
    raise ValueError(
        f"{type(model).__name__} has no field {parameter!r}; continue in one of "
        f"{', '.join(model.__dataclass_fields__)} or a derived axis "
        f"({', '.join(DERIVED)})."
    )


@entry_point
def continuation(
    model: AbstractWalker,
    parameter: str,
    *,
    stop: float,
    start: float | None = None,
    guess: Float[ArrayLike, " 3"] | Gait | Simulation | None = None,
    period: int = 1,
    ds: float = 0.02,
    ds_min: float = 1e-6,
    ds_max: float = 0.1,
    max_points: int = 200,
    tol: float = 1e-10,
    integrator: Integrator = Integrator(),
    strategy: str = "auto",
) -> Branch:
    """Follow the gait branch through `model` in `parameter` towards `stop`.

    **Arguments:**

    - `parameter`: a model field (e.g. `"slope"`) or a derived axis name
      (`"leg_length"`, `"shank_ratio"`, ...); `start`: its first value (default the
      model's own, `axes.measure`).
    - `stop`: continue until the parameter passes this value (the branch may first
      turn back at a fold; continuation goes on along it).
    - `guess`, `period`, `tol`, `integrator`, `strategy`: as in
      [`find_gait`][jaxwalk.find_gait], which
      finds the first point (the branch follows the gait it returns: with the walk
      fallback, a period-k gait when no period-1 gait is found).
    - `ds`, `ds_min`, `ds_max`: arclength steps in the scaled coordinates
      `(x, p / scale)`, `scale = max(|start|, 1e-3)`; halved on a failed correction,
      grown after an easy one.
    - `max_points`: most branch points.

    **Returns:** a [`Branch`][jaxwalk.Branch] with its folds and period doublings located (to the
    corrector's tolerance). Continuation ends at `stop`, after `max_points`, or where
    no verified gait can be corrected with `ds >= ds_min` (the walker falls there:
    `stopped` says so).
    """
    model = canonical_model(model)
    apply, name = _resolve(model, parameter)
    if start is None:
        start = measure(model, name)
    start, stop = float(start), float(stop)
    if start == stop:
        raise ValueError("start and stop must differ")
    scale = scale_of(start)
    m0 = canonical_model(apply(model, start))
    gait = find_gait(
        m0, guess, period=period, tol=tol, integrator=integrator, strategy=strategy
    )
    problem = _problem(model, apply, scale, gait.period, tol, integrator)
    first = evaluate(problem, np.append(np.asarray(gait.state), start / scale))
    direction = np.sign(stop - start)
    t = null_tangent(first.jacobian, direction * np.eye(4)[3])
    if t[3] * direction < 0:
        t = -t

    def passed(point):
        if (point.y[3] * scale - stop) * direction >= 0:
            return f"passed stop = {stop:g}"
        return None

    path = follow(
        problem,
        first,
        t,
        ds=ds,
        ds_min=ds_min,
        ds_max=ds_max,
        max_points=max_points - 1,
        until=passed,
    )
    if path.reason is not None:
        stopped = path.reason
    elif path.stalled:
        stopped = (
            "no verified gait beyond the last point (the step size fell below "
            f"ds_min = {ds_min:g}); the walker falls or the branch ends here"
        )
    else:
        stopped = f"reached max_points = {max_points}"
    points = [first, *path.points]
    tangents = [t, *path.tangents]
    special = []
    for i, (left, right) in enumerate(itertools.pairwise(points)):
        for which, kind in enumerate(BIFURCATIONS):
            f_left = float(left.record.tests[which])
            if np.sign(f_left) != np.sign(float(right.record.tests[which])):
                point = _locate(problem, which, left, tangents[i], right, i)
                # A product-1 pair that is real is a neutral saddle, no bifurcation.
                if kind.genuine(point.multipliers):
                    special.append(point)
    ys = np.stack([p.y for p in points])
    mult = np.stack([np.asarray(p.record.multipliers) for p in points])
    steps = np.linalg.norm(np.diff(ys, axis=0), axis=1)
    return Branch(
        parameter=name,
        period=int(problem.period),
        values=ys[:, 3] * scale,
        states=ys[:, :3],
        speed=np.array([float(p.record.speed) for p in points]),
        step_time=np.array([float(p.record.step_time) for p in points]),
        multipliers=mult,
        stable=np.max(np.abs(mult), axis=1) < 1,
        arclength=np.concatenate([[0.0], np.cumsum(steps)]),
        special=tuple(special),
        stopped=stopped,
        model=model,
        apply=apply,
        scale=scale,
    )


#: Locating a test function's zero along the arc: at most this many secant steps,
#: stopping when the bracket (in arclength, scaled coordinates) is below
#: `_LOCATE_TOL`; Illinois steps converge superlinearly, in ~10 steps in practice.
_LOCATE_ITERATIONS = 40
_LOCATE_TOL = 1e-12


def _locate(problem, which, left, t, right, index):
    """Secant (regula falsi, Illinois) on test function `which` (of `BIFURCATIONS`)
    along the arc from the point `left` (tangent `t`) to `right`."""
    y = left.y
    s_lo, s_hi = 0.0, float(np.dot(right.y - y, t))
    f_lo = float(left.record.tests[which])
    f_hi = float(right.record.tests[which])
    best = right
    side = 0
    for _ in range(_LOCATE_ITERATIONS):
        s = s_hi - f_hi * (s_hi - s_lo) / (f_hi - f_lo)
        at = correct(problem, y + s * t, t)
        if not at.converged:
            s = 0.5 * (s_lo + s_hi)
            at = correct(problem, y + s * t, t)
        if not at.converged:
            # Not on the branch: its test function says nothing. Keep the last
            # corrected point (the bracket's end at worst).
            break
        f_s = float(at.record.tests[which])
        best = at
        if abs(s_hi - s_lo) < _LOCATE_TOL or f_s == 0:
            break
        if np.sign(f_s) == np.sign(f_hi):
            s_hi, f_hi = s, f_s
            if side == 1:
                f_lo /= 2
            side = 1
        else:
            s_lo, f_lo = s, f_s
            if side == -1:
                f_hi /= 2
            side = -1
    return BranchPoint(
        kind=BIFURCATIONS[which].name,
        value=np.asarray(best.y[3] * float(problem.scale), dtype=float),
        state=best.y[:3],
        multipliers=np.asarray(best.record.multipliers),
        index=index,
    )


#: Past a period doubling the period-2k orbit's size grows like sqrt(offset): the
#: start is pushed off the period-k gait by sqrt(offset) x |q1| (at least
#: `_AMP_FLOOR` rad) along the multiplier's eigenvector.
_AMP_FLOOR = 1e-2


@entry_point
def switch_branch(
    branch: Branch,
    point: BranchPoint,
    *,
    offsets: tuple[float, ...] = (0.01, 0.03, 0.1),
    tol: float = 1e-10,
    integrator: Integrator = Integrator(),
) -> tuple[eqx.Module, Gait]:
    """The period-`2k` gait born at a period doubling `point` of `branch`.

    At parameter values `point.value × (1 ± offset)` (a few offsets: right at the
    doubling the two gaits coincide and Newton on `P^{2k}` is singular), Newton
    starts from the doubling state displaced along the eigenvector of the multiplier
    -1 by `±sqrt(offset)` (the period-2 amplitude grows like the square root of the
    distance), then from the end of a 200-step walk (a supercritical doubling's
    period-2 gait attracts).

    **Returns:** `(model, gait)`: the walker (on the branch's axis, near the
    doubling) and its first verified period-`2k` [`Gait`][jaxwalk.Gait], ready for
    `continuation(model, ..., guess=gait, period=2k)`.

    **Raises:** `ValueError` if `point` is not a period doubling; `RuntimeError` if
    no period-`2k` gait is found.
    """
    if point.kind != "period_doubling":
        raise ValueError(f"can only switch at a period doubling, got a {point.kind}")
    from ._walk import walk

    # The stride Jacobian at the doubling, from the branch's own problem (its program
    # is the continuation's).
    problem = _problem(
        branch.model, branch.apply, branch.scale, branch.period, tol, integrator
    )
    y = np.append(np.asarray(point.state, dtype=float), point.value / branch.scale)
    at = evaluate(problem, y)
    w, v = np.linalg.eig(at.jacobian[:, :3] + np.eye(3))
    vec = np.real(v[:, np.argmin(np.abs(w + 1))])
    vec = vec / np.linalg.norm(vec)
    k2 = 2 * branch.period
    tried = 0
    for offset in offsets:
        for side in (1, -1):
            m = canonical_model(branch.model_at(point.value * (1 + side * offset)))
            amp = np.sqrt(offset) * max(abs(point.state[0]), _AMP_FLOOR)
            starts = [point.state + a * vec for a in (amp, -amp)]
            w_end = walk(
                m,
                point.state + amp * vec,
                steps=200,
                transient=150,
                integrator=integrator,
            )
            if not bool(w_end.fell):
                starts.append(np.asarray(w_end.sections)[-1])
            for x0 in starts:
                tried += 1
                g = find_gait(
                    m, x0, period=k2, tol=tol, integrator=integrator, throw=False
                )
                if _ok(g.result):
                    return m, g
    raise RuntimeError(
        f"no period-{k2} gait found near the period doubling at {point.value:.6g} "
        f"(tried {tried} starts at offsets {offsets}); try other offsets"
    )


def _ok(result):
    return bool(is_successful(result))
