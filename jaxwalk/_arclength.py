"""Pseudo-arclength continuation: the one engine that follows every solution curve.

A curve is the zero set of `F: R^(n+1) -> R^n` in scaled unknowns `y`. A problem
(`ArclengthProblem`: a gait branch in one parameter, a boundary in two) says what
`F` is and what each point records; the engine holds the rest:

- the predictor: the tangent `t`, the null vector of `∂F/∂y` oriented along the
  previous one (`null_tangent`), and the prediction `y + ds t`;
- the corrector (`correct`): Newton (`optimistix.Newton`'s iteration and
  termination) on the bordered system `[F(y); t · (y - y_pred)] = 0` from
  `y_pred`, which passes folds where a parameter turns back, then `∂F/∂y` and the
  problem's record at the corrected point, all in one compiled program per
  problem, one loop whose last pass is the evaluation at the result (the program
  also evaluates a point without correcting it: `evaluate`);
- the step control (`follow`): a corrected point is accepted if it is verified and
  stayed near its prediction, else the step is halved; after an easy correction
  the next step grows.
"""

import abc

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from ._cache import cached
from ._results import is_successful
from ._stride import finite_residual

__all__ = [
    "EASY",
    "GROW",
    "NEAR",
    "NEAR_FLOOR",
    "SCALE_FLOOR",
    "ArclengthProblem",
    "Path",
    "Point",
    "correct",
    "evaluate",
    "follow",
    "null_tangent",
    "scale_of",
]

#: Parameter scale floor: a parameter's continuation coordinate is
#: `p / max(|p at the start|, this)`.
SCALE_FLOOR = 1e-3
#: A corrected point is accepted within this fraction of the step of its prediction
#: (further away, the corrector jumped to another branch: the step is halved).
NEAR = 0.5
#: ... plus this absolute slack (scaled units), so that at `ds_min` a corrector
#: that moves by its own tolerance is not mistaken for a jump.
NEAR_FLOOR = 1e-8
#: After a correction that took at most this many Newton steps, the next step grows
#: by `GROW` (up to `ds_max`).
EASY = 3
GROW = 1.5


def scale_of(value) -> float:
    """The scale of a parameter whose curve starts at `value`: `max(|value|,
    SCALE_FLOOR)` (its unknown is `value / scale`)."""
    return max(abs(float(value)), SCALE_FLOOR)


class ArclengthProblem(eqx.Module):
    """A curve `F(y) = 0` (`F: R^(n+1) -> R^n`) and what each of its points records.

    A problem's array fields are arguments of the compiled corrector (a walker's
    numbers, the parameters' scales), its other fields part of the program's key:
    problems that differ only in arrays share one program.
    """

    #: The corrector's tolerance (`optimistix.Newton`'s `rtol` and `atol`).
    tol: eqx.AbstractVar[float]
    #: The most Newton iterations of one correction.
    newton_steps: eqx.AbstractClassVar[int]

    @abc.abstractmethod
    def residual(self, y):
        """`(F(y) (n,), aux)` at the unknowns `y` `(n + 1,)` (traceable); `aux` is
        what `record` needs besides `F` and its Jacobian."""

    @abc.abstractmethod
    def record(self, y, f, jacobian, aux):
        """What the point `y` keeps: a Module of arrays with a `result` field (a
        `RESULTS` code; the point is accepted only where it is successful)."""


class Point(eqx.Module):
    """A corrected point of a curve.

    - `y` `(n + 1,)`: the scaled unknowns; `converged`: Newton converged to a finite
      point; `steps`: its iterations.
    - `jacobian` `(n, n + 1)`: `∂F/∂y` at `y`; `record`: the problem's record there.
    """

    y: np.ndarray
    converged: bool
    steps: int
    jacobian: np.ndarray
    record: eqx.Module

    @property
    def verified(self) -> bool:
        """Converged, and the problem accepts the point (`record.result`)."""
        return bool(self.converged) and bool(is_successful(self.record.result))


@cached("arclength-correct")
@eqx.filter_jit
def _correct(problem, y_pred, t, newton):
    """Newton on `[F(y); t · (y - y_pred)] = 0` from `y_pred` (or, where `newton` is
    false, `y_pred` itself), then `∂F/∂y` and the record at the result.

    `optimistix.Newton`'s iteration and Cauchy termination (a step below `tol`
    relative to the new iterate, from a residual below `tol`), written as one loop
    whose body evaluates `F`, `∂F/∂y` and the record at its iterate: the last
    pass is the evaluation at the result, so the program holds one copy of the
    problem's residual (a stride, or its Jacobian), not Newton's and a second."""
    tol = problem.tol

    def evaluate(y):
        def with_value(z):
            f, aux = problem.residual(z)
            return f, (f, aux)

        jac, (f, aux) = jax.jacfwd(with_value, has_aux=True)(y)
        return f, jac, aux

    def body(c):
        f, jac, aux = evaluate(c.y)
        # A failed stride gives a finite residual with a zero derivative
        # (`finite_residual`), so that Newton stops at a singular solve instead
        # of iterating on NaN.
        finite = jnp.isfinite(f)
        f_b = jnp.concatenate([finite_residual(f), jnp.dot(t, c.y - y_pred)[None]])
        j_b = jnp.concatenate([jnp.where(finite[:, None], jac, 0.0), t[None]])
        step = jnp.linalg.solve(j_b, f_b)
        y_new = c.y - step
        small = jnp.max(jnp.abs(step) / (tol + tol * jnp.abs(y_new))) < 1
        small = small & (jnp.max(jnp.abs(f_b)) / tol < 1)
        steps = c.steps + jnp.where(c.last, 0, 1)
        return _Loop(
            y=jnp.where(c.last, c.y, y_new),
            steps=steps,
            converged=jnp.where(c.last, c.converged, small),
            last=c.last | small | (steps >= problem.newton_steps),
            done=c.last,
            f=f,
            jac=jac,
            aux=aux,
        )

    f_s, jac_s, aux_s = jax.eval_shape(evaluate, y_pred)
    zeros = lambda tree: jax.tree_util.tree_map(  # noqa: E731
        lambda s: jnp.zeros(s.shape, s.dtype), tree
    )
    init = _Loop(
        y=y_pred,
        steps=jnp.asarray(0, jnp.int32),
        converged=jnp.asarray(False),
        last=~newton,
        done=jnp.asarray(False),
        f=zeros(f_s),
        jac=zeros(jac_s),
        aux=zeros(aux_s),
    )
    out = jax.lax.while_loop(lambda c: ~c.done, body, init)
    y = out.y
    converged = jnp.where(newton, out.converged & jnp.all(jnp.isfinite(y)), True)
    return Point(
        y=y,
        converged=converged,
        steps=out.steps,
        jacobian=out.jac,
        record=problem.record(y, out.f, out.jac, out.aux),
    )


