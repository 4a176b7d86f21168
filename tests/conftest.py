"""Strict numerics for every test: float64 on before anything is traced. The
stored-program cache lives in a fresh folder for the session, shared through the
environment with the xdist workers, the subprocess tests and the notebook kernels,
so a run never reads programs that an earlier run or another checkout left; the
process that made the folder removes it at the end. (JAX's own persistent
compilation cache stays off: with it on, jaxwalk's store stands aside, and the
store is what tests/test_cache.py tests.)"""

import os
import shutil
import tempfile

# Made once, by the first process (a worker or subprocess finds it set).
_OWN_CACHE = None
if "JAXWALK_CACHE_DIR" not in os.environ:
    _OWN_CACHE = tempfile.mkdtemp(prefix="jaxwalk-test-cache-")
    os.environ["JAXWALK_CACHE_DIR"] = _OWN_CACHE

import jax  # noqa: E402

jax.config.update("jax_enable_x64", True)

import pytest  # noqa: E402

import jaxwalk as jw  # noqa: E402


def pytest_unconfigure(config):
    # After the workers have stopped: the session's programs (~200 MB) go.
    if _OWN_CACHE is not None:
        shutil.rmtree(_OWN_CACHE, ignore_errors=True)


def pytest_addoption(parser):
    parser.addoption(
        "--hypothesis-large",
        action="store_true",
        default=False,
        help="run the property tests with many more examples (not for CI)",
    )


@pytest.fixture(scope="session")
def gbt():
    return jw.presets.gb_female()


@pytest.fixture(scope="session")
def gbt_gait(gbt):
    return jw.find_gait(gbt)


@pytest.fixture(scope="session")
def garcia_gait():
    return jw.find_gait(jw.SimplestWalker(0.009))


@pytest.fixture(scope="session")
def compass_gait():
    return jw.find_gait(jw.CompassWalker())


@pytest.fixture(scope="session")
def hsu_chen_gait():
    return jw.find_gait(jw.KneedWalker())


@pytest.fixture(scope="session")
def gbt_film(gbt, gbt_gait):
    """Six steps of the GB/T gait, 30 samples a phase (the CLI's `walk --animate`
    uses the same compiled simulation)."""
    return jw.simulate(gbt, gbt_gait, steps=6, samples=30)
