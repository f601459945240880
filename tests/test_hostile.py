"""Hostile conditions around a command, each run as a user would run it: a full stdout,
a signal while the interpreter is still importing, the parent of a worker pool killed
outright. Each ends with one line and its exit code, or the right answer; no traceback,
no orphan, in bounded time."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from acld.study.pool import available_cores

ACLD = [sys.executable, "-m", "acld"]


def _children(pid: int) -> list[int]:
    path = Path(f"/proc/{pid}/task/{pid}/children")
    return [int(c) for c in path.read_text().split()] if path.exists() else []


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (FileNotFoundError, ProcessLookupError):
        return False
    return state != "Z"


@pytest.mark.skipif(not Path("/dev/full").exists(), reason="needs /dev/full")
@pytest.mark.parametrize("extra", [[], ["--json"]])
def test_a_full_stdout_is_one_line_and_exit_2(extra):
    with open("/dev/full", "w") as full:
        done = subprocess.run(ACLD + ["modes", "--paper", "structure1", *extra],
                              stdout=full, stderr=subprocess.PIPE, text=True, timeout=120)
    assert done.returncode == 2
    assert done.stderr == "acld: error: cannot write the output to stdout (No space left " \
                          "on device)\n"


def _catches_sigterm(pid: int) -> bool:
    """Whether the process has a SIGTERM handler yet (its SigCgt mask in /proc): the
    moment acld's entry module has run, before the command line is imported."""
    for text in Path(f"/proc/{pid}/status").read_text().splitlines():
        if text.startswith("SigCgt:"):
            return bool(int(text.split()[1], 16) >> (signal.SIGTERM - 1) & 1)
    return False


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="needs Linux /proc")
@pytest.mark.parametrize("signum, code, line", [
    (signal.SIGTERM, 143, "acld: terminated"), (signal.SIGINT, 130, "acld: interrupted")])
@pytest.mark.parametrize("delay_s", [0.0, 0.5] + [pytest.param(d, marks=pytest.mark.slow)
                                                  for d in (0.01, 0.1, 1.0)])
