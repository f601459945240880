"""``acld optimise``: optimise patch placement, length, thicknesses for a named objective."""

from __future__ import annotations

import sys

from acld.cli.options import (
    design_arguments,
    design_document,
    design_weights,
    json_argument,
    library_default,
    print_json,
    quiet_argument,
    show_progress,
)

#: One line of ``acld --help``.
HELP = "optimise patch placement, length, thicknesses for a named objective"
#: What ``--output`` names (see :func:`acld.cli.checks.check_arguments`).
OUTPUT_KIND = (".toml",)


def arguments(p) -> None:
    """Add the command's options to ``p``.

    Parameters
    ----------
    p : argparse.ArgumentParser
        The command's parser.
    """
    from acld.control.registry import objectives
    from acld.study.optimise import DEFAULT_Q, DEFAULT_R, make_optimise_settings

    design = objectives("design")

    design_arguments(p, "KEY=LOW:HIGH, KEY a dotted key of a number (patches.0.start, "
                         "patches.0.length, patches.0.piezo.thickness, ...); several: a box",
                     (f"default {DEFAULT_Q:g}", f"default {DEFAULT_R:g}"))
    p.add_argument("--objective", required=True, choices=tuple(design),
                   help="; ".join(f"{o.name}: {o.description}" for o in design.values())
                   + f" (fixed weights default to Q = {DEFAULT_Q:g}, R = {DEFAULT_R:g})")
    for flag, parameter, text in (
            ("--seed", "seed", "seed of the differential evolution (-, integer >= 0)"),
            ("--generations", "generations", "differential evolution generations after "
                                             "the initial population (-)"),
            ("--population", "population", "population per optimised key (-)"),
            ("--polish", "polish_evaluations", "Nelder-Mead polish evaluations (-, 0: none)"),
            ("--tune-evaluations", "tune_evaluations", "tuned_cost: CasADi evaluations "
                                                       "per design (-)")):
        p.add_argument(flag, type=int, default=library_default(make_optimise_settings, parameter),
                       help=text)
    p.add_argument("--workers", type=int, default=None,
                   help="processes evaluating each generation (-; default: 1)")
    p.add_argument("--output", "--out", dest="output", default=None,
                   help="write the best design as a complete configuration (.toml), ready "
                        "for acld modes/lqr/tune")
    json_argument(p)
    quiet_argument(p)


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
    from acld.study.best_design import bound_warning, on_bounds
    from acld.study.optimise import DEFAULT_Q, DEFAULT_R, make_optimise_settings, optimise
    from acld.study.grid import parse_bounds

    bounds = [parse_bounds(v) for v in args.vary]
    q, r = design_weights(args, DEFAULT_Q, DEFAULT_R)
    settings = make_optimise_settings(
        args.objective, args.modes, q, r, args.release_deflection,
        tune_evaluations=args.tune_evaluations, seed=args.seed, generations=args.generations,
        population=args.population, polish_evaluations=args.polish, backend=args.backend)
    doc = design_document(args)
    result = optimise(doc, bounds, settings, workers=args.workers,
                      progress=show_progress(args))
    shown, snippet = _rounded(result, bounds)
    warning = bound_warning(on_bounds(result.x, bounds))
    if warning:
        print(warning, file=sys.stderr)
    if args.output is not None:
        _write_configuration(result, shown, args.output)
    if args.json:
        print_json({**result.as_dict(), "x_rounded": shown, "toml_rounded": snippet,
                    "on_bounds": [{"key": k, "bound": side, "value": b}
                                  for k, side, b in on_bounds(result.x, bounds)],
                    "output": args.output})
        return 0
    from acld.study.optimise import describe_best

    figures = result.evaluation.figures or {}
    if any(v > r for v, r in zip(figures.get("peak_voltages_v", ()),
                                 figures.get("voltage_ratings_v", ()))):
        print("acld: warning: the best design exceeds a patch's voltage rating (see the "
              "snippet's comment); widen the box or lower the weights", file=sys.stderr)
    print(f"best: {describe_best(result.objective, result.evaluation)} after "
          f"{result.evaluations} designs in {result.seconds:.1f} s: "
          + ", ".join(f"{k} = {v!r}" for k, v in shown.items()), file=sys.stderr)
    print(snippet, end="")
    if args.output is not None:
        print(f"wrote {args.output}", file=sys.stderr)
    return 0


def _rounded(result, bounds) -> tuple[dict, str]:
    """The best values rounded to the search's resolution, and the TOML snippet of them."""
    from acld.study.best_design import RESOLUTION, rounded
    from acld.study.optimise import describe_best, toml_snippet
    from acld.study.sweep import apply_values

    shown = rounded(result.x, bounds)
    comment = (f"acld optimise: {describe_best(result.objective, result.evaluation)} at "
               + ", ".join(f"{k} = {v!r}" for k, v in shown.items())
               + f" (rounded to {RESOLUTION:g} of each box width)")
    return shown, toml_snippet(apply_values(result.document, shown), list(shown), comment)


def _write_configuration(result, shown: dict, path) -> None:
    """The whole best configuration as TOML, checked by the configuration's own rules
    before it is written (atomically)."""
    from acld.io.files import write_text_atomic
    from acld.model.config import loads_config
    from acld.study.optimise import toml_snippet
    from acld.study.sweep import apply_values

    doc = apply_values(result.document, shown)
    from acld.study.best_design import RESOLUTION

    text = toml_snippet(doc, list(doc), "acld optimise: the best design, a complete "
                                        "configuration (optimised values rounded to "
                                        f"{RESOLUTION:g} of each box width)")
    loads_config(text, source=str(path))
    write_text_atomic(path, text, "--output")
