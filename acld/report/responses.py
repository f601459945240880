"""The experiments of the paper's section 5 that close the loop in time and frequency:
Figs. 7-16 (the effect of Q and R, free vibrations, excitations) and the tuned designs
closed around the full GHM model. The open-loop experiments and the tuning are
:mod:`acld.report.experiments`; both return JSON-ready dicts (and the curves
:mod:`acld.report.render` draws).
"""

from __future__ import annotations

import numpy as np

from acld.control.closedloop import check_output_feedback, check_state_feedback
from acld.control.lqg import SENSORS, design_lqg
from acld.control.lqr import design_lqr
from acld.errors import NumericalError
from acld.model import paper
from acld.pipeline import reduce_model
from acld.reduce.models import TIP_VELOCITY, ReducedModel
from acld.response.excitations import excite
from acld.response.simulate import free_vibration, settling_time, voltage_spectrum
from acld.report.experiments import (CONTROLLED, DT_S, EXCITATION_DURATION_S, FREE_DURATION_S,
                                     Q_FACTORS, RESONANCE_BAND, TIP_LOAD_N, _finite, _rel,
                                     equal_weights, tuned_weights)


def _summary(resp) -> dict:
    y = resp.tip_displacement_m
    return {"settling_s": _finite(settling_time(resp.time_s, y)),
            "peak_displacement_m": float(np.abs(y).max()),
            "rms_displacement_m": float(np.sqrt(np.mean(y ** 2))),
            "peak_voltage_v": float(np.abs(resp.voltage_v).max()),
            "rms_voltage_v": float(np.sqrt(np.mean(resp.voltage_v ** 2))),
            "control_energy_v2s": float(np.sum(resp.voltage_v ** 2) * resp.dt)}


def _released(model: ReducedModel, q, r):
    k, _, _ = design_lqr(model, q, r)
    return free_vibration(model, k, TIP_LOAD_N, FREE_DURATION_S, DT_S)


def effect_of_q(model: ReducedModel, q: np.ndarray, r: float) -> tuple[dict, dict]:
    """Fig. 7: the free vibration with Q scaled by each of ``Q_FACTORS`` (R fixed).

    Parameters
    ----------
    model : ReducedModel
    q : numpy.ndarray
        Diagonal of the tuned Q.
    r : float
        The tuned R.
    """
    results, curves = {}, {}
    for factor in Q_FACTORS:
        resp = _released(model, q * factor, r)
        label = f"Q = {factor:g} x Q_opt"
        results[label] = _summary(resp)
        curves[label] = (resp.time_s, resp.tip_displacement_m * 1e3)
    return results, {"r": r, "curves": curves}


def effect_of_r(model: ReducedModel, q: np.ndarray, r_values) -> tuple[dict, dict]:
    """Fig. 8: the free vibration for each R (Q fixed).

    Parameters
    ----------
    model : ReducedModel
    q : numpy.ndarray
        Diagonal of the tuned Q.
    r_values : iterable of float
    """
    results, curves = {}, {}
    for r in sorted(set(r_values)):
        resp = _released(model, q, r)
        label = f"R = {r:.4g}"
        results[label] = {**_summary(resp), "r": r}
        curves[label] = (resp.time_s, resp.tip_displacement_m * 1e3)
    return results, {"curves": curves}


def free_vibrations(structures: dict, weights: dict) -> tuple[dict, dict]:
    """Figs. 9-13: open and closed loop (own tuned weights) after the tip load's release.

    Parameters
    ----------
    structures : dict of str to Structure
    weights : dict
        Label to ``(q, r)``; ``"<structure> opt"`` is used.
    """
    results, curves = {}, {}
    for s in CONTROLLED:
        model = structures[s].model
        open_loop = free_vibration(model, None, TIP_LOAD_N, FREE_DURATION_S, DT_S)
        closed = _released(model, *weights[f"{s} opt"])
        f, amp = voltage_spectrum(closed)
        peaks = [float(amp[np.argmin(np.abs(f - fm))]) for fm in model.frequencies_hz[:2]]
        results[s] = {"open": _summary(open_loop), "closed": _summary(closed),
                      "fft_peak_v": peaks, "paper_fft_peak_v": paper.FFT_PEAKS_V[s],
                      "fft_rel": [_rel(o, p) for o, p in zip(peaks, paper.FFT_PEAKS_V[s])],
                      "paper_settling_s": paper.SETTLING_S[s],
                      "settling_rel": _rel(settling_time(closed.time_s,
                                                         closed.tip_displacement_m),
                                           paper.SETTLING_S[s])}
        curves[s] = {"open": (open_loop.time_s, open_loop.tip_displacement_m * 1e3),
                     "closed": (closed.time_s, closed.tip_displacement_m * 1e3),
                     "voltage": (closed.time_s, closed.voltage_v), "spectrum": (f, amp)}
    return results, curves


