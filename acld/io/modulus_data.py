"""Measured complex modulus tables (CSV): the one reader of ``acld fit-ghm``, of
``[patches.viscoelastic] data`` files (fitted on load by :mod:`acld.io.fit_cache`) and of
:func:`acld.study.ghm_fit.read_modulus_csv`.

A table has a ``frequency_hz`` column, an optional ``temperature_c`` column (data measured
at several temperatures, fitted as a master curve by :mod:`acld.study.master_curve`), and
one modulus description:

- shear: ``storage_modulus_pa`` and ``loss_modulus_pa`` or ``loss_factor``;
- extension: ``youngs_storage_modulus_pa`` and ``youngs_loss_modulus_pa`` or
  ``loss_factor``, converted to shear with the layer's (real, frequency-independent)
  ``poisson_ratio``: ``G* = E* / (2 (1 + nu))`` (the loss factor is unchanged).

The file is untrusted: the shared checks of :mod:`acld.io.reading` (a regular file, its
size before reading), then every header, value and order; errors are one line naming the
file, the line and the column.
"""

from __future__ import annotations

import csv
import hashlib
import io
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from acld.errors import ConfigError
from acld.io.reading import decode_text, read_bytes

#: Largest CSV file read (bytes): measured modulus tables are a few kB.
MAX_CSV_BYTES = 8 * 1024 * 1024
FREQUENCY = "frequency_hz"
TEMPERATURE = "temperature_c"
LOSS_FACTOR = "loss_factor"
#: (storage column, loss modulus column) of each description.
SHEAR = ("storage_modulus_pa", "loss_modulus_pa")
EXTENSION = ("youngs_storage_modulus_pa", "youngs_loss_modulus_pa")


@dataclass(frozen=True)
class ModulusData:
    """Measured complex shear modulus ``G* = G' + i G''`` at increasing frequencies (one
    temperature): what :func:`acld.study.ghm_fit.fit_ghm` fits.

    Parameters
    ----------
    frequency_hz : numpy.ndarray
        Frequencies (Hz), positive and strictly increasing.
    storage_pa : numpy.ndarray
        Storage modulus ``G'`` (Pa), positive.
    loss_pa : numpy.ndarray
        Loss modulus ``G''`` (Pa), positive.
    """

    frequency_hz: np.ndarray
    storage_pa: np.ndarray
    loss_pa: np.ndarray

    @property
    def loss_factor(self) -> np.ndarray:
        """Loss factor ``G'' / G'`` (-)."""
        return self.loss_pa / self.storage_pa


@dataclass(frozen=True)
class ModulusTable:
    """A measured shear modulus table.

    Attributes
    ----------
    path : str
        The file.
    sha256 : str
        Hash of its bytes.
    frequency_hz, storage_pa, loss_pa : numpy.ndarray
        Frequency (Hz), shear storage and loss modulus (Pa), row by row.
    temperature_c : numpy.ndarray or None
        Temperature of each row (degC); ``None``: one temperature, not given.
    """

    path: str
    sha256: str
    frequency_hz: np.ndarray
    storage_pa: np.ndarray
    loss_pa: np.ndarray
    temperature_c: np.ndarray | None = None

    @property
    def temperatures(self) -> tuple[float, ...]:
        """The distinct temperatures (degC), increasing; empty where not given."""
        if self.temperature_c is None:
            return ()
        return tuple(float(t) for t in np.unique(self.temperature_c))

    def isotherm(self, temperature_c: float | None = None) -> tuple:
        """``(frequency_hz, storage_pa, loss_pa)`` at one temperature (all rows: ``None``).

        Parameters
        ----------
        temperature_c : float or None
            One of :attr:`temperatures`.
        """
        if temperature_c is None:
            return self.frequency_hz, self.storage_pa, self.loss_pa
        rows = self.temperature_c == temperature_c
        return self.frequency_hz[rows], self.storage_pa[rows], self.loss_pa[rows]


