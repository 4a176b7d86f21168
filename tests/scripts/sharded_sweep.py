"""Run a small sweep sharded over 2 CPU devices and unsharded; print JSON."""

import os

os.environ["XLA_FLAGS"] = "--xla_force_host_platform_device_count=2"
import json  # noqa: E402

import jax  # noqa: E402
import numpy as np  # noqa: E402

jax.config.update("jax_enable_x64", True)
import jaxwalk as jw  # noqa: E402

model = jw.SimplestWalker(0.009)
values = np.linspace(0.008, 0.012, 6)
sharded = jw.sweep(model, slope=values, devices=2, batch_size=4)
single = jw.sweep(model, slope=values, devices=1, batch_size=4)
print(
    json.dumps(
        dict(
            devices=len(jax.devices()),
            ok=sharded.ok.tolist(),
            speed_sharded=np.asarray(sharded.gait.speed).tolist(),
            speed_single=np.asarray(single.gait.speed).tolist(),
            state_diff=float(
                np.max(
                    np.abs(
                        np.asarray(sharded.gait.state) - np.asarray(single.gait.state)
                    )
                )
            ),
        )
    )
)
