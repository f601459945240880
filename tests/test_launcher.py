"""The ``acld`` launcher (``acld/_launcher.c``): a signal during the interpreter's own
start-up is one line and the command line's exit code, never a silent death or a traceback.

Each run is a real process: the launcher built for this interpreter into a temporary
folder (:func:`acld._launcher.build`, as ``make install`` builds it into ``bin/acld``),
signalled as ``kill PID`` does. The references are the shell's convention (128 + the
signal number: 130 for SIGINT, 143 for SIGTERM), the one line of the command line's
documentation (``acld.cli.main``), the same command run through ``python -m acld``, and
the kernel's own view of each process's signal masks (``/proc/PID/status``).
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from acld import _launcher
from acld.study.pool import available_cores

pytestmark = pytest.mark.skipif(not sys.platform.startswith("linux"),
                                reason="reads the signal masks in Linux's /proc")

#: The installed command (``bin/acld``), where ``make install`` put the launcher.
INSTALLED = Path(sys.executable).parent / "acld"
#: Stopped by a signal: the shell's convention and the command line's one line.
OUTCOME = {signal.SIGINT: (130, "acld: interrupted\n"),
           signal.SIGTERM: (143, "acld: terminated\n")}
#: A command still importing or computing 100 ms after it starts (about 0.4 s idle).
COMMAND = ["modes", "--paper", "structure1"]
#: Seconds a command may take (to start, to exit once signalled).
DEADLINE_S = 60.0
_BITS = {signal.SIGINT: 1 << (signal.SIGINT - 1), signal.SIGTERM: 1 << (signal.SIGTERM - 1)}
_ENV = dict(os.environ, OPENBLAS_NUM_THREADS="1")


@pytest.fixture(scope="module")
def launcher(tmp_path_factory) -> Path:
    """The launcher of this interpreter, built as ``make install`` builds it."""
    path = tmp_path_factory.mktemp("bin") / "acld"
    assert _launcher.build(path) is True
    return path


def _masks(pid: int, task: int | None = None) -> dict[str, int]:
    """The SigBlk/SigIgn/SigCgt masks of a process (its main thread) or one of its tasks."""
    where = f"/proc/{pid}" + (f"/task/{task}" if task is not None else "")
    masks = {}
    for line in Path(where, "status").read_text().splitlines():
        key, _, value = line.partition(":")
        if key in ("SigBlk", "SigIgn", "SigCgt"):
            masks[key] = int(value, 16)
    return masks


def _has_run(pid: int) -> bool:
    """Whether the program has begun to set its signals up: SIGINT or SIGTERM blocked (the
    launcher's first statement) or caught (the interpreter catches SIGINT as it starts,
    before any of acld's code; pip's script goes no further here). Before that, the kernel
    is still finishing the exec (a fraction of a millisecond idle), when no program can
    act on a signal."""
    try:
        masks = _masks(pid)
    except (FileNotFoundError, ProcessLookupError):
        return True  # gone already: communicate() tells how
    return bool((masks["SigBlk"] | masks["SigCgt"]) & (_BITS[signal.SIGINT] |
                                                       _BITS[signal.SIGTERM]))


def _catches_sigterm(pid: int) -> bool:
    """Whether acld's entry has run: SIGTERM caught."""
    try:
        return bool(_masks(pid)["SigCgt"] & _BITS[signal.SIGTERM])
    except (FileNotFoundError, ProcessLookupError):
        return True


def _signalled(cmd: list[str], sig: signal.Signals, delay_s: float, preexec_fn=None,
               ready=_has_run) -> tuple[int, str]:
    """Start ``cmd``, wait until ``ready(pid)`` (default: it has run), then ``delay_s``,
    send ``sig``: (code, stderr)."""
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                            text=True, env=_ENV, start_new_session=True,
                            preexec_fn=preexec_fn)
    try:
        deadline = time.monotonic() + DEADLINE_S
        while not ready(proc.pid):
            assert time.monotonic() < deadline, "never ready to signal"
        if delay_s:
            time.sleep(delay_s)
    except BaseException:
        _kill(proc)
        raise
    return _stop(proc, sig)


def _wrong(cmd: list[str], delays_s) -> list[tuple]:
    """The runs stopped at ``delays_s`` whose outcome is neither the signal's line and
    code nor the command's normal end (exit 0, nothing on stderr)."""
    wrong = []
    for delay in delays_s:
        for sig in (signal.SIGTERM, signal.SIGINT):
            code, err = _signalled(cmd, sig, delay)
            if (code, err) != OUTCOME[sig] and (code, err) != (0, ""):
                wrong.append((sig.name, delay, code, err[-200:]))
    return wrong


