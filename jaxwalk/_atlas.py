"""The stability atlas: where in a plane of two parameters a stable period-1 gait
exists, how fast it walks, and what bounds the region.

A sweep solves the gait on the grid (speed, multipliers, result codes). Between
neighbouring grid points along the first parameter, a sign change of a test
function (`test_function` of the multipliers: fold, period doubling,
Neimark–Sacker), or a verified gait next to one that fails a physical check
(a `Constraint`'s `code`), is a crossing of a boundary; a verified gait next to a point
with no gait at all may have a fold between them, or, when there is none, the end
of its family at a physical check (found by continuing the family across the
cell). From the first crossing of each kind not yet near a traced curve,
`bifurcation_curve` follows that boundary across the plane, so the boundaries are
exact curves, not the grid's staircase.
"""

import equinox as eqx
import numpy as np
from jaxtyping import ArrayLike

from ._arguments import canonical_model
from ._axes import as_axis, measure
from ._boundary import BOUNDARY_KINDS, bifurcation_curve
from ._config import entry_point
from ._continuation import BranchPoint
from ._integrator import Integrator
from ._kinds import KINDS, Bifurcation, Constraint, boundary_kind
from ._models import AbstractWalker
from ._results import code
from ._sweep import Sweep, sweep

__all__ = ["Atlas", "atlas"]

#: A crossing closer than this many grid cells (in each parameter) to a point of a
#: curve already traced is that curve's, and is not traced again.
_COVERED = 1.5


class Atlas(eqx.Module):
    """Stable period-1 gaits in a plane of two parameters (`atlas`).

    - `parameters`: the two axis names; `values`: their grid values `((na,), (nb,))`.
    - `speed` (m/s), `spectral_radius` `(na, nb)`: NaN where no verified gait.
    - `exists`, `stable` `(na, nb)` bool: a verified gait; one with all |λ| < 1.
    - `curves`: the boundaries traced (`Curve`s, with their kinds).
    - `sweep`: the grid's `Sweep` (gaits, result codes).
    - `base`: the walker's own `(a, b)` (`measure`; NaN where it has none).
    """

    parameters: tuple = eqx.field(static=True)
    values: tuple
    speed: np.ndarray
    spectral_radius: np.ndarray
    exists: np.ndarray
    stable: np.ndarray
    curves: tuple
    sweep: Sweep
    base: np.ndarray

    def stable_fraction(self) -> float:
        """Fraction of the grid points with a stable period-1 gait."""
        return float(np.mean(self.stable))

    def fastest_stable(self):
        """`(a, b, speed m/s)` of the fastest stable grid point (NaNs if none)."""
        v = np.where(self.stable, self.speed, -np.inf)
        if not np.isfinite(v).any():
            return (np.nan, np.nan, np.nan)
        i, j = np.unravel_index(np.argmax(v), v.shape)
        return (float(self.values[0][i]), float(self.values[1][j]), float(v[i, j]))

    def __str__(self):
        a, b = self.parameters
        lines = [
            f"Atlas in ({a}, {b}): {self.speed.shape[0]} × {self.speed.shape[1]} "
            f"grid, gaits at {int(self.exists.sum())} points, stable at "
            f"{int(self.stable.sum())} ({100 * self.stable_fraction():.1f} %)"
        ]
        fa, fb, fv = self.fastest_stable()
        if np.isfinite(fv):
            lines.append(
                f"  fastest stable grid point: {a} {fa:.6g}, {b} {fb:.6g}, {fv:.6f} m/s"
            )
        lines += [f"  {c}" for c in self.curves]
        return "\n".join(lines)


def _crossings(values_a, values_b, states, mult, ok, codes, kinds):
    """Boundary crossings between neighbours along the first parameter:
    `[(BoundaryKind, BranchPoint at the verified side, b value, cell)]`."""
    kinds = [boundary_kind(k) for k in kinds]
    # (A bifurcation's test function from the multipliers: the product it equals.)
    tests = {
        k.name: k.of_multipliers(mult) for k in kinds if isinstance(k, Bifurcation)
    }
    constraint_codes = {int(code(k.code)) for k in KINDS if isinstance(k, Constraint)}
    out = []
    for j, b in enumerate(values_b):
        for i in range(len(values_a) - 1):
            both = ok[i, j] and ok[i + 1, j]
            for kind in kinds:
                one = ok[i, j] != ok[i + 1, j]
                if isinstance(kind, Bifurcation) and kind.ends_family and one:
                    # A fold ends the gaits: a verified point next to one with no
                    # gait (no check failing) may have one between them.
                    src = i if ok[i, j] else i + 1
                    failed = codes[i + 1 if ok[i, j] else i, j]
                    if failed in constraint_codes:
                        continue
                    value, state = values_a[src], states[src, j]
                elif isinstance(kind, Bifurcation):
                    f = tests[kind.name][:, j]
                    if not both or np.sign(f[i]) == np.sign(f[i + 1]):
                        continue
                    if not (kind.genuine(mult[i, j]) or kind.genuine(mult[i + 1, j])):
                        continue
                    s = f[i] / (f[i] - f[i + 1])  # linear zero in the cell
                    value = values_a[i] + s * (values_a[i + 1] - values_a[i])
                    state = states[i, j] + s * (states[i + 1, j] - states[i, j])
                    src = i
                else:
                    limit = int(code(kind.code))
                    if ok[i, j] and not ok[i + 1, j] and codes[i + 1, j] == limit:
                        src = i
                    elif ok[i + 1, j] and not ok[i, j] and codes[i, j] == limit:
                        src = i + 1
                    else:
                        continue
                    value, state = values_a[src], states[src, j]
                point = BranchPoint(
                    kind=kind.name,
                    value=np.asarray(value, dtype=float),
                    state=np.asarray(state, dtype=float),
                    multipliers=np.asarray(mult[src, j]),
                    index=int(src),
                )
                out.append((kind, point, float(b), (i, j)))
    return out


