"""The stored-program cache: a second process loads instead of compiling, a corrupt
entry is rebuilt, two processes that miss at once compile once (the other waits
for the file), entries are created with the user's umask, load where several
devices are visible, and a stored program gives the traced program's numbers."""

import io
import logging
import os
import platform
import re
import subprocess
import sys
import textwrap
import time

import jax
import jax.numpy as jnp
import jax.tree_util as jtu
import numpy as np

import jaxwalk as jw
from jaxwalk import _cache
from jaxwalk._arguments import prepare
from jaxwalk._cache import _key
from jaxwalk._gait import solve_gait

#: A child process: a small stored program whose trace takes `SLOW` seconds (the
#: compile a second process that misses at once must wait for), its last value
#: printed with what the cache did (loads from disk, compiles). (The cache is the
#: same for every program: the gait program's store and load across processes
#: are tested by tests/test_cli.py, its numbers below.)
CHILD = textwrap.dedent(
    """
    import os, sys, time
    os.umask(0o022)  # a common umask: the entry should come out 0644
    import jax.numpy as jnp
    from jaxwalk import _cache

    @_cache.cached("probe")
    def probe(x):
        time.sleep(float(sys.argv[1]))  # runs while the program is traced
        return jnp.cumsum(jnp.sin(x)) * 2.0

    out = probe(jnp.arange(8.0))
    print(repr(float(out[-1])), _cache.COUNTS["loaded"], _cache.COUNTS["compiled"])
    """
)
SLOW = 3.0