def test_a_signal_from_the_first_moment_is_one_line(launcher):
    # Idle, the interpreter's start-up takes about 20 ms before acld's entry runs (60-70 ms
    # under load); pip's console script died silently or printed a traceback there.
    assert _wrong([str(launcher), *COMMAND], (0.0, 0.001, 0.003, 0.01, 0.03)) == []


@pytest.mark.slow
def test_a_signal_at_every_millisecond_of_the_first_100_is_one_line(launcher):
    # 0-100 ms in steps of 1 ms, both signals: 202 runs (measured with pip's script on 2
    # shared cores: 47 of 202 wrong, -15, -2 or a KeyboardInterrupt traceback).
    assert _wrong([str(launcher), *COMMAND], [i / 1000 for i in range(101)]) == []


def test_the_launcher_runs_the_same_command(launcher):
    # Output, exit codes and usage errors as through `python -m acld`.
    for args in (COMMAND, ["modes", "--bogus"], ["--help"]):
        ours = subprocess.run([str(launcher), *args], capture_output=True, text=True,
                              env=_ENV, timeout=DEADLINE_S)
        reference = subprocess.run([sys.executable, "-m", "acld", *args], capture_output=True,
                                   text=True, env=_ENV, timeout=DEADLINE_S)
        assert (ours.returncode, ours.stdout, ours.stderr) == \
            (reference.returncode, reference.stdout, reference.stderr), args
    assert ours.stdout.startswith("usage: acld ")


def _ignore_sigterm():
    signal.signal(signal.SIGTERM, signal.SIG_IGN)


@pytest.mark.parametrize("delay_s", [0.0, 0.2])
def test_an_inherited_ignore_is_overridden_as_before(launcher, delay_s):
    # acld catches both signals even where its caller ignored them (`trap '' TERM`, a
    # background job's SIGINT), as pip's script and `python -m acld` do once acld's entry
    # has run (the reference). With the launcher a SIGTERM during the start-up waits for
    # the handler too (Linux keeps a blocked signal pending although it is ignored).
    reference = _signalled([sys.executable, "-m", "acld", *COMMAND], signal.SIGTERM, 0.0,
                           preexec_fn=_ignore_sigterm, ready=_catches_sigterm)
    assert reference == OUTCOME[signal.SIGTERM]
    assert _signalled([str(launcher), *COMMAND], signal.SIGTERM, delay_s,
                      preexec_fn=_ignore_sigterm) == OUTCOME[signal.SIGTERM]


def _block_sigterm():
    signal.pthread_sigmask(signal.SIG_BLOCK, [signal.SIGTERM])


def _running(cmd: list[str], **kwargs) -> subprocess.Popen:
    return subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                            text=True, env=_ENV, start_new_session=True, **kwargs)


def _until(condition, what: str) -> None:
    deadline = time.monotonic() + DEADLINE_S
    while not condition():
        assert time.monotonic() < deadline, what
        time.sleep(0.01)


def _children(pid: int) -> list[int]:
    path = Path(f"/proc/{pid}/task/{pid}/children")
    return [int(c) for c in path.read_text().split()] if path.exists() else []


def _kill(proc: subprocess.Popen) -> None:
    if proc.poll() is None:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()


def _stop(proc: subprocess.Popen, sig: signal.Signals) -> tuple[int, str]:
    """Send ``sig``, wait for the end: (code, stderr); killed if it does not end."""
    try:
        proc.send_signal(sig)
        _, err = proc.communicate(timeout=DEADLINE_S)
    finally:
        _kill(proc)
    return proc.returncode, err


@pytest.mark.skipif(available_cores() < 2, reason="a pool of 2 workers needs 2 cores")
def test_the_workers_of_a_command_inherit_an_unblocked_mask(launcher):
    # tune's PSO forks 2 workers (acld.study.pool): in every thread of the command and of
    # each worker, neither signal may stay blocked, or a worker could not be stopped.
    proc = _running([str(launcher), "tune", "--paper", "structure1", "--method", "pso",
                     "--workers", "2", "--iterations", "1000"])
    stopping = _BITS[signal.SIGINT] | _BITS[signal.SIGTERM]
    try:
        _until(lambda: proc.poll() is not None or len(_children(proc.pid)) >= 2,
               "the pool never started")
        time.sleep(0.2)  # the workers past their start-up
        blocked = {(pid, task): _masks(pid, task)["SigBlk"] & stopping
                   for pid in [proc.pid, *_children(proc.pid)]
                   for task in map(int, os.listdir(f"/proc/{pid}/task"))}
    finally:
        code, err = _stop(proc, signal.SIGTERM)
    assert len(blocked) >= 3 and set(blocked.values()) == {0}, blocked
    assert (code, err) == OUTCOME[signal.SIGTERM]


