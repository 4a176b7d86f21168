"""Notebooks run as scripts in-process (they share compiled functions with tests)."""

import os
import runpy
from pathlib import Path

NOTEBOOKS = Path(__file__).resolve().parent.parent / "notebooks"


def test_quickstart_notebook_runs(tmp_path):
    cwd = os.getcwd()
    os.chdir(tmp_path)
    try:
        ns = runpy.run_path(str(NOTEBOOKS / "01_quickstart.py"))
    finally:
        os.chdir(cwd)
    assert ns["gait"].result == ns["jw"].RESULTS.successful
    assert (tmp_path / "quickstart_walk.png").stat().st_size > 1000
