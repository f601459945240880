"""``acld lqr``: LQR on the reduced model, its loop checked on the full model and, with
``--plot``, its figures."""

from __future__ import annotations

import sys

from acld.cli.options import (
    RESPONSE_DURATION_S,
    full_loop_entries,
    json_argument,
    library_default,
    load_beam,
    model_arguments,
    modes_argument,
    plot_arguments,
    print_json,
    reduction_arguments,
    require_controllable,
)
from acld.cli.weight_options import lq_weight_arguments, lq_weights

#: Simulated time of ``acld lqr`` (s): :data:`acld.cli.options.RESPONSE_DURATION_S`.
LQR_DURATION_S = RESPONSE_DURATION_S
#: One line of ``acld --help``.
HELP = ("LQR on the reduced model: closed-loop modes, settling, voltages, the loop on the full "
        "model; --plot DIR writes the responses, voltages and the loop's Bode/Nyquist")
#: What ``--output`` names (see :func:`acld.cli.checks.check_arguments`).
OUTPUT_KIND = (".npz",)


def arguments(p) -> None:
    """Add the command's options to ``p``.

    Parameters
    ----------
    p : argparse.ArgumentParser
        The command's parser.
    """
    from acld.control.lqr import METHODS, lqr
    from acld.control.objectives import RELEASE_DISPLACEMENT_M

    model_arguments(p)
    modes_argument(p, "retained modes")
    lq_weight_arguments(p)
    p.add_argument("--method", choices=METHODS, default=library_default(lqr, "method"),
                   help="Riccati solver (default auto: slycot where installed, then scipy "
                        "where its answer fails the verification)")
    p.add_argument("--tip-load", type=float, default=None, metavar="N",
                   help=f"static load at the load position ([load] position, default the "
                        f"tip of a cantilever) released at t = 0 (N), default: the load that "
                        f"deflects it by the objectives' release deflection, "
                        f"{1e3 * RELEASE_DISPLACEMENT_M:g} mm")
    p.add_argument("--saturate", action="store_true",
                   help="clip each voltage at its patch's rating in the simulation")
    p.add_argument("--output", "--out", dest="output",
                   help="write the gain K (V per state unit), its weights and state "
                        "normalisation to this file (.npz)")
    p.add_argument("--allow-unstable", action="store_true",
                   help="write the gain even when the loop closed on the full model through "
                        "the modal filter is unstable")
    plot_arguments(p, "the reduced model (the design model)",
                   "simulated time of the free vibration after the release and of the "
                   "figures' responses (s)")
    json_argument(p)
    reduction_arguments(p)


def run(args) -> int:
    """Run the command.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line.

    Returns
    -------
    int
        The exit code (0; errors raise :class:`acld.errors.AcldError`).
    """
    if args.plot is not None:
        from acld.io.loop_figures import check_figure_folder

        check_figure_folder(args.plot)
    name, config = load_beam(args)
    red, q, r, method, design = _design(args, config)
    model, k = red.reduced, design[0]
    tip_load, open_resp, closed = _responses(args, model, k)
    full_loop = full_loop_entries(red, k)
    if args.output:
        _write_gain(args, full_loop, model, k, q, r, method)
    figures = _plot(args, model, k, tip_load, open_resp, closed, name)
    result = _result(args, name, model, design, q, r, method, tip_load, open_resp, closed,
                     figures, full_loop)
    _warn_ratings(args, config, result)
    if args.json:
        print_json(result)
        return 0
    _print_text(args, name, config, model, design, result)
    return 0


def _design(args, config):
    """The reduction, the weights, the Riccati method and the LQR design."""
    from acld import reduce_model
    from acld.control.lqr import default_method, design_lqr

    red = reduce_model(config, n_modes=args.modes, method=args.reduction, tol=args.tol,
                       max_iterations=args.max_iterations,
                       keep_internal=args.keep_internal_modes, backend=args.backend)
    require_controllable(red.reduced, args)
    q, r = lq_weights(args, red.reduced)
    method = args.method or default_method()
    return red, q, r, method, design_lqr(red.reduced, q, r, method=method)


def _responses(args, model, gain):
    """The tip load (N) and the free vibration after its release, open and closed loop."""
    from acld.control.objectives import RELEASE_DISPLACEMENT_M
    from acld.response.simulate import free_vibration, tip_force_for_deflection

    tip_load = (tip_force_for_deflection(model, RELEASE_DISPLACEMENT_M)
                if args.tip_load is None else args.tip_load)
    open_resp = free_vibration(model, None, tip_load, duration=args.duration)
    closed = free_vibration(model, gain, tip_load, duration=args.duration,
                            saturate=args.saturate)
    return tip_load, open_resp, closed


def _write_gain(args, full_loop, model, gain, q, r, method) -> None:
    """``--output``: the gain, unless the loop on the source model is unstable or could
    not be closed (issue 14: nothing unstable written; ``--allow-unstable`` overrides)."""
    from acld.errors import AcldError
    from acld.io.gain import save_gain

    if full_loop["full_model_stable"] is False and not args.allow_unstable:
        raise AcldError(f"{full_loop['full_model_summary']}; nothing written "
                        f"(--allow-unstable writes it anyway)")
    if full_loop["full_model_stable"] is None and not args.allow_unstable:
        raise AcldError(f"the loop could not be closed on the full model "
                        f"({full_loop['full_model_summary']}); nothing written "
                        f"(--allow-unstable writes it anyway)")
    save_gain(args.output, model, gain, q, r, method)


