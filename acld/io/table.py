"""Sweep tables (``acld sweep --output table.csv``): the CSV store's one reader and writer.

A table is UTF-8 CSV with ``\\n`` line ends: a header row, then one row per point, the last
column the point key (:func:`acld.study.point.point_key`). Rows are appended (and fsynced)
as points finish, so a killed run leaves whole rows and at most one line cut short; the
finished table is rewritten atomically in grid order. Which columns a sweep writes is the
sweep's (:func:`acld.study.sweep.columns`); this module stores and reads strings.

:func:`read_table` (a resume) and :func:`complete_rows` (also ``acld plot``'s reader,
:func:`acld.study.table_plot.read_sweep_table`) treat an existing file as untrusted: a regular file (a FIFO or device
is refused without blocking), at most :data:`MAX_TABLE_BYTES`, UTF-8, and the header this
sweep writes; otherwise one line, :class:`~acld.errors.TableFileError`, and the file is
left as it was.
"""

from __future__ import annotations

import csv
import io
import os
from contextlib import contextmanager
from pathlib import Path

from acld.errors import ConfigError, InputFileError, OutputError, TableFileError
from acld.io.files import write_atomic
from acld.io.reading import fail, read_text

#: Largest table read back for a resume (bytes): a million points of about 200 bytes.
MAX_TABLE_BYTES = 512 * 2**20


def csv_line(row) -> bytes:
    """One CSV line (UTF-8, ``\\n``) of ``row``.

    Parameters
    ----------
    row : sequence of str
    """
    buffer = io.StringIO()
    csv.writer(buffer, lineterminator="\n").writerow(row)
    return buffer.getvalue().encode("utf-8")


def read_table(path: str | Path, header: list[str], option: str = "--output") -> dict:
    """The complete rows of an existing sweep table, by point key (the last column).

    A last line cut short (a run killed while writing) is ignored.

    Parameters
    ----------
    path : str or pathlib.Path
    header : list of str
        The columns this sweep writes.
    option : str
        Name for messages.

    Returns
    -------
    dict
        ``{point key: row}`` (rows as lists of strings); empty when the file is absent or
        empty.

    Raises
    ------
    TableFileError
        If the file is not a regular file, too large, not UTF-8, or holds another table
        (other columns): it is not overwritten.
    """
    path = Path(path)
    if not os.path.lexists(path):
        return {}
    try:
        rows = complete_rows(path, TableFileError)
    except TableFileError as exc:
        raise TableFileError(f"{option}: {exc}; it is left as it is") from None
    if rows is None:
        return {}
    if not rows or rows[0] != header:
        raise TableFileError(f"{option}: {path} exists and is not this sweep's table (its "
                             f"columns differ); remove it or choose another file")
    return {row[-1]: row for row in rows[1:] if len(row) == len(header)}


def complete_rows(path: str | Path, error: type[InputFileError | ConfigError],
                  limit: int = MAX_TABLE_BYTES, last_line: bool = False
                  ) -> list[list[str]] | None:
    """The rows of a table file up to its last complete line, the file checked as
    untrusted (:mod:`acld.io.reading`).

    Parameters
    ----------
    path : str or pathlib.Path
    error : type
        The :class:`~acld.errors.AcldError` subclass raised.
    limit : int
        Largest file read (bytes).
    last_line : bool
        Keep a last line without a line end (a table edited by hand; its caller checks
        its length), rather than drop it as a row cut short by a killed run.

    Returns
    -------
    list of list of str or None
        ``None`` for an empty file.

    Raises
    ------
    AcldError
        Of class ``error``: a missing, special or too large file, not UTF-8, not CSV.
    """
    text = read_text(path, limit, error, "a sweep table", allow_empty=True)
    if not text:
        return None
    try:
        return list(csv.reader(io.StringIO(text if last_line else
                                           text[:text.rfind("\n") + 1])))
    except csv.Error as exc:
        fail(error, Path(path), f"is not a CSV table ({exc})")


@contextmanager
def open_for_append(path: str | Path, header: list[str]):
    """The table open for appending rows: created with its header, or with a last line
    cut short by a killed run removed. Read it with :func:`read_table` first.

    Parameters
    ----------
    path : str or pathlib.Path
    header : list of str

    Yields
    ------
    file
        Binary and unbuffered, positioned at the end; add rows with :func:`append_row`.
    """
    path = Path(path)
    if not path.exists() or path.stat().st_size == 0:
        try:
            with open(path, "wb") as f:
                f.write(csv_line(header))
                f.flush()
                os.fsync(f.fileno())
        except OSError as exc:
            path.unlink(missing_ok=True)
            raise OutputError(f"--output: cannot write {path} ({exc.strerror or exc})") \
                from None
    # Unbuffered: append_row sees each short write and can cut a failed row back.
    with open(path, "r+b", buffering=0) as f:
        data = f.read()
        f.truncate(data.rfind(b"\n") + 1)
        f.seek(0, os.SEEK_END)
        yield f


def append_row(table, path: str | Path, row) -> None:
    """Append one row to a table opened by :func:`open_for_append`, whole or not at all.

    A write that fails (a full disk, a file size limit: ``ulimit -f``) is cut back to the
    last complete row, so a rerun resumes.

    Parameters
    ----------
    table : file
        From :func:`open_for_append`.
    path : str or pathlib.Path
        The table's path, for the message.
    row : sequence of str

    Raises
    ------
    OutputError
        If the row cannot be written (one line; the finished rows are kept).
    """
    end = table.tell()
    data = csv_line(row)
    try:
        while data:  # the table is unbuffered: a short write is retried, a failure raised
            data = data[table.write(data):]
        os.fsync(table.fileno())
    except OSError as exc:
        try:
            table.truncate(end)
        except OSError:
            pass  # open_for_append drops a cut line on the next run anyway
        raise OutputError(f"--output: cannot write {path} ({exc.strerror or exc}); the "
                          f"finished rows are kept, rerun the same command to compute the "
                          f"rest") from None


def write_table(path: str | Path, header: list[str], rows, option: str = "--output") -> Path:
    """Write the whole table atomically (the header, then ``rows`` in order).

    Parameters
    ----------
    path : str or pathlib.Path
    header : list of str
    rows : sequence of sequence of str
    option : str
        Name for messages.

    Returns
    -------
    pathlib.Path
    """
    return write_atomic(path, lambda f: f.write(b"".join(map(csv_line, [header, *rows]))),
                        option)
