"""`acld sweep`: grids over dotted keys, values against single runs, resume, engines."""

from __future__ import annotations

import csv
import io
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import acld
from acld.cli.main import main
from acld.errors import ModelError
from acld.study.sweep import Variation, grid, parse_bounds, parse_vary

from . import test_signals
from .test_signals import _live_in_group

#: Process groups a test starts; whatever of them a failed test leaves is killed.
groups = test_signals.groups

# A beam the paper never printed: two patches, two GHM terms, 12 elements of 0.02 m.
TWO_TERMS = """
[beam]
length = 0.24
width = 0.0127
thickness = 0.002
youngs_modulus = 7.1e10
density = 2700.0

[mesh]
elements = 12

[[patches]]
start = 0.04
length = 0.04

[patches.viscoelastic]
thickness = 0.00025
density = 1250.0
g_inf = 5.0e5
ghm = [ {{ alpha = 4.0, zeta = 3.0, omega = 8.0e3 }}{extra} ]

[patches.piezo]
thickness = 0.0005
youngs_modulus = 7.4e10
density = 7600.0
d31 = -1.75e-10

[[patches]]
start = 0.16
length = 0.04

[patches.viscoelastic]
thickness = 0.0003
density = 1250.0
g_inf = 5.0e5
ghm = [ {{ alpha = 4.0, zeta = 3.0, omega = 8.0e3 }}{extra} ]

[patches.piezo]
thickness = 0.0006
youngs_modulus = 7.4e10
density = 7600.0
d31 = -1.75e-10
"""
SECOND_TERM = ", { alpha = 2.0, zeta = 1.5, omega = 4.0e4 }"


def _config(tmp_path: Path, name: str = "beam.toml", extra: str = SECOND_TERM) -> Path:
    path = tmp_path / name
    path.write_text(TWO_TERMS.format(extra=extra))
    return path


def _rows(path: Path) -> list[dict]:
    return list(csv.DictReader(io.StringIO(path.read_text())))


def _cli(args, capsys) -> tuple[int, str, str]:
    code = main([str(a) for a in args])
    captured = capsys.readouterr()
    return code, captured.out, captured.err


# ---------------------------------------------------------------- parsing


def test_vary_linspace_and_list_forms():
    # START:STOP:NUM is NUM evenly spaced values, both ends included: 0, 0.25, ..., 1.
    assert parse_vary("beam.thickness=0:1:5").values == (0.0, 0.25, 0.5, 0.75, 1.0)
    assert parse_vary("a.b=2:3:1").values == (2.0,)
    v = parse_vary("mesh.elements=8,16")
    assert v.key == "mesh.elements" and v.values == (8, 16)
    assert all(isinstance(x, int) for x in v.values)
    assert parse_vary("patches.0.start=0.01,2e-2").values == (0.01, 0.02)


@pytest.mark.parametrize("text, match", [
    ("beam.thickness", "KEY=VALUES"),
    ("beam.thickness=0:1", "START:STOP:NUM"),
    ("beam.thickness=0:1:0", "NUM: must be >= 1"),
    ("beam.thickness=0:1:2.5", "NUM: must be an integer"),
    ("beam.thickness=a,b", "must be a number"),
    ("beam.thickness=0,nan", "must be finite"),
    ("beam..thickness=1", "dotted key"),
])
def test_bad_vary_names_the_option(text, match):
    with pytest.raises(acld.AcldError, match=match):
        parse_vary(text)


def test_bounds_need_low_below_high():
    assert parse_bounds("patches.0.start=0.1:0.2") == ("patches.0.start", 0.1, 0.2)
    with pytest.raises(ModelError, match="LOW must be below HIGH"):
        parse_bounds("patches.0.start=0.2:0.1")


