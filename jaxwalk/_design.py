"""The fastest stable walker: maximise walking speed over body measures within
bounds, subject to a stability margin on the period-1 gait,

    maximise v(p)  over  lo ≤ p ≤ hi  subject to  ρ(p) ≤ ρ_max,

`v` the gait's horizontal speed (m/s), `ρ` its spectral radius (the largest
|Floquet multiplier|), both functions of the design `p` through the fixed point.

- **Exact gradients.** `sensitivity` gives `dv/d field` and `dρ/d field` by implicit
  differentiation at the fixed point; the chain rule through the design's axes
  (`jax.jacfwd` of their `apply` maps, plain arithmetic) gives `d/dp`.
- **The method.** SciPy's SLSQP in box-scaled coordinates `u = (p - lo) / (hi -
  lo) ∈ [0, 1]ⁿ`, objective `-v / v₀`, constraint `ρ_max - ρ ≥ 0`. Each evaluation
  starts Newton from the gait of the evaluated design nearest in `u`. A trial design
  with no verified period-1 gait gets a worse objective and a violated constraint,
  so the line search backs away from it.
- **No feasible design.** If SLSQP ends with `ρ > ρ_max`, a second solve minimises
  `ρ` over the box: the answer is then the least spectral radius the bounds allow,
  and `Design.feasible` is false.
- **The KKT check.** At the answer, the constraints within `ACTIVE` of their bound
  are active. Their multipliers `μ` in `∇v = Σ μ_j ∇g_j` (`g_j ≤ 0` the active
  constraints, gradients in `u`) come from least squares; `Design.kkt_residual` is
  `|∇v - Σ μ_j ∇g_j| / |∇v|`, and a maximum has every `μ_j ≥ 0`. The radius
  multiplier, divided back out of `u`, is a shadow price: the speed gained per unit
  of `ρ_max`, m/s.
"""

import dataclasses

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import ArrayLike, Float

from ._arguments import canonical_model
from ._axes import as_axis, compose, measure
from ._config import entry_point
from ._gait import Gait, multiplier_derivatives, radius_gradient
from ._integrator import Integrator
from ._models import AbstractWalker
from ._sensitivity import sensitivity
from ._simulate import Simulation
from ._stride import flatten_fields

__all__ = ["ACTIVE", "Design", "fastest_stable"]

#: A constraint is active within this distance of its bound: in `u` (a fraction of
#: the box's width) for a bound, in `ρ` for the radius. SLSQP meets active
#: constraints to ~1e-10; 1e-6 counts a variable pinned by its bound, not one that
#: stopped near it.
ACTIVE = 1e-6
#: `Design.kkt_ok`: the largest relative stationarity residual, and the most
#: negative multiplier, of a KKT point. The gradients are exact to ~1e-8 relative
#: (gait tolerance 1e-10), and SLSQP stops at `ftol` 1e-10 on `v / v₀`: a true
#: optimum lands near 1e-6; 1e-4 leaves room and still rejects a point where a free
#: variable's gradient has not vanished.
KKT_RESIDUAL = 1e-4
#: Objective and margins at a trial design with no verified gait: worse than any
#: design with a gait (the objective is `-v / v₀ ≈ -1`), and infeasible.
_LOST_OBJECTIVE, _LOST_MARGIN = 1.0, -1.0


