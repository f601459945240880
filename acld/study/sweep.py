"""Design sweeps: one configuration varied over a grid, every point a model of its own.

Stages of one sweep, one module each::

    --vary KEY=...   -> Variation (a dotted key into the TOML document and its values)
    document, grid   -> points (the raw TOML dict with the values applied, in grid order)
                        (acld.study.grid)
    each point       -> parse_config (the project's own validation) -> full model modes
                        [-> reduced model -> LQR -> closed loop, release voltage]
                     -> PointResult (``status`` "ok" or the point's one-line error)
                        (acld.study.point, run by acld.study.engines)
    results          -> a CSV row per point, appended and fsynced as points finish,
                        then the whole table rewritten atomically in grid order
                        (this module's columns, acld.io.table's store)

Keys are dotted paths into the TOML document as read by ``tomllib``: table names, and list
indices as integers (``patches.0.start``, ``patches.0.viscoelastic.ghm.0.omega``,
``beam.thickness``, ``mesh.elements``). Several variations make a full grid in the order
they are given, the last one varying fastest (as nested loops, the first outermost).

Every row carries a point key, a hash of the point's resolved document and the run
settings (:func:`acld.study.point.point_key`); a rerun of the same command reuses the rows whose keys
match and computes only the others, so an interrupted sweep resumed ends with the same
bytes as an uninterrupted one (floats are written with ``repr``, which round-trips).

The release voltage: before ``t = 0`` a static tip load holds the beam (controller off)
with its tip deflected by ``release_deflection_m`` (default
:data:`acld.model.config.RELEASE_DISPLACEMENT_M`, 1 mm, the release tune and lqr use too);
at ``t = 0`` the load is released with the LQR on, and ``peak_voltage_v`` is the largest
``|V|`` of any patch over the next :data:`acld.response.simulate.RELEASE_DURATION_S` (sampled
every :data:`acld.response.simulate.RELEASE_DT_S`). The load that gives the deflection is
:func:`acld.response.simulate.tip_force_for_deflection`'s, as in ``acld lqr``.
"""

from __future__ import annotations

import math
import re
from contextlib import contextmanager
from dataclasses import asdict, dataclass
from pathlib import Path

from acld.errors import ModelError, OutputError
from acld.io.files import check_output_path
from acld.io.progress import Progress
from acld.io.table import append_row, open_for_append, read_table, write_table
# The stages of a sweep, one module each; their names are found here too, as before.
from acld.study.engines import DaskEngine, EngineError, LocalEngine
from acld.study.grid import (MAX_POINTS, Variation, apply_values, check_key, config_key,
                             grid, load_document, paper_document, parse_bounds, parse_vary,
                             value_at)
from acld.study.point import (POINT_FAILURES, STATUS_OK, PointResult, SweepSettings,
                              evaluate_point, make_settings, one_line, point_key)


# --------------------------------------------------------------------------- the table


def columns(keys, settings: SweepSettings) -> list[str]:
    """The CSV header: the varied keys, the modes, [the closed loop], status, point key.

    Parameters
    ----------
    keys : sequence of str
        Varied dotted keys, in grid order.
    settings : SweepSettings
    """
    n = settings.n_modes
    out = list(keys) + [f"f{i}_hz" for i in range(1, n + 1)] \
        + [f"zeta{i}" for i in range(1, n + 1)]
    if settings.control:
        out += [f"zeta_cl{i}" for i in range(1, n + 1)] + ["peak_voltage_v"]
    return out + ["status", "point_key"]


def _number_text(value) -> str:
    if isinstance(value, float) and math.isnan(value):
        return ""
    return repr(value) if isinstance(value, float) else str(value)


def format_row(values: dict, result: PointResult, key: str, settings: SweepSettings
               ) -> list[str]:
    """One CSV row (strings) of a point.

    Parameters
    ----------
    values : dict
        The point's ``{dotted key: value}``.
    result : PointResult
    key : str
        Its :func:`point_key`.
    settings : SweepSettings
    """
    n = settings.n_modes
    blank = [""] * n
    row = [_number_text(v) for v in values.values()]
    row += [_number_text(v) for v in result.frequencies_hz] or blank
    row += [_number_text(v) for v in result.damping_ratios] or blank
    if settings.control:
        row += [_number_text(v) for v in result.closed_loop_damping] or blank
        row.append(_number_text(result.peak_voltage_v) if result.ok else "")
    return row + [result.status, key]


@dataclass(frozen=True)
class SweepSummary:
    """What a sweep did.

    Attributes
    ----------
    points : int
        Grid points.
    computed : int
        Points computed by this run.
    reused : int
        Points whose rows a previous run had written.
    failed : int
        Points whose status is not ``ok``.
    out : str
        The table.
    """

    points: int
    computed: int
    reused: int
    failed: int
    out: str

    def as_dict(self) -> dict:
        """The summary as the ``--json`` object."""
        return asdict(self)


