"""The command line: JSON shape, tables, the import boundary, and its conventions (help,
defaults, version, one-line errors for every bad argument, checked before any work)."""

from __future__ import annotations

import argparse
import importlib.metadata
import inspect
import json
import re
import subprocess
import sys

import numpy as np
import pytest

from acld.cli.main import COMMANDS, build_parser, main
from acld.model.paper import TABLE2_FULL_HZ


def test_modes_json(capsys):
    assert main(["modes", "--paper", "structure2", "--modes", "6", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert len(out["frequencies_hz"]) == 6 and len(out["damping_ratios"]) == 6
    assert out["frequencies_hz"] == sorted(out["frequencies_hz"])
    # Table 2, structure 2, mode 1 (paper): 24.76 Hz
    assert abs(out["frequencies_hz"][0] / 24.76 - 1) < 5e-4
    assert all(0 < z < 1 for z in out["damping_ratios"])  # fractions, not percent


def test_modes_from_a_file_matches_paper_option(capsys, tmp_path):
    from importlib import resources

    path = tmp_path / "s3.toml"
    path.write_text(resources.files("acld.data").joinpath("structure3.toml").read_text())
    main(["modes", str(path), "--json"])
    a = json.loads(capsys.readouterr().out)
    main(["modes", "--paper", "structure3", "--json"])
    b = json.loads(capsys.readouterr().out)
    assert a["frequencies_hz"] == b["frequencies_hz"]


def test_table2_json_is_within_tolerance(capsys):
    assert main(["table2", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)["table2_full_model"]
    assert set(out) == set(TABLE2_FULL_HZ)
    assert max(abs(d) for r in out.values() for d in r["relative_difference"]) < 5e-4


def test_table2_text_names_the_unreproducible_column(capsys):
    main(["table2"])
    text = capsys.readouterr().out
    assert "not reproduced" in text and "Shi [10]" in text


def test_import_acld_does_not_import_sympy_or_casadi():
    code = ("import sys, acld; acld.full_modes(acld.build_model(acld.paper_config('bare')));"
            "print(sorted(m for m in ('sympy', 'casadi', 'matplotlib', 'codegen') "
            "if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout
    assert out.strip() == "[]"


def test_unknown_backend_is_a_usage_error():
    proc = subprocess.run([sys.executable, "-m", "acld.cli", "modes", "--paper", "bare",
                           "--backend", "fortran"], capture_output=True, text=True)
    assert proc.returncode == 2 and "invalid choice" in proc.stderr
    assert "Traceback" not in proc.stderr


# -- conventions (issue 10) -----------------------------------------------------------------

HEAVY = ("numpy", "scipy", "matplotlib", "casadi", "sympy")


@pytest.mark.parametrize("flag", ["--help", "--version"])
def test_help_and_version_import_no_numerics(flag):
    code = ("import sys\nfrom acld.cli import main\ntry:\n    main([%r])\nexcept SystemExit:\n"
            "    pass\nprint(sorted({m.split('.')[0] for m in sys.modules} & set(%r)))"
            % (flag, HEAVY))
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout
    assert out.strip().splitlines()[-1] == "[]"


def test_version_as_module_matches_the_installed_metadata():
    # Reference: the version pip recorded from pyproject.toml, not acld's own attribute.
    proc = subprocess.run([sys.executable, "-m", "acld", "--version"], capture_output=True,
                          text=True)
    assert proc.returncode == 0
    assert proc.stdout.strip() == f"acld {importlib.metadata.version('acld')}"


def _subparsers():
    parser = build_parser()
    action = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return action.choices


def test_every_option_shows_its_help_unit_and_default():
    units = re.compile(r"\((-|s|m|N|V|Hz|Pa|degC)[,;)]")  # "(-)", "(-, > 0)", "(s)", ...
    for name, sub in _subparsers().items():
        text = sub.format_help()
        for action in sub._actions:
            if not action.option_strings or action.dest == "help":
                continue
            where = f"{name} {action.option_strings[0]}"
            assert action.help, where
            if action.default not in (None, False):
                assert f"(default: {action.default}" in " ".join(text.split()), where
            if action.type in (int, float):
                assert units.search(action.help), f"{where}: no unit in {action.help!r}"


def test_defaults_are_the_librarys():
    from acld.control.objectives import make_problem
    from acld.pipeline import reduce_model
    from acld.control.tune import PSOSettings, tune_casadi

    subs = _subparsers()

    def default(command, dest):
        return subs[command].get_default(dest)

    signature = inspect.signature(reduce_model).parameters
    for command in ("modes", "reduce", "lqr", "tune"):
        assert default(command, "tol") == signature["tol"].default
        assert default(command, "max_iterations") == signature["max_iterations"].default
        assert default(command, "modes") == signature["n_modes"].default
    assert default("tune", "particles") == PSOSettings().particles
    assert default("tune", "iterations") == PSOSettings().iterations
    assert default("tune", "evaluations") == \
        inspect.signature(tune_casadi).parameters["max_evaluations"].default
    assert tuple(default("tune", "bounds")) == \
        inspect.signature(make_problem).parameters["bounds"].default


def test_every_command_is_listed_and_runs_from_the_module():
    assert set(_subparsers()) == set(COMMANDS)
    proc = subprocess.run([sys.executable, "-m", "acld", "modes", "--paper", "bare", "--json",
                           "--modes", "2"], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    # Euler-Bernoulli cantilever (Table 1 beam): f1 = (1.87510^2 / 2 pi L^2) sqrt(EI / rho A)
    length, thickness, modulus, density = 0.2616, 0.002286, 7.1e10, 2700.0
    f1 = 1.87510**2 / (2 * np.pi * length**2) * np.sqrt(modulus * thickness**2 / 12 / density)
    assert abs(json.loads(proc.stdout)["frequencies_hz"][0] / f1 - 1) < 1e-3


@pytest.mark.parametrize("args, option, rule", [
    (["tune", "--paper", "structure1", "--seed", "-1"], "--seed", "must be >= 0"),
    (["tune", "--paper", "structure1", "--workers", "1000"], "--workers", "must be <="),
    (["tune", "--paper", "structure1", "--workers", "0"], "--workers", "must be >= 1"),
    (["tune", "--paper", "structure1", "--particles", "0"], "--particles", "must be >= 1"),
    (["tune", "--paper", "structure1", "--evaluations", "0"], "--evaluations", "must be >= 1"),
    (["tune", "--paper", "structure1", "--bounds", "0", "1"], "--bounds", "must be positive"),
    (["tune", "--paper", "structure1", "--bounds", "1", "inf"], "--bounds", "finite"),
    (["lqr", "--paper", "structure1", "--duration", "1e9"], "--duration", "at most"),
    (["lqr", "--paper", "structure1", "--duration", "nan"], "--duration", "finite"),
    (["lqr", "--paper", "structure1", "--tol", "inf"], "--tol", "finite"),
    (["lqr", "--paper", "structure1", "--tol", "0"], "--tol", "must be positive"),
    (["lqr", "--paper", "structure1", "--q", "1,-1"], "--q", "must be >= 0"),
    (["lqr", "--paper", "structure1", "--r", "0"], "--r", "must be positive"),
    (["modes", "--paper", "structure1", "--modes", "0"], "--modes", "must be >= 1"),
    (["modes", "--paper", "structure1", "--max-iterations", "-1"], "--max-iterations",
     "must be >= 0"),
    (["reduce", "--paper", "structure1", "--output", ""], "--output", "empty"),
    (["reduce", "--paper", "structure1", "--output", "m.txt"], "--output", "must end in"),
    (["reduce", "--paper", "structure1", "--bode", "b.npz"], "--bode", "must end in"),
    (["reproduce", "--output", ""], "--output", "empty"),
    (["reproduce", "--out", ""], "--output", "empty"),
    (["tune", "--paper", "structure1", "--seed", "x"], "--seed", "invalid int"),
    (["modes", "--paper", "nope"], "--paper", "invalid choice"),
])
def test_bad_arguments_are_one_line_naming_the_option(args, option, rule, capsys, tmp_path,
                                                      monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(args) == 2
    captured = capsys.readouterr()
    lines = captured.err.splitlines()
    assert len(lines) == 1 and lines[0].startswith("acld: error: "), captured.err
    assert option in lines[0] and rule in lines[0]
    assert captured.out == "" and list(tmp_path.iterdir()) == []


def test_output_paths_are_checked_before_any_file_is_written(tmp_path, capsys):
    model = tmp_path / "ok.npz"
    for bode in (tmp_path / "missing" / "b.png", tmp_path):  # a missing folder, a folder
        assert main(["reduce", "--paper", "structure1", "--output", str(model),
                     "--bode", str(bode)]) == 2
        assert "--bode" in capsys.readouterr().err
    assert main(["reduce", "--paper", "structure1", "--output", str(tmp_path)]) == 2
    assert "is a folder" in capsys.readouterr().err
    assert sorted(tmp_path.iterdir()) == []


def test_a_model_file_where_a_config_is_expected(tmp_path, capsys):
    path = tmp_path / "model.npz"
    np.savez(path, A=np.eye(2))
    assert main(["modes", str(path)]) == 2
    err = capsys.readouterr().err
    assert "NumPy .npz" in err and "not a TOML configuration" in err


def test_lqr_json_is_strict(capsys):
    # With 0.5 s simulated, the open loop (damping about 0.5%: settling ~ 4 / (zeta omega)
    # ~ 5 s) has not settled: the settling time is infinite, which JSON writes as null.
    assert main(["lqr", "--paper", "structure1", "--json", "--duration", "0.5"]) == 0
    text = capsys.readouterr().out

    def refuse(name):
        raise ValueError(f"not JSON: {name}")

    out = json.loads(text, parse_constant=refuse)
    assert out["settling_time_s"]["open"] is None


def test_out_and_output_name_the_same_option():
    subs = _subparsers()
    for command in ("reduce", "reproduce"):
        parsed = subs[command].parse_args(["--out", "x"])
        assert parsed.output == "x"


def test_tune_refuses_a_model_with_an_uncontrollable_mode(tmp_path, capsys):
    # The bare beam has no piezo: no voltage reaches any mode (the issue: tune accepted an
    # uncontrollable model and "tuned" it).
    from importlib import resources

    text = resources.files("acld.data").joinpath("structure1.toml").read_text()
    text = text[:text.index("[[patches]]")]  # no patch: no voltage input
    path = tmp_path / "bare.toml"
    path.write_text(text)
    assert main(["tune", str(path), "--method", "casadi"]) == 2
    err = capsys.readouterr().err
    # (said "mode 1 ... uncontrollable (norm 0 vs largest 0)" before issue 17)
    assert err.count("\n") == 1 and "the beam has no patches with a piezo layer" in err


def test_lqg_takes_one_r_per_voltage_and_weights_files(tmp_path, capsys):
    # Review finding: lqg took one R only. Reference: design_lqr's gain for the same
    # per-voltage R (the LQG's regulator is that LQR).
    import numpy as np

    from acld.control.lqr import design_lqr
    from tests.beams import TWO_PATCH_TOML, two_patch_model

    path = tmp_path / "two.toml"
    path.write_text(TWO_PATCH_TOML)
    out = tmp_path / "c.npz"
    assert main(["lqg", str(path), "--sensor", "tip_displacement", "--r", "0.01,0.03",
                 "--output", str(out), "--json"]) == 0
    reported = json.loads(capsys.readouterr().out)
    assert reported["r"] == [0.01, 0.03]
    from acld.io.controller import load_controller

    gain, _, _ = design_lqr(two_patch_model(), np.ones(8), [0.01, 0.03])
    k = load_controller(out).regulator_gain
    np.testing.assert_allclose(k[:, :8], gain, rtol=1e-9)
    # The residual modes (Q = 0, stable, not driving the regulated ones) and the filter
    # states get no gain: zero to the Riccati solver's accuracy.
    assert np.abs(k[:, 8:]).max() <= 1e-12 * np.abs(gain).max()


def test_weights_file_and_q_r_together_are_refused(tmp_path, capsys):
    weights = tmp_path / "w.json"
    assert main(["tune", "--paper", "structure1", "--method", "casadi", "--evaluations", "3",
                 "--output", str(weights), "--json"]) == 0
    capsys.readouterr()
    for command in (["lqr", "--paper", "structure1"],
                    ["lqg", "--paper", "structure1", "--sensor", "tip_velocity", "--output",
                     str(tmp_path / "c.npz")]):
        assert main(command + ["--weights", str(weights), "--q", "1"]) == 2
        assert "not both" in capsys.readouterr().err


INTERNAL_MODE_BEAM = """
[beam]
length = 0.2616
width = 0.0127
thickness = 0.002286
youngs_modulus = 7.1e10
density = 2700.0
[[patches]]
start = 0.0654
length = 0.0654
[patches.viscoelastic]
thickness = 0.00025
density = 1250.0
g_inf = 5.0e5
ghm = [ { alpha = 6.0, zeta = 4.0, omega = 1.0e4 }, { alpha = 0.5, zeta = 0.05, omega = 1884.96 } ]
[patches.piezo]
thickness = 0.000762
youngs_modulus = 7.4e10
density = 7600.0
d31 = -1.75e-10
"""


def test_internal_modes_in_the_text_and_json_outputs(tmp_path, capsys):
    # A lightly damped GHM term at 300 Hz: internal modes are skipped and listed; kept on
    # request, the one the piezo cannot reach is accepted by lqr with a warning (it is
    # damped: the LQR needs stabilisability only). Reference for the skipped frequencies:
    # the full model's own internal eigenvalues.
    import acld

    path = tmp_path / "internal.toml"
    path.write_text(INTERNAL_MODE_BEAM)
    assert main(["modes", str(path), "--json"]) == 0
    skipped = json.loads(capsys.readouterr().out)["skipped_internal_modes"]
    internal = acld.full_modes(acld.build_model(acld.load_config(path))).internal_eigenvalues
    assert [round(s["frequency_hz"], 6) for s in skipped] == \
        [round(abs(z) / 2 / 3.141592653589793, 6) for z in internal]
    assert main(["lqr", str(path)]) == 0  # the text output
    assert "voltage patch 0: peak" in capsys.readouterr().out
    assert main(["lqr", str(path), "--keep-internal-modes", "--json"]) == 0
    err = capsys.readouterr().err
    assert "cannot be reached by the piezo voltage (damped" in err


def test_an_undamped_beam_prints_zero_damping_not_minus_zero(capsys):
    # The bare beam (acld/data/bare.toml) has no damping at all: D = 0, so its eigenvalues
    # are +-i omega exactly and each damping ratio is zero; -Re/|lambda| made it -0.0,
    # printed "-0.00000" (issue 17). A zero has no sign in the output.
    from importlib import resources

    path = str(resources.files("acld.data").joinpath("bare.toml"))
    assert main(["modes", path]) == 0
    text = capsys.readouterr().out
    assert "-0.0" not in text and " 0.00000" in text
    assert main(["modes", path, "--json"]) == 0
    ratios = json.loads(capsys.readouterr().out)["damping_ratios"]
    assert len(ratios) == 4 and all(z == 0 and np.copysign(1.0, z) == 1.0 for z in ratios)
