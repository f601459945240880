"""``acld control``'s result: the JSON document and the text report of one law's
controller, its reduced and full-model loops."""

from __future__ import annotations


def result_dict(name, output, law_name, model, n_modes, ctrl, verification, options) -> dict:
    """The JSON document of ``acld control`` (``acld lqg``'s keys kept).

    Parameters
    ----------
    name : str
        The beam's name (its file or ``paper:NAME``).
    output : path-like
        The controller file written.
    law_name : str
        A key of :data:`acld.control.laws.LAWS`.
    model : acld.reduce.models.ReducedModel
        The design model.
    n_modes : int
        The regulated modes.
    ctrl : object
        The law's controller.
    verification : object
        The loops closed on the full models (:mod:`acld.control.verify`).
    options : dict
        The laws' settings from the command line.

    Returns
    -------
    dict
    """
    import numpy as np

    from acld.control.lqr import closed_loop_modes
    from acld.control.margins import lqg_margins

    check = verification.nominal
    reduced = check.reduced_poles[:, 0] + 1j * check.reduced_poles[:, 1]
    freq, zeta = closed_loop_modes(reduced)
    siso = model.n_voltages == 1 and len(ctrl.sensors) == 1
    margins = lqg_margins(model, ctrl) if siso else None
    lqg = law_name == "lqg"
    return {
        "config": name, "output": str(output), "law": law_name,
        "sensors": list(ctrl.sensors), "sensor": ctrl.sensors[0] if len(ctrl.sensors) == 1
        else None,
        "sensor_noise": ctrl.sensor_noise if lqg else None,
        "process_noise_n": ctrl.process_noise if lqg else None,
        "q": np.diag(ctrl.q)[:2 * n_modes].tolist() if lqg else None,
        "r": np.diag(ctrl.r).tolist() if lqg else None,
        "method": options["method"] if lqg else None,
        # (The regulator's and the estimator's Riccati solutions: solver and figures.)
        "riccati": getattr(ctrl, "riccati", None) or None,
        "rolloff_rad_s": ctrl.rolloff_rad_s if lqg else None,
        "regulated_modes": n_modes, "residual_modes": model.n_modes - n_modes,
        "n_controller_states": ctrl.a.shape[0],
        "details": ctrl.details() if hasattr(ctrl, "details") else None,
        "margins": margins.as_dict() if margins is not None else None,
        "margins_note": None if margins is not None else
        f"classic margins need one voltage and one sensor; the loop has "
        f"{model.n_voltages} and {len(ctrl.sensors)}",
        "disk_margins": (verification.disk_margins.as_dict()
                         if verification.disk_margins is not None else None),
        "closed_loop_frequencies_hz": freq.tolist(),
        "closed_loop_damping_ratios": zeta.tolist(),
        "open_loop_damping_ratios": model.damping_ratios.tolist(),
        "reduced_model_stable": check.reduced_stable,
        "reduced_closed_loop_poles": check.reduced_poles.tolist(),
        "stable": verification.stable, "full_model_stable": check.stable,
        "spillover_unstable": check.spillover_unstable,
        "full_model_max_real_part": check.max_real_part,
        "full_model_closed_loop_poles": check.poles.tolist(),
        "full_model_pole_cutoff_rad_s": check.cutoff_rad_s,
        "full_model_summary": check.summary,
        "full_model_first_mode": {k: float(v[0]) for k, v in check.reduced_vs_full().items()},
        "robust": verification.robust_list(),
    }


