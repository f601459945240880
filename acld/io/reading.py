"""Checked reading of untrusted input files: the checks every acld reader shares.

A reader names its limit and its error class; these functions then refuse, with one line
``"<path>: <rule>"``, before reading anything that could hang or exhaust memory:

- :func:`read_bytes` (and :func:`read_text`, :func:`decode_text` for UTF-8): a regular
  file (a folder, FIFO or device such as ``/dev/zero`` is refused without blocking: the
  file is opened non-blocking and checked with ``fstat``), not empty, at most ``limit``
  bytes;
- :func:`open_archive`, :func:`read_npz`: a ``.npz`` (zip) archive whose declared
  uncompressed sizes sum to at most ``limit`` (a zip bomb is refused from its directory),
  each ``.npy`` header checked (no object arrays, so no pickle; no more bytes declared
  than the member holds) before its data is read;
- :func:`parse_json`: strict JSON (no ``NaN``/``Infinity``), nesting and integer sizes that
  the decoder refuses (``RecursionError``, the 4300-digit integer limit) reported as rules.

No heavy imports: NumPy only.
"""

from __future__ import annotations

import json
import math
import os
import stat
import sys
import zipfile
import zlib
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from acld.errors import AcldError, ConfigError

_NPY_MAGIC = b"\x93NUMPY"


def fail(error: type[AcldError], path: Path, rule: str):
    """Raise ``error("<path>: <rule>")``.

    Parameters
    ----------
    error : type
        A subclass of :class:`~acld.errors.AcldError`; a
        :class:`~acld.errors.ConfigError` (an input named by the configuration, e.g. a
        materials file or a modulus table) gets the path as its key.
    path : pathlib.Path
    rule : str
    """
    if issubclass(error, ConfigError):
        raise error(str(path), rule)
    raise error(f"{path}: {rule}")


def _open_regular(path: Path, limit: int, error, what: str, allow_empty: bool = False):
    """An open binary file object, after checking what ``path`` is (no blocking open)."""
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK)
    except FileNotFoundError:
        fail(error, path, "file not found")
    except IsADirectoryError:
        fail(error, path, f"is a folder, not {what}")
    except OSError as exc:
        fail(error, path, f"cannot read ({exc.strerror or exc})")
    try:
        info = os.fstat(fd)
        if stat.S_ISDIR(info.st_mode):
            fail(error, path, f"is a folder, not {what}")
        if not stat.S_ISREG(info.st_mode):
            fail(error, path, "not a regular file (a device or pipe?)")
        if info.st_size == 0 and not allow_empty:
            fail(error, path, f"empty file, not {what}")
        if info.st_size > limit:
            fail(error, path, f"file of {info.st_size} bytes exceeds the {limit} byte limit")
        os.set_blocking(fd, True)
        return os.fdopen(fd, "rb")
    except BaseException:
        os.close(fd)
        raise


def read_bytes(path: str | Path, limit: int, error: type[AcldError], what: str,
               allow_empty: bool = False) -> bytes:
    """The contents of a regular file of at most ``limit`` bytes.

    Parameters
    ----------
    path : str or pathlib.Path
    limit : int
        Largest size read (bytes).
    error : type
        The :class:`~acld.errors.AcldError` subclass raised.
    what : str
        What the file should be, for messages (e.g. ``"a weights file"``).
    allow_empty : bool
        Accept an empty file (else it is refused).

    Returns
    -------
    bytes

    Raises
    ------
    AcldError
        Of class ``error``, for a missing, unreadable, empty or oversized file or one that
        is not a regular file.
    """
    path = Path(path)
    with _open_regular(path, limit, error, what, allow_empty) as f:
        try:
            data = f.read(limit + 1)
        except OSError as exc:
            fail(error, path, f"cannot read ({exc.strerror or exc})")
    if len(data) > limit:  # grew after the check
        fail(error, path, f"file exceeds the {limit} byte limit")
    return data


