"""``acld reproduce``: a complete report, or nothing."""

from __future__ import annotations

import json

import pytest

from acld import report
from acld.cli import main
from acld.paper import TABLE2_FULL_HZ, TABLE4
from acld.tune import PSOSettings

SMALL = PSOSettings(particles=6, iterations=3)


@pytest.fixture(scope="module")
def small_report(tmp_path_factory):
    out = tmp_path_factory.mktemp("rep") / "out"
    results = report.reproduce(out, seed=0, pso_settings=SMALL, casadi_evaluations=15)
    return out, results


def test_report_folder_is_complete(small_report):
    out, results = small_report
    names = {p.name for p in out.iterdir()}
    assert {"report.md", "results.json", "bode_structure2.png", "bode_structure3.png",
            "fig07_effect_of_q.png", "fig08_effect_of_r.png", "fig13_voltage_fft.png",
            "fig14_impulse.png", "fig15_aperiodic.png", "fig16_white_noise.png"} <= names
    saved = json.loads((out / "results.json").read_text())
    assert saved["table2"]["structure1"]["full_hz"] == results["table2"]["structure1"]["full_hz"]
    assert {c["claim"] for c in saved["claims"]} == {c["claim"] for c in results["claims"]}


def test_report_puts_each_paper_number_next_to_ours(small_report):
    out, results = small_report
    text = (out / "report.md").read_text()
    for values in TABLE2_FULL_HZ.values():
        for v in values:
            assert f"| {v:.2f} |" in text
    for row in TABLE4.values():
        for v in row.values():
            assert f"{100 * v:.2f}%" in text
    for claim in results["claims"]:
        assert claim["claim"] in text
        assert claim["holds"] or claim.get("why")
    assert "not reproduced" in text or "shown, not reproduced" in text


def test_claims_from_table2_hold(small_report):
    _, results = small_report
    first = results["claims"][0]
    assert first["holds"], first  # f1 falls as the treatment moves to the tip


def test_failed_run_leaves_no_partial_report(tmp_path, monkeypatch):
    out = tmp_path / "out"

    def boom(*args, **kwargs):
        raise RuntimeError("disk full")

    monkeypatch.setattr(report, "_claims", boom)
    with pytest.raises(RuntimeError):
        report.reproduce(out, pso_settings=SMALL, casadi_evaluations=5)
    assert list(tmp_path.iterdir()) == []


def test_cli_reproduce_bad_output(tmp_path, capsys):
    assert main(["reproduce", "--out", str(tmp_path / "missing" / "out")]) == 2
    assert "does not exist" in capsys.readouterr().err
    blocker = tmp_path / "file"
    blocker.write_text("x")
    assert main(["reproduce", "--out", str(blocker)]) == 2
    assert "is not a folder" in capsys.readouterr().err
