"""Every argument and output path of a command line, checked before any work."""

from __future__ import annotations

import argparse
import os

from acld.cli.commands import OUTPUT_KINDS
from acld.cli.options import (
    MAX_CONDENSATION_ITERATIONS,
    MAX_EVALUATIONS,
    MAX_PSO_ITERATIONS,
    MAX_PSO_PARTICLES,
    MAX_SIMULATION_SAMPLES,
    library_default,
)
from acld.cli.weight_options import weight_values
from acld.errors import ModelError


def check_arguments(args: argparse.Namespace) -> None:
    """Check every argument and output path of a parsed command line, before any work.

    Each rule applies to the options of that name, whichever command has them.

    Parameters
    ----------
    args : argparse.Namespace
        As :func:`build_parser` parses it.

    Raises
    ------
    acld.errors.AcldError
        Naming the option and the rule (``--seed: must be >= 0 (got -1)``).
    """
    given = vars(args)

    def has(name):
        return given.get(name) is not None

    _check_sizes(args, has)
    _check_weights_and_times(args, has)
    _check_outputs(args, has)


def _check_sizes(args, has) -> None:
    """The counts and tolerances of the work: modes, condensation, seeds, workers, the
    tuners' budgets and bounds."""
    from acld import checks

    if has("modes"):
        checks.integer("--modes", args.modes, minimum=1)
    if has("tol"):
        checks.number("--tol", args.tol, positive=True, maximum=1.0)
    if has("max_iterations"):
        checks.integer("--max-iterations", args.max_iterations, minimum=0,
                       maximum=MAX_CONDENSATION_ITERATIONS)
    if has("seed"):
        checks.integer("--seed", args.seed, minimum=0)
    if has("workers"):
        from acld.study.pool import check_workers

        check_workers(args.workers, "--workers")
    if has("particles"):
        checks.integer("--particles", args.particles, minimum=1, maximum=MAX_PSO_PARTICLES)
    if has("iterations"):
        checks.integer("--iterations", args.iterations, minimum=1, maximum=MAX_PSO_ITERATIONS)
    if has("evaluations"):
        checks.integer("--evaluations", args.evaluations, minimum=1, maximum=MAX_EVALUATIONS)
    if has("bounds"):
        lower, upper = (checks.number("--bounds", v, positive=True) for v in args.bounds)
        if upper <= lower:
            raise ModelError(f"--bounds: empty range, lower {lower:g} >= upper {upper:g}")


def _check_weights_and_times(args, has) -> None:
    """``--q``, ``--r``, ``--tip-load`` and the simulated time (``--dt``, ``--duration``)."""
    from acld import checks

    if has("r"):
        if isinstance(args.r, str):  # lqr: one R per voltage
            weight_values(args.r, "--r", positive=True)
        else:
            checks.number("--r", args.r, positive=True)
    if has("q"):
        weight_values(args.q)
    if has("tip_load"):
        checks.number("--tip-load", args.tip_load)
    if has("dt"):
        checks.number("--dt", args.dt, positive=True)
    if has("duration"):
        from acld.response.simulate import free_vibration

        dt = args.dt if has("dt") else library_default(free_vibration, "dt")
        duration = checks.number("--duration", args.duration, minimum=2 * dt)
        if duration / dt > MAX_SIMULATION_SAMPLES:
            raise ModelError(f"--duration: at most {MAX_SIMULATION_SAMPLES * dt:g} s "
                             f"({MAX_SIMULATION_SAMPLES} samples of {dt:g} s; "
                             f"got {duration:g} s)")


def _check_outputs(args, has) -> None:
    """Every output path: writable, of its kind, and no two the same file."""
    from acld.io.files import check_output_path

    kind = OUTPUT_KINDS.get(args.command)
    outputs = {}
    if kind == "folder":  # the command checks the folder itself, before its work
        if has("output") and str(args.output) == "":
            raise ModelError("--output: must be a folder name, got an empty string")
    elif has("output"):
        outputs["--output"] = check_output_path(args.output, "--output", kind)
    if has("bode"):
        from acld.io.figures import check_figure_path

        outputs["--bode"] = check_figure_path(args.bode, "--bode")
    if len({os.path.abspath(p) for p in outputs.values()}) < len(outputs):
        raise ModelError(f"{' and '.join(outputs)}: must name different files")
