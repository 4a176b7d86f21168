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
- Globalised by a trust region with Powell's dogleg step (as MINPACK's `hybrj`,
  with the exact Jacobian instead of Broyden updates): a trial point whose
  residual is not finite, or is the caller's large stand-in for a failed
  evaluation, is rejected like any other and the region shrinks. The first
  region is large, so where plain Newton converges this is plain Newton, at the
  same cost. (A backtracking line search along the Newton direction finds
  fewer of the gaits that exist: docs/reliability.md.)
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

#: A rejected step from a point whose Newton step is below this many tolerances
#: means the residual is at its noise floor: stop there.
_NOISE = 100.0

#: Accept a step whose actual decrease of |f|² is at least this fraction of the
#: decrease the linear model predicts (Nocedal & Wright, Algorithm 4.1: η ∈ [0, ¼)).
_ARMIJO = 1e-4


class _State(eqx.Module):
    y: jax.Array  # last accepted point
    f: jax.Array  # residual there
    jac: jax.Array  # its Jacobian
    aux: Any  # the function's auxiliary output there
    newton: jax.Array  # full Newton step from `y`
    trial: jax.Array  # next point to evaluate
    predicted: jax.Array  # decrease of |f|² the linear model predicts at `trial`
    radius: jax.Array  # trust-region radius (2-norm of the scaled step)
    diag: jax.Array  # variable scaling (MINPACK's `diag`): ones when unscaled
    first: jax.Array
    done: jax.Array
    result: optx.RESULTS
    rejected: jax.Array


def _sq(f):
    return jnp.sum(f * f)


def _dogleg(jac, f, newton, radius):
    """Powell's dogleg step for `min |f + J p|` with `|p| <= radius`."""
    n_norm = jnp.sqrt(_sq(newton))
    grad = jac.T @ f
    jg = jac @ grad
    t = _sq(grad) / jnp.maximum(_sq(jg), jnp.finfo(f.dtype).tiny)
    cauchy = -t * grad
    c_norm = jnp.sqrt(_sq(cauchy))
    # Along the dogleg from the Cauchy point to the Newton point: |c + τ d| = radius.
    d = newton - cauchy
    a, b, c = _sq(d), 2.0 * jnp.dot(cauchy, d), _sq(cauchy) - radius**2
    tau = (-b + jnp.sqrt(jnp.maximum(b * b - 4 * a * c, 0.0))) / jnp.maximum(
        2 * a, jnp.finfo(f.dtype).tiny
    )
    bent = cauchy + jnp.clip(tau, 0.0, 1.0) * d
    steepest = (
        -radius * grad / jnp.maximum(jnp.sqrt(_sq(grad)), jnp.finfo(f.dtype).tiny)
    )
    inside = jnp.isfinite(n_norm) & (n_norm <= radius)
    return jnp.where(inside, newton, jnp.where(c_norm >= radius, steepest, bent))


