"""Bad input: one clear error naming the key and the rule; CLI exit 2, no traceback."""

from __future__ import annotations

import subprocess
import sys
import tomllib
from importlib import resources

import pytest

import acld
from acld.cli import main

STRUCTURE1 = resources.files("acld.data").joinpath("structure1.toml").read_text()


def _doc():
    return tomllib.loads(STRUCTURE1)


def _error(doc) -> acld.ConfigError:
    with pytest.raises(acld.ConfigError) as info:
        acld.parse_config(doc)
    return info.value


def test_paper_config_is_valid():
    cfg = acld.paper_config("structure1")
    assert cfg.patches[0].viscoelastic.width == cfg.beam.width  # width defaults to beam's
    assert cfg.patches[0].viscoelastic.ghm[0].omega == 1e4


@pytest.mark.parametrize("path, value, key, rule", [
    (("beam", "length"), -1.0, "beam.length", "must be positive"),
    (("beam", "thickness"), 0.0, "beam.thickness", "must be positive"),
    (("beam", "youngs_modulus"), "7e10", "beam.youngs_modulus", "must be a number"),
    (("beam", "density"), -2700.0, "beam.density", "must be positive"),
    (("mesh", "elements"), 8.5, "mesh.elements", "must be an integer"),
    (("mesh", "elements"), 0, "mesh.elements", "must be >= 1"),
    (("patches", 0, "length"), -0.01, "patches[0].length", "must be positive"),
    (("patches", 0, "viscoelastic", "thickness"), 0, "patches[0].viscoelastic.thickness",
     "must be positive"),
    (("patches", 0, "viscoelastic", "g_inf"), -5e5, "patches[0].viscoelastic.g_inf",
     "must be positive"),
    (("patches", 0, "piezo", "youngs_modulus"), 0.0, "patches[0].piezo.youngs_modulus",
     "must be positive"),
    (("patches", 0, "piezo", "density"), True, "patches[0].piezo.density", "must be a number"),
    (("patches", 0, "piezo", "d31"), 0.0, "patches[0].piezo.d31", "must be non-zero"),
])
def test_bad_values_name_key_and_rule(path, value, key, rule):
    doc = _doc()
    target = doc
    for p in path[:-1]:
        target = target[p]
    target[path[-1]] = value
    err = _error(doc)
    assert err.key == key and rule in err.rule


@pytest.mark.parametrize("field", ["alpha", "zeta", "omega"])
def test_non_positive_ghm_parameter(field):
    doc = _doc()
    doc["patches"][0]["viscoelastic"]["ghm"][0][field] = -1.0
    err = _error(doc)
    assert err.key == f"patches[0].viscoelastic.ghm[0].{field}"
    assert "must be positive" in err.rule


def test_missing_key_and_unknown_key():
    doc = _doc()
    del doc["beam"]["width"]
    assert _error(doc).key == "beam.width"
    doc = _doc()
    doc["beam"]["lenght"] = 1.0
    err = _error(doc)
    assert err.key == "beam.lenght" and "unknown key" in err.rule


def test_patch_outside_the_beam():
    doc = _doc()
    doc["patches"][0]["start"] = 0.25
    err = _error(doc)
    assert err.key == "patches[0]" and "inside the beam" in err.rule


def test_overlapping_patches():
    doc = _doc()
    second = tomllib.loads(STRUCTURE1)["patches"][0]
    second["start"] = 0.0981
    doc["patches"].append(second)
    err = _error(doc)
    assert err.key == "patches[1]" and "overlaps patches[0]" in err.rule


def test_cli_missing_file(capsys, tmp_path):
    assert main(["modes", str(tmp_path / "none.toml")]) == 2
    err = capsys.readouterr().err
    assert "file not found" in err and "Traceback" not in err


def test_cli_not_toml(capsys, tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("[beam\nlength = ")
    assert main(["modes", str(bad)]) == 2
    assert "is not valid TOML" in capsys.readouterr().err


def test_cli_bad_value_as_a_process(tmp_path):
    bad = tmp_path / "neg.toml"
    bad.write_text(STRUCTURE1.replace("thickness = 0.002286", "thickness = -0.002286"))
    proc = subprocess.run([sys.executable, "-m", "acld.cli", "modes", str(bad)],
                          capture_output=True, text=True)
    assert proc.returncode == 2
    assert proc.stderr.strip() == ("acld: error: beam.thickness: must be positive "
                                   "(got -0.002286)")
    assert proc.stdout == ""


def test_cli_too_many_modes(capsys):
    assert main(["modes", "--paper", "structure1", "--modes", "1000"]) == 2
    assert "only" in capsys.readouterr().err
