"""``acld reproduce``: the paper's section 5: report, results, figures."""

from __future__ import annotations


from acld.cli.options import (
    json_argument,
    library_default,
    print_json,
    quiet_argument,
    show_progress,
)

#: One line of ``acld --help``.
HELP = "the paper's section 5: report, results, figures"
#: What ``--output`` names (see :func:`acld.cli.checks.check_arguments`).
OUTPUT_KIND = "folder"


def arguments(p) -> None:
    """Add the command's options to ``p``.

    Parameters
    ----------
    p : argparse.ArgumentParser
        The command's parser.
    """
    from acld.report import reproduce

    p.add_argument("--output", "--out", dest="output", default="out",
                   help="output folder (replaced as a whole, atomically)")
    p.add_argument("--seed", type=int, default=library_default(reproduce, "seed"),
                   help="seed of the PSO runs and the white noise (-, integer >= 0)")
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
    from acld.io.progress import Progress
    from acld.report import experiments, reproduce

    # One bar over the run's stages (models; each tuning; Table 4 and the responses; the
    # full-model loops; figures): its ETA assumes stages of equal length, a rough guide.
    stages = 4 + sum(len(v) for v in experiments.TUNING_PLAN.values())
    started = []
    with Progress(stages, "reproduce", enabled=show_progress(args), unit="stage") as bar:
        def log(message: str) -> None:  # called as each stage starts
            bar.update(1 if started else 0, stage=message)
            started.append(message)

        results = reproduce(args.output, seed=args.seed, progress=False, log=log)
        bar.set(stages)
    if args.json:
        print_json({"out": str(args.output), "seconds": results["seconds"],
                     "claims": results["claims"]})
        return 0
    held = sum(c["holds"] for c in results["claims"])
    worst = max(abs(d) for t in results["table2"].values() for d in t["full_rel"])
    print(f"wrote {args.output}/report.md, results.json and figures in "
          f"{results['seconds']:.1f} s")
    print(f"Table 2: largest difference {100 * worst:.3f}% of 12 frequencies; "
          f"qualitative claims holding: {held} of {len(results['claims'])}")
    return 0