class Design(eqx.Module):
    """The fastest walker found within bounds (`fastest_stable`).

    - `parameters`: the design's names, in the order they are applied; `values`,
      `lower`, `upper`: `(n,)`, in each parameter's units.
    - `model`: the walker at `values`; `gait`: its verified period-1 `Gait`.
    - `speed` (m/s), `spectral_radius`; `max_radius`: `ρ_max` (`None`:
      unconstrained).
    - `speed_gradient`, `radius_gradient`: `(n,)`, exact `dv/dp` (m/s per unit of
      `p`) and `dρ/dp` (per unit of `p`).
    - `active`: the active constraints, `"NAME upper"`, `"NAME lower"` or
      `"spectral_radius"`; `multipliers`: their KKT multipliers in that order (m/s
      per unit of `p` for a bound, m/s per unit of `ρ_max` for the radius);
      `kkt_residual`: relative (module notes).
    - `feasible`: `ρ ≤ ρ_max` holds; `converged`: SLSQP's own verdict; `message`;
      `iterations`: SLSQP iterations; `evaluations`: designs solved.
    - `history`: `(k, n + 2)`: each iterate's values, speed and spectral radius.
    """

    parameters: tuple = eqx.field(static=True)
    values: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    model: eqx.Module
    gait: Gait
    speed: float
    spectral_radius: float
    max_radius: float | None
    speed_gradient: np.ndarray
    radius_gradient: np.ndarray
    active: tuple = eqx.field(static=True)
    multipliers: np.ndarray
    kkt_residual: float
    feasible: bool
    converged: bool
    message: str = eqx.field(static=True)
    iterations: int
    evaluations: int
    history: np.ndarray

    @property
    def kkt_ok(self) -> bool:
        """A KKT point: residual below `KKT_RESIDUAL`, no multiplier below -1e-6."""
        return bool(
            self.kkt_residual < KKT_RESIDUAL and np.all(self.multipliers >= -1e-6)
        )

    def __str__(self):
        limit = (
            "unconstrained"
            if self.max_radius is None
            else f"spectral radius ≤ {self.max_radius:g}"
        )
        lines = [
            f"Fastest walker ({limit}): {self.speed:.6f} m/s, spectral radius "
            f"{self.spectral_radius:.6f}"
            + ("" if self.feasible else " (no design in the bounds meets the limit)"),
            f"  {'parameter':<24}{'value':>12}{'lower':>10}{'upper':>10}"
            f"{'dv/dp':>12}{'dρ/dp':>12}",
        ]
        for i, name in enumerate(self.parameters):
            lines.append(
                f"  {name:<24}{self.values[i]:>12.6g}{self.lower[i]:>10.4g}"
                f"{self.upper[i]:>10.4g}{self.speed_gradient[i]:>12.5g}"
                f"{self.radius_gradient[i]:>12.5g}"
            )
        act = ", ".join(
            f"{a} (μ {m:.4g})"
            for a, m in zip(self.active, self.multipliers, strict=True)
        )
        lines += [
            f"  active: {act or 'none'}",
            f"  KKT residual {self.kkt_residual:.2e} "
            f"({'a KKT point' if self.kkt_ok else 'not a KKT point'}); "
            f"{self.iterations} iterations, {self.evaluations} designs solved; "
            f"{self.message}",
        ]
        return "\n".join(lines)


@eqx.filter_jit
def _field_jacobian(model, applies, p):
    """`d fields / d p`, `(n_fields, n)` in `flatten_fields` order."""
    return jax.jacfwd(lambda q: flatten_fields(compose(model, applies, q))[0])(p)


def _cofactors(a):
    """Cofactor matrix of a 3 × 3 matrix (`d det(a) / d a`)."""
    return np.stack([np.cross(a[1], a[2]), np.cross(a[2], a[0]), np.cross(a[0], a[1])])


def stability_margins(jac, djac, max_radius):
    """`(g (6,), dg (6, k))`: every multiplier has `|λ| ≤ max_radius` iff all of `g ≥
    0` (the Jury conditions on the characteristic polynomial of `DP / ρ_max`), with
    their derivatives from `djac` `(3, 3, k)`.

    With `A = DP / ρ_max` and `z³ - t z² + m z - d` its characteristic polynomial
    (`t = tr A`, `m` the sum of its principal 2 × 2 minors, `d = det A`):
    `P(1) = 1 - t + m - d` (a multiplier through `+ρ_max`: the fold's test),
    `-P(-1) = 1 + t + m + d` (through `-ρ_max`: period doubling), `1 ∓ d`, and
    `1 - d² ∓ (d t - m)` (a complex pair through `|λ| = ρ_max`: Neimark–Sacker).
    Unlike `ρ = max |λ|` these are smooth where the largest multiplier changes, so a
    second multiplier approaching the limit is seen before it takes over."""
    a = np.asarray(jac, dtype=float) / max_radius
    da = np.asarray(djac, dtype=float) / max_radius
    t, dt = np.trace(a), np.einsum("iik->k", da)
    m = 0.5 * (t**2 - np.trace(a @ a))
    dm = t * dt - np.einsum("ij,jik->k", a, da)
    d = np.linalg.det(a)
    dd = np.einsum("ij,ijk->k", _cofactors(a), da)
    q, dq = d * t - m, d * dt + t * dd - dm
    g = np.array(
        [1 - t + m - d, 1 + t + m + d, 1 - d, 1 + d, 1 - d * d - q, 1 - d * d + q]
    )
    dg = np.stack(
        [
            -dt + dm - dd,
            dt + dm + dd,
            -dd,
            dd,
            -2 * d * dd - dq,
            -2 * d * dd + dq,
        ]
    )
    return g, dg


