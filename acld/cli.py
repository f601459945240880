"""The ``acld`` command line.

Every :class:`acld.errors.AcldError` becomes one line on stderr and exit code 2; the
heavy optional imports happen only in the commands that need them.
"""

from __future__ import annotations

import argparse
import json
import sys

from .errors import AcldError, ConfigError

EXIT_USAGE = 2


def _load(args) -> tuple[str, object]:
    from .config import load_config, paper_config

    if args.paper and args.config:
        raise ConfigError("--paper", "give either CONFIG or --paper, not both")
    if args.paper:
        return f"paper:{args.paper}", paper_config(args.paper)
    if not args.config:
        raise ConfigError("CONFIG", "a configuration file or --paper NAME is required")
    return args.config, load_config(args.config)


def _modes(args) -> int:
    from . import build_model, full_modes
    from .condense import condense_dissipation_coordinates

    name, config = _load(args)
    model = build_model(config, backend=args.backend)
    reference = full_modes(model)
    extra = {}
    if args.model == "condensed":
        condensed = condense_dissipation_coordinates(model, n_modes=args.modes, tol=args.tol,
                                                     max_iterations=args.max_iterations,
                                                     reference=reference)
        modes = condensed.modes.first(args.modes)
        extra = {"iterations": condensed.iterations,
                 "frequency_error": condensed.frequency_error,
                 "damping_error": condensed.damping_error,
                 "guyan_frequency_error": condensed.guyan.frequency_error,
                 "guyan_damping_error": condensed.guyan.damping_error}
        n_states = 2 * model.n_physical
        what = (f"condensed model, {model.n_physical} physical DOFs "
                f"({condensed.iterations} iterations of Eq. 26)")
    else:
        modes = reference.first(args.modes)
        n_states = 2 * model.n_total
        what = (f"full GHM model, {model.n_physical} physical DOFs + "
                f"{model.n_dissipation} dissipation coordinates")
    if args.json:
        print(json.dumps({
            "config": name, "model": args.model, "n_states": n_states,
            "n_physical": model.n_physical, "n_dissipation": model.n_dissipation,
            "frequencies_hz": modes.frequencies_hz.tolist(),
            "damping_ratios": modes.damping_ratios.tolist(),
            "creep_rates": modes.creep_rates.tolist(), **extra,
        }))
        return 0
    print(f"{name}: {what}")
    print(f"{'mode':>4}  {'frequency (Hz)':>15}  {'damping ratio (%)':>18}")
    for i, (f, z) in enumerate(zip(modes.frequencies_hz, modes.damping_ratios), 1):
        print(f"{i:>4}  {f:>15.4f}  {100 * z:>18.5f}")
    if modes.creep_rates.size:
        rates = ", ".join(f"{r:.4g}" for r in modes.creep_rates[:6])
        more = " ..." if modes.creep_rates.size > 6 else ""
        print(f"creep modes ({modes.creep_rates.size}): decay rates {rates}{more} 1/s")
    if extra:
        print(f"largest error of these modes against the full model: frequency "
              f"{extra['frequency_error']:.2e}, damping ratio {extra['damping_error']:.2e} "
              f"(static start: {extra['guyan_frequency_error']:.2e}, "
              f"{extra['guyan_damping_error']:.2e})")
    return 0


