"""``acld plot``: a sweep table (``acld sweep --output``) as a figure.

A table's columns are the varied keys, then ``f1_hz..fN_hz``, ``zeta1..zetaN`` and, with
control, ``zeta_cl1..zeta_clN`` and ``peak_voltage_v``, then ``status`` and ``point_key``
(:func:`acld.study.sweep.columns`). One key on the x axis draws one line per combination
of the other varied keys; two keys draw a heat map (the other varied keys must then hold
one value each). Rows whose ``status`` is not ``ok`` are left out, and counted.

Damping ratios are fractions in the table; the figures show them in %, and their labels
say so. Units of the varied keys come from :data:`acld.model.config.SCHEMA`.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from itertools import product
from pathlib import Path

import numpy as np

from acld.errors import ConfigError, ModelError

#: Most lines on one figure (more make an unreadable legend: use a heat map).
MAX_LINES = 20
#: Largest table read (bytes).
MAX_TABLE_BYTES = 64 << 20
_MODE_COLUMN = re.compile(r"^(f|zeta|zeta_cl)(\d+)(_hz)?$")


@dataclass(frozen=True)
class SweepTable:
    """A sweep table, read.

    Attributes
    ----------
    path : str
    keys : tuple of str
        The varied dotted keys, in grid order.
    columns : tuple of str
        Every column.
    rows : tuple of dict
        The ``ok`` rows: column -> float (varied keys and results).
    failed : int
        Rows whose status is not ``ok``.
    """

    path: str
    keys: tuple
    columns: tuple
    rows: tuple
    failed: int

    def values(self, key: str) -> list[float]:
        """The distinct values of a column among the ``ok`` rows, ascending.

        Parameters
        ----------
        key : str
        """
        return sorted({row[key] for row in self.rows})


def read_sweep_table(path: str | Path) -> SweepTable:
    """Read a table written by ``acld sweep``.

    Parameters
    ----------
    path : str or pathlib.Path

    Returns
    -------
    SweepTable

    Raises
    ------
    ConfigError
        If the file is missing, not a regular file, too large, not UTF-8 CSV, or not a
        sweep table (no ``f1_hz`` and ``status`` columns, a value that is not a number).
    """
    from acld.io.table import complete_rows

    path = Path(path)
    name = str(path)
    lines = complete_rows(path, ConfigError, MAX_TABLE_BYTES, last_line=True) or [[]]
    header = lines[0]
    if not header or "f1_hz" not in header or "status" not in header:
        raise ConfigError(name, "is not a sweep table (its header has no f1_hz and "
                                "status columns; see acld sweep --output)")
    numeric = header[:header.index("status")]
    rows, failed = [], 0
    for line, row in enumerate(lines[1:], start=2):
        if len(row) != len(header):
            continue  # a row cut short by an interrupted run
        record = dict(zip(header, row))
        if record["status"] != "ok":
            failed += 1
            continue
        rows.append({c: _number(name, line, c, record[c]) for c in numeric})
    keys = tuple(header[:header.index("f1_hz")])
    return SweepTable(name, keys, tuple(numeric), tuple(rows), failed)


def _number(name: str, line: int, column: str, text: str) -> float:
    try:
        value = float(text) if text != "" else math.nan
    except ValueError:
        raise ConfigError(name, f"line {line}: {column} must be a number (got {text!r})") \
            from None
    return value


def key_unit(key: str) -> str:
    """The unit of a varied dotted key (``patches.0.piezo.thickness`` -> ``m``).

    Parameters
    ----------
    key : str

    Returns
    -------
    str
        The unit, ``-`` where dimensionless, ``""`` where unknown.
    """
    from acld.model.config import SCHEMA

    parts = [p for p in key.split(".") if not p.isdigit()]
    table, name = ".".join(parts[:-1]), parts[-1] if parts else ""
    unit = next((k.unit for k in SCHEMA if k.table == table and k.name == name), "")
    return unit


def column_label(column: str) -> tuple[str, float]:
    """An axis label for a column and the factor its values are drawn with.

    Parameters
    ----------
    column : str

    Returns
    -------
    tuple of (str, float)
        Damping ratios (fractions in the table) are drawn in %: factor 100.
    """
    m = _MODE_COLUMN.match(column)
    if m:
        kind, mode = m.group(1), m.group(2)
        if kind == "f":
            return f"{column}: natural frequency of mode {mode} (Hz)", 1.0
        what = "closed-loop damping" if kind == "zeta_cl" else "damping"
        return f"{column}: {what} of mode {mode} (%)", 100.0
    if column == "peak_voltage_v":
        return "peak_voltage_v: largest patch voltage after the release (V)", 1.0
    unit = key_unit(column)
    return (f"{column} ({unit})" if unit else column), 1.0


def column_unit(column: str) -> tuple[str, str]:
    """The unit and meaning of a sweep table's column, as stored (damping as a fraction).

    Parameters
    ----------
    column : str

    Returns
    -------
    tuple of (str, str)
        ``(unit, description)``; ``"-"`` for dimensionless, ``""`` for text columns.
    """
    m = _MODE_COLUMN.match(column)
    if m:
        kind, mode = m.group(1), m.group(2)
        if kind == "f":
            return "Hz", f"natural frequency of mode {mode} (full GHM model)"
        what = ("closed-loop damping ratio (LQR)" if kind == "zeta_cl"
                else "damping ratio (full GHM model)")
        return "-", f"{what} of mode {mode}, a fraction of critical (0.01 = 1%)"
    if column == "peak_voltage_v":
        return "V", "largest patch voltage after releasing the tip deflection"
    if column == "status":
        return "", "ok, or the point's one-line error"
    if column == "point_key":
        return "", "hash of the point's configuration and settings (resuming)"
    return key_unit(column) or "-", "varied configuration key"


def units_sidecar_path(table: str | Path) -> Path:
    """Where :func:`write_units_sidecar` writes: ``TABLE.units.json`` beside the table.

    Parameters
    ----------
    table : str or pathlib.Path
    """
    table = Path(table)
    return table.with_name(table.stem + ".units.json")


def write_units_sidecar(table: str | Path, header) -> Path:
    """Write the unit and meaning of every column of a sweep table, as JSON, atomically.

    Parameters
    ----------
    table : str or pathlib.Path
        The table (``.csv``).
    header : sequence of str
        Its columns.

    Returns
    -------
    pathlib.Path
    """
    from acld.io.files import dumps_json, write_text_atomic

    columns = {c: dict(zip(("unit", "description"), column_unit(c))) for c in header}
    text = dumps_json({"table": Path(table).name, "columns": columns,
                       "note": "damping ratios are fractions of critical, not %; SI units"},
                      indent=2)
    return write_text_atomic(units_sidecar_path(table), text + "\n", "--output")


def _check(table: SweepTable, x_keys, y: str) -> None:
    for key in x_keys:
        if key not in table.keys:
            raise ModelError(f"--x: {key!r} is not a varied key of {table.path} (its keys: "
                             f"{', '.join(table.keys)})")
    if len(set(x_keys)) != len(x_keys):
        raise ModelError("--x: give two different keys for a heat map")
    if y not in table.columns or y in table.keys:
        results = [c for c in table.columns if c not in table.keys]
        raise ModelError(f"--y: {y!r} is not a result column of {table.path} (choose from "
                         f"{', '.join(results)})")
    if not table.rows:
        raise ModelError(f"{table.path}: no row with status ok to plot")


def default_column(table: SweepTable) -> str:
    """``zeta_cl1`` when the sweep had control, else ``f1_hz``.

    Parameters
    ----------
    table : SweepTable
    """
    return "zeta_cl1" if "zeta_cl1" in table.columns else "f1_hz"


def sweep_figure(table: SweepTable, x_keys, y: str | None = None):
    """The figure of a sweep table: lines for one x key, a heat map for two.

    Parameters
    ----------
    table : SweepTable
    x_keys : sequence of str
        One or two varied keys.
    y : str, optional
        The result column (default :func:`default_column`).

    Returns
    -------
    matplotlib.figure.Figure

    Raises
    ------
    ModelError
        For a key or column the table does not have, or a figure that cannot be read (more
        than :data:`MAX_LINES` lines; other keys varying under a heat map).
    """
    x_keys = list(x_keys)
    if len(x_keys) not in (1, 2):
        raise ModelError(f"--x: give one key (lines) or two (a heat map), got {len(x_keys)}")
    y = default_column(table) if y is None else y
    _check(table, x_keys, y)
    others = [k for k in table.keys if k not in x_keys]
    if len(x_keys) == 1:
        return _lines(table, x_keys[0], y, others)
    varying = [k for k in others if len(table.values(k)) > 1]
    if varying:
        raise ModelError(f"--x: a heat map of {x_keys[0]} and {x_keys[1]} needs the other "
                         f"keys fixed, but {', '.join(varying)} varies in {table.path}")
    return _heat_map(table, x_keys, y)


def _lines(table: SweepTable, x: str, y: str, others: list[str]):
    from acld.io.figures import pyplot

    groups = list(product(*(table.values(k) for k in others)))
    if len(groups) > MAX_LINES:
        raise ModelError(f"--x {x}: {len(groups)} lines (one per combination of "
                         f"{', '.join(others)}), more than {MAX_LINES}; give two --x keys "
                         f"for a heat map")
    y_label, factor = column_label(y)
    fig, ax = pyplot().subplots(figsize=(7.5, 4.5))
    for values in groups:
        mine = sorted((r for r in table.rows
                       if all(r[k] == v for k, v in zip(others, values))), key=lambda r: r[x])
        if not mine:
            continue
        label = ", ".join(f"{k} = {v:g}" for k, v in zip(others, values)) or None
        ax.plot([r[x] for r in mine], [factor * r[y] for r in mine], "o-", ms=4, lw=1.2,
                label=label)
    ax.set_xlabel(column_label(x)[0])
    ax.set_ylabel(y_label)
    ax.set_title(f"{Path(table.path).name}: {y} against {x}", fontsize=10)
    ax.grid(True, alpha=0.3)
    if others:
        ax.legend(fontsize=8)
    fig.tight_layout()
    return fig


def _heat_map(table: SweepTable, x_keys: list[str], y: str):
    from acld.io.figures import pyplot

    kx, ky = x_keys
    xs, ys = table.values(kx), table.values(ky)
    grid = np.full((len(ys), len(xs)), np.nan)
    y_label, factor = column_label(y)
    for r in table.rows:
        grid[ys.index(r[ky]), xs.index(r[kx])] = factor * r[y]
    fig, ax = pyplot().subplots(figsize=(7.5, 5.0))
    image = ax.pcolormesh(_edges(xs), _edges(ys), np.ma.masked_invalid(grid), shading="flat")
    bar = fig.colorbar(image, ax=ax)
    bar.set_label(y_label)
    ax.set_xlabel(column_label(kx)[0])
    ax.set_ylabel(column_label(ky)[0])
    ax.set_title(f"{Path(table.path).name}: {y} over {kx} and {ky} (blank: failed or "
                 f"missing)", fontsize=10)
    fig.tight_layout()
    return fig


def _edges(values: list[float]) -> np.ndarray:
    """Cell edges around sorted centres (midpoints; the ends mirrored)."""
    v = np.asarray(values, dtype=float)
    if v.size == 1:
        return np.array([v[0] - 0.5, v[0] + 0.5]) if v[0] == 0 else v[0] * np.array([0.9, 1.1])
    mid = (v[1:] + v[:-1]) / 2
    return np.concatenate([[2 * v[0] - mid[0]], mid, [2 * v[-1] - mid[-1]]])
