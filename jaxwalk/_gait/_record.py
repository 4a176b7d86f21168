"""The gait record: a periodic gait, its stability, how it was found, and its text."""

import equinox as eqx
import jax
import numpy as np
from jaxtyping import Array, Bool, Complex, Float, Int

from .._hybrid import StepRecord
from .._outputs import gait_dict
from .._results import RESULTS, code, is_successful
from .._strategies import Found

__all__ = ["Gait"]


class Gait(eqx.Module):
    """A periodic gait (a fixed point of `P^k`) and its stability.

    Fields (times in s, lengths in m, speeds in m/s; model units for
    `SimplestWalker`):

    - `state`: section state `(q1, q̇1, q̇2)` just after heel strike, rad and rad/s.
    - `period`: `k`, number of steps before the state repeats.
    - `step_time`, `step_length`: means over the `k` steps; the length is measured
      along the slope between successive foot contacts.
    - `speed`: mean *horizontal* speed (the paper's measure).
    - `slope_speed`: mean speed along the slope. `froude`: `speed² / (g L)`.
    - `multipliers`: eigenvalues of the Jacobian of `P^k` (autodiff), complex `(3,)`.
    - `spectral_radius`, `stable` (all |λ| < 1).
    - `foot_arc`: the largest angle between the stance leg and the slope normal
      over the period, rad: the walker rolls on `± foot_arc` of its foot circle.
      `min_hip_height`: the lowest hip height above the slope, m.
    - `swing_clearance`: the swing foot's lowest mid-swing height above the slope
      over the period, m (negative: it passes through the ground, which the paper's
      rule, checking knee lock and heel strike only, allows; +inf if the foot has no
      mid-swing minimum), and `swing_clearance_time`, when, s from that step's
      heel strike. `Integrator(min_swing_clearance=...)` makes a dip a failure.
    - `strategy`: which attempt found it, a `jaxwalk.Found` value (an integer
      array; `jaxwalk.STRATEGY_NAMES[strategy]` in words): Newton from the guess
      (`GUESS`), deflated Newton away from a root that is not a gait
      (`DEFLATED`), the same in a small trust region (`CAUTIOUS`) or from just
      beside that root (`BESIDE_ROOT`), plain Newton from the guess in a small
      scaled trust region (`SMALL_REGION`, after a stall), the homotopy from the anchor walker
      (`HOMOTOPY`), Newton from a walk of the released walker (`WALK`) or that
      walk's period-k attractor (`WALK_PERIOD`); see `find_gait`. `strides`:
      stride maps evaluated by the solve (each `P^k` with its Jacobian, and each
      step walked).
    - `residual`: `max |P^k(x) - x|`. `energy_error`: the period's energy balance,
      `(impact losses - M g sin γ × distance) / (M g sin γ × distance)`, relative
      (a verified gait is below `ENERGY_RTOL`). `steps`: the per-step
      `StepRecord`s, `(k, ...)`.
    - `result`: `RESULTS.successful` for a verified gait; otherwise why not. Float
      fields of a failed gait are NaN.
    """

    state: Float[Array, "*batch 3"]
    period: int = eqx.field(static=True)
    step_time: Float[Array, "*batch"]
    step_length: Float[Array, "*batch"]
    speed: Float[Array, "*batch"]
    slope_speed: Float[Array, "*batch"]
    froude: Float[Array, "*batch"]
    multipliers: Complex[Array, "*batch 3"]
    spectral_radius: Float[Array, "*batch"]
    stable: Bool[Array, "*batch"]
    foot_arc: Float[Array, "*batch"]
    min_hip_height: Float[Array, "*batch"]
    swing_clearance: Float[Array, "*batch"]
    swing_clearance_time: Float[Array, "*batch"]
    strategy: Int[Array, "*batch"]
    strides: Int[Array, "*batch"]
    residual: Float[Array, "*batch"]
    energy_error: Float[Array, "*batch"]
    steps: StepRecord
    result: RESULTS

    @property
    def ok(self) -> jax.Array:
        """Boolean array: a verified gait (elementwise for a batch of gaits)."""
        return is_successful(self.result)

    def to_dict(self) -> dict:
        """The gait as JSON-ready values with the units in the keys
        (`speed_m_per_s`; the convention of `Sweep.to_csv` and the CLI's
        `--json`), its result and the attempt that found it in words."""
        return gait_dict(
            self,
            result=RESULTS[self.result] or "verified",
            strategy=Found(int(self.strategy)).description,
        )

    def __str__(self):
        try:
            return _summary(self)
        except Exception:  # traced or batched: fall back to the dataclass repr
            return eqx.Module.__repr__(self)


def _summary(g):
    res = g.result
    msg = RESULTS[res] if np.ndim(code(res)) == 0 else "batched"
    ok = "verified" if msg == "" else f"FAILED: {msg}"
    mult = ", ".join(
        f"{complex(m).real:+.4f}{complex(m).imag:+.4f}j"
        for m in np.asarray(g.multipliers)
    )
    lines = [
        f"Gait (period {g.period}, {ok})",
        f"  speed (horizontal)  {float(g.speed):.6f} m/s",
        f"  speed (along slope) {float(g.slope_speed):.6f} m/s",
        f"  step time           {float(g.step_time):.6f} s",
        f"  step length         {float(g.step_length):.6f} m",
        f"  Froude number       {float(g.froude):.6f}",
        f"  state (q1, q1', q2') {np.array2string(np.asarray(g.state), precision=8)}",
        f"  Floquet multipliers {mult}",
        f"  spectral radius     {float(g.spectral_radius):.6f} "
        f"({'stable' if bool(g.stable) else 'UNSTABLE'})",
        f"  foot arc used       ±{float(g.foot_arc):.4f} rad, lowest hip "
        f"{float(g.min_hip_height):.4f} m",
        f"  swing clearance     {_clearance(g)}",
        f"  found by            {Found(int(g.strategy)).description} "
        f"({int(g.strides)} strides)",
        f"  residual            {float(g.residual):.2e}",
    ]
    return "\n".join(lines)


def _clearance(g):
    c = float(g.swing_clearance)
    if not np.isfinite(c):
        return "no mid-swing dip" if c > 0 else "n/a"
    where = "below" if c < 0 else "above"
    return (
        f"{c * 1e3:+.3f} mm ({where} the slope) at "
        f"{float(g.swing_clearance_time):.4f} s"
    )