def run_sweep(doc: dict, variations, settings: SweepSettings, out: str | Path,
              workers: int | None = None, scheduler: str | None = None,
              progress: bool = True) -> SweepSummary:
    """Run (or resume) a sweep and write its table.

    Parameters
    ----------
    doc : dict
        The raw TOML document of the base configuration.
    variations : sequence of Variation
        Make the grid (see :func:`grid`).
    settings : SweepSettings
    out : str or pathlib.Path
        The ``.csv`` table; an existing table of this sweep is resumed.
    workers : int, optional
        Local processes (default: the available cores); not with ``scheduler``.
    scheduler : str, optional
        ``tcp://HOST:PORT`` of a Dask scheduler: run the points there instead.
    progress : bool
        Draw a progress bar on stderr when it is a terminal.

    Returns
    -------
    SweepSummary

    Raises
    ------
    ConfigError
        If a key names nothing in the configuration (before any work).
    EngineError
        If a worker or the scheduler fails; the rows finished before are kept.
    OutputError
        If another sweep holds the table's lock, or a row cannot be written (the rows
        finished before are kept).
    """
    from acld.study.pool import check_workers, idle_cores

    path = check_output_path(out, "--output", suffixes=(".csv",))
    variations = list(variations)
    if not variations:
        raise ModelError("--vary: give at least one KEY=...")
    for v in variations:
        check_key(doc, v.key, v.values[0])
    if scheduler is not None and workers is not None:
        raise ModelError("--workers: the Dask workers run the points with --scheduler; "
                         "give one of --workers and --scheduler")
    if scheduler is None:
        workers = check_workers(idle_cores() if workers is None else workers,
                                "--workers")
    elif not (isinstance(scheduler, str) and re.match(r"^[a-z]+://\S+$", scheduler)):
        raise ModelError(f"--scheduler: must be an address such as tcp://HOST:8786 "
                         f"(got {scheduler!r})")
    points = grid(variations)
    docs = [apply_values(doc, values) for values in points]
    keys = [point_key(d, settings) for d in docs]
    header = columns([v.key for v in variations], settings)
    with _only_sweep_on(path):
        return _run_locked(path, header, variations, docs, keys, points, settings, workers,
                           scheduler, progress)


def _run_locked(path, header, variations, docs, keys, points, settings, workers, scheduler,
                progress) -> SweepSummary:
    rows = read_table(path, header)
    reused = sum(k in rows for k in keys)
    jobs = list({k: d for k, d in zip(keys, docs) if k not in rows}.items())
    todo = {}
    for k in keys:
        if k not in rows:
            todo[k] = todo.get(k, 0) + 1
    # The values as they went into each document (an integer given for a float is a float).
    values_of = {k: {v.key: value_at(d, v.key) for v in variations} for k, d in zip(keys, docs)}
    bar = Progress(len(points), "sweep", enabled=progress, unit="point", initial=reused)
    try:
        if jobs:
            engine = DaskEngine(scheduler) if scheduler else LocalEngine(workers)
            with engine, open_for_append(path, header) as table:
                for key, result in engine.run(jobs, settings):
                    row = format_row(values_of[key], result, key, settings)
                    append_row(table, path, row)
                    rows[key] = row
                    bar.update(todo[key])
    finally:
        bar.close()
    ordered = [rows[k] for k in keys]
    write_table(path, header, ordered)
    failed = sum(row[-2] != STATUS_OK for row in ordered)
    return SweepSummary(len(points), len(points) - reused, reused, failed, str(path))


@contextmanager
def _only_sweep_on(path: Path):
    """Hold an exclusive lock on ``.NAME.lock`` beside the table for the whole run: a
    second sweep on the same table is refused at once instead of computing every point
    again beside the first."""
    import fcntl

    lock = path.with_name(f".{path.name}.lock")
    try:
        handle = open(lock, "a+")
    except OSError as exc:
        raise OutputError(f"--output: cannot create {lock} ({exc.strerror})") from None
    with handle:
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise OutputError(f"--output: another sweep is writing {path} (its lock "
                              f"{lock} is held); wait for it to finish, then rerun to "
                              f"reuse its rows") from None
        try:
            yield
        finally:
            lock.unlink(missing_ok=True)


__all__ = ["MAX_POINTS", "POINT_FAILURES", "STATUS_OK", "DaskEngine", "EngineError",
           "LocalEngine", "PointResult", "SweepSettings", "SweepSummary", "Variation",
           "apply_values", "check_key", "columns", "config_key", "evaluate_point",
           "format_row", "grid", "load_document", "make_settings", "one_line",
           "paper_document", "parse_bounds", "parse_vary", "point_key", "run_sweep",
           "value_at"]
