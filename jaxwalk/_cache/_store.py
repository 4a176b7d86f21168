"""The program store: `ProgramStore` runs a call from an executable kept in memory
or on disk, or compiles and stores one; `cached` wraps an entry point in the
process's default store."""

import contextlib
import functools
import logging
import os
import threading
import time
from pathlib import Path

import equinox as eqx
import jax
import jax.tree_util as jtu
import numpy as np

from .._config import errors_as_nan
from . import _prune
from ._format import fresh_entry, read, strip_debug_info, write
from ._key import call_key, file_name
from ._lock import compile_lock

__all__ = [
    "COUNTS",
    "LOOP_OPTIONS",
    "STORE",
    "ProgramStore",
    "cache_dir",
    "cache_enabled",
    "cache_entries",
    "cached",
    "clear_cache",
    "stale_entries",
]

#: Says (at INFO) when a program is compiled for want of a stored one, and how long
#: it took: silent unless an application shows INFO (the CLI does on a terminal).
_log = logging.getLogger("jaxwalk._cache")


def cache_dir() -> Path:
    """The folder holding the stored programs (it may not exist yet)."""
    root = os.environ.get("JAXWALK_CACHE_DIR")
    if not root:
        base = os.environ.get("XDG_CACHE_HOME") or os.path.expanduser("~/.cache")
        root = os.path.join(base, "jaxwalk")
    return Path(root) / "programs"


def cache_enabled() -> bool:
    """Whether concrete calls use stored programs: `JAXWALK_CACHE` is not `0`,
    `EQX_ON_ERROR` is unset or `nan`, and JAX's own persistent compilation cache is
    off (`jax_compilation_cache_dir` unset). With JAX's cache on, it stores
    jaxwalk's programs too, and jaxwalk's store stands aside: jaxlib 0.10.2 failed
    ("Function broadcast_bitcast_fusion.1 not found") in a process that loaded
    executables from both."""
    if os.environ.get("JAXWALK_CACHE", "1") == "0":
        return False
    if jax.config.jax_compilation_cache_dir:
        return False
    return os.environ.get("EQX_ON_ERROR", "nan") == "nan"


#: XLA options for programs whose compile is dominated by nested loops
#: (`cached(..., compiler_options=LOOP_OPTIONS)`). XLA's while-loop invariant code
#: motion and while-loop simplifier run to a fixed point over every nested loop. The
#: gait program nests the integrator's step and stage loops and the event's root
#: find inside Newton's loop inside the attempts' loop; there the two passes cost
#: as much as the rest of XLA's HLO work put together and buy little run time
#: (benchmarks/README.md, "Compiler options"). Elsewhere (a walk's loop over its
#: steps) the hoisting is what makes a program fast: XLA's defaults. Options
#: apply to a top-level program only: a call the store passes by (traced
#: arguments, the store turned off) compiles with XLA's defaults, to the same
#: answers.
LOOP_OPTIONS = {
    "xla_disable_hlo_passes": "while-loop-invariant-code-motion,simplify-while-loops"
}
#: Each program's XLA options by name (`cached`); absent: XLA's defaults.
_OPTIONS: dict[str, dict] = {}


def _lower_program(fn, static, in_tree, avals):
    """`fn` traced with equinox's checks as NaN, lowered and stripped of its debug
    information: `(lowered, output ShapeDtypeStructs)`."""
    shapes = {}

    def flat(*leaves):
        args, kwargs = eqx.combine(jtu.tree_unflatten(in_tree, leaves), static)
        out = fn(*args, **kwargs)
        shapes["out"] = jtu.tree_map(
            lambda x: jax.ShapeDtypeStruct(x.shape, x.dtype), out
        )
        return jtu.tree_leaves(out)

    with errors_as_nan():
        lowered = jax.jit(flat).lower(*avals)
    strip_debug_info(lowered)
    return lowered, shapes["out"]


def _split(args, kwargs):
    """A call's array leaves, their tree, and the static rest."""
    dynamic, static = eqx.partition((args, kwargs), eqx.is_array)
    leaves, in_tree = jtu.tree_flatten(dynamic)
    return leaves, in_tree, static


def _avals(leaves):
    return tuple(jax.ShapeDtypeStruct(np.shape(x), x.dtype) for x in leaves)


def program_key(name, args, kwargs):
    """The in-process key (`call_key`) of program `name` called with `(args,
    kwargs)`: two calls with the same key run the same executable."""
    leaves, in_tree, static = _split(args, kwargs)
    return call_key(name, in_tree, static, _avals(leaves))


def _begin(name, path):
    """Say that program `name` is being compiled (for `path`); its start time."""
    where = "for this process" if path is None else f"then stored in {path.parent}"
    _log.info(
        "compiling the %s program (once per machine and version, %s)", name, where
    )
    return time.perf_counter()


