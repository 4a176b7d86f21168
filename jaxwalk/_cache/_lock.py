"""The compile lock: two processes that miss the same program compile it once. The
first holds a lock file beside the entry; the others wait for the entry and load
it. A lock whose process is gone, or older than `LOCK_WAIT`, is taken over."""

import contextlib
import os
import platform
import time

__all__ = ["LOCK_WAIT", "compile_lock"]

#: How long a process waits for another that compiles the same program, s (a cold
#: compile takes tens of seconds on a small CPU, longer when its cores are busy);
#: after that, or when the other process is gone, it compiles the program itself.
LOCK_WAIT = 600.0
_POLL = 0.2


def _owner_gone(lock):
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
def compile_lock(path):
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
            if time.monotonic() > deadline or _owner_gone(lock):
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
