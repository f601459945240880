"""Signals while a command runs: SIGTERM as an exception, workers forked safely."""

from __future__ import annotations

import os
import signal
import sys
import threading


class Terminated(BaseException):
    """SIGTERM, raised in the main thread as Ctrl-C raises :class:`KeyboardInterrupt`.

    A ``BaseException`` like ``KeyboardInterrupt``, so that ``except Exception`` does not
    swallow it and every ``finally`` block and context manager on the way out runs.
    """


class Signals:
    """While a command runs: SIGTERM raises :class:`Terminated` in the main thread, as
    SIGINT raises :class:`KeyboardInterrupt`, and worker processes forked meanwhile leave
    both signals to this process, which stops them in its cleanup.

    Three cases need care. A worker forked at the moment of a signal must not act on it:
    both signals are blocked across the fork and the child ignores SIGINT (and dies of
    SIGTERM) before it unblocks them. An exception raised by a signal handler while Python
    runs a callback whose exceptions it ignores (an at-fork hook, ``__del__``) would be
    lost: it is caught by :func:`sys.unraisablehook` and delivered again, a moment later
    and until the command ends (never inside the handling of another exception, the way
    out the command may already be on, and never after the command ended). And a second
    SIGTERM ends the process at once, as a stuck cleanup would otherwise need SIGKILL.

    Parameters
    ----------
    until_started : bool
        Until :meth:`start` is called, a signal ends the process at once with its line and
        exit code, as :mod:`acld._entry` does, instead of raising: the command line calls
        :meth:`start` as the first statement of the block that handles the exceptions,
        and one raised between the handlers' installation and that block would escape as
        a traceback (seen once in about 1700 runs signalled in their first 100 ms).
        Nothing needs cleaning up then: the command has not started.
    """

    active = False  # read at fork: are new children workers of a running command?
    #: Set when a command stopped by a signal has ended (its line printed, or about to be):
    #: a late signal then ends the process without a second line (``acld._entry``).
    stopped = False
    _SIGNALS = (signal.SIGINT, signal.SIGTERM)

    def __init__(self, until_started: bool = False):
        self._until_started = until_started

    def __enter__(self):
        self.started = not self._until_started
        self.terminating = self.interrupted = False
        self._redeliver = False
        self._closed = self._redelivering = False
        self._timer = None
        self._lock = threading.Lock()
        self._previous = None
        self._previous_hook = sys.unraisablehook
        if threading.current_thread() is threading.main_thread():
            self._previous = {s: signal.signal(s, self._handle) for s in self._SIGNALS}
            sys.unraisablehook = self._unraisable
            Signals.active = True
        return self

    def start(self) -> None:
        """The command's handling block is entered: from now on a signal raises there."""
        self.started = True

    def _handle(self, signum, frame):
        if self._closed:  # a redelivery made as the command ended: it has stopped anyway
            return
        if not self.started:
            os.write(2, b"acld: interrupted\n" if signum == signal.SIGINT else
                     b"acld: terminated\n")
            os._exit(128 + signum)
        if self._redelivering:
            self._redelivering = False
            if sys.exc_info()[1] is not None:
                # The main thread is handling an exception (on its way out, e.g. from a
                # pool the same signal broke): raised there, this one would replace it
                # and escape the command line's handler. Again a moment later.
                self._schedule(signum)
                return
        if signum == signal.SIGINT:
            self.interrupted = True
            raise KeyboardInterrupt
        if self.terminating and not self._redeliver:
            signal.signal(signum, signal.SIG_DFL)
            os.kill(os.getpid(), signum)
            return
        self.terminating, self._redeliver = True, False
        raise Terminated

    def _unraisable(self, unraisable):
        if isinstance(unraisable.exc_value, (Terminated, KeyboardInterrupt)):
            self._redeliver = isinstance(unraisable.exc_value, Terminated)
            signum = signal.SIGTERM if self._redeliver else signal.SIGINT
            # From another thread, a moment later: raised inside this hook, the exception
            # would be ignored again.
            self._schedule(signum)
            return
        self._previous_hook(unraisable)

    def _schedule(self, signum: int) -> None:
        with self._lock:
            if not self._closed:
                self._timer = threading.Timer(0.01, self._deliver, (signum,))
                self._timer.start()

    def _deliver(self, signum: int) -> None:
        with self._lock:
            if not self._closed:
                self._redelivering = True
                _interrupt_main(signum)

    def __exit__(self, *exc):
        # A redelivery still due when the command ends (e.g. its pool broke first, under
        # the same signal sent to the whole group, and the run is already on its way
        # out) is cancelled; one already made runs _handle here, before the handlers
        # are restored (the join's own bytecode handles it), and is ignored: otherwise
        # the entry module's handler would print the line a second time.
        # Both signals are blocked until the handlers are restored: one arriving now is
        # handled then, by the restored handler (acld._entry's: the line, the code),
        # instead of raising here, past the command's handling.
        mask = None
        if self._previous is not None:
            mask = signal.pthread_sigmask(signal.SIG_BLOCK, self._SIGNALS)
        with self._lock:
            self._closed = True
            timer = self._timer
        if timer is not None:
            timer.cancel()
            timer.join()
            for _ in range(2):  # (a backward jump: Python handles a pending signal here)
                pass
        # (A signal's exception passing through has had no line: acld._entry prints it.)
        passing = isinstance(exc[1], (Terminated, KeyboardInterrupt))
        if (self.terminating or self.interrupted) and not passing:
            Signals.stopped = True
        if self._previous is not None:
            for s, handler in self._previous.items():
                signal.signal(s, handler)
            sys.unraisablehook = self._previous_hook
            Signals.active = False
            signal.pthread_sigmask(signal.SIG_SETMASK, mask)
        return False

    # -- at fork (registered once for the process) --

    _mask_before_fork = None

    @classmethod
    def before_fork(cls) -> None:
        """At fork, in the parent: block both signals across the fork."""
        if cls.active:
            cls._mask_before_fork = signal.pthread_sigmask(signal.SIG_BLOCK, cls._SIGNALS)

    @classmethod
    def after_fork_in_parent(cls) -> None:
        """At fork, in the parent: restore the signal mask."""
        if cls._mask_before_fork is not None:
            mask, cls._mask_before_fork = cls._mask_before_fork, None
            signal.pthread_sigmask(signal.SIG_SETMASK, mask)

    @classmethod
    def after_fork_in_child(cls) -> None:
        """At fork, in a worker: leave SIGINT to the parent, die of SIGTERM."""
        if cls._mask_before_fork is not None:
            mask, cls._mask_before_fork = cls._mask_before_fork, None
            cls.active = False
            signal.signal(signal.SIGINT, signal.SIG_IGN)  # pending ones are discarded
            signal.signal(signal.SIGTERM, signal.SIG_DFL)
            signal.pthread_sigmask(signal.SIG_SETMASK, mask)


def _interrupt_main(signum: int) -> None:
    import _thread

    _thread.interrupt_main(signum)


os.register_at_fork(before=Signals.before_fork, after_in_parent=Signals.after_fork_in_parent,
                    after_in_child=Signals.after_fork_in_child)


def silence_stdout() -> None:
    """Point stdout at /dev/null, so that the interpreter's final flush of a closed pipe
    prints no second error."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        os.close(devnull)
    except (OSError, ValueError):  # stdout is not a file (e.g. captured in tests)
        pass
