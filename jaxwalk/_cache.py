"""Compiled gait programs kept on disk, so a new process neither traces nor compiles.

The first call of `find_gait` traces diffrax, optimistix and equinox code for
seconds and XLA compiles the result for longer. Every later process asks for the
same programs: only the walker's numbers differ, and they are arguments. So each
entry point (`find_gait`, `sensitivity`, the sweep and walk kernels) is wrapped in
`cached`: a call with concrete arguments looks its program up by everything that
fixes it (the function, the model class and its static options, the shapes and
dtypes of the array arguments, the jaxwalk, jax and jaxlib versions, a digest of
jaxwalk's source, the backend and CPU), and runs the stored executable. A miss
compiles as usual and stores the result (`jax.experimental.serialize_executable`) in one file, written to a
temporary name and renamed, so concurrent writers never leave half a file. Two
processes that miss the same program at once compile it once: the first holds a
lock file beside the entry, the others wait for the entry and load it (a lock
whose process is gone, or older than `LOCK_WAIT`, is taken over). An unreadable
or stale file is rebuilt, never an error.

Each file name carries a tag of the build that wrote it (the jaxwalk version and
source digest, jax and jaxlib): a file of another build (an upgrade, an edited
checkout) is never loaded, and once no process has loaded it for `STALE_AGE` it
is deleted when a new program is stored. `jaxwalk cache clear --stale` deletes
them all at once.

Where it is: `$JAXWALK_CACHE_DIR`, else `$XDG_CACHE_HOME/jaxwalk`, else
`~/.cache/jaxwalk` (subfolder `programs`). `JAXWALK_CACHE=0` turns it off (every
call then traces and compiles as plain `jax.jit` does). `jaxwalk cache info` and
`jaxwalk cache clear` inspect and empty it. Files are created with the user's
umask (usually readable by all, writable by the owner): a store shared between
users runs programs the others compiled, so share one only among people who trust
each other, as with any cache of executables.

What it changes: nothing in JAX's configuration. Equinox's runtime checks (host
callbacks) cannot be stored, so the stored programs are traced with equinox's
`EQX_ON_ERROR=nan` behaviour: a failed check inside (for example a singular linear
solve in an event-time derivative) gives NaN, which the gait verification turns
into a result code, as the `throw=False` results promise. If you set `EQX_ON_ERROR`
yourself, jaxwalk respects it and does not use the cache. Calls inside `jit`,
`vmap` or autodiff (traced arguments) always take the plain traced path. A stored
program is compiled without its debug information (source locations, operation
names: half of the file), so a profiler shows its kernels by XLA's names only.
"""

import contextlib
import functools
import hashlib
import logging
import os
import pickle
import platform
import secrets
import threading
import time
from pathlib import Path

import equinox as eqx
import jax
import jax.tree_util as jtu
import jaxlib
import numpy as np

from ._config import errors_as_nan

__all__ = [
    "STALE_AGE",
    "cache_dir",
    "cache_enabled",
    "cache_entries",
    "cached",
    "clear_cache",
    "stale_entries",
]

#: Says (at INFO) when a program is compiled for want of a stored one, and how long
#: it took: silent unless an application shows INFO (the CLI does on a terminal).
_log = logging.getLogger(__name__)

#: Bump when the file layout changes: older files are then misses, not errors.
_FORMAT = 2
_SUFFIX = ".jwx"
_LOCK = threading.Lock()
#: A stored program of another build that no process has loaded for this long (s)
#: is deleted when a new program is stored: 30 days.
STALE_AGE = 30 * 86400.0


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


def cache_entries():
    """`(path, bytes)` of every stored program."""
    folder = cache_dir()
    if not folder.is_dir():
        return []
    return [(p, p.stat().st_size) for p in sorted(folder.glob("*" + _SUFFIX))]


