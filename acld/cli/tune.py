"""``acld tune``: tune the LQR weights by PSO and/or CasADi."""

from __future__ import annotations

from acld.cli.options import (
    json_argument,
    library_default,
    load_beam,
    model_arguments,
    modes_argument,
    print_json,
    quiet_argument,
    reduction_arguments,
    require_controllable,
    show_progress,
)

#: One line of ``acld --help``.
HELP = "tune the LQR weights by PSO and/or CasADi"
#: What ``--output`` names (see :func:`acld.cli.checks.check_arguments`).
OUTPUT_KIND = (".json",)


def arguments(p) -> None:
    """Add the command's options to ``p``.

    Parameters
    ----------
    p : argparse.ArgumentParser
        The command's parser.
    """
    from acld.control.objectives import INITIAL_CONDITIONS, make_problem, objectives
    from acld.control.tune import METHODS, PSOSettings, pso, tune_casadi

    model_arguments(p)
    modes_argument(p, "retained modes")
    p.add_argument("--method", choices=METHODS, default="both", help="tuner(s) to run")
    p.add_argument("--objective", choices=tuple(objectives("weights")),
                   default=library_default(make_problem, "objective"), help="objective to minimise")
    p.add_argument("--initial", choices=INITIAL_CONDITIONS,
                   default=library_default(make_problem, "initial"),
                   help="reference initial condition of the objective")
    p.add_argument("--bounds", type=float, nargs=2,
                   default=list(library_default(make_problem, "bounds")), metavar=("LOWER", "UPPER"),
                   help="bounds of every weight Q1..Qn, R1..Rm (-, > 0)")
    p.add_argument("--seed", type=int, default=library_default(pso, "seed"),
                   help="seed of the random numbers (-, integer >= 0)")
    settings = PSOSettings()
    p.add_argument("--particles", type=int, default=settings.particles,
                   help="PSO swarm size (-)")
    p.add_argument("--iterations", type=int, default=settings.iterations,
                   help="PSO iterations, the initial swarm included (-)")
    p.add_argument("--evaluations", type=int, default=library_default(tune_casadi, "max_evaluations"),
                   help="CasADi evaluation budget, all starts together (-)")
    p.add_argument("--workers", type=int, default=None,
                   help="processes for the PSO (-; default: the idle cores, at most 2)")
    p.add_argument("--output", "--out", dest="output",
                   help="write the tuned weights (the better run's), the objective and the "
                        "model summary to this file (.json), for `acld lqr --weights`")
    json_argument(p)
    quiet_argument(p)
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
    from acld import reduce_model
    import numpy as np

    from acld.control.objectives import make_problem
    from acld.control.tune import weights_document
    from acld.io.weights import save_weights
    from acld.response.simulate import release_peak_voltages

    name, config = load_beam(args)
    model = reduce_model(config, n_modes=args.modes, method=args.reduction, tol=args.tol,
                         max_iterations=args.max_iterations,
                         keep_internal=args.keep_internal_modes, backend=args.backend).reduced
    require_controllable(model, args)  # tuning weights the piezo cannot act on is moot
    problem = make_problem(model, args.objective, bounds=tuple(args.bounds),
                           initial=args.initial)
    runs = _tune(args, problem)
    if args.output:
        best = min(runs.values(), key=lambda r: r.value)
        save_weights(args.output, weights_document(best, problem, model))
    # The simulated peak of the release, as acld lqr and acld sweep compute it (the
    # objective itself uses V(0) and a bound on |V(t)|, module acld.control.objectives).
    peaks = {k: release_peak_voltages(model, r.evaluation.gain_v, problem.release_displacement_m)
             if r.evaluation.stable else np.full(problem.n_voltages, np.nan)
             for k, r in runs.items()}
    if args.json:
        out = {k: {**{key: v for key, v in r.as_dict().items() if key != "history"},
                   "peak_voltages_v": peaks[k].tolist()}
               for k, r in runs.items()}
        print_json(out[args.method] if args.method != "both" else out)
        return 0
    _print_text(args, name, problem, runs, peaks)
    return 0


def _tune(args, problem) -> dict:
    """The runs of ``--method``: method name -> :class:`acld.control.tune.TuningResult`."""
    from acld.control.tune import PSOSettings, default_workers, pso, tune_casadi

    settings = PSOSettings(particles=args.particles, iterations=args.iterations)
    progress = show_progress(args)
    runs = {}
    if args.method in ("pso", "both"):
        workers = default_workers() if args.workers is None else args.workers
        runs["pso"] = pso(problem, settings, seed=args.seed, workers=workers,
                          progress=progress)
    if args.method in ("casadi", "both"):
        runs["casadi"] = tune_casadi(problem, max_evaluations=args.evaluations, seed=args.seed,
                                     progress=progress)
    return runs


def _print_text(args, name, problem, runs, peaks) -> None:
    """The text output."""
    print(f"{name}: tuning Q1..Q{problem.n_states} and R1..R{problem.n_voltages}, objective "
          f"{args.objective} ({args.initial}), bounds {args.bounds[0]:g}..{args.bounds[1]:g}")
    for label, r in runs.items():
        print(f"{label:>7}: objective {r.value:.6g} after {r.evaluations} evaluations "
              f"in {r.seconds:.2f} s")
        print(f"         q = [{', '.join(f'{v:.4g}' for v in r.q)}], "
              f"r = [{', '.join(f'{v:.4g}' for v in r.r)}]")
        zeta = ", ".join(f"{100 * z:.2f}%" for z in r.evaluation.damping_ratios)
        volts = ", ".join(f"{abs(v):.0f}" for v in r.evaluation.release_voltage_v)
        peak = ", ".join(f"{v:.0f}" for v in peaks[label])
        print(f"         closed-loop damping {zeta}; after a "
              f"{1e3 * problem.release_displacement_m:g} mm release: voltage {volts} V at "
              f"t = 0, peak {peak} V (ratings "
              f"{', '.join(f'{v:g}' for v in problem.voltage_limits_v)} V)")
    if args.output:
        print(f"wrote {args.output}")