def test_grid_is_the_full_product_last_key_fastest():
    points = grid([Variation("a", (1, 2)), Variation("b", (10, 20, 30))])
    # Nested loops, the first key outermost.
    assert points == [{"a": a, "b": b} for a in (1, 2) for b in (10, 20, 30)]
    with pytest.raises(ModelError, match="more than once"):
        grid([Variation("a", (1,)), Variation("a", (2,))])
    # 2000 x 2000 points: refused before any is made.
    with pytest.raises(ModelError, match="4000000 points, more than 1000000"):
        grid([parse_vary("a=0:1:2000"), parse_vary("b=0:1:2000")])
    with pytest.raises(ModelError, match="NUM: must be <= 1000000"):
        parse_vary("a=0:1:1000000000")
    # The same count in exponent form meets the same rule (it read "must be an integer,
    # got 1000000000.0"), and 1e1 is ten points: 0, 1/9, ..., 1 (np.linspace's definition).
    with pytest.raises(ModelError, match=r"NUM: must be <= 1000000 \(got 1000000000\)"):
        parse_vary("a=0:1:1e9")
    # (linspace forms i * (1/9), i / 9 rounds once: a few ulps apart.)
    assert parse_vary("a=0:1:1e1").values == pytest.approx([i / 9 for i in range(10)],
                                                           rel=1e-15, abs=0)


@pytest.mark.parametrize("key, match", [
    ("patches.2.start", "patches has 2 entries"),
    ("patches.0.piezo.voltage", "unknown key path"),
    ("beam.colour", "unknown key path"),
    ("patches.0.piezo", "holds a table"),
    ("patches.0.viscoelastic.ghm.5.omega", "ghm has 2 entries"),
    ("solver.tolerance", "solver: unknown key"),
    ("beam.support.stiffness", "beam.support: unknown key"),
])
def test_unknown_key_is_one_line_before_any_work(tmp_path, capsys, key, match):
    config = _config(tmp_path)
    out = tmp_path / "t.csv"
    code, _, err = _cli(["sweep", config, "--vary", f"{key}=1,2", "--out", out], capsys)
    assert code == 2 and err.count("\n") == 1 and key in err and match in err
    assert not out.exists()


def test_optional_absent_key_is_accepted(tmp_path, capsys):
    # max_voltage is optional and absent from the file; the project's schema knows it.
    config = _config(tmp_path)
    out = tmp_path / "t.csv"
    code, _, err = _cli(["sweep", config, "--vary", "patches.0.piezo.max_voltage=100,200",
                         "--out", out, "--modes", "2", "--json"], capsys)
    assert code == 0, err


# ---------------------------------------------------------------- values


def test_modes_match_single_acld_modes_runs_and_bad_points_fail_with_status(tmp_path, capsys):
    # Two GHM terms; the first patch moved to the root, to mid-span, off the 0.02 m
    # element grid (the mesh conforms), past the second patch (overlap) and past the tip.
    config = _config(tmp_path)
    out = tmp_path / "modes.csv"
    code, stdout, _ = _cli(["sweep", config, "--vary",
                            "patches.0.start=0,0.08,0.05,0.14,0.22", "--modes", "3",
                            "--out", out, "--json"], capsys)
    assert code == 0
    summary = json.loads(stdout)
    assert summary == {"points": 5, "computed": 5, "reused": 0, "failed": 2, "out": str(out),
                       "units": str(tmp_path / "modes.units.json")}
    rows = _rows(out)
    assert [r["patches.0.start"] for r in rows] == ["0.0", "0.08", "0.05", "0.14", "0.22"]
    assert "overlaps" in rows[3]["status"]
    assert "must lie inside the beam" in rows[4]["status"]
    assert rows[3]["f1_hz"] == "" and rows[4]["zeta1"] == ""
    for row in rows[:3]:
        assert row["status"] == "ok"
        # Reference: `acld modes` on the same design written out by hand.
        start = row["patches.0.start"]
        single = tmp_path / f"single{start}.toml"
        single.write_text(config.read_text().replace("start = 0.04", f"start = {start}"))
        _, text, _ = _cli(["modes", single, "--modes", "3", "--json"], capsys)
        ref = json.loads(text)
        got_f = [float(row[f"f{i}_hz"]) for i in (1, 2, 3)]
        got_z = [float(row[f"zeta{i}"]) for i in (1, 2, 3)]
        # The same computation, in a one-BLAS-thread worker: equal to the last digit or two.
        assert np.allclose(got_f, ref["frequencies_hz"], rtol=1e-12, atol=0)
        assert np.allclose(got_z, ref["damping_ratios"], rtol=1e-9, atol=0)