def test_a_signal_while_starting_is_one_line(signum, code, line, delay_s):
    # From the moment acld's entry module runs (its handler shows in /proc): 0 s, the
    # command line is still importing (measured 0.1-0.3 s); 0.5 s, it runs or imports its
    # command. (The interpreter's own start, before any acld code, cannot be covered;
    # under heavy load it took more than 0.8 s.)
    # (tune: a few seconds, so that 0.5 s later it is still running)
    process = subprocess.Popen(ACLD + ["tune", "--paper", "structure1", "--method", "pso",
                                       "--workers", "1"],
                               stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and process.poll() is None \
            and not _catches_sigterm(process.pid):
        time.sleep(0.005)
    time.sleep(delay_s)
    process.send_signal(signum)
    _, err = process.communicate(timeout=60)
    if process.returncode == 0:  # finished first: nothing to check
        pytest.skip("the command finished before the signal")
    assert process.returncode == code
    assert err == line + "\n"


@pytest.mark.skipif(not sys.platform.startswith("linux") or available_cores() < 2,
                    reason="needs Linux /proc and 2 cores")
def test_workers_die_with_a_killed_parent(tmp_path):
    # SIGKILL runs no cleanup in the parent: the workers must go by themselves.
    process = subprocess.Popen(ACLD + ["sweep", "--paper", "structure1", "--vary",
                                       "patches.0.start=0.0:0.19:400", "--output",
                                       str(tmp_path / "s.csv"), "--workers", "2"],
                               stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 60
    workers = []
    while time.monotonic() < deadline and len(workers) < 2:
        workers = _children(process.pid)
        time.sleep(0.1)
    assert len(workers) >= 2, "the sweep never started its workers"
    time.sleep(0.5)  # let them start working
    os.kill(process.pid, signal.SIGKILL)
    process.wait(timeout=10)
    deadline = time.monotonic() + 10
    while time.monotonic() < deadline and any(_alive(w) for w in workers):
        time.sleep(0.1)
    alive = [w for w in workers if _alive(w)]
    for w in alive:  # do not leave them behind if the test fails
        os.kill(w, signal.SIGKILL)
    assert not alive


def _one_line_error(capsys, argv, *fragments):
    from acld.cli.main import main

    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("acld: error: "), err
    for fragment in fragments:
        assert fragment in err, err
    return err


@pytest.mark.parametrize("option, value, rule", [
    ("--process-noise", "1e300", "must be <= 1e+30"),
    ("--process-noise", "1e-300", "must be >= 1e-30"),
    ("--sensor-noise", "1e300", "must be <= 1e+30")])
def test_extreme_noises_are_refused_in_one_line(tmp_path, capsys, option, value, rule):
    # (1e300 squared overflowed to an OverflowError traceback; 1e-300 printed NumPy/SciPy
    # warnings.) Nothing is written.
    out = tmp_path / "c.npz"
    _one_line_error(capsys, ["lqg", "--paper", "structure1", "--sensor", "tip_velocity",
                             option, value, "--output", str(out)], option, rule)
    assert not out.exists()


@pytest.mark.filterwarnings("error")
def test_small_noise_ratios_solve_quietly(tmp_path, capsys):
    # Only the ratio of the noises enters the Kalman filter: 1e-20 N/sqrt(Hz) is solved
    # without a warning (warnings are errors here). The displacement sensor: the default
    # velocity design on structure 1 is refused anyway (unstable at 2x g_inf, acld control).
    from acld.cli.main import main

    assert main(["lqg", "--paper", "structure1", "--sensor", "tip_displacement",
                 "--process-noise", "1e-20", "--output", str(tmp_path / "c.npz")]) == 0


def test_lqg_too_large_for_its_full_model_check_is_refused_before_the_work(tmp_path, capsys):
    # 3000 elements: the dense full-model check would need 11.3 GiB; refused from the
    # model's size alone, before modes, reduction and design (measured 1.9 s against 8 s).
    text = (Path(__file__).parents[1] / "acld" / "data" / "structure1.toml").read_text()
    config = tmp_path / "big.toml"
    config.write_text(text.replace("\nelements = 8\n", "\nelements = 3000\n"))
    start = time.perf_counter()
    _one_line_error(capsys, ["lqg", str(config), "--sensor", "tip_velocity", "--output",
                             str(tmp_path / "c.npz")], "limit 4 GiB",
                    "lqg's check on the full model")
    assert time.perf_counter() - start < 6
    assert not (tmp_path / "c.npz").exists()


@pytest.mark.parametrize("command", [["lqr"], ["tune", "--method", "casadi"],
                                     ["lqg", "--sensor", "tip_velocity"]])
def test_a_bare_beam_has_no_patches_to_control(tmp_path, capsys, command):
    # (was: "mode 1 uncontrollable (norm 0 vs largest 0)" for every mode)
    out = tmp_path / "x.npz"
    extra = ["--output", str(out)] if command[0] == "lqg" else []
    _one_line_error(capsys, [*command, "--paper", "bare", *extra], "no patches with a piezo layer")
    assert not out.exists()


def test_a_failing_bode_figure_leaves_no_model_file(tmp_path, capsys, monkeypatch):
    # The figure is written first; here it fails (as a plotting backend can, after every
    # check passed): the model file must not be left behind.
    import acld.cli.reduce as reduce_command
    from acld.errors import OutputError

    def failing(red, path, name):
        raise OutputError(f"--bode: cannot write {path} (simulated backend failure)")

    monkeypatch.setattr(reduce_command, "bode_figure", failing)
    model, bode = tmp_path / "m.npz", tmp_path / "b.png"
    _one_line_error(capsys, ["reduce", "--paper", "structure1", "--output", str(model),
                             "--bode", str(bode)], "--bode")
    assert not model.exists() and not bode.exists()


@pytest.mark.parametrize("command, suffix", [
    (["reduce", "--paper", "structure1"], ".npz"), (["lqr", "--paper", "structure1"], ".npz"),
    (["reproduce"], ""), (["tune", "--paper", "structure1", "--method", "casadi"], ".json"),
    (["sweep", "--paper", "structure1", "--vary", "patches.0.start=0.0,0.05"], ".csv")])
def test_an_output_name_over_the_file_system_limit_is_refused_first(tmp_path, capsys,
                                                                     command, suffix):
    # 300 characters (the limit is 255 bytes, less acld's temporary-name extra): one line
    # before any work (was an OSError traceback), nothing written.
    out = tmp_path / ("x" * 300 + suffix)
    start = time.perf_counter()
    _one_line_error(capsys, [*command, "--output", str(out)], "--output", "bytes long",
                    "the file system takes")
    assert time.perf_counter() - start < 5
    assert list(tmp_path.iterdir()) == []


SWEEP = ["sweep", "--paper", "structure1", "--vary", "patches.0.start=0.0:0.19:30",
         "--workers", "1"]


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="needs RLIMIT_FSIZE")
def test_a_file_size_limit_during_a_sweep_keeps_whole_rows_and_resumes(tmp_path):
    import csv
    import resource

    table = tmp_path / "u.csv"

    def limit():  # `ulimit -f 2`: 2048 bytes, a header and a few rows
        resource.setrlimit(resource.RLIMIT_FSIZE, (2048, 2048))

    done = subprocess.run(ACLD + SWEEP + ["--output", str(table)], preexec_fn=limit,
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 2
    assert done.stderr.count("\n") == 1 and "File too large" in done.stderr, done.stderr
    text = table.read_text()
    assert text.endswith("\n")  # only whole rows
    kept = list(csv.reader(text.splitlines()))
    assert 1 < len(kept) < 31 and all(len(r) == len(kept[0]) for r in kept)
    again = subprocess.run(ACLD + SWEEP + ["--output", str(table)], capture_output=True,
                           text=True, timeout=300)
    assert again.returncode == 0, again.stderr
    assert f"{len(kept) - 1} reused" in again.stdout
    assert len(table.read_text().splitlines()) == 31


def test_a_second_sweep_on_the_same_table_is_refused_while_the_first_runs(tmp_path):
    table = tmp_path / "t.csv"
    lock = tmp_path / ".t.csv.lock"
    first = subprocess.Popen(ACLD + SWEEP[:4] + ["patches.0.start=0.0:0.19:400", "--output",
                                                 str(table), "--workers", "1"],
                             stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and not (table.exists() and lock.exists()):
            time.sleep(0.1)
        second = subprocess.run(ACLD + SWEEP[:4] + ["patches.0.start=0.0:0.19:400",
                                                    "--output", str(table)],
                                capture_output=True, text=True, timeout=60)
    finally:
        first.send_signal(signal.SIGTERM)
        first.wait(timeout=30)
    assert second.returncode == 2
    assert second.stderr.count("\n") == 1 and "another sweep is writing" in second.stderr
    assert not lock.exists()  # the first one's cleanup removed it
