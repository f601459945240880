"""The ``acld`` console script and ``python -m acld``: signals handled from the first
moment.

Until :func:`acld.cli.main.main` installs its handlers (:class:`acld.cli.signals.Signals`),
the interpreter would die of SIGTERM silently (-15) and print a ``KeyboardInterrupt``
traceback for Ctrl-C in the middle of an import. Nothing needs cleaning up that early
(no file written, no worker started), so here either signal ends the process at once with
the command line's own line and exit code: ``acld: interrupted`` (130),
``acld: terminated`` (143). This module imports nothing of acld's but the package itself.

The interpreter's own start-up, before this module runs, is covered by the ``acld``
command that ``make install`` puts in place (the launcher of :mod:`acld._launcher`, which
starts Python with both signals blocked); ``python -m acld`` and pip's console script
are not.
"""

import os
import signal
import sys


def _early(signum, frame):  # one write, then _exit
    # After a command stopped by a signal has printed its line (acld.cli.signals), a late
    # signal (another one sent to the group, a redelivery) only ends the process, with
    # the signal's code: one line in all.
    # (That module may be half imported, the signal arriving while it loads.)
    signals = getattr(sys.modules.get("acld.cli.signals"), "Signals", None)
    if not getattr(signals, "stopped", False):
        os.write(2, b"acld: interrupted\n" if signum == signal.SIGINT else
                 b"acld: terminated\n")
    else:  # (a Python handler, run between bytecodes: the command's output is kept)
        try:
            sys.stdout.flush()
        except (OSError, ValueError):
            pass
    os._exit(128 + signum)


for _signal in (signal.SIGINT, signal.SIGTERM):
    signal.signal(_signal, _early)

# The `acld` launcher (acld/_launcher.c, put in place by `make install`) starts the
# interpreter with both signals blocked, so that one sent during CPython's own start-up
# waits for the handlers above; it names the signals it blocked (not those the caller had
# blocked). Unblocked here, in the main thread before any other thread or process
# exists: a pending signal is handled now (its line and exit code), and every thread and
# worker inherits the unblocked mask. The variable goes, so that no child unblocks
# what its own parent blocked.
_blocked = {int(s) for s in os.environ.pop("ACLD_LAUNCHER_BLOCKED", "").split(",")
            if s.isdigit()} & {signal.SIGINT, signal.SIGTERM}
if _blocked:
    signal.pthread_sigmask(signal.SIG_UNBLOCK, _blocked)


def main() -> int:
    """Run the command line (:func:`acld.cli.main.main`).

    Returns
    -------
    int
        The exit code.
    """
    from acld.cli.main import main as run
    from acld.cli.signals import Signals, Terminated

    try:
        code = run()
    except (KeyboardInterrupt, Terminated) as exc:
        # Raised past the command's own handling, on its way out, before its handlers
        # gave way to the ones above again: the command has ended. Its line (unless it
        # printed one) and the signal's code, as those handlers would.
        signum = signal.SIGINT if isinstance(exc, KeyboardInterrupt) else signal.SIGTERM
        if not Signals.stopped:
            Signals.stopped = True
            os.write(2, b"acld: interrupted\n" if signum == signal.SIGINT else
                     b"acld: terminated\n")
        code = 128 + signum
    # CPython (3.8 on) remembers a KeyboardInterrupt that ended a string exec (e.g. a
    # dataclass's generated methods, while a module imports), even one the command then
    # caught and reported, and under `python -m` ends the process by SIGINT (-2) instead
    # of with the command's code. A string exec that ends normally clears that memory.
    exec("")  # noqa: S102
    return code
