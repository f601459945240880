"""The command line: JSON shape, tables, and the import boundary."""

from __future__ import annotations

import json
import subprocess
import sys

from acld.cli import main
from acld.paper import TABLE2_FULL_HZ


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
