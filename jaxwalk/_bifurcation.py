"""Bifurcation diagrams: the attractor visited at each parameter value, and the
period-1 branch with its stability."""

import equinox as eqx
import numpy as np
from jaxtyping import ArrayLike, Float

from ._config import entry_point
from ._gait import Gait
from ._integrator import Integrator
from ._models import AbstractWalker
from ._simulate import Simulation
from ._sweep import Sweep, sweep
from ._walk import RELEASE, Walk, release_state, walk

__all__ = ["Bifurcation", "bifurcation"]


class Bifurcation(eqx.Module):
    """What the walker does along one parameter.

    - `parameter`, `values` `(n,)`.
    - `branch`: the period-1 `Sweep` over `values` (gaits, multipliers, stability).
    - `attractor`: the batched `Walk` released near each period-1 gait (or from the
      nearest one that exists); `attractor.step_time[:, transient:]` and
      `attractor.sections[:, transient:, 0]` are the diagram's points.
    """

    parameter: str = eqx.field(static=True)
    values: np.ndarray
    branch: Sweep
    attractor: Walk

    def kinds(self) -> list[str]:
        """Per value: `"period-k"`, `"aperiodic ..."` or `"fell after n steps"`."""
        return self.attractor.kind()

    def visited(self, what: str = "step_time"):
        """`(values, observations)` flattened for a scatter plot of the kept steps:
        `what` is `"step_time"` (s), `"q1"` (rad) or `"speed"` (m/s)."""
        a = self.attractor
        kept = slice(a.transient, None)
        obs = {
            "step_time": np.asarray(a.step_time)[:, kept],
            "q1": np.asarray(a.sections)[:, kept, 0],
            "speed": np.asarray(a.speed)[:, kept],
        }
        if what not in obs:
            raise ValueError(f"what must be one of {', '.join(obs)}, got {what!r}")
        y = obs[what]
        x = np.repeat(self.values[:, None], y.shape[1], axis=1)
        keep = np.isfinite(y)
        return x[keep], y[keep]

    def __str__(self):
        lines = [f"Bifurcation diagram in {self.parameter} ({len(self.values)} values)"]
        stable = np.asarray(self.branch.gait.stable)
        for v, k, s, ok in zip(
            self.values, self.kinds(), stable, self.branch.ok, strict=True
        ):
            p1 = ("stable" if s else "unstable") if ok else "none"
            lines.append(f"  {v:<12.6g} period-1 gait: {p1:<9} attractor: {k}")
        return "\n".join(lines)


@entry_point
def bifurcation(
    model: AbstractWalker,
    parameter: str,
    values: Float[ArrayLike, " n"],
    *,
    guess: Float[ArrayLike, " 3"] | Gait | Simulation | None = None,
    steps: int = 400,
    transient: int | None = None,
    perturbation: float = RELEASE,
    max_period: int = 8,
    batch_size: int = 16,
    integrator: Integrator = Integrator(),
    progress: bool | None = False,
) -> Bifurcation:
    """A bifurcation diagram of `model` in `parameter` over `values`.

    For each value: the period-1 gait (warm-started `sweep`, with its multipliers),
    then a `walk` of `steps` steps released from that gait displaced by the relative
    `perturbation` (an unstable gait would otherwise be followed for a while by
    round-off alone); where no period-1 gait exists, from the nearest value's gait.
    The walk's kept steps (after `transient`, default `steps // 2`) are the attractor.
    `progress`: progress bars (`None`: only on a terminal).

    **Returns:** a [`Bifurcation`][jaxwalk.Bifurcation] (`kinds()`, `visited()`; `jaxwalk.plot` draws it).
    """
    branch = sweep(
        model,
        guess=guess,
        batch_size=batch_size,
        integrator=integrator,
        progress=progress,
        **{parameter: values},
    )
    axis = branch.axes[0]
    values = axis.values
    ok = branch.ok
    states = np.asarray(branch.gait.state)
    if ok.any():
        good = np.flatnonzero(ok)
        nearest = good[
            np.argmin(np.abs(np.arange(len(values))[:, None] - good[None]), axis=1)
        ]
        starts = release_state(states[nearest], perturbation)
    else:
        starts = None
    models = [
        axis.apply(model, float(v)) if not err else model
        for v, err in zip(values, branch.errors, strict=True)
    ]
    attractor = walk(
        models,
        starts,
        steps=steps,
        transient=transient,
        max_period=max_period,
        batch_size=batch_size,
        integrator=integrator,
        progress=progress,
    )
    bad = np.array([bool(e) for e in branch.errors])
    if bad.any():
        # A rejected value walked the base model as a stand-in: blank it out.
        def blank(a, fill):
            a = np.array(a, copy=True)
            a[bad] = fill
            return a

        attractor = eqx.tree_at(
            lambda w: (w.mean_speed, w.period, w.step_time, w.sections, w.speed),
            attractor,
            (
                blank(attractor.mean_speed, np.nan),
                blank(attractor.period, -1),
                blank(attractor.step_time, np.nan),
                blank(attractor.sections, np.nan),
                blank(attractor.speed, np.nan),
            ),
        )
    return Bifurcation(
        parameter=axis.name, values=values, branch=branch, attractor=attractor
    )
