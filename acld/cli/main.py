"""The ``acld`` command line.

Conventions, the same for every command:

- Parse first, import what the command needs: :func:`main` builds the arguments of the
  selected command only, so ``acld --help`` and ``acld --version`` import no NumPy/SciPy.
- Every option's help gives its unit, and its default (read from the library's own
  definitions, never restated here).
- Every argument and output path is checked before any work (:func:`acld.cli.checks.check_arguments`).
- Every :class:`acld.errors.AcldError` and every usage error is one line on stderr,
  ``acld: error: ...``, exit code 2. Ctrl-C exits 130 and SIGTERM 143, each with one line,
  after the same cleanup (``finally`` blocks, worker pools, temporary folders): SIGTERM is
  raised as :class:`Terminated`. A closed stdout (``acld ... | head``) is quiet.
- JSON output is strict (:func:`acld.io.files.dumps_json`: ``null`` for inf/nan).
- The output flag is ``--output`` everywhere (``--out`` is accepted too).
- One BLAS thread per process unless ``--threads N`` (:mod:`acld.cli.threads`), set
  before NumPy loads so that every worker inherits it.

One module per command (``acld/cli/modes.py``, ...), registered in
:mod:`acld.cli.commands`; shared options in :mod:`acld.cli.options`, the checks before
any work in :mod:`acld.cli.checks`, signals in :mod:`acld.cli.signals`.
"""

from __future__ import annotations

import argparse
import sys

from acld.cli.checks import check_arguments
from acld.cli.commands import COMMANDS
from acld.cli.options import EXIT_INTERRUPTED, EXIT_TERMINATED, EXIT_USAGE, HelpFormatter, Parser
from acld.cli.signals import Signals, Terminated, silence_stdout
from acld.cli.threads import blas_threads, threads_argument
from acld.errors import AcldError


def build_parser(commands=None) -> argparse.ArgumentParser:
    """The argument parser of ``acld``.

    Parameters
    ----------
    commands : collection of str, optional
        The commands whose arguments are built (each imports what its defaults come
        from); the others are listed but empty. Default: all.

    Returns
    -------
    argparse.ArgumentParser
    """
    from acld import __version__

    parser = Parser(prog="acld", description="ACLD cantilever beam models.",
                     formatter_class=HelpFormatter)
    parser.add_argument("--version", action="version", version=f"acld {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND",
                                parser_class=Parser)
    for name, (help_text, add_arguments, run) in COMMANDS.items():
        p = sub.add_parser(name, help=help_text, description=help_text,
                           formatter_class=HelpFormatter)
        if commands is None or name in commands:
            add_arguments(p)
            threads_argument(p)
            p.set_defaults(run=run)
    return parser


def _command_named(argv: list[str]) -> str | None:
    """The command of a command line: its first word that is not an option."""
    for word in argv:
        if not word.startswith("-"):
            return word if word in COMMANDS else None
    return None


class StdoutError(Exception):
    """Writing the output to stdout failed (a full disk or device, an I/O error)."""


class _GuardedStdout:
    """stdout, with a failed write raised as :class:`StdoutError` (a closed pipe stays a
    :class:`BrokenPipeError`, which ends a command quietly)."""

    def __init__(self, stream):
        self._stream = stream

    def _guard(self, method, *args):
        try:
            return method(*args)
        except BrokenPipeError:
            raise
        except OSError as exc:
            raise StdoutError(f"cannot write the output to stdout "
                              f"({exc.strerror or exc})") from None

    def write(self, text):
        return self._guard(self._stream.write, text)

    def flush(self):
        return self._guard(self._stream.flush)

    def __getattr__(self, name):
        return getattr(self._stream, name)


def _stopped(code: int) -> int:
    """The line of a command stopped by a signal, and its exit code. Marked first
    (``Signals.stopped``), so that neither acld._entry's handler nor its ``main`` prints a
    second line for a signal that comes on the way out."""
    Signals.stopped = True
    print("acld: terminated" if code == EXIT_TERMINATED else "acld: interrupted",
          file=sys.stderr)
    return code


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``acld`` console script and ``python -m acld``.

    Parameters
    ----------
    argv : list of str, optional
        The arguments (default: ``sys.argv[1:]``).

    Returns
    -------
    int
        The exit code: 0, 2 (an error, one line on stderr), 130 (Ctrl-C) or 143 (SIGTERM).
    """
    argv = sys.argv[1:] if argv is None else list(argv)
    # Before anything loads NumPy: one BLAS thread, inherited by every worker.
    with blas_threads(argv), Signals(until_started=True) as signals:
        try:
            signals.start()  # first: a signal raises inside this block from here on
            try:
                command = _command_named(argv)
                args = build_parser([command] if command else ()).parse_args(argv)
            except SystemExit as exc:  # argparse: usage errors (2), --help and --version (0)
                return int(exc.code or 0)
            check_arguments(args)
            stdout, sys.stdout = sys.stdout, _GuardedStdout(sys.stdout)
            try:
                code = args.run(args)
                sys.stdout.flush()  # a closed pipe shows here, not at the interpreter's exit
            finally:
                sys.stdout = stdout
        except BrokenPipeError:  # e.g. `acld modes ... | head`
            silence_stdout()
            return 0
        except StdoutError as exc:  # e.g. `acld modes ... > /dev/full`
            silence_stdout()
            print(f"acld: error: {exc}", file=sys.stderr)
            return EXIT_USAGE
        except BaseException as exc:
            # After a signal, any way out is the signal's (e.g. a worker pool broken by
            # the same signal sent to the whole process group).
            if signals.terminating or isinstance(exc, Terminated):
                return _stopped(EXIT_TERMINATED)
            if signals.interrupted or isinstance(exc, KeyboardInterrupt):
                return _stopped(EXIT_INTERRUPTED)
            if isinstance(exc, AcldError):
                print(f"acld: error: {exc}", file=sys.stderr)
                return EXIT_USAGE
            raise
        if signals.terminating:  # the command finished although asked to stop
            return _stopped(EXIT_TERMINATED)
        if signals.interrupted:
            return _stopped(EXIT_INTERRUPTED)
        return code


if __name__ == "__main__":
    sys.exit(main())
