"""Compiled gait programs kept on disk, so a new process neither traces nor compiles.

The first call of `find_gait` traces diffrax, optimistix and equinox code for
seconds and XLA compiles the result for longer. Every later process asks for the
same programs: only the walker's numbers differ, and they are arguments. So each
entry point (`find_gait`, `sensitivity`, the sweep and walk kernels) is wrapped in
`cached`: a call with concrete arguments looks its program up by everything that
fixes it (`_key`: the function, the model class and its static options, the shapes
and dtypes of the array arguments, the jaxwalk, jax and jaxlib versions, a digest
of jaxwalk's source, the backend and CPU), and runs the stored executable. A miss
compiles as usual and stores the result (`_format`:
`jax.experimental.serialize_executable`) in one file, written to a temporary name
and renamed, so concurrent writers never leave half a file. Two processes that miss
the same program at once compile it once (`_lock`): the first holds a lock file
beside the entry, the others wait for the entry and load it (a lock whose process
is gone, or older than `LOCK_WAIT`, is taken over). An unreadable or stale file is
rebuilt, never an error. `_store.ProgramStore` holds what one process has loaded
and counts what it did (`COUNTS`: `loaded`, `compiled`).

Each file name carries a tag of the build that wrote it (the jaxwalk version and
source digest, jax and jaxlib): a file of another build (an upgrade, an edited
checkout) is never loaded, and once no process has loaded it for `STALE_AGE` it
is deleted when a new program is stored (`_prune`). `jaxwalk cache clear --stale`
deletes them all at once.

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

from ._key import source_digest as source_digest
from ._lock import LOCK_WAIT as LOCK_WAIT
from ._prune import STALE_AGE as STALE_AGE
from ._store import COUNTS as COUNTS
from ._store import LOOP_OPTIONS as LOOP_OPTIONS
from ._store import STORE as STORE
from ._store import ProgramStore as ProgramStore
from ._store import cache_dir as cache_dir
from ._store import cache_enabled as cache_enabled
from ._store import cache_entries as cache_entries
from ._store import cached as cached
from ._store import clear_cache as clear_cache
from ._store import stale_entries as stale_entries

__all__ = [
    "COUNTS",
    "LOOP_OPTIONS",
    "LOCK_WAIT",
    "STALE_AGE",
    "STORE",
    "ProgramStore",
    "cache_dir",
    "cache_enabled",
    "cache_entries",
    "cached",
    "clear_cache",
    "source_digest",
    "stale_entries",
]
