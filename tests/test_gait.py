"""find_gait: summaries, period-k gaits, several gaits, result codes and errors."""

import os
import subprocess
import sys

import diffrax
import numpy as np
import optimistix as optx
import pytest

import jaxwalk as jw


def test_summary_reports_speed_and_stability(gbt_gait):
    text = str(gbt_gait)
    assert "verified" in text and "UNSTABLE" in text
    assert f"{float(gbt_gait.speed):.6f} m/s" in text
    assert "Floquet multipliers" in text


@pytest.mark.smoke
def test_gbt_period_one_gait_is_the_one_the_walker_walks_near(gbt, gbt_gait):
    # The GB/T preset has (at least) two period-1 gaits. The default guess finds the
    # one a released walker stays near: 80 steps from it (perturbed by 1e-3) do not
    # fall, whereas from the other (q1 ≈ 0.676, a saddle with λ ≈ 6.7) it falls.
    # (Walks of 40 steps: the program find_gait's walk fallback runs.)
    assert abs(float(gbt_gait.state[0]) - 0.7711081) < 1e-6
    near = jw.walk(gbt, gbt_gait.state + 1e-3, steps=40, transient=20)
    assert not bool(near.fell)
    near = jw.walk(gbt, near.sections[-1], steps=40, transient=20)
    assert not bool(near.fell)
    other = jw.find_gait(gbt, guess=[0.676, -2.82, 0.40])
    assert abs(float(other.state[0]) - 0.6757063) < 1e-6
    assert float(other.spectral_radius) > 5
    far = jw.walk(gbt, other.state + 1e-3, steps=40, transient=20)
    assert bool(far.fell)


def test_period_two_gait_after_period_doubling():
    # Garcia's simplest walker: the period-1 gait loses stability through -1 between
    # γ = 0.015 (λ ≈ -0.98) and 0.0165 (λ ≈ -1.28); a walk from it settles on a
    # stable period-2 gait, which find_gait then solves from the simulation.
    gait = None
    for slope in (0.009, 0.012, 0.015, 0.0165):  # continuation by hand
        gait = jw.find_gait(jw.SimplestWalker(slope), guess=gait)
    assert not gait.stable and np.min(np.real(gait.multipliers)) < -1
    model = jw.SimplestWalker(0.0165)
    walk = jw.simulate(model, gait.state + np.array([1e-4, 0, 0]), steps=100, samples=2)
    two = jw.find_gait(model, guess=walk, period=2)
    assert two.period == 2 and two.stable
    t = np.asarray(two.steps.step_time)
    assert abs(t[0] - t[1]) > 0.1  # two different steps alternate
    # A fixed point of P² that is also one of P is reported as such.
    short = jw.find_gait(jw.SimplestWalker(0.009), period=2, throw=False)
    assert short.result == jw.RESULTS.shorter_period
    assert np.isnan(float(short.speed))


def test_failure_raises_with_a_message_or_returns_a_code():
    model = jw.SimplestWalker(0.009)
    bad_guess = [0.6, -0.1, 0.5]
    gait = jw.find_gait(model, guess=bad_guess, strategy="newton", throw=False)
    assert gait.result != jw.RESULTS.successful
    assert np.isnan(float(gait.speed))  # NaN only together with a failure code
    with pytest.raises(RuntimeError, match="no verified gait"):
        jw.find_gait(model, guess=bad_guess, strategy="newton")
    # The default strategy falls back to the homotopy from the anchor walker (here
    # the walker itself), which finds Garcia's gait from any guess.
    rescued = jw.find_gait(model, guess=bad_guess)
    assert rescued.strategy == jw.Found.HOMOTOPY
    assert abs(float(rescued.state[0]) - 0.20031090049483) < 1e-9