def read_text(path: str | Path, limit: int, error: type[AcldError], what: str,
              allow_empty: bool = False, encoding: str = "utf-8") -> str:
    """:func:`read_bytes` decoded as UTF-8.

    Parameters
    ----------
    path, limit, error, what, allow_empty
        As for :func:`read_bytes` (an empty file allowed reads as ``""``).
    encoding : {"utf-8", "utf-8-sig"}
        ``"utf-8-sig"`` also accepts (and drops) a byte order mark, as spreadsheet
        programs write before a CSV.

    Returns
    -------
    str
    """
    return decode_text(read_bytes(path, limit, error, what, allow_empty), path, error,
                       encoding)


def decode_text(data: bytes, path: str | Path, error: type[AcldError],
                encoding: str = "utf-8") -> str:
    """``data`` (read from ``path``) decoded, else ``error`` naming the first bad byte.

    Parameters
    ----------
    data : bytes
    path : str or pathlib.Path
        For messages.
    error : type
        The :class:`~acld.errors.AcldError` subclass raised.
    encoding : {"utf-8", "utf-8-sig"}
        See :func:`read_text`.

    Returns
    -------
    str
    """
    try:
        return data.decode(encoding)
    except UnicodeDecodeError as exc:
        fail(error, Path(path), f"not UTF-8 text (byte {exc.start})")


def _no_constant(name: str):
    raise ValueError(f"{name} is not a number JSON allows")


def parse_json(text: str, path: str | Path, error: type[AcldError]):
    """Strict JSON: ``NaN``, ``Infinity``, too deep nesting or too long integers refused.

    Parameters
    ----------
    text : str
    path : str or pathlib.Path
        For messages.
    error : type
        The :class:`~acld.errors.AcldError` subclass raised.

    Returns
    -------
    object
    """
    try:
        return json.loads(text, parse_constant=_no_constant)
    except RecursionError:
        fail(error, Path(path), "not valid JSON (nested too deeply)")
    except ValueError as exc:  # JSONDecodeError, a constant, an over-long integer
        if "integer string conversion" in str(exc):
            fail(error, Path(path), f"not valid JSON (an integer of more than "
                                    f"{sys.get_int_max_str_digits()} digits)")
        fail(error, Path(path), f"not valid JSON ({' '.join(str(exc).split())[:100]})")


@contextmanager
def open_archive(path: str | Path, limit: int, error: type[AcldError], what: str):
    """An ``.npz`` archive, after checking the file and the archive's declared sizes.

    A context manager: the archive and its file are closed on leaving it.

    Parameters
    ----------
    path : str or pathlib.Path
    limit : int
        Largest file size and largest total uncompressed size (bytes).
    error : type
        The :class:`~acld.errors.AcldError` subclass raised.
    what : str
        What the file should be, for messages (e.g. ``"an .npz model"``).

    Yields
    ------
    zipfile.ZipFile
    """
    path = Path(path)
    with _open_regular(path, limit, error, what) as f:
        try:
            if f.read(len(_NPY_MAGIC)) == _NPY_MAGIC:
                fail(error, path, f"a single .npy array, not {what}")
            f.seek(0)
            archive = zipfile.ZipFile(f)
        except zipfile.BadZipFile as exc:
            fail(error, path, f"not a readable .npz (zip) archive ({exc})")
        except OSError as exc:
            fail(error, path, f"cannot read ({exc.strerror or exc})")
        with archive:
            declared = sum(member.file_size for member in archive.infolist())
            if declared > limit:
                fail(error, path, f"archive declares {declared} bytes uncompressed, over "
                                  f"the {limit} byte limit")
            yield archive


def _read_member(path: Path, archive: zipfile.ZipFile, key: str, error) -> np.ndarray:
    """One array, its header checked (no objects, size within the member) before reading."""
    info = archive.getinfo(f"{key}.npy")
    with archive.open(info) as f:
        version = np.lib.format.read_magic(f)
        if version == (1, 0):
            shape, fortran, dtype = np.lib.format.read_array_header_1_0(f)
        elif version == (2, 0):
            shape, fortran, dtype = np.lib.format.read_array_header_2_0(f)
        else:
            fail(error, path, f"{key}: unsupported .npy version {version}")
    if dtype.hasobject:
        fail(error, path, f"{key}: object arrays are not allowed (got dtype {dtype})")
    nbytes = math.prod(shape) * dtype.itemsize
    if nbytes > info.file_size:
        fail(error, path, f"{key}: header declares {nbytes} bytes, the member holds "
                          f"{info.file_size}")
    with archive.open(info) as f:
        return np.lib.format.read_array(f, allow_pickle=False)


