"""Stage: control from a sensor. LQG = Kalman filter on the reduced model + the LQR gain.

The reduced model (``acld.reduce.models.ReducedModel``, scaled modal states ``x``) with the
disturbance force ``w`` (N, the model's disturbance input) as process noise and measured
outputs ``y`` (any of :mod:`acld.reduce.outputs`, one or several: the tip displacement in
m or velocity in m/s, a displacement, velocity or strain anywhere, a patch's charge; their
defaults noises in :mod:`acld.control.lqg_sensors`) with additive sensor noise ``n``::

    x' = A x + B_v v + G w,        y = C_s x + D_sv v + n

``w`` and ``n`` are independent white noises of intensities ``W = process_noise**2`` and
``V = diag(sensor_noise**2)`` (one per sensor): ``E[w(t) w(t + tau)] = W delta(tau)``. So ``process_noise`` is in
N/sqrt(Hz) and ``sensor_noise`` in m/sqrt(Hz) (displacement) or (m/s)/sqrt(Hz) (velocity),
both as two-sided spectral densities; a sensor sampled every ``dt`` seconds with
standard deviation ``sigma`` has ``V = sigma**2 dt``. Only the ratio of the two matters to
the gain.

Kalman gain: ``L = P C_s^T V^-1`` with ``P`` the stabilising solution of the dual CARE
``A P + P A^T - P C_s^T V^-1 C_s P + G W G^T = 0``, solved by :func:`acld.control.lqr.lqr`
on ``(A^T, C_s^T / sensor_noise, G G^T W, 1)`` (the output scaled by its noise, so the
equation is well scaled). Regulator gain: :func:`acld.control.lqr.design_lqr` (``Q`` on the
scaled modal states, ``R`` on the voltage in units of ``V_ref``).

Controller (input ``y`` in SI units, output ``v`` the patch voltages in V, state the
estimate of ``x`` in the reduced model's scaled units)::

    xc' = Ac xc + Bc y,   v = Cc xc + Dc y
    Ac = A - B_v K - L (C_s - D_sv K),  Bc = L,  Cc = -K,  Dc = 0

Robust default (issue 14): the design model is truncated, and the loop is closed on the full
GHM model, whose truncated modes the estimator never saw. Two measures keep those modes
out of the loop, both on by default and both checked by closing the loop on the full model:

roll-off (``rolloff``, default :data:`ROLLOFF_FACTOR` = 1.5)
    A second-order Butterworth low-pass ``F(s)`` on the sensor, with its corner at
    ``rolloff`` times the highest regulated mode's ``|lambda|``, is part of the controller,
    and the Kalman filter is designed for ``F(s) G(s)`` (frequency-shaped LQG): the filter's
    phase lag is known to the design inside the band, and the controller's gain falls as
    ``1/w^3`` instead of ``1/w`` above it, so the truncated modes (bending modes above the
    band, the nearly undamped axial modes at 1e5-1e6 rad/s) see far less feedback.
residual modes (``regulated_modes``)
    The design model may carry more modes than are regulated: the extra ones (``acld
    control --residual-modes``, default 4) are in the estimator but weighted by ``Q = 0``,
    so the regulator leaves them alone (``K = 0`` on them: they are stable and do not drive
    the regulated states) while the estimator no longer reads their response as the
    regulated modes' (observation spillover of the nearest truncated modes, the ones the
    roll-off reaches least).

Measured with ``python -m bench.random_beams`` (40 random beams, tip velocity sensor,
Q = I, R = 0.01, 4 modes): the old design (neither) is stable on the nominal full model on
15, roll-off alone on about 80% (exploration on 30 beams), both on 36 (35 also at 0.5x and
2x ``g_inf``). Four residual modes rather than two also keep the paper's three beams
stable with Q = 10 I. The loop is still closed on the full model before anything is
written (``acld control``): the rest are refused.

Controller with roll-off, states ``[xf; x_hat; xf_hat]`` (``xf`` the filter's own state,
driven by ``y``; ``x_hat, xf_hat`` the estimate of the augmented plant ``F G``)::

    xf' = Af xf + Bf y,  yf = Cf xf + Df y
    [x_hat; xf_hat]' = Ae [x_hat; xf_hat] + L yf,  v = -K x_hat

Margins (:mod:`acld.control.margins`, single voltage): the loop broken at the plant input,
``L(s) = -K_c(s) G(s)`` with ``G`` the voltage-to-sensor transfer function and ``K_c`` the
controller's (negative feedback convention: the loop is ``1 + L(s)``).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from acld.checks import integer, number, one_of
from acld.control.closedloop import feedback_matrix
from acld.control.lqr import METHODS, default_method, design_lqr, diagonal_weights, lqr
# The margins moved to acld.control.margins; re-exported for this module's callers.
from acld.control.margins import (Margins, lqg_margins, stability_margins,  # noqa: F401
                                  state_feedback_margins)
from acld.errors import ModelError, NumericalError
from acld.reduce.models import (TIP_DISPLACEMENT, TIP_VELOCITY, ReducedModel,
                                named_statespace)

#: Measured output -> row of the models' ``C``.
SENSORS = {"tip_displacement": TIP_DISPLACEMENT, "tip_velocity": TIP_VELOCITY}
#: Unit of each sensor's output (the controller's input).
UNITS = {"tip_displacement": "m", "tip_velocity": "m/s"}
#: Units of ``sensor_noise`` per sensor (two-sided spectral density).
SENSOR_NOISE_UNITS = {"tip_displacement": "m/sqrt(Hz)", "tip_velocity": "(m/s)/sqrt(Hz)"}
#: Default sensor noise (two-sided spectral density, SI units of the output per sqrt(Hz)):
#: 1 um/sqrt(Hz) is 0.1 mm RMS over a 5 kHz band, a low-cost laser triangulation sensor;
#: the velocity default is the same sensor grade at 200 rad/s (about structure 1's first
#: mode, 171 rad/s): 1e-6 m/sqrt(Hz) x 200 rad/s. Only the ratio to the process noise
#: shapes the gain: a small ratio makes a fast estimator, and spillover (acld.control.closedloop).
DEFAULT_SENSOR_NOISE = {"tip_displacement": 1e-6, "tip_velocity": 2e-4}
#: Range of either noise's spectral density (SI units per sqrt(Hz)): wide beyond any
#: sensor or disturbance, narrow enough that the ratio of the two, squared, is a float.
NOISE_RANGE = (1e-30, 1e30)
#: Default process noise (N/sqrt(Hz)): 0.1 N RMS over a 5 kHz band at the tip.
DEFAULT_PROCESS_NOISE = 1e-3
FORMAT = "acld-lqg-controller"
FORMAT_VERSION = 1
#: Default roll-off corner of the sensor filter, in units of the highest regulated mode's
#: ``|lambda|`` (module docstring). 1.5 was the best of 1.2, 1.5 and 2 on the random beams
#: (bench.random_beams); ``None`` gives the unfiltered (old, unsafe) design.
ROLLOFF_FACTOR = 1.5
#: Order of the roll-off filter (Butterworth): 2 (1/w^3 with the estimator's own 1/w).
ROLLOFF_ORDER = 2


def kalman_gain(a, c, g, process_noise: float, sensor_noise: float,
                method: str | None = None):
    """Steady-state Kalman filter of ``x' = A x + G w``, ``y = C x + n``.

    Parameters
    ----------
    a : array_like, shape (n, n)
        State matrix.
    c : array_like, shape (p, n)
        Measured outputs.
    g : array_like, shape (n,) or (n, q)
        Process-noise input.
    process_noise : float
        ``sqrt(W)``: each process noise has intensity ``W`` (input units squared per Hz,
        two-sided), the noises independent.
    sensor_noise : float
        ``sqrt(V)``: each output's noise has intensity ``V`` (output units squared per Hz).
    method : {None, "auto", "scipy", "slycot", "casadi"}
        Riccati solver (:func:`acld.control.lqr.lqr`); ``None``: the one default of every
        task, :func:`acld.control.lqr.default_method` (``"auto"``: SLICOT where installed,
        then SciPy where SLICOT's answer fails).

    Returns
    -------
    L : numpy.ndarray, shape (n, p)
        Gain, ``L = P C^T / V``.
    P : numpy.ndarray, shape (n, n)
        Steady error covariance, stabilising solution of
        ``A P + P A^T - P C^T C P / V + G G^T W = 0``.
    E : numpy.ndarray, shape (n,)
        Estimator eigenvalues, of ``A - L C``.

    Raises
    ------
    ModelError
        For a noise outside :data:`NOISE_RANGE` or mismatched shapes.
    NumericalError
        If the dual Riccati equation has no stabilising solution, or its solution cannot
        be verified (an extreme noise ratio).
    """
    return _estimator(a, c, g, process_noise, sensor_noise, method)[:3]


def _estimator(a, c, g, process_noise: float, sensor_noise: float, method):
    """:func:`kalman_gain`'s ``(L, P, E)`` and its Riccati solution."""
    low, high = NOISE_RANGE
    w = number("process_noise", process_noise, positive=True, minimum=low, maximum=high)
    v = number("sensor_noise", sensor_noise, positive=True, minimum=low, maximum=high)
    a = np.atleast_2d(np.asarray(a, dtype=float))
    c = np.atleast_2d(np.asarray(c, dtype=float))
    g = np.asarray(g, dtype=float).reshape(a.shape[0], -1)
    if c.shape[1] != a.shape[0]:
        raise ModelError(f"C: must have {a.shape[0]} columns, got shape {c.shape}")
    # Dual of the LQR: (A^T, C^T) with the output in units of its noise, which keeps the
    # equation well scaled (the output C in m per scaled state is about 1e-3). NOISE_RANGE
    # keeps w**2 and 1 / v finite.
    gain, p, solution = _dual(a, c, g, w, v, method)
    return gain, p, np.linalg.eigvals(a - gain @ c), solution


def _dual(a, c, g, w: float, v: float, method):
    """``(L, P, RiccatiSolution)``: the dual LQR of the filter."""
    try:
        solved = lqr(a.T, c.T / v, (g @ g.T) * w**2, np.eye(c.shape[0]), method=method)
        return solved[0].T / v, solved[1], solved.riccati
    except NumericalError:
        # A tiny process noise (1e-20 N/sqrt(Hz)) makes P nearly 0, which no relative check
        # can verify. The same equation for P / w^2 (C scaled by w / v, G G^T unscaled) has
        # an O(1) solution; on structure 1 both forms agree to 2e-11 where both solve.
        solved = lqr(a.T, c.T * (w / v), g @ g.T, np.eye(c.shape[0]), method=method)
        return solved[0].T * (w / v), solved[1] * w**2, solved.riccati


@dataclass(frozen=True)
class LQGController:
    """An LQG controller ``xc' = A xc + B y``, ``v = C xc + D y``.

    Attributes
    ----------
    a, b, c, d : numpy.ndarray
        ``(n, n)``, ``(n, p)``, ``(n_voltages, n)``, ``(n_voltages, p)``. Input ``y``: the
        ``p`` sensors' outputs in SI units (m, m/s, m/m, C); output: the patch voltages
        (V); state: the estimated reduced states (the reduced model's scaled units).
    sensor : str
        The sensors' spec, e.g. ``"tip_velocity"`` or ``"strain@0.05,charge_0"``.
    sensor_noise : float or tuple of float
        Noise spectral density of the sensor (module docstring), its unit per sqrt(Hz);
        one per sensor (a tuple) when there are several.
    process_noise : float
        N/sqrt(Hz).
    q, r : numpy.ndarray
        LQR weights (``Q`` on the scaled states, ``R`` on the voltage in ``V_ref``).
    regulator_gain : numpy.ndarray, shape (n_voltages, n)
        ``K`` (V per reduced state unit).
    kalman_gain : numpy.ndarray, shape (n, p)
        ``L`` (reduced state units per unit of the measured output).
    regulator_eigenvalues, estimator_eigenvalues : numpy.ndarray of complex
        Of ``A - B_v K`` and ``A - L C_s`` (1/s).
    closed_loop_eigenvalues : numpy.ndarray of complex
        Of the controller closed around the reduced model (1/s).
    state_names, input_names, output_names : tuple of str
    state_scale : numpy.ndarray
        Physical value of one unit of each estimated state.
    voltage_scale : float
        ``V_ref`` of ``R`` (V).
    normalisation : str
        The reduced model's state normalisation.
    rolloff_rad_s : float or None
        Corner of the sensor's roll-off filter (rad/s); ``None`` without one.
    regulated_modes : int or None
        Modes weighted by ``Q`` (the first ones); ``None``: all of the design model's.
    filter_states : int
        States of the roll-off filter (0 without one); the controller's state is
        ``[xf; x_hat; xf_hat]`` with ``filter_states`` in ``xf`` and in ``xf_hat``.
    metadata : dict
        The reduced model's metadata (configuration, reduction figures).
    riccati : dict
        ``{"regulator": ..., "estimator": ...}``: each Riccati solution's solver and
        verification figures (``RiccatiSolution.as_dict``); empty for a controller read
        from a file.
    """

    a: np.ndarray
    b: np.ndarray
    c: np.ndarray
    d: np.ndarray
    sensor: str
    sensor_noise: float
    process_noise: float
    q: np.ndarray
    r: np.ndarray
    regulator_gain: np.ndarray
    kalman_gain: np.ndarray
    regulator_eigenvalues: np.ndarray
    estimator_eigenvalues: np.ndarray
    closed_loop_eigenvalues: np.ndarray
    state_names: tuple
    input_names: tuple
    output_names: tuple
    state_scale: np.ndarray
    voltage_scale: float
    normalisation: str
    rolloff_rad_s: float | None = None
    regulated_modes: int | None = None
    filter_states: int = 0
    metadata: dict = field(default_factory=dict, compare=False)
    # (Not in the controller file, which keeps the gains, not how they were solved.)
    riccati: dict = field(default_factory=dict, compare=False)

    #: Name of the control law (``acld.control.laws``).
    law = "lqg"

    @property
    def sensor_row(self) -> int:
        """Row of a model's ``C`` that the controller reads (a tip sensor's, in a model
        with the default outputs; any other: ``model.output_row(name)``)."""
        if self.sensor not in SENSORS:
            raise ModelError(f"sensor_row: {self.sensor} has no fixed row; find it by name "
                             f"(model.output_row)")
        return SENSORS[self.sensor]

    @property
    def sensors(self) -> tuple:
        """The measured outputs, in the order of the controller's inputs."""
        return tuple(self.sensor.split(","))

    @property
    def input_units(self) -> tuple:
        """Each sensor's unit (``"m"``, ``"m/s"``, ``"m/m"``, ``"C"``)."""
        from acld.reduce.outputs import output_unit

        return tuple(output_unit(n) for n in self.input_names)

    def details(self) -> dict:
        """The law's figures for a controller file or ``--json``: noises, weights,
        roll-off and regulated modes."""
        noise = self.sensor_noise
        return {"sensor_noise": list(noise) if isinstance(noise, tuple) else [noise],
                "sensor_noise_units": [f"({u})/sqrt(Hz), two-sided" if "/" in u
                                       else f"{u}/sqrt(Hz), two-sided"
                                       for u in self.input_units],
                "process_noise": self.process_noise, "q": self.q.tolist(),
                "r": self.r.tolist(), "rolloff_rad_s": self.rolloff_rad_s,
                "regulated_modes": self.regulated_modes,
                "filter_states": self.filter_states,
                "voltage_scale_v": self.voltage_scale, "normalisation": self.normalisation}

    @property
    def sensor_rows(self) -> tuple:
        """Rows of a model's ``C`` that the controller reads, in input order."""
        return (self.sensor_row,)

    @property
    def n_states(self) -> int:
        """Number of controller states (the order of ``a``)."""
        return self.a.shape[0]

    def to_control(self):
        """This controller as a python-control ``StateSpace``, in SI units.

        Input: the measured output (m or m/s, :attr:`input_names`); outputs: the patch
        voltages (V, :attr:`output_names`); states: the estimated reduced states. The
        controller already holds the minus sign of ``v = -K x_hat``, so it closes the loop
        with *positive* feedback: ``control.feedback(plant, ctrl.to_control(), sign=1)``
        with ``plant`` from the patch voltages to the sensor. Needs python-control
        (``pip install 'acld[control]'``).

        Returns
        -------
        control.StateSpace

        Raises
        ------
        ModelError
            If python-control is not installed.
        """
        return named_statespace(self.a, self.b, self.c, self.d, self.input_names,
                                self.output_names, self.state_names)


def rolloff_filter(corner_rad_s: float, order: int = ROLLOFF_ORDER):
    """Butterworth low-pass of unit DC gain: ``(Af, Bf, Cf, Df)``.

    Parameters
    ----------
    corner_rad_s : float
        Corner frequency (rad/s), where the gain is ``1/sqrt(2)``.
    order : int
        Number of poles.

    Returns
    -------
    tuple of numpy.ndarray
        ``(order, order)``, ``(order, 1)``, ``(1, order)``, ``(1, 1)``.
    """
    import scipy.signal as ss

    w = number("corner_rad_s", corner_rad_s, positive=True)
    z, p, k = ss.buttap(order)
    return ss.zpk2ss(z, p * w, k * w ** order)


def _weights(reduced: ReducedModel, q, r, regulated_modes):
    """``(Q, R, regulated modes)``, ``Q`` padded with zeros over the residual modes."""
    n = reduced.n_states
    k = reduced.n_modes if regulated_modes is None else integer(
        "regulated_modes", regulated_modes, minimum=1, maximum=reduced.n_modes)
    q = np.asarray(q, dtype=float)
    if q.ndim == 1 and q.size == 2 * k and k < reduced.n_modes:
        q = np.concatenate([q, np.zeros(n - 2 * k)])
    q_matrix, r_matrix = diagonal_weights(reduced, q, r)
    if np.any(q_matrix[2 * k:, :] != 0):
        raise ModelError(f"q: the residual modes {k + 1}..{reduced.n_modes} are estimated "
                         f"only, their weights must be 0")
    return q_matrix, r_matrix, k


def design_lqg(reduced: ReducedModel, q, r, sensor="tip_displacement",
               sensor_noise=None, process_noise: float = DEFAULT_PROCESS_NOISE,
               method: str | None = "auto", rolloff: float | None = ROLLOFF_FACTOR,
               regulated_modes: int | None = None) -> LQGController:
    """LQG on a reduced model: the LQR gain on the Kalman filter's estimate.

    Parameters
    ----------
    reduced : ReducedModel
        Design model; its disturbance input carries the process noise.
    q : array_like
        ``Q``: ``(n, n)`` or its ``n`` diagonal entries (scaled modal states), or the
        ``2 regulated_modes`` entries of the regulated states (zeros added).
    r : array_like or float
        ``R`` on the voltages in units of ``reduced.voltage_scale``.
    sensor : str or sequence of str
        The measured outputs, outputs of ``reduced`` (:mod:`acld.reduce.outputs`:
        ``"tip_velocity"``, ``"strain@0.05,charge_0"``, ...), in SI units.
    sensor_noise : float or sequence of float, optional
        ``sqrt(V)`` of each sensor, in its unit per sqrt(Hz) (one value per sensor);
        default :data:`DEFAULT_SENSOR_NOISE` for a tip sensor, the same first-mode
        signal-to-noise ratio for any other (:mod:`acld.control.lqg_sensors`).
    process_noise : float
        ``sqrt(W)`` of the disturbance force (N/sqrt(Hz)).
    method : {"auto", None, "scipy", "slycot", "casadi"}
        Riccati solver of both equations; ``"auto"`` (or ``None``), the one default of
        every Riccati solve (:func:`acld.control.lqr.default_method`): SLICOT, then SciPy
        where SLICOT finds no stabilising solution or its answer fails the verification
        (as SLICOT's ``SB02MD`` does for the roll-off filter's Kalman equation on
        structure 1, "less than n stable eigenvalues").
    rolloff : float or None
        Corner of each sensor's roll-off filter in units of the highest regulated mode's
        ``|lambda|`` (module docstring); ``None``: no filter (the unsafe old design).
    regulated_modes : int, optional
        The first this many modes are regulated; the rest of ``reduced``'s modes are
        residual modes, estimated but weighted by ``Q = 0``. Default: all.

    Returns
    -------
    LQGController

    Raises
    ------
    ModelError
        For a bad argument (a non-zero weight on a residual mode, a sensor the model does
        not carry included).
    NumericalError
        If either Riccati equation has no stabilising solution.
    """
    from acld.control.lqg_sensors import expand, sensor_list, sensor_noises

    sensors = expand(reduced, sensor_list(sensor))
    method = default_method() if method is None else one_of("method", method, METHODS)
    process_noise = number("process_noise", process_noise, positive=True)
    rows = [reduced.output_row(s) for s in sensors]  # by name: a model may carry others
    noise = sensor_noises(reduced, sensors, sensor_noise)
    q_matrix, r_matrix, n_reg = _weights(reduced, q, r, regulated_modes)
    regulator = design_lqr(reduced, q_matrix, r_matrix, method=method)
    k, e_reg = regulator[0], regulator[2]
    corner = None if rolloff is None else number("rolloff", rolloff, positive=True) * float(
        np.abs(reduced.eigenvalues[n_reg - 1]))
    plant, filt = _estimator_plant(reduced, rows, corner)
    nf = 0 if filt is None else filt[0].shape[0]
    k = np.hstack([k, np.zeros((reduced.n_voltages, nf))])
    a, b, c, d, g = plant
    # Each output in units of its own noise: one scalar noise for the scaled outputs.
    gain, _, e_est, estimator = _estimator(a, c / noise[:, None], g, process_noise, 1.0,
                                           method)
    gain = gain / noise[None, :]
    ac, bc, cc = _controller_matrices(plant, k, gain, filt)
    b_v = reduced.b[:, reduced.voltage_columns]
    dc = np.zeros((reduced.n_voltages, len(rows)))
    e_cl = np.linalg.eigvals(feedback_matrix(reduced.a, b_v, reduced.c[rows],
                                             reduced.d[rows][:, reduced.voltage_columns],
                                             ac, bc, cc, dc))
    filter_names = tuple(f"sensor filter state {i}" for i in range(nf))
    names = (filter_names + tuple(f"estimated {s}" for s in reduced.state_names)
             + tuple(f"estimated {s}" for s in filter_names))
    scale = np.concatenate([np.ones(nf), np.asarray(reduced.state_scale, dtype=float),
                            np.ones(nf)])
    return LQGController(
        a=ac, b=bc, c=cc, d=dc, sensor=",".join(sensors),
        sensor_noise=float(noise[0]) if len(sensors) == 1 else tuple(noise.tolist()),
        process_noise=process_noise, q=q_matrix, r=r_matrix, regulator_gain=k,
        kalman_gain=gain, regulator_eigenvalues=e_reg, estimator_eigenvalues=e_est,
        closed_loop_eigenvalues=e_cl, state_names=names,
        input_names=tuple(reduced.output_names[i] for i in rows),
        output_names=tuple(reduced.input_names[reduced.voltage_columns]),
        state_scale=scale, voltage_scale=float(reduced.voltage_scale),
        normalisation=reduced.normalisation, rolloff_rad_s=corner,
        regulated_modes=None if n_reg == reduced.n_modes else n_reg, filter_states=nf,
        metadata=dict(reduced.metadata),
        riccati={"regulator": regulator.riccati.as_dict(), "estimator": estimator.as_dict()})


def _estimator_plant(reduced, rows, corner):
    """``((A, B, C, D, G), filter)``: the plant the Kalman filter is designed for, ``G``
    (the reduced model, sensors ``rows``) or ``F G`` with one roll-off filter ``F`` per
    sensor at ``corner`` rad/s (``filter`` its ``(Af, Bf, Cf, Df)``; ``None`` without)."""
    from acld.control.lqg_sensors import rolloff_bank

    b_v = reduced.b[:, reduced.voltage_columns]
    c_s, d_sv = reduced.c[rows], reduced.d[rows][:, reduced.voltage_columns]
    g = reduced.disturbance_input()[:, None]
    if corner is None:
        return (reduced.a, b_v, c_s, d_sv, g), None
    af, bf, cf, df = filt = rolloff_bank(corner, len(rows))
    n, nf = reduced.n_states, af.shape[0]
    a = np.block([[reduced.a, np.zeros((n, nf))], [bf @ c_s, af]])
    b = np.vstack([b_v, bf @ d_sv])
    return (a, b, np.hstack([df @ c_s, cf]), df @ d_sv, np.vstack([g, np.zeros((nf, 1))])), filt


def _controller_matrices(plant, k, gain, filt):
    """``(Ac, Bc, Cc)`` of the estimator plus regulator, ``v = -K x_hat``; with a roll-off
    filter in front of the estimator the state is ``[xf; x_hat; xf_hat]``."""
    a, b, c, d, _ = plant
    ac, bc, cc = a - b @ k - gain @ (c - d @ k), gain, -k
    if filt is None:
        return ac, bc, cc
    af, bf, cf, df = filt
    nf, ne = af.shape[0], ac.shape[0]
    ac = np.block([[af, np.zeros((nf, ne))], [bc @ cf, ac]])
    return ac, np.vstack([bf, bc @ df]), np.hstack([np.zeros((k.shape[0], nf)), cc])
