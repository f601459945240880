"""Bad input: one clear error naming the key and the rule; CLI exit 2, no traceback."""

from __future__ import annotations

import subprocess
import sys
import tomllib
from importlib import resources

import numpy as np
import pytest

import acld
from acld.model import config as cfgmod
from acld.cli.main import main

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


# -- plausibility ranges and file checks (issue 10) ------------------------------------------

#: (path into the document, range, whether the range's ends can be tried alone: a beam
#: length of 1e-6 m would also put the patch outside the beam).
RANGED = [
    (("beam", "length"), cfgmod.LENGTH_RANGE_M, False),
    (("beam", "width"), cfgmod.LENGTH_RANGE_M, True),
    (("beam", "thickness"), cfgmod.LENGTH_RANGE_M, True),
    (("beam", "youngs_modulus"), cfgmod.MODULUS_RANGE_PA, True),
    (("beam", "density"), cfgmod.DENSITY_RANGE_KG_M3, True),
    (("patches", 0, "length"), cfgmod.LENGTH_RANGE_M, False),
    (("patches", 0, "viscoelastic", "thickness"), cfgmod.LENGTH_RANGE_M, True),
    (("patches", 0, "viscoelastic", "density"), cfgmod.DENSITY_RANGE_KG_M3, True),
    (("patches", 0, "viscoelastic", "g_inf"), cfgmod.G_INF_RANGE_PA, True),
    (("patches", 0, "viscoelastic", "ghm", 0, "alpha"), cfgmod.GHM_COEFFICIENT_RANGE, True),
    (("patches", 0, "viscoelastic", "ghm", 0, "zeta"), cfgmod.GHM_COEFFICIENT_RANGE, True),
    (("patches", 0, "viscoelastic", "ghm", 0, "omega"), cfgmod.GHM_OMEGA_RANGE_RAD_S, True),
    (("patches", 0, "piezo", "thickness"), cfgmod.LENGTH_RANGE_M, True),
    (("patches", 0, "piezo", "youngs_modulus"), cfgmod.MODULUS_RANGE_PA, True),
    (("patches", 0, "piezo", "density"), cfgmod.DENSITY_RANGE_KG_M3, True),
    (("patches", 0, "piezo", "d31"), cfgmod.D31_RANGE_M_PER_V, True),
    (("patches", 0, "piezo", "max_voltage"), cfgmod.MAX_VOLTAGE_RANGE_V, True),
]


def _set(doc, path, value):
    target = doc
    for p in path[:-1]:
        target = target[p]
    target[path[-1]] = value
    return doc


def _name(path) -> str:
    return "".join(f"[{p}]" if isinstance(p, int) else f".{p}" for p in path).lstrip(".")


@pytest.mark.parametrize("path, bounds, ends", RANGED, ids=[_name(r[0]) for r in RANGED])
def test_values_outside_the_plausible_range_are_refused(path, bounds, ends):
    low, high = bounds
    for value in (low / 2, high * 2, 1e300, 1e-300):
        err = _error(_set(_doc(), path, value))
        assert err.key == _name(path) and "must be within" in err.rule, err
        assert f"{low:g}..{high:g}" in err.rule
    if ends:
        for value in (low, high):
            acld.parse_config(_set(_doc(), path, value))
    if path[-1] == "d31":  # the range is of |d31|: both signs
        acld.parse_config(_set(_doc(), path, -low))
        assert "|d31|" in _error(_set(_doc(), path, -high * 2)).rule


def test_every_range_is_documented_in_the_schema():
    names = [n for n in dir(cfgmod) if n.endswith(("_RANGE_M", "_RANGE_PA", "_RANGE_KG_M3",
                                                   "_RANGE_M_PER_V", "_RANGE", "_RANGE_RAD_S",
                                                   "_RANGE_V"))]
    assert len(names) == 9  # POISSON_RANGE (free layers) is the ninth
    # The schema's table lives in acld.model.schema (config re-exports its names).
    from acld.model import schema

    for name in names + ["MAX_ELEMENTS", "MAX_GHM_TERMS", "MAX_PATCHES", "MAX_CONFIG_BYTES"]:
        assert name in schema.__doc__, name