def test_closed_loop_matches_acld_lqr_and_weights_file(tmp_path, capsys):
    # One patch of three elements near the tip of a 12-element beam, one GHM term.
    text = TWO_TERMS.format(extra="")
    text = text[:text.index("[[patches]]\nstart = 0.16")]
    config = tmp_path / "one.toml"
    config.write_text(text)
    out = tmp_path / "lqr.csv"
    code, _, err = _cli(["sweep", config, "--vary", "patches.0.start=0.12,0.16",
                         "--vary", "patches.0.piezo.thickness=0.0005", "--q", "1", "--r",
                         "0.02", "--out", out], capsys)
    assert code == 0, err
    rows = _rows(out)
    assert [r["status"] for r in rows] == ["ok", "ok"]
    for row in rows:
        single = tmp_path / "single.toml"
        single.write_text(text.replace("start = 0.04", f"start = {row['patches.0.start']}"))
        _, lqr_text, _ = _cli(["lqr", single, "--q", "1", "--r", "0.02", "--json"], capsys)
        ref = json.loads(lqr_text)
        zeta_cl = [float(row[f"zeta_cl{i}"]) for i in (1, 2, 3, 4)]
        assert np.allclose(zeta_cl, ref["closed_loop_damping_ratios"], rtol=1e-9, atol=0)
        # `acld lqr` releases its tip load (reported); the sweep a 1 mm tip deflection.
        # The response is linear in the load: scale by the load's static tip deflection,
        # read off the open-loop free vibration at t = 0 (a second route).
        model = acld.reduce_model(acld.load_config(single)).reduced
        from acld.response.simulate import free_vibration

        tip = free_vibration(model, None, ref["tip_load_n"], duration=1e-3).tip_displacement_m[0]
        expected = ref["peak_voltage_v"] * 1e-3 / abs(tip)
        assert abs(float(row["peak_voltage_v"]) / expected - 1) < 1e-9
    # The same weights from a JSON file give the same points (same keys, same bytes).
    weights = tmp_path / "w.json"
    weights.write_text(json.dumps({"q": 1, "r": 0.02}))
    out2 = tmp_path / "lqr2.csv"
    assert _cli(["sweep", config, "--vary", "patches.0.start=0.12,0.16", "--vary",
                 "patches.0.piezo.thickness=0.0005", "--weights", weights, "--out", out2],
                capsys)[0] == 0
    assert out2.read_bytes() == out.read_bytes()


@pytest.mark.parametrize("content, match", [
    ('{"q": 1}', "exactly the keys q"),
    ('{"q": [1, 2], "r": 0.01}', "needs 1 or 8 values"),
    ('{"q": 1, "r": -1}', "must be positive"),
    ("not json", "not valid JSON"),
])
def test_bad_weights_file_is_one_line(tmp_path, capsys, content, match):
    weights = tmp_path / "w.json"
    weights.write_text(content)
    code, _, err = _cli(["sweep", _config(tmp_path), "--vary", "beam.thickness=0.002",
                         "--weights", weights, "--out", tmp_path / "t.csv"], capsys)
    assert code == 2 and match in err and err.count("\n") == 1


def test_a_foreign_file_is_not_overwritten(tmp_path, capsys):
    out = tmp_path / "t.csv"
    out.write_text("name,value\nx,1\n")
    code, _, err = _cli(["sweep", _config(tmp_path), "--vary", "beam.thickness=0.002",
                         "--out", out], capsys)
    assert code == 2 and "not this sweep's table" in err
    assert out.read_text() == "name,value\nx,1\n"


# ---------------------------------------------------------------- resume

# 48 points with LQR (20-200 ms each here): many times the signal's latency, to be
# interrupted partway.
SLOW_POINTS = 48
SLOW_GRID = ["--vary", "patches.0.start=0.02:0.12:6", "--vary",
             "patches.0.piezo.thickness=0.0003:0.0009:8", "--q", "1", "--r", "0.01"]


def _slow_config(tmp_path: Path) -> Path:
    return _config(tmp_path, "slow.toml", extra="")


