"""A damped forward-mode Newton root finder for small dense systems (optimistix API).

`DampedNewton` is an `optimistix.AbstractRootFinder`, so it works with
`optimistix.root_find` like `optimistix.Newton`. It differs in three ways, each
for the stride map of a walker (a few inputs, each evaluation an ODE solve with
events):

- One evaluation per iteration gives the residual, its Jacobian (`jax.jacfwd`,
  materialised: `n` tangents in the same pass) and the auxiliary output. The final
  solution's `aux` and `stats["jacobian"]` are those *at the returned point*, so a
  caller needs no extra evaluation there (the Floquet multipliers of a gait come
  from that Jacobian).
- A backtracking line search on the residual's 2-norm (sufficient decrease,
  Armijo's rule with `c = 1e-4`): a trial point whose residual is not finite, or
  is the caller's large stand-in for a failed evaluation, is rejected like any
  other, and the step is halved. A full Newton step that decreases the residual
  is always taken first, so where plain Newton converges monotonically this is
  plain Newton, at the same cost.
- Termination on the Newton step at the accepted point: stop when the next step
  `|J⁻¹ f|` is below `atol + rtol |y|` in the max norm (the estimated error of
  the returned point), not after taking it.
"""

from typing import Any

import equinox as eqx
import jax
import jax.numpy as jnp
import optimistix as optx

__all__ = ["DampedNewton"]

#: Armijo's sufficient-decrease constant (Nocedal & Wright, Sec. 3.1: 1e-4).
_ARMIJO = 1e-4


class _State(eqx.Module):
    y: jax.Array  # last accepted point
    f: jax.Array  # residual there
    jac: jax.Array  # its Jacobian
    aux: Any  # the function's auxiliary output there
    step: jax.Array  # Newton step from `y` (full length)
    trial: jax.Array  # next point to evaluate
    alpha: jax.Array  # step length of `trial` along `step`
    first: jax.Array
    done: jax.Array
    result: optx.RESULTS
    backtracks: jax.Array


def _norm(f):
    return jnp.sqrt(jnp.sum(f * f))


class DampedNewton(optx.AbstractRootFinder):
    """Newton's method with a backtracking line search, for `y` a 1-D array.

    - `rtol`, `atol`: stop when the Newton step at the accepted point is below
      `atol + rtol * |y|` in `norm` (default `optimistix.max_norm`).
    - `min_step`: give up (`RESULTS.nonlinear_divergence`) when backtracking has
      halved the step below this fraction of the Newton step.

    The final `Solution.aux` is the auxiliary output at `Solution.value`, and
    `Solution.stats` holds `"jacobian"` (there) and `"backtracks"` (rejected
    trial points over the solve).
    """

    rtol: float
    atol: float
    norm: Any = optx.max_norm
    min_step: float = 1.0 / 64

    def init(self, fn, y, args, options, f_struct, aux_struct, tags):
        if jnp.ndim(y) != 1:
            raise ValueError(f"DampedNewton needs a 1-D array y, got shape {y.shape}")
        n = y.shape[0]
        zeros_aux = jax.tree_util.tree_map(
            lambda s: jnp.zeros(s.shape, s.dtype), aux_struct
        )
        return _State(
            y=y,
            f=jnp.full(f_struct.shape, jnp.inf, f_struct.dtype),
            jac=jnp.zeros((n, n), y.dtype),
            aux=zeros_aux,
            step=jnp.zeros_like(y),
            trial=y,
            alpha=jnp.asarray(1.0, y.dtype),
            first=jnp.asarray(True),
            done=jnp.asarray(False),
            result=optx.RESULTS.successful,
            backtracks=jnp.asarray(0),
        )

    def step(self, fn, y, args, options, state, tags):
        def evaluate(z):
            f, aux = fn(z, args)
            return f, (f, aux)

        jac, (f, aux) = jax.jacfwd(evaluate, has_aux=True)(state.trial)
        finite = jnp.all(jnp.isfinite(f)) & jnp.all(jnp.isfinite(jac))
        decrease = _norm(f) <= (1.0 - _ARMIJO * state.alpha) * _norm(state.f)
        accept = state.first | (finite & decrease)

        def pick(new, old):
            return jax.tree_util.tree_map(
                lambda a, b: jnp.where(accept, a, b), new, old
            )

        y_acc, f_acc, jac_acc, aux_acc = pick(
            (state.trial, f, jac, aux), (state.y, state.f, state.jac, state.aux)
        )
        newton_step = -jnp.linalg.solve(jac_acc, f_acc)
        step = jnp.where(accept, newton_step, state.step)
        alpha = jnp.where(accept, 1.0, 0.5 * state.alpha)
        scale = self.atol + self.rtol * jnp.abs(y_acc)
        converged = accept & finite & (self.norm(step / scale) < 1)
        stalled = alpha < self.min_step
        result = optx.RESULTS.where(
            stalled & ~converged, optx.RESULTS.nonlinear_divergence, state.result
        )
        new_state = _State(
            y=y_acc,
            f=f_acc,
            jac=jac_acc,
            aux=aux_acc,
            step=step,
            trial=y_acc + alpha * step,
            alpha=alpha,
            first=jnp.asarray(False),
            done=converged | stalled,
            result=result,
            backtracks=state.backtracks + jnp.where(accept, 0, 1),
        )
        return y_acc, new_state, aux_acc

    def terminate(self, fn, y, args, options, state, tags):
        return state.done, state.result

    def postprocess(self, fn, y, aux, args, options, state, tags, result):
        return (
            state.y,
            state.aux,
            {"jacobian": state.jac, "backtracks": state.backtracks},
        )
