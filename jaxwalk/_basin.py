"""Basins of attraction: where walks released around a gait go.

A start is a section state `(q1, q̇1, q̇2)` near the gait's. Each start walks
`steps` steps (batched `walk`, `vmap` over starts) and is counted:

- `IN_BASIN` (1): it settles on this gait: after `steps` its section state is
  within `CAPTURED` of the gait's and still closing in (nearer than at the end
  of the transient), or already within `SETTLED` of it;
- `FELL` (0): the walker falls (or a step turns non-physical);
- `ELSEWHERE` (2): it walks on, but not onto this gait (another gait, a period-k
  or aperiodic attractor, or still far from the gait after `steps`).

`basin` walks a 2-D slice (two section coordinates varied on a grid, the third at
the gait's value); `basin_fraction` samples the 3-D box uniformly and reports the
fraction in the basin with a binomial confidence interval.
"""

import equinox as eqx
import numpy as np

from ._arguments import canonical_model
from ._config import entry_point
from ._find import find_gait
from ._gait import Gait
from ._integrator import WALKING, Integrator
from ._models import AbstractWalker
from ._walk import walk

__all__ = [
    "CAPTURED",
    "ELSEWHERE",
    "FELL",
    "IN_BASIN",
    "Basin",
    "basin",
    "basin_fraction",
    "classify_walks",
]

FELL, IN_BASIN, ELSEWHERE = 0, 1, 2
#: A walk settles on the gait when its last section state is within `CAPTURED` of
#: the gait's (max over components, relative to `1 + |x*|`) and nearer than at the
#: end of the transient, or within `SETTLED` of it. 1e-3 is inside the region where
#: the linearisation rules (a stable gait then attracts at its rate ρ: at slope
#: 0.18, ρ = 0.76, a walk there 60 steps from a 50 % offset is often still 1e-4
#: away) and far from any other gait (≳ 1e-2 away); 1e-5 is far above the walk
#: integrator's ~1e-8 offset from `find_gait`'s fixed point.
CAPTURED, SETTLED = 1e-3, 1e-5
#: Default walk: 60 steps, the last 20 kept. Long enough for a walk that will
#: settle to reach `CAPTURED` (tests/test_basin.py checks the outcomes against
#: single 200-step walks, which settle to 1e-6).
STEPS, TRANSIENT = 60, 40
_NAMES = ("q1", "q1dot", "q2dot")
_UNITS = ("rad", "rad/s", "rad/s")


class Basin(eqx.Module):
    """Walks released on a grid around a gait (`basin`).

    - `gait`: the gait (its `state` the centre).
    - `coordinates`: the two section coordinates varied, indices into `(q1, q̇1,
      q̇2)`; `values`: their grid values `((n0,), (n1,))` (rad, rad/s).
    - `starts` `(n0, n1, 3)`: the section states released.
    - `outcome` `(n0, n1)`: `IN_BASIN`, `FELL` or `ELSEWHERE` (module notes);
      `steps_walked` `(n0, n1)`.
    """

    gait: Gait
    coordinates: tuple = eqx.field(static=True)
    values: tuple
    starts: np.ndarray
    outcome: np.ndarray
    steps_walked: np.ndarray

    def fraction(self) -> float:
        """Fraction of the grid's starts that settle on the gait."""
        return float(np.mean(self.outcome == IN_BASIN))

    def __str__(self):
        a, b = (_NAMES[i] for i in self.coordinates)
        counts = [int(np.sum(self.outcome == k)) for k in (IN_BASIN, FELL, ELSEWHERE)]
        return (
            f"Basin slice in ({a}, {b}), {self.outcome.shape[0]} × "
            f"{self.outcome.shape[1]} starts: {counts[0]} settle on the gait "
            f"({100 * self.fraction():.1f} %), {counts[1]} fall, {counts[2]} go "
            "elsewhere"
        )


def classify_walks(w, state):
    """`IN_BASIN`, `FELL` or `ELSEWHERE` for each walk of a (batched) `Walk`, the
    gait's section state `state` `(3,)` (module notes)."""
    sections = np.asarray(w.sections)
    gap = np.max(np.abs(sections - state) / (1 + np.abs(state)), axis=-1)
    last, before = gap[..., -1], gap[..., w.transient]
    closing = (last <= CAPTURED) & (last < before)
    fell = np.asarray(w.fell)
    captured = ~fell & (closing | (last <= SETTLED))
    return np.where(fell, FELL, np.where(captured, IN_BASIN, ELSEWHERE))


