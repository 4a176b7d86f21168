"""Batched evaluation on host-side chunks: one compiled `vmap` per chunk size, shared
by sweeps, continuation scans and walks, optionally sharded across devices."""

import functools
import os
import sys

import equinox as eqx
import jax
import jax.numpy as jnp
import jax.tree_util as jtu
import numpy as np
from jax.sharding import AxisType, NamedSharding, PartitionSpec

__all__ = ["stack_models", "take", "run_chunked", "device_mesh", "progress_bar"]


def stack_models(models):
    """Stack same-class walkers into one walker with batched `(n,)` leaves."""
    return jtu.tree_map(lambda *xs: np.stack([np.asarray(x) for x in xs]), *models)


def take(tree, index):
    """Rows `index` of every array leaf (NumPy)."""
    return jtu.tree_map(lambda a: a[index], tree)


@functools.cache
def device_mesh(n_devices: int):
    """A 1-D mesh over the first `n_devices` devices, axis `"batch"` (Auto: diffrax's
    events do not trace under Explicit sharding)."""
    return jax.make_mesh(
        (n_devices,),
        ("batch",),
        axis_types=(AxisType.Auto,),
        devices=jax.devices()[:n_devices],
    )


def _shard(tree, n_devices):
    if n_devices <= 1:
        return tree
    sharding = NamedSharding(device_mesh(n_devices), PartitionSpec("batch"))
    return jtu.tree_map(
        lambda a: (
            jax.device_put(jnp.asarray(a), sharding)
            if eqx.is_array(a) or isinstance(a, np.ndarray)
            else a
        ),
        tree,
    )


def run_chunked(fn, inputs, n, *, batch_size, n_devices=1, progress=None):
    """Apply a batched `fn(*inputs)` over `n` rows in padded chunks of `batch_size`.

    `inputs` are pytrees with leading dimension `n`. Every chunk has the same shape,
    so `fn` compiles once. The last chunk is padded by repeating its last row. With
    `n_devices > 1` each chunk is sharded along the batch axis. Returns the outputs
    as NumPy pytrees concatenated over rows, `(n, ...)`.
    """
    outs = []
    for start in range(0, n, batch_size):
        idx = np.arange(start, min(start + batch_size, n))
        pad = np.concatenate([idx, np.full(batch_size - len(idx), idx[-1])])
        chunk = _shard(take(inputs, pad), n_devices)
        out = jtu.tree_map(np.asarray, fn(*chunk))
        outs.append(take(out, slice(0, len(idx))))
        if progress is not None:
            progress.update(len(idx))
    return jtu.tree_map(lambda *xs: np.concatenate(xs), *outs)


def progress_bar(progress, n, *, desc, unit):
    """A tqdm bar of `n` items, or `None`. `progress`: `True` always, `None` only on
    a terminal (and not if the environment sets `JAXWALK_NO_PROGRESS`), `False`
    never."""
    if progress is False or os.environ.get("JAXWALK_NO_PROGRESS"):
        return None
    if progress is None and not sys.stderr.isatty():
        # No bar, so no tqdm: importing `tqdm.auto` in a Jupyter kernel without
        # ipywidgets prints a warning into the notebook.
        return None
    from tqdm.auto import tqdm

    return tqdm(total=n, unit=unit, desc=desc, disable=False, leave=False)
