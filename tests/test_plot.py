"""Plots and films: smoke tests with the Agg backend, and checks that the drawn
geometry is the simulated one."""

import gc
import json
import shutil
import warnings

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402
from PIL import Image  # noqa: E402

import jaxwalk as jw  # noqa: E402
from jaxwalk._apps._cli import main  # noqa: E402


@pytest.fixture(autouse=True)
def _close_figures():
    yield
    plt.close("all")


def test_gif_has_one_frame_per_sample_time(tmp_path, gbt, gbt_film):
    path = tmp_path / "walk.gif"
    # A caller who keeps only the file is not warned that the returned
    # animation was never rendered: it was, frame by frame, into the file.
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        jw.plot.animate(gbt_film, gbt, path, fps=10)
        gc.collect()
    assert not [w for w in caught if "without rendering" in str(w.message)]
    fr = jw.plot.frames(gbt_film, gbt, fps=10)
    duration = float(np.nanmax(gbt_film.t))
    assert len(fr) == int(np.floor(duration * 10)) + 1
    with Image.open(path) as im:
        assert im.format == "GIF"
        assert im.n_frames == len(fr)
        # Frames differ: the walker moves.
        im.seek(0)
        first = np.asarray(im.convert("L"), float)
        im.seek(len(fr) // 2)
        middle = np.asarray(im.convert("L"), float)
    assert np.abs(first - middle).mean() > 0.1


def test_frames_are_the_simulated_walk(gbt, gbt_gait, gbt_film):
    fr = jw.plot.frames(gbt_film, gbt, fps=50)
    t = np.asarray(gbt_film.t)
    assert fr.t[0] == t[0, 0, 0] and np.isclose(fr.t[-1], np.nanmax(t))
    np.testing.assert_allclose(np.diff(fr.t), np.diff(fr.t)[0], rtol=1e-9)
    # The stance foot rolls: its arc centre stays one radius above the ground line
    # (normal distance, slope frame), and the drawn sole is a radius from the centre.
    r, g = float(gbt.foot_radius), float(gbt.slope)
    normal = np.array([np.sin(g), np.cos(g)])
    height = fr.points["stance_center"] @ normal
    np.testing.assert_allclose(height, r, atol=1e-9)
    np.testing.assert_allclose(np.linalg.norm(fr.points["stance_down"], axis=1), 1)
    # Leg lengths are kept: hip to stance knee is the thigh (frames interpolate
    # linearly between samples 1/30 of a phase apart: a chord, shorter by < 1e-3).
    thigh = np.linalg.norm(fr.points["hip"] - fr.points["stance_knee"], axis=1)
    np.testing.assert_allclose(thigh, float(gbt.thigh_length), rtol=1e-3)
    exact = jw.plot.frames(gbt_film, gbt, count=2)  # the first and last samples
    thigh = np.linalg.norm(exact.points["hip"] - exact.points["stance_knee"], axis=1)
    np.testing.assert_allclose(thigh, float(gbt.thigh_length), rtol=1e-12)
    # The hip advances one step length per step.
    hip0 = np.asarray(gbt_film.points["hip"])[:, 0, 0, 0]
    step = np.diff(hip0)
    np.testing.assert_allclose(step, float(gbt_gait.step_length) * np.cos(g), rtol=1e-6)
    with pytest.raises(ValueError, match="count must be"):
        jw.plot.frames(gbt_film, gbt, count=0)


def test_snapshot_strip_png(tmp_path, gbt, gbt_film):
    path = tmp_path / "strip.png"
    fig = jw.plot.snapshots(gbt_film, gbt, count=8, path=path)
    assert path.read_bytes()[:4] == b"\x89PNG"
    # 8 poses × (2 legs × (leg, knee, foot arc) + hip) line artists, plus the ground.
    assert len(fig.axes[0].lines) == 8 * 7 + 1


def test_film_refuses_a_bad_format(tmp_path, gbt, gbt_film):
    with pytest.raises(ValueError, match=".gif or .mp4"):
        jw.plot.animate(gbt_film, gbt, tmp_path / "walk.avi")


def test_mp4_needs_ffmpeg_or_is_written(tmp_path, gbt, gbt_film):
    path = tmp_path / "walk.mp4"
    if shutil.which("ffmpeg") is None:
        with pytest.raises(ValueError, match="needs ffmpeg"):
            jw.plot.animate(gbt_film, gbt, path, fps=5)
    else:
        jw.plot.animate(gbt_film, gbt, path, fps=5)
        assert path.stat().st_size > 1000


def test_chart_functions_draw(gbt, gbt_gait, gbt_film):
    ax = jw.plot.joint_angles(gbt_film)
    assert len(ax.lines) == 3
    ax = jw.plot.phase_portrait(gbt_film, coordinate=1)
    q = ax.lines[0].get_xdata()
    assert np.isfinite(q).all() and len(q) == 6 * 2 * 30
    ax = jw.plot.multipliers(gbt_gait)
    np.testing.assert_allclose(
        np.sort(ax.lines[1].get_xdata()),
        np.sort(np.asarray(gbt_gait.multipliers).real),
    )
    sens = jw.sensitivity(gbt, "speed", guess=gbt_gait)
    ax = jw.plot.sensitivity(sens, top=5)
    assert len(ax.patches) == 5
    x = np.array([0.1, 0.2, 0.3, 0.4])
    ax = jw.plot.speed_curve(
        x, [1.0, np.nan, 1.2, 1.3], [True, True, False, True], [1.0, 1.0, np.nan, 2.0]
    )
    # One line, stable and unstable markers, two tangents (NaN points skipped).
    assert len(ax.lines) == 3 + 2
    assert ax.get_ylabel() == "walking speed (m/s)"


def test_cli_walk_writes_a_gif(tmp_path, capsys, gbt_film):
    gif = tmp_path / "w.gif"
    argv = ["walk", "--steps", "40", "--transient", "20", "--animate", str(gif)]
    assert main(argv + ["--json"]) == 0
    res = capsys.readouterr()
    assert json.loads(res.out)["steps_walked"] == 40
    assert "(6 steps," in res.err and "frames)" in res.err
    with Image.open(gif) as im:
        assert im.n_frames > 20
    assert main(argv) == 2  # the film exists
    assert "exists" in capsys.readouterr().err
    assert main(["walk", "--animate", str(tmp_path / "w.avi")]) == 2
