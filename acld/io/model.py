"""Export of a reduced model to ``.npz`` (and back) or to MATLAB's ``.mat``.

Arrays: ``A``, ``B`` (columns: voltage of each patch in V, then the disturbance force in
N, the last column), ``C`` (rows: the outputs, by default tip displacement in m and tip
velocity in m/s; ``output_names`` and ``output_units`` in the metadata), ``D``,
``frequencies_hz``, ``damping_ratios``, ``eigenvalues``, ``state_scale``, and
``metadata`` (a JSON string: the configuration, normalisation, reference values,
condensation figures, names, and which columns are voltages and which the disturbance).
``B`` is in physical units (V and N); this project's LQR weight ``R`` weighs the voltage
in units of ``V_ref = voltage_scale`` (100 V by default), i.e. it goes with
``B[:, voltage_columns] * voltage_scale``.

Files are written atomically: a failed write leaves no file. :func:`load_model` treats
its file as untrusted: it checks the archive's declared sizes before reading anything,
then every array's dtype, shape and finiteness and the metadata, and raises
:class:`~acld.errors.ModelFileError` naming the file and the rule.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from acld.errors import ModelFileError
from acld.io.formats import MODEL_SUFFIXES
from acld.io.files import check_output_path, write_atomic
from acld.io.reading import complex_array, fail, parse_json, read_npz, real_array
from acld.reduce.models import ReducedModel
from acld.reduce.outputs import output_unit

FORMAT_VERSION = 1
#: Largest total uncompressed size of a model archive that :func:`load_model` reads.
MAX_MODEL_BYTES = 256 * 2**20
#: File endings that ``acld reduce --output`` writes, with their writer's format.
_REAL_ARRAYS = ("A", "B", "C", "D", "frequencies_hz", "damping_ratios", "state_scale")
_ARRAYS = _REAL_ARRAYS + ("eigenvalues", "metadata")
#: Metadata keys that describe the model's own fields (the rest is ``model.metadata``).
_MODEL_KEYS = ("format_version", "normalisation", "static_correction", "voltage_scale",
               "reference_displacement", "input_names", "output_names", "state_names",
               "voltage_ratings_v", "input_units", "voltage_columns", "disturbance_column",
               "units_note", "output_units")


def units_note(model: ReducedModel, first_index: int = 0) -> str:
    """The sentence that says what the columns of ``B`` are and what ``R`` weighs.

    Parameters
    ----------
    model : ReducedModel
    first_index : int
        0 for Python's column numbers, 1 for MATLAB's.

    Returns
    -------
    str
    """
    nv, k = model.n_voltages, first_index
    voltages = (f"column {k}" if nv == 1 else f"columns {k}..{k + nv - 1}")
    return (f"B and D: {voltages} = patch voltage (V), column {model.disturbance_column + k} "
            f"= disturbance force (N, not a control input). R weighs the voltage in units "
            f"of V_ref = {model.voltage_scale:g} V: design with "
            f"B(:, voltages) * {model.voltage_scale:g}, not with B.")


def _description(model: ReducedModel) -> dict:
    return {"input_units": ["V"] * model.n_voltages + ["N"],
            "voltage_columns": list(range(model.n_voltages)),
            "disturbance_column": model.disturbance_column,
            "units_note": units_note(model)}


def _discrete_arrays(discrete) -> dict:
    """``Ad``, ``Bd``, ``dt`` (s), ``sample_rate_hz`` and ``discretisation`` (the method
    in words) of a :class:`~acld.reduce.models.DiscreteModel`; nothing for ``None``."""
    if discrete is None:
        return {}
    return {"Ad": discrete.a, "Bd": discrete.b, "dt": np.array(float(discrete.dt)),
            "sample_rate_hz": np.array(float(discrete.sample_rate_hz)),
            "discretisation": np.array(discrete.METHOD)}


def save_model(model: ReducedModel, path: str | Path, discrete=None) -> Path:
    """Write ``model`` to ``path`` (``.npz``) atomically.

    ``B`` is saved in V (voltage columns) and N (the disturbance, last column); the
    metadata records ``voltage_columns``, ``disturbance_column`` (0-based), the input
    units and a note that ``R`` weighs the voltage in units of ``V_ref = voltage_scale``.

    Parameters
    ----------
    model : ReducedModel
        The model to write.
    path : str or pathlib.Path
        Target file.
    discrete : acld.reduce.models.DiscreteModel, optional
        Also write its ``Ad``, ``Bd``, ``dt`` (s), ``sample_rate_hz`` and
        ``discretisation`` (``acld reduce --sample-rate``; :func:`load_model` reads the
        continuous model and ignores them).

    Returns
    -------
    pathlib.Path
    """
    meta = {
        "format_version": FORMAT_VERSION,
        "normalisation": model.normalisation,
        "static_correction": model.static_correction,
        "voltage_scale": model.voltage_scale,
        "reference_displacement": model.reference_displacement,
        "input_names": list(model.input_names),
        "output_names": list(model.output_names),
        "output_units": list(model.output_units),
        "state_names": list(model.state_names),
        "voltage_ratings_v": list(model.voltage_ratings_v),
        **_description(model),
        **{k: v for k, v in model.metadata.items() if k not in _MODEL_KEYS},
    }
    arrays = dict(A=model.a, B=model.b, C=model.c, D=model.d,
                  frequencies_hz=model.frequencies_hz, damping_ratios=model.damping_ratios,
                  eigenvalues=model.eigenvalues, state_scale=model.state_scale,
                  metadata=np.array(json.dumps(meta)), **_discrete_arrays(discrete))
    return write_atomic(path, lambda f: np.savez(f, **arrays))


def save_matlab(model: ReducedModel, path: str | Path, discrete=None) -> Path:
    """Write ``model`` to a MATLAB ``.mat`` file (``scipy.io.savemat``) atomically.

    Variables: ``A``, ``B``, ``C``, ``D``; ``input_names``, ``output_names``,
    ``state_names`` and ``input_units``, ``output_units`` (cell arrays of char);
    ``voltage_columns`` and ``disturbance_column`` (1-based, MATLAB's numbering);
    ``normalisation`` (char), ``voltage_scale`` (V, ``V_ref``), ``d_ref`` (m, the
    displacement the states are scaled by), ``state_scale``, ``frequencies_hz``,
    ``damping_ratios``, ``eigenvalues`` and ``units_note``. ``B`` is in V and N; the
    project's ``R`` weighs the voltage in units of ``V_ref``, so
    ``lqr(A, B(:, voltage_columns) * voltage_scale, Q, R)`` is the design it goes with.
    In MATLAB: ``m = load('model.mat'); sys = ss(m.A, m.B, m.C, m.D,
    'InputName', m.input_names, 'OutputName', m.output_names)``.

    Parameters
    ----------
    model : ReducedModel
        The model to write.
    path : str or pathlib.Path
        Target file (``.mat``).
    discrete : acld.reduce.models.DiscreteModel, optional
        Also write ``Ad``, ``Bd``, ``dt`` (s), ``sample_rate_hz`` and ``discretisation``:
        ``sysd = ss(m.Ad, m.Bd, m.C, m.D, m.dt)`` in MATLAB.

    Returns
    -------
    pathlib.Path
    """
    from scipy.io import savemat

    def cell(names) -> np.ndarray:
        out = np.empty((len(names), 1), dtype=object)
        out[:, 0] = list(names)
        return out

    output_units = list(model.output_units)
    variables = {
        "A": model.a, "B": model.b, "C": model.c, "D": model.d,
        "input_names": cell(model.input_names), "output_names": cell(model.output_names),
        "state_names": cell(model.state_names),
        "input_units": cell(_description(model)["input_units"]),
        "output_units": cell(output_units),
        "voltage_columns": np.arange(1, model.n_voltages + 1, dtype=float),
        "disturbance_column": float(model.disturbance_column + 1),
        "normalisation": model.normalisation, "voltage_scale": float(model.voltage_scale),
        "d_ref": float(model.reference_displacement), "state_scale": model.state_scale,
        "frequencies_hz": model.frequencies_hz, "damping_ratios": model.damping_ratios,
        "eigenvalues": model.eigenvalues, "units_note": units_note(model, first_index=1),
        **{k: (float(v) if v.ndim == 0 and v.dtype.kind == "f" else
               str(v) if v.ndim == 0 else v)
           for k, v in _discrete_arrays(discrete).items()},
    }
    return write_atomic(path, lambda f: savemat(f, variables, oned_as="column"))


def save_by_suffix(model: ReducedModel, path: str | Path, option: str = "--output",
                   discrete=None) -> Path:
    """Write ``model`` as ``.npz`` (:func:`save_model`) or ``.mat`` (:func:`save_matlab`).

    Parameters
    ----------
    model : ReducedModel
        The model to write.
    path : str or pathlib.Path
        Target file; its ending picks the format.
    option : str
        Option name for messages.
    discrete : acld.reduce.models.DiscreteModel, optional
        A sampled model written beside the continuous one (:func:`save_model`).

    Returns
    -------
    pathlib.Path

    Raises
    ------
    OutputError
        For another ending or a path that cannot be written.
    """
    path = check_output_path(path, option, suffixes=MODEL_SUFFIXES)
    writer = save_matlab if path.suffix.lower() == ".mat" else save_model
    return writer(model, path, discrete=discrete)


def _fail(path: Path, rule: str):
    fail(ModelFileError, path, rule)


def _read_arrays(path: Path) -> dict[str, np.ndarray]:
    return read_npz(path, _ARRAYS, MAX_MODEL_BYTES, ModelFileError, "an acld model")


def _real(path: Path, key: str, value: np.ndarray, shape: tuple) -> np.ndarray:
    return real_array(path, key, value, shape, ModelFileError)


#: Largest magnitude of a model file's matrix entry: beyond, the products of a frequency
#: response or a simulation overflow (a reduced model's entries are frequencies in rad/s
#: and modal gains, far below).
MAX_ENTRY = 1e150


def _check_values(path: Path, real: dict) -> None:
    """What the arrays mean, beyond their shapes: modes of a passive structure
    (frequencies positive, damping ratios in [0, 1)), positive state scales, and matrix
    entries whose products stay finite."""
    for key in ("A", "B", "C", "D"):
        big = np.abs(real[key]).max(initial=0.0)
        if big > MAX_ENTRY:
            _fail(path, f"{key}: entries must be at most {MAX_ENTRY:g} in magnitude "
                        f"(got {big:.3g})")
    checks = (("frequencies_hz", real["frequencies_hz"] > 0, "must be positive"),
              # a rounding-size negative (-1e-12) is a zero damping, as the solvers give
              ("damping_ratios", (real["damping_ratios"] >= -1e-12)
               & (real["damping_ratios"] < 1), "must lie in [0, 1) (modes of a passive "
                                               "structure)"),
              ("state_scale", real["state_scale"] > 0, "must be positive"))
    for key, ok, rule in checks:
        if not np.all(ok):
            bad = real[key][~ok][0]
            _fail(path, f"{key}: {rule} (got {bad:.6g})")


def _metadata(path: Path, value: np.ndarray) -> dict:
    if value.dtype.kind != "U" or value.shape != ():
        _fail(path, f"metadata: must be one JSON string (got dtype {value.dtype}, "
                    f"shape {value.shape})")
    meta = parse_json(str(value), f"{path}: metadata", ModelFileError)
    if not isinstance(meta, dict):
        _fail(path, f"metadata: must be a JSON object (got {type(meta).__name__})")
    if meta.get("format_version") != FORMAT_VERSION:
        _fail(path, f"unsupported format version {meta.get('format_version')!r} "
                    f"(this acld reads {FORMAT_VERSION})")
    missing = [k for k in ("normalisation", "static_correction", "voltage_scale",
                           "input_names", "output_names", "state_names") if k not in meta]
    if missing:
        _fail(path, f"metadata: missing {', '.join(missing)}")
    return meta


def _meta_number(path: Path, meta: dict, key: str, default=None) -> float:
    value = meta.get(key, default)
    if isinstance(value, bool) or not isinstance(value, (int, float)) \
            or not math.isfinite(value) or value <= 0:
        _fail(path, f"metadata: {key} must be a positive finite number (got {value!r})")
    return float(value)


def _meta_names(path: Path, meta: dict, key: str, count: int) -> tuple:
    names = meta[key]
    if not isinstance(names, list) or not all(isinstance(n, str) for n in names):
        _fail(path, f"metadata: {key} must be a list of strings")
    if len(names) != count:
        _fail(path, f"metadata: {key} must have {count} names (got {len(names)})")
    return tuple(names)


def load_model(path: str | Path) -> ReducedModel:
    """Read a model written by :func:`save_model` (or ``acld reduce``), checking it first.

    The file is untrusted: its type, size and the archive's declared uncompressed size
    (at most :data:`MAX_MODEL_BYTES`) are checked before anything is read, each array's
    header before its data; then ``A`` must be real ``n x n``, ``B`` real ``n x m``
    (``m >= 2``: voltages in V, then the disturbance in N), ``C`` real ``p x n``, ``D``
    real ``p x m``, ``eigenvalues`` (real or complex), ``frequencies_hz`` and
    ``damping_ratios`` of one length ``k`` with ``2 k <= n``, ``state_scale`` of length
    ``n``, all finite, and the metadata a JSON object of this format version with as
    many names as inputs, outputs and states.

    Parameters
    ----------
    path : str or pathlib.Path
        The ``.npz`` file.

    Returns
    -------
    ReducedModel
        ``.to_statespace(input=, output=)`` gives a ``scipy.signal.StateSpace``.

    Raises
    ------
    ModelFileError
        If the file is missing, unreadable, too large or breaks one of the rules above;
        the message names the file and the rule.
    """
    path = Path(path)
    arrays = _read_arrays(path)
    n, m, p = _dimensions(path, arrays)
    eigenvalues = arrays["eigenvalues"]
    if eigenvalues.ndim != 1 or not 1 <= eigenvalues.size <= n // 2:
        _fail(path, f"eigenvalues: must be a vector of 1 to n/2 = {n // 2} values "
                    f"(got shape {eigenvalues.shape})")
    eigenvalues = complex_array(path, "eigenvalues", eigenvalues, eigenvalues.shape,
                                ModelFileError)
    k = eigenvalues.size
    real = {key: _real(path, key, arrays[key], shape) for key, shape in (
        ("A", (n, n)), ("B", (n, m)), ("C", (p, n)), ("D", (p, m)),
        ("frequencies_hz", (k,)), ("damping_ratios", (k,)), ("state_scale", (n,)))}
    _check_values(path, real)
    meta = _metadata(path, arrays["metadata"])
    _check_settings(path, meta, m)
    return ReducedModel(
        a=real["A"], b=real["B"], c=real["C"], d=real["D"], eigenvalues=eigenvalues,
        frequencies_hz=real["frequencies_hz"], damping_ratios=real["damping_ratios"],
        state_scale=real["state_scale"],
        voltage_scale=_meta_number(path, meta, "voltage_scale"),
        reference_displacement=_meta_number(path, meta, "reference_displacement", 1.0),
        normalisation=meta["normalisation"], static_correction=meta["static_correction"],
        input_names=_meta_names(path, meta, "input_names", m),
        output_names=_meta_names(path, meta, "output_names", p),
        output_units=(_meta_names(path, meta, "output_units", p) if "output_units" in meta
                      else tuple(output_unit(name) for name in
                                 _meta_names(path, meta, "output_names", p))),
        state_names=_meta_names(path, meta, "state_names", n),
        voltage_ratings_v=tuple(float(r) for r in meta.get("voltage_ratings_v", [])),
        metadata={key: v for key, v in meta.items() if key not in _MODEL_KEYS})


def _dimensions(path: Path, arrays: dict) -> tuple[int, int, int]:
    """States ``n``, inputs ``m`` and outputs ``p`` from the shapes of ``A``, ``B``, ``C``."""
    a, b, c = arrays["A"], arrays["B"], arrays["C"]
    if a.ndim != 2 or a.shape[0] != a.shape[1] or a.shape[0] == 0:
        _fail(path, f"A: must be a square n x n matrix, n >= 1 (got shape {a.shape})")
    n = a.shape[0]
    if b.ndim != 2 or b.shape[0] != n or b.shape[1] < 2:
        _fail(path, f"B: must be n x m with n = {n} and m >= 2 (voltages, then the "
                    f"disturbance; got shape {b.shape})")
    if c.ndim != 2 or c.shape[1] != n or c.shape[0] == 0:
        _fail(path, f"C: must be p x n with n = {n}, p >= 1 (got shape {c.shape})")
    return n, b.shape[1], c.shape[0]


def _check_settings(path: Path, meta: dict, m: int) -> None:
    """The metadata's normalisation, static correction and the ``m - 1`` voltage ratings."""
    normalisation = meta["normalisation"]
    if not isinstance(normalisation, str):
        _fail(path, f"metadata: normalisation must be a string (got {normalisation!r})")
    if not isinstance(meta["static_correction"], bool):
        _fail(path, "metadata: static_correction must be true or false "
                    f"(got {meta['static_correction']!r})")
    ratings = meta.get("voltage_ratings_v", [])
    if not isinstance(ratings, list) or len(ratings) not in (0, m - 1) or not all(
            not isinstance(r, bool) and isinstance(r, (int, float)) and math.isfinite(r)
            and r > 0 for r in ratings):
        _fail(path, f"metadata: voltage_ratings_v must be empty or {m - 1} positive numbers")
