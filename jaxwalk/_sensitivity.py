"""Exact derivatives of gait outputs by implicit differentiation of the fixed point."""

from dataclasses import replace

import equinox as eqx
import numpy as np
import optimistix as optx
from jaxtyping import Array, ArrayLike, Float

from ._arguments import prepare, raise_if_failed
from ._config import entry_point
from ._find import is_traced, solve_with_strategy
from ._gait import (
    Gait,
    derivatives_at,
    gait_derivatives,
    multiplier_derivatives,
    solve_gait,
)
from ._integrator import Integrator
from ._models import AbstractWalker
from ._outputs import FIRST_ORDER, GAIT, SENSITIVE, derivative_unit
from ._simulate import Simulation
from ._strategies import Strategy, as_plan, as_strategy

__all__ = ["OUTPUTS", "Sensitivity", "sensitivity"]

#: Gait outputs that `sensitivity` differentiates, with their units.
OUTPUTS = {q.name: q.label for q in SENSITIVE}


class Sensitivity(eqx.Module):
    """Derivatives of one gait output with respect to every model field.

    - `output`: which output (a key of `jaxwalk.OUTPUTS`); `value`: its value.
    - `gradient`: a model-shaped pytree; each field holds `d output / d field`
      (output units per field unit).
    - `elasticity`: model-shaped; `(field / output) · d output / d field`, the
      percentage change of the output per percent change of the field.
    - `gait`: the verified `Gait` the derivatives are taken at.
    """

    output: str = eqx.field(static=True)
    value: Float[Array, "*batch"]
    gradient: eqx.Module
    elasticity: eqx.Module
    gait: Gait

    def table(self):
        """Rows `(field, derivative, elasticity)`, largest |elasticity| first."""
        rows = []
        for name in self.gradient.__dataclass_fields__:
            rows.append(
                (
                    name,
                    float(getattr(self.gradient, name)),
                    float(getattr(self.elasticity, name)),
                )
            )
        return sorted(rows, key=lambda r: -abs(r[2]) if np.isfinite(r[2]) else 0)

    def to_dict(self) -> dict:
        """`{"output", "unit", "value", "rows"}`: the value and, per field (largest
        |elasticity| first), `d output / d field` with its unit and the elasticity."""
        unit = GAIT[self.output].unit
        rows = [
            {
                "field": f,
                "derivative": d,
                "unit": derivative_unit(unit, f),
                "elasticity": e,
            }
            for f, d, e in self.table()
        ]
        return {
            "output": self.output,
            "unit": unit,
            "value": float(self.value),
            "rows": rows,
        }

    def __str__(self):
        try:
            unit = GAIT[self.output].unit
            rows = [
                (f, f"{d:#.6g}", derivative_unit(unit, f), f"{e:#.4g}")
                for f, d, e in self.table()
            ]
            width = max([len(u) for _, _, u, _ in rows] + [4])
            lines = [
                f"d {self.output} / d field at {self.output} = {float(self.value):#.6g} "
                f"{OUTPUTS[self.output]}",
                f"  {'field':<16}{'derivative':>14}  {'unit':<{width}}{'elasticity':>12}",
            ]
            for name, d, u, e in rows:
                lines.append(f"  {name:<16}{d:>14}  {u:<{width}}{e:>12}")
            return "\n".join(lines)
        except Exception:
            return eqx.Module.__repr__(self)


def _at_given_gait(model, guess, opts, at):
    """The derivative program's `Derivatives` at a `Gait` guess that is already this
    walker's gait (concrete, verified here, its stride returning it to within
    Newton's `tol`, the period asked for), else `None`. Newton from such a guess
    would stop within `tol` of it: the gait program is skipped."""
    if not isinstance(guess, Gait) or guess.period != opts.period:
        return None
    if is_traced(model, guess) or np.ndim(guess.ok) or not bool(guess.ok):
        return None
    out = at(guess)
    x = np.asarray(out.gait.state)
    close = float(out.gait.residual) <= opts.tol * (1 + np.max(np.abs(x)))
    return out if bool(out.gait.ok) and close else None


