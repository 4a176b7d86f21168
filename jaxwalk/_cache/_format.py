"""The file format of a stored program: one pickled record (format number, the
serialised executable, its argument and result trees, a skeleton of its outputs,
the devices it runs on), compiled without debug information and written under a
temporary name, then renamed."""

import contextlib
import functools
import os
import pickle
import secrets
import threading

import jax
import jax.numpy as jnp
import jax.tree_util as jtu
import numpy as np

__all__ = [
    "FORMAT",
    "SUFFIX",
    "Entry",
    "fresh_entry",
    "read",
    "strip_debug_info",
    "write",
]

#: Bump when the file layout changes: older files are then misses, not errors.
FORMAT = 2
SUFFIX = ".jwx"


class Entry:
    """A program ready to run: the loaded executable, its output tree, the devices
    it runs on."""

    __slots__ = ("compiled", "out_tree", "devices")

    def __init__(self, compiled, out_tree):
        self.compiled, self.out_tree = compiled, out_tree
        self.devices = _devices(compiled)


def fresh_entry(compiled, out_shapes):
    """The `Entry` of a program compiled in this process (`out_shapes`: its outputs'
    `ShapeDtypeStruct`s)."""
    return Entry(compiled, jtu.tree_structure(_skeleton(out_shapes)))


def _devices(compiled):
    """The devices `compiled` runs on (those of its input and output shardings)."""
    shardings = jtu.tree_leaves((compiled.input_shardings, compiled.output_shardings))
    return frozenset(d for s in shardings for d in s.device_set)


def _skeleton(tree):
    # The output structure as a picklable value: NumPy zeros of the right shapes.
    # (A PyTreeDef of equinox Modules does not survive pickling.)
    return jtu.tree_map(lambda s: np.zeros(s.shape, s.dtype), tree)


def strip_debug_info(lowered):
    """Drop the source locations and operation names from `lowered`'s module before
    it is compiled: they are about half of a stored file and do not change the
    program (a smaller file also loads faster). Done in place on the module
    `compiler_ir` returns, which is the one `compile` compiles; where a jax returns
    a fresh copy instead, or the pass fails, the program is stored as it is."""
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


_BINDING = threading.Lock()


@functools.cache
def _bind_lapack(device):
    """Bind jaxlib's linear-algebra kernels for `device`'s platform, once a device.

    jaxlib binds its LAPACK kernels (on a GPU: its host-side eigensolver) the first
    time it lowers a linear-algebra op; a loaded executable calls them without
    lowering anything, and crashes if they are unbound. On the CPU, jaxlib's
    `lapack.prepare_lapack_call` (what its lowerings call) binds them directly.
    Elsewhere, or should that function move, one small eigenvalue problem is
    lowered (not compiled) for `device`, which binds them as the stored program's
    lowering did, at the cost of a first trace. A platform without such kernels
    refuses the op; that is not an error.
    """
    if device.platform == "cpu":
        try:
            from jaxlib import lapack

            lapack.prepare_lapack_call("getrf_ffi", np.float64)
            return
        except (ImportError, AttributeError):
            pass
    with contextlib.suppress(Exception), jax.default_device(device):
        jax.jit(jnp.linalg.eigvals).lower(jax.ShapeDtypeStruct((1, 1), np.float32))


def read(path):
    """The `Entry` stored at `path`; raises on a corrupt, truncated or stale file."""
    from jax.experimental import serialize_executable

    with open(path, "rb") as f:
        version, payload, in_tree, out_tree, skeleton, device_ids = pickle.load(f)
    if version != FORMAT:
        raise ValueError("stale entry")
    # On the devices it was compiled for: by default jax loads a program onto every
    # local device, and a one-device program then refuses its arguments wherever
    # `XLA_FLAGS=--xla_force_host_platform_device_count=N` gives several.
    by_id = {d.id: d for d in jax.devices()}
    devices = [by_id[i] for i in device_ids]
    # Once, even where two programs load side by side (`ProgramStore.ahead`).
    with _BINDING:
        _bind_lapack(devices[0] if devices else jax.devices()[0])
    compiled = serialize_executable.deserialize_and_load(
        payload, in_tree, out_tree, execution_devices=devices
    )
    return Entry(compiled, jtu.tree_structure(skeleton))


def write(path, compiled, out_shapes):
    """Store `compiled` (outputs `out_shapes`) at `path`, atomically."""
    from jax.experimental import serialize_executable

    payload, in_tree, out_tree = serialize_executable.serialize(compiled)
    device_ids = sorted(d.id for d in _devices(compiled))
    blob = pickle.dumps(
        (FORMAT, payload, in_tree, out_tree, _skeleton(out_shapes), device_ids)
    )
    path.parent.mkdir(parents=True, exist_ok=True)
    # Created like any file the user writes (mode 0666 less the umask, usually
    # 0644), not mkstemp's 0600: a store shared through `JAXWALK_CACHE_DIR` is then
    # readable by whoever the folder lets in.
    tmp = path.parent / f".tmp-{secrets.token_hex(8)}{SUFFIX}"
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(blob)
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise
