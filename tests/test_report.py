"""``acld reproduce``: a complete report or the previous one, numbers from independent sources."""

from __future__ import annotations

import copy
import dataclasses
import hashlib
import json
import os
import pickle
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

import acld
from acld import report
from acld.io import figures
from acld.cli.main import main
from acld.errors import OutputError
from acld.io.files import write_text_atomic
from acld.model.paper import TABLE2_CONDENSED_HZ, TABLE2_FULL_HZ, TABLE4
from acld.report.claims import judge_claims
from acld.pipeline import CORRECTIONS
from acld.report import experiments, responses
from acld.report.experiments import STRUCTURES
from acld.reduce.statespace import full_state_space
from acld.control.tune import PSOSettings

SMALL = PSOSettings(particles=6, iterations=3)
#: Table 2 is reproduced to 0.028% at most (measured); docs/paper-notes.md says "about 0.02%".
TABLE2_TOLERANCE = 5e-4


@pytest.fixture(scope="module")
def experiment_run():
    return report.run_experiments(seed=0, pso_settings=SMALL, casadi_evaluations=15)


@pytest.fixture(scope="module")
def small_report(tmp_path_factory, experiment_run):
    out = tmp_path_factory.mktemp("rep") / "out"
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(report, "run_experiments", lambda *a, **k: copy.deepcopy(experiment_run))
        results = report.reproduce(out, seed=0, pso_settings=SMALL, casadi_evaluations=15)
    return out, results


@pytest.fixture
def fast_figures(monkeypatch, experiment_run):
    """Experiments from the module's run and placeholder figures: only the folder is tested."""
    monkeypatch.setattr(report, "run_experiments", lambda *a, **k: copy.deepcopy(experiment_run))
    for name in ("plot_bode", "plot_time", "plot_spectrum", "plot_histories"):
        monkeypatch.setattr(figures, name, lambda *args, **kw: write_text_atomic(
            next(a for a in reversed(args) if hasattr(a, "suffix") and a.suffix == ".png"),
            "figure"))


def _digest(folder) -> dict:
    return {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in folder.iterdir()}


def test_report_folder_is_complete_and_published_by_a_link(small_report):
    out, _ = small_report
    assert {p.name for p in out.iterdir()} == set(report.REPORT_FILES)
    assert out.is_symlink()
    # Nothing else beside the report: its one version folder, no temporaries.
    assert sorted(p.name for p in out.parent.iterdir()) == sorted(["out", os.readlink(out)])


def test_table2_against_a_fresh_model_and_the_paper(small_report):
    _, results = small_report
    saved = json.loads((small_report[0] / "results.json").read_text())
    for s in STRUCTURES:
        # Independent route: the full GHM model built and solved here, not by the report.
        modes = acld.full_modes(acld.build_model(acld.paper_config(s))).first(4)
        np.testing.assert_allclose(saved["table2"][s]["full_hz"], modes.frequencies_hz,
                                   rtol=1e-10)
        np.testing.assert_allclose(saved["table2"][s]["full_damping"], modes.damping_ratios,
                                   rtol=1e-8)
        # The paper's Table 2, both columns.
        np.testing.assert_allclose(saved["table2"][s]["full_hz"], TABLE2_FULL_HZ[s],
                                   rtol=TABLE2_TOLERANCE)
        np.testing.assert_allclose(saved["table2"][s]["condensed_hz"], TABLE2_CONDENSED_HZ[s],
                                   rtol=TABLE2_TOLERANCE)


def test_prose_numbers_come_from_the_results(small_report):
    out, results = small_report
    text = (out / "report.md").read_text()
    # Largest Table 2 difference, recomputed from a fresh model and the paper's table.
    worst = max(max(abs(f / p - 1) for f, p in zip(
        acld.full_modes(acld.build_model(acld.paper_config(s))).first(4).frequencies_hz,
        TABLE2_FULL_HZ[s])) for s in STRUCTURES)
    assert f"Table 2 matches to {100 * worst:.3f}% (full model)" in text
    assert "a few hundredths" not in text and "about 30%" not in text
    weights = [w for runs in results["tuning"].values() if "paper" in runs
               for w in runs["paper"]["pso"]["q"] + runs["paper"]["pso"]["r"]]
    assert f"weights from {min(weights):.3g} to {max(weights):.3g}" in text


def two_patch_beam():
    """A beam the paper never printed: patches on elements 3-4 and 7-8, two voltages."""
    cfg = acld.paper_config("structure1")
    patch = cfg.patches[0]
    return dataclasses.replace(cfg, patches=(patch, dataclasses.replace(patch, start=0.1962)))


def _resolvent_share(full, lam: float) -> float:
    """A mode's share of the DC gain from the resolvent, not from eigenvectors."""
    n = full.a.shape[0]

    def g(z):
        return full.c[0] @ np.linalg.solve(z * np.eye(n) - full.a, full.b[:, 0])

    eps = 1e-7 * abs(lam)
    residue = eps * g(lam + eps).real  # lim (s - lambda) G(s)
    return (-residue / lam) / g(0.0).real


def test_creep_share_against_the_resolvent(small_report):
    _, results = small_report
    for s in STRUCTURES:
        full = full_state_space(acld.build_model(acld.paper_config(s)))
        mode = results["creep_mode"][s]
        assert mode["dc_share"] == pytest.approx(_resolvent_share(full, -mode["rate_per_s"]),
                                                 rel=1e-4)
    beam = experiments.prepare_structure("two patches", two_patch_beam())
    mode = experiments.creep_mode({"two patches": beam})["two patches"]
    assert mode["dc_share"] == pytest.approx(
        _resolvent_share(full_state_space(acld.build_model(two_patch_beam())),
                         -mode["rate_per_s"]), rel=1e-4)


def test_corrections_cut_from_one_reduction_equal_full_rebuilds():
    # Second route: the pipeline run from the configuration for each correction.
    config = two_patch_beam()
    structure = experiments.prepare_structure("two patches", config)
    for correction in CORRECTIONS:
        rebuilt = experiments.reduce_beam(config, correction).reduced
        reused = structure.corrected[correction]
        for name in ("a", "b", "c", "d"):
            np.testing.assert_allclose(getattr(reused, name), getattr(rebuilt, name),
                                       rtol=1e-12, atol=0)
        assert reused.metadata["correction"] == correction
        assert reused.voltage_ratings_v == rebuilt.voltage_ratings_v


def test_markdown_is_rebuilt_from_results_json_alone(small_report):
    out, _ = small_report
    saved = json.loads((out / "results.json").read_text())
    assert report.render_markdown(saved) == (out / "report.md").read_text()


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
    assert "shown, not reproduced" in text


def test_claims_have_ids_and_the_first_frequency_claim_follows_the_paper(small_report):
    _, results = small_report
    claims = {c["id"]: c for c in results["claims"]}
    assert len(claims) == len(results["claims"])
    f1 = [TABLE2_FULL_HZ[s][0] for s in STRUCTURES]  # the paper's Table 2: 27.24 > 24.76 > 21.28
    assert claims["first_frequency_falls_towards_tip"]["holds"] == (f1[0] > f1[1] > f1[2])


def test_claim_explanations_follow_the_numbers(small_report):
    _, results = small_report
    changed = copy.deepcopy(results)
    row = changed["table4"]["structure1"]
    row["Q = 10 I"].update(ours=row["structure1 opt"]["ours"] * 2, voltage_per_mm_v=98765.0)
    why = {c["id"]: c for c in judge_claims(changed)}["own_weights_damp_most"]["why"]
    assert "98765 V per mm" in why
    row["Q = 10 I"]["ours"] = 0.0
    changed["table4"]["structure2"]["Q = 10 I"]["ours"] = 0.0
    for s, other in (("structure1", "structure2 opt"), ("structure2", "structure1 opt")):
        changed["table4"][s][other]["ours"] = 0.0
    assert {c["id"]: c for c in judge_claims(changed)}["own_weights_damp_most"]["holds"]


def test_failed_run_leaves_no_partial_report(tmp_path, fast_figures, monkeypatch):
    out = tmp_path / "out"

    def boom(*args, **kwargs):
        raise RuntimeError("disk full")

    monkeypatch.setattr(report, "render_markdown", boom)
    with pytest.raises(RuntimeError):
        report.reproduce(out, pso_settings=SMALL, casadi_evaluations=5)
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("interrupt", [KeyboardInterrupt, SystemExit, OSError])
def test_interrupted_run_keeps_the_previous_report(tmp_path, fast_figures, monkeypatch,
                                                   interrupt):
    out = tmp_path / "out"
    report.reproduce(out, pso_settings=SMALL, casadi_evaluations=5)
    before, version = _digest(out), os.readlink(out)
    calls = []

    def interrupted(*args, **kwargs):
        calls.append(args)
        if len(calls) > 3:  # some figures of the new report are written by now
            raise interrupt(28, "No space left on device") if interrupt is OSError \
                else interrupt()
    monkeypatch.setattr(figures, "plot_time", interrupted)
    with pytest.raises(OutputError if interrupt is OSError else interrupt):
        report.reproduce(out, pso_settings=SMALL, casadi_evaluations=5)
    assert len(calls) == 4
    assert os.readlink(out) == version and _digest(out) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(["out", version])


CHILD = """
import pickle, signal, sys, time
from acld import report
from acld.io import figures
from acld.io.files import write_text_atomic

results = pickle.load(open(sys.argv[2], "rb"))
report.run_experiments = lambda *a, **k: results

def slow_figure(*args, **kwargs):  # a placeholder figure, slow enough to be interrupted
    path = next(a for a in args if hasattr(a, "suffix") and a.suffix == ".png")
    write_text_atomic(path, "figure")
    time.sleep(0.1)

for name in ("plot_bode", "plot_time", "plot_spectrum", "plot_histories"):
    setattr(figures, name, slow_figure)
# What the CLI does with SIGTERM: turn it into an exception (exit 143).
signal.signal(signal.SIGTERM, lambda *a: sys.exit(143))
report.reproduce(sys.argv[1])
"""


def test_sigterm_during_the_figures_keeps_the_previous_report(tmp_path, fast_figures,
                                                              experiment_run):
    out = tmp_path / "reports" / "out"
    out.parent.mkdir()
    report.reproduce(out, pso_settings=SMALL, casadi_evaluations=5)
    before, version = _digest(out), os.readlink(out)
    saved = tmp_path / "experiments.pickle"
    saved.write_bytes(pickle.dumps(experiment_run))
    child = subprocess.Popen([sys.executable, "-c", CHILD, str(out), str(saved)])
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:  # wait until the new report has some figures
        staged = [p for p in out.parent.iterdir()
                  if p.name.startswith(".out.tmp-")]
        if staged and len(list(staged[0].iterdir())) >= 3:
            break
        time.sleep(0.05)
    child.send_signal(signal.SIGTERM)
    assert child.wait(timeout=60) == 143
    assert os.readlink(out) == version and _digest(out) == before
    assert sorted(p.name for p in out.parent.iterdir()) == sorted(["out", version])


def test_rerun_replaces_the_report_and_removes_the_old_version(tmp_path, fast_figures):
    out = tmp_path / "out"
    report.reproduce(out, pso_settings=SMALL, casadi_evaluations=5)
    first = os.readlink(out)
    report.reproduce(out, pso_settings=SMALL, casadi_evaluations=5)
    assert os.readlink(out) != first
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(["out", os.readlink(out)])
    assert {p.name for p in out.iterdir()} == set(report.REPORT_FILES)
    assert oct(os.stat(os.path.realpath(out)).st_mode & 0o777) == \
        oct(0o777 & ~_umask())


def _umask() -> int:
    current = os.umask(0)
    os.umask(current)
    return current


def test_real_report_folder_is_replaced_whole(tmp_path, fast_figures):
    out = tmp_path / "out"
    out.mkdir()
    for name in ("report.md", "results.json", "stale_figure.png"):
        (out / name).write_text("old")
    report.reproduce(out, pso_settings=SMALL, casadi_evaluations=5)
    assert out.is_symlink() and not (out / "stale_figure.png").exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(["out", os.readlink(out)])


def test_cli_reproduce_bad_output(tmp_path, capsys):
    assert main(["reproduce", "--out", str(tmp_path / "missing" / "out")]) == 2
    assert "does not exist" in capsys.readouterr().err
    blocker = tmp_path / "file"
    blocker.write_text("x")
    assert main(["reproduce", "--out", str(blocker)]) == 2
    assert "is not a folder" in capsys.readouterr().err
    foreign = tmp_path / "mine"
    foreign.mkdir()
    (foreign / "notes.txt").write_text("keep me")
    assert main(["reproduce", "--out", str(foreign)]) == 2
    assert "'notes.txt', which is not part of a report" in capsys.readouterr().err
    assert (foreign / "notes.txt").read_text() == "keep me"
    elsewhere = tmp_path / "link"
    elsewhere.symlink_to(foreign)
    assert main(["reproduce", "--out", str(elsewhere)]) == 2
    assert "link that acld did not make" in capsys.readouterr().err
    for nameless in ("", "."):
        with pytest.raises(OutputError, match="must name a folder"):
            report.reproduce(nameless)


def _first_mode_and_nearest(loop_reduced: np.ndarray, loop_full: np.ndarray):
    """The reduced loop's lowest oscillatory pole and the full loop's pole nearest it."""
    lam_r = np.linalg.eigvals(loop_reduced)
    osc = lam_r[lam_r.imag > 1e-9 * np.abs(lam_r)]
    first = osc[np.argmin(np.abs(osc))]
    lam = np.linalg.eigvals(loop_full)
    return first, lam[np.argmin(np.abs(lam - first))], lam, lam_r


def _assert_row_matches(row: dict, loop_reduced: np.ndarray, loop_full: np.ndarray):
    first, nearest, lam, lam_r = _first_mode_and_nearest(loop_reduced, loop_full)
    # Damping and frequency read off eigenvalues computed here (-re/|lambda|, |lambda|/2 pi).
    assert row["reduced_damping_ratio"] == pytest.approx(-first.real / abs(first), rel=1e-8)
    assert row["full_damping_ratio"] == pytest.approx(-nearest.real / abs(nearest), rel=1e-8)
    assert row["full_frequency_hz"] == pytest.approx(abs(nearest) / (2 * np.pi), rel=1e-10)
    # Largest real part: measured equal to the last bit (same LAPACK routine on matrices
    # assembled two ways); the tolerance leaves room for the assembly's rounding.
    assert row["max_real_part"] == pytest.approx(lam.real.max(), rel=1e-8, abs=1e-9)
    assert row["stable"] == bool(np.all(lam.real < 0))
    assert row["reduced_stable"] == bool(np.all(lam_r.real < 0))


def test_full_loop_against_closed_loops_assembled_here(experiment_run):
    from acld.control.lqr import design_lqr
    from acld.control.lqg import design_lqg
    from acld.model.paper import TABLE4_Q10_R

    results, _ = experiment_run
    assert set(results["full_loop"]) == set(STRUCTURES)
    # Independent route: the modal reduction, the full state space and both loops built
    # here from their definitions (u = -K modal_filter Y; plant and LQG in feedback).
    reduction = acld.reduce_model(acld.paper_config("structure1"), method="modal")
    plant, reduced = full_state_space(reduction.full), reduction.reduced
    q = np.full(reduced.n_states, 10.0)
    vc = plant.voltage_columns
    k, _, _ = design_lqr(reduced, q, TABLE4_Q10_R)
    rows = results["full_loop"]["structure1"]["Q = 10 I"]
    _assert_row_matches(rows["state_feedback"], reduced.a - reduced.b[:, vc] @ k,
                        plant.a - plant.b[:, vc] @ k @ reduced.modal_filter)
    def with_lqg(m, ctrl):  # Dc = 0: u = Cc xc, xc' = Ac xc + Bc (C x + D u)
        row = slice(ctrl.sensor_row, ctrl.sensor_row + 1)
        b, c, d = m.b[:, m.voltage_columns], m.c[row], m.d[row, m.voltage_columns]
        return np.block([[m.a, b @ ctrl.c], [ctrl.b @ c, ctrl.a + ctrl.b @ d @ ctrl.c]])

    old = design_lqg(reduced, q, TABLE4_Q10_R, sensor="tip_velocity", rolloff=None)
    _assert_row_matches(rows["old_lqg_tip_velocity"], with_lqg(reduced, old),
                        with_lqg(plant, old))
    # The default: designed on 8 modes, the first 4 regulated, with the roll-off filter.
    wide = acld.reduce_model(acld.paper_config("structure1"), n_modes=8, method="modal")
    new = design_lqg(wide.reduced, q, TABLE4_Q10_R, sensor="tip_velocity", regulated_modes=4)
    _assert_row_matches(rows["lqg_tip_velocity"], with_lqg(wide.reduced, new),
                        with_lqg(plant, new))
    for sets in results["full_loop"].values():
        for r in (r for rows in sets.values() for r in rows.values() if "refused" not in r):
            assert r["spillover_unstable"] == (r["reduced_stable"] and not r["stable"])


def test_full_loop_on_a_two_patch_beam_leaves_the_truncated_modes_alone():
    from acld.control.lqr import design_lqr

    structure = experiments.prepare_structure("two patches", two_patch_beam())
    reduced = structure.modal.reduced
    q = np.full(reduced.n_states, 10.0)
    row = responses.full_loop({"two patches": structure},
                                {"two patches": {"Q = 10 I": (q, 0.01)}}
                                )["two patches"]["Q = 10 I"]["state_feedback"]
    k, _, _ = design_lqr(reduced, q, 0.01)
    assert k.shape == (2, reduced.n_states)
    plant = full_state_space(structure.modal.full)
    vc = plant.voltage_columns
    loop = plant.a - plant.b[:, vc] @ k @ reduced.modal_filter
    _assert_row_matches(row, reduced.a - reduced.b[:, vc] @ k, loop)
    # Block triangular in modal coordinates: every open-loop pole outside the retained
    # modes is still a closed-loop pole (second reference: the open-loop eigenvalues;
    # measured 2.2e-12 relative).
    lam_open = np.linalg.eigvals(plant.a)
    lam = np.linalg.eigvals(loop)
    retained = reduced.eigenvalues
    kept = [z for z in lam_open
            if np.min(np.abs(np.concatenate([retained, retained.conj()]) - z)) > 1e-6 * abs(z)]
    assert len(kept) == lam_open.size - 2 * reduced.n_modes
    assert max(np.min(np.abs(lam - z)) / abs(z) for z in kept) < 1e-10


