"""Parameter files and result files."""

import json

import pytest

import jaxwalk as jw
from jaxwalk._apps._cli import main


def test_round_trip_json_and_toml(tmp_path, gbt):
    p = tmp_path / "walker.json"
    jw.write_json(p, jw.model_to_dict(gbt))
    assert jw.model_to_dict(jw.load_model(p)) == jw.model_to_dict(gbt)
    t = tmp_path / "walker.toml"
    t.write_text('model = "kneed"\npreset = "gb-female"\nslope = 0.21\n')
    m = jw.load_model(t)
    assert float(m.slope) == 0.21 and float(m.thigh_mass) == 7.52


@pytest.mark.parametrize(
    "text, message",
    [
        ('{"model": "kneed", "shank_lenght": 0.4}', "unknown key(s) 'shank_lenght'"),
        ('{"thigh_mass": "heavy"}', "'thigh_mass' must be a number"),
        ('{"thigh_mass": true}', "'thigh_mass' must be a number"),
        ('{"thigh_mass": null}', "'thigh_mass' has no value"),
        ('{"model": "simplest"}', "'slope' has no value"),
        ('{"model": "biped"}', "'model' must be one of"),
        ('{"model": ["simplest"]}', "'model' must be one of"),
        ('{"preset": 3}', "'preset' must be one of"),
        ('{"thigh_mass": -2}', "thigh_mass > 0"),
        ("{not json", "is not valid JSON"),
        ("[1, 2]", "must hold a table"),
    ],
)
def test_bad_parameter_files_say_what_is_wrong(tmp_path, text, message):
    p = tmp_path / "bad.json"
    p.write_text(text)
    with pytest.raises(ValueError) as info:
        jw.load_model(p)
    assert message in str(info.value)


def test_missing_file_and_wrong_suffix(tmp_path):
    with pytest.raises(ValueError, match="cannot read parameter file"):
        jw.load_model(tmp_path / "nope.json")
    p = tmp_path / "w.yaml"
    p.write_text("slope: 1")
    with pytest.raises(ValueError, match="use a .json or .toml file"):
        jw.load_model(p)


def test_write_refuses_to_overwrite_and_is_atomic(tmp_path):
    p = tmp_path / "out.json"
    jw.write_json(p, {"a": 1})
    with pytest.raises(FileExistsError, match="--force"):
        jw.write_json(p, {"a": 2})
    # A failure while writing leaves the old file intact and no temporary behind.
    with pytest.raises(TypeError):
        jw.write_json(p, {"a": object()}, force=True)
    assert json.loads(p.read_text()) == {"a": 1}
    assert [f.name for f in tmp_path.iterdir()] == ["out.json"]
    jw.write_json(p, {"a": 3}, force=True)
    assert json.loads(p.read_text()) == {"a": 3}


def test_cli_params_and_out(tmp_path, capsys):
    params = tmp_path / "w.toml"
    params.write_text('model = "kneed"\n')
    out = tmp_path / "gait.json"
    assert main(["gait", "--params", str(params), "--out", str(out)]) == 0
    data = json.loads(out.read_text())
    assert data["gait"]["result"] == "verified" and data["model"]["model"] == "kneed"
    capsys.readouterr()
    assert main(["gait", "--params", str(params), "--out", str(out)]) == 2
    assert "--force" in capsys.readouterr().err
    bad = tmp_path / "bad.toml"
    bad.write_text("thigh_mas = 1.0\n")
    assert main(["gait", "--params", str(bad)]) == 2
    assert "unknown key(s) 'thigh_mas'" in capsys.readouterr().err