class DampedNewton(optx.AbstractRootFinder):
    """Newton's method in a trust region (Powell's dogleg), for `y` a 1-D array.

    A full Newton step is taken whenever it lies in the trust region and the
    residual falls as the linear model predicts; otherwise the step bends towards
    steepest descent of `|f|²` and the region shrinks. A trial point whose residual
    is not finite (or is a caller's large stand-in for a failed evaluation) is
    rejected like any other.

    - `rtol`, `atol`: stop when the Newton step at the accepted point is below
      `atol + rtol * |y|` in `norm` (default `optimistix.max_norm`), or below 100
      times that when the next trial point fails to decrease `|f|` (the noise floor
      of a residual computed by an ODE solve).
    - `initial_radius`: the first trust radius, relative to `1 + |y0|` (2-norm).
      The default 100 lets plain Newton run unhindered where it converges.
    - `min_radius`: give up (`RESULTS.nonlinear_divergence`) when the region has
      shrunk below this (relative to `1 + |y|`), or at once when the Jacobian at
      `y0` is not finite.
    - `own_jacobian`: `fn` returns its Jacobian itself, `fn(y, args) -> (f, (∂f/∂y,
      aux))` (static); `Solution.aux` is then `(∂f/∂y, aux)`. optimistix traces
      `fn` once as it stands (`eqx.filter_closure_convert`), and the solver's own
      `jax.jacfwd` then differentiates that trace: a function with an expensive
      primal trace (a diffrax solve whose derivative is a custom rule) is traced
      only once where it takes its own derivative. A caller may also take more
      tangents in the same pass. Off (default): `jax.jacfwd` of `fn`.
    - `scaled`: measure steps in MINPACK's variable scaling (`hybrj`'s mode 1):
      `|D p|`, `D` the largest column norms of the accepted Jacobians so far, so the
      region is an ellipsoid stretched along the coordinates the residual is least
      sensitive to (a boolean; may be traced). Off (default): the 2-norm, `D = 1`.

    The final `Solution.aux` is the auxiliary output at `Solution.value`, and
    `Solution.stats` holds `"jacobian"` (there) and `"rejected"` (rejected trial
    points over the solve).
    """

    rtol: float
    atol: float
    norm: Any = optx.max_norm
    initial_radius: float = 100.0
    min_radius: float = 1e-9
    scaled: bool = False
    own_jacobian: bool = eqx.field(static=True, default=False)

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
            newton=jnp.zeros_like(y),
            trial=y,
            predicted=jnp.asarray(1.0, y.dtype),
            radius=self.initial_radius * (1.0 + jnp.sqrt(_sq(y))),
            diag=jnp.ones_like(y),
            first=jnp.asarray(True),
            done=jnp.asarray(False),
            result=optx.RESULTS.successful,
            rejected=jnp.asarray(0),
        )

    def step(self, fn, y, args, options, state, tags):
        def evaluate(z):
            f, aux = fn(z, args)
            return f, (f, aux)

        if self.own_jacobian:
            f, aux = fn(state.trial, args)
            jac = aux[0]
        else:
            jac, (f, aux) = jax.jacfwd(evaluate, has_aux=True)(state.trial)
        finite = jnp.all(jnp.isfinite(f)) & jnp.all(jnp.isfinite(jac))
        actual = _sq(state.f) - _sq(f)
        ratio = actual / jnp.maximum(state.predicted, jnp.finfo(f.dtype).tiny)
        accept = state.first | (finite & (ratio > _ARMIJO))
        # Trust-region update (Nocedal & Wright, Algorithm 4.1), the step measured
        # in the scaling it was taken in.
        length = jnp.sqrt(_sq(state.diag * (state.trial - state.y)))
        radius = jnp.where(
            ~accept | (ratio < 0.25),
            0.25 * jnp.minimum(length, state.radius),
            jnp.where(
                (ratio > 0.75) & (length >= 0.99 * state.radius),
                2.0 * state.radius,
                state.radius,
            ),
        )

        def pick(new, old):
            return jax.tree_util.tree_map(
                lambda a, b: jnp.where(accept, a, b), new, old
            )

        y_acc, f_acc, jac_acc, aux_acc = pick(
            (state.trial, f, jac, aux), (state.y, state.f, state.jac, state.aux)
        )
        # The scaling: the largest column norms of the accepted Jacobians so far
        # (a zero or non-finite column scales by 1); ones when unscaled.
        cols = jnp.sqrt(jnp.sum(jac_acc * jac_acc, axis=0))
        cols = jnp.where(jnp.isfinite(cols) & (cols > 0), cols, 1.0)
        diag = jnp.where(
            self.scaled,
            jnp.where(state.first, cols, jnp.maximum(state.diag, cols)),
            state.diag,
        )
        # The first region: `initial_radius` relative to `1 + |D y0|`.
        radius = jnp.where(
            state.first,
            self.initial_radius * (1.0 + jnp.sqrt(_sq(diag * state.y))),
            radius,
        )
        newton = jnp.where(accept, -jnp.linalg.solve(jac_acc, f_acc), state.newton)
        # The dogleg in the scaled variables `D p`.
        step = _dogleg(jac_acc / diag, f_acc, newton * diag, radius) / diag
        predicted = _sq(f_acc) - _sq(f_acc + jac_acc @ step)
        scale = self.atol + self.rtol * jnp.abs(y_acc)
        size = self.norm(newton / scale)
        # At the noise floor of `fn` (an ODE solve is accurate to its tolerance) a
        # Newton step of a few tolerances cannot decrease |f| as predicted: a
        # rejected trial from a point whose Newton step is below 100 tolerances
        # ends the solve there (the caller's verification has the final word).
        converged = (accept & finite & (size < 1)) | (~accept & (size < _NOISE))
        # A start whose Jacobian is not finite gives no step at all.
        stalled = (radius < self.min_radius * (1.0 + jnp.sqrt(_sq(diag * y_acc)))) | (
            state.first & ~finite
        )
        result = optx.RESULTS.where(
            stalled & ~converged, optx.RESULTS.nonlinear_divergence, state.result
        )
        new_state = _State(
            y=y_acc,
            f=f_acc,
            jac=jac_acc,
            aux=aux_acc,
            newton=newton,
            trial=y_acc + step,
            predicted=predicted,
            radius=radius,
            diag=diag,
            first=jnp.asarray(False),
            done=converged | stalled,
            result=result,
            rejected=state.rejected + jnp.where(accept, 0, 1),
        )
        return y_acc, new_state, aux_acc

    def terminate(self, fn, y, args, options, state, tags):
        return state.done, state.result

    def postprocess(self, fn, y, aux, args, options, state, tags, result):
        return (
            state.y,
            state.aux,
            {"jacobian": state.jac, "rejected": state.rejected},
        )
