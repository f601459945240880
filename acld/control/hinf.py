"""Stage: control, robust. An H-infinity controller whose robustness to the truncated modes
is certified by the small-gain theorem (issue 14).

The design model ``G_r`` (voltages to sensors) is the truncated modal model; the full GHM
model is ``G = G_r + Delta``. ``Delta(i w)`` is measured on the full model
(:func:`acld.control.response.plant_frequency_response`, exact) on a grid
(:func:`error_grid`: a log grid from 1/10 of the lowest retained ``|lambda|`` past every mode
of the full model, at least 100 times the highest retained one, plus 9 points within 10
half-power bandwidths of every mode of the full model, so that each truncated resonance's
peak is on it).

Two parts answer it. Up to :data:`WEIGHT_SPAN` (10) times the highest retained ``|lambda|``
(the bending band and the next bending modes) a scalar weight

    W(s) = k ((s + w_z) / (s + w_p))^r,   w_p / w_z in {10, 100},  r in {2, 3, 4}

bounds it, ``|W(i w)| >= sigma_max(Delta(i w))`` at every grid point there (``k`` the least
such factor; of the candidates the one that leaves ``|W|`` smallest over the retained band,
the next one where the solver fails). Above, the nearly undamped axial modes of the piezo
and the bare spans (``|Delta|`` up to 1e5 times its in-band size, 40-200 times the top
mode) are left to a roll-off: a Butterworth low-pass of order :data:`ROLLOFF_ORDER` per
sensor at :data:`ROLLOFF_FACTOR` times the top mode, part of the controller and of the
design plant. (A weight that also covered those peaks spanned 1e8 from band to top, and
the solver refused 22 of 40 random beams; the few it accepted damped mode 1 by 1.02x.)

With the controller ``v = K y`` (positive feedback, the filters included) the loop on
``G_r + Delta`` is stable for every stable ``Delta`` below the bound when the nominal loop
is and ``sigma(Delta) sigma(M) < 1`` at every frequency, ``M = K (I - G_r K)^-1`` (small
gain). The certificate, :attr:`HinfController.small_gain_bound`, is ``max_w B(w)
sigma(M(i w))`` over the grid with ``B = max(|W|, sigma(Delta))`` within the span and
``B = sigma(Delta)`` above it (the measured error itself: the bound at every frequency
checked); with ``gamma < 1`` robust stability is certified on the grid. The generalised
plant

    z1 = rho x / p,  z2 = W v / (y_ref eta),  y = G_r v + G_d f_ref f + eta F n (+ small)

(``x`` the modal states, each mode scaled so that its voltage input and sensor output are
of one size, ``p`` each mode's open-loop peak from the force ``f_ref`` whose largest sensor
response is ``y_ref``, the largest ``|G_r| V_ref``; ``n`` the uncertainty channel, entering
before the roll-off ``F`` at level ``eta`` = :data:`NOISE_LEVEL`, so that ``n -> z2`` is
``W M``; a small force on every state and a small noise after ``F`` keep SLICOT's rank
tests satisfied) is solved by SLICOT's ``sb10fd`` (python-control's H-infinity backend,
through slycot) at ``gamma = 1`` for the largest performance weight ``rho`` it admits (a log
scan of :data:`RHO_SCAN` points, then a bisection); time is scaled by the top mode, and
the weight's and the filters' states are balanced, for the solver.

Measured (``python -m bench.random_beams --law hinf``, 40 random beams, tip velocity, 4
modes): an admissible, certified controller on 40/40 (was 18/40), every loop stable on the
full model at 0.5x, 1x and 2x ``g_inf``, median first-mode damping 3.5x the open loop's
(was 1.02x). ``eta`` = 0.3 was the best of 1, 0.3, 0.1 and 0.03 on 12 of them (median 1.5x,
3.6x, 3.4x, 1.8x). The loop is closed on the full model anyway before anything is written.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

# The weight and the grid live in acld.control.hinf_weight; their names are found here too.
from acld.control.hinf_weight import (UncertaintyWeight, error_grid,  # noqa: F401
                                      fit_weight, modal_peaks, weight_candidates)
from acld.errors import NumericalError

#: Weights tried, the smallest over the band first, until one gives an admissible
#: controller (a weight spanning 1e8 from band to high frequency can fail the solver's
#: rank tests where the next one does not).
WEIGHT_TRIES = 4
#: The weight bounds the truncation error up to this multiple of the highest retained
#: ``|lambda|`` (the bending band and the next bending modes; module docstring).
WEIGHT_SPAN = 10.0
#: The controller's roll-off on each sensor: Butterworth of this order, corner at
#: ROLLOFF_FACTOR times the highest retained ``|lambda|``.
ROLLOFF_ORDER = 2
ROLLOFF_FACTOR = 2.0
#: The small force on every modal state of the generalised plant, relative to the tip
#: force's largest entry (:func:`_generalised_plant`).
STATE_NOISE = 1e-3
#: Level of the uncertainty's channel in the sensors, in units of ``y_ref`` (z2 is divided
#: by it, so n -> z2 stays W K S): below 1 it lets the noise excite the modes less.
NOISE_LEVEL = 0.3
#: The noise after the roll-off filters, relative to NOISE_LEVEL.
AFTER_NOISE = 1e-2
#: Range and steps of the bisection on the performance weight ``rho``.
RHO_RANGE = (1e-4, 1e4)
RHO_SCAN = 17
RHO_STEPS = 8


@dataclass(frozen=True)
class HinfController:
    """An H-infinity controller ``xc' = A xc + B y``, ``v = C xc + D y`` (SI units).

    Attributes
    ----------
    a, b, c, d : numpy.ndarray
    sensors : tuple of str
    sensor_rows : tuple of int
        Rows of a model's ``C`` it reads.
    weight : UncertaintyWeight
    gamma : float
        Closed-loop H-infinity norm of the generalised plant with the controller.
    rho : float
        Performance weight on the scaled modal states.
    small_gain : float
        ``max_w sigma(Delta) sigma(K (I - G_r K)^-1)`` on the grid, with the measured
        error ``Delta``.
    small_gain_bound : float
        The same with the bound ``max(|W|, sigma(Delta))`` up to :data:`WEIGHT_SPAN` times
        the top mode and ``sigma(Delta)`` above: below 1 certifies robust stability on
        the grid (module docstring).
    rolloff_rad_s : float
        Corner of the sensors' roll-off filters (rad/s).
    grid_points : int
        Frequencies the error and the small-gain figures were checked at.
    input_names, input_units, output_names, output_units, state_names : tuple of str
    metadata : dict
    """

    a: np.ndarray
    b: np.ndarray
    c: np.ndarray
    d: np.ndarray
    sensors: tuple
    sensor_rows: tuple
    weight: UncertaintyWeight
    gamma: float
    rho: float
    small_gain: float
    small_gain_bound: float
    rolloff_rad_s: float
    grid_points: int
    input_names: tuple
    input_units: tuple
    output_names: tuple
    output_units: tuple
    state_names: tuple
    metadata: dict = field(default_factory=dict, compare=False)

    #: Name of the control law.
    law = "hinf"

    @property
    def n_states(self) -> int:
        return self.a.shape[0]

    def details(self) -> dict:
        """The design's figures for the JSON output and the controller file."""
        w = self.weight
        return {"gamma": self.gamma, "rho": self.rho, "small_gain": self.small_gain,
                "small_gain_bound": self.small_gain_bound,
                "robust_stability_certified": bool(self.gamma < 1
                                                   and self.small_gain_bound < 1),
                "rolloff_rad_s": self.rolloff_rad_s, "grid_points": self.grid_points,
                "weight": {"gain": w.gain, "zero_rad_s": w.zero_rad_s,
                           "pole_rad_s": w.pole_rad_s, "order": w.order,
                           "max_truncation_error": w.max_error,
                           "band_bound": w.band_bound}}