def _value(name: str, line: int, column: str, text: str, positive: bool = True) -> float:
    text = text.strip()
    try:
        value = float(text)
    except ValueError:
        raise ConfigError(name, f"line {line}: {column} must be a number (got {text!r})") \
            from None
    if not math.isfinite(value):
        raise ConfigError(name, f"line {line}: {column} must be finite (got {text!r})")
    if positive and value <= 0:
        raise ConfigError(name, f"line {line}: {column} must be positive (got {text!r})")
    if not positive and value <= -273.15:
        raise ConfigError(name, f"line {line}: {column} must be above -273.15 degC "
                                f"(absolute zero; got {text!r})")
    return value


def _columns(name: str, line: int, header: list[str], poisson_ratio) -> tuple:
    """The columns to read: (frequency, storage, loss, temperature or None), the loss
    kind, and the factor to shear."""
    for column in sorted(set(header)):
        if header.count(column) > 1:
            raise ConfigError(name, f"line {line}: column {column!r} appears twice")
    if FREQUENCY not in header:
        raise ConfigError(name, f"line {line}: missing column {FREQUENCY!r} "
                                f"(header: {', '.join(header)})")
    kinds = [kind for kind in (SHEAR, EXTENSION) if kind[0] in header]
    if len(kinds) != 1:
        rule = "not both" if kinds else "one is required"
        raise ConfigError(name, f"line {line}: give a {SHEAR[0]!r} (shear) or a "
                                f"{EXTENSION[0]!r} (extension) column, {rule}"
                          if kinds or EXTENSION[1] in header else
                          f"line {line}: missing column {SHEAR[0]!r} "
                          f"(header: {', '.join(header)})")
    storage, loss_modulus = kinds[0]
    other = (EXTENSION if kinds[0] is SHEAR else SHEAR)[1]
    if other in header:
        raise ConfigError(name, f"line {line}: {other!r} does not go with {storage!r}")
    losses = [c for c in (loss_modulus, LOSS_FACTOR) if c in header]
    if len(losses) != 1:
        rule = "not both" if losses else "one is required"
        raise ConfigError(name, f"line {line}: give a {loss_modulus!r} or a "
                                f"{LOSS_FACTOR!r} column, {rule}")
    factor = 1.0
    if kinds[0] is EXTENSION:
        if poisson_ratio is None:
            raise ConfigError(name, f"line {line}: extension data ({storage!r}) needs the "
                                    f"layer's poisson_ratio to convert E to G")
        factor = shear_factor(poisson_ratio)
    wanted = (FREQUENCY, storage, losses[0]) + ((TEMPERATURE,) if TEMPERATURE in header
                                                else ())
    return wanted, losses[0] == LOSS_FACTOR, factor


def read_modulus_table(path: str | Path, poisson_ratio: float | None = None
                       ) -> ModulusTable:
    """Read a measured modulus table (module docstring for the columns).

    Other columns are ignored; blank lines and lines starting with ``#`` are skipped.
    Within each temperature the frequencies must increase strictly.

    Parameters
    ----------
    path : str or pathlib.Path
        The CSV file (UTF-8, a regular file of at most :data:`MAX_CSV_BYTES`).
    poisson_ratio : float or None
        Needed for extension data (-).

    Returns
    -------
    ModulusTable

    Raises
    ------
    ConfigError
        One line naming the file, the line and the column and the rule broken.
    """
    path = Path(path)
    name = str(path)
    # An empty file is refused below with the CSV's own rule (also for comments only).
    raw = read_bytes(path, MAX_CSV_BYTES, ConfigError, "a modulus table (CSV)",
                     allow_empty=True)
    text = decode_text(raw, path, ConfigError, "utf-8-sig")  # a spreadsheet's BOM is fine
    try:
        rows = [(line, row) for line, row in enumerate(csv.reader(io.StringIO(text)), start=1)
                if any(c.strip() for c in row) and not row[0].lstrip().startswith("#")]
    except csv.Error as exc:
        raise ConfigError(name, f"is not a readable CSV file ({exc})") from None
    if not rows:
        raise ConfigError(name, "is empty (expected a header line and data)")
    header_line, header = rows[0]
    header = [c.strip() for c in header]
    wanted, loss_factor, factor = _columns(name, header_line, header, poisson_ratio)
    index = [header.index(c) for c in wanted]
    values = np.empty((len(rows) - 1, len(wanted)))
    for i, (line, row) in enumerate(rows[1:]):
        if len(row) != len(header):
            raise ConfigError(name, f"line {line}: {len(row)} fields, the header has "
                                    f"{len(header)}")
        for j, (column, k) in enumerate(zip(wanted, index)):
            values[i, j] = _value(name, line, column, row[k], positive=column != TEMPERATURE)
    _check_order(name, [line for line, _ in rows[1:]], values)
    storage, loss = shear_moduli(values[:, 1], values[:, 2], loss_factor, factor)
    return ModulusTable(name, hashlib.sha256(raw).hexdigest(), values[:, 0].copy(),
                        storage, loss, values[:, 3].copy() if len(wanted) == 4 else None)


