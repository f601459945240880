"""Signals reach the cleanup: real ``acld`` processes stopped by SIGTERM and SIGINT.

Each run is started in its own process group and signalled (the main process only, as
``kill PID`` or a supervisor does) while its worker pool runs. Then: exit 143 (SIGTERM) or
130 (SIGINT), exactly one line on stderr, the pipes closed (a caller reading them does
not hang), no process of the group left, no temporary file or folder left.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from acld.study.pool import available_cores
from acld.control.tune import default_workers

ACLD = [sys.executable, "-m", "acld"]
#: Seconds a stopped run may take to exit and to reap its workers.
EXIT_DEADLINE_S = 30.0
#: Seconds allowed for a run to reach the state in which it is signalled.
READY_DEADLINE_S = 120.0


def _processes() -> dict[int, tuple[int, int, str]]:
    """pid -> (parent pid, process group, state) of every process, read from /proc."""
    table = {}
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            text = Path(f"/proc/{entry}/stat").read_text()
        except OSError:
            continue
        fields = text.rsplit(")", 1)[1].split()  # after "(comm)", which may hold spaces
        table[int(entry)] = (int(fields[1]), int(fields[2]), fields[0])
    return table


def _children(pid: int) -> list[int]:
    return [p for p, (parent, _, state) in _processes().items()
            if parent == pid and state != "Z"]


def _live_in_group(group: int) -> list[int]:
    return [p for p, (_, pgid, state) in _processes().items()
            if pgid == group and state != "Z"]


@pytest.fixture
def groups():
    """Process groups started by a test; whatever of them a failed test leaves is killed."""
    started: list[int] = []
    yield started
    for group in started:
        for pid in _live_in_group(group):
            try:
                os.kill(pid, signal.SIGKILL)
            except ProcessLookupError:
                pass


def _stop(cmd: list[str], sig: signal.Signals, ready, cwd: Path, groups: list[int],
          group: bool = False) -> tuple:
    """Run ``cmd``, wait until ``ready(pid)``, send ``sig`` (to the whole process group if
    ``group``, as Ctrl-C in a terminal does); returns (proc, stdout, stderr, the children
    seen before the signal)."""
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1")
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            cwd=cwd, env=env, start_new_session=True)
    groups.append(proc.pid)  # start_new_session: the group id is the pid
    try:
        deadline = time.monotonic() + READY_DEADLINE_S
        while not ready(proc.pid):
            assert proc.poll() is None, f"finished before the signal: {proc.communicate()}"
            assert time.monotonic() < deadline, "never reached the state to signal"
            time.sleep(0.05)
        children = _children(proc.pid)
        if group:
            os.killpg(proc.pid, sig)
        else:
            proc.send_signal(sig)
        # communicate() returns only once every holder of the pipes has closed them.
        out, err = proc.communicate(timeout=EXIT_DEADLINE_S)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    return proc, out, err, children


def _assert_clean_exit(proc, err: str, sig: signal.Signals, children: list[int]) -> None:
    # The shell convention: 128 + the signal number (130 for SIGINT, 143 for SIGTERM).
    assert proc.returncode == 128 + sig, err
    lines = err.strip().splitlines()
    word = "terminated" if sig == signal.SIGTERM else "interrupted"
    assert lines == [f"acld: {word}"], err
    deadline = time.monotonic() + EXIT_DEADLINE_S
    while _live_in_group(proc.pid) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert _live_in_group(proc.pid) == [], "processes left after the run stopped"
    assert not [c for c in children if c in _processes() and _processes()[c][2] != "Z"]


def _has_workers(count: int):
    return lambda pid: len(_children(pid)) >= count


def _temporaries(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir() if p.name.startswith(".") and ".tmp" in p.name)


@pytest.mark.skipif(available_cores() < 2, reason="a pool of 2 workers needs 2 cores")
@pytest.mark.parametrize("sig, group", [(signal.SIGTERM, False), (signal.SIGINT, False),
                                        (signal.SIGINT, True), (signal.SIGTERM, True)],
                         ids=["SIGTERM", "SIGINT", "SIGINT-group", "SIGTERM-group"])
def test_signal_stops_a_pso_tuning_and_its_workers(tmp_path, sig, group, groups):
    # 1000 iterations take about a minute: the signal always lands in the PSO.
    cmd = ACLD + ["tune", "--paper", "structure1", "--method", "pso", "--workers", "2",
                  "--iterations", "1000"]
    proc, out, err, children = _stop(cmd, sig, _has_workers(2), tmp_path, groups, group)
    assert len(children) >= 2  # the pool was running
    _assert_clean_exit(proc, err, sig, children)
    assert out == ""
    assert list(tmp_path.iterdir()) == []


@pytest.mark.slow
def test_sigterm_stops_reproduce_and_removes_its_temporary_folder(tmp_path, groups):
    out_dir = tmp_path / "report"

    workers = default_workers()  # what reproduce uses; 1: no pool, no children

    def ready(pid):  # the report's temporary folder exists and its PSO pool runs
        return bool(_temporaries(tmp_path)) and (workers == 1 or len(_children(pid)) >= 2)

    proc, out, err, children = _stop(ACLD + ["reproduce", "--out", str(out_dir)],
                                     signal.SIGTERM, ready, tmp_path, groups)
    _assert_clean_exit(proc, err, signal.SIGTERM, children)
    assert _temporaries(tmp_path) == []
    assert not out_dir.exists()  # a first run stopped early writes no report


def test_closed_stdout_is_quiet():
    # `acld table2 | head -0`: the reader is gone before the first line is written (the
    # models take a fraction of a second), so that write meets a broken pipe.
    proc = subprocess.Popen(ACLD + ["table2"], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE)
    proc.stdout.close()
    err = proc.stderr.read().decode()
    proc.wait(timeout=EXIT_DEADLINE_S)
    assert err == "" and proc.returncode == 0


def test_a_termination_python_would_ignore_is_delivered_again():
    # A SIGTERM handled while Python runs __del__ raises Terminated there, where Python
    # only prints "Exception ignored"; the run must still stop, a moment later.
    from acld.cli.signals import Signals, Terminated

    class Finaliser:
        def __del__(self):
            os.kill(os.getpid(), signal.SIGTERM)  # the handler runs before __del__ returns

    before = signal.getsignal(signal.SIGTERM)
    with pytest.raises(Terminated):
        with Signals():
            Finaliser()  # collected at once
            for _ in range(500):  # 5 s at most
                time.sleep(0.01)
    assert signal.getsignal(signal.SIGTERM) is before


#: A command whose SIGTERM Python ignored once (raised in ``__del__``: a redelivery is
#: due 10 ms later) and whose run then ends another way first (as when the same signal,
#: sent to the whole group, breaks its worker pool): the redelivery must neither be
#: raised while that way out is handled (it would escape as a traceback) nor reach the
#: entry module's handler once Signals has restored it (a second line).
_LATE_REDELIVERY = """
import os, signal, sys, time
import acld._entry  # its handler: the one restored when the command ends
from acld.cli.signals import Signals

