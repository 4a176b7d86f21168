"""Pseudo-arclength continuation of gait branches, with their bifurcations.

A branch is the curve `F(x, p) = P^k(x; p) - x = 0` in `(x, p)`. Each step predicts
along the tangent (the null vector of `[∂F/∂x  ∂F/∂p]`, the implicit derivative
`dx*/dp` up to scale), then corrects with Newton on `F = 0` plus the arclength
condition `t · (y - y_pred) = 0`, so it passes through folds where `p` turns back.
Three test functions mark bifurcations (`test_function`): `det(DP - I)` changes
sign at a fold (a multiplier through +1), `det(DP + I)` at a period doubling
(through -1), and a third at a Neimark–Sacker point (a complex pair through the
unit circle; a real pair with product 1 changes its sign too, and is not kept).
Each is located by the secant method along the branch to the corrector's
tolerance.
"""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import optimistix as optx

from ._arguments import canonical_model
from ._axes import DERIVED, SetField, measure, program_apply
from ._cache import cached
from ._config import entry_point
from ._find import find_gait
from ._gait import Gait, verify_gait
from ._hybrid import Integrator
from ._results import is_successful
from ._stride import finite_residual, stride_outputs, stride_power

__all__ = [
    "Branch",
    "BranchPoint",
    "complex_pair",
    "continuation",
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


# ----------------------------------------------------------------- compiled kernels
#: Parameter scale floor: the continuation coordinate is `p / max(|start|, this)`.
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


def test_function(kind, dp):
    """The test function of a bifurcation `kind` at the stride Jacobian `dp`
    `(n, n)`: `det(DP - I)` for a fold, `det(DP + I)` for a period doubling, and
    for a Neimark–Sacker point `det² - tr·det + m₂ - 1` (`m₂` the sum of the
    principal 2×2 minors; 3×3 only), zero when two multipliers have product 1 (a
    complex pair on the unit circle, or a real pair `λ, 1/λ`: a neutral saddle)."""
    eye = jnp.eye(dp.shape[0], dtype=dp.dtype)
    if kind == "fold":
        return jnp.linalg.det(dp - eye)
    if kind == "period_doubling":
        return jnp.linalg.det(dp + eye)
    if kind == "neimark_sacker":
        det, tr = jnp.linalg.det(dp), jnp.trace(dp)
        minors = 0.5 * (tr**2 - jnp.trace(dp @ dp))
        return det * det - tr * det + minors - 1.0
    raise ValueError(f"no test function for {kind!r}")


def _residual(model, apply, scale, period, integrator, y):
    m = apply(model, y[3] * scale)
    xk, records = stride_power(m, y[:3], period, integrator)
    return xk - y[:3], (m, records)


@cached("continuation-evaluate")
@eqx.filter_jit
def _evaluate(model, apply, scale, period, tol, integrator, y):
    """Jacobian `(3, 4)`, multipliers, outputs and verification at branch point `y`."""
    jac, (m, records) = jax.jacfwd(
        lambda z: _residual(model, apply, scale, period, integrator, z), has_aux=True
    )(y)
    residual = jnp.max(
        jnp.abs(_residual(model, apply, scale, period, integrator, y)[0])
    )
    result, _ = verify_gait(m, y[:3], records, residual, tol, period)
    dp = jac[:, :3] + jnp.eye(3)
    mult = jnp.linalg.eigvals(dp)
    out = stride_outputs(m, records)
    return dict(
        jac=jac,
        multipliers=mult,
        fold=test_function("fold", dp),
        pd=test_function("period_doubling", dp),
        ns=test_function("neimark_sacker", dp),
        speed=out["speed"],
        step_time=out["step_time"],
        result=result,
    )


@cached("continuation-correct")
@eqx.filter_jit
def _correct(model, apply, scale, period, tol, max_steps, integrator, y_pred, t):
    """Newton on `[F(y); t · (y - y_pred)] = 0` from `y_pred`."""

    def g(y, _):
        f, _aux = _residual(model, apply, scale, period, integrator, y)
        f = finite_residual(f)
        return jnp.concatenate([f, jnp.dot(t, y - y_pred)[None]])

    sol = optx.root_find(
        g,
        optx.Newton(rtol=tol, atol=tol),
        y_pred,
        max_steps=max_steps,
        throw=False,
    )
    ok = (sol.result == optx.RESULTS.successful) & jnp.all(jnp.isfinite(sol.value))
    return sol.value, ok, sol.stats["num_steps"]


def _corrected(model, args, tol, integrator, y_pred, t):
    """`_correct` from NumPy inputs: `(y as NumPy, converged, Newton steps)`."""
    y, ok, n = _correct(
        model, *args, tol, 20, integrator, jnp.asarray(y_pred), jnp.asarray(t)
    )
    return np.asarray(y), ok, n


def null_tangent(jac, previous):
    """Unit null vector of an `(n, n + 1)` Jacobian, oriented along `previous`."""
    _, _, vt = np.linalg.svd(np.asarray(jac))
    t = vt[-1]
    return -t if np.dot(t, previous) < 0 else t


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
    model,
    parameter: str,
    *,
    stop: float,
    start: float | None = None,
    guess=None,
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
    - `guess`, `period`, `tol`, `integrator`, `strategy`: as in `find_gait`, which
      finds the first point (the branch follows the gait it returns: with the walk
      fallback, a period-k gait when no period-1 gait is found).
    - `ds`, `ds_min`, `ds_max`: arclength steps in the scaled coordinates
      `(x, p / scale)`, `scale = max(|start|, 1e-3)`; halved on a failed correction,
      grown after an easy one.
    - `max_points`: most branch points.

    **Returns:** a `Branch` with its folds and period doublings located (to the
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
    scale = max(abs(start), SCALE_FLOOR)
    m0 = canonical_model(apply(model, start))
    gait = find_gait(
        m0, guess, period=period, tol=tol, integrator=integrator, strategy=strategy
    )
    period = gait.period
    # The scale goes into the compiled programs as an array, not a Python float
    # (a static value): every start value would otherwise compile them again; a
    # field parameter goes in as its index (`program_apply`), so a walker class's
    # continuations in any field share the programs.
    args = (program_apply(model, apply), np.asarray(scale), int(period))
    y = np.concatenate([np.asarray(gait.state), [start / scale]])
    direction = np.sign(stop - start)
    ev = _evaluate(model, *args, tol, integrator, jnp.asarray(y))
    t = null_tangent(ev["jac"], np.array([0, 0, 0, direction]))
    if t[3] * direction < 0:
        t = -t
    pts = [(y, ev)]
    arc = [0.0]
    special = []
    stopped = f"reached max_points = {max_points}"
    while len(pts) < max_points:
        y_new, ok, n_iter, ev_new = None, False, 0, None
        while ds >= ds_min:
            y_try, ok, n_iter = _corrected(model, args, tol, integrator, y + ds * t, t)
            if bool(ok):
                ev_new = _evaluate(model, *args, tol, integrator, jnp.asarray(y_try))
                # Accept a verified gait that stayed near the prediction.
                gap = np.linalg.norm(y_try - (y + ds * t))
                close = gap < NEAR * ds + NEAR_FLOOR
                if _ok(ev_new["result"]) and close:
                    y_new = y_try
                    break
            ds /= 2
        if y_new is None:
            stopped = (
                "no verified gait beyond the last point (the step size fell below "
                f"ds_min = {ds_min:g}); the walker falls or the branch ends here"
            )
            break
        t_new = null_tangent(ev_new["jac"], t)
        for kind, key in _KINDS:
            if np.sign(float(ev[key])) != np.sign(float(ev_new[key])):
                point = _locate(
                    model,
                    args,
                    tol,
                    integrator,
                    kind,
                    key,
                    y,
                    t,
                    ev,
                    y_new,
                    len(pts) - 1,
                )
                # A product-1 pair that is real is a neutral saddle, no bifurcation.
                if kind != "neimark_sacker" or complex_pair(point.multipliers):
                    special.append(point)
        arc.append(arc[-1] + float(np.linalg.norm(y_new - y)))
        y, t, ev = y_new, t_new, ev_new
        pts.append((y, ev))
        if int(n_iter) <= EASY:
            ds = min(ds * GROW, ds_max)
        if (y[3] * scale - stop) * direction >= 0:
            stopped = f"passed stop = {stop:g}"
            break
    ys = np.stack([p[0] for p in pts])
    evs = [p[1] for p in pts]
    mult = np.stack([np.asarray(e["multipliers"]) for e in evs])
    return Branch(
        parameter=name,
        period=int(period),
        values=ys[:, 3] * scale,
        states=ys[:, :3],
        speed=np.array([float(e["speed"]) for e in evs]),
        step_time=np.array([float(e["step_time"]) for e in evs]),
        multipliers=mult,
        stable=np.max(np.abs(mult), axis=1) < 1,
        arclength=np.array(arc),
        special=tuple(special),
        stopped=stopped,
        model=model,
        apply=apply,
        scale=scale,
    )


#: The bifurcations a branch is searched for: `(BranchPoint.kind, _evaluate key)`.
_KINDS = (("fold", "fold"), ("period_doubling", "pd"), ("neimark_sacker", "ns"))
#: A multiplier with |Im| above this is one of a complex pair.
_COMPLEX = 1e-7


def complex_pair(multipliers):
    return bool(np.max(np.abs(np.imag(multipliers))) > _COMPLEX)


#: Locating a test function's zero along the arc: at most this many secant steps,
#: stopping when the bracket (in arclength, scaled coordinates) is below
#: `_LOCATE_TOL`; Illinois steps converge superlinearly, in ~10 steps in practice.
_LOCATE_ITERATIONS = 40
_LOCATE_TOL = 1e-12


def _locate(model, args, tol, integrator, kind, key, y, t, ev, y_end, index):
    """Secant (regula falsi, Illinois) on the test function along the arc from `y`."""
    s_lo, s_hi = 0.0, float(np.dot(y_end - y, t))
    f_lo = float(ev[key])
    ev_hi = _evaluate(model, *args, tol, integrator, jnp.asarray(y_end))
    f_hi = float(ev_hi[key])
    best_y, best_ev = y_end, ev_hi
    side = 0
    for _ in range(_LOCATE_ITERATIONS):
        s = s_hi - f_hi * (s_hi - s_lo) / (f_hi - f_lo)
        y_s, ok, _ = _corrected(model, args, tol, integrator, y + s * t, t)
        if not bool(ok):
            s = 0.5 * (s_lo + s_hi)
            y_s, ok, _ = _corrected(model, args, tol, integrator, y + s * t, t)
        if not bool(ok):
            # Not on the branch: its test function says nothing. Keep the last
            # corrected point (the bracket's end at worst).
            break
        ev_s = _evaluate(model, *args, tol, integrator, jnp.asarray(y_s))
        f_s = float(ev_s[key])
        best_y, best_ev = y_s, ev_s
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
    scale = float(args[1])
    return BranchPoint(
        kind=kind,
        value=np.asarray(best_y[3] * scale, dtype=float),
        state=best_y[:3],
        multipliers=np.asarray(best_ev["multipliers"]),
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
    offsets=(0.01, 0.03, 0.1),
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
    doubling) and its first verified period-`2k` gait, ready for
    `continuation(model, ..., guess=gait, period=2k)`.

    **Raises:** `ValueError` if `point` is not a period doubling; `RuntimeError` if
    no period-`2k` gait is found.
    """
    if point.kind != "period_doubling":
        raise ValueError(f"can only switch at a period doubling, got a {point.kind}")
    from ._walk import walk

    m_pd = canonical_model(branch.model_at(point.value))
    jac = jax.jacfwd(lambda x: stride_power(m_pd, x, branch.period, integrator)[0])(
        jnp.asarray(point.state)
    )
    w, v = np.linalg.eig(np.asarray(jac))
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