def _generalised_plant(reduced, rolloff_rows, weight, rolloff, rho, y_ref, w0):
    """``(A, B, C, D)`` of the generalised plant in scaled time (module docstring), the
    sensors seen through the roll-off filters ``F`` (the controller reads ``F y``)."""
    rows = rolloff_rows
    n, m, p = reduced.n_states, reduced.n_voltages, len(rows)
    v_ref = reduced.voltage_scale
    aw1, bw1, cw1, dw1 = weight.state_space()
    r = aw1.shape[0]
    # The weight's states scaled by sqrt(w0), so that its B and C are of one size in
    # scaled time too (the plant's A and B are divided by w0 below).
    aw, bw = np.kron(np.eye(m), aw1), np.kron(np.eye(m), bw1) * np.sqrt(w0)
    cw, dw = np.kron(np.eye(m), cw1) / np.sqrt(w0), np.kron(np.eye(m), dw1)
    nw = aw.shape[0]
    af, bf, cf, df = rolloff
    nf = af.shape[0]
    # Each mode's states scaled so that its voltage input and sensor output are of one
    # size (a diagonal change of coordinates, which leaves the modal A and the controller
    # unchanged): the solver's rank tests then see every mode alike, where the raw
    # entries span 1e-8..1e5 on these beams.
    b_raw = reduced.b[:, reduced.voltage_columns] * v_ref
    c_raw = reduced.c[list(rows)] / y_ref
    t = _mode_scaling(b_raw, c_raw, reduced.n_modes)
    b_v = t[:, None] * b_raw
    c_s = c_raw / t[None, :]
    # The force in units of f_ref, the force whose largest response at the sensors is
    # y_ref (the response to V_ref): a tip force in N drives the sensors 1e2-1e6 times
    # harder at a lightly damped resonance, and f -> z2 = W K S G_d would then forbid any
    # gain. z1 weighs each mode's states by its open-loop peak from that force, so that
    # f -> z1 is rho at each mode's peak.
    f_ref = y_ref / _force_peak(reduced, rows)
    g_d = t[:, None] * reduced.disturbance_input()[:, None] * f_ref
    peaks = t * np.repeat(modal_peaks(reduced), 2) * f_ref
    d_s = reduced.d[list(rows)][:, reduced.voltage_columns] * v_ref / y_ref
    a = np.block([[reduced.a, np.zeros((n, nf + nw))],
                  [bf @ c_s, af, np.zeros((nf, nw))],
                  [np.zeros((nw, n + nf)), aw]])
    # Besides the tip force, a small force on every scaled modal state (STATE_NOISE of
    # the largest entry of the force's or the voltages' input): every mode stays
    # reachable from w, which the solver's rank test of [A - i w I, B1; C2, D21] needs.
    extra = STATE_NOISE * float(max(np.abs(g_d).max(), np.abs(b_v).max())) * np.eye(n)
    # The uncertainty's output enters the sensors before the roll-off (level eta), so
    # that n -> z2 is W K (I - G_r K)^-1 with K the whole controller (filters included);
    # a second, smaller noise after the filters gives D21 full row rank.
    eta = NOISE_LEVEL
    b1 = np.block([[g_d, extra, np.zeros((n, 2 * p))],
                   [np.zeros((nf, 1 + n)), eta * bf, np.zeros((nf, p))],
                   [np.zeros((nw, 1 + n + 2 * p))]])
    b2 = np.vstack([b_v, bf @ d_s, bw])
    # z1 weighs every scaled modal state: it also keeps the lightly damped modes
    # observable from z, which the solver's rank test needs.
    per_state = rho / peaks
    c1 = np.block([[np.diag(per_state), np.zeros((n, nf + nw))],
                   [np.zeros((m, n + nf)), cw * v_ref / y_ref / eta]])
    d12 = np.vstack([np.zeros((n, m)), dw * v_ref / y_ref / eta])
    c2 = np.hstack([df @ c_s, cf, np.zeros((p, nw))])
    d21 = np.hstack([np.zeros((p, 1 + n)), eta * df, eta * AFTER_NOISE * np.eye(p)])
    d = np.block([[np.zeros((n + m, 1 + n + 2 * p)), d12], [d21, df @ d_s]])
    return a / w0, np.hstack([b1, b2]) / w0, np.vstack([c1, c2]), d, r