def _resonant_share(force_n: np.ndarray, dt_s: float, resonances_hz) -> float:
    """Share of a force's power within ``RESONANCE_BAND`` of any of the resonances."""
    power = np.abs(np.fft.rfft(force_n)) ** 2
    f = np.fft.rfftfreq(force_n.size, dt_s)
    near = np.zeros(f.size, dtype=bool)
    for fr in resonances_hz:
        near |= np.abs(f - fr) <= RESONANCE_BAND * fr
    return float(power[near].sum() / power.sum())


def excitations(model: ReducedModel, tuning: dict, seed: int) -> tuple[dict, dict]:
    """Figs. 14-16: structure 3 under an impulse, the aperiodic force and white noise.

    Parameters
    ----------
    model : ReducedModel
        Structure 3.
    tuning : dict
        Structure 3's tuning runs (``closed_loop`` and ``closed_loop/impulse``).
    seed : int
        White-noise seed.
    """
    gains = {tuned: design_lqr(model, *tuned_weights(tuning[key]["pso"]))[0]
             for tuned, key in (("release", "closed_loop"), ("impulse", "closed_loop/impulse"))}
    # An impulse whose tip velocity equals that of a 0.1 mm first-mode vibration.
    impulse = abs(model.eigenvalues[0]) * 1e-4 / (model.c[TIP_VELOCITY]
                                                  @ model.disturbance_input())
    results, curves = {}, {}
    for fig, name, amplitude, tuned in ((14, "impulse", float(impulse), "impulse"),
                                        (15, "aperiodic", TIP_LOAD_N, "release"),
                                        (16, "white_noise", TIP_LOAD_N, "impulse")):
        o = excite(model, None, name, EXCITATION_DURATION_S, DT_S, amplitude, seed)
        c = excite(model, gains[tuned], name, EXCITATION_DURATION_S, DT_S, amplitude, seed)
        rms_o = float(np.sqrt(np.mean(o.tip_velocity_m_s ** 2)))
        rms_c = float(np.sqrt(np.mean(c.tip_velocity_m_s ** 2)))
        results[name] = {
            "amplitude": amplitude, "weights_tuned_for": tuned, "rms_velocity_open": rms_o,
            "rms_velocity_closed": rms_c, "rms_ratio": rms_c / rms_o,
            "settling_open_s": _finite(settling_time(o.time_s, o.tip_velocity_m_s)),
            "settling_closed_s": _finite(settling_time(c.time_s, c.tip_velocity_m_s)),
            "peak_voltage_v": float(np.abs(c.voltage_v).max())}
        if name != "impulse":
            results[name]["resonant_force_share"] = _resonant_share(
                o.disturbance_n, DT_S, model.frequencies_hz)
        curves[name] = {"figure": fig, "open": (o.time_s, o.tip_velocity_m_s * 1e3),
                        "closed": (c.time_s, c.tip_velocity_m_s * 1e3)}
    results["impulse"]["paper_settling_s"] = paper.IMPULSE_SETTLING_S
    return results, curves


# -- The loop closed on the full model (issue 8) -----------------------------------------

def full_loop_weights(tuning: dict, n_states: int) -> dict:
    """Per structure: its own tuned weights (closed-loop objective, PSO) and Q = 10 I.

    Parameters
    ----------
    tuning : dict
        The result of the tuning experiment, every structure of it.
    n_states : int
        Size of Q.
    """
    return {s: {f"{s} opt": tuned_weights(runs["closed_loop"]["pso"]),
                "Q = 10 I": equal_weights(n_states)}
            for s, runs in tuning.items()}


def _full_loop_row(check, scaled=None) -> dict:
    first = {key: float(values[0]) for key, values in check.reduced_vs_full().items()}
    re, im = check.worst_pole
    return {**first, "stable": check.stable, "reduced_stable": check.reduced_stable,
            "spillover_unstable": check.spillover_unstable,
            "max_real_part": check.max_real_part, "worst_pole": [re, im],
            "worst_pole_hz": float(np.hypot(re, im) / (2 * np.pi)),
            "n_states": check.n_states, "summary": check.summary,
            "vem_scales": scaled or []}