def test_a_mask_the_caller_set_is_kept(launcher):
    # Only what the launcher blocked is unblocked: a SIGTERM the caller blocked stays
    # blocked in the command, as through `python -m acld` (the reference run); SIGINT is
    # unblocked in both and stops the run as usual.
    masks = {}
    for name, cmd in (("launcher", [str(launcher)]), ("python -m", [sys.executable, "-m",
                                                                    "acld"])):
        proc = _running([*cmd, "tune", "--paper", "structure1", "--method", "pso",
                         "--workers", "1", "--iterations", "1000"],
                        preexec_fn=_block_sigterm)
        try:
            # SIGTERM caught: acld's entry has run (Python itself catches SIGINT), and
            # 0.3 s later the command runs
            _until(lambda: proc.poll() is not None
                   or _masks(proc.pid)["SigCgt"] & _BITS[signal.SIGTERM], "no handler")
            time.sleep(0.3)
            masks[name] = _masks(proc.pid)["SigBlk"] & (_BITS[signal.SIGINT] |
                                                        _BITS[signal.SIGTERM])
        finally:
            outcome = _stop(proc, signal.SIGINT)
        assert outcome == OUTCOME[signal.SIGINT], name
    assert masks == {"launcher": _BITS[signal.SIGTERM], "python -m": _BITS[signal.SIGTERM]}


_ENTRY_MASK = """
import os, signal, sys
signal.pthread_sigmask(signal.SIG_BLOCK, [signal.SIGINT, signal.SIGTERM])
import acld._entry
print(sorted(int(s) for s in signal.pthread_sigmask(signal.SIG_BLOCK, [])),
      os.environ.get("ACLD_LAUNCHER_BLOCKED"))
"""


@pytest.mark.parametrize("named, still_blocked", [
    (None, [signal.SIGINT, signal.SIGTERM]),  # plain python: the mask as it was
    ("2,15", []), ("15", [signal.SIGINT]), ("", [signal.SIGINT, signal.SIGTERM]),
    ("x,1,9,15", [signal.SIGINT])])  # only SIGINT/SIGTERM are ever unblocked
def test_the_entry_unblocks_what_the_launcher_named(named, still_blocked):
    env = dict(_ENV)
    env.pop(_launcher.BLOCKED_VARIABLE, None)
    if named is not None:
        env[_launcher.BLOCKED_VARIABLE] = named
    done = subprocess.run([sys.executable, "-c", _ENTRY_MASK], capture_output=True,
                          text=True, env=env, timeout=DEADLINE_S)
    assert done.stderr == ""
    # the variable is gone from the command's environment: no child acts on it
    assert done.stdout == f"{sorted(int(s) for s in still_blocked)} None\n"


def test_a_launcher_is_built_once_and_replaces_a_script(tmp_path):
    path = tmp_path / "acld"
    path.write_text("#!/usr/bin/python\n")  # pip's console script, written again
    assert not _launcher.is_current(path, sys.executable)
    assert _launcher.build(path) is True and _launcher.is_current(path, sys.executable)
    assert _launcher.build(path) is False  # current: nothing compiled
    assert not _launcher.is_current(path, "/another/python")
    assert [p.name for p in tmp_path.iterdir()] == ["acld"]  # no temporary left


def test_a_compiler_failure_is_reported_and_leaves_nothing(tmp_path):
    with pytest.raises(RuntimeError, match="did not compile"):
        _launcher.build(tmp_path / "acld", compiler="false")
    assert list(tmp_path.iterdir()) == []


def test_a_missing_interpreter_is_one_line(tmp_path):
    path = tmp_path / "acld"
    _launcher.build(path, python=str(tmp_path / "no-python"))
    done = subprocess.run([str(path), "--version"], capture_output=True, text=True,
                          timeout=DEADLINE_S)
    # 127: the shell's code for a command that cannot be run
    assert done.returncode == 127 and done.stdout == ""
    assert done.stderr == (f"acld: error: cannot run the interpreter {tmp_path}/no-python "
                           "(No such file or directory); run `make install` again\n")


@pytest.mark.skipif(not os.environ.get("ACLD_TEST_INSTALLED_LAUNCHER"),
                    reason="set by `make test`, after `make install` built the launcher")
def test_make_install_put_the_launcher_in_place():
    assert _launcher.is_current(INSTALLED, sys.executable)
    assert _wrong([str(INSTALLED), *COMMAND], (0.0, 0.01)) == []