def _mode_scaling(b_raw, c_raw, n_modes: int) -> np.ndarray:
    """Per state, ``sqrt(|C_k| / |B_k|)`` of its mode ``k`` (1 for a mode that is not
    both driven and seen)."""
    t = np.ones(b_raw.shape[0])
    for k in range(n_modes):
        sl = slice(2 * k, 2 * k + 2)
        nb, nc = np.linalg.norm(b_raw[sl]), np.linalg.norm(c_raw[:, sl])
        if nb > 0 and nc > 0:
            t[sl] = np.sqrt(nc / nb)
    return t


def _force_peak(reduced, rows) -> float:
    """Largest ``|G_d(i |lambda_k|)|`` of the sensors over the retained modes (sensor
    units per N of the tip force)."""
    from acld.reduce.statespace import frequency_response

    g_d = reduced.disturbance_input()[:, None]
    resp = frequency_response(reduced.a, g_d, reduced.c[list(rows)],
                              np.zeros((len(rows), 1)),
                              np.abs(reduced.eigenvalues) / (2 * np.pi))
    return float(np.abs(resp).max())


def _synthesise(plant, m, p):
    """SLICOT ``sb10fd`` at ``gamma = 1``; ``None`` when no admissible controller."""
    from slycot import sb10fd
    from slycot.exceptions import SlycotArithmeticError, SlycotParameterError

    a, b, c, d = plant
    try:
        ak, bk, ck, dk, _ = sb10fd(a.shape[0], b.shape[1], c.shape[0], m, p, 1.0, a, b, c, d)
    except (SlycotArithmeticError, SlycotParameterError, ValueError):
        return None
    return ak, bk, ck, dk


