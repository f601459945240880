"""``acld fit-ghm``: fit GHM terms to measured complex modulus data (CSV)."""

from __future__ import annotations

from acld.cli.options import json_argument, library_default, quiet_argument, show_progress
from acld.errors import ConfigError
from acld.io.formats import FIGURE_SUFFIXES

#: One line of ``acld --help``.
HELP = "fit GHM terms to measured complex modulus data (CSV)"


def arguments(p) -> None:
    """Add the command's options to ``p``.

    Parameters
    ----------
    p : argparse.ArgumentParser
        The command's parser.
    """
    from acld.model.temperature import SHIFT_MODELS
    from acld.study.ghm_fit import DEFAULT_TOLERANCE, MAX_TERMS, fit_ghm

    p.add_argument("data", help="CSV with frequency_hz and storage_modulus_pa and "
                                "loss_modulus_pa or loss_factor (shear), or "
                                "youngs_storage_modulus_pa and youngs_loss_modulus_pa or "
                                "loss_factor (extension, with --poisson-ratio); a "
                                "temperature_c column (degC) fits a master curve (Hz, Pa)")
    p.add_argument("--poisson-ratio", type=float, default=None,
                   help="converts extension data: G = E / (2 (1 + nu)) (-)")
    p.add_argument("--shift-model", choices=SHIFT_MODELS, default="wlf",
                   help="temperature shift of a master curve: wlf (c1, c2) or arrhenius "
                        "(activation energy)")
    p.add_argument("--reference-temperature", type=float, default=None,
                   help="reference temperature of a master curve, one of the measured "
                        "ones (degC; default: the middle one)")
    p.add_argument("--terms", default="auto",
                   help=f"number of GHM terms (1-{MAX_TERMS}) or auto: the least within "
                        f"--tolerance")
    p.add_argument("--tolerance", type=float, default=DEFAULT_TOLERANCE,
                   help="largest relative |G*| and loss factor error for --terms auto (-)")
    p.add_argument("--seed", type=int, default=library_default(fit_ghm, "seed"),
                   help="seed of the random starts (-)")
    json_argument(p)
    quiet_argument(p)
    p.add_argument("--plot", help="write storage modulus and loss factor, data and fit, to "
                                  f"this file ({', '.join(FIGURE_SUFFIXES)})")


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
    from acld import checks
    from acld.io.figures import check_figure_path
    from acld.io.modulus_data import read_modulus_table
    from acld.study.ghm_fit import MAX_TERMS, fit_ghm

    terms = args.terms
    if terms != "auto":
        try:
            terms = int(terms)
        except ValueError:
            raise ConfigError("--terms", f"must be an integer from 1 to {MAX_TERMS} or auto "
                                         f"(got {terms!r})") from None
    checks.number("--tolerance", args.tolerance, positive=True)
    if args.poisson_ratio is not None and not 0 < args.poisson_ratio <= 0.5:
        raise ConfigError("--poisson-ratio", f"must be in (0, 0.5] (got {args.poisson_ratio:g})")
    if args.plot is not None:
        check_figure_path(args.plot, "--plot")
    table = read_modulus_table(args.data, args.poisson_ratio)
    if len(table.temperatures) > 1:
        if args.reference_temperature not in (None, *table.temperatures):
            listed = ", ".join(f"{t:g}" for t in table.temperatures)
            raise ConfigError("--reference-temperature", f"must be one of the measured "
                                                         f"temperatures ({listed} degC; got "
                                                         f"{args.reference_temperature:g})")
        return _master_curve(args, table, terms)
    if args.reference_temperature is not None:
        raise ConfigError("--reference-temperature", "goes with data at several "
                                                     "temperatures (a temperature_c column)")
    return _report(args, table, fit_ghm(*table.isotherm(), terms=terms,
                                        tolerance=args.tolerance, seed=args.seed,
                                        progress=show_progress(args)),
                   table.isotherm(), {})


def _master_curve(args, table, terms) -> int:
    import numpy as np

    from acld.study.master_curve import fit_master_curve

    master = fit_master_curve(table, terms=terms, model=args.shift_model,
                              reference_temperature=args.reference_temperature,
                              tolerance=args.tolerance, seed=args.seed)
    reduced = table.frequency_hz * master.shift.shift_factor(table.temperature_c)
    order = np.argsort(reduced, kind="stable")
    return _report(args, table, master.fit,
                   (reduced[order], table.storage_pa[order], table.loss_pa[order]),
                   {key: v for key, v in master.as_dict().items()
                    if key in ("temperature_shift", "temperatures_c",
                               "measured_log10_shifts", "shift_rms_error")})


def _report(args, table, fit, curve, extra: dict) -> int:
    from acld.io.files import dumps_json
    from acld.study.ghm_fit import ModulusData, plot_fit, snippet_number, toml_snippet

    what = "master curve at reduced frequencies" if extra else "fit"
    if args.plot is not None:
        plot_fit(fit, ModulusData(*curve), args.plot,
                 title=f"{args.data}: {fit.n_terms}-term GHM {what}")
    if args.json:
        print(dumps_json({"data": str(args.data), "n_points": int(table.frequency_hz.size),
                          **fit.as_dict(), **extra, "plot": args.plot}))
        return 0
    f = table.frequency_hz
    print(f"# {args.data}: {f.size} points, {f.min():g}-{f.max():g} Hz"
          + (f" at {len(extra['temperatures_c'])} temperatures, "
             f"{min(extra['temperatures_c']):g}-{max(extra['temperatures_c']):g} degC; "
             f"shift fitted within {extra['shift_rms_error']:.2g} decades rms" if extra
             else "") + "; paste under [patches.viscoelastic]")
    print(toml_snippet(fit), end="")
    if extra:
        shift = extra["temperature_shift"]
        print("temperature_shift = { " + ", ".join(
            f'{k} = "{v}"' if isinstance(v, str) else f"{k} = {snippet_number(v)!r}"
            for k, v in shift.items()) + " }  # degC, K, J/mol")
    if args.plot is not None:
        print(f"# wrote {args.plot}")
    return 0