def _centre(model, gait, tol):
    if gait is None:
        gait = find_gait(model, tol=tol)
    elif not isinstance(gait, Gait):
        raise ValueError(f"gait must be a jaxwalk.Gait or None, got {type(gait)}")
    if not bool(gait.ok) or gait.period != 1:
        raise ValueError("the basin needs a verified period-1 gait (find_gait's)")
    return gait, np.asarray(gait.state, dtype=float)


def _spans(span, state):
    spans = np.broadcast_to(np.asarray(span, dtype=float), (3,))
    if not np.all(np.isfinite(spans) & (spans > 0)):
        raise ValueError(f"span must be positive (relative to |x*|), got {span!r}")
    return spans * np.abs(state)


def _walks(model, starts, steps, transient, integrator, batch_size):
    return walk(
        model,
        starts,
        steps=steps,
        transient=transient,
        integrator=integrator,
        batch_size=batch_size,
    )


@entry_point
def basin(
    model: AbstractWalker,
    *,
    gait: Gait | None = None,
    coordinates: tuple[int, int] = (0, 1),
    span: float | tuple[float, float, float] = 0.5,
    n: int = 21,
    steps: int = STEPS,
    transient: int = TRANSIENT,
    tol: float = 1e-10,
    integrator: Integrator = WALKING,
    batch_size: int = 16,
) -> Basin:
    """Where walks released on a 2-D grid of section states around a gait go.

    **Arguments:** `gait`: the centre (default `find_gait(model)`); `coordinates`:
    two of `0, 1, 2` (`q1`, `q̇1`, `q̇2`), varied over `x*_i (1 ± span_i)` on an
    `n × n` grid (`span`: one number or three, relative to `|x*|`), the third
    coordinate at the gait's value; `steps`, `transient`, `integrator`,
    `batch_size`: the walks' (`walk`); `tol`: `find_gait`'s, for the default gait.

    **Returns:** a [`Basin`][jaxwalk.Basin] (module notes for the outcomes).
    """
    model = canonical_model(model)
    try:
        i, j = (int(c) for c in coordinates)
    except (TypeError, ValueError):
        i = j = -1
    if i == j or not {i, j} <= {0, 1, 2}:
        raise ValueError(
            f"coordinates must be two different indices of (q1, q1dot, q2dot), "
            f"e.g. (0, 1); got {coordinates!r}"
        )
    if not isinstance(n, int | np.integer) or n < 2:
        raise ValueError(f"n must be an integer >= 2, got {n!r}")
    gait, x = _centre(model, gait, tol)
    half = _spans(span, x)
    vi = np.linspace(x[i] - half[i], x[i] + half[i], n)
    vj = np.linspace(x[j] - half[j], x[j] + half[j], n)
    starts = np.repeat(x[None, None], n, 0).repeat(n, 1)
    starts[..., i] = vi[:, None]
    starts[..., j] = vj[None, :]
    w = _walks(model, starts.reshape(-1, 3), steps, transient, integrator, batch_size)
    return Basin(
        gait=gait,
        coordinates=(i, j),
        values=(vi, vj),
        starts=starts,
        outcome=classify_walks(w, x).reshape(n, n),
        steps_walked=np.asarray(w.steps_walked).reshape(n, n),
    )


@entry_point
def basin_fraction(
    model: AbstractWalker,
    *,
    gait: Gait | None = None,
    span: float | tuple[float, float, float] = 0.5,
    samples: int = 256,
    seed: int = 0,
    steps: int = STEPS,
    transient: int = TRANSIENT,
    tol: float = 1e-10,
    integrator: Integrator = WALKING,
    batch_size: int = 16,
) -> tuple[float, float, float]:
    """`(fraction, lower, upper)`: the fraction of the box `x* (1 ± span)` (all
    three section coordinates) whose starts settle on the gait, from `samples`
    uniform random starts (`seed`), and its 95 % (Wilson score) interval. Arguments
    as in `basin`."""
    model = canonical_model(model)
    if not isinstance(samples, int | np.integer) or samples < 1:
        raise ValueError(f"samples must be a positive integer, got {samples!r}")
    gait, x = _centre(model, gait, tol)
    half = _spans(span, x)
    rng = np.random.default_rng(seed)
    starts = x + rng.uniform(-1, 1, size=(int(samples), 3)) * half
    w = _walks(model, starts, steps, transient, integrator, batch_size)
    k = int(np.sum(classify_walks(w, x) == IN_BASIN))
    # Wilson's score interval at 95 %.
    z, m = 1.959963984540054, int(samples)
    p = k / m
    centre = (p + z * z / (2 * m)) / (1 + z * z / m)
    half = z * np.sqrt(p * (1 - p) / m + z * z / (4 * m * m)) / (1 + z * z / m)
    return p, float(centre - half), float(centre + half)