def stale_entries(min_age=0.0):
    """`(path, bytes)` of the stored programs of another build (another jaxwalk,
    jax or jaxlib version, or edited source: never loaded by this one) that no
    process has loaded for `min_age` seconds."""
    now = time.time()
    stale = []
    for path, size in cache_entries():
        parts = path.stem.rsplit("-", 2)
        if (len(parts) == 3 and parts[1] == _build()) or path.name.startswith(".tmp-"):
            continue
        with contextlib.suppress(OSError):
            if now - path.stat().st_mtime >= min_age:
                stale.append((path, size))
    return stale


def clear_cache(*, stale=False) -> int:
    """Delete every stored program (`stale`: only those of other builds,
    `stale_entries`); returns how many files were removed."""
    n = 0
    for path, _ in stale_entries() if stale else cache_entries():
        with contextlib.suppress(OSError):
            path.unlink()
            n += 1
    if not stale:
        _MEMORY.clear()
    return n


@functools.cache
def _source_digest():
    """A digest of jaxwalk's own source: a stored program traced from other code
    (an edited checkout, an upgrade without a version bump) is a miss, not a
    stale answer."""
    return source_digest(Path(__file__).resolve().parent)


def source_digest(root):
    """16 hex digits of SHA-256 over the `.py` files below `root` (names and bytes)."""
    h = hashlib.sha256()
    for path in sorted(root.rglob("*.py")):
        h.update(str(path.relative_to(root)).encode())
        h.update(path.read_bytes())
    return h.hexdigest()[:16]


@functools.cache
def _build():
    """8 hex digits naming the code that traces the programs (file format, jaxwalk
    version and source, jax, jaxlib): part of every stored file's name."""
    from . import __version__

    text = repr(
        (_FORMAT, __version__, _source_digest(), jax.__version__, jaxlib.__version__)
    )
    return hashlib.sha256(text.encode()).hexdigest()[:8]


@functools.cache
def _machine():
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith(("model name", "flags")):
                cpu += "|" + line.split(":", 1)[1].strip()
    except OSError:
        pass
    return (
        _build(),
        jax.default_backend(),
        str(jax.devices()[0].device_kind),
        jax.device_count(),
        os.environ.get("XLA_FLAGS", ""),
        cpu,
    )


#: In-process executables, by the call's structure (see `cached`).
_MEMORY: dict = {}
#: What the cache did in this process (for `jaxwalk cache info` and the tests).
COUNTS = {"loaded": 0, "compiled": 0}


class _Entry:
    __slots__ = ("compiled", "out_tree", "devices")

    def __init__(self, compiled, out_tree):
        self.compiled, self.out_tree = compiled, out_tree
        self.devices = _devices(compiled)


def _devices(compiled):
    """The devices `compiled` runs on (those of its input and output shardings)."""
    shardings = jtu.tree_leaves((compiled.input_shardings, compiled.output_shardings))
    return frozenset(d for s in shardings for d in s.device_set)


def _skeleton(tree):
    # The output structure as a picklable value: NumPy zeros of the right shapes.
    # (A PyTreeDef of equinox Modules does not survive pickling.)
    return jtu.tree_map(lambda s: np.zeros(s.shape, s.dtype), tree)


def _compile(fn, static, in_tree, avals):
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
    _strip_debug_info(lowered)
    return lowered.compile(), shapes["out"]


def _strip_debug_info(lowered):
    """Drop the source locations and operation names from `lowered`'s module before
    it is compiled: they are about half of a stored file and do not change the
    program (the GB/T gait program: 5.45 → 2.87 MB, loaded in 0.83 s instead of
    1.06 s). Done in place on the module `compiler_ir` returns, which is the one
    `compile` compiles; where a jax returns a fresh copy instead, or the pass
    fails, the program is stored as it is."""
    try:
        from jax.extend.mlir import passmanager

        module = lowered.compiler_ir("stablehlo")
        if module is not lowered.compiler_ir("stablehlo"):
            return
        with module.context:
            passmanager.PassManager.parse("builtin.module(strip-debuginfo)").run(
                module.operation
            )
    except Exception:  # noqa: BLE001
        return