class Finaliser:
    def __del__(self):
        os.kill(os.getpid(), signal.SIGTERM)

with Signals() as signals:
    try:
        Finaliser()
        raise RuntimeError("the pool broke")
    except RuntimeError:
        assert signals.terminating
        time.sleep(0.05)  # the redelivery comes while the way out is being handled
        print("acld: terminated", file=sys.stderr)
time.sleep(0.2)
print("done", flush=True)
sys.exit(143)
"""


def test_a_redelivery_due_when_the_command_ends_prints_no_second_line():
    # The flaky `tune` stopped through its process group printed "acld: terminated"
    # twice: the parent's line, then the entry module's for a redelivered SIGTERM after
    # Signals had restored it. One line, the command's exit code, its output kept.
    done = subprocess.run([sys.executable, "-c", _LATE_REDELIVERY], capture_output=True,
                          text=True, timeout=60)
    assert done.stderr.count("acld: terminated") == 1, done.stderr
    assert done.returncode == 143
    assert done.stdout == "done\n"


def test_a_caught_interrupt_inside_a_string_exec_keeps_the_exit_code(tmp_path):
    # CPython remembers a KeyboardInterrupt that ended a string exec even when the code
    # around it catches it, and `python -m` then dies of SIGINT (-2) instead of exiting
    # with the command's code: Ctrl-C landing in a dataclass's generated methods while
    # `python -m acld tune` imported (test_hostile's 0.5 s case, 4 runs in 6 under load).
    # A command that meets exactly that, run through acld's entry as `python -m` runs it:
    (tmp_path / "interrupted_command.py").write_text("""