def test_full_loop_at_scaled_vem_moduli_against_loops_assembled_here():
    """The table's g_inf x 0.5 and x 2 loops against models built here from the TOML with
    every g_inf edited as text, each loop assembled here (u = -K modal_filter Y with the
    nominal model's filter; the old LQG in feedback with the plant)."""
    import re
    from importlib import resources

    from acld.control.lqg import design_lqg
    from acld.control.lqr import design_lqr
    from acld.model.paper import TABLE4_Q10_R

    text = resources.files("acld.data").joinpath("structure1.toml").read_text()
    structure = experiments.prepare_structure("structure1")
    reduced = structure.modal.reduced
    q = np.full(reduced.n_states, 10.0)
    rows = responses.full_loop({"structure1": structure},
                               {"structure1": {"Q = 10 I": (q, TABLE4_Q10_R)}}
                               )["structure1"]["Q = 10 I"]
    k, _, _ = design_lqr(reduced, q, TABLE4_Q10_R)
    old = design_lqg(reduced, q, TABLE4_Q10_R, sensor="tip_velocity", rolloff=None)
    row = slice(old.sensor_row, old.sensor_row + 1)
    for i, scale in enumerate((0.5, 2.0)):
        edited = re.sub(r"g_inf = ([0-9.eE+-]+)",
                        lambda mt: f"g_inf = {float(mt.group(1)) * scale!r}", text)
        plant = full_state_space(acld.build_model(acld.loads_config(edited)))
        vc = plant.voltage_columns
        b, c, d = plant.b[:, vc], plant.c[row], plant.d[row, vc]
        loops = {"state_feedback": plant.a - b @ k @ reduced.modal_filter,
                 "old_lqg_tip_velocity": np.block([[plant.a, b @ old.c],
                                                   [old.b @ c, old.a + old.b @ d @ old.c]])}
        for key, loop in loops.items():
            lam = np.linalg.eigvals(loop)
            got = rows[key]["vem_scales"][i]
            assert got["vem_scale"] == scale
            assert got["stable"] == bool(np.all(lam.real < 0))
            # The same LAPACK routine on matrices assembled two ways (as above).
            assert got["max_real_part"] == pytest.approx(lam.real.max(), rel=1e-8, abs=1e-9)
    # Rendered: one cell per scale, "**NO**" exactly where a scaled loop is unstable.
    results = {"full_loop": {"structure1": {"Q = 10 I": rows}}}
    from acld.report.render import _full_loop

    lines = [ln for ln in _full_loop(results) if ln.startswith("| structure1 |")]
    assert len(lines) == len(rows)
    for line, r in zip(lines, rows.values()):
        cells = line.rstrip(" |").split(" | ")[-1].split(" / ")
        assert [cell == "yes" for cell in cells] == [c["stable"] for c in r["vem_scales"]]


def _spillover_lines(text: str) -> list[str]:
    return [line for line in text.splitlines() if line.startswith("**Spillover:")]


def test_spillover_is_flagged_exactly_when_a_full_loop_is_unstable(experiment_run):
    results = copy.deepcopy(experiment_run[0])
    keyed = [(key, r) for sets in results["full_loop"].values() for rs in sets.values()
             for key, r in rs.items() if "refused" not in r]
    rows = [r for _, r in keyed]
    unstable = [r for r in rows if not r["stable"]]
    lines = _spillover_lines(report.render_markdown(results))
    assert len(lines) == len([r for r in unstable if r["spillover_unstable"]])
    # The claim is judged on the default designs; the old LQG is the cautionary example.
    default_unstable = [r for key, r in keyed if not key.startswith("old_") and not r["stable"]]
    claim = {c["id"]: c for c in judge_claims(results)}["truncated_design_controls_full_model"]
    assert claim["holds"] == (not default_unstable)
    for r in rows:
        r.update(stable=True, spillover_unstable=False)
    text = report.render_markdown(results)
    assert _spillover_lines(text) == [] and "destabilises" not in text
    assert {c["id"]: c for c in judge_claims(results)}[
        "truncated_design_controls_full_model"]["holds"]
    case = results["full_loop"]["structure2"]["Q = 10 I"]["state_feedback"]
    case.update(stable=False, spillover_unstable=True, max_real_part=12.5, worst_pole_hz=345.6)
    text = report.render_markdown(results)
    assert _spillover_lines(text) == [
        "**Spillover: LQR through the modal filter on structure2 (Q = 10 I) destabilises the "
        "full model (growth 12.5 1/s at 345.6 Hz)**"]
    section = text[text.index("## Reduced vs full closed loop"):]
    assert section.index("**Spillover:") < section.index("| structure |")
    claim = {c["id"]: c for c in judge_claims(results)}["truncated_design_controls_full_model"]
    assert not claim["holds"] and "growth 12.5 1/s at 345.6 Hz" in claim["why"]
