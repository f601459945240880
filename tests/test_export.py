"""Export of the reduced model and the reduce/lqr command line."""

from __future__ import annotations

import json

import numpy as np
import pytest

import acld
from acld.cli import main
from acld.export import load_model, save_model


def test_round_trip(tmp_path):
    red = acld.reduce_model(acld.paper_config("structure1")).reduced
    path = save_model(red, tmp_path / "s1.npz")
    back = load_model(path)
    for name in ("a", "b", "c", "d", "eigenvalues", "state_scale"):
        np.testing.assert_array_equal(getattr(back, name), getattr(red, name))
    assert back.metadata["config"]["beam"]["length"] == 0.2616
    assert back.state_names[:2] == ("mode 1 displacement", "mode 1 velocity")
    ss = back.to_statespace()
    assert ss.A.shape == (8, 8) and ss.B.shape == (8, 2) and ss.C.shape == (2, 8)


def test_write_into_missing_folder_leaves_nothing(tmp_path):
    red = acld.reduce_model(acld.paper_config("structure3")).reduced
    with pytest.raises(acld.AcldError, match="does not exist"):
        save_model(red, tmp_path / "nope" / "m.npz")
    assert list(tmp_path.iterdir()) == []


def test_failed_write_leaves_no_partial_file(tmp_path, monkeypatch):
    red = acld.reduce_model(acld.paper_config("structure3")).reduced

    def boom(*args, **kwargs):
        raise OSError("disk full")

    monkeypatch.setattr(np, "savez", boom)
    with pytest.raises(acld.OutputError, match="disk full"):
        save_model(red, tmp_path / "m.npz")
    assert list(tmp_path.iterdir()) == []


def test_load_rejects_other_files(tmp_path):
    path = tmp_path / "other.npz"
    np.savez(path, x=np.zeros(3))
    with pytest.raises(acld.AcldError, match="not an acld model"):
        load_model(path)
    with pytest.raises(acld.AcldError, match="file not found"):
        load_model(tmp_path / "missing.npz")


def test_cli_reduce_writes_a_loadable_model(tmp_path, capsys):
    out = tmp_path / "s2.npz"
    assert main(["reduce", "--paper", "structure2", "--modes", "4", "--output", str(out),
                 "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    model = load_model(out)
    np.testing.assert_allclose(model.frequencies_hz, summary["frequencies_hz"])
    assert summary["controllable"] and summary["method"] == "modal"


def test_cli_reduce_bad_output_folder(tmp_path, capsys):
    code = main(["reduce", "--paper", "structure1", "--output", str(tmp_path / "x" / "m.npz")])
    assert code == 2
    assert "does not exist" in capsys.readouterr().err


def test_cli_modes_condensed(capsys):
    assert main(["modes", "--paper", "structure1", "--model", "condensed", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["model"] == "condensed" and len(out["frequencies_hz"]) == 4
    # Table 2, structure 1, "after" column: 27.24, 150.54, 444.05, 874.34 Hz
    np.testing.assert_allclose(out["frequencies_hz"], [27.24, 150.54, 444.05, 874.34],
                               rtol=5e-4)


def test_cli_lqr_json(capsys):
    assert main(["lqr", "--paper", "structure1", "--json", "--duration", "1.0"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["closed_loop_damping_ratios"][0] > out["open_loop_damping_ratios"][0]
    settling = out["settling_time_s"]  # strict JSON: null = not settled within the duration
    assert settling["closed"] is not None
    assert settling["open"] is None or settling["closed"] < settling["open"]
    assert out["peak_voltage_v"] > 0


def test_cli_lqr_bad_weights(capsys):
    assert main(["lqr", "--paper", "structure1", "--q", "1,2,3"]) == 2
    assert "--q: needs 1 or 8 values" in capsys.readouterr().err
    assert main(["lqr", "--paper", "structure1", "--r", "-1"]) == 2
    assert "--r: must be positive (got -1)" in capsys.readouterr().err