import importlib
import sys
import acld._entry

def command():
    try:
        exec("raise KeyboardInterrupt")
    except KeyboardInterrupt:
        print("acld: interrupted", file=sys.stderr)
        return 130

importlib.import_module("acld.cli.main").main = command
sys.exit(acld._entry.main())
""")
    done = subprocess.run([sys.executable, "-m", "interrupted_command"], cwd=tmp_path,
                          capture_output=True, text=True, timeout=60, check=False)
    assert done.returncode == 130 and done.stderr == "acld: interrupted\n"


def test_a_signal_while_the_signals_module_imports_is_one_line():
    # The entry module's handler reads acld.cli.signals; a signal landing while that
    # module is being imported found it half initialised (no Signals yet) and printed an
    # AttributeError traceback (seen at 0.08-0.1 s after start, under load). The module
    # object in that state, then the signal:
    script = """
import os, signal, sys, time, types
import acld._entry
sys.modules["acld.cli.signals"] = types.ModuleType("acld.cli.signals")  # half imported
os.kill(os.getpid(), signal.SIGTERM)
time.sleep(5)
"""
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                          timeout=60, check=False)
    assert done.returncode == 143 and done.stderr == "acld: terminated\n", done.stderr


_SIGNAL_AS_THE_HANDLERS_ARE_INSTALLED = """
import os, signal, sys
import acld._entry
from acld.cli import signals

enter, signum = signals.Signals.__enter__, int(sys.argv[1])

def enter_then_signal(self):  # the signal lands just after the command's handlers
    entered = enter(self)
    os.kill(os.getpid(), signum)
    return entered

signals.Signals.__enter__ = enter_then_signal
sys.argv[1:] = ["modes", "--paper", "structure1"]
sys.exit(acld._entry.main())
"""


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT], ids=["SIGTERM", "SIGINT"])
def test_a_signal_before_the_command_handles_exceptions_is_one_line(sig):
    # Between Signals' handlers going in and the command line's try block, a Terminated
    # or KeyboardInterrupt raised there escaped as a traceback with exit 1 (seen once in
    # about 1700 runs signalled in their first 100 ms). The shell's code and one line:
    done = subprocess.run([sys.executable, "-c", _SIGNAL_AS_THE_HANDLERS_ARE_INSTALLED,
                           str(int(sig))], capture_output=True, text=True, timeout=60)
    word = "terminated" if sig == signal.SIGTERM else "interrupted"
    assert (done.returncode, done.stderr, done.stdout) == (128 + sig, f"acld: {word}\n", "")


_SIGNAL_ON_THE_WAY_OUT = """
import importlib, os, signal, sys
import acld._entry
from acld.cli import signals

main = importlib.import_module("acld.cli.main")  # (acld.cli.main is also a function)
signum = int(sys.argv[1])


class SignalledOnTheWayOut(signals.Signals):
    # The command line reads `terminating` after its handling block, on its way out:
    # the signal lands exactly there, once.
    sent = False

    @property
    def terminating(self):
        if not self.sent and sys._getframe(1).f_code is main.main.__code__:
            self.sent = True
            os.kill(os.getpid(), signum)
        return self.__dict__["terminating"]

    @terminating.setter
    def terminating(self, value):
        self.__dict__["terminating"] = value


main.Signals = SignalledOnTheWayOut
sys.argv[1:] = ["modes", "--paper", "structure1"]
sys.exit(acld._entry.main())
"""


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT], ids=["SIGTERM", "SIGINT"])
def test_a_signal_after_the_command_handled_its_exceptions_is_one_line(sig):
    # Past the command line's handling block, before its handlers are restored, the
    # signal's exception escaped as a traceback with exit 1. Now: the command's output,
    # then one line and the shell's code.
    done = subprocess.run([sys.executable, "-c", _SIGNAL_ON_THE_WAY_OUT, str(int(sig))],
                          capture_output=True, text=True, timeout=60)
    word = "terminated" if sig == signal.SIGTERM else "interrupted"
    assert (done.returncode, done.stderr) == (128 + sig, f"acld: {word}\n")
    reference = subprocess.run(ACLD + ["modes", "--paper", "structure1"], capture_output=True,
                               text=True, timeout=60)
    assert done.stdout == reference.stdout != ""