def _sweep_process(config, out, workers, groups=None):
    proc = subprocess.Popen([sys.executable, "-m", "acld.cli", "sweep", str(config),
                             *SLOW_GRID, "--out", str(out), "--workers", str(workers)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)
    if groups is not None:
        groups.append(proc.pid)  # its own group: whatever a failed test leaves is killed
    return proc


def _assert_nothing_left(proc) -> None:
    deadline = time.monotonic() + 10
    while _live_in_group(proc.pid) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert _live_in_group(proc.pid) == [], "worker processes left after the run stopped"


def _wait_for_rows(path: Path, rows: int, proc, timeout: float = 120.0) -> None:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if path.exists() and path.read_text().count("\n") >= rows + 1:
            return
        assert proc.poll() is None, proc.communicate()
        time.sleep(0.01)
    raise AssertionError("no rows appeared")


def _children(pid: int) -> list[int]:
    text = Path(f"/proc/{pid}/task/{pid}/children").read_text()
    parent = Path(f"/proc/{pid}/cmdline").read_bytes()
    # Pool workers are forked: same command line as the parent (not a resource tracker).
    return [int(c) for c in text.split()
            if Path(f"/proc/{c}/cmdline").read_bytes() == parent]


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory):
    """The reference table: the slow grid run once, start to end, on one worker."""
    tmp = tmp_path_factory.mktemp("reference")
    out = tmp / "ref.csv"
    proc = _sweep_process(_slow_config(tmp), out, 1)
    assert proc.wait(timeout=300) == 0, proc.communicate()
    return out.read_bytes()


@pytest.mark.slow  # signals and clusters: `make test-slow`
@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="/proc")
def test_sigterm_then_rerun_gives_the_same_bytes(tmp_path, uninterrupted, groups):
    config, out = _slow_config(tmp_path), tmp_path / "t.csv"
    proc = _sweep_process(config, out, 2, groups)
    _wait_for_rows(out, 2, proc)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 128 + signal.SIGTERM and err == "acld: terminated\n"
    _assert_nothing_left(proc)
    kept = out.read_text().count("\n") - 1
    assert 2 <= kept < SLOW_POINTS
    rerun = subprocess.run([sys.executable, "-m", "acld.cli", "sweep", str(config),
                            *SLOW_GRID, "--out", str(out), "--json"],
                           capture_output=True, text=True, check=True)
    summary = json.loads(rerun.stdout)
    assert summary["reused"] == kept and summary["computed"] == SLOW_POINTS - kept
    assert out.read_bytes() == uninterrupted


@pytest.mark.slow  # signals and clusters: `make test-slow`
@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="/proc")
def test_killed_worker_is_reported_and_a_rerun_completes(tmp_path, uninterrupted, groups):
    config, out = _slow_config(tmp_path), tmp_path / "t.csv"
    proc = _sweep_process(config, out, 2, groups)
    _wait_for_rows(out, 1, proc)
    workers = _children(proc.pid)
    assert workers, "no pool workers found"
    os.kill(workers[0], signal.SIGKILL)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 2 and "worker process died" in err and err.count("\n") == 1
    _assert_nothing_left(proc)
    assert out.read_text().count("\n") - 1 < SLOW_POINTS
    rerun = subprocess.run([sys.executable, "-m", "acld.cli", "sweep", str(config),
                            *SLOW_GRID, "--out", str(out), "--json"],
                           capture_output=True, text=True, check=True)
    assert json.loads(rerun.stdout)["reused"] >= 1
    assert out.read_bytes() == uninterrupted


def test_a_cut_last_line_is_recomputed(tmp_path, capsys):
    config, out = _config(tmp_path), tmp_path / "t.csv"
    args = ["sweep", config, "--vary", "patches.0.start=0.0,0.08", "--modes", "2",
            "--out", out, "--json"]
    assert _cli(args, capsys)[0] == 0
    complete = out.read_bytes()
    out.write_bytes(complete[:-7])  # as if killed while writing the last row
    code, stdout, _ = _cli(args, capsys)
    assert code == 0 and json.loads(stdout)["computed"] == 1
    assert out.read_bytes() == complete


# ---------------------------------------------------------------- Dask