@entry_point
def sensitivity(
    model: AbstractWalker,
    output: str = "speed",
    *,
    guess: Float[ArrayLike, " 3"] | Gait | Simulation | None = None,
    period: int = 1,
    tol: float = 1e-10,
    max_steps: int = 40,
    integrator: Integrator = Integrator(),
    root_finder: optx.AbstractRootFinder | None = None,
    strategy: "str | Strategy" = "auto",
    throw: bool = True,
) -> Sensitivity:
    """Derivative of a gait output with respect to every floating-point model field.

    Implicit differentiation through the fixed point `x* = P^k(x*, p)`:
    `dx*/dp = (I - ∂P/∂x)⁻¹ ∂P/∂p`, then the chain rule through the output, from one
    forward pass of the stride over `(x*, every field)` at the converged gait; no
    finite differences and no unrolled Newton. Works under `jax.jit` and `jax.vmap`
    (with `throw=False`); `jax.grad` of a `find_gait` output gives the same numbers.
    Two compiled programs: `find_gait`'s, then the derivatives at its gait (no
    Newton); the spectral radius (a second derivative of the stride map) adds the
    multipliers' program, `fastest_stable`'s. A `Gait` guess that is already this
    walker's gait (its stride returns it to within `tol`) skips the first.

    **Arguments:** `model`; `output`, one of [`OUTPUTS`][jaxwalk.OUTPUTS] (`"speed"`,
    `"slope_speed"`, `"step_time"`, `"step_length"`, `"froude"`,
    `"spectral_radius"`); the remaining options as in [`find_gait`][jaxwalk.find_gait].

    **Returns:** a [`Sensitivity`][jaxwalk.Sensitivity]. Where no verified gait exists its float fields are
    NaN and `gait.result` says why.

    **Raises:** `ValueError` for an unknown output; `RuntimeError` if `throw=True` and
    no verified gait is found.
    """
    if output not in OUTPUTS:
        raise ValueError(
            f"unknown output {output!r}; choose one of {', '.join(OUTPUTS)}"
        )
    args = prepare(model, guess, period, tol, max_steps, integrator, root_finder)
    model, x0, opts = args.model, args.x0, args.opts
    outputs = ("spectral_radius",) if output == "spectral_radius" else FIRST_ORDER

    # The gait comes from the program `find_gait` runs; the derivatives from a
    # second, smaller one at its state (no Newton). A caller who has found the
    # gait has compiled the first already. All outputs share the first-order
    # derivative program; the spectral radius's gradient comes from the
    # multipliers' program beside it (`derivatives_at`).
    def solve(m, x, p, plan):
        return solve_gait(m, x, replace(opts, period=p), plan), None

    def at(g):
        return derivatives_at(model, g.state, outputs, replace(opts, period=g.period))

    out = _at_given_gait(model, guess, opts, at)
    if out is None:
        # Both programs compile (a first call) or load from the store side by
        # side: the derivative program's (for a gait state shaped as `x0`) while
        # the gait program's compiles or loads and runs.
        if as_strategy(strategy).compiled:
            solve_gait.ahead(model, x0, opts, strategy)
        gait_derivatives.ahead(
            model, x0, FIRST_ORDER, opts, as_plan("auto"), at_guess=True
        )
        if output == "spectral_radius":
            multiplier_derivatives.ahead(model, x0, opts.period, opts.integrator)
        gait, _ = solve_with_strategy(model, x0, opts, strategy, solve)
        if throw:
            gait = raise_if_failed(gait)
        out = at(gait)
    else:
        gait = out.gait
    # A gait that failed has a NaN state, so `out` is NaN too.
    return Sensitivity(
        output=output,
        value=out.values[output],
        gradient=out.gradients[output],
        elasticity=out.elasticities[output],
        gait=gait,
    )