@dataclasses.dataclass
class _Point:
    """One solved design: `dv`, `drho` and `dg` (the stability margins') are with
    respect to `p`."""

    u: np.ndarray
    p: np.ndarray
    model: eqx.Module
    gait: Gait
    speed: float
    rho: float
    dv: np.ndarray
    fields: np.ndarray  # d fields / d p
    drho: np.ndarray | None = None
    g: np.ndarray | None = None
    dg: np.ndarray | None = None


class _Problem:
    """The designs solved so far (by `u`), each from the nearest one's gait."""

    def __init__(self, model, applies, lo, hi, guess, tol, integrator, max_radius):
        self.model, self.applies = model, applies
        self.lo, self.width = lo, hi - lo
        self.guess, self.tol, self.integrator = guess, tol, integrator
        self.max_radius = max_radius
        self.points = {}  # u.tobytes() -> _Point, or None: no verified gait
        self.solved = []

    def at(self, u, *, second=False):
        """The `_Point` at `u` (with the multipliers' derivatives if `second` or a
        radius limit is set), or `None` without a verified period-1 gait."""
        u = np.clip(np.asarray(u, dtype=float), 0.0, 1.0)
        key = u.tobytes()
        if key not in self.points:
            self.points[key] = self._solve(u)
        pt = self.points[key]
        limit = self.max_radius
        if pt is not None and pt.drho is None and (second or limit is not None):
            jac, djac = multiplier_derivatives(
                pt.model, pt.gait.state, 1, self.integrator
            )
            jac, djac = np.asarray(jac), np.asarray(djac) @ pt.fields
            if not (np.all(np.isfinite(jac)) and np.all(np.isfinite(djac))):
                # (A NaN from a failed check inside the second-order pass: the
                # design counts as one without a gait.)
                self.points[key] = None
                self.solved.remove(pt)
                return None
            pt.drho = radius_gradient(jac, djac)
            if limit is not None:
                pt.g, pt.dg = stability_margins(jac, djac, limit)
        return pt

    def best(self, key):
        """The solved design smallest in `key` whose second-order pass succeeds
        (one did at the start)."""
        for q in sorted(self.solved, key=key):
            pt = self.at(q.u, second=True)
            if pt is not None:
                return pt
        raise RuntimeError("no solved design has finite multiplier derivatives")

    def _solve(self, u):
        p = self.lo + u * self.width
        try:
            m = canonical_model(compose(self.model, self.applies, jnp.asarray(p)))
        except ValueError:  # a non-physical body (the axis says why)
            return None
        guess = self.guess
        if self.solved:
            near = min(self.solved, key=lambda q: float(np.sum((q.u - u) ** 2)))
            guess = near.gait.state
        s = self._speed(m, guess)
        if not bool(s.gait.ok) and guess is not None:
            s = self._speed(m, None)
        if not bool(s.gait.ok) or s.gait.period != 1:
            return None
        fields = np.asarray(_field_jacobian(self.model, self.applies, jnp.asarray(p)))
        pt = _Point(
            u=u,
            p=p,
            model=m,
            gait=s.gait,
            speed=float(s.value),
            rho=float(s.gait.spectral_radius),
            dv=np.asarray(flatten_fields(s.gradient)[0]) @ fields,
            fields=fields,
        )
        self.solved.append(pt)
        return pt

    def _speed(self, m, guess):
        return sensitivity(
            m,
            "speed",
            guess=guess,
            tol=self.tol,
            integrator=self.integrator,
            throw=False,
        )