def test_integer_keys_stay_integers_and_bad_values_fail_as_points(tmp_path, capsys):
    config, out = _config(tmp_path), tmp_path / "mesh.csv"
    code, stdout, _ = _cli(["sweep", config, "--vary", "mesh.elements=12,24,12.5,-6",
                            "--modes", "2", "--out", out, "--json"], capsys)
    assert code == 0 and json.loads(stdout)["failed"] == 2
    rows = _rows(out)
    assert [r["mesh.elements"] for r in rows] == ["12", "24", "12.5", "-6"]
    assert [r["status"] for r in rows[:2]] == ["ok", "ok"]
    assert rows[2]["status"].startswith("mesh.elements: must be an integer")
    assert rows[3]["status"] == "mesh.elements: must be >= 1 (got -6)"
    # Refining a conforming mesh lowers the first frequency (Hermite elements converge
    # from above), by little: under 0.1% from 12 to 24 elements.
    f12, f24 = float(rows[0]["f1_hz"]), float(rows[1]["f1_hz"])
    assert 0 < (f12 - f24) / f24 < 1e-3


@pytest.mark.slow  # signals and clusters: `make test-slow`
@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="/proc")
def test_ctrl_c_to_the_process_group_is_one_line(tmp_path, groups):
    # A terminal's Ctrl-C reaches the parent and its workers alike: only the parent
    # speaks, and the rows kept resume like any other.
    config, out = _slow_config(tmp_path), tmp_path / "t.csv"
    proc = subprocess.Popen([sys.executable, "-m", "acld.cli", "sweep", str(config),
                             *SLOW_GRID, "--out", str(out), "--workers", "2"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    groups.append(proc.pid)
    _wait_for_rows(out, 1, proc)
    os.killpg(proc.pid, signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 128 + signal.SIGINT and err == "acld: interrupted\n"
    _assert_nothing_left(proc)


def test_the_local_engine_does_not_import_dask(tmp_path):
    config = _config(tmp_path)
    code = ("import sys; from acld.cli import main; "
            f"main(['sweep', {str(config)!r}, '--vary', 'beam.thickness=0.002', '--modes', "
            f"'2', '--out', {str(tmp_path / 't.csv')!r}]); "
            "print(sorted(m for m in ('dask', 'distributed') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout
    assert out.strip().endswith("[]")


def test_placement_sweep_of_structure1_reproduces_table2(tmp_path, capsys):
    from acld.model.paper import TABLE2_FULL_HZ

    # Moving structure 1's treatment two elements at a time gives structures 2 and 3
    # (elements 5-6 and 7-8 of 8): the paper's Table 2 is the reference, column by column.
    out = tmp_path / "placement.csv"
    code, _, err = _cli(["sweep", "--paper", "structure1", "--vary",
                         "patches.0.start=0.0654:0.1962:3", "--out", out], capsys)
    assert code == 0, err
    rows = _rows(out)
    for row, name in zip(rows, ("structure1", "structure2", "structure3")):
        ours = [float(row[f"f{i}_hz"]) for i in (1, 2, 3, 4)]
        assert max(abs(o / p - 1) for o, p in zip(ours, TABLE2_FULL_HZ[name])) < 5e-4


def test_weights_written_by_acld_tune_drive_the_sweep(tmp_path, capsys):
    # The chain tune -> sweep: the point's closed loop equals `acld lqr --weights` on the
    # same file (a second route through the CLI).
    weights = tmp_path / "w.json"
    code, _, err = _cli(["tune", "--paper", "structure1", "--method", "casadi",
                         "--evaluations", "5", "--output", weights, "--json"], capsys)
    assert code == 0, err
    out = tmp_path / "s.csv"
    code, _, err = _cli(["sweep", "--paper", "structure1", "--vary",
                         "patches.0.start=0.0654", "--weights", weights, "--output", out],
                        capsys)
    assert code == 0, err
    (row,) = _rows(out)
    _, text, _ = _cli(["lqr", "--paper", "structure1", "--weights", weights, "--json"],
                      capsys)
    ref = json.loads(text)["closed_loop_damping_ratios"]
    got = [float(row[f"zeta_cl{i}"]) for i in (1, 2, 3, 4)]
    np.testing.assert_allclose(got, ref, rtol=1e-9)
