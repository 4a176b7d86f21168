"""The `jaxwalk` command, run in-process (shares compiled functions with the tests)."""

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from jaxwalk._apps._cli import main
from jaxwalk._apps._cli._answer import header as _header
from jaxwalk._apps._cli._parser import parser as _parser


def test_gait_default_is_the_gbt_walker(capsys):
    assert main(["gait"]) == 0
    out = capsys.readouterr().out
    assert "KneedWalker (gb-female)" in out and "verified" in out and "m/s" in out


def test_gait_json(capsys):
    assert main(["gait", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["result"] == "verified" and data["period"] == 1
    assert 1.3 < data["speed_m_per_s"] < 1.5


def test_sensitivity_table(capsys):
    assert main(["sensitivity"]) == 0
    out = capsys.readouterr().out
    assert out.startswith("KneedWalker (gb-female)\nd speed / d field")
    assert "foot_radius" in out and "elasticity" in out


def test_text_answers_name_the_walker_and_its_units():
    # A walker built from --body is labelled as such (it was the default preset's
    # name); a dimensionless walker says what its "m" and "s" are.
    import jaxwalk as jw

    args = _parser().parse_args(["gait", "--body", "1.85,90,male"])
    assert _header(args, jw.presets.gb_female()) == "KneedWalker (body 1.85,90,male)"
    args = _parser().parse_args(["gait", "--model", "simplest"])
    text = _header(args, jw.SimplestWalker(0.009))
    assert text.splitlines()[1].startswith("units: dimensionless: lengths in leg")
    args = _parser().parse_args(["gait"])
    assert _header(args, jw.presets.gb_female()) == "KneedWalker (gb-female)"


@pytest.mark.parametrize(
    "argv, message",
    [
        (["gait", "--set", "shank_lenght=0.4"], "valid fields: thigh_mass"),
        (["gait", "--set", "thigh_mass=-1"], "thigh_mass > 0"),
        (["gait", "--set", "slope"], "FIELD=VALUE"),
        (["gait", "--guess", "1,2"], "three numbers"),
        (["gait", "--period", "0"], "--period must be >= 1"),
    ],
)
def test_bad_input_exits_2_with_a_message(capsys, argv, message):
    assert main(argv) == 2
    assert message in capsys.readouterr().err


def test_no_gait_exits_1_and_suggests_next_steps(capsys):
    # Newton only: with the default strategy the homotopy from the anchor walker
    # (here the same walker) finds the gait whatever the guess.
    argv = ["--model", "simplest", "--guess", "0.6,-0.1,0.5", "--strategy", "newton"]
    code = main(["gait", *argv])
    assert code == 1
    err = capsys.readouterr().err
    assert "No verified gait" in err and "--guess" in err


def test_sweep_command_table_and_csv(capsys, tmp_path):
    csv = tmp_path / "s.csv"
    argv = ["sweep", "--axis", "foot_radius=0.30,0.31", "--csv", str(csv)]
    assert main(argv) == 0
    out = capsys.readouterr().out
    assert "2 of 2 points walk" in out and "speed [m/s]" in out
    assert csv.read_text().count("\n") == 3
    assert main(argv) == 2  # the CSV exists
    assert "exists" in capsys.readouterr().err


def test_sweep_command_errors(capsys):
    assert main(["sweep"]) == 2
    assert "--axis" in capsys.readouterr().err
    assert main(["sweep", "--axis", "foot=0.3"]) == 2
    assert "no field 'foot'" in capsys.readouterr().err
    assert main(["sweep", "--axis", "slope=a:b:c"]) == 2
    assert "START:STOP:N" in capsys.readouterr().err


def test_walk_and_bifurcation_commands(capsys, tmp_path):
    steps_csv = tmp_path / "w.csv"
    argv = ["walk", "--model", "simplest", "--steps", "200", "--json"]
    assert main([*argv, "--csv", str(steps_csv)]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["attractor"] == "period-1" and data["steps_walked"] == 200
    table = pd.read_csv(steps_csv)
    assert len(table) == 200 and table["completed"].all()
    # The table's steps are the walk's: its mean over the kept half is the mean
    # speed the walk reports (distance / time over steps 101-200).
    kept = table.iloc[100:]
    np.testing.assert_allclose(
        (kept["step_length [m]"] * np.cos(0.009)).sum() / kept["step_time [s]"].sum(),
        data["mean_speed_m_per_s"],
        rtol=1e-12,
    )
    png = tmp_path / "b.png"
    bif_csv = tmp_path / "b.csv"
    argv = [
        "bifurcation",
        "--model",
        "simplest",
        "--values",
        "0.0125,0.0165,0.0193",
        "--steps",
        "600",
        "--transient",
        "400",
        "--plot",
        str(png),
        "--csv",
        str(bif_csv),
    ]
    assert main(argv) == 0
    out = capsys.readouterr().out
    assert "period-2" in out and "fell" in out
    assert png.read_bytes()[:4] == b"\x89PNG"
    rows = pd.read_csv(bif_csv)
    assert list(rows["slope"]) == [0.0125, 0.0165, 0.0193]
    assert list(rows["attractor"])[1] == "period-2"


def test_console_script_reuses_stored_programs(
    tmp_path, garcia_gait, monkeypatch, capsys
):
    """`python -m jaxwalk` (the console script) loads the gait program that another
    process stored (the test run's, for `garcia_gait`: a simplest walker, the
    class `--model simplest` runs) instead of compiling it, in each of two runs,
    which print the same gait; `cache info` lists it, `cache clear --stale` removes
    only another build's copy and `cache clear` removes it.
    (A process that compiles and stores, and a second that loads: tests/test_cache.py,
    on a small program.)"""
    import os
    import shutil
    import subprocess
    import sys

    shared = Path(os.environ["JAXWALK_CACHE_DIR"]) / "programs"
    (tmp_path / "programs").mkdir()
    for path in shared.glob("gait-*.jwx"):
        shutil.copy(path, tmp_path / "programs")
    copied = sorted(p.name for p in (tmp_path / "programs").iterdir())
    assert copied
    env = dict(os.environ, JAXWALK_CACHE_DIR=str(tmp_path))
    env.pop("EQX_ON_ERROR", None)
    argv = [sys.executable, "-m", "jaxwalk", "gait", "--model", "simplest", "--json"]
    runs = [
        subprocess.run(argv, env=env, capture_output=True, text=True, timeout=300)
        for _ in range(2)
    ]
    assert [r.returncode for r in runs] == [0, 0], runs[0].stderr
    assert runs[0].stdout == runs[1].stdout
    assert json.loads(runs[0].stdout)["result"] == "verified"
    # Nothing compiled: a compile would have stored a program beside the copies.
    assert sorted(p.name for p in (tmp_path / "programs").iterdir()) == copied
    # The read-only and clearing subcommands in this process (the store's folder
    # is read at each use).
    monkeypatch.setenv("JAXWALK_CACHE_DIR", str(tmp_path))

    def cache(*args):
        code = main(["cache", *args])
        return code, capsys.readouterr().out

    code, info = cache()
    assert code == 0 and all(name in info for name in copied)
    assert f"{len(copied)} program(s)" in info and "other builds" not in info
    # A program another build stored (here a copy under another build tag): listed
    # as such, and `clear --stale` deletes it and nothing else.
    name, build, digest = Path(copied[0]).stem.rsplit("-", 2)
    other = f"{name}-{'0' * 8 if build != '0' * 8 else '1' * 8}-{digest}.jwx"
    shutil.copy(tmp_path / "programs" / copied[0], tmp_path / "programs" / other)
    _, info = cache()
    assert "1 of them" in info and "from other builds" in info
    _, clear = cache("clear", "--stale")
    assert "removed 1 stored program(s) of other builds" in clear
    assert sorted(p.name for p in (tmp_path / "programs").iterdir()) == copied
    code, clear = cache("clear")
    assert code == 0
    assert f"removed {len(copied)} stored program" in clear
    assert not list((tmp_path / "programs").glob("*.jwx"))
    # A user who turns on JAX's own persistent compilation cache: it serves the
    # second run, and jaxwalk's store stands aside (jaxlib 0.10.2 failed loading
    # executables from both in one process). (A short walk: its program compiles
    # in a fraction of the gait program's time.)
    env["JAX_COMPILATION_CACHE_DIR"] = str(tmp_path / "xla")
    garcia = "0.2003109004483,-0.19983247293,-0.18400947296"
    walk = [*argv[:3], "walk", "--model", "simplest", "--steps", "6", "--json"]
    walk += ["--guess", garcia]
    runs = [
        subprocess.run(walk, env=env, capture_output=True, text=True, timeout=300)
        for _ in range(2)
    ]
    assert [r.returncode for r in runs] == [0, 0], runs[1].stderr
    assert runs[0].stdout == runs[1].stdout
    assert json.loads(runs[0].stdout)["steps_walked"] == 6
    assert not list((tmp_path / "programs").glob("*.jwx"))
    assert any((tmp_path / "xla").iterdir())
    cache = [sys.executable, "-m", "jaxwalk", "cache"]
    info = subprocess.run(cache, env=env, capture_output=True, text=True)
    assert "JAX's compilation cache is on" in info.stdout


def test_simulate_command_and_more_error_paths(capsys):
    # From near Garcia's gait the walker walks all three steps: exit 0. From a
    # swing that is too fast it takes one step and falls on the second: exit 1.
    garcia = "0.2003109004,-0.1998324729,-0.184009473"
    argv = ["simulate", "--model", "simplest", "--steps", "3", "--json", "--guess"]
    assert main([*argv, garcia]) == 0
    table = json.loads(capsys.readouterr().out)
    assert table["step"] == [1, 2, 3] and table["result"] == ["ok"] * 3
    assert main([*argv, "0.2,-0.2,0.05"]) == 1
    table = json.loads(capsys.readouterr().out)
    assert table["result"][0] == "ok" and "fell" in table["result"][1]
    argv = ["simulate", "--model", "simplest", "--guess", garcia, "--steps"]
    assert main(argv + ["0"]) == 2
    assert "steps must be a positive integer" in capsys.readouterr().err
    bad_guess = [
        "--model",
        "simplest",
        "--guess",
        "0.6,-0.1,0.5",
        "--strategy",
        "newton",
    ]
    assert main(["sensitivity", *bad_guess]) == 1
    assert "No verified gait" in capsys.readouterr().err
    assert main(["bifurcation", "--model", "simplest", "--values", "a:b"]) == 2
    assert "START:STOP:N" in capsys.readouterr().err
    assert main(["walk", "--model", "simplest", "--steps", "1"]) == 2
    assert "steps must be an integer >= 2" in capsys.readouterr().err
    assert main(["gait", "--set", "foot_radius=2"]) == 2
    assert "foot_radius" in capsys.readouterr().err


def test_short_walk_unwritable_out_and_version(capsys, tmp_path):
    # A few steps (a short film) are classified with the periods they can show:
    # from Garcia's gait itself, period 1.
    garcia = "0.2003109004483,-0.19983247293,-0.18400947296"
    argv = ["walk", "--model", "simplest", "--steps", "6", "--json", "--guess"]
    assert main([*argv, garcia]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["steps_walked"] == 6 and data["attractor"] == "period-1"
    # Past the period doubling the same start does not repeat within the 3 kept
    # steps: too short to say more (not "aperiodic"). The film of those steps at 2
    # frames a second (matplotlib draws each frame: tests/test_plot.py checks
    # the frames themselves).
    gif = tmp_path / "short.gif"
    film = ["--set", "slope=0.0165", "--animate", str(gif), "--fps", "2"]
    assert main([*argv, garcia, *film]) == 0
    res = capsys.readouterr()
    assert json.loads(res.out)["attractor"].startswith("too short to classify (3 steps")
    assert "(6 steps," in res.err  # and it films them
    assert gif.read_bytes()[:3] == b"GIF"
    # An output file that cannot be written: a message and exit 2, no traceback.
    missing = tmp_path / "no" / "such" / "folder" / "g.json"
    argv = ["gait", "--model", "simplest", "--out", str(missing)]
    assert main(argv) == 2
    assert "cannot write" in capsys.readouterr().err
    with pytest.raises(SystemExit) as e:
        main(["--version"])
    assert e.value.code == 0 and capsys.readouterr().out.startswith("jaxwalk ")


def test_body_builds_the_walker_and_help_shows_an_example(capsys):
    # The GB/T table at its reference body is exactly the preset: the same gait.
    argv = ["gait", "--json", "--body", "1.57,52,female", "--table", "gbt17245"]
    assert main(argv) == 0
    body = json.loads(capsys.readouterr().out)
    assert main(["gait", "--json"]) == 0
    preset = json.loads(capsys.readouterr().out)
    assert body["speed_m_per_s"] == preset["speed_m_per_s"]
    for bad, message in [
        ("1.7,60", "HEIGHT,MASS,SEX"),
        ("tall,60,female", "must be numbers"),
        ("1.7,60,other", "sex must be"),
    ]:
        assert main(["gait", "--body", bad]) == 2
        assert message in capsys.readouterr().err
    assert main(["gait", "--body", "1.7,60,male", "--model", "compass"]) == 2
    assert "kneed walker" in capsys.readouterr().err
    for command in ("gait", "sweep", "walk", "bifurcation", "cache"):
        with pytest.raises(SystemExit):
            main([command, "--help"])
        example = capsys.readouterr().out.strip().splitlines()[-1]
        assert example.startswith(f"example: jaxwalk {command}")


def test_json_names_its_inputs_with_units_and_the_versions(capsys, tmp_path):
    assert main(["gait", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    inputs = data["inputs"]
    assert inputs["model"] == "kneed" and inputs["source"] == "preset gb-female"
    assert inputs["fields"]["thigh_mass"] == {"value": 7.52, "unit": "kg"}
    assert inputs["fields"]["slope"]["unit"] == "rad"
    assert inputs["fields"]["thigh_inertia"]["unit"] == "kg m²"
    assert {"jaxwalk", "jax", "diffrax", "optimistix", "equinox"} <= set(
        data["versions"]
    )
    out = tmp_path / "g.json"
    assert main(["gait", "--out", str(out)]) == 0
    saved = json.loads(out.read_text())
    assert saved["gait"]["speed_m_per_s"] == data["speed_m_per_s"]
    assert saved["inputs"] == inputs and saved["versions"] == data["versions"]


def test_sensitivity_json_gives_each_derivative_its_unit(capsys):
    assert main(["sensitivity", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    units = {r["field"]: r["unit"] for r in data["rows"]}
    assert units["thigh_mass"] == "m/s per kg" and units["slope"] == "m/s per rad"
    assert units["gravity"] == "m/s per m/s²" and data["unit"] == "m/s"
    assert data["inputs"]["fields"]["foot_radius"]["unit"] == "m"
    assert main(["sensitivity"]) == 0
    assert "m/s per kg m²" in capsys.readouterr().out


def test_sweep_json_is_the_table_with_its_inputs(capsys):
    assert main(["sweep", "--axis", "foot_radius=0.30,0.31", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["axes"] == [{"name": "foot_radius", "unit": "m", "values": [0.3, 0.31]}]
    assert data["walk"] == 2 and len(data["rows"]) == 2
    assert data["rows"][0]["foot_radius [m]"] == 0.3
    assert 1.0 < data["rows"][0]["speed [m/s]"] < 2.0
    assert data["inputs"]["model"] == "kneed" and "jax" in data["versions"]


def test_no_gait_is_said_once_with_a_hint_that_was_not_tried(capsys):
    argv = ["--model", "simplest", "--guess", "0.6,-0.1,0.5", "--strategy", "newton"]
    assert main(["gait", *argv]) == 1
    res = capsys.readouterr()
    assert res.out == ""  # no table of NaN
    (line,) = res.err.splitlines()
    why, tried = line.split(". Tried ")
    assert why.startswith("No verified gait: ") and len(why) > len("No verified gait: ")
    assert tried.startswith("--strategy newton from --guess 0.6,-0.1,0.5, --period 1")
    assert tried.split(". Next: ")[1].startswith("--strategy auto")
    assert main(["gait", *argv, "--json"]) == 1
    res = capsys.readouterr()
    data = json.loads(res.out)
    assert data["result"] in why and data["next"][0].startswith("--strategy auto")
    assert data["inputs"]["guess"] == "0.6,-0.1,0.5" and len(res.err.splitlines()) == 1
