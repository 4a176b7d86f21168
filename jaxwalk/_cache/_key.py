"""The key of a stored program: the build that traced it (file format, jaxwalk
version and source, jax, jaxlib), the machine that compiled it (backend, device,
CPU, XLA flags), and the call's structure (the program's name, its static
arguments, the shapes and dtypes of its array arguments)."""

import functools
import hashlib
import os
import platform
from pathlib import Path

import jax
import jax.tree_util as jtu
import jaxlib

from .._version import __version__
from ._format import FORMAT, SUFFIX

__all__ = ["build", "call_key", "file_name", "machine", "source_digest"]


def source_digest(root):
    """16 hex digits of SHA-256 over the `.py` files below `root` (names and bytes)."""
    h = hashlib.sha256()
    for path in sorted(root.rglob("*.py")):
        h.update(str(path.relative_to(root)).encode())
        h.update(path.read_bytes())
    return h.hexdigest()[:16]


@functools.cache
def package_digest():
    """`source_digest` of jaxwalk's own source: a stored program traced from other
    code (an edited checkout, an upgrade without a version bump) is a miss, not a
    stale answer."""
    return source_digest(Path(__file__).resolve().parent.parent)


@functools.cache
def build():
    """8 hex digits naming the code that traces the programs (file format, jaxwalk
    version and source, jax, jaxlib): part of every stored file's name."""
    text = repr(
        (FORMAT, __version__, package_digest(), jax.__version__, jaxlib.__version__)
    )
    return hashlib.sha256(text.encode()).hexdigest()[:8]


@functools.cache
def machine():
    """What a compiled program is specific to besides the build: the backend, the
    first device's kind, the device count, `XLA_FLAGS` and the CPU (model and
    instruction-set flags)."""
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith(("model name", "flags")):
                cpu += "|" + line.split(":", 1)[1].strip()
    except OSError:
        pass
    return (
        build(),
        jax.default_backend(),
        str(jax.devices()[0].device_kind),
        jax.device_count(),
        os.environ.get("XLA_FLAGS", ""),
        cpu,
    )


def static_repr(x):
    """A static argument's part of the key: a module-level function by its name (its
    repr holds an address that changes from process to process), else its repr."""
    qualname = getattr(x, "__qualname__", None)
    if callable(x) and isinstance(qualname, str) and "<" not in qualname:
        return f"{getattr(x, '__module__', '?')}.{qualname}"
    return repr(x)


def call_key(name, in_tree, static, avals):
    """The in-process key of a call of program `name`: `(name, in_tree,
    static_tree, static reprs, avals)`, where `static` is the pytree of the call's
    non-array arguments and `avals` the `ShapeDtypeStruct`s of its array leaves."""
    static_leaves, static_tree = jtu.tree_flatten(static)
    statics = tuple(map(static_repr, static_leaves))
    return (name, in_tree, static_tree, statics, avals)


def file_name(key):
    """The file name of `key`'s program (`name-build-digest.jwx`), or `None` for a
    program no other process can ask for: one with a static argument known only by
    its address (a lambda, a closure, an object without a repr of its own)."""
    name, _, _, statics, avals = key
    if any(" at 0x" in k for k in statics):
        return None
    text = repr((machine(), key[1:4], [(a.shape, str(a.dtype)) for a in avals]))
    digest = hashlib.sha256(text.encode()).hexdigest()[:32]
    return f"{name}-{build()}-{digest}{SUFFIX}"