def shear_factor(poisson_ratio: float) -> float:
    """``G / E = 1 / (2 (1 + nu))`` of an isotropic layer (-).

    Parameters
    ----------
    poisson_ratio : float
        ``nu`` (-), real and frequency-independent.
    """
    return 1.0 / (2.0 * (1.0 + poisson_ratio))


def shear_moduli(storage, loss, loss_is_factor: bool, factor: float = 1.0) -> tuple:
    """Shear storage and loss moduli (Pa) from a table's columns.

    Parameters
    ----------
    storage : numpy.ndarray
        Storage modulus, shear or Young's (Pa).
    loss : numpy.ndarray
        Loss modulus (Pa) or, with ``loss_is_factor``, loss factor (-).
    loss_is_factor : bool
        Whether ``loss`` is the loss factor.
    factor : float
        To shear: 1 for shear data, :func:`shear_factor` for extension data (the loss
        factor is the same in shear and extension).

    Returns
    -------
    tuple of numpy.ndarray
        ``(storage_pa, loss_pa)``.
    """
    storage = np.asarray(storage, dtype=float)
    loss = np.asarray(loss, dtype=float) * (storage if loss_is_factor else 1.0) * factor
    return storage * factor, loss


def read_modulus_csv(path: str | Path, poisson_ratio: float | None = None) -> ModulusData:
    """Read a modulus table measured at one temperature, as the data a GHM fit takes.

    The file is read by :func:`read_modulus_table` (same columns, checks and messages).

    Parameters
    ----------
    path : str or pathlib.Path
        The CSV file.
    poisson_ratio : float or None
        Needed for extension data (-).

    Returns
    -------
    ModulusData

    Raises
    ------
    ConfigError
        As :func:`read_modulus_table`, and for a table at several temperatures (a master
        curve: :func:`acld.study.master_curve.fit_master_curve` fits it).
    """
    table = read_modulus_table(path, poisson_ratio)
    if len(table.temperatures) > 1:
        raise ConfigError(table.path, f"has {len(table.temperatures)} temperatures (a "
                                      f"master curve: acld.study.master_curve."
                                      f"fit_master_curve fits it)")
    return ModulusData(*table.isotherm())


def _check_order(name: str, lines: list[int], values: np.ndarray) -> None:
    temperature = values[:, 3] if values.shape[1] == 4 else np.zeros(len(lines))
    last = {}
    for i, t in enumerate(temperature):
        if t in last and not values[i, 0] > values[last[t], 0]:
            at = f" at {t:g} degC" if values.shape[1] == 4 else ""
            raise ConfigError(name, f"line {lines[i]}: {FREQUENCY} must increase strictly"
                                    f"{at} (got {values[i, 0]:g} after {values[last[t], 0]:g})")
        last[t] = i
    if len(lines) < 4:
        raise ConfigError(name, f"has {len(lines)} data lines; a fit needs at least 4 "
                                f"(G_inf and one GHM term)")
    counts = {t: int(np.sum(temperature == t)) for t in last}
    if len(counts) > 1 and min(counts.values()) < 3:
        t = min(counts, key=counts.get)
        raise ConfigError(name, f"{TEMPERATURE} {t:g}: {counts[t]} points; an isotherm of a "
                                f"master curve needs at least 3 to be shifted")