def test_bad_arguments_are_value_errors():
    model = jw.SimplestWalker(0.009)
    with pytest.raises(ValueError, match="period must be a positive integer"):
        jw.find_gait(model, period=0)
    with pytest.raises(ValueError, match=r"shape \(3,\)"):
        jw.find_gait(model, guess=[0.2, -0.2])
    with pytest.raises(TypeError, match="expected a walker model"):
        jw.find_gait("walker")
    # Options: checked before anything is traced, each naming what is wrong.
    for bad, error, message in [
        (dict(tol=-1.0), ValueError, "tol must be a positive finite number"),
        (dict(tol=float("nan")), ValueError, "tol must be a positive finite number"),
        (dict(max_steps=2.5), ValueError, r"max_steps \(Newton iterations\) must be"),
        (dict(period=True), ValueError, "period must be a positive integer"),
        (dict(integrator="dopri8"), TypeError, "integrator must be a jaxwalk.Integr"),
        (dict(root_finder="newton"), TypeError, "root_finder must be None"),
    ]:
        with pytest.raises(error, match=message):
            jw.find_gait(model, **bad)
        with pytest.raises(error, match=message):
            jw.sensitivity(model, **bad)
    for call in (
        lambda: jw.simulate(model, [0.2, -0.2, -0.02], integrator="dopri8"),
        lambda: jw.walk(model, [0.2, -0.2, -0.02], steps=40, integrator="dopri8"),
        lambda: jw.sweep(model, slope=[0.009, 0.0095], integrator="dopri8"),
    ):
        with pytest.raises(TypeError, match="integrator must be a jaxwalk.Integr"):
            call()
    with pytest.raises(ValueError, match="one walker at a time.*jaxwalk.sweep"):
        jw.find_gait(jw.SimplestWalker(np.array([0.009, 0.01])))


def test_readme_one_liner_prints_a_gait_without_enabling_x64():
    # The check: `import jaxwalk as jw; print(jw.find_gait(...))` in a fresh
    # interpreter, float64 handled inside find_gait (global config untouched).
    code = (
        "import jax, jaxwalk as jw; g = jw.find_gait(jw.SimplestWalker(0.009)); "
        "print(g); print('x64', jax.config.read('jax_enable_x64'), g.state.dtype)"
    )
    out = subprocess.run(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        timeout=600,
        # A bare environment, but the test run's program store (the program is the
        # one the in-process tests of this walker use).
        env={
            "JAX_PLATFORMS": "cpu",
            "PATH": "",
            "JAXWALK_CACHE_DIR": os.environ["JAXWALK_CACHE_DIR"],
        },
    )
    assert out.returncode == 0, out.stderr
    assert "verified" in out.stdout and "spectral radius" in out.stdout
    assert "x64 False float64" in out.stdout


def test_solvers_are_objects(gbt, gbt_gait, garcia_gait):
    # Another diffrax solver, and another optimistix root finder, find the same
    # gaits as the defaults (Dopri8 + DampedNewton, in the fixtures): the fixed
    # point to the integrators' error (~1e-10 at rtol 1e-11) and the multipliers
    # to ~1e-7. (The plain optimistix Newton on the GB/T walker is the program
    # tests/test_results.py's diverging Newton runs.)
    tsit5 = jw.find_gait(
        jw.SimplestWalker(0.009), integrator=jw.Integrator(solver=diffrax.Tsit5())
    )
    newton = jw.find_gait(gbt, root_finder=optx.Newton(rtol=1e-10, atol=1e-10))
    for g, ref in [(tsit5, garcia_gait), (newton, gbt_gait)]:
        assert g.ok
        np.testing.assert_allclose(g.state, ref.state, atol=1e-8)
        np.testing.assert_allclose(
            np.sort_complex(g.multipliers),
            np.sort_complex(ref.multipliers),
            atol=1e-6,
        )


def test_bad_integrator_options_are_refused_with_a_message():
    with pytest.raises(ValueError, match="unknown solver 'rk4'"):
        jw.Integrator(solver="rk4")
    with pytest.raises(TypeError, match="must be a diffrax solver"):
        jw.Integrator(solver=optx.Newton(rtol=1e-8, atol=1e-8))
    for bad, message in [
        (dict(rtol=0.0), "rtol must be a positive relative tolerance"),
        (dict(atol=-1e-9), "atol must be a positive absolute tolerance"),
        (dict(event_tol=float("nan")), "event_tol must be a positive tolerance"),
        (dict(time_bound=float("inf")), "time_bound must be a positive number"),
        (dict(rtol=[1e-9, 1e-9]), "rtol must be a positive"),
        (dict(max_steps=0), "max_steps must be a positive integer"),
        (
            dict(max_contact_angle=2.0),
            r"max_contact_angle must be an angle in \(0, pi/2\]",
        ),
    ]:
        with pytest.raises(ValueError, match=message):
            jw.Integrator(**bad)