@functools.cache
def _bind_lapack():
    # jaxlib binds its LAPACK kernels the first time it lowers a linear-algebra op;
    # a loaded executable calls them without lowering anything (and crashes if they
    # are unbound). jaxlib's own initialiser does it directly; should it move, lower
    # one small op instead (0.15-0.35 s, once a process).
    try:
        from jax._src.lib import lapack

        lapack._lapack.initialize()
    except (ImportError, AttributeError):
        jax.jit(jax.numpy.linalg.solve).lower(
            jax.ShapeDtypeStruct((2, 2), np.float32),
            jax.ShapeDtypeStruct((2,), np.float32),
        )


def _load(path):
    from jax.experimental import serialize_executable

    _bind_lapack()
    with open(path, "rb") as f:
        version, payload, in_tree, out_tree, skeleton, device_ids = pickle.load(f)
    if version != _FORMAT:
        raise ValueError("stale entry")
    # On the devices it was compiled for: by default jax loads a program onto every
    # local device, and a one-device program then refuses its arguments wherever
    # `XLA_FLAGS=--xla_force_host_platform_device_count=N` gives several.
    by_id = {d.id: d for d in jax.devices()}
    compiled = serialize_executable.deserialize_and_load(
        payload, in_tree, out_tree, execution_devices=[by_id[i] for i in device_ids]
    )
    return _Entry(compiled, jtu.tree_structure(skeleton))


def _store(path, compiled, out_shapes):
    from jax.experimental import serialize_executable

    payload, in_tree, out_tree = serialize_executable.serialize(compiled)
    device_ids = sorted(d.id for d in _devices(compiled))
    blob = pickle.dumps(
        (_FORMAT, payload, in_tree, out_tree, _skeleton(out_shapes), device_ids)
    )
    path.parent.mkdir(parents=True, exist_ok=True)
    # Created like any file the user writes (mode 0666 less the umask, usually
    # 0644), not mkstemp's 0600: a store shared through `JAXWALK_CACHE_DIR` is then
    # readable by whoever the folder lets in.
    tmp = path.parent / f".tmp-{secrets.token_hex(8)}{_SUFFIX}"
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(blob)
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


def _try_load(path):
    """The stored entry at `path`, or `None` (no file; a corrupt, truncated or stale
    one is removed, to be rebuilt)."""
    if path is None or not path.is_file():
        return None
    try:
        entry = _load(path)
    except Exception:  # corrupt, truncated or stale: rebuild it
        with contextlib.suppress(OSError):
            path.unlink()
        return None
    COUNTS["loaded"] += 1
    with contextlib.suppress(OSError):
        os.utime(path)  # last use, for `stale_entries`
    return entry


def _compile_and_store(name, fn, static, in_tree, avals, path):
    where = "for this process" if path is None else f"then stored in {path.parent}"
    _log.info(
        "compiling the %s program (once per machine and version, %s)", name, where
    )
    start = time.perf_counter()
    compiled, out_shapes = _compile(fn, static, in_tree, avals)
    COUNTS["compiled"] += 1
    _log.info("compiled the %s program in %.1f s", name, time.perf_counter() - start)
    try:
        if path is not None:
            _store(path, compiled, out_shapes)
            for stale, _ in stale_entries(STALE_AGE):
                with contextlib.suppress(OSError):
                    stale.unlink()
    except Exception:  # noqa: BLE001
        # A read-only or full disk, or a program that cannot be serialised (a
        # host callback traced in by a caller's own jit): it costs the next
        # process speed, never this one its answer.
        pass
    return _Entry(compiled, jtu.tree_structure(_skeleton(out_shapes)))


#: How long a process waits for another that compiles the same program, s (a cold
#: compile takes 20-60 s on a 2-core CPU, longer when both cores are busy); after
#: that, or when the other process is gone, it compiles the program itself.
LOCK_WAIT = 600.0
_POLL = 0.2