def _result(args, name, model, design, q, r, method, tip_load, open_resp, closed, figures,
            full_loop) -> dict:
    """The ``--json`` object (the text output prints from it too)."""
    import numpy as np

    from acld.control.lqr import closed_loop_modes
    from acld.response.simulate import settling_time

    freq, zeta = closed_loop_modes(design[2])
    volts = closed.voltages_v
    peak = np.abs(volts).max(axis=0)
    return {
        "config": name, "method": method, "q": q, "r": r,
        "gain_v_per_state": design[0], "state_names": list(model.state_names),
        "closed_loop_frequencies_hz": freq, "closed_loop_damping_ratios": zeta,
        "open_loop_damping_ratios": model.damping_ratios,
        "settling_time_s": {"open": settling_time(open_resp.time_s, open_resp.tip_displacement_m),
                            "closed": settling_time(closed.time_s, closed.tip_displacement_m)},
        "peak_voltage_v": float(peak.max()),
        "peak_voltages_v": peak,
        "rms_voltages_v": np.sqrt(np.mean(volts ** 2, axis=0)),
        "control_energies_v2s": np.sum(volts ** 2, axis=0) * closed.dt,
        "voltage_ratings_v": np.asarray(model.voltage_ratings_v, dtype=float),
        "saturation": closed.saturation_summary() if args.saturate else None,
        "tip_load_n": tip_load, "duration_s": args.duration,
        "output": str(args.output) if args.output else None,
        "figures": figures,
        "riccati": design.riccati.as_dict(),
        **full_loop,
    }


def _warn_ratings(args, config, result) -> None:
    """One warning line per patch whose peak voltage exceeds its rating."""
    import numpy as np

    peak, ratings = result["peak_voltages_v"], result["voltage_ratings_v"]
    patch = config.voltage_patches  # voltage i drives patches[patch[i]] (passive: none)
    for i in np.flatnonzero(peak > ratings):
        print(f"acld: warning: patch {patch[i]} peak voltage {peak[i]:.0f} V exceeds its rating "
              f"{ratings[i]:g} V" + ("" if args.saturate else " (see --saturate)"),
              file=sys.stderr)


def _print_text(args, name, config, model, design, result) -> None:
    """The text output."""
    q, r, method = result["q"], result["r"], result["method"]
    print(f"{name}: LQR ({method}) on the {model.n_modes}-mode model, "
          f"Q = diag({', '.join(f'{v:g}' for v in q)}), "
          f"R = diag({', '.join(f'{v:g}' for v in r)})")
    ric = design.riccati
    used = ric.solver + (f" after {ric.fallback}" if ric.fallback else "")
    print(f"  Riccati solution ({used}) verified: relative error {ric.forward_error:.1e} "
          f"(backward error {ric.backward_error:.1e}, condition {ric.condition:.2g}, "
          f"{ric.newton_steps} Newton step{'s' if ric.newton_steps != 1 else ''})")
    for i, (f, z, z0) in enumerate(zip(result["closed_loop_frequencies_hz"],
                                       result["closed_loop_damping_ratios"],
                                       model.damping_ratios), 1):
        print(f"  mode {i}: {f:10.3f} Hz  damping {100 * z0:7.4f}% -> {100 * z:7.4f}%")
    st = result["settling_time_s"]
    print(f"free vibration after a {result['tip_load_n']:.4g} N load at x = "
          f"{config.load_x:.4g} m is released: settling (2%) "
          f"{_settling(st['open'], args.duration)} open loop, "
          f"{_settling(st['closed'], args.duration)} closed loop")
    patch, peak, ratings = config.voltage_patches, result["peak_voltages_v"], \
        result["voltage_ratings_v"]
    for i in range(model.n_voltages):
        print(f"voltage patch {patch[i]}: peak {peak[i]:.1f} V (rating {ratings[i]:g} V), "
              f"RMS {result['rms_voltages_v'][i]:.1f} V, "
              f"energy {result['control_energies_v2s'][i]:.3g} V^2 s")
    if result["figures"]:
        print(f"figures: {', '.join(result['figures'])}")
    if args.saturate:
        sat = result["saturation"]
        for i in range(model.n_voltages):
            if sat["first_s"][i] is not None:
                print(f"  patch {patch[i]} saturated from {sat['first_s'][i]:.4f} s to "
                      f"{sat['last_s'][i]:.4f} s, {sat['duration_s'][i]:.4f} s in all")
    if args.output:
        print(f"wrote {args.output}")


def _settling(seconds: float, window_s: float) -> str:
    return (f"{seconds:.3f} s" if seconds != float("inf")
            else f"not settled within the {window_s:g} s window")


def _plot(args, model, gain, tip_load, open_resp, closed, name) -> list | None:
    """``--plot DIR``: the figures of :mod:`acld.io.loop_figures`; their paths."""
    if args.plot is None:
        return None
    import numpy as np

    from acld.io.loop_figures import lqr_figures, write_lqr_figures
    from acld.response.simulate import simulate

    n = closed.time_s.size
    step = np.full(n, tip_load)
    loaded = simulate(model, gain, step, closed.dt, saturate=args.saturate)
    loaded_open = simulate(model, None, step, closed.dt)
    figures = lqr_figures(model, gain, open_resp, closed, loaded, loaded_open, name)
    return [str(p) for p in write_lqr_figures(figures, args.plot)]
