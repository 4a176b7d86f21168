"""One process of a 2-process jax.distributed sweep on loopback: argv = rank port out."""

import sys

import jax
import numpy as np

rank, port, out = int(sys.argv[1]), sys.argv[2], sys.argv[3]
jax.config.update("jax_enable_x64", True)
jax.config.update("jax_cpu_collectives_implementation", "gloo")
jax.distributed.initialize(
    coordinator_address=f"127.0.0.1:{port}", num_processes=2, process_id=rank
)
import jaxwalk as jw  # noqa: E402

df = jw.sweep_across_processes(
    jw.SimplestWalker(0.009), slope=np.linspace(0.008, 0.012, 5), batch_size=4
)
df.to_csv(f"{out}/rank{rank}.csv", index=False)
jax.distributed.shutdown()
