"""Pruning: the stored programs of other builds (another jaxwalk, jax or jaxlib, or
edited source) are never loaded by this one; once no process has loaded one for
`STALE_AGE`, it is deleted when a new program is stored."""

import contextlib
import time

from ._format import SUFFIX
from ._key import build

__all__ = ["STALE_AGE", "entries", "prune", "stale"]

#: A stored program of another build that no process has loaded for this long (s)
#: is deleted when a new program is stored: 30 days.
STALE_AGE = 30 * 86400.0


def entries(folder):
    """`(path, bytes)` of every stored program in `folder`."""
    if not folder.is_dir():
        return []
    return [(p, p.stat().st_size) for p in sorted(folder.glob("*" + SUFFIX))]


def stale(folder, min_age=0.0):
    """`(path, bytes)` of the stored programs in `folder` of another build that no
    process has loaded (a load touches the file) for `min_age` seconds."""
    now = time.time()
    out = []
    for path, size in entries(folder):
        parts = path.stem.rsplit("-", 2)
        if (len(parts) == 3 and parts[1] == build()) or path.name.startswith(".tmp-"):
            continue
        with contextlib.suppress(OSError):
            if now - path.stat().st_mtime >= min_age:
                out.append((path, size))
    return out


def prune(folder):
    """Delete the programs in `folder` of other builds unused for `STALE_AGE`."""
    for path, _ in stale(folder, STALE_AGE):
        with contextlib.suppress(OSError):
            path.unlink()
