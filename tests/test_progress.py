"""Progress bars: drawn with an ETA on a terminal, never into a pipe, silenced by --quiet.

The terminal is a real pseudo-terminal (``pty.openpty``), so the bar's own terminal test
(``isatty``) decides, as it does for a user.
"""

from __future__ import annotations

import fcntl
import io
import os
import pty
import select
import struct
import subprocess
import sys
import termios
import time

import pytest

import re

from acld.io.progress import Progress
from tests.beams import TWO_PATCH_TOML

pytestmark = pytest.mark.skipif(sys.platform == "win32", reason="needs a pseudo-terminal")


def _terminal() -> tuple[int, int]:
    """A pseudo-terminal of 24 x 100 (a new one has size 0 x 0, which no real one has)."""
    master, slave = pty.openpty()
    fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", 24, 100, 0, 0))
    return master, slave


def _drain(fd: int, timeout: float = 0.5) -> bytes:
    out = b""
    while select.select([fd], [], [], timeout)[0]:
        try:
            chunk = os.read(fd, 65536)
        except OSError:  # the other end closed
            break
        if not chunk:
            break
        out += chunk
    return out


def test_bar_draws_an_eta_on_a_terminal_only():
    master, slave = _terminal()
    try:
        with open(slave, "w", closefd=False) as tty:
            with Progress(4, "work", unit="step", stream=tty) as bar:
                assert bar.drawn
                for _ in range(4):
                    time.sleep(0.12)  # past tqdm's redraw interval
                    bar.update(1, best=0.5)
            drawn = _drain(master).decode(errors="replace")
    finally:
        os.close(master)
        os.close(slave)
    assert "work" in drawn and "step" in drawn
    # tqdm's "[elapsed<remaining" field: the ETA.
    assert "<00:0" in drawn
    assert "4/4" in drawn or "3/4" in drawn

    piped = io.StringIO()  # not a terminal: nothing at all
    with Progress(4, "work", stream=piped) as bar:
        bar.update(4)
    assert not bar.drawn and piped.getvalue() == ""


def test_bar_disabled_or_with_nothing_to_do_draws_nothing_on_a_terminal():
    master, slave = _terminal()
    try:
        with open(slave, "w", closefd=False) as tty:
            for enabled, total in ((False, 3), (True, 0)):
                with Progress(total, "quiet", enabled=enabled, stream=tty) as bar:
                    bar.update(3)
                assert not bar.drawn
            tty.write("end\n")
            tty.flush()
            drawn = _drain(master).decode(errors="replace")
    finally:
        os.close(master)
        os.close(slave)
    assert drawn.strip() == "end"


OPTIMISE = [sys.executable, "-m", "acld", "optimise", "--paper", "structure1", "--objective",
            "first_mode_damping", "--vary",
            "patches.0.start=0:0.19", "--modes", "1", "--generations", "1", "--population",
            "2", "--polish", "0"]


def _run_with_stderr_on_a_terminal(args: list[str]) -> tuple[int, str, str]:
    master, slave = _terminal()
    try:
        proc = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=slave, text=True)
        os.close(slave)
        err = b""
        while proc.poll() is None:
            err += _drain(master, 0.2)
        err += _drain(master, 0.2)
        out = proc.stdout.read()
    finally:
        os.close(master)
    return proc.returncode, out, err.decode(errors="replace")


def test_optimise_draws_its_bar_on_a_terminal_and_not_when_quiet_or_piped():
    rc, out, err = _run_with_stderr_on_a_terminal(OPTIMISE)
    assert rc == 0, err
    assert "optimise" in err and "generation" in err
    assert "[patches]]" in out and "generation" not in out  # the bar never reaches stdout

    rc, out, err = _run_with_stderr_on_a_terminal(OPTIMISE + ["--quiet"])
    assert rc == 0 and "generation" not in err

    piped = subprocess.run(OPTIMISE, capture_output=True, text=True)
    assert piped.returncode == 0 and "generation" not in piped.stderr


#: tqdm's "[elapsed<remaining" field with a number for the remaining time: the ETA (a bar
#: that has not yet measured a rate shows "<?" instead).
ETA = re.compile(r"\d\d:\d\d<\d\d:\d\d")

TUNE = [sys.executable, "-m", "acld", "tune", "--paper", "structure1", "--workers", "1",
        "--particles", "10", "--iterations", "150", "--evaluations", "400"]


def test_tune_draws_an_eta_for_pso_and_casadi_on_a_terminal_only():
    rc, out, err = _run_with_stderr_on_a_terminal(TUNE)
    assert rc == 0, err
    frames = err.split("\r")
    pso = [f for f in frames if "PSO closed_loop" in f and "iteration" in f]
    casadi = [f for f in frames if "CasADi closed_loop" in f and "evaluation" in f]
    assert any(ETA.search(f) for f in pso), pso[-3:]
    assert any(ETA.search(f) for f in casadi), casadi[-3:]
    assert "best=" in pso[-1]
    assert "pso: objective" in out and "iteration" not in out  # stdout stays clean

    rc, out, err = _run_with_stderr_on_a_terminal(TUNE + ["--quiet"])
    assert rc == 0 and "PSO" not in err and "CasADi" not in err

    piped = subprocess.run(TUNE, capture_output=True, text=True)
    assert piped.returncode == 0 and "PSO" not in piped.stderr and "CasADi" not in piped.stderr


def _sweep(tmp_path, *extra) -> list[str]:
    beam = tmp_path / "two.toml"
    beam.write_text(TWO_PATCH_TOML)
    return [sys.executable, "-m", "acld", "sweep", str(beam), "--vary",
            "patches.0.start=0.0:0.05:6", "--modes", "2", "--workers", "1", "--output",
            str(tmp_path / "s.csv"), *extra]


def test_sweep_draws_an_eta_on_a_terminal_only(tmp_path):
    rc, out, err = _run_with_stderr_on_a_terminal(_sweep(tmp_path))
    assert rc == 0, err
    frames = [f for f in err.split("\r") if "sweep:" in f and "point" in f]
    assert any(ETA.search(f) for f in frames), frames[-3:]
    assert "sweep:" not in out and "6 points (6 computed" in out

    (tmp_path / "s.csv").unlink()
    rc, out, err = _run_with_stderr_on_a_terminal(_sweep(tmp_path, "--quiet"))
    assert rc == 0 and "sweep:" not in err
    (tmp_path / "s.csv").unlink()
    piped = subprocess.run(_sweep(tmp_path), capture_output=True, text=True)
    assert piped.returncode == 0 and "sweep:" not in piped.stderr


def test_a_resumed_run_starts_its_bar_at_the_steps_already_done():
    master, slave = _terminal()
    try:
        with open(slave, "w", closefd=False) as tty:
            with Progress(10, "resume", unit="point", stream=tty, initial=7) as bar:
                assert bar.drawn and bar.done == 7
                bar.update(3)
                assert bar.done == 10
            drawn = _drain(master).decode(errors="replace")
    finally:
        os.close(master)
        os.close(slave)
    assert "7/10" in drawn  # the first frame counts the rows read back


@pytest.mark.slow  # a Dask cluster: `make test-slow`
def test_sweep_on_a_dask_cluster_draws_the_same_bar(tmp_path):
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster:
        args = [a for a in _sweep(tmp_path) if a not in ("--workers", "1")]
        rc, out, err = _run_with_stderr_on_a_terminal(
            args + ["--scheduler", cluster.scheduler_address])
    assert rc == 0, err
    frames = [f for f in err.split("\r") if "sweep:" in f and "point" in f]
    assert any(ETA.search(f) for f in frames), frames[-3:]