def design_hinf(reduction, sensors=("tip_velocity",)) -> HinfController:
    """H-infinity design on ``reduction.reduced`` robust to its truncation error.

    Parameters
    ----------
    reduction : acld.pipeline.Reduction
        The full model (``reduction.full``) gives the truncation error.
    sensors : sequence of str
        Measured outputs (``acld.control.lqg.SENSORS``).

    Returns
    -------
    HinfController

    Raises
    ------
    ModelError
        For an unknown sensor or a reduced model without its full model's modes.
    NumericalError
        If no performance weight gives an admissible controller.
    """
    from acld.checks import one_of
    from acld.control.lqg import SENSORS, UNITS

    sensors = tuple(one_of("sensor", s, SENSORS) for s in sensors)
    reduced = reduction.reduced
    rows = tuple(reduced.output_row(s) for s in sensors)
    m = reduced.n_voltages
    omega, error, g_r = _truncation_error(reduction, sensors, rows)
    size = np.abs(reduced.eigenvalues)
    top = float(size.max())
    span = omega <= WEIGHT_SPAN * top
    # Realised in time scaled by the top mode (corner ROLLOFF_FACTOR), then scaled back:
    # its B and C stay of one size in the solver's units (the real-time realisation's B
    # carries corner^2 = 1e8).
    af, bf, cf, df = rolloff_bank(ROLLOFF_FACTOR, len(rows))
    rolloff = (af * top, bf * top, cf, df)
    y_ref = float(np.abs(g_r).max()) * reduced.voltage_scale
    candidates = weight_candidates(error[span], omega[span], (size.min(), top))
    for weight in candidates[:WEIGHT_TRIES]:
        setup = (reduced, rows, weight, rolloff, y_ref, top)
        found = _scan_rho(lambda rho: _attempt(setup, rho))
        if found is not None:
            break
    if found is None:
        weight = candidates[0]
        raise NumericalError(f"hinf: no admissible controller at gamma = 1 for any "
                             f"performance weight in {RHO_RANGE[0]:g}..{RHO_RANGE[1]:g} "
                             f"(truncation error up to {weight.max_error:.3g} below "
                             f"{WEIGHT_SPAN:g} x the top mode, weight {weight.band_bound:.3g} "
                             f"over the retained band)")
    rho, scaled, gp = found
    a, b, c, d = _si_controller(scaled, rolloff, reduced.voltage_scale, y_ref, top)
    gamma = _closed_loop_norm(gp[:4], scaled, m, len(rows))
    mm = _sensitivity_map(_Plain(a, b, c, d), g_r, omega)
    # The bound at every frequency checked: the weight where it was fitted, the
    # measured error itself above (where the controller's roll-off answers it).
    bound = np.where(span, np.maximum(weight.magnitude(omega), error), error)
    names = tuple(f"sensor filter state {i}" for i in range(rolloff[0].shape[0])) + tuple(
        f"controller state {i}" for i in range(scaled[0].shape[0]))
    return HinfController(
        a=a, b=b, c=c, d=d, sensors=sensors, sensor_rows=rows, weight=weight, gamma=gamma,
        rho=rho, small_gain=float(np.max(error * mm)),
        small_gain_bound=float(np.max(bound * mm)), rolloff_rad_s=ROLLOFF_FACTOR * top,
        grid_points=int(omega.size),
        input_names=tuple(reduced.output_names[r] for r in rows),
        input_units=tuple(UNITS[s] for s in sensors),
        output_names=tuple(reduced.input_names[reduced.voltage_columns]),
        output_units=("V",) * m, state_names=names, metadata=dict(reduced.metadata))


