"""Build the ``acld`` launcher (``acld/_launcher.c``) for this interpreter.

``make install`` runs ``python -m acld._launcher``, which puts the launcher in place of
pip's console script (``bin/acld``): the same command, started with SIGINT and SIGTERM
blocked until :mod:`acld._entry` has installed its handlers, so that a signal during
CPython's own start-up gets the command line's one line and exit code (130, 143) instead
of a silent death or a ``KeyboardInterrupt`` traceback. It runs the interpreter it was
built by (``sys.executable``, written into it, as pip writes it into the script's
shebang). A plain ``pip install`` keeps pip's script (a wheel cannot know the interpreter
that will run it); ``python -m acld._launcher`` adds the launcher afterwards.

The build is skipped when the file in place is already the launcher of the same source
for the same interpreter (a signature built into it), so ``make install`` can run it
every time: after a ``pip install`` has written the script again, it is replaced.
Only the standard library is used; the C compiler is ``$CC``, else ``gcc``.
"""

from __future__ import annotations

import hashlib
import os
import shlex
import subprocess
import sys
import sysconfig
import tempfile
from pathlib import Path

SOURCE = Path(__file__).with_name("_launcher.c")
#: The variable the launcher names the signals it blocked in (read by acld._entry).
BLOCKED_VARIABLE = "ACLD_LAUNCHER_BLOCKED"
_FLAGS = ("-O2", "-std=c99", "-D_POSIX_C_SOURCE=200809L", "-Wall")


def _c_string(text: str) -> str:
    """``text`` as a C string literal: every byte an octal escape (any path is safe)."""
    return '"' + "".join(f"\\{b:03o}" for b in os.fsencode(text)) + '"'


def mark(python: str) -> str:
    """The signature of a launcher of the current source for ``python`` (hex SHA-256).

    Parameters
    ----------
    python : str
        The interpreter the launcher runs.

    Returns
    -------
    str
    """
    digest = hashlib.sha256(SOURCE.read_bytes())
    digest.update(b"\0" + os.fsencode(python) + b"\0" + " ".join(_FLAGS).encode())
    return digest.hexdigest()


def is_current(path: str | Path, python: str) -> bool:
    """Whether ``path`` is the launcher of the current source for ``python``.

    Parameters
    ----------
    path : str or pathlib.Path
    python : str

    Returns
    -------
    bool
    """
    try:
        data = Path(path).read_bytes()
    except OSError:
        return False
    return f"acld-launcher:{mark(python)}".encode() in data


def build(output: str | Path, python: str | None = None, compiler: str | None = None) -> bool:
    """Compile the launcher into ``output`` (replaced atomically) unless it is current.

    Parameters
    ----------
    output : str or pathlib.Path
        Where the launcher goes (``bin/acld``).
    python : str, optional
        The interpreter it runs (default: this one, ``sys.executable``, unresolved so that
        a virtual environment's ``python`` stays that environment's).
    compiler : str, optional
        The C compiler command (default ``$CC``, else ``gcc``).

    Returns
    -------
    bool
        ``True`` if it was compiled, ``False`` if the file in place was current.

    Raises
    ------
    RuntimeError
        If the compiler fails, with its message.
    """
    python = os.path.abspath(python or sys.executable)
    output = Path(output)
    if is_current(output, python):
        return False
    command = shlex.split(compiler or os.environ.get("CC") or "gcc")
    fd, temporary = tempfile.mkstemp(prefix=f".{output.name}.", suffix=".tmp",
                                     dir=output.parent)
    os.close(fd)
    try:
        done = subprocess.run([*command, *_FLAGS, f"-DACLD_PYTHON={_c_string(python)}",
                               f"-DACLD_LAUNCHER_MARK={_c_string(mark(python))}",
                               "-o", temporary, str(SOURCE)],
                              capture_output=True, text=True, check=False)
        if done.returncode != 0:
            raise RuntimeError(f"the acld launcher did not compile ({' '.join(command)}): "
                               f"{done.stderr.strip() or done.returncode}")
        os.chmod(temporary, 0o755)
        os.replace(temporary, output)
    except BaseException:
        Path(temporary).unlink(missing_ok=True)
        raise
    return True


def main(argv: list[str] | None = None) -> int:
    """``python -m acld._launcher [OUTPUT]``: build the launcher (default: ``acld`` in
    this interpreter's scripts folder).

    Parameters
    ----------
    argv : list of str, optional
        The arguments (default ``sys.argv[1:]``).

    Returns
    -------
    int
        0, or 1 if the compiler failed (its message on stderr).
    """
    argv = sys.argv[1:] if argv is None else argv
    output = Path(argv[0]) if argv else Path(sysconfig.get_path("scripts")) / "acld"
    try:
        if build(output):
            print(f"acld launcher: built {output} (runs {os.path.abspath(sys.executable)})")
    except (RuntimeError, OSError) as exc:
        print(f"acld launcher: error: {exc}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
