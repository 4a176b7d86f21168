"""The stride map's derivatives two ways: the variational equations with the event
time's correction at each impact (`Integrator(derivatives="variational")`, the
default) and forward-mode autodiff through the adaptive, event-located solve
(`derivatives="solver"`), each against central differences, on the simplest, the
compass and the GB/T kneed walker.

What is compared is the joint Jacobian of `(P(x), outputs)` over `(x, every float
field)` at the gait: the state Jacobian `∂P/∂x` (hence the Floquet multipliers)
and, through the implicit function theorem, `dx*/dp` and `dv/dp` of the fixed
point for every field. Both routes integrate with Dopri8 at rtol = atol = 1e-11.

Why the tolerances are what they are:
- The variational derivative is the exact derivative of the continuous flow,
  integrated to the tolerance. The solver's derivative is that of the
  discretisation: it also differentiates the step sizes the controller picked
  (functions of the start), an effect of the order of the local error. The two
  agree to 3e-9 to 2e-8 of the Jacobian's largest entry, and each column to ~3e-8
  of its own (measured); required 1e-6 of each column.
- Central differences of the stride map (step 1e-5 in units of each input):
  truncation ~h² ~1e-10, round-off ~(the map's error, ~1e-10 of its scale) / h
  ~1e-5 relative; measured 7e-9 (GB/T) to 7e-7 (simplest, whose map has entries
  of 80) of the largest entry; required 5e-6. Both routes sit equally far from
  the differences: the differences, not the routes, limit this check.
- Central differences of re-solved gaits (relative step 1e-4, Newton at 1e-10):
  the fixed point's and the speed's derivatives, to 1e-5 relative plus the
  quotient's noise, ten times 1e-10 / h (measured: within 3e-7 absolute).
  `test_sensitivity.py` checks the GB/T walker's speed gradient against re-solved
  differences to 1e-6 for every field.
"""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxwalk as jw
from jaxwalk._outputs import FIRST_ORDER
from jaxwalk._stride import flatten_fields, output_values, stride_power

WALKERS = ("simplest", "compass", "gbt")
SPEED = FIRST_ORDER.index("speed")


def _model(name):
    return {
        "simplest": jw.SimplestWalker(0.009),
        "compass": jw.CompassWalker(),
        "gbt": jw.presets.gb_female(),
    }[name]


def _joint(model, integrator):
    """The joint map `z = (x, fields) -> (P(x), outputs)` with its Jacobian, as one
    compiled program `z -> (Jacobian, value)` (the value is the Jacobian's primal:
    one program serves the derivatives and the differences)."""
    flat, rebuild = flatten_fields(model)

    def f(z):
        m = rebuild(z[3:])
        xk, records = stride_power(m, z[:3], 1, integrator)
        y = jnp.concatenate([xk, output_values(m, records)])
        return y, y

    return jax.jit(jax.jacfwd(f, has_aux=True)), np.asarray(flat)


def _fixed_point_derivatives(jac):
    """`(P_x, dx*/dp, dv/dp)` from a joint Jacobian `(3 + 5, 3 + n_fields)`."""
    px, pp = jac[:3, :3], jac[:3, 3:]
    dx = np.linalg.solve(np.eye(3) - px, pp)
    dv = jac[3:, :3] @ dx + jac[3:, 3:]
    return px, dx, dv


@pytest.fixture(scope="module", params=WALKERS)
def routes(request):
    name = request.param
    model = _model(name)
    gait = jw.find_gait(model)
    jf, flat = _joint(model, jw.Integrator())
    jf_solver, _ = _joint(model, jw.Integrator(derivatives="solver"))
    z = np.concatenate([np.asarray(gait.state), flat])
    return dict(
        name=name,
        model=model,
        gait=gait,
        f=lambda z: jf(z)[1],
        z=z,
        variational=np.asarray(jf(z)[0]),
        solver=np.asarray(jf_solver(z)[0]),
    )


def _rel(a, b):
    return np.max(np.abs(a - b)) / max(np.max(np.abs(b)), 1e-300)