def rolloff_bank(corner_rad_s: float, count: int):
    """One Butterworth low-pass of order :data:`ROLLOFF_ORDER` per sensor
    (:func:`acld.control.lqg_sensors.rolloff_bank`).

    Parameters
    ----------
    corner_rad_s : float
    count : int

    Returns
    -------
    tuple of numpy.ndarray
    """
    from acld.control.lqg_sensors import rolloff_bank as bank

    return bank(corner_rad_s, count, order=ROLLOFF_ORDER)


def _truncation_error(reduction, sensors, rows):
    """``(omega, sigma_max(G_full - G_r), G_r)`` on :func:`error_grid`, ``G_full`` from
    the full model's pencil at each frequency."""
    from acld.control.response import plant_frequency_response
    from acld.reduce.statespace import frequency_response, full_state_space

    reduced = reduction.reduced
    omega = error_grid(reduced, reduction.modes.eigenvalues)
    plant = full_state_space(reduction.full, outputs=list(sensors))
    g_full = plant_frequency_response(reduction.full, plant,
                                      [plant.output_row(s) for s in sensors], omega)
    vc = reduced.voltage_columns
    g_r = frequency_response(reduced.a, reduced.b[:, vc], reduced.c[list(rows)],
                             reduced.d[list(rows)][:, vc], omega / (2 * np.pi))
    return omega, np.linalg.norm(g_full - g_r, ord=2, axis=(1, 2)), g_r


def _attempt(setup, rho):
    """``(rho, scaled controller, generalised plant)`` when ``sb10fd`` finds one at
    ``gamma = 1`` and its closed loop checks out (stabilising, norm < 1); else ``None``."""
    reduced, rows, weight, rolloff, y_ref, w0 = setup
    gp = _generalised_plant(reduced, rows, weight, rolloff, rho, y_ref, w0)
    k = _synthesise(gp[:4], reduced.n_voltages, len(rows))
    if k is None:
        return None
    try:  # the solver's word is checked
        achieved = _closed_loop_norm(gp[:4], k, reduced.n_voltages, len(rows))
    except NumericalError:
        return None
    return (rho, k, gp) if achieved < 1 else None