def _reduce(args) -> int:
    from . import reduce_model
    from .controllability import check_controllability
    from .export import save_model

    name, config = _load(args)
    red = reduce_model(config, n_modes=args.modes, normalisation=args.normalisation,
                       correction=args.correction, tol=args.tol,
                       max_iterations=args.max_iterations, backend=args.backend)
    model = red.reduced
    report = check_controllability(model)
    if args.output:
        save_model(model, args.output)
    if args.bode:
        _bode_figure(red, args.bode, name)
    summary = {
        "config": name, "output": str(args.output) if args.output else None,
        "n_states": model.a.shape[0], "frequencies_hz": model.frequencies_hz.tolist(),
        "damping_ratios": model.damping_ratios.tolist(),
        "condensation": model.metadata["condensation"],
        "controllable": not report.uncontrollable, "observable": not report.unobservable,
        "uncontrollable_modes": list(report.uncontrollable),
        "unobservable_modes": list(report.unobservable),
        "gramian_diagonal": report.gramian.tolist(),
    }
    if args.json:
        print(json.dumps(summary))
    else:
        c = summary["condensation"]
        print(f"{name}: {model.n_modes}-mode model, {model.a.shape[0]} states "
              f"({model.normalisation} normalisation, correction {args.correction})")
        print(f"condensation: {c['iterations']} iterations, retained-mode errors "
              f"{c['frequency_error']:.2e} (frequency), {c['damping_error']:.2e} (damping)")
        for i, (f, z, g) in enumerate(zip(model.frequencies_hz, model.damping_ratios,
                                          report.gramian), 1):
            print(f"  mode {i}: {f:10.3f} Hz  damping {100 * z:8.4f}%  gramian {g:.3e}")
        if args.output:
            print(f"wrote {args.output}")
    for kind, modes in (("uncontrollable", report.uncontrollable),
                        ("unobservable", report.unobservable)):
        if modes:
            print(f"acld: warning: retained mode(s) {', '.join(map(str, modes))} {kind} "
                  f"from the piezo voltage", file=sys.stderr)
    return 0


def _bode_figure(red, path, name) -> None:
    import numpy as np

    from .figures import plot_bode
    from .statespace import frequency_response, full_state_space

    full = full_state_space(red.full)
    f = np.logspace(0, np.log10(3 * red.reduced.frequencies_hz[-1]), 600)
    model = red.reduced
    plot_bode(f, {"full GHM model": frequency_response(full.a, full.b, full.c, full.d, f)[:, 0, 0],
                  f"reduced ({model.n_modes} modes)":
                      frequency_response(model.a, model.b, model.c, model.d, f)[:, 0, 0]},
              f"{name}: voltage to tip displacement", path, model.frequencies_hz)


def _lqr(args) -> int:
    import numpy as np

    from . import reduce_model
    from .control import closed_loop_modes, design_lqr
    from .controllability import require_controllable
    from .simulate import free_vibration, settling_time

    name, config = _load(args)
    red = reduce_model(config, n_modes=args.modes, tol=args.tol,
                       max_iterations=args.max_iterations, backend=args.backend)
    model = red.reduced
    require_controllable(model)
    n = model.a.shape[0]
    q = _weights(args.q, n)
    k, _, e = design_lqr(model, q, args.r, method=args.method)
    freq, zeta = closed_loop_modes(e)
    open_resp = free_vibration(model, None, duration=args.duration)
    closed = free_vibration(model, k, duration=args.duration)
    dt = closed.dt
    result = {
        "config": name, "method": args.method, "q": q.tolist(), "r": args.r,
        "gain_v_per_state": k.ravel().tolist(),
        "closed_loop_frequencies_hz": freq.tolist(), "closed_loop_damping_ratios": zeta.tolist(),
        "open_loop_damping_ratios": model.damping_ratios.tolist(),
        "settling_time_s": {"open": settling_time(open_resp.time_s, open_resp.tip_displacement_m),
                            "closed": settling_time(closed.time_s, closed.tip_displacement_m)},
        "peak_voltage_v": float(np.abs(closed.voltage_v).max()),
        "rms_voltage_v": float(np.sqrt(np.mean(closed.voltage_v ** 2))),
        "control_energy_v2s": float(np.sum(closed.voltage_v ** 2) * dt),
        "tip_load_n": 1.0, "duration_s": args.duration,
        **_full_loop_entries(red, k),
    }
    if args.json:
        print(json.dumps(result))
        return 0
    print(f"{name}: LQR ({args.method}) on the {model.n_modes}-mode model, "
          f"Q = diag({', '.join(f'{v:g}' for v in q)}), R = {args.r:g}")
    for i, (f, z, z0) in enumerate(zip(freq, zeta, model.damping_ratios), 1):
        print(f"  mode {i}: {f:10.3f} Hz  damping {100 * z0:7.4f}% -> {100 * z:7.4f}%")
    st = result["settling_time_s"]
    print(f"free vibration after a 1 N tip load is released: settling (2%) "
          f"{st['open']:.3f} s open loop, {st['closed']:.3f} s closed loop")
    print(f"voltage: peak {result['peak_voltage_v']:.1f} V, RMS {result['rms_voltage_v']:.1f} V,"
          f" energy {result['control_energy_v2s']:.3g} V^2 s")
    return 0