def read_npz(path: str | Path, keys, limit: int, error: type[AcldError], what: str,
             optional=()) -> dict[str, np.ndarray]:
    """The arrays ``keys`` (and those of ``optional`` present) of a checked ``.npz``.

    Parameters
    ----------
    path : str or pathlib.Path
    keys : sequence of str
        Arrays that must be present.
    limit : int
        See :func:`open_archive`.
    error : type
        The :class:`~acld.errors.AcldError` subclass raised.
    what : str
        What the file should be, e.g. ``"an acld model"`` (``"not <what> (missing ...)"``).
    optional : sequence of str
        Arrays read where present.

    Returns
    -------
    dict
        Name to array; object arrays are refused, so nothing is unpickled.
    """
    path = Path(path)
    with open_archive(path, limit, error, f"an .npz file ({what})") as archive:
        names = {name[:-4] for name in archive.namelist() if name.endswith(".npy")}
        missing = sorted(set(keys) - names)
        if missing:
            fail(error, path, f"not {what} (missing {', '.join(missing)})")
        wanted = list(keys) + [k for k in optional if k in names]
        try:
            return {key: _read_member(path, archive, key, error) for key in wanted}
        except AcldError:
            raise
        except (zipfile.BadZipFile, EOFError, zlib.error, ValueError, OSError) as exc:
            fail(error, path, f"truncated or corrupt archive ({type(exc).__name__}: {exc})")
        except NotImplementedError as exc:  # e.g. an unknown compression method
            fail(error, path, f"unreadable archive member ({exc})")
        except RuntimeError:  # what zipfile raises for an encrypted member
            fail(error, path, "encrypted archive member (acld never writes one)")


def _numeric_array(path: Path, key: str, value: np.ndarray, shape: tuple, error,
                   kinds: str, noun: str, dtype) -> np.ndarray:
    """``value`` of a dtype kind in ``kinds`` and of ``shape``, as finite ``dtype``."""
    if value.dtype.kind not in kinds:
        fail(error, path, f"{key}: must be {noun} (got dtype {value.dtype})")
    if value.shape != tuple(shape):
        fail(error, path, f"{key}: must have shape {tuple(shape)} (got {value.shape})")
    value = value.astype(dtype)
    if not np.all(np.isfinite(value)):
        fail(error, path, f"{key}: must be finite (has NaN or inf)")
    return value


def real_array(path: Path, key: str, value: np.ndarray, shape: tuple,
               error: type[AcldError]) -> np.ndarray:
    """``value`` as finite float64 of ``shape``, else ``error``.

    Parameters
    ----------
    path : pathlib.Path
    key : str
        The array's name, for messages.
    value : numpy.ndarray
    shape : tuple of int
    error : type
        The :class:`~acld.errors.AcldError` subclass raised.

    Returns
    -------
    numpy.ndarray
    """
    return _numeric_array(path, key, value, shape, error, "fiu", "real numbers", np.float64)


def complex_array(path: Path, key: str, value: np.ndarray, shape: tuple,
                  error: type[AcldError]) -> np.ndarray:
    """``value`` as finite complex128 of ``shape`` (real or complex input), else ``error``.

    Parameters
    ----------
    path, key, value, shape, error
        As for :func:`real_array`.

    Returns
    -------
    numpy.ndarray
    """
    return _numeric_array(path, key, value, shape, error, "fiuc", "numbers", np.complex128)


def text_scalar(path: Path, key: str, value: np.ndarray, error: type[AcldError]) -> str:
    """A 0-d string array as ``str``, else ``error``.

    Parameters
    ----------
    path : pathlib.Path
    key : str
    value : numpy.ndarray
    error : type
        The :class:`~acld.errors.AcldError` subclass raised.

    Returns
    -------
    str
    """
    if value.dtype.kind != "U" or value.shape != ():
        fail(error, path, f"{key}: must be one string (got dtype {value.dtype}, "
                          f"shape {value.shape})")
    return str(value)