def _check(model, bounds, start, max_radius):
    if not isinstance(bounds, dict) or not bounds:
        raise ValueError(
            "bounds must be a dict {name: (lower, upper)} of model fields or derived "
            "axes, e.g. {'leg_length': (0.77, 0.87), 'foot_radius_fraction': "
            f"(0.38, 0.42)}}; got {bounds!r}"
        )
    axes = []
    for name, pair in bounds.items():
        try:
            lo, hi = (float(v) for v in pair)
        except (TypeError, ValueError):
            raise ValueError(
                f"bounds[{name!r}] must be (lower, upper), got {pair!r}"
            ) from None
        if not (np.isfinite(lo) and np.isfinite(hi) and lo < hi):
            raise ValueError(
                f"bounds[{name!r}] = ({lo:g}, {hi:g}): give finite lower < upper"
            )
        axes.append((as_axis(model, name, [lo]), name, lo, hi))
    unknown = set(start or {}) - set(bounds)
    if unknown:
        raise ValueError(
            f"start names {sorted(unknown)} are not in bounds ({', '.join(bounds)})"
        )
    if max_radius is not None:
        try:
            good = bool(np.isfinite(float(max_radius)) and float(max_radius) > 0)
        except (TypeError, ValueError):
            good = False
        if not good:
            raise ValueError(
                f"max_radius must be a positive number or None, got {max_radius!r}"
            )
    # The axes' own order: `foot_radius_fraction` is taken of the final leg.
    axes.sort(key=lambda t: t[0].order)
    return axes


class _KKT(eqx.Module):
    """The first-order optimality conditions at a box maximum: the `active`
    constraints (an index `i`: upper bound, `-1 - i`: lower bound, `None`: the
    radius), their `multipliers`, and the stationarity `residual` (relative)."""

    active: list
    multipliers: np.ndarray
    residual: float


def _kkt(grad, u, radius_normal) -> _KKT:
    """`_KKT` of a maximum of a function with gradient `grad` (in `u`) over the
    box, and `radius_normal` (`∇ρ` in `u`, or `None`) the active radius limit's
    normal."""
    n = u.size
    active, normals = [], []
    for i in range(n):
        if u[i] >= 1 - ACTIVE:
            active.append(i), normals.append(np.eye(n)[i])
        elif u[i] <= ACTIVE:
            active.append(-1 - i), normals.append(-np.eye(n)[i])
    if radius_normal is not None:
        active.append(None), normals.append(radius_normal)
    norm = np.linalg.norm(grad)
    if not normals:
        return _KKT(active, np.zeros(0), 1.0 if norm > 0 else 0.0)
    a = np.stack(normals, axis=1)
    mu, *_ = np.linalg.lstsq(a, grad, rcond=None)
    return _KKT(active, mu, float(np.linalg.norm(grad - a @ mu) / max(norm, 1e-300)))