def _covered(curves, kind, a, b, cell):
    for c in curves:
        if c.kind != kind:
            continue
        gap = np.abs(c.points - np.asarray([a, b])) / cell
        if np.any(np.all(gap <= _COVERED, axis=1)):
            return True
    return False


def _field_value(model, name):
    try:
        return measure(model, name)
    except ValueError:
        return np.nan


def _trace(model, kind, names, **options):
    """`bifurcation_curve`, or `None` where its start does not converge."""
    try:
        return bifurcation_curve(model, kind, names, **options)
    except (ValueError, RuntimeError):
        return None


@entry_point
def atlas(
    model: AbstractWalker,
    a: tuple[str, ArrayLike],
    b: tuple[str, ArrayLike],
    *,
    kinds: tuple[str, ...] = tuple(BOUNDARY_KINDS),
    max_points: int = 60,
    ds: float = 0.05,
    ds_max: float = 0.2,
    tol: float = 1e-10,
    integrator: Integrator = Integrator(),
    batch_size: int = 16,
    progress: bool | None = False,
) -> Atlas:
    """The region of stable period-1 gaits in the plane of two parameters.

    `atlas(walker, ("slope", np.linspace(0.1, 0.24, 15)), ("foot_radius",
    np.linspace(0.2, 0.45, 12)))`: a `sweep` on the grid, then every boundary the
    grid crosses (`kinds`, default all of `BOUNDARY_KINDS`) followed across the
    plane by `bifurcation_curve` (module notes).

    **Arguments:** `a`, `b`: `(name, values)` of a model field or derived axis, the
    values increasing; `max_points`, `ds`, `ds_max`: per curve direction, as in
    `bifurcation_curve` (the curves stay inside the grid's box); `tol`,
    `integrator`, `batch_size`, `progress`: as in `sweep`.

    **Returns:** an [`Atlas`][jaxwalk.Atlas]. A boundary whose start does not converge is left out
    (the grid still shows the region); a boundary crossed between two grid lines
    and nowhere else on the grid is not seen.
    """
    model = canonical_model(model)
    (a_name, va), (b_name, vb) = a, b
    va, vb = (np.asarray(v, dtype=float).ravel() for v in (va, vb))
    for name, v in ((a_name, va), (b_name, vb)):
        if v.size < 2 or np.any(np.diff(v) <= 0):
            raise ValueError(
                f"{name}: give at least two increasing values, got {v.tolist()}"
            )
    unknown = set(kinds) - set(BOUNDARY_KINDS)
    if unknown:
        raise ValueError(
            f"unknown boundary kinds {sorted(unknown)}; choose from "
            f"{', '.join(BOUNDARY_KINDS)}"
        )
    kinds = tuple(k for k in kinds if boundary_kind(k).missing(model) is None)
    s = sweep(
        model,
        **{a_name: va, b_name: vb},
        tol=tol,
        integrator=integrator,
        batch_size=batch_size,
        progress=progress,
    )
    g = s.gait
    ok = np.asarray(s.ok)
    mult = np.asarray(g.multipliers)
    rho = np.where(ok, np.asarray(g.spectral_radius), np.nan)
    stable = ok & (np.nan_to_num(rho, nan=np.inf) < 1)
    states = np.asarray(g.state)
    codes = code(g.result)
    cell = np.array([np.ptp(va) / (va.size - 1), np.ptp(vb) / (vb.size - 1)])
    options = dict(
        bounds=((va[0], va[-1]), (vb[0], vb[-1])),
        ds=ds,
        ds_max=ds_max,
        max_points=max_points,
        tol=tol,
        integrator=integrator,
    )
    constraints = [k for k in kinds if isinstance(boundary_kind(k), Constraint)]
    apply_a = as_axis(model, a_name, [0.0]).apply
    curves = []
    for kind, point, value_b, (i, _) in _crossings(
        va, vb, states, mult, ok, codes, kinds
    ):
        a0 = float(point.value)
        if _covered(curves, kind.name, a0, value_b, cell):
            continue
        c = _trace(
            model,
            kind,
            (a_name, b_name),
            start=point,
            value_b=value_b,
            max_shift=2 * cell[0],
            **options,
        )
        if c is None and isinstance(kind, Bifurcation) and kind.ends_family:
            # No fold in the cell: the family may end at a physical check, which
            # the sweep saw as Newton not converging (its warm start was past the
            # end). Continue the family from the verified side across the cell.
            far = va[i + 1] if point.index == i else va[i]
            for k in constraints:
                if _covered(curves, k, a0, value_b, cell):
                    break
                c = _trace(
                    canonical_model(apply_a(model, a0)),
                    k,
                    (a_name, b_name),
                    search=float(far),
                    value_b=value_b,
                    guess=point.state,
                    **options,
                )
                if c is not None:
                    break
        if c is None or not c.complex.all():
            # (Somewhere a real pair with product 1, a neutral saddle: not a
            # Neimark–Sacker curve, module notes, nor a stability boundary.)
            continue
        curves.append(c)
    return Atlas(
        parameters=(a_name, b_name),
        values=(va, vb),
        speed=np.where(ok, np.asarray(g.speed), np.nan),
        spectral_radius=rho,
        exists=ok,
        stable=stable,
        curves=tuple(curves),
        sweep=s,
        base=np.array([_field_value(model, a_name), _field_value(model, b_name)]),
    )
