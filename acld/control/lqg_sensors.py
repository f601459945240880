"""Stage: control from sensors. The LQG law's measured outputs and their noises.

Any output of :mod:`acld.reduce.outputs` can be measured, one or several at once
(``"displacement@0.2,velocity@0.3,strain@0.1,charge"``): each is a row of the reduced
model's ``C`` found by name, in SI units (m, m/s, m/m, C).

Default noise of each sensor (two-sided spectral density, its unit per sqrt(Hz)). The
tip sensors keep theirs (:data:`acld.control.lqg.DEFAULT_SENSOR_NOISE`: a 1 um/sqrt(Hz)
laser triangulation sensor, and the same grade at 200 rad/s for the velocity). Any other
sensor gets the *same signal-to-noise ratio on the first mode* as the tip sensor of its
kind: its noise is the tip sensor's times ``|G_s,1(i w_1)| / |G_tip,1(i w_1)|``, the ratio
of the two outputs' first-mode responses to the disturbance force at that mode's
frequency ``w_1 = |lambda_1|`` (the velocity sensors against ``tip_velocity``, the others
against ``tip_displacement``). So a strain gauge near the root, whose microstrain carries
mode 1 as well as the laser carries the tip's micrometres, is trusted as much; the
estimator's speed, and its spillover, stay those of the default tip design. The reduced
model must carry the reference tip output for a default (``acld control`` adds both tip
outputs to the reduction); otherwise give ``sensor_noise``.

Roll-off: one second-order Butterworth low-pass per sensor, all at one corner
(:func:`rolloff_bank`).
"""

from __future__ import annotations

import numpy as np

from acld.checks import number
from acld.errors import ModelError

#: The tip sensor each kind of output takes its default noise from (by unit).
_REFERENCE = {"m/s": "tip_velocity"}


def sensor_list(sensor) -> tuple:
    """The sensors' spec items, in order: ``"a,b"`` or ``("a", "b")``.

    Parameters
    ----------
    sensor : str or sequence of str

    Returns
    -------
    tuple of str

    Raises
    ------
    ModelError
        For an empty, unknown or repeated item (:func:`acld.reduce.outputs.split_spec`).
    """
    from acld.reduce.outputs import split_spec

    if sensor is None or (not isinstance(sensor, str) and not len(sensor)):
        raise ModelError("sensor: give at least one measured output")
    try:
        items = split_spec(sensor)
    except ModelError as exc:
        raise ModelError(f"sensor: {str(exc).removeprefix('outputs: ')}") from None
    return tuple(canonical(t) for t in items)


def expand(reduced, sensors) -> tuple:
    """``sensors`` with ``charge`` replaced by each patch's own (``charge_1 ..``), as the
    model carries them.

    Parameters
    ----------
    reduced : acld.reduce.models.ReducedModel
    sensors : tuple of str

    Returns
    -------
    tuple of str
    """
    from acld.reduce.outputs import output_key

    out = []
    for s in sensors:
        if s == "charge":
            out += [k for k in map(output_key, reduced.output_names) if k.startswith("charge_")]
        else:
            out.append(s)
    if len(set(out)) != len(out):
        raise ModelError(f"sensor: {','.join(sensors)} names a patch's charge twice")
    return tuple(out)


def canonical(token: str) -> str:
    """A spec item as the models name it: ``"strain@0.10"`` -> ``"strain@0.1"`` (the
    position as :func:`acld.reduce.outputs.build_outputs` writes it).

    Parameters
    ----------
    token : str
        One checked spec item.

    Returns
    -------
    str
    """
    kind, at, where = token.partition("@")
    return f"{kind}@{float(where):.12g}" if at else token


def _first_mode_response(reduced, row: int) -> float:
    """``|C_row,1 (i w_1 I - A_1)^-1 G_1|``: output ``row``'s first-mode response to the
    disturbance force at ``w_1 = |lambda_1|`` (output units per N)."""
    w = float(np.abs(reduced.eigenvalues[0]))
    g = reduced.disturbance_input()[:2]
    mode = np.linalg.solve(1j * w * np.eye(2) - reduced.a[:2, :2], g)
    return float(abs(reduced.c[row, :2] @ mode))


def default_noise(reduced, sensor: str) -> float:
    """The default noise of ``sensor`` (module docstring).

    Parameters
    ----------
    reduced : acld.reduce.models.ReducedModel
        Carries ``sensor`` and, for a sensor other than the tip ones, its reference tip
        output.
    sensor : str

    Returns
    -------
    float
        Output units per sqrt(Hz), two-sided.

    Raises
    ------
    ModelError
        If the reference tip output is missing, or ``sensor`` does not see mode 1.
    """
    from acld.control.lqg import DEFAULT_SENSOR_NOISE
    from acld.reduce.outputs import output_unit

    if sensor in DEFAULT_SENSOR_NOISE:
        return DEFAULT_SENSOR_NOISE[sensor]
    row = reduced.output_row(sensor)
    reference = _REFERENCE.get(output_unit(reduced.output_names[row]), "tip_displacement")
    try:
        ref_row = reduced.output_row(reference)
    except ModelError:
        raise ModelError(f"sensor_noise: give it for {sensor} (its default is scaled from "
                         f"{reference}'s, which the model does not carry)") from None
    ratio = _first_mode_response(reduced, row) / _first_mode_response(reduced, ref_row)
    if not ratio > 0:
        raise ModelError(f"sensor: {sensor} does not see mode 1 (its first-mode response "
                         f"is 0): give sensor_noise, or another sensor")
    return DEFAULT_SENSOR_NOISE[reference] * ratio


def sensor_noises(reduced, sensors, sensor_noise) -> np.ndarray:
    """Each sensor's noise: ``sensor_noise`` (one value per sensor, or one value for a
    single sensor) or the defaults.

    Parameters
    ----------
    reduced : acld.reduce.models.ReducedModel
    sensors : tuple of str
    sensor_noise : float or sequence of float or None

    Returns
    -------
    numpy.ndarray, shape (len(sensors),)
    """
    if sensor_noise is None:
        return np.array([default_noise(reduced, s) for s in sensors])
    values = np.atleast_1d(np.asarray(sensor_noise, dtype=object)).tolist()
    if len(values) != len(sensors):
        raise ModelError(f"sensor_noise: give one value per sensor ({len(sensors)}: "
                         f"{', '.join(sensors)}), got {len(values)}")
    from acld.control.lqg import NOISE_RANGE

    return np.array([number("sensor_noise", v, positive=True, minimum=NOISE_RANGE[0],
                            maximum=NOISE_RANGE[1]) for v in values])


def rolloff_bank(corner_rad_s: float, count: int, order: int | None = None):
    """``count`` equal Butterworth low-passes (:func:`acld.control.lqg.rolloff_filter`),
    one per sensor, as one block-diagonal state space.

    Parameters
    ----------
    corner_rad_s : float
    count : int
    order : int, optional
        Poles of each filter (default :data:`acld.control.lqg.ROLLOFF_ORDER`).

    Returns
    -------
    tuple of numpy.ndarray
        ``(Af, Bf, Cf, Df)`` of ``count`` inputs and outputs.
    """
    import scipy.linalg as sla

    from acld.control.lqg import ROLLOFF_ORDER, rolloff_filter

    one = rolloff_filter(corner_rad_s, ROLLOFF_ORDER if order is None else order)
    return tuple(sla.block_diag(*([x] * count)) for x in one)
