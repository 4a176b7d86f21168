"""What the entry points run under (`jaxwalk._config`): equinox's checks traced as
NaN inside `errors_as_nan`, the caller's mode inside `callers_error_mode`, and the
one function that sets equinox's mode, which must fail here should equinox change
how it keeps it."""

import importlib.metadata
import os
import re
import warnings

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxwalk import _config


def _check(x, mode):
    # A check that fails at run time (the predicate is traced, not static); its
    # message is unique to the test so that no cached trace of equinox's is reused.
    return eqx.error_if(x, x > 0, f"jaxwalk test_config check ({mode})")


def test_the_equinox_release_is_one_the_switch_was_written_for():
    version = importlib.metadata.version("equinox")
    found = tuple(int(p) for p in re.findall(r"\d+", version)[:3])
    low, high = _config.EQUINOX_RANGE
    assert low <= found < high, version
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        _config._check_equinox_version.__wrapped__()  # says nothing


def test_equinox_reads_the_mode_the_switch_sets():
    # equinox keeps the mode in `equinox._errors.EQX_ON_ERROR` and reads it when a
    # check is traced: set to "nan", a failed check gives NaN instead of raising.
    from equinox import _errors

    assert isinstance(_errors.EQX_ON_ERROR, str)
    old = _config._swap_equinox_mode("nan")
    try:
        assert _errors.EQX_ON_ERROR == "nan"
        out = jax.jit(lambda x: _check(x, "nan"))(jnp.ones(2))
    finally:
        assert _config._swap_equinox_mode(old) == "nan"
    assert _errors.EQX_ON_ERROR == old
    assert np.isnan(np.asarray(out)).all()
    _config._swap_equinox_mode("raise")
    try:
        with pytest.raises(Exception, match="test_config check"):
            jax.block_until_ready(jax.jit(lambda x: _check(x, "raise"))(jnp.ones(3)))
    finally:
        _config._swap_equinox_mode(old)


@pytest.mark.skipif("EQX_ON_ERROR" in os.environ, reason="the caller chose a mode")
def test_errors_as_nan_and_the_callers_mode():
    # Inside `errors_as_nan` checks are traced as NaN; inside it,
    # `callers_error_mode` restores the mode equinox read from the environment
    # ("raise" when unset); each restores the one it found on leaving.
    before = _config._swap_equinox_mode()
    with _config.errors_as_nan():
        assert _config._swap_equinox_mode() == "nan"
        with _config.callers_error_mode():
            assert _config._swap_equinox_mode() == "raise"
        assert _config._swap_equinox_mode() == "nan"
    assert _config._swap_equinox_mode() == before