def _weights(text: str, n: int):
    import numpy as np

    from .errors import ModelError

    try:
        values = [float(v) for v in text.split(",")]
    except ValueError:
        raise ModelError(f"--q: must be a number or {n} comma-separated numbers, "
                         f"got {text!r}") from None
    if len(values) == 1:
        values = values * n
    if len(values) != n:
        raise ModelError(f"--q: needs 1 or {n} values, got {len(values)}")
    return np.array(values)


def _full_loop_entries(red, gain) -> dict:
    """``lqr --json`` keys of the state feedback closed on the reduction's source model;
    warns on stderr when that loop is unstable."""
    from .closedloop import check_state_feedback

    check = check_state_feedback(red, gain)
    _warn_unstable(check)
    return {"full_model_closed_loop_poles": check.poles.tolist(),
            "full_model_stable": check.stable,
            "full_model_max_real_part": check.max_real_part,
            "full_model_summary": check.summary}


def _warn_unstable(check) -> None:
    if not check.stable:
        print(f"acld: warning: {check.summary}", file=sys.stderr)


def _lqg(args) -> int:
    import numpy as np

    from .checks import integer, number
    from .files import check_output_path, dumps_json

    output = check_output_path(args.output, "--output", (".npz",))
    n_modes = integer("--modes", args.modes, minimum=1)
    q = _weights(args.q, 2 * n_modes)
    r = number("--r", args.r, positive=True)
    sensor_noise = (None if args.sensor_noise is None
                    else number("--sensor-noise", args.sensor_noise, positive=True))
    process_noise = number("--process-noise", args.process_noise, positive=True)
    name, config = _load(args)

    from . import reduce_model
    from .closedloop import check_output_feedback
    from .control import closed_loop_modes
    from .controllability import require_controllable
    from .lqg import SENSOR_NOISE_UNITS, design_lqg, lqg_margins, save_controller

    red = reduce_model(config, n_modes=n_modes, tol=args.tol,
                       max_iterations=args.max_iterations, backend=args.backend)
    model = red.reduced
    require_controllable(model)
    ctrl = design_lqg(model, q, r, sensor=args.sensor, sensor_noise=sensor_noise,
                      process_noise=process_noise, method=args.method)
    margins = lqg_margins(model, ctrl) if model.n_voltages == 1 else None
    check = check_output_feedback(red, ctrl)
    save_controller(ctrl, output)
    freq, zeta = closed_loop_modes(ctrl.closed_loop_eigenvalues)
    result = {
        "config": name, "output": str(output), "sensor": ctrl.sensor,
        "sensor_noise": ctrl.sensor_noise, "process_noise_n": ctrl.process_noise,
        "q": q.tolist(), "r": r, "method": args.method, "n_controller_states": ctrl.n_states,
        "margins": margins.as_dict() if margins is not None else None,
        "margins_note": None if margins is not None else
        f"margins at the plant input need one voltage; the model has {model.n_voltages}",
        "closed_loop_frequencies_hz": freq.tolist(),
        "closed_loop_damping_ratios": zeta.tolist(),
        "open_loop_damping_ratios": model.damping_ratios.tolist(),
        "reduced_model_stable": check.reduced_stable,
        "reduced_closed_loop_poles": check.reduced_poles.tolist(),
        "stable": check.stable, "full_model_stable": check.stable,
        "spillover_unstable": check.spillover_unstable,
        "full_model_max_real_part": check.max_real_part,
        "full_model_closed_loop_poles": check.poles.tolist(),
        "full_model_pole_cutoff_rad_s": check.cutoff_rad_s,
        "full_model_summary": check.summary,
    }
    _warn_unstable(check)
    if args.json:
        print(dumps_json(result))
        return 0
    print(f"{name}: LQG on the {model.n_modes}-mode model, sensor {ctrl.sensor} (noise "
          f"{ctrl.sensor_noise:g} {SENSOR_NOISE_UNITS[ctrl.sensor]}), process noise {ctrl.process_noise:g} N/sqrt(Hz), "
          f"R = {r:g}")
    for i, (f, z) in enumerate(zip(freq, zeta), 1):
        print(f"  closed-loop mode {i}: {f:10.3f} Hz  damping {100 * z:7.4f}%")
    if margins is not None:
        def shown(value, unit=""):
            return "infinite" if not np.isfinite(value) else f"{value:.3g}{unit}"

        print(f"margins at the plant input: gain x{shown(margins.gain_margin_up)} up, "
              f"x{shown(margins.gain_margin_down)} down, phase "
              f"{shown(margins.phase_margin_deg, ' deg')}")
    print(check.summary)
    print(f"wrote {output}")
    return 0