def _bypass(leaves):
    # Traced arguments (inside jit/vmap/autodiff) and arrays spread over several
    # devices (a stored executable is compiled for one) take the traced path.
    if jax.process_count() > 1:
        return True  # multi-process runs place outputs across hosts
    for x in leaves:
        if isinstance(x, jax.core.Tracer):
            return True
        sharding = getattr(x, "sharding", None)
        if sharding is not None and len(sharding.device_set) > 1:
            return True
    return False


def _default_device():
    # Where `jit` puts a program whose arguments are not committed anywhere.
    device = jax.config.jax_default_device
    if device is None:
        return jax.devices()[0]
    return jax.devices(device)[0] if isinstance(device, str) else device


def _elsewhere(leaves, devices):
    # An array the caller committed to another device than the program's (with
    # several devices): the traced path, which compiles for that device.
    for x in leaves:
        if getattr(x, "committed", False) and x.sharding.device_set != devices:
            return True
    return False


class ProgramStore:
    """Compiled programs for one process: executables in memory, by a call's
    structure (`_key.call_key`), over files in a folder that every process shares.

    **Arguments:**

    - `folder`: where the files are; `None` (the default store) reads `cache_dir()`
      at each use, so `JAXWALK_CACHE_DIR` is honoured when it changes.

    `counts` says what the store did: programs `loaded` from files, programs
    `compiled`. `memory` maps a call's key to its loaded program.
    """

    def __init__(self, folder=None):
        self._folder = None if folder is None else Path(folder)
        self.memory = {}
        self.counts = {"loaded": 0, "compiled": 0}
        self._lock = threading.Lock()
        # Programs being compiled in the background (`ahead`), by key.
        self._pending = {}

    @property
    def folder(self) -> Path:
        """The folder of the stored programs (it may not exist yet)."""
        return cache_dir() if self._folder is None else self._folder

    def entries(self):
        """`(path, bytes)` of every stored program."""
        return _prune.entries(self.folder)

    def stale_entries(self, min_age=0.0):
        """`(path, bytes)` of the stored programs of another build that no process
        has loaded for `min_age` seconds (`_prune.stale`)."""
        return _prune.stale(self.folder, min_age)

    def clear(self, *, stale=False) -> int:
        """Delete every stored program (`stale`: only those of other builds);
        returns how many files were removed. Without `stale`, the programs held in
        memory go too."""
        n = 0
        for path, _ in self.stale_entries() if stale else self.entries():
            with contextlib.suppress(OSError):
                path.unlink()
                n += 1
        if not stale:
            self.memory.clear()
        return n

    def call(self, name, fn, args, kwargs):
        """`fn(*args, **kwargs)`, run from program `name`'s executable when the
        store can serve the call (concrete arguments on one device), else traced."""
        leaves, in_tree, static = _split(args, kwargs)
        if not cache_enabled() or _bypass(leaves):
            return fn(*args, **kwargs)
        avals = _avals(leaves)
        key = call_key(name, in_tree, static, avals)
        self._wait(key)
        entry = self.memory.get(key)
        if entry is None:
            # (A program compiles for the default device: not worth compiling
            # and storing for a call that will not run it.)
            if _elsewhere(leaves, frozenset([_default_device()])):
                return fn(*args, **kwargs)
            entry = self._lookup(name, fn, static, in_tree, avals, key)
        if _elsewhere(leaves, entry.devices):
            return fn(*args, **kwargs)
        out = entry.compiled(*leaves)
        return jtu.tree_unflatten(entry.out_tree, out)

    def ahead(self, name, fn, args, kwargs) -> bool:
        """Have program `name` ready for a later `call` with arguments of the same
        structure as `(args, kwargs)` (their values do not matter): where it is
        stored, load it in a background thread; where it is neither in memory nor
        stored, trace and lower it now and compile it in a background thread. So
        the loads and compiles of programs a caller needs one after another
        overlap on several cores. `call` waits for it. Returns whether a compile
        was started.

        Only XLA's work runs in the thread (deserialising or compiling, which
        hold no JAX state and release the GIL); tracing stays in the caller's
        thread, under its x64 and error modes."""
        leaves, in_tree, static = _split(args, kwargs)
        if not cache_enabled() or _bypass(leaves):
            return False
        avals = _avals(leaves)
        key = call_key(name, in_tree, static, avals)
        if key in self.memory or key in self._pending:
            return False
        if _elsewhere(leaves, frozenset([_default_device()])):
            return False
        file = file_name(key)
        path = None if file is None else self.folder / file
        if path is not None and path.is_file():
            self._in_background(name, key, lambda: self._load(path))
            return False
        start = _begin(name, path)
        lowered, out_shapes = _lower_program(fn, static, in_tree, avals)
        self._in_background(
            name, key, lambda: self._finish(name, lowered, out_shapes, path, start)
        )
        return True

    def _in_background(self, name, key, make):
        """Run `make()` in a thread and keep the entry it returns for `key`;
        `call` waits for it (`_wait`). A failure, or no entry (a corrupt file),
        leaves `call` to load or compile the program itself, and to raise what it
        raises."""
        done = threading.Event()

        def run():
            try:
                entry = make()
                if entry is not None:
                    with self._lock:
                        self.memory[key] = entry
            except Exception:  # noqa: BLE001
                pass
            finally:
                done.set()

        self._pending[key] = done
        threading.Thread(target=run, name=f"jaxwalk-{name}", daemon=True).start()

    def _wait(self, key):
        done = self._pending.get(key)
        if done is not None:
            done.wait()
            self._pending.pop(key, None)

    def _finish(self, name, lowered, out_shapes, path, start):
        """The entry of a lowered program: loaded if another process stored it
        meanwhile, else compiled (and stored at `path`), under the compile lock."""
        if path is None:
            return self._store(name, lowered, out_shapes, None, start)
        with compile_lock(path):
            entry = self._load(path)
            if entry is None:
                entry = self._store(name, lowered, out_shapes, path, start)
        return entry

    def _lookup(self, name, fn, static, in_tree, avals, key):
        file = file_name(key)
        # A program known only in this process (`file_name` is None) is compiled
        # and kept in memory, not stored.
        path = None if file is None else self.folder / file
        entry = self._load(path)
        if entry is None and path is not None:
            # Another process compiling the same program (a second worker, a
            # notebook kernel, a second shell): wait for its file rather than
            # compile it twice.
            with compile_lock(path):
                entry = self._load(path)
                if entry is None:
                    entry = self._compile_and_store(
                        name, fn, static, in_tree, avals, path
                    )
        elif entry is None:
            entry = self._compile_and_store(name, fn, static, in_tree, avals, None)
        with self._lock:
            self.memory[key] = entry
        return entry

    def _load(self, path):
        """The stored entry at `path`, or `None` (no file; a corrupt, truncated or
        stale one is removed, to be rebuilt)."""
        if path is None or not path.is_file():
            return None
        try:
            entry = read(path)
        except Exception:  # corrupt, truncated or stale: rebuild it
            with contextlib.suppress(OSError):
                path.unlink()
            return None
        with self._lock:
            self.counts["loaded"] += 1
        with contextlib.suppress(OSError):
            os.utime(path)  # last use, for `stale_entries`
        return entry

    def _compile_and_store(self, name, fn, static, in_tree, avals, path):
        start = _begin(name, path)
        lowered, out_shapes = _lower_program(fn, static, in_tree, avals)
        return self._store(name, lowered, out_shapes, path, start)

    def _store(self, name, lowered, out_shapes, path, start):
        compiled = lowered.compile(_OPTIONS.get(name))
        with self._lock:
            self.counts["compiled"] += 1
        _log.info(
            "compiled the %s program in %.1f s", name, time.perf_counter() - start
        )
        try:
            if path is not None:
                write(path, compiled, out_shapes)
                _prune.prune(path.parent)
        except Exception:  # noqa: BLE001
            # A read-only or full disk, or a program that cannot be serialised (a
            # host callback traced in by a caller's own jit): it costs the next
            # process speed, never this one its answer.
            pass
        return fresh_entry(compiled, out_shapes)


