"""Sweeps across hosts: each process solves a slab of the grid, then every process
gets the whole table."""

import numpy as np
from jaxtyping import ArrayLike

from ._arguments import canonical_model
from ._axes import Axis, as_axis
from ._config import entry_point
from ._models import AbstractWalker
from ._results import code
from ._sweep import Sweep, sweep

__all__ = ["sweep_across_processes"]


@entry_point
def sweep_across_processes(
    model: AbstractWalker, *axes: Axis | tuple[str, ArrayLike], **kwargs
) -> Sweep:
    """`sweep` split over the processes of a `jax.distributed` job, gathered.

    Call `jax.distributed.initialize(...)` first (one process per host, or several
    on one machine for a test). Each process takes a contiguous slab of the *first*
    axis (`numpy.array_split`), runs `sweep` on its own devices, and the flat tables
    are exchanged with `multihost_utils.process_allgather`. Options (`gradients`,
    `period`, `batch_size`, ...) and field axes (keywords) are those of `sweep`.

    **Returns:** a pandas `DataFrame` of the whole grid, identical on every process,
    in the grid's C order (first axis slowest), as `Sweep.to_dataframe()` would give.
    """
    import jax
    import pandas as pd
    from jax.experimental import multihost_utils

    model = canonical_model(model)
    fields = {
        k: v
        for k, v in kwargs.items()
        if k in model.__dataclass_fields__ or k in _derived()
    }
    options = {k: v for k, v in kwargs.items() if k not in fields}
    all_axes = list(axes) + [as_axis(model, k, v) for k, v in fields.items()]
    if not all_axes:
        raise ValueError("sweep_across_processes needs at least one axis")
    first = all_axes[0]
    pid, n_proc = jax.process_index(), jax.process_count()
    slabs = np.array_split(np.arange(len(first.values)), n_proc)
    width = max(len(s) for s in slabs)
    mine = slabs[pid]
    if len(mine) == 0:
        raise ValueError(
            f"{n_proc} processes but the first axis has only {len(first.values)} values; "
            "put a longer axis first"
        )
    axis = type(first)(
        name=first.name,
        values=first.values[mine],
        apply=first.apply,
        unit=first.unit,
        order=first.order,
    )
    local = sweep(
        model, axis, *all_axes[1:], devices=jax.local_device_count(), **options
    )
    df = local.to_dataframe()
    rows_per_slice = len(df) // len(mine)
    numeric = [c for c in df.columns if c != "result"]
    block = df[numeric].to_numpy(dtype=np.float64)
    pad = np.full(((width - len(mine)) * rows_per_slice, block.shape[1]), np.nan)
    codes = code(local.gait.result).reshape(-1).astype(np.int32)
    padded = np.concatenate([block, pad])
    code_pad = np.concatenate([codes, np.full(len(pad), -1, np.int32)])
    gathered = np.asarray(multihost_utils.process_allgather(padded))
    gathered_codes = np.asarray(multihost_utils.process_allgather(code_pad))
    parts, code_parts = [], []
    for p, slab in enumerate(slabs):
        parts.append(gathered[p][: len(slab) * rows_per_slice])
        code_parts.append(gathered_codes[p][: len(slab) * rows_per_slice])
    out = pd.DataFrame(np.concatenate(parts), columns=numeric)
    out["result_code"] = np.concatenate(code_parts)
    return out


def _derived():
    from ._axes import DERIVED

    return DERIVED
