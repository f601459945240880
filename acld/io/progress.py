"""Progress of long work: one bar with an ETA on stderr when it is a terminal.

The one progress bar of every long command (``tune``'s swarm and CasADi budget,
``sweep``'s points on local workers or a Dask cluster, ``optimise``'s generations,
``fit-ghm``'s starts, ``reproduce``'s stages). ``Progress`` wraps `tqdm
<https://tqdm.github.io>`_ (elapsed time, rate and ETA, redrawn at most ten times a
second) behind three calls, so that every long command draws the same bar and a test can
drive it: ``update(n)``, ``set(done)`` and ``close()`` (or use it as a context manager).
Nothing is drawn when stderr is not a terminal (a pipe, a file, a CI log) or when
``enabled`` is false (``--quiet``, ``--json``): the bar never reaches output that a
program reads. tqdm is imported only when a bar is drawn.
"""

from __future__ import annotations

import sys


class Progress:
    """A progress bar of ``total`` steps with an ETA, or nothing.

    Parameters
    ----------
    total : int or None
        Steps expected (``None``: unknown; a counter with a rate and no ETA).
    label : str
        Shown before the bar.
    enabled : bool
        ``False`` draws nothing (``--quiet``).
    unit : str
        Name of one step (``"design"``, ``"point"``, ...).
    stream : file, optional
        Where to draw (default ``sys.stderr``); drawn only if it is a terminal.
    initial : int
        Steps already done when the bar starts (not counted in the rate or the ETA).
    """

    def __init__(self, total: int | None, label: str = "", enabled: bool = True,
                 unit: str = "it", stream=None, initial: int = 0):
        self.stream = sys.stderr if stream is None else stream
        self.total, self.done = total, initial
        self._bar = None
        if enabled and _is_terminal(self.stream) and (total is None or total > 0):
            from tqdm import tqdm

            # initial: steps done before this run (a resumed sweep's rows), so that the
            # rate and the ETA count only the work done now.
            self._bar = tqdm(total=total, desc=label or None, unit=unit, file=self.stream,
                             leave=False, mininterval=0.1, initial=initial)

    @property
    def drawn(self) -> bool:
        """Whether a bar is being drawn."""
        return self._bar is not None

    def update(self, count: int = 1, **status) -> None:
        """Advance by ``count`` steps.

        Parameters
        ----------
        count : int
            Steps done since the last call.
        **status
            Shown after the bar (e.g. ``best=0.12``).
        """
        self.done += count
        if self._bar is not None:
            if status:
                self._bar.set_postfix(status, refresh=False)
            self._bar.update(count)

    def set(self, done: int, **status) -> None:
        """Move to ``done`` steps in all.

        Parameters
        ----------
        done : int
            Steps done so far.
        **status
            Shown after the bar.
        """
        self.update(max(0, done - self.done), **status)

    def close(self) -> None:
        """Remove the bar (the terminal line is cleared)."""
        if self._bar is not None:
            self._bar.close()
            self._bar = None

    def __enter__(self) -> "Progress":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _is_terminal(stream) -> bool:
    try:
        return bool(stream.isatty())
    except (AttributeError, ValueError):  # no isatty, or a closed stream
        return False