def test_real_beams_from_mems_to_civil_scale_are_accepted():
    # A silicon MEMS cantilever with an AlN film (d31 about -2e-12 m/V) on a 2 um polymer,
    # and a 6 m steel member with a soft foam (G about 1e4 Pa, two GHM terms) under PVDF
    # (E about 2e9 Pa, d31 about 2.3e-11 m/V), one patch at the root and one mid-span.
    mems = {"beam": {"length": 5e-4, "width": 1e-4, "thickness": 5e-6, "youngs_modulus": 1.69e11,
                     "density": 2330.0},
            "mesh": {"elements": 10},
            "patches": [{"start": 0.0, "length": 1e-4,
                         "viscoelastic": {"thickness": 2e-6, "density": 1100.0, "g_inf": 1e6,
                                          "ghm": [{"alpha": 2.0, "zeta": 1.0, "omega": 1e7}]},
                         "piezo": {"thickness": 1e-6, "youngs_modulus": 3.3e11,
                                   "density": 3260.0, "d31": -2e-12}}]}
    layer = {"viscoelastic": {"thickness": 0.01, "density": 30.0, "g_inf": 1e4,
                              "ghm": [{"alpha": 3.0, "zeta": 2.0, "omega": 50.0},
                                      {"alpha": 1.0, "zeta": 0.5, "omega": 800.0}]},
             "piezo": {"thickness": 1e-4, "youngs_modulus": 2e9, "density": 1780.0,
                       "d31": 2.3e-11, "max_voltage": 3000.0}}
    civil = {"beam": {"length": 6.0, "width": 0.3, "thickness": 0.4, "youngs_modulus": 2.1e11,
                      "density": 7850.0},
             "mesh": {"elements": 12, "max_element_length": 0.25},
             "patches": [{"start": 0.0, "length": 1.0, **layer},
                         {"start": 3.0, "length": 1.0, **layer}]}
    for doc in (mems, civil):
        config = acld.parse_config(doc)
        acld.build_mesh(config)  # the patch edges fit the mesh


def test_mesh_size_caps():
    assert acld.parse_config(_set(_doc(), ("mesh", "elements"),
                                  cfgmod.MAX_ELEMENTS)).elements == cfgmod.MAX_ELEMENTS
    for value in (cfgmod.MAX_ELEMENTS + 1, 2**62):
        err = _error(_set(_doc(), ("mesh", "elements"), value))
        assert err.key == "mesh.elements" and "MAX_ELEMENTS" in err.rule
    length = _doc()["beam"]["length"]
    for value in (length * 1.01, length / cfgmod.MAX_ELEMENTS / 2):
        err = _error(_set(_doc(), ("mesh", "max_element_length"), value))
        assert err.key == "mesh.max_element_length" and "must be within" in err.rule
    acld.parse_config(_set(_doc(), ("mesh", "max_element_length"), length / 100))


def test_config_file_size_limit_is_exact(tmp_path):
    # Padded with a comment to exactly the limit (accepted) and one byte more (refused).
    for extra, accepted in ((0, True), (1, False)):
        path = tmp_path / f"pad{extra}.toml"
        head = STRUCTURE1.encode() + b"\n#"
        path.write_bytes(head + b"x" * (cfgmod.MAX_CONFIG_BYTES - len(head) + extra))
        assert path.stat().st_size == cfgmod.MAX_CONFIG_BYTES + extra
        if accepted:
            assert acld.load_config(path).elements == 8
        else:
            with pytest.raises(acld.ConfigError, match="1 MiB"):
                acld.load_config(path)


def test_deep_nesting_and_non_text_are_one_error():
    with pytest.raises(acld.ConfigError, match="nested too deeply"):
        acld.loads_config("a = " + "[" * 100_000 + "]" * 100_000)
    with pytest.raises(acld.ConfigError, match="must be TOML text"):
        acld.loads_config(b"[beam]")


def test_a_patch_ending_within_the_merge_rule_past_the_tip_ends_at_the_tip():
    # The issue: a patch ending 4e-7 m past the tip of a 0.320152 m beam was refused with
    # "0.320152 m > beam.length = 0.320152 m". 4e-7 m is below 0.1% of an element
    # (0.04 m / 1000 = 4e-5 m), the rule the mesh merges edges by: accepted, ending at the
    # tip; 1e-3 m past is refused with enough digits to see why.
    length = 0.320152
    text = (resources.files("acld") / "data" / "structure1.toml").read_text()
    text = text.replace("length = 0.2616", f"length = {length}")
    start = length - 0.0654
    near = text.replace("start = 0.0654", f"start = {start + 4e-7!r}")
    cfg = acld.loads_config(near)
    assert cfg.patches[0].end == pytest.approx(length, abs=1e-15)
    nodes = acld.build_mesh(cfg).node_x
    assert nodes[-1] == length and np.all(np.diff(nodes) > 0.03)  # no sliver element
    far = text.replace("start = 0.0654", f"start = {start + 1e-3!r}")
    with pytest.raises(acld.ConfigError, match=r"ends 0.001 m past the tip \(beam.length = "
                                               r"0.320152 m; up to 4e-05 m"):
        acld.loads_config(far)


def test_a_configuration_with_a_utf8_byte_order_mark_reads_as_without(tmp_path):
    # (was "invalid TOML") Some Windows editors start UTF-8 files with EF BB BF.
    text = (resources.files("acld") / "data" / "structure1.toml").read_text()
    path = tmp_path / "bom.toml"
    path.write_bytes(b"\xef\xbb\xbf" + text.encode("utf-8"))
    assert acld.load_config(path).patches == acld.loads_config(text).patches