def _table2(args) -> int:
    from . import build_model, full_modes
    from .config import paper_config
    from .paper import SHI_NOTE, TABLE2_FULL_HZ, TABLE2_PRESENT_HZ, TABLE2_SHI_HZ

    rows = {}
    for name, paper in TABLE2_FULL_HZ.items():
        modes = full_modes(build_model(paper_config(name), backend=args.backend)).first(4)
        ours = modes.frequencies_hz.tolist()
        rows[name] = {"paper_hz": list(paper), "ours_hz": ours,
                      "relative_difference": [o / p - 1 for o, p in zip(ours, paper)],
                      "damping_ratios": modes.damping_ratios.tolist()}
    if args.json:
        print(json.dumps({"table2_full_model": rows, "shi_reference_hz": TABLE2_SHI_HZ,
                          "present_reference_hz": TABLE2_PRESENT_HZ, "note": SHI_NOTE}))
        return 0
    print("Table 2 (full GHM model): paper vs acld, natural frequencies in Hz")
    print(f"{'structure':<11}{'mode':>5}{'paper':>10}{'acld':>11}{'diff %':>9}"
          f"{'damping %':>11}")
    for name, row in rows.items():
        for i in range(4):
            print(f"{name:<11}{i + 1:>5}{row['paper_hz'][i]:>10.2f}{row['ours_hz'][i]:>11.3f}"
                  f"{100 * row['relative_difference'][i]:>+9.3f}"
                  f"{100 * row['damping_ratios'][i]:>11.4f}")
    worst = max(abs(d) for r in rows.values() for d in r["relative_difference"])
    print(f"largest difference: {100 * worst:.3f}% (of 12 frequencies)")
    print(f"Shi [10] column {TABLE2_SHI_HZ}, 'Present' {TABLE2_PRESENT_HZ}: not reproduced.")
    print(SHI_NOTE)
    return 0


def _tune(args) -> int:
    from . import reduce_model
    from .objectives import make_problem
    from .tune import PSOSettings, default_workers, pso, tune_casadi

    name, config = _load(args)
    model = reduce_model(config, n_modes=args.modes, tol=args.tol,
                         max_iterations=args.max_iterations, backend=args.backend).reduced
    problem = make_problem(model, args.objective, bounds=tuple(args.bounds),
                           initial=args.initial)
    settings = PSOSettings(particles=args.particles, iterations=args.iterations)
    progress = not args.json
    runs = {}
    if args.method in ("pso", "both"):
        workers = default_workers() if args.workers is None else args.workers
        runs["pso"] = pso(problem, settings, seed=args.seed, workers=workers,
                          progress=progress)
    if args.method in ("casadi", "both"):
        runs["casadi"] = tune_casadi(problem, max_evaluations=args.evaluations, seed=args.seed)
    if args.json:
        out = {k: {key: v for key, v in r.as_dict().items() if key != "history"}
               for k, r in runs.items()}
        print(json.dumps(out[args.method] if args.method != "both" else out))
        return 0
    print(f"{name}: tuning Q1..Q{model.a.shape[0]} and R, objective {args.objective} "
          f"({args.initial}), bounds {args.bounds[0]:g}..{args.bounds[1]:g}")
    for label, r in runs.items():
        print(f"{label:>7}: objective {r.value:.6g} after {r.evaluations} evaluations "
              f"in {r.seconds:.2f} s")
        print(f"         q = [{', '.join(f'{v:.4g}' for v in r.q)}], r = {r.r:.4g}")
        zeta = ", ".join(f"{100 * z:.2f}%" for z in r.evaluation.damping_ratios)
        print(f"         closed-loop damping {zeta}; voltage at 1 mm release "
              f"{abs(r.evaluation.release_voltage_v):.0f} V")
    return 0