@entry_point
def fastest_stable(
    model: AbstractWalker,
    bounds: dict[str, tuple[float, float]],
    *,
    max_radius: float | None = 0.9,
    start: dict[str, float] | None = None,
    guess: Float[ArrayLike, " 3"] | Gait | Simulation | None = None,
    tol: float = 1e-10,
    integrator: Integrator = Integrator(),
    max_iterations: int = 60,
    ftol: float = 1e-10,
) -> Design:
    """The fastest period-1 gait over a box of body measures with `ρ ≤ max_radius`.

    `fastest_stable(gb_female(slope=0.17), {"leg_length": (0.77, 0.87),
    "shank_ratio": (0.42, 0.46), "foot_radius_fraction": (0.38, 0.42)})`.

    **Arguments:**

    - `bounds`: `{name: (lower, upper)}`, each name a model field (`"slope"`,
      `"hip_mass"`, ...) or a derived axis (`"leg_length"`, `"shank_ratio"`,
      `"foot_radius_fraction"`, `"shank_length_fixed_leg"`), applied in the axes'
      order (`foot_radius_fraction` is taken of the final leg).
    - `max_radius`: the stability limit on the spectral radius (default 0.9, a
      margin below 1); `None` maximises the speed over the box alone.
    - `start`: `{name: value}` for the first design (default: the model's own
      values, clipped to the box); `guess`: the gait there, as in `find_gait`.
    - `tol`, `integrator`: as in `find_gait`; `max_iterations`, `ftol`: SLSQP's
      (`ftol` on `v / v₀`).

    **Returns:** a [`Design`][jaxwalk.Design]: the design, its gait, speed and radius with exact
    gradients, the active constraints and the KKT check (module notes).

    **Raises:** `ValueError` for bad bounds, or no verified period-1 gait at the
    start.
    """
    from scipy.optimize import minimize

    model = canonical_model(model)
    axes = _check(model, bounds, start, max_radius)
    names = tuple(t[1] for t in axes)
    lo, hi = np.array([t[2] for t in axes]), np.array([t[3] for t in axes])
    width = hi - lo
    start = dict(start or {})
    p0 = np.array([start.get(n, measure(model, n)) for n in names], dtype=float)
    u0 = np.clip((p0 - lo) / width, 0.0, 1.0)
    limit = None if max_radius is None else float(max_radius)
    applies = tuple(t[0].apply for t in axes)
    problem = _Problem(model, applies, lo, hi, guess, tol, integrator, limit)
    first = problem.at(u0)
    if first is None:
        raise ValueError(
            "no verified period-1 gait at the start design "
            f"{dict(zip(names, (lo + u0 * width).round(6).tolist(), strict=True))}: "
            "pass start= (a design inside the bounds that walks) or guess="
        )
    v0 = first.speed
    history = []

    def record(u):
        pt = problem.at(u)
        if pt is not None:
            history.append([*pt.p, pt.speed, pt.rho])

    # SLSQP's functions of u: speed (scaled by v₀) or radius, the margins.
    def f(u, what):
        pt = problem.at(u, second=what == "rho")
        if pt is None:  # worse than every design with a gait
            if what == "speed":
                return _LOST_OBJECTIVE
            return 2 * max(q.rho for q in problem.solved) + 1
        return -pt.speed / v0 if what == "speed" else pt.rho

    def df(u, what):
        pt = problem.at(u, second=what == "rho")
        if pt is None:
            return np.zeros(u.size)
        return (-pt.dv / v0 if what == "speed" else pt.drho) * width

    def margins(u):
        pt = problem.at(u)
        return np.full(6, _LOST_MARGIN) if pt is None else pt.g

    def dmargins(u):
        pt = problem.at(u)
        return np.zeros((6, u.size)) if pt is None else pt.dg * width

    def slsqp(u_start, what, constraints):
        return minimize(
            f,
            u_start,
            args=(what,),
            jac=df,
            method="SLSQP",
            bounds=[(0.0, 1.0)] * u_start.size,
            constraints=constraints,
            options={"maxiter": int(max_iterations), "ftol": float(ftol)},
            callback=record,
        )

    record(u0)
    stable = (
        [] if limit is None else [{"type": "ineq", "fun": margins, "jac": dmargins}]
    )
    res = slsqp(u0, "speed", stable)
    iterations, converged, message = int(res.nit), bool(res.success), str(res.message)
    pt = problem.at(res.x, second=True)
    if pt is None:  # ended on a design without a gait: the best one solved
        pt = problem.best(lambda q: (limit is not None and q.rho > limit, -q.speed))
        converged, message = False, f"{message} (it ended on a design without a gait)"
    feasible = limit is None or pt.rho <= limit + ACTIVE
    if feasible:
        # A maximum of v; the radius limit is active within ACTIVE of it.
        on_limit = limit is not None and pt.rho >= limit - ACTIVE
        normal = pt.drho * width if on_limit else None
        kkt = _kkt(pt.dv * width, pt.u, normal)
    else:
        # No stable design found: the least spectral radius in the box, a
        # maximum of -ρ.
        least = problem.best(lambda q: q.rho)
        res = slsqp(least.u, "rho", [])
        iterations += int(res.nit)
        q = problem.at(res.x, second=True)
        pt = q if q is not None and q.rho <= least.rho else least
        converged = bool(res.success)
        message = (
            f"no design in the bounds has spectral radius ≤ {limit:g}; the least "
            f"found is {pt.rho:.6g} ({res.message})"
        )
        kkt = _kkt(-pt.drho * width, pt.u, None)
    index, mu, residual = kkt.active, kkt.multipliers, kkt.residual
    # Out of u: a bound's multiplier per unit of p; the radius's is per unit of ρ
    # already (its normal is ∇ρ in u).
    mu = mu / np.array(
        [1.0 if i is None else width[i if i >= 0 else -1 - i] for i in index]
    )
    active = tuple(
        "spectral_radius"
        if i is None
        else f"{names[i]} upper"
        if i >= 0
        else f"{names[-1 - i]} lower"
        for i in index
    )
    return Design(
        parameters=names,
        values=pt.p,
        lower=lo,
        upper=hi,
        model=pt.model,
        gait=pt.gait,
        speed=pt.speed,
        spectral_radius=pt.rho,
        max_radius=limit,
        speed_gradient=pt.dv,
        radius_gradient=pt.drho,
        active=active,
        multipliers=mu,
        kkt_residual=residual,
        feasible=bool(feasible),
        converged=converged,
        message=message,
        iterations=iterations,
        evaluations=len(problem.solved),
        history=np.asarray(history),
    )