def _scaled_models(config) -> dict:
    """The full GHM models with every ``g_inf`` times each of ``acld control``'s default
    :data:`acld.control.verify.VEM_SCALES`."""
    from acld.control.verify import VEM_SCALES, scaled_config
    from acld.pipeline import build_model

    return {x: build_model(scaled_config(config, x)) for x in VEM_SCALES}


def _scaled_rows(models: dict, reduction, controller=None, gain=None) -> list:
    """The same controller (or LQR ``gain`` through the nominal modal filter) closed on
    each scaled full model: ``vem_scale``, ``stable``, ``max_real_part``, the worst pole's
    frequency."""
    from types import SimpleNamespace

    from acld.control.verify import controller_sensors
    from acld.reduce.statespace import full_state_space

    rows = []
    for scale, model in models.items():
        if gain is None:
            plant = full_state_space(model, outputs=list(controller_sensors(controller)))
            check = check_output_feedback(reduction, controller, plant=plant)
        else:  # the filter was built from the nominal model, as a built one would be
            check = check_state_feedback(SimpleNamespace(
                state_space=full_state_space(model), reduced=reduction.reduced, full=model),
                gain)
        re, im = check.worst_pole
        rows.append({"vem_scale": scale, "stable": check.stable,
                     "max_real_part": check.max_real_part,
                     "worst_pole_hz": float(np.hypot(re, im) / (2 * np.pi))})
    return rows


def full_loop(structures: dict, weights: dict) -> dict:
    """Each design on the modal reduced model closed around the full GHM model.

    Per structure and weight set: the LQR gain through the reduced model's modal filter
    (:func:`acld.control.closedloop.check_state_feedback`), the old LQG (no roll-off, no
    residual modes: the cautionary example) and the default LQG with each tip sensor at
    the default noises, the H-infinity law with a tip velocity sensor and the PPF law on
    each patch's charge
    (:func:`acld.control.closedloop.check_output_feedback`); a design that is refused (no
    admissible H-infinity controller) is a row ``{"refused": reason}``. First-mode damping of
    the reduced loop beside the full loop's nearest pole, stability and the largest real
    part of the full loop; and each loop again on the full models with every ``g_inf``
    times 0.5 and 2 (``vem_scales``: ``acld control``'s default check).

    Parameters
    ----------
    structures : dict of str to Structure
        Their ``modal`` reductions are used (the paper's route has no filter on the full
        model's state).
    weights : dict
        Structure to ``{label: (q, r)}`` (:func:`full_loop_weights`).
    """
    from acld.control.hinf import design_hinf
    from acld.control.laws import DEFAULT_RESIDUAL_MODES, design

    out = {}
    for s, sets in weights.items():
        reduction = structures[s].modal
        config = reduction.full.structure.mesh.config
        scaled = _scaled_models(config)

        def row(red, controller):
            return _full_loop_row(check_output_feedback(red, controller),
                                  _scaled_rows(scaled, red, controller))

        # The default LQG's design model: the retained modes plus the residual ones.
        wide = reduce_model(config, n_modes=reduction.reduced.n_modes + DEFAULT_RESIDUAL_MODES,
                            method="modal")
        try:
            hinf = row(reduction, design_hinf(reduction, ("tip_velocity",)))
        except NumericalError as exc:  # refused, as `acld control` refuses it
            hinf = {"refused": str(exc)}
        charged = reduce_model(config, n_modes=reduction.reduced.n_modes, method="modal",
                               outputs="charge")
        ppf = row(charged, design("ppf", charged, ("charge",), {}))
        out[s] = {}
        for label, (q, r) in sets.items():
            gain, _, _ = design_lqr(reduction.reduced, q, r)
            rows = {"state_feedback": _full_loop_row(
                check_state_feedback(reduction, gain),
                _scaled_rows(scaled, reduction, gain=gain))}
            for sensor in SENSORS:
                old = design_lqg(reduction.reduced, q, r, sensor=sensor, rolloff=None)
                rows[f"old_lqg_{sensor}"] = row(reduction, old)
                new = design("lqg", wide, (sensor,), {
                    "q": q, "r": r, "residual_modes": DEFAULT_RESIDUAL_MODES})
                rows[f"lqg_{sensor}"] = row(wide, new)
            out[s][label] = rows
            out[s][label]["hinf_tip_velocity"] = hinf  # no weights: the same for every set
            out[s][label]["ppf_charge"] = ppf
    return out
