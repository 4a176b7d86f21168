"""The stored-program cache: a second process loads instead of compiling, a corrupt
entry is rebuilt, concurrent writers leave a valid entry, and a stored program
gives the traced program's numbers."""

import os
import subprocess
import sys
import textwrap

import jax
import jax.numpy as jnp
import jax.tree_util as jtu
import numpy as np

import jaxwalk as jw
from jaxwalk import _cache
from jaxwalk._gait import prepare, solve_gait

#: A child process: find the simplest walker's gait, print its speed and what the
#: cache did (loads from disk, compiles).
CHILD = textwrap.dedent(
    """
    import jax
    jax.config.update("jax_enable_x64", True)
    import jaxwalk as jw
    from jaxwalk import _cache
    g = jw.find_gait(jw.SimplestWalker(0.009))
    print(repr(float(g.speed)), _cache.COUNTS["loaded"], _cache.COUNTS["compiled"])
    """
)


def _child(folder, n=1):
    env = dict(os.environ, JAXWALK_CACHE_DIR=str(folder))
    env.pop("EQX_ON_ERROR", None)
    procs = [
        subprocess.Popen(
            [sys.executable, "-c", CHILD],
            env=env,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        for _ in range(n)
    ]
    outs = []
    for p in procs:
        out, err = p.communicate(timeout=300)
        assert p.returncode == 0, err
        speed, loaded, compiled = out.split()
        outs.append((float(speed), int(loaded), int(compiled)))
    return outs


def test_second_process_loads_and_corrupt_entries_are_rebuilt(tmp_path):
    (first,) = _child(tmp_path)
    assert first[1:] == (0, 1)  # nothing to load: compiled and stored
    (second,) = _child(tmp_path)
    assert second[1:] == (1, 0)  # loaded, no compile
    assert second[0] == first[0]
    (entry,) = (tmp_path / "programs").glob("gait-*.jwx")
    entry.write_bytes(b"not a program")  # e.g. a disk filled mid-write elsewhere
    (third,) = _child(tmp_path)
    assert third == first  # rebuilt (compiled again), same answer
    assert entry.stat().st_size > 1000
    (fourth,) = _child(tmp_path)
    assert fourth[1:] == (1, 0)  # the rebuilt entry is a good one


def test_concurrent_writers_leave_one_valid_entry(tmp_path):
    outs = _child(tmp_path, n=2)
    assert outs[0][0] == outs[1][0]
    entries = list((tmp_path / "programs").glob("*.jwx"))
    assert len(entries) == 1  # no half-written temporaries left beside it
    assert not list((tmp_path / "programs").glob(".tmp-*"))
    (after,) = _child(tmp_path)
    assert after[1:] == (1, 0) and after[0] == outs[0][0]


def test_edited_source_is_a_different_key(tmp_path):
    # An edited checkout (same version number) must not run programs traced from
    # the old code: the key holds a digest of jaxwalk's source.
    package = tmp_path / "jaxwalk"
    package.mkdir()
    (package / "_a.py").write_text("x = 1\n")
    before = _cache.source_digest(package)
    (package / "_a.py").write_text("x = 2\n")
    assert _cache.source_digest(package) != before
    assert _cache._source_digest() in _cache._machine()


def test_one_program_with_and_without_a_guess(garcia_gait):
    # `find_gait(model)` (no guess: the default inside the program) and
    # `find_gait(model, guess)` run the same compiled program: the second call
    # neither compiles nor loads one.
    before = dict(_cache.COUNTS)
    g = jw.find_gait(jw.SimplestWalker(0.0095), guess=garcia_gait)
    assert g.ok and _cache.COUNTS == before


#: A child process: a small GB/T sweep with speed gradients (its fronts of 3 and
#: the gradients run the batched kernels), printed with the cache counts.
SWEEP_CHILD = textwrap.dedent(
    """
    import jax
    jax.config.update("jax_enable_x64", True)
    import numpy as np
    import jaxwalk as jw
    from jaxwalk import _cache
    s = jw.sweep(jw.presets.gb_female(), foot_radius=[0.30, 0.31, 0.32],
                 slope=[0.19, 0.2], gradients=("speed",))
    d = np.asarray(s.gradients["speed"].foot_radius)
    print(repr(np.asarray(s.gait.speed).tolist()), repr(d.tolist()))
    print(_cache.COUNTS["compiled"])
    """
)


def test_sweep_kernels_are_stored_and_loaded():
    # The session's store (shared with the other tests): whoever runs the batched
    # kernels first compiles and stores them; this second process must load all.
    env = dict(os.environ)
    env.pop("EQX_ON_ERROR", None)
    runs = [
        subprocess.run(
            [sys.executable, "-c", SWEEP_CHILD],
            env=env,
            capture_output=True,
            text=True,
            timeout=600,
        )
        for _ in range(2)
    ]
    assert [r.returncode for r in runs] == [0, 0], runs[0].stderr
    first, second = (r.stdout.splitlines() for r in runs)
    assert first[0] == second[0]  # the same speeds and gradients, to the bit
    assert second[1] == "0"  # nothing compiled: gait, gait-batch, derivative-batch
    stored = {p.name.split("-")[0] for p in _cache.cache_dir().glob("*.jwx")}
    assert {"gait", "derivative"} <= stored
    assert any(_cache.cache_dir().glob("gait-batch-*.jwx"))


def test_sweep_and_find_gait_share_one_program(garcia_gait):
    # A one-point sweep solves with the unbatched gait program; it must be the one
    # `find_gait` runs (the same arguments bound the same way), not a second one.
    jw.find_gait(jw.SimplestWalker(0.0095), guess=garcia_gait)
    before = dict(_cache.COUNTS)
    sw = jw.sweep(jw.SimplestWalker(0.0095), slope=[0.0096], guess=garcia_gait)
    assert sw.ok.all() and _cache.COUNTS == before


def test_stored_program_equals_traced_program(gbt):
    # Same walker, same guess: the program from the cache (compiled once and run
    # from the executable) against the plain traced `eqx.filter_jit` path.
    with jax.enable_x64(True):
        model, x0, args = prepare(gbt, None, 1, 1e-10, 40, jw.Integrator())
        stored = solve_gait(model, x0, *args)
        traced = solve_gait.uncached(model, x0, *args)
    assert _cache.cache_enabled()
    for a, b in zip(jtu.tree_leaves(stored), jtu.tree_leaves(traced), strict=True):
        a, b = np.asarray(a), np.asarray(b)
        if np.issubdtype(a.dtype, np.inexact):
            np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-14)
        else:
            np.testing.assert_array_equal(a, b)


def test_traced_calls_bypass_the_cache(gbt):
    # Inside jit (here: vmap) the arguments are tracers: the wrapper must hand them
    # to the traced function, not to a stored executable.
    with jax.enable_x64(True):
        model, _, args = prepare(gbt, None, 1, 1e-10, 40, jw.Integrator())
        x0 = jnp.asarray(model.default_guess())
        before = dict(_cache.COUNTS)
        speeds = jax.vmap(lambda s: solve_gait(model, s, *args).speed)(
            jnp.stack([x0, x0 * (1 + 1e-6)])
        )
    assert _cache.COUNTS["compiled"] == before["compiled"]
    assert np.allclose(np.asarray(speeds), 1.405417, atol=1e-6)
