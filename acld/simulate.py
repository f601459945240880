"""Stage: simulate. Time responses of a reduced model, open or closed loop.

Discretisation is an exact zero-order hold: ``[[A, B], [0, 0]]`` exponentiated over one
step. With state feedback ``u = -K x`` (``K`` in volts per state unit when built by
:func:`acld.control.design_lqr`) the loop is closed before discretising, so the free
response is exact at the samples.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

from .errors import ModelError
from .models import ReducedModel

#: Settling band: the response stays within this fraction of its peak from then on.
SETTLING_BAND = 0.02


@dataclass(frozen=True)
class Response:
    """A sampled response.

    Attributes
    ----------
    time_s : numpy.ndarray, shape (n,)
    states : numpy.ndarray, shape (n, n_states)
    tip_displacement_m, tip_velocity_m_s : numpy.ndarray, shape (n,)
    voltage_v : numpy.ndarray, shape (n,)
        Control voltage of the first patch (zero in open loop).
    disturbance_n : numpy.ndarray, shape (n,)
    """

    time_s: np.ndarray
    states: np.ndarray
    tip_displacement_m: np.ndarray
    tip_velocity_m_s: np.ndarray
    voltage_v: np.ndarray
    disturbance_n: np.ndarray

    @property
    def dt(self) -> float:
        return float(self.time_s[1] - self.time_s[0])


def zoh(a: np.ndarray, b: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact zero-order-hold discretisation.

    Parameters
    ----------
    a, b : numpy.ndarray
        Continuous ``(A, B)``.
    dt : float
        Step (s).

    Returns
    -------
    tuple of numpy.ndarray
        ``(A_d, B_d)``.
    """
    n, m = b.shape
    block = np.zeros((n + m, n + m))
    block[:n, :n], block[:n, n:] = a, b
    e = sla.expm(block * dt)
    return e[:n, :n], e[:n, n:]


def _check_time(duration: float, dt: float) -> int:
    if not (dt > 0 and np.isfinite(dt)):
        raise ModelError(f"dt: must be positive, got {dt!r}")
    if not (duration > dt and np.isfinite(duration)):
        raise ModelError(f"duration: must exceed dt ({dt:g} s), got {duration!r}")
    return int(round(duration / dt)) + 1


def simulate(model: ReducedModel, gain: np.ndarray | None, disturbance_n: np.ndarray,
             dt: float, x0: np.ndarray | None = None) -> Response:
    """Response to a sampled disturbance force (held over each step).

    Parameters
    ----------
    model : ReducedModel
    gain : numpy.ndarray or None
        ``K`` (volts per state unit, shape ``(n_voltages, n_states)``); ``None``: open loop.
    disturbance_n : numpy.ndarray, shape (n,)
        Force at the disturbance input (N) at each sample.
    dt : float
        Sample period (s).
    x0 : numpy.ndarray, optional
        Initial state (default zero).

    Returns
    -------
    Response
    """
    f = np.asarray(disturbance_n, dtype=float)
    if f.ndim != 1 or f.size < 2:
        raise ModelError("disturbance: must be a 1-D sequence of at least 2 samples")
    if not (dt > 0 and np.isfinite(dt)):
        raise ModelError(f"dt: must be positive, got {dt!r}")
    nv = model.n_voltages
    a_cl = model.a if gain is None else model.a - model.b[:, :nv] @ gain
    ad, bd = zoh(a_cl, model.b[:, nv:], dt)
    x = np.zeros((f.size, model.a.shape[0]))
    x[0] = 0.0 if x0 is None else x0
    for k in range(f.size - 1):
        x[k + 1] = ad @ x[k] + bd[:, 0] * f[k]
    return _response(model, gain, x, f, dt)


def free_vibration(model: ReducedModel, gain: np.ndarray | None, tip_force_n: float = 1.0,
                   duration: float = 1.0, dt: float = 1e-4) -> Response:
    """Free vibration after a static tip load is released at ``t = 0`` (paper Figs. 9-11).

    Parameters
    ----------
    model : ReducedModel
    gain : numpy.ndarray or None
        ``K`` in volts per state unit; ``None`` for the open loop.
    tip_force_n : float
        The static load (N) at the disturbance input before release.
    duration, dt : float
        Length and sample period (s).

    Returns
    -------
    Response
    """
    n = _check_time(duration, dt)
    nv = model.n_voltages
    x0 = -np.linalg.solve(model.a, model.b[:, nv]) * tip_force_n  # static equilibrium
    a_cl = model.a if gain is None else model.a - model.b[:, :nv] @ gain
    step = sla.expm(a_cl * dt)
    x = np.empty((n, x0.size))
    x[0] = x0
    for k in range(n - 1):
        x[k + 1] = step @ x[k]
    return _response(model, gain, x, np.zeros(n), dt)


def _response(model, gain, x, force, dt) -> Response:
    nv = model.n_voltages
    u = np.zeros((x.shape[0], nv)) if gain is None else -(x @ gain.T)
    inputs = np.column_stack([u, force])
    y = x @ model.c.T + inputs @ model.d.T
    return Response(time_s=np.arange(x.shape[0]) * dt, states=x, tip_displacement_m=y[:, 0],
                    tip_velocity_m_s=y[:, 1], voltage_v=u[:, 0], disturbance_n=force)


def settling_time(time_s: np.ndarray, signal: np.ndarray, band: float = SETTLING_BAND) -> float:
    """Time after which ``|signal|`` stays below ``band * max|signal|``.

    Parameters
    ----------
    time_s, signal : numpy.ndarray
    band : float
        Fraction of the peak.

    Returns
    -------
    float
        Seconds; ``inf`` if it has not settled by the last sample.
    """
    mag = np.abs(signal)
    above = np.flatnonzero(mag > band * mag.max())
    if above.size == 0:
        return 0.0
    if above[-1] == mag.size - 1:
        return float("inf")
    return float(time_s[above[-1] + 1])


def voltage_spectrum(response: Response) -> tuple[np.ndarray, np.ndarray]:
    """Single-sided amplitude spectrum of the control voltage (paper Fig. 13).

    Parameters
    ----------
    response : Response

    Returns
    -------
    frequencies_hz, amplitude_v : numpy.ndarray
    """
    v = response.voltage_v
    amp = np.abs(np.fft.rfft(v)) / v.size
    amp[1:] *= 2.0
    return np.fft.rfftfreq(v.size, response.dt), amp