def test_variational_and_solver_routes_agree(routes):
    v, s = routes["variational"], routes["solver"]
    assert np.all(np.isfinite(v)) and np.all(np.isfinite(s))
    # Column by column: each input's derivative to 1e-6 of its own scale.
    for j in range(v.shape[1]):
        scale = max(np.max(np.abs(s[:, j])), 1e-12)
        assert np.max(np.abs(v[:, j] - s[:, j])) <= 1e-6 * scale, (routes["name"], j)
    pv, dxv, dvv = _fixed_point_derivatives(v)
    ps, dxs, dvs = _fixed_point_derivatives(s)
    mv = np.sort_complex(np.linalg.eigvals(pv))
    ms = np.sort_complex(np.linalg.eigvals(ps))
    assert np.max(np.abs(mv - ms)) <= 1e-6 * max(np.max(np.abs(ms)), 1e-3)
    assert _rel(dxv, dxs) <= 1e-6
    assert _rel(dvv, dvs) <= 1e-6


def test_both_routes_match_central_differences_of_the_stride(routes):
    f, z = routes["f"], routes["z"]
    # Step 1e-5 in units of each input's size (1 for a zero field).
    h = 1e-5 * np.maximum(np.abs(z), 1.0)
    cols = []
    for i in range(z.size):
        e = np.zeros_like(z)
        e[i] = h[i]
        cols.append((np.asarray(f(z + e)) - np.asarray(f(z - e))) / (2 * h[i]))
    fd = np.stack(cols, axis=-1)
    scale = np.max(np.abs(fd))
    for route in ("variational", "solver"):
        err = np.max(np.abs(routes[route] - fd))
        assert err <= 5e-6 * scale, (routes["name"], route, err, scale)


# GB/T's re-solved differences are test_sensitivity.py's, for every field.
@pytest.mark.parametrize("routes", ["simplest", "compass"], indirect=True)
def test_both_routes_match_central_differences_of_resolved_gaits(routes):
    name, model, gait = routes["name"], routes["model"], routes["gait"]
    flat, rebuild = flatten_fields(model)
    flat = np.asarray(flat)

    def solved(p):
        g = jw.find_gait(rebuild(jnp.asarray(p)), guess=gait)
        return np.concatenate([np.asarray(g.state), [float(g.speed)]])

    fd, steps = [], []
    for i in range(flat.size):
        h = 1e-4 * max(abs(flat[i]), 1e-2)
        e = np.zeros_like(flat)
        e[i] = h
        fd.append((solved(flat + e) - solved(flat - e)) / (2 * h))
        steps.append(h)
    fd = np.stack(fd, axis=-1)
    for route in ("variational", "solver"):
        _, dx, dv = _fixed_point_derivatives(routes[route])
        exact = np.concatenate([dx, dv[SPEED : SPEED + 1]])
        for j in range(flat.size):
            # The re-solved gaits are converged to ~1e-10 (Newton's tol), so each
            # quotient carries ~1e-10 / h of noise: allowed ten times that.
            noise = 1e-9 / steps[j]
            err = np.max(np.abs(exact[:, j] - fd[:, j]))
            assert err <= 1e-5 * np.max(np.abs(fd[:, j])) + noise, (name, route, j)


# One walker suffices: the others run the same code.
@pytest.mark.parametrize("routes", ["simplest"], indirect=True)
def test_sensitivity_uses_the_variational_route_by_default(routes):
    # `jw.sensitivity` (the gait program, then the derivative program at the gait)
    # gives the fixed-point derivatives of the joint Jacobian above.
    model, gait = routes["model"], routes["gait"]
    sens = jw.sensitivity(model, "speed", guess=gait)
    _, _, dv = _fixed_point_derivatives(routes["variational"])
    flat_grad, _ = flatten_fields(sens.gradient)
    assert np.allclose(np.asarray(flat_grad), dv[SPEED], rtol=1e-9, atol=1e-12)


def test_integrator_rejects_an_unknown_route():
    with pytest.raises(ValueError, match="derivatives must be one of"):
        jw.Integrator(derivatives="adjoint")
    assert dataclasses.replace(jw.Integrator(), derivatives="solver").derivatives == (
        "solver"
    )
