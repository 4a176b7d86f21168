"""`jaxwalk.DampedNewton` on problems with known roots: where plain Newton
diverges or steps into an undefined region, the line search recovers; the aux and
Jacobian it returns belong to the returned point."""

import jax
import jax.numpy as jnp
import numpy as np
import optimistix as optx

import jaxwalk as jw


def _solve(fn, y0, solver, max_steps=60):
    return optx.root_find(
        fn, solver, jnp.asarray(y0), has_aux=True, max_steps=max_steps, throw=False
    )


def test_line_search_rescues_newton_on_arctan():
    # arctan's Newton iteration diverges from |y0| > 1.3917 (x_{k+1} = x_k -
    # (1 + x_k²) arctan x_k overshoots further each time); the root is 0.
    def fn(y, args):
        return jnp.arctan(y), None

    with jax.enable_x64(True):
        plain = _solve(fn, [2.0], optx.Newton(rtol=1e-12, atol=1e-12))
        damped = _solve(fn, [2.0], jw.DampedNewton(rtol=1e-12, atol=1e-12))
    assert plain.result != optx.RESULTS.successful or not np.isfinite(plain.value[0])
    assert damped.result == optx.RESULTS.successful
    assert abs(float(damped.value[0])) < 1e-12
    assert int(damped.stats["rejected"]) > 0


def test_undefined_trial_points_are_rejected():
    # log(y) = 1 from y0 = 10: the full Newton step lands at y = -3.03, where the
    # residual is NaN; the step is halved until it is defined and decreases |f|.
    def fn(y, args):
        return jnp.log(y) - 1.0, None

    with jax.enable_x64(True):
        plain = _solve(fn, [10.0], optx.Newton(rtol=1e-12, atol=1e-12))
        damped = _solve(fn, [10.0], jw.DampedNewton(rtol=1e-12, atol=1e-12))
    assert not np.isfinite(float(plain.value[0]))
    assert damped.result == optx.RESULTS.successful
    assert abs(float(damped.value[0]) - np.e) < 1e-11


def test_aux_and_jacobian_are_at_the_returned_point():
    def fn(y, args):
        f = jnp.stack([y[0] ** 2 - 2.0, y[0] * y[1] - 1.0])
        return f, {"f": f, "y": y}

    with jax.enable_x64(True):
        sol = _solve(fn, [1.0, 1.0], jw.DampedNewton(rtol=1e-13, atol=1e-13))
        jac = jax.jacfwd(lambda y: fn(y, None)[0])(sol.value)
    assert sol.result == optx.RESULTS.successful
    np.testing.assert_allclose(sol.value, [np.sqrt(2), 1 / np.sqrt(2)], rtol=1e-12)
    np.testing.assert_array_equal(sol.aux["y"], sol.value)
    np.testing.assert_allclose(sol.aux["f"], fn(sol.value, None)[0], atol=1e-15)
    np.testing.assert_allclose(sol.stats["jacobian"], jac, rtol=1e-14)


def test_no_root_is_a_failure_code_not_nan():
    # y² + 1 has no real root: the line search stalls (nonlinear_divergence) or
    # runs out of steps; either way a code, under vmap too.
    def fn(y, args):
        return y**2 + 1.0 + args, None

    def solve(shift):
        return optx.root_find(
            fn,
            jw.DampedNewton(rtol=1e-10, atol=1e-10),
            jnp.asarray([0.5]),
            args=shift,
            has_aux=True,
            max_steps=40,
            throw=False,
        )

    with jax.enable_x64(True):
        sols = jax.vmap(solve)(jnp.asarray([0.0, -2.0]))
    ok = np.asarray(sols.result == optx.RESULTS.successful)
    assert not ok[0] and ok[1]
    assert abs(float(sols.value[1, 0]) - 1.0) < 1e-9


def test_scaled_trust_region_does_not_see_the_units():
    # MINPACK's variable scaling (`scaled=True`): the region is measured in `|D p|`,
    # `D` the Jacobian's column norms, so stretching a coordinate by 1000 (metres to
    # millimetres) changes nothing but the units of the iterates. In the plain
    # 2-norm the stretched problem is another problem: more steps and rejections.
    def unit(y, args):
        return jnp.arctan(y) + 0.05 * jnp.arctan(y[::-1]), None

    stretch = jnp.asarray([1.0, 1000.0])

    def stretched(y, args):
        return unit(y / stretch, args)

    def solve(fn, y0, scaled):
        solver = jw.DampedNewton(rtol=1e-12, atol=1e-12, scaled=scaled)
        return _solve(fn, y0, solver)

    with jax.enable_x64(True):
        runs = {
            scaled: (
                solve(unit, [4.0, 3.0], scaled),
                solve(stretched, [4.0, 3e3], scaled),
            )
            for scaled in (False, True)
        }
    for a, b in runs.values():
        assert a.result == b.result == optx.RESULTS.successful
        assert np.max(np.abs(np.asarray(b.value / stretch))) < 1e-12
    a, b = runs[True]
    assert int(a.stats["num_steps"]) == int(b.stats["num_steps"])
    assert int(a.stats["rejected"]) == int(b.stats["rejected"]) > 0
    a, b = runs[False]
    assert int(b.stats["num_steps"]) > int(a.stats["num_steps"])


def test_a_jacobian_the_function_hands_over_gives_the_same_solve():
    # `own_jacobian`: the function returns its Jacobian (here the exact one, with
    # one more column of a parameter beside it, as the gait program's joint pass
    # does) instead of the solver differentiating it; iterates, Jacobian and aux
    # are the same, and the aux holds the Jacobian first.
    def fn(y, args):
        f = jnp.stack([y[0] ** 2 - 2.0 * args, y[0] * y[1] - 1.0])
        return f, {"y": y}

    def joint(y, args):
        z = jnp.concatenate([y, jnp.atleast_1d(args)])
        jac = jax.jacfwd(lambda z: fn(z[:2], z[2])[0])(z)
        f, aux = fn(y, args)
        return f, (jac[:, :2], {"y": y, "dp": jac[:, 2]})

    with jax.enable_x64(True):
        y0, p = jnp.array([3.0, 0.2]), jnp.asarray(1.5)
        solver = jw.DampedNewton(rtol=1e-13, atol=1e-13)
        plain = optx.root_find(fn, solver, y0, p, has_aux=True, throw=False)
        own = jw.DampedNewton(rtol=1e-13, atol=1e-13, own_jacobian=True)
        handed = optx.root_find(joint, own, y0, p, has_aux=True, throw=False)
    assert handed.result == optx.RESULTS.successful
    np.testing.assert_array_equal(handed.value, plain.value)
    np.testing.assert_array_equal(handed.stats["jacobian"], plain.stats["jacobian"])
    np.testing.assert_array_equal(handed.aux[0], plain.stats["jacobian"])
    assert int(handed.stats["num_steps"]) == int(plain.stats["num_steps"])
    # d f / d p at the root: (-2, 0).
    np.testing.assert_allclose(handed.aux[1]["dp"], [-2.0, 0.0], atol=1e-15)