#: The process's store, under `cache_dir()`: the one `cached` uses.
STORE = ProgramStore()
#: What the default store did in this process (for `jaxwalk cache info` and the
#: tests): `STORE.counts`.
COUNTS = STORE.counts


def cached(name, *, store=None, compiler_options=None):
    """Decorator: run `fn` (a pure JAX function of pytrees) from stored executables
    when called with concrete arguments; see `jaxwalk._cache`.

    **Arguments:** `name` (the program's name, the first part of its file name);
    `store` (a `ProgramStore`; default: the process's `STORE`);
    `compiler_options` (XLA options its executables are compiled with, e.g.
    `LOOP_OPTIONS`; default: XLA's).

    The wrapped function keeps the plain one as `.uncached`; `.ahead(*args,
    **kwargs)` starts its compile in the background (`ProgramStore.ahead`).
    """

    if compiler_options is not None:
        _OPTIONS[name] = dict(compiler_options)

    def wrap(fn):
        @functools.wraps(fn)
        def wrapper(*args, **kwargs):
            return (STORE if store is None else store).call(name, fn, args, kwargs)

        def ahead(*args, **kwargs):
            return (STORE if store is None else store).ahead(name, fn, args, kwargs)

        wrapper.uncached = fn
        wrapper.ahead = ahead
        return wrapper

    return wrap


def cache_entries():
    """`(path, bytes)` of every stored program."""
    return STORE.entries()


def stale_entries(min_age=0.0):
    """`(path, bytes)` of the stored programs of another build (another jaxwalk,
    jax or jaxlib version, or edited source: never loaded by this one) that no
    process has loaded for `min_age` seconds."""
    return STORE.stale_entries(min_age)


def clear_cache(*, stale=False) -> int:
    """Delete every stored program (`stale`: only those of other builds,
    `stale_entries`); returns how many files were removed."""
    return STORE.clear(stale=stale)