def print_text(name, result, verification, ctrl, model, n_modes) -> None:
    """Print ``acld control``'s text report.

    Parameters
    ----------
    name : str
        The beam's name.
    result : dict
        :func:`result_dict`'s document.
    verification : object
        The loops closed on the full models (:mod:`acld.control.verify`).
    ctrl : object
        The law's controller.
    model : acld.reduce.models.ReducedModel
        The design model.
    n_modes : int
        The regulated modes.
    """
    import numpy as np

    def shown(value, unit=""):
        return "infinite" if value is None or not np.isfinite(value) else f"{value:.3g}{unit}"

    extra = model.n_modes - n_modes
    print(f"{name}: {result['law']} on the {n_modes}-mode model"
          + (f" (+{extra} residual mode(s) in the estimator)" if extra else "")
          + f", sensor {', '.join(result['sensors'])}, {result['n_controller_states']} "
            f"controller states")
    _print_design(result, ctrl)
    for i, (f, z) in enumerate(zip(result["closed_loop_frequencies_hz"],
                                   result["closed_loop_damping_ratios"]), 1):
        print(f"  reduced closed-loop mode {i}: {f:10.3f} Hz  damping {100 * z:7.4f}%")
    # The reduced loop's first-mode damping can differ from the full loop's (PPF on
    # charge: the reduced model has no charge feedthrough), so the full one is printed too.
    first = result["full_model_first_mode"]
    print(f"  full-model closed loop, the pole nearest reduced mode 1: "
          f"{first['full_frequency_hz']:10.3f} Hz  damping "
          f"{100 * first['full_damping_ratio']:7.4f}% (open loop "
          f"{100 * result['open_loop_damping_ratios'][0]:.4f}%)")
    m = result["margins"]
    if m is not None:
        print(f"margins at the plant input (reduced model): gain x{shown(m['gain_margin_up'])} "
              f"up, x{shown(m['gain_margin_down'])} down, phase "
              f"{shown(m['phase_margin_deg'], ' deg')}")
    dm = result["disk_margins"]
    if dm is not None:
        print(f"disk margins at the plant input (full model, {dm['n_loops']} loop(s)): "
              f"alpha {dm['disk_margin']:.3g}, gain +-{shown(dm['gain_margin_db'], ' dB')}, "
              f"phase +-{shown(dm['phase_margin_deg'], ' deg')} "
              f"(at {dm['frequency_rad_s']:.4g} rad/s)")
    print(verification.nominal.summary)
    for case in verification.robust:
        print(f"  {case.where.removeprefix('with ')}: "
              f"{'stable' if case.stable else 'UNSTABLE'}, largest real part "
              f"{case.check.max_real_part:.4g} 1/s")
    print(f"wrote {result['output']}")
    if result["figures"]:
        from acld.model.config import RELEASE_DISPLACEMENT_M

        peaks = ", ".join(f"{v:.0f}" for v in result["release_peak_voltages_v"])
        ratings = ", ".join(f"{v:g}" for v in model.voltage_ratings_v)
        print(f"after a {1e3 * RELEASE_DISPLACEMENT_M:g} mm release on the full model: peak "
              f"voltage {peaks} V (ratings {ratings} V)")
        print(f"figures: {', '.join(result['figures'])}")


def _riccati_line(figures: dict) -> str:
    """``slycot (relative error 1e-14, condition 9e+03, 0 Newton steps)``."""
    steps = figures["newton_steps"]
    return (f"{figures['solver']} (relative error {figures['forward_error']:.1e}, condition "
            f"{figures['condition']:.2g}, {steps} Newton step{'s' if steps != 1 else ''})")


def _print_design(result, ctrl) -> None:
    """The law's own settings: LQG's weights and noises, H-infinity's certificate."""
    import numpy as np

    if result["law"] == "lqg":
        r = result["r"]
        noise = np.atleast_1d(ctrl.sensor_noise)
        print(f"  R = diag({', '.join(f'{v:g}' for v in r)}), sensor noise "
              f"{', '.join(f'{v:g}' for v in noise)}, process noise "
              f"{ctrl.process_noise:g} N/sqrt(Hz), "
              f"roll-off " + ("none" if ctrl.rolloff_rad_s is None
                              else f"{ctrl.rolloff_rad_s:.4g} rad/s"))
        solved = result["riccati"] or {}
        if solved:
            print("  Riccati solutions verified: " + "; ".join(
                f"{role} {_riccati_line(f)}" for role, f in solved.items()))
        for role, f in solved.items():
            if f["fallback"]:  # (SLICOT's refusal, with its figures)
                print(f"    {role}: {f['fallback']}")
    details = result["details"] or {}
    if "gamma" in details:
        w = details["weight"]
        print(f"  H-infinity: gamma {details['gamma']:.4g}, truncation error up to "
              f"{w['max_truncation_error']:.3g} bounded by a weight of order {w['order']} "
              f"({w['band_bound']:.3g} over the retained band), small gain "
              f"{details['small_gain']:.3g} (robust stability "
              f"{'certified' if details['robust_stability_certified'] else 'not certified'})")