def _reproduce(args) -> int:
    from .report import reproduce

    quiet = args.json or not sys.stderr.isatty()
    log = (lambda m: None) if quiet else (lambda m: print(f"... {m}", file=sys.stderr))
    results = reproduce(args.out, seed=args.seed, progress=not args.json, log=log)
    if args.json:
        print(json.dumps({"out": str(args.out), "seconds": results["seconds"],
                          "claims": results["claims"]}))
        return 0
    held = sum(c["holds"] for c in results["claims"])
    worst = max(abs(d) for t in results["table2"].values() for d in t["full_rel"])
    print(f"wrote {args.out}/report.md, results.json and figures in {results['seconds']:.1f} s")
    print(f"Table 2: largest difference {100 * worst:.3f}% of 12 frequencies; "
          f"qualitative claims holding: {held} of {len(results['claims'])}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``acld`` (exposed for the documentation test)."""
    from .config import PAPER_CONFIGS
    from .kernels import BACKENDS

    parser = argparse.ArgumentParser(prog="acld", description="ACLD cantilever beam models.")
    sub = parser.add_subparsers(dest="command", required=True)

    def reduction_args(p):
        p.add_argument("--tol", type=float, default=5e-5,
                       help="condensation tolerance on the retained modes (default 5e-5)")
        p.add_argument("--max-iterations", type=int, default=300,
                       help="condensation iterations before giving up (default 300)")

    def model_args(p):
        p.add_argument("config", nargs="?", help="TOML configuration file")
        p.add_argument("--paper", choices=PAPER_CONFIGS, help="use a shipped paper beam")
        p.add_argument("--backend", choices=BACKENDS, default=None,
                       help="element kernels (default: c when built, else numpy)")

    modes = sub.add_parser("modes", help="natural frequencies and damping ratios")
    model_args(modes)
    modes.add_argument("--modes", type=int, default=4, help="number of modes (default 4)")
    modes.add_argument("--model", choices=("full", "condensed"), default="full",
                       help="full GHM model or the dynamically condensed one")
    modes.add_argument("--json", action="store_true", help="one JSON object on stdout")
    reduction_args(modes)
    modes.set_defaults(run=_modes)

    from .pipeline import CORRECTIONS
    from .truncate import NORMALISATIONS

    reduce = sub.add_parser("reduce", help="condensed + truncated modal model (.npz)")
    model_args(reduce)
    reduce.add_argument("--modes", type=int, default=4, help="retained modes (default 4)")
    reduce.add_argument("--output", help="write the model to this .npz file")
    reduce.add_argument("--normalisation", choices=NORMALISATIONS, default="reference")
    reduce.add_argument("--correction", choices=CORRECTIONS, default="none",
                        help="quasi-static correction of the truncation (default none)")
    reduce.add_argument("--bode", help="write a Bode plot (full vs reduced) to this PNG")
    reduce.add_argument("--json", action="store_true")
    reduction_args(reduce)
    reduce.set_defaults(run=_reduce)

    lqr = sub.add_parser("lqr", help="LQR on the reduced model and its closed-loop figures")
    model_args(lqr)
    lqr.add_argument("--modes", type=int, default=4)
    lqr.add_argument("--q", default="1", help="Q diagonal: one value or one per state")
    lqr.add_argument("--r", type=float, default=0.01, help="R (voltage in units of 100 V)")
    lqr.add_argument("--method", choices=("scipy", "casadi"), default="scipy")
    lqr.add_argument("--duration", type=float, default=2.0, help="simulated time (s)")
    lqr.add_argument("--json", action="store_true")
    reduction_args(lqr)
    lqr.set_defaults(run=_lqr)

    from .lqg import DEFAULT_PROCESS_NOISE, DEFAULT_SENSOR_NOISE, SENSORS

    lqg = sub.add_parser("lqg", help="output feedback (Kalman filter + LQR), checked on the "
                                     "full GHM model; writes the controller (.npz)")
    model_args(lqg)
    lqg.add_argument("--sensor", choices=tuple(SENSORS), required=True,
                     help="the measured output (m or m/s)")
    lqg.add_argument("--sensor-noise", type=float, default=None,
                     help="sensor noise, two-sided spectral density in m/sqrt(Hz) or "
                          "(m/s)/sqrt(Hz) (default %s)" % ", ".join(
                              f"{v:g} for {k}" for k, v in DEFAULT_SENSOR_NOISE.items()))
    lqg.add_argument("--process-noise", type=float, default=DEFAULT_PROCESS_NOISE,
                     help="tip force noise, two-sided spectral density in N/sqrt(Hz) "
                          f"(default {DEFAULT_PROCESS_NOISE:g})")
    lqg.add_argument("--modes", type=int, default=4)
    lqg.add_argument("--q", default="1", help="Q diagonal: one value or one per state")
    lqg.add_argument("--r", type=float, default=0.01, help="R (voltage in units of 100 V)")
    lqg.add_argument("--method", choices=("scipy", "casadi"), default="scipy")
    lqg.add_argument("--output", required=True, help="write the controller to this .npz")
    lqg.add_argument("--json", action="store_true")
    reduction_args(lqg)
    lqg.set_defaults(run=_lqg)

    from .objectives import INITIAL_CONDITIONS, OBJECTIVES
    from .tune import METHODS

    tune = sub.add_parser("tune", help="tune the LQR weights by PSO and/or CasADi")
    model_args(tune)
    tune.add_argument("--modes", type=int, default=4)
    tune.add_argument("--method", choices=METHODS, default="both")
    tune.add_argument("--objective", choices=OBJECTIVES, default="closed_loop")
    tune.add_argument("--initial", choices=INITIAL_CONDITIONS, default="release",
                      help="reference initial condition of the objective")
    tune.add_argument("--bounds", type=float, nargs=2, default=[0.01, 100.0],
                      metavar=("LOWER", "UPPER"))
    tune.add_argument("--seed", type=int, default=0)
    tune.add_argument("--particles", type=int, default=30)
    tune.add_argument("--iterations", type=int, default=30)
    tune.add_argument("--evaluations", type=int, default=90, help="CasADi evaluation budget")
    tune.add_argument("--workers", type=int, default=None,
                      help="processes for the PSO (default: the cores, at most 2)")
    tune.add_argument("--json", action="store_true")
    reduction_args(tune)
    tune.set_defaults(run=_tune)

    rep = sub.add_parser("reproduce", help="the paper's section 5: report, results, figures")
    rep.add_argument("--out", default="out", help="output folder (default: out)")
    rep.add_argument("--seed", type=int, default=0)
    rep.add_argument("--json", action="store_true")
    rep.set_defaults(run=_reproduce)

    table2 = sub.add_parser("table2", help="the paper's Table 2 against this model")
    table2.add_argument("--backend", choices=BACKENDS, default=None)
    table2.add_argument("--json", action="store_true")
    table2.set_defaults(run=_table2)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``acld`` console script; returns the exit code."""
    try:
        args = build_parser().parse_args(argv)
    except SystemExit as exc:  # argparse: usage errors (2) and --help (0)
        return int(exc.code or 0)
    try:
        return args.run(args)
    except AcldError as exc:
        print(f"acld: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except BrokenPipeError:  # e.g. `acld modes ... | head`
        return 0


if __name__ == "__main__":
    sys.exit(main())
