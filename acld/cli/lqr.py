"""``acld lqr``: LQR on the reduced model, its closed-loop figures and, with ``--plot``,
its figures."""

from __future__ import annotations

import sys

from acld.cli.options import (
    full_loop_entries,
    json_argument,
    library_default,
    load_beam,
    lq_weight_arguments,
    lq_weights,
    model_arguments,
    modes_argument,
    print_json,
    reduction_arguments,
    require_controllable,
)

#: Simulated time of ``acld lqr`` (s). A response not settled within it prints as "not
#: settled within the window" (JSON ``null``): the paper's open loops (damping about 0.5%)
#: need about 5 s.
LQR_DURATION_S = 2.0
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
    p.add_argument("--duration", type=float, default=LQR_DURATION_S,
                   help="simulated time of the free vibration (s)")
    p.add_argument("--plot", metavar="DIR",
                   help="write release.png, tip_load.png (tip displacement, open and closed "
                        "loop), voltages.png (against each rating) and loop.png (the loop "
                        "broken at the voltages: Bode and Nyquist, or singular values for "
                        "several patches) into this folder")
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
    import numpy as np

    from acld import reduce_model
    from acld.control.lqr import closed_loop_modes, default_method, design_lqr
    from acld.io.gain import save_gain
    from acld.control.objectives import RELEASE_DISPLACEMENT_M
    from acld.response.simulate import free_vibration, settling_time, tip_force_for_deflection

    if args.plot is not None:
        from acld.io.loop_figures import check_figure_folder

        check_figure_folder(args.plot)
    name, config = load_beam(args)
    red = reduce_model(config, n_modes=args.modes, method=args.reduction, tol=args.tol,
                       max_iterations=args.max_iterations,
                       keep_internal=args.keep_internal_modes, backend=args.backend)
    model = red.reduced
    require_controllable(model, args)
    q, r = lq_weights(args, model)
    m = model.n_voltages
    method = args.method or default_method()
    design = design_lqr(model, q, r, method=method)
    k, _, e = design
    freq, zeta = closed_loop_modes(e)
    tip_load = (tip_force_for_deflection(model, RELEASE_DISPLACEMENT_M)
                if args.tip_load is None else args.tip_load)
    open_resp = free_vibration(model, None, tip_load, duration=args.duration)
    closed = free_vibration(model, k, tip_load, duration=args.duration, saturate=args.saturate)
    full_loop = full_loop_entries(red, k)
    if args.output:
        # Nothing unstable written (issue 14): the loop on the source model comes first.
        if full_loop["full_model_stable"] is False and not args.allow_unstable:
            from acld.errors import AcldError

            raise AcldError(f"{full_loop['full_model_summary']}; nothing written "
                            f"(--allow-unstable writes it anyway)")
        if full_loop["full_model_stable"] is None and not args.allow_unstable:
            from acld.errors import AcldError

            raise AcldError(f"the loop could not be closed on the full model "
                            f"({full_loop['full_model_summary']}); nothing written "
                            f"(--allow-unstable writes it anyway)")
        save_gain(args.output, model, k, q, r, method)
    figures = _plot(args, model, k, tip_load, open_resp, closed, name)
    dt = closed.dt
    volts = closed.voltages_v
    peak = np.abs(volts).max(axis=0)
    ratings = np.asarray(model.voltage_ratings_v, dtype=float)
    result = {
        "config": name, "method": method, "q": q, "r": r,
        "gain_v_per_state": k, "state_names": list(model.state_names),
        "closed_loop_frequencies_hz": freq, "closed_loop_damping_ratios": zeta,
        "open_loop_damping_ratios": model.damping_ratios,
        "settling_time_s": {"open": settling_time(open_resp.time_s, open_resp.tip_displacement_m),
                            "closed": settling_time(closed.time_s, closed.tip_displacement_m)},
        "peak_voltage_v": float(peak.max()),
        "peak_voltages_v": peak,
        "rms_voltages_v": np.sqrt(np.mean(volts ** 2, axis=0)),
        "control_energies_v2s": np.sum(volts ** 2, axis=0) * dt,
        "voltage_ratings_v": ratings,
        "saturation": closed.saturation_summary() if args.saturate else None,
        "tip_load_n": tip_load, "duration_s": args.duration,
        "output": str(args.output) if args.output else None,
        "figures": figures,
        "riccati": {"solver": design.riccati.solver, "fallback": design.riccati.fallback,
                    "backward_error": design.riccati.backward_error,
                    "forward_error": design.riccati.forward_error,
                    "condition": design.riccati.condition,
                    "newton_steps": design.riccati.newton_steps},
        **full_loop,
    }
    patch = config.voltage_patches  # voltage i drives patches[patch[i]] (passive: none)
    for i in np.flatnonzero(peak > ratings):
        print(f"acld: warning: patch {patch[i]} peak voltage {peak[i]:.0f} V exceeds its rating "
              f"{ratings[i]:g} V" + ("" if args.saturate else " (see --saturate)"),
              file=sys.stderr)
    if args.json:
        print_json(result)
        return 0
    print(f"{name}: LQR ({method}) on the {model.n_modes}-mode model, "
          f"Q = diag({', '.join(f'{v:g}' for v in q)}), "
          f"R = diag({', '.join(f'{v:g}' for v in r)})")
    ric = design.riccati
    used = ric.solver + (f" after {ric.fallback}" if ric.fallback else "")
    print(f"  Riccati solution ({used}) verified: relative error {ric.forward_error:.1e} "
          f"(backward error {ric.backward_error:.1e}, condition {ric.condition:.2g}, "
          f"{ric.newton_steps} Newton step{'s' if ric.newton_steps != 1 else ''})")
    for i, (f, z, z0) in enumerate(zip(freq, zeta, model.damping_ratios), 1):
        print(f"  mode {i}: {f:10.3f} Hz  damping {100 * z0:7.4f}% -> {100 * z:7.4f}%")
    st = result["settling_time_s"]
    print(f"free vibration after a {tip_load:.4g} N load at x = {config.load_x:.4g} m is "
          f"released: settling (2%) {_settling(st['open'], args.duration)} open loop, "
          f"{_settling(st['closed'], args.duration)} closed loop")
    for i in range(m):
        print(f"voltage patch {patch[i]}: peak {peak[i]:.1f} V (rating {ratings[i]:g} V), "
              f"RMS {result['rms_voltages_v'][i]:.1f} V, "
              f"energy {result['control_energies_v2s'][i]:.3g} V^2 s")
    if figures:
        print(f"figures: {', '.join(figures)}")
    if args.saturate:
        sat = result["saturation"]
        for i in range(m):
            if sat["first_s"][i] is not None:
                print(f"  patch {patch[i]} saturated from {sat['first_s'][i]:.4f} s to "
                      f"{sat['last_s'][i]:.4f} s, {sat['duration_s'][i]:.4f} s in all")
    if args.output:
        print(f"wrote {args.output}")
    return 0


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
