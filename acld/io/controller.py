"""LQG controller files (``acld lqg --output controller.npz``): the one reader and writer.

Arrays ``A, B, C, D`` (the controller: ``y`` in SI units in, volts out), ``K``, ``L``,
``state_scale`` and the eigenvalues; ``metadata`` is a JSON string with the format tag,
names, units, sensor, noises, weights and normalisation.

:func:`load_controller` treats the file as untrusted, with the model file's checks
(:mod:`acld.io.reading`): a regular file of at most :data:`MAX_CONTROLLER_BYTES` (a FIFO
or device is refused without blocking), the archive's declared sizes before reading (a zip
bomb is refused from its directory), no object arrays (no pickle), strict JSON metadata,
then every key, shape, dtype and finite value; errors are one line,
:class:`~acld.errors.ControllerFileError` (a :class:`~acld.errors.ModelError`).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from acld.checks import integer, number, one_of
from acld.control.lqg import (FORMAT, FORMAT_VERSION, SENSOR_NOISE_UNITS, SENSORS, UNITS,
                              LQGController)
from acld.errors import ControllerFileError, ModelError
from acld.io.files import check_output_path, dumps_json, write_atomic
from acld.io.reading import complex_array, fail, parse_json, read_npz, real_array, text_scalar

#: Largest controller file read (bytes).
MAX_CONTROLLER_BYTES = 64 * 2**20
_REAL = ("A", "B", "C", "D", "K", "L", "state_scale")
_EIGENVALUES = ("closed_loop_eigenvalues", "regulator_eigenvalues", "estimator_eigenvalues")
_ARRAYS = _REAL + _EIGENVALUES + ("metadata",)


def save_controller(controller: LQGController, path: str | Path) -> Path:
    """Write ``controller`` to ``path`` (``.npz``) atomically.

    Parameters
    ----------
    controller : LQGController
    path : str or pathlib.Path
        Must end in ``.npz``.

    Returns
    -------
    pathlib.Path
    """
    path = check_output_path(path, "output", (".npz",))
    meta = {
        "format": FORMAT, "format_version": FORMAT_VERSION, "law": "lqg",
        "equations": "xc' = A xc + B y, v = C xc + D y",
        "sensor": controller.sensor, "sensors": list(controller.sensors),
        "input_units": [UNITS[controller.sensor]],
        "output_units": ["V"] * controller.c.shape[0],
        "rolloff_rad_s": controller.rolloff_rad_s,
        "regulated_modes": controller.regulated_modes,
        "filter_states": controller.filter_states, "sensor_noise": controller.sensor_noise,
        "sensor_noise_units": SENSOR_NOISE_UNITS[controller.sensor] + ", two-sided",
        "process_noise": controller.process_noise,
        "process_noise_units": "N/sqrt(Hz) at the disturbance input, two-sided",
        "q": controller.q.tolist(), "r": controller.r.tolist(),
        "voltage_scale_v": controller.voltage_scale, "normalisation": controller.normalisation,
        "input_names": list(controller.input_names),
        "output_names": list(controller.output_names),
        "state_names": list(controller.state_names),
        "units": {"y": "SI (m or m/s)", "v": "V", "K": "V per state unit",
                  "L": "state units per unit of y"},
        "model": controller.metadata,
    }
    arrays = dict(A=controller.a, B=controller.b, C=controller.c, D=controller.d,
                  K=controller.regulator_gain, L=controller.kalman_gain,
                  state_scale=controller.state_scale,
                  closed_loop_eigenvalues=controller.closed_loop_eigenvalues,
                  regulator_eigenvalues=controller.regulator_eigenvalues,
                  estimator_eigenvalues=controller.estimator_eigenvalues,
                  metadata=np.array(dumps_json(meta)))
    return write_atomic(path, lambda f: np.savez(f, **arrays))


def _metadata_object(path: Path, value: np.ndarray) -> dict:
    """The ``metadata`` array as a JSON object (strict JSON)."""
    meta = parse_json(text_scalar(path, "metadata", value, ControllerFileError),
                      f"{path}: metadata", ControllerFileError)
    if not isinstance(meta, dict):
        fail(ControllerFileError, path, "metadata: must be a JSON object")
    return meta


def _metadata(path: Path, value: np.ndarray) -> dict:
    meta = _metadata_object(path, value)
    if meta.get("format") != FORMAT or meta.get("format_version") != FORMAT_VERSION:
        fail(ControllerFileError, path,
             f"not an acld LQG controller of format version {FORMAT_VERSION} (format "
             f"{str(meta.get('format'))[:40]!r}, version "
             f"{str(meta.get('format_version'))[:20]!r})")
    return meta


def _names(meta: dict, key: str, count: int) -> tuple:
    names = meta.get(key)
    if not isinstance(names, list) or len(names) != count \
            or not all(isinstance(n, str) for n in names):
        raise ModelError(f"{key}: must be a list of {count} strings")
    return tuple(names)


def _weights(meta: dict, key: str, size: int) -> np.ndarray:
    value = meta.get(key)
    if not (isinstance(value, list) and len(value) == size
            and all(isinstance(row, list) and len(row) == size for row in value)):
        raise ModelError(f"{key}: must be a {size} x {size} list of lists")
    return np.array([[number(key, v) for v in row] for row in value])


def load_controller(path: str | Path) -> LQGController:
    """Read a controller written by :func:`save_controller` (or ``acld lqg``), checked.

    Parameters
    ----------
    path : str or pathlib.Path

    Returns
    -------
    LQGController

    Raises
    ------
    ControllerFileError
        If the file is missing, not a regular file, too large, not an acld LQG controller,
        or its arrays or metadata break a rule (shapes, types, finite values); one line.
    """
    path = Path(path)
    arrays = read_npz(path, _ARRAYS, MAX_CONTROLLER_BYTES, ControllerFileError,
                      "an acld LQG controller")
    meta = _metadata(path, arrays["metadata"])
    a, c = arrays["A"], arrays["C"]
    n = a.shape[0] if a.ndim == 2 and a.shape[0] >= 1 else 0
    m = c.shape[0] if c.ndim == 2 and c.shape[0] >= 1 else 0
    nf = meta.get("filter_states", 0)
    if not isinstance(nf, int) or isinstance(nf, bool) or not 0 <= nf < max(n, 1):
        fail(ControllerFileError, path,
             f"filter_states must be an integer in 0..{max(n - 1, 0)}, got {str(nf)[:20]!r}")
    real = _state_space_arrays(path, arrays, n, m, nf)
    eig = _eigenvalue_arrays(path, arrays)
    try:
        values = _lqg_settings(meta, n, m, nf)
    except ModelError as exc:
        fail(ControllerFileError, path, f"bad controller metadata ({exc})")
    return LQGController(
        a=real["A"], b=real["B"], c=real["C"], d=real["D"],
        regulator_gain=real["K"], kalman_gain=real["L"],
        regulator_eigenvalues=eig["regulator_eigenvalues"],
        estimator_eigenvalues=eig["estimator_eigenvalues"],
        closed_loop_eigenvalues=eig["closed_loop_eigenvalues"],
        state_scale=real["state_scale"], filter_states=nf, **values)


def _state_space_arrays(path: Path, arrays: dict, n: int, m: int, nf: int) -> dict:
    """``A, B, C, D, K, L, state_scale`` checked: shapes for ``n`` states (``nf`` of them
    the plant's filter), ``m`` voltages and one sensor; real, finite."""
    # States [xf; x_hat; xf_hat]: K and L act on the n - nf estimated ones (x_hat, xf_hat),
    # Q on x_hat alone (n - 2 nf).
    shapes = {"A": (n, n), "B": (n, 1), "C": (m, n), "D": (m, 1), "K": (m, n - nf),
              "L": (n - nf, 1), "state_scale": (n,)}
    for key, shape in shapes.items():
        if arrays[key].shape != shape or n < 1 or m < 1:
            fail(ControllerFileError, path,
                 f"{key} must have shape {shape} for a controller with {n} states and "
                 f"{m} voltages, got {arrays[key].shape}")
    real = {}
    for key, shape in shapes.items():
        if arrays[key].dtype.kind in "fiu" and not np.all(np.isfinite(arrays[key])):
            fail(ControllerFileError, path, f"{key} has non-finite entries")
        real[key] = real_array(path, key, arrays[key], shape, ControllerFileError)
    return real


def _eigenvalue_arrays(path: Path, arrays: dict) -> dict:
    """The three eigenvalue vectors, complex and finite."""
    eig = {}
    for key in _EIGENVALUES:
        if arrays[key].ndim != 1:
            fail(ControllerFileError, path, f"{key} must be a vector, got shape "
                                            f"{arrays[key].shape}")
        eig[key] = complex_array(path, key, arrays[key], arrays[key].shape,
                                 ControllerFileError)
    return eig


def _lqg_settings(meta: dict, n: int, m: int, nf: int) -> dict:
    """The :class:`LQGController` fields kept in the metadata, checked in this order
    (``ModelError``: the first rule broken)."""
    rolloff, regulated = meta.get("rolloff_rad_s"), meta.get("regulated_modes")
    return dict(
        sensor=one_of("sensor", meta.get("sensor"), SENSORS),
        sensor_noise=number("sensor_noise", meta.get("sensor_noise"), positive=True),
        process_noise=number("process_noise", meta.get("process_noise"), positive=True),
        q=_weights(meta, "q", n - 2 * nf), r=_weights(meta, "r", m),
        state_names=_names(meta, "state_names", n),
        input_names=_names(meta, "input_names", 1),
        output_names=_names(meta, "output_names", m),
        voltage_scale=number("voltage_scale_v", meta.get("voltage_scale_v"), positive=True),
        normalisation=_typed(meta.get("normalisation"), str, "normalisation: must be a string"),
        rolloff_rad_s=None if rolloff is None else number("rolloff_rad_s", rolloff,
                                                          positive=True),
        regulated_modes=None if regulated is None else integer("regulated_modes", regulated,
                                                               minimum=1),
        metadata=dict(_typed(meta.get("model", {}), dict, "model: must be a JSON object")))


def _typed(value, kind: type, rule: str):
    if not isinstance(value, kind):
        raise ModelError(rule)
    return value


def load_any_controller(path: str | Path):
    """Read a controller file of any law (``acld control --output``), checked.

    An LQG file (:data:`~acld.control.lqg.FORMAT`) gets every check of
    :func:`load_controller`; another law's file the same archive checks (size, no pickle,
    strict JSON) and real, finite ``A, B, C, D`` that chain for its sensors.

    Parameters
    ----------
    path : str or pathlib.Path

    Returns
    -------
    acld.control.laws.ControllerFile

    Raises
    ------
    ControllerFileError
        If the file breaks a rule; one line.
    """
    from acld.control.laws import FORMAT as LAW_FORMAT, ControllerFile

    path = Path(path)
    arrays = read_npz(path, ("A", "B", "C", "D", "metadata"), MAX_CONTROLLER_BYTES,
                      ControllerFileError, "an acld controller")
    meta = _metadata_object(path, arrays["metadata"])
    if meta.get("format") == FORMAT:
        ctrl = load_controller(path)
        return ControllerFile(a=ctrl.a, b=ctrl.b, c=ctrl.c, d=ctrl.d, law="lqg",
                              sensors=(ctrl.sensor,), metadata=meta)
    if meta.get("format") != LAW_FORMAT:
        fail(ControllerFileError, path,
             f"not an acld controller (format {str(meta.get('format'))[:40]!r})")
    sensors = meta.get("sensors")
    if not isinstance(sensors, list) or not sensors \
            or not all(isinstance(s, str) for s in sensors):
        fail(ControllerFileError, path, "sensors: must be a non-empty list of strings")
    a, c = arrays["A"], arrays["C"]
    n = a.shape[0] if a.ndim == 2 else 0
    m = c.shape[0] if c.ndim == 2 else 0
    p = len(sensors)
    shapes = {"A": (n, n), "B": (n, p), "C": (m, n), "D": (m, p)}
    real = {key: real_array(path, key, arrays[key], shape, ControllerFileError)
            for key, shape in shapes.items()}
    if m < 1:
        fail(ControllerFileError, path, f"C: must have at least one voltage row "
                                        f"(got shape {c.shape})")
    return ControllerFile(a=real["A"], b=real["B"], c=real["C"], d=real["D"],
                          law=str(meta.get("law", "")), sensors=tuple(sensors), metadata=meta)