class _Loop(eqx.Module):
    """The corrector's loop: the iterate `y`, Newton's `steps` so far, whether it
    `converged`, whether this pass is the `last` (the evaluation at the result)
    and the previous one was (`done`), and `F`, `∂F/∂y` and the residual's `aux`
    at the last evaluation."""

    y: jax.Array
    steps: jax.Array
    converged: jax.Array
    last: jax.Array
    done: jax.Array
    f: jax.Array
    jac: jax.Array
    aux: object


def _point(p):
    return Point(
        y=np.asarray(p.y),
        converged=bool(p.converged),
        steps=int(p.steps),
        jacobian=np.asarray(p.jacobian),
        record=p.record,
    )


def correct(problem: ArclengthProblem, y_pred, t) -> Point:
    """The point of `problem`'s curve that Newton reaches from `y_pred` on the
    hyperplane through it normal to `t` (both `(n + 1,)`), with its Jacobian and
    record (`y`, `jacobian` as NumPy; `converged`, `steps` as Python values)."""
    y_pred = jnp.asarray(y_pred)
    return _point(_correct(problem, y_pred, jnp.asarray(t), jnp.asarray(True)))


def evaluate(problem: ArclengthProblem, y) -> Point:
    """`problem`'s Jacobian and record at `y` as it is (a point known to lie on the
    curve, such as a solved gait): `correct`'s program, without its Newton steps."""
    y = jnp.asarray(y)
    return _point(_correct(problem, y, jnp.zeros_like(y), jnp.asarray(False)))


def null_tangent(jac, previous):
    """Unit null vector of an `(n, n + 1)` Jacobian, oriented along `previous`."""
    _, _, vt = np.linalg.svd(np.asarray(jac))
    t = vt[-1]
    return -t if np.dot(t, previous) < 0 else t


class Path(eqx.Module):
    """The points `follow` accepted after its start.

    - `points`: the `Point`s in order; `tangents`: the unit tangent at each.
    - `stalled`: it ended because no point beyond the last was accepted with a
      step of at least `ds_min`; `last_try`: the last point the corrector returned
      (`None` if it was never called).
    - `reason`: the words of the `until` test that ended it (`None` otherwise; a
      path neither stalled nor ended by `until` reached `max_points`).
    """

    points: list
    tangents: list
    stalled: bool
    reason: str | None
    last_try: Point | None


def follow(
    problem: ArclengthProblem,
    start: Point,
    tangent,
    *,
    ds: float,
    ds_min: float,
    ds_max: float,
    max_points: int,
    until=None,
) -> Path:
    """Follow `problem`'s curve from the corrected point `start` along `tangent`.

    Each step predicts `y + ds t` and corrects it (`correct`). The point is accepted
    if it is `verified` and within `NEAR · ds + NEAR_FLOOR` of the prediction;
    otherwise `ds` is halved, down to `ds_min`. After a correction of at most `EASY`
    Newton steps, `ds` grows by `GROW` (up to `ds_max`). `until(point)`: words
    saying why to stop after an accepted point, or `None` to go on.

    **Returns:** a `Path` of at most `max_points` points.
    """
    point, t = start, np.asarray(tangent)
    points, tangents, last = [], [], None
    while len(points) < max_points:
        new = None
        while ds >= ds_min:
            y_pred = point.y + ds * t
            last = correct(problem, y_pred, t)
            gap = np.linalg.norm(last.y - y_pred)
            if last.verified and gap < NEAR * ds + NEAR_FLOOR:
                new = last
                break
            ds /= 2
        if new is None:
            return Path(points, tangents, stalled=True, reason=None, last_try=last)
        t = null_tangent(new.jacobian, t)
        point = new
        points.append(new)
        tangents.append(t)
        if new.steps <= EASY:
            ds = min(ds * GROW, ds_max)
        reason = None if until is None else until(new)
        if reason:
            return Path(points, tangents, stalled=False, reason=reason, last_try=last)
    return Path(points, tangents, stalled=False, reason=None, last_try=last)
