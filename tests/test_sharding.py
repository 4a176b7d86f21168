"""Sweeps across devices (sharded batches) and across processes (jax.distributed)."""

import json
import os
import socket
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd

import jaxwalk as jw

SCRIPTS = Path(__file__).parent / "scripts"


def _env():
    env = dict(os.environ)
    env.pop("XLA_FLAGS", None)
    env["JAXWALK_NO_PROGRESS"] = "1"
    return env


def test_sharded_and_unsharded_sweeps_agree():
    run = subprocess.run(
        [sys.executable, str(SCRIPTS / "sharded_sweep.py")],
        capture_output=True,
        text=True,
        timeout=600,
        env=_env(),
    )
    assert run.returncode == 0, run.stderr[-3000:]
    data = json.loads(run.stdout.strip().splitlines()[-1])
    assert data["devices"] == 2
    assert all(data["ok"])
    np.testing.assert_allclose(data["speed_sharded"], data["speed_single"], rtol=1e-12)
    assert data["state_diff"] < 1e-12


def _free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_two_process_sweep_on_loopback(tmp_path):
    port = str(_free_port())
    procs = [
        subprocess.Popen(
            [
                sys.executable,
                str(SCRIPTS / "distributed_sweep.py"),
                str(r),
                port,
                str(tmp_path),
            ],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            env=_env(),
        )
        for r in (0, 1)
    ]
    for p in procs:
        _, err = p.communicate(timeout=600)
        assert p.returncode == 0, err[-3000:]
    a = pd.read_csv(tmp_path / "rank0.csv")
    b = pd.read_csv(tmp_path / "rank1.csv")
    pd.testing.assert_frame_equal(a, b)
    single = jw.sweep(jw.SimplestWalker(0.009), slope=np.linspace(0.008, 0.012, 5))
    # Each slab warm-starts from its own anchor, so Newton stops at a different
    # point inside its 1e-10 tolerance: agreement to ~1e-9, not bit for bit.
    np.testing.assert_allclose(
        a["speed [m/s]"], np.asarray(single.gait.speed), rtol=1e-8
    )
    assert (a["result_code"] == 0).all()
