"""``acld sweep``: a grid of designs: modes [and LQR] per point, a resumable CSV."""

from __future__ import annotations

from acld.cli.options import (
    design_arguments,
    design_document,
    design_weights,
    json_argument,
    print_json,
    quiet_argument,
    show_progress,
)

#: One line of ``acld --help``.
HELP = "a grid of designs: modes [and LQR] per point, a resumable CSV"
#: What ``--output`` names (see :func:`acld.cli.checks.check_arguments`).
OUTPUT_KIND = (".csv",)


def arguments(p) -> None:
    """Add the command's options to ``p``.

    Parameters
    ----------
    p : argparse.ArgumentParser
        The command's parser.
    """
    design_arguments(p, "KEY=START:STOP:NUM (NUM evenly spaced values) or KEY=v1,v2,...; "
                         "KEY a dotted key (patches.0.start, beam.thickness, ...); "
                         "several make a full grid, the last varying fastest",
                     ("give it with --r; neither: no controller, the open-loop modes only",
                      "give it with --q"))
    p.add_argument("--output", "--out", dest="output", required=True,
                   help="the table (.csv); a table of the same sweep is resumed")
    p.add_argument("--workers", type=int, default=None,
                   help="local processes (-; default: the idle cores: the available ones "
                        "less the load average)")
    p.add_argument("--scheduler", default=None, metavar="tcp://HOST:PORT",
                   help="run the points on this Dask scheduler instead")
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
    from acld.io.files import check_output_path
    from acld.study.sweep import columns, make_settings, parse_vary, run_sweep
    from acld.study.table_plot import units_sidecar_path, write_units_sidecar

    check_output_path(units_sidecar_path(args.output), "--output", (".json",))
    variations = [parse_vary(v) for v in args.vary]
    q, r = design_weights(args)
    settings = make_settings(args.modes, q, r, args.release_deflection, args.backend)
    doc = design_document(args)
    summary = run_sweep(doc, variations, settings, args.output, workers=args.workers,
                        scheduler=args.scheduler, progress=show_progress(args))
    units = write_units_sidecar(args.output, columns([v.key for v in variations], settings))
    if args.json:
        print_json({**summary.as_dict(), "units": str(units)})
        return 0
    print(f"wrote {summary.out}: {summary.points} points ({summary.computed} computed, "
          f"{summary.reused} reused, {summary.failed} failed); units of its columns in "
          f"{units}")
    return 0
