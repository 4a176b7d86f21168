"""Every notebook runs as a script in-process, in its small `JAXWALK_QUICK=1` size
(they share compiled functions with the tests), and its results are checked."""

import runpy
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

NOTEBOOKS = Path(__file__).resolve().parent.parent / "notebooks"


@pytest.fixture
def run(tmp_path, monkeypatch):
    monkeypatch.setenv("JAXWALK_QUICK", "1")
    monkeypatch.chdir(tmp_path)

    def run(name):
        import matplotlib.pyplot as plt

        try:
            return runpy.run_path(str(NOTEBOOKS / name))
        finally:
            plt.close("all")

    return run


def test_every_notebook_is_tested():
    tested = {"01_quickstart.py", "02_speed_gradients.py", "03_paper_study.py"}
    tested |= {"04_stability.py", "05_design.py"}
    assert {p.name for p in NOTEBOOKS.glob("*.py")} == tested


def test_quickstart(run, tmp_path):
    ns = run("01_quickstart.py")
    assert ns["gait"].result == ns["jw"].RESULTS.successful
    assert (tmp_path / "quickstart_walk.png").stat().st_size > 1000
    with Image.open(tmp_path / "quickstart_walk.gif") as im:
        assert im.n_frames == len(
            ns["jw"].plot.frames(ns["walk"], ns["walker"], fps=15)
        )


def test_speed_gradients(run):
    ns = run("02_speed_gradients.py")
    assert ns["worst"] < 1e-5  # exact vs finite differences, all 12 fields
    assert len(ns["rows"]) == 12
    np.testing.assert_allclose(float(ns["sens"].elasticity.gravity), 0.5, atol=1e-7)


def test_paper_study(run, tmp_path):
    ns = run("03_paper_study.py")
    assert (tmp_path / "paper_study.png").exists()
    for title, (sw, dvdx, *_rest) in ns["results"].items():
        assert sw.ok.all(), title
        assert (dvdx > 0).all(), title  # every figure: speed rises along x


def test_stability(run):
    ns = run("04_stability.py")
    assert 0.1835 < ns["pd"] < 0.1850 and 0.1225 < ns["fold"] < 0.1235
    assert ns["g2"].period == 2 and bool(ns["g2"].stable)
    assert ns["diagram"].kinds()[1] == "period-1"


def test_design(run):
    ns = run("05_design.py")
    np.testing.assert_array_equal(ns["u"], 1.0)  # the upper corner of the box
    assert ns["v_opt"] > ns["v0"] * 1.05