def _child(folder, n=1):
    env = dict(os.environ, JAXWALK_CACHE_DIR=str(folder))
    env.pop("EQX_ON_ERROR", None)
    procs = [
        subprocess.Popen(
            [sys.executable, "-c", CHILD, str(SLOW)],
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


def _dead_pid():
    # A process that has exited (its pid free, as a killed compiler's would be).
    done = subprocess.run(
        [sys.executable, "-c", "import os; print(os.getpid())"],
        capture_output=True,
        text=True,
        check=True,
    )
    return int(done.stdout)


def test_processes_share_programs_and_rebuild_corrupt_entries(tmp_path):
    programs = tmp_path / "programs"
    # Two processes miss at once: one compiles, the other waits for its file
    # (the compile lock) and loads it; no temporary or lock is left behind.
    outs = _child(tmp_path, n=2)
    assert outs[0][0] == outs[1][0]
    assert sorted(o[1:] for o in outs) == [(0, 1), (1, 0)]
    (entry,) = programs.glob("probe-*.jwx")
    assert not list(programs.glob(".tmp-*")) and not list(programs.glob("*.lock"))
    # Created with the umask, like any user file (readable in a shared store).
    assert entry.stat().st_mode & 0o777 == 0o644
    (again,) = _child(tmp_path)
    assert again == (outs[0][0], 1, 0)  # a later process loads, no compile
    # A corrupt entry (e.g. a disk filled mid-write elsewhere), and the lock of a
    # compiler that was killed: the next process rebuilds it, same answer.
    entry.write_bytes(b"not a program")
    lock = entry.with_name(entry.name + ".lock")
    lock.write_text(f"{platform.node()} {_dead_pid()}")
    (rebuilt,) = _child(tmp_path)
    assert rebuilt == (outs[0][0], 0, 1)
    assert entry.stat().st_size > 100 and not lock.exists()
    (last,) = _child(tmp_path)
    assert last[1:] == (1, 0)  # the rebuilt entry is a good one


#: A child with two CPU devices: the probe program on the first device, then on
#: an array the caller committed to the second.
TWO_DEVICES = textwrap.dedent(
    """
    import os
    os.environ["XLA_FLAGS"] = "--xla_force_host_platform_device_count=2"
    import jax, jax.numpy as jnp
    from jaxwalk import _cache

    @_cache.cached("probe")
    def probe(x):
        return jnp.cumsum(jnp.sin(x)) * 2.0

    x = jnp.arange(8.0)
    a = probe(x)
    b = probe(jax.device_put(x, jax.devices()[1]))
    # A first call with its array on the second device: nothing compiled or stored.
    c = probe(jax.device_put(jnp.arange(5.0), jax.devices()[1]))
    print(repr(float(a[-1])), repr(float(b[-1])), *[d.id for d in b.devices()],
          *[d.id for d in c.devices()], repr(float(c[-1])),
          _cache.COUNTS["loaded"], _cache.COUNTS["compiled"])
    """
)


def test_programs_load_where_several_devices_are_visible(tmp_path):
    # jax loads a deserialised program onto every local device unless told; a
    # one-device program then refused its arguments in any later process with
    # several devices. It loads onto the device it was compiled for, and an
    # array committed to another device takes the traced path (no error).
    env = dict(os.environ, JAXWALK_CACHE_DIR=str(tmp_path))
    env.pop("EQX_ON_ERROR", None)
    env.pop("XLA_FLAGS", None)
    outs = []
    for _ in range(2):
        p = subprocess.run(
            [sys.executable, "-c", TWO_DEVICES],
            env=env,
            capture_output=True,
            text=True,
            timeout=300,
        )
        assert p.returncode == 0, p.stderr[-3000:]
        outs.append(p.stdout.split())
    first, second = outs
    assert first[0] == first[1] == second[0] == second[1]
    # (float32: the child leaves x64 off.)
    reference = 2.0 * np.cumsum(np.sin(np.arange(5.0)))[-1]
    assert first[4] == second[4] and abs(float(first[4]) - reference) < 1e-5
    # On device 1 (both calls); compiled and stored once, then loaded.
    assert first[2:4] + first[5:] == ["1", "1", "0", "1"]
    assert second[2:4] + second[5:] == ["1", "1", "1", "0"]


#: A child process: a stored program that calls LAPACK (an LU solve, a
#: nonsymmetric eigenvalue problem, a determinant), with what the cache did.
LAPACK_CHILD = textwrap.dedent(
    """
    import jax.numpy as jnp
    from jaxwalk import _cache

    @_cache.cached("lapack-probe")
    def probe(a, b):
        x = jnp.linalg.solve(a, b)
        return x, jnp.abs(jnp.linalg.eigvals(a)).max(), jnp.linalg.det(a)

    a = jnp.array([[2.0, 1.0, 0.0], [1.0, 3.0, 1.0], [0.0, 1.0, 4.0]])
    x, radius, det = probe(a, jnp.ones(3))
    print(*[repr(float(v)) for v in (*x, radius, det)],
          _cache.COUNTS["loaded"], _cache.COUNTS["compiled"])
    """
)


def test_a_stored_program_with_lapack_calls_loads_in_a_fresh_process(tmp_path):
    # A loaded executable calls jaxlib's LAPACK kernels without lowering anything;
    # unless the store binds them first, the second process crashes (SIGSEGV).
    env = dict(os.environ, JAXWALK_CACHE_DIR=str(tmp_path))
    env.pop("EQX_ON_ERROR", None)
    outs = []
    for _ in range(2):
        p = subprocess.run(
            [sys.executable, "-c", LAPACK_CHILD],
            env=env,
            capture_output=True,
            text=True,
            timeout=300,
        )
        assert p.returncode == 0, (p.returncode, p.stderr[-3000:])
        outs.append(p.stdout.split())
    first, second = outs
    assert first[-2:] == ["0", "1"] and second[-2:] == ["1", "0"]
    assert first[:-2] == second[:-2]
    # (float32: the child leaves x64 off.) x = A^-1 1, det A = 18.
    a = np.array([[2.0, 1.0, 0.0], [1.0, 3.0, 1.0], [0.0, 1.0, 4.0]])
    expected = [*np.linalg.solve(a, np.ones(3)), max(abs(np.linalg.eigvals(a))), 18.0]
    np.testing.assert_allclose([float(v) for v in second[:-2]], expected, rtol=1e-5)


def test_edited_source_is_a_different_key(tmp_path, monkeypatch):
    # An edited checkout (same version number) must not run programs traced from
    # the old code: the key's build tag holds a digest of jaxwalk's source.
    package = tmp_path / "jaxwalk"
    package.mkdir()
    (package / "_a.py").write_text("x = 1\n")
    before = _cache.source_digest(package)
    (package / "_a.py").write_text("x = 2\n")
    after = _cache.source_digest(package)
    assert after != before
    assert _key.build() in _key.machine()
    tags = set()
    for digest in (before, after):
        monkeypatch.setattr(_key, "package_digest", lambda d=digest: d)
        tags.add(_key.build.__wrapped__())
    assert len(tags) == 2


def test_programs_of_other_builds_are_pruned(tmp_path, monkeypatch):
    # Files another build stored (an upgrade, an edited checkout; also files named
    # before names carried the build) are never loaded by this one. Storing a
    # program deletes those that no process loaded for STALE_AGE; `clear_cache(
    # stale=True)` deletes them all, and nothing of this build's.
    monkeypatch.setenv("JAXWALK_CACHE_DIR", str(tmp_path))
    folder = _cache.cache_dir()
    folder.mkdir(parents=True)
    build = _key.build()
    other_build = "0" * 8 if build != "0" * 8 else "1" * 8
    ours = folder / f"probe-{build}-{'a' * 32}.jwx"
    old_other = folder / f"probe-{other_build}-{'b' * 32}.jwx"
    recent_other = folder / f"probe-{other_build}-{'c' * 32}.jwx"
    untagged = folder / f"probe-{'d' * 32}.jwx"
    long_ago = time.time() - _cache.STALE_AGE - 3600
    for path in (ours, old_other, recent_other, untagged):
        path.write_bytes(b"program")
    for path in (ours, old_other, untagged):
        os.utime(path, (long_ago, long_ago))

    def stale(age=0.0):
        return {p.name for p, _ in _cache.stale_entries(age)}

    assert stale() == {old_other.name, recent_other.name, untagged.name}
    assert stale(_cache.STALE_AGE) == {old_other.name, untagged.name}
    probe = _cache.cached("prune-probe")(lambda x: jnp.cos(x) + 1.0)
    assert float(probe(jnp.zeros(2))[0]) == 2.0
    names = {p.name for p in folder.glob("*.jwx")}
    (stored,) = [folder / n for n in names if n.startswith(f"prune-probe-{build}-")]
    assert names == {ours.name, recent_other.name, stored.name}
    # A load marks the file used (its age counts from the last load).
    os.utime(stored, (long_ago, long_ago))
    for key in [k for k in _cache.STORE.memory if k[0] == "prune-probe"]:
        del _cache.STORE.memory[key]
    loaded = _cache.COUNTS["loaded"]
    assert float(probe(jnp.zeros(2))[0]) == 2.0
    assert _cache.COUNTS["loaded"] == loaded + 1
    assert time.time() - stored.stat().st_mtime < 600
    assert _cache.clear_cache(stale=True) == 1
    assert {p.name for p in folder.glob("*.jwx")} == {ours.name, stored.name}


def test_a_compile_is_announced_and_a_load_is_not(tmp_path, monkeypatch, caplog):
    # The store logs (INFO) each program it compiles for want of a stored one and
    # how long that took; the CLI prints them on a terminal.
    from jaxwalk._apps import _cli

    monkeypatch.setenv("JAXWALK_CACHE_DIR", str(tmp_path))
    probe = _cache.cached("note-probe")(lambda x: jnp.tan(x) * 3.0)
    caplog.set_level(logging.INFO, logger="jaxwalk._cache")
    probe(jnp.ones(3))
    notes = [r.getMessage() for r in caplog.records]
    assert len(notes) == 2, notes
    assert notes[0].startswith("compiling the note-probe program")
    assert str(_cache.cache_dir()) in notes[0]
    assert re.fullmatch(r"compiled the note-probe program in \d+\.\d s", notes[1])
    caplog.clear()
    for key in [k for k in _cache.STORE.memory if k[0] == "note-probe"]:
        del _cache.STORE.memory[key]
    probe(jnp.ones(3))  # loaded from the file: nothing to say
    assert caplog.records == []
    # The CLI's handler: one per process, the store's notes as `jaxwalk: ...`.
    log = logging.getLogger("jaxwalk._cache")
    before, level = list(log.handlers), log.level
    stream = io.StringIO()
    try:
        _cli._announce_compiles(stream)
        _cli._announce_compiles(io.StringIO())
        assert len(log.handlers) == len(before) + 1
        log.info("compiling the x program")
        assert stream.getvalue() == "jaxwalk: compiling the x program\n"
    finally:
        log.handlers[:] = before
        log.setLevel(level)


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
    # The test run's program store (shared with the other tests): whoever runs the
    # batched kernels first compiles and stores them; this second process must load
    # all.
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


#: Gait fields that measure an error or come from an interpolant, with the absolute
#: tolerance at which a stored and a traced program agree on them (see below).
_NOISE_ATOL = {
    # Newton's last step and the energy balance: sizes of round-off and of the
    # integration error (~1e-11, ~1e-10 and ~3e-9 J here), so their round-off
    # differences are large relative to themselves; 1e-11 is Newton's `tol` / 10
    # and far below `ENERGY_RTOL` (1e-6).
    "residual": 1e-11,
    "energy_error": 1e-11,
    "energy_drift": 1e-11,
    # The swing foot's lowest point, from a cubic over the accepted steps (good to
    # ~3e-7 m, tests/test_scuff.py): a step that ends a hair elsewhere moves it.
    "swing_clearance": 1e-8,
    "swing_clearance_time": 1e-8,
}


def test_stored_program_equals_traced_program(gbt):
    # Same walker, same guess: the program from the cache (compiled once, with
    # its `LOOP_OPTIONS`, and run from the executable) against the traced path
    # (XLA's default passes). Inside a transformation (here `vmap` over the one
    # guess) the arguments are tracers: the wrapper must hand them to the traced
    # function, not to a stored executable, and store nothing. The two programs
    # order their floating-point operations differently, so they agree to
    # round-off carried through Newton and the adaptive steps: the gait to ~1e-13,
    # the multipliers (variational equations over ~500 steps) to 1.8e-12
    # relative; 1e-10 here, which still catches an option that changed what a
    # program computes. The error measures and the interpolated clearance:
    # `_NOISE_ATOL`. (A batch of one runs each loop as often as the single call.)
    with jax.enable_x64(True):
        args = prepare(gbt, None, 1, 1e-10, 40, jw.Integrator())
        model, x0, opts = args.model, jnp.asarray(args.x0), args.opts
        stored = solve_gait(model, x0, opts)
        before = dict(_cache.COUNTS)
        batch = jax.vmap(lambda s: solve_gait(model, s, opts))(x0[None])
    assert _cache.cache_enabled() and _cache.COUNTS == before
    traced = jtu.tree_map(lambda x: x[0], batch)
    assert abs(float(traced.speed) - 1.405416861576) < 1e-9
    leaves = jtu.tree_leaves_with_path(stored)
    for (path, a), b in zip(leaves, jtu.tree_leaves(traced), strict=True):
        a, b = np.asarray(a), np.asarray(b)
        name = getattr(path[-1], "name", "")
        if np.issubdtype(a.dtype, np.inexact):
            np.testing.assert_allclose(
                a,
                b,
                rtol=0.0 if name in _NOISE_ATOL else 1e-10,
                atol=_NOISE_ATOL.get(name, 1e-14),
                err_msg=jtu.keystr(path),
            )
        else:
            np.testing.assert_array_equal(a, b, err_msg=jtu.keystr(path))


def test_stored_programs_carry_no_debug_info(tmp_path, monkeypatch):
    # Source locations and operation names are about half of a stored gait
    # program and change nothing it computes: they are stripped before the
    # compile. (A program's answers stored and traced: the test above.)
    monkeypatch.setenv("JAXWALK_CACHE_DIR", str(tmp_path))

    def strip_probe(x):
        return jnp.cumsum(jnp.sin(x)) * 2.0

    probe = _cache.cached("strip-probe")(strip_probe)
    assert np.allclose(probe(jnp.arange(8.0)), strip_probe(jnp.arange(8.0)))
    (path,) = _cache.cache_dir().glob("strip-probe-*.jwx")
    blob = path.read_bytes()
    assert b"strip_probe" not in blob and b"test_cache.py" not in blob
    assert b"cumsum" not in blob  # an operation's name


def test_a_program_compiled_ahead_is_the_one_called(tmp_path, monkeypatch):
    # `ahead` traces in the caller's thread and compiles (or loads) in another; the
    # call waits for that rather than tracing, compiling or loading again.
    monkeypatch.setenv("JAXWALK_CACHE_DIR", str(tmp_path))
    traces = []

    def ahead_probe(x):
        traces.append(1)
        return jnp.sin(x) * 2.0

    probe = _cache.cached("ahead-probe")(ahead_probe)
    compiled = _cache.COUNTS["compiled"]
    assert probe.ahead(jnp.zeros(4))
    assert traces == [1]
    assert not probe.ahead(jnp.ones(4))  # the same program, already under way
    out = probe(jnp.arange(4.0))
    assert traces == [1] and _cache.COUNTS["compiled"] == compiled + 1
    np.testing.assert_allclose(out, np.sin(np.arange(4.0)) * 2.0, rtol=1e-6)
    assert len(list(_cache.cache_dir().glob("ahead-probe-*.jwx"))) == 1
    # In memory, or stored: nothing to compile ahead. A stored one is loaded in
    # another thread, and the call runs that entry (nothing traced or loaded again).
    assert not probe.ahead(jnp.zeros(4))
    for key in [k for k in _cache.STORE.memory if k[0] == "ahead-probe"]:
        del _cache.STORE.memory[key]
    loaded = _cache.COUNTS["loaded"]
    assert not probe.ahead(jnp.zeros(4))
    for done in list(_cache.STORE._pending.values()):
        done.wait()
    assert [k for k in _cache.STORE.memory if k[0] == "ahead-probe"]
    assert traces == [1] and _cache.COUNTS["loaded"] == loaded + 1
    np.testing.assert_allclose(probe(jnp.arange(4.0)), out)
    assert traces == [1] and _cache.COUNTS["loaded"] == loaded + 1
    assert _cache.COUNTS["compiled"] == compiled + 1


def test_sensitivity_compiles_ahead_the_programs_it_calls(gbt, monkeypatch):
    # A first `sensitivity` compiles the gait program and the derivative program
    # side by side: `ahead` must be asked for exactly the programs (keys) the
    # calls then run, or a first call would compile one of them twice.
    from jaxwalk._cache._store import program_key

    store = _cache.STORE
    asked, called = [], []
    call = store.call
    monkeypatch.setattr(
        store, "ahead", lambda name, fn, a, k: asked.append(program_key(name, a, k))
    )

    def recorded(name, fn, a, k):
        called.append(program_key(name, a, k))
        return call(name, fn, a, k)

    monkeypatch.setattr(store, "call", recorded)
    jw.sensitivity(gbt)
    assert sorted(k[0] for k in asked) == ["gait", "sensitivity"]
    assert set(asked) == set(called)