def _lock_owner_gone(lock):
    """Whether the process named in `lock` (`host pid`) no longer runs (a lock left
    by a killed process). A lock from another host, or unreadable, counts as live
    until `LOCK_WAIT` runs out."""
    try:
        host, pid = lock.read_text().split()
        pid = int(pid)
    except (OSError, ValueError):
        return False
    if host != platform.node():
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return True
    except OSError:
        return False
    return False


@contextlib.contextmanager
def _compile_lock(path):
    """Hold the compile lock of `path` (a `.lock` file beside it, created
    exclusively), or return once another holder has stored the program at `path`.
    Never raises: where no lock can be made (a read-only folder) the body runs
    unlocked."""
    lock = path.with_name(path.name + ".lock")
    deadline = time.monotonic() + LOCK_WAIT
    fd = None
    while fd is None:
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            fd = os.open(lock, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
        except FileExistsError:
            if path.is_file():
                break
            if time.monotonic() > deadline or _lock_owner_gone(lock):
                with contextlib.suppress(OSError):
                    lock.unlink()
            else:
                time.sleep(_POLL)
        except OSError:
            break
    if fd is None:
        yield
        return
    try:
        with os.fdopen(fd, "w") as f:
            f.write(f"{platform.node()} {os.getpid()}")
        yield
    finally:
        with contextlib.suppress(OSError):
            lock.unlink()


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


def cached(name):
    """Decorator: run `fn` (a pure JAX function of pytrees) from stored executables
    when called with concrete arguments; see the module docstring."""

    def wrap(fn):
        @functools.wraps(fn)
        def wrapper(*args, **kwargs):
            dynamic, static = eqx.partition((args, kwargs), eqx.is_array)
            leaves, in_tree = jtu.tree_flatten(dynamic)
            if not cache_enabled() or _bypass(leaves):
                return fn(*args, **kwargs)
            avals = tuple(jax.ShapeDtypeStruct(np.shape(x), x.dtype) for x in leaves)
            static_leaves, static_tree = jtu.tree_flatten(static)
            statics = tuple(map(_static_repr, static_leaves))
            key = (name, in_tree, static_tree, statics, avals)
            entry = _MEMORY.get(key)
            if entry is None:
                # (A program compiles for the default device: not worth compiling
                # and storing for a call that will not run it.)
                if _elsewhere(leaves, frozenset([_default_device()])):
                    return fn(*args, **kwargs)
                entry = _lookup(name, fn, static, in_tree, avals, key)
            if _elsewhere(leaves, entry.devices):
                return fn(*args, **kwargs)
            out = entry.compiled(*leaves)
            return jtu.tree_unflatten(entry.out_tree, out)

        wrapper.uncached = fn
        return wrapper

    return wrap


def _static_repr(x):
    """A static argument's part of the key: a module-level function by its name (its
    repr holds an address that changes from process to process), else its repr."""
    qualname = getattr(x, "__qualname__", None)
    if callable(x) and isinstance(qualname, str) and "<" not in qualname:
        return f"{getattr(x, '__module__', '?')}.{qualname}"
    return repr(x)


def _lookup(name, fn, static, in_tree, avals, key):
    text = repr((_machine(), key[1:4], [(a.shape, str(a.dtype)) for a in avals]))
    digest = hashlib.sha256(text.encode()).hexdigest()[:32]
    path = cache_dir() / f"{name}-{_build()}-{digest}{_SUFFIX}"
    # A static argument known only by its address (a lambda, a closure, an object
    # without a repr of its own) names a program no other process can ask for: it
    # is compiled and kept in memory, not stored.
    if any(" at 0x" in k for k in key[3]):
        path = None
    entry = _try_load(path)
    if entry is None and path is not None:
        # Another process compiling the same program (a second worker, a notebook
        # kernel, a second shell): wait for its file rather than compile it twice.
        with _compile_lock(path):
            entry = _try_load(path)
            if entry is None:
                entry = _compile_and_store(name, fn, static, in_tree, avals, path)
    elif entry is None:
        entry = _compile_and_store(name, fn, static, in_tree, avals, None)
    with _LOCK:
        _MEMORY[key] = entry
    return entry
