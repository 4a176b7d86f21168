"""Property tests: random physical walkers and random guesses never give a wrong
number that looks right. Fixed seed, few examples in CI; `--hypothesis-large` for
a long run."""

import numpy as np
import pytest
from hypothesis import HealthCheck, given, seed, settings
from hypothesis import strategies as st

import jaxwalk as jw

from .helpers import scaled


def _examples(request, small):
    return 400 if request.config.getoption("--hypothesis-large") else small


@pytest.fixture
def n_examples(request):
    return _examples(request, 12)


def _check(gait):
    """Checks one result; returns whether it is a verified gait."""
    ok = gait.result == jw.RESULTS.successful
    fields = [gait.speed, gait.step_time, gait.step_length, gait.spectral_radius]
    if bool(ok):
        # A verified gait: finite, periodic to tolerance, energy balanced, forward.
        assert all(np.isfinite(float(f)) for f in fields)
        assert float(gait.residual) < 1e-7
        assert abs(float(gait.energy_error)) < 1e-6
        assert float(gait.speed) > 0 and float(gait.step_length) > 0
    else:
        # A failure: every gait number is NaN, never a plausible value.
        assert all(np.isnan(float(f)) for f in fields)
    return bool(ok)


def test_random_gbt_walkers_and_guesses(gbt, gbt_gait, n_examples):
    @seed(20261213)
    @settings(
        max_examples=n_examples,
        deadline=None,
        suppress_health_check=list(HealthCheck),
        derandomize=True,
    )
    @given(
        scale=st.lists(st.floats(0.9, 1.1), min_size=5, max_size=5),
        noise=st.lists(st.floats(-0.15, 0.15), min_size=3, max_size=3),
    )
    def check(scale, noise):
        model = scaled(gbt, scale)
        guess = np.asarray(gbt_gait.state) * (1 + np.asarray(noise))
        verified.append(_check(jw.find_gait(model, guess=guess, throw=False)))

    verified = []
    check()
    # The checks above mean something only if gaits were found: walkers within
    # 10 % of GB/T walk, and the fallback finds them from 15 % off the gait.
    assert len(verified) == n_examples and sum(verified) >= n_examples // 2


def test_sensitivity_of_random_verified_gaits_matches_finite_differences(
    gbt, gbt_gait, request
):
    """For random walkers near the GB/T preset, the exact speed gradient equals a
    central difference of re-solved gaits (relative step 1e-5: truncation ~1e-10,
    round-off ~1e-11/1e-5 = 1e-6 of the speed; tolerance 1e-5 relative)."""
    from .helpers import field_derivative

    @seed(20261214)
    @settings(
        max_examples=_examples(request, 2),
        deadline=None,
        suppress_health_check=list(HealthCheck),
        derandomize=True,
    )
    @given(scale=st.lists(st.floats(0.95, 1.05), min_size=5, max_size=5))
    def check(scale):
        model = scaled(gbt, scale)
        sens = jw.sensitivity(model, guess=gbt_gait, throw=False)
        compared.append(bool(sens.gait.ok))
        if not sens.gait.ok:
            assert np.isnan(float(sens.value))
            return
        start = sens.gait.state

        def speed(m):
            return jw.find_gait(m, start).speed

        for name in ("foot_radius", "thigh_mass", "slope"):
            fd = field_derivative(speed, model, name, 1e-5)
            exact = float(getattr(sens.gradient, name))
            assert abs(exact - fd) <= 1e-5 * abs(float(sens.value)) / max(
                abs(float(getattr(model, name))), 1e-3
            ) + 1e-6 * abs(exact)

    compared = []
    check()
    assert compared and all(compared)  # walkers within 5 % of GB/T all walk
