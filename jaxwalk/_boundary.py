"""Two-parameter continuation of stability and constraint boundaries.

A boundary is a curve in a plane of two parameters `(a, b)` along which a gait is
on the edge: a multiplier on the unit circle, or a physical check at its limit. In
the scaled unknowns `z = (x, a / s_a, b / s_b)` (`x` the section state) it is the
solution curve of four equations in five unknowns,

    P^k(x; a, b) - x = 0,    g(x; a, b) = 0,

followed by pseudo-arclength continuation as `continuation` follows a branch. The
test function `g` says which boundary:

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

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from ._arguments import canonical_model
from ._axes import as_axis, measure, program_apply
from ._cache import cached
from ._config import entry_point
from ._continuation import (
    EASY,
    GROW,
    NEAR,
    NEAR_FLOOR,
    SCALE_FLOOR,
    BranchPoint,
    complex_pair,
    continuation,
    null_tangent,
    test_function,
)
from ._gait import verify_gait
from ._hybrid import Integrator
from ._results import RESULTS, is_successful
from ._stride import stride_outputs, stride_power

__all__ = [
    "BOUNDARY_KINDS",
    "CONSTRAINT_CODES",
    "Curve",
    "bifurcation_curve",
    "has_knee_lock",
]

#: The boundaries `bifurcation_curve` follows: the three where a multiplier leaves
#: the unit circle, then the physical checks (`RESULTS` codes) a gait can end at.
BOUNDARY_KINDS = {
    "fold": "bifurcation",
    "period_doubling": "bifurcation",
    "neimark_sacker": "bifurcation",
    "knee_clearance": "constraint",
    "contact_angle": "constraint",
}

#: The failure a constraint boundary's gait meets on its far side.
CONSTRAINT_CODES = {
    "knee_clearance": RESULTS.foot_below_ground_at_knee_lock,
    "contact_angle": RESULTS.lies_down,
}

#: The start's correction onto the curve may move `a` by at most this fraction of
#: its scale (a constraint start is the last point of a branch, ~1e-6 from the edge;
#: further means the branch ended at another check).
_START_GAP = 1e-2
#: Newton iterations per correction. The step control (scale floor, acceptance
#: near the prediction, growth after an easy correction) is `continuation`'s.
_NEWTON_STEPS = 12


def _boundary_values(dp, records, integrator):
    """Every kind's test function or margin at one gait, in `BOUNDARY_KINDS` order
    (the kind enters the compiled program as an index into these, so that one
    program serves every kind)."""
    return jnp.stack(
        [
            test_function("fold", dp),
            test_function("period_doubling", dp),
            test_function("neimark_sacker", dp),
            jnp.min(records.knee_clearance),
            integrator.max_contact_angle - jnp.max(records.contact_angle),
        ]
    )


#: A constraint curve is where the margin equals this (m or rad), just inside the
#: feasible side, not exactly 0: there the check itself passes without doubt, so
#: every other check of the gait is judged too (the step's checks run in order,
#: and a failed one hides those after it). Where another check fails first, the
#: curve has met a second boundary and ends. The curve moves by ~1e-9 / |∂margin/∂p|,
#: far below any parameter resolution that matters.
_INSIDE = 1e-9
_OFFSETS = np.asarray([0.0, 0.0, 0.0, _INSIDE, _INSIDE])


def _walker(model, applies, scales, z):
    (apply_a, apply_b), (s_a, s_b) = applies, scales
    return apply_b(apply_a(model, z[-2] * s_a), z[-1] * s_b)


def _system(model, applies, scales, kind, period, integrator, z):
    """`(F (4,), (DP, records, walker))`: the defining equations at `z` (`kind`: an
    index into `BOUNDARY_KINDS`, traced)."""
    m = _walker(model, applies, scales, z)
    x = z[:-2]

    def stride(x_):
        xk, records = stride_power(m, x_, period, integrator)
        return xk, (xk, records)

    dp, (xk, records) = jax.jacfwd(stride, has_aux=True)(x)
    g = (_boundary_values(dp, records, integrator) - _OFFSETS)[kind]
    return jnp.concatenate([xk - x, g[None]]), (dp, records, m)


@cached("boundary-evaluate")
@eqx.filter_jit
def _evaluate(model, applies, scales, kind, period, tol, integrator, z):
    """Equations, their Jacobian `(4, 5)`, multipliers, outputs and verification."""
    jac, (f, (dp, records, m)) = jax.jacfwd(
        lambda z_: (
            (out := _system(model, applies, scales, kind, period, integrator, z_))[0],
            out,
        ),
        has_aux=True,
    )(z)
    x = z[:-2]
    result, _ = verify_gait(m, x, records, jnp.max(jnp.abs(f[:-1])), tol, period)
    out = stride_outputs(m, records)
    return dict(
        f=f,
        jac=jac,
        multipliers=jnp.linalg.eigvals(dp),
        speed=out["speed"],
        step_time=out["step_time"],
        result=result,
    )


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


def _newton(evaluate, z_pred, t, tol):
    """Newton on `[F(z); t · (z - z_pred)] = 0` from `z_pred` (host loop, one compiled
    evaluation per iteration): `(z, evaluation at z, converged, iterations)`."""
    z = z_pred
    for i in range(_NEWTON_STEPS):
        ev = evaluate(z)
        f = np.asarray(ev["f"])
        if not np.all(np.isfinite(f)):
            return z, ev, False, i
        a = np.vstack([np.asarray(ev["jac"]), t])
        rhs = np.concatenate([f, [np.dot(t, z - z_pred)]])
        try:
            dz = np.linalg.solve(a, rhs)
        except np.linalg.LinAlgError:
            return z, ev, False, i
        z = z - dz
        if np.max(np.abs(dz)) <= tol * (1 + np.max(np.abs(z))):
            return z, evaluate(z), True, i + 1
    return z, ev, False, _NEWTON_STEPS


def _accepted(ev):
    """The point is a verified gait (a constraint curve's sits `_INSIDE` its check)."""
    return bool(is_successful(ev["result"]))


@entry_point
def bifurcation_curve(
    model,
    kind: str,
    parameters: tuple[str, str],
    *,
    start: BranchPoint | None = None,
    search: float | None = None,
    value_b: float | None = None,
    max_shift: float | None = None,
    bounds: tuple | None = None,
    guess=None,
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

    **Returns:** a `Curve`, its points ordered along the curve.

    **Raises:** `ValueError` for an unknown kind or parameter, a start of another
    kind, or no boundary of this kind before `search`.
    """
    if kind not in BOUNDARY_KINDS:
        raise ValueError(
            f"unknown boundary kind {kind!r}; choose one of {', '.join(BOUNDARY_KINDS)}"
        )
    if len(parameters) != 2 or parameters[0] == parameters[1]:
        raise ValueError(f"parameters must be two different names, got {parameters!r}")
    model = canonical_model(model)
    a_name, b_name = parameters
    applies = tuple(as_axis(model, n, [0.0]).apply for n in parameters)
    if kind == "knee_clearance" and not has_knee_lock(model):
        raise ValueError(f"{type(model).__name__} has no knee lock")
    b0 = measure(model, b_name) if value_b is None else float(value_b)
    if start is None:
        if search is None:
            raise ValueError("give start= (a BranchPoint) or search= (a value of a)")
        at_b = canonical_model(applies[1](model, b0))
        start = _find_start(at_b, kind, a_name, search, guess, period, tol, integrator)
    elif start.kind != kind:
        raise ValueError(f"start is a {start.kind} point, not a {kind} point")
    a0 = float(start.value)
    scales = tuple(max(abs(v), SCALE_FLOOR) for v in (a0, b0))
    if bounds is None:
        bounds = tuple(
            tuple(sorted((v * 0.5, v * 1.5))) if v else (-1.0, 1.0) for v in (a0, b0)
        )
    box = np.asarray(bounds, dtype=float)

    # Field parameters enter the program as indices (`program_apply`): a walker
    # class's curves in any two fields share one compiled program.
    program_applies = tuple(program_apply(model, a) for a in applies)

    def evaluate(z):
        return _evaluate(
            model,
            program_applies,
            np.asarray(scales),
            jnp.asarray(list(BOUNDARY_KINDS).index(kind)),
            int(period),
            tol,
            integrator,
            jnp.asarray(z),
        )

    z0 = np.concatenate([np.asarray(start.state), [a0 / scales[0], b0 / scales[1]]])
    # The start lies on the curve up to the 1-D locator's tolerance: correct it
    # across the curve (orthogonal to b).
    z0, ev0, ok, _ = _newton(evaluate, z0, np.eye(5)[-1], tol)
    shift = _START_GAP * scales[0] if max_shift is None else float(max_shift)
    near = abs(z0[-2] * scales[0] - a0) <= shift
    if not (ok and near and _accepted(ev0)):
        raise ValueError(
            f"no {kind} boundary at {a_name} = {a0:.6g} ({b_name} = {b0:.6g}): "
            f"Newton from the start {'converged' if ok else 'did not converge'}"
            f"{'' if near else ' far from it'}; the gait there: {_explain(ev0)}"
        )
    t0 = null_tangent(ev0["jac"], np.eye(5)[-1])

    def follow(t_first):
        z, t, ev = z0, t_first, ev0
        pts, step, why = [], ds, f"reached max_points = {max_points}"
        while len(pts) < max_points:
            z_new = None
            while step >= ds_min:
                z_pred = z + step * t
                z_try, ev_try, ok, n = _newton(evaluate, z_pred, t, tol)
                close = np.linalg.norm(z_try - z_pred) < NEAR * step + NEAR_FLOOR
                if ok and close and _accepted(ev_try):
                    z_new = z_try
                    break
                step /= 2
            if z_new is None:
                why = (
                    f"no boundary point beyond (step below ds_min = {ds_min:g}): "
                    f"{_explain(ev_try)}"
                )
                break
            t = null_tangent(ev_try["jac"], t)
            z, ev = z_new, ev_try
            pts.append((z, ev))
            if n <= EASY:
                step = min(step * GROW, ds_max)
            ab = z[-2:] * np.asarray(scales)
            if np.any(ab < box[:, 0]) or np.any(ab > box[:, 1]):
                why = "left the bounds"
                break
        return pts, why

    back, why_back = follow(-t0)
    fwd, why_fwd = follow(t0)
    pts = [*back[::-1], (z0, ev0), *fwd]
    zs = np.stack([p[0] for p in pts])
    evs = [p[1] for p in pts]
    mult = np.stack([np.asarray(e["multipliers"]) for e in evs])
    return Curve(
        kind=kind,
        family=BOUNDARY_KINDS[kind],
        parameters=(a_name, b_name),
        points=zs[:, -2:] * np.asarray(scales),
        states=zs[:, :-2],
        multipliers=mult,
        speed=np.array([float(e["speed"]) for e in evs]),
        step_time=np.array([float(e["step_time"]) for e in evs]),
        complex=np.array([_is_complex(kind, m) for m in mult]),
        stopped=(why_back, why_fwd),
        period=int(period),
    )


def has_knee_lock(model):
    """The walker has a phase that ends in an impact without swapping legs."""
    plans = [model.impact_plan(p) for p in range(model.n_phases)]
    return any(p is not None and not p[1] for p in plans)


def _is_complex(kind, mult):
    if kind != "neimark_sacker":
        return True
    return complex_pair(mult)


def _explain(ev):
    if bool(is_successful(ev["result"])):
        return "the corrector did not converge near the curve"
    return RESULTS[ev["result"]]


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
    if BOUNDARY_KINDS[kind] == "bifurcation":
        for p in branch.special:
            if p.kind == kind:
                return p
        raise ValueError(
            f"no {kind} on the branch from {a_name} = {branch.values[0]:.6g} to "
            f"{branch.values[-1]:.6g} ({branch.stopped})"
        )
    if branch.stopped.startswith(("passed", "reached")):
        raise ValueError(
            f"the branch from {a_name} = {branch.values[0]:.6g} reaches "
            f"{branch.values[-1]:.6g} without ending: no {kind} boundary before "
            f"search = {search:g}"
        )
    # The branch ends where its gaits stop verifying: the bisection of its step
    # leaves the last point within ~ds_min of that edge, where Newton with `b`
    # fixed puts it on the margin's zero (`bifurcation_curve` checks the kind).
    return BranchPoint(
        kind=kind,
        value=np.asarray(branch.values[-1]),
        state=np.asarray(branch.states[-1]),
        multipliers=np.asarray(branch.multipliers[-1]),
        index=len(branch.values) - 1,
    )