def _scan_rho(attempt):
    """The largest admissible ``rho``: a coarse log scan from the top (the solver's rank
    tests also fail at small rho, so the admissible set need not start at the bottom),
    then bisection above the largest admissible point of the scan."""
    grid = np.linspace(np.log(RHO_RANGE[0]), np.log(RHO_RANGE[1]), RHO_SCAN)
    found = lo = hi = None
    for i in range(grid.size - 1, -1, -1):
        found = attempt(float(np.exp(grid[i])))
        if found is not None:
            lo, hi = grid[i], grid[min(i + 1, grid.size - 1)]
            break
    for _ in range(RHO_STEPS if found is not None and hi > lo else 0):
        mid = 0.5 * (lo + hi)
        better = attempt(float(np.exp(mid)))
        if better is None:
            hi = mid
        else:
            lo, found = mid, better
    return found


def _si_controller(scaled, rolloff, v_ref, y_ref, w0):
    """The roll-off filters then the synthesised controller, in real time and SI units:
    ``y -> F -> y_f``, ``v = V_ref K_s(y_f / y_ref)``; states ``[xf; xk]``."""
    ak, bk, ck, dk = scaled
    ak, bk, ck, dk = ak * w0, bk * w0 / y_ref, ck * v_ref, dk * v_ref / y_ref
    af, bf, cf, df = rolloff
    nf, nk = af.shape[0], ak.shape[0]
    a = np.block([[af, np.zeros((nf, nk))], [bk @ cf, ak]])
    return a, np.vstack([bf, bk @ df]), np.hstack([dk @ cf, ck]), dk @ df


def _sensitivity_map(controller, g_r, omega) -> np.ndarray:
    """``sigma_max(K (I - G_r K)^-1)`` at each frequency (positive feedback)."""
    from acld.control.response import controller_response

    k_w = controller_response(controller, omega)
    eye = np.eye(g_r.shape[1])
    sens = np.linalg.inv(eye[None] - np.einsum("wij,wjk->wik", g_r, k_w))
    return np.linalg.norm(np.einsum("wij,wjk->wik", k_w, sens), ord=2, axis=(1, 2))


@dataclass(frozen=True)
class _Plain:
    a: np.ndarray
    b: np.ndarray
    c: np.ndarray
    d: np.ndarray


def _closed_loop_norm(plant, controller, m, p) -> float:
    """H-infinity norm of the lower LFT of the generalised plant with the controller."""
    import control

    a, b, c, d = plant
    ak, bk, ck, dk = controller
    nw_in = b.shape[1] - m
    nz = c.shape[0] - p
    b1, b2 = b[:, :nw_in], b[:, nw_in:]
    c1, c2 = c[:nz], c[nz:]
    d11, d12, d21, d22 = d[:nz, :nw_in], d[:nz, nw_in:], d[nz:, :nw_in], d[nz:, nw_in:]
    if np.any(d22 != 0) and np.any(dk != 0):
        e = np.linalg.inv(np.eye(m) - dk @ d22)
    else:
        e = np.eye(m)
    # u = Dk y + Ck xk, y = C2 x + D21 w + D22 u  ->  u = E (Dk C2 x + Ck xk + Dk D21 w)
    ey = np.linalg.inv(np.eye(p) - d22 @ dk) if np.any(d22 != 0) else np.eye(p)
    acl = np.block([[a + b2 @ e @ dk @ c2, b2 @ e @ ck],
                    [bk @ ey @ c2, ak + bk @ ey @ d22 @ ck]])
    bcl = np.vstack([b1 + b2 @ e @ dk @ d21, bk @ ey @ d21])
    ccl = np.hstack([c1 + d12 @ e @ dk @ c2, d12 @ e @ ck])
    dcl = d11 + d12 @ e @ dk @ d21
    if np.linalg.eigvals(acl).real.max() >= 0:
        raise NumericalError("hinf: the controller does not stabilise the design model")
    import warnings

    with warnings.catch_warnings():
        # "Poles close to the imaginary axis": the modes' damping down to 1e-6; the loop's
        # stability is the eigenvalue test above, robustness the grid's small-gain figure.
        warnings.simplefilter("ignore", UserWarning)
        return float(control.norm(control.ss(acl, bcl, ccl, dcl), p="inf"))
