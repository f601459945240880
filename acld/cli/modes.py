"""``acld modes``: natural frequencies and damping ratios."""

from __future__ import annotations

import math

from acld.cli.options import (
    json_argument,
    load_beam,
    model_arguments,
    modes_argument,
    print_json,
    reduction_arguments,
)

#: One line of ``acld --help``.
HELP = "natural frequencies and damping ratios"


def arguments(p) -> None:
    """Add the command's options to ``p``.

    Parameters
    ----------
    p : argparse.ArgumentParser
        The command's parser.
    """
    model_arguments(p)
    modes_argument(p, "number of modes")
    p.add_argument("--model", choices=("full", "condensed"), default="full",
                   help="full GHM model or the dynamically condensed one")
    json_argument(p)
    reduction_arguments(p, route=False)


def supports_line(config, model) -> str:
    """One line: the supports, the load position and the rigid-body modes (listed apart).

    Parameters
    ----------
    config : acld.model.config.BeamConfig
    model : acld.model.ghm.GHMModel
    """
    rigid = model.rigid_body_names
    listed = (f"rigid-body modes ({len(rigid)}, 0 Hz, not among the modes): "
              f"{', '.join(rigid)}" if rigid else "no rigid-body mode")
    return (f"supports {config.supports}; load and tip outputs at x = {config.load_x:.6g} m; "
            f"{listed}")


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
    from acld import build_model

    name, config = load_beam(args)
    model = build_model(config, backend=args.backend)
    modes, n_states, what, extra = _modes(args, model)
    if args.json:
        print_json({
            "config": name, "model": args.model, "n_states": n_states,
            "n_physical": model.n_physical, "n_dissipation": model.n_dissipation,
            "frequencies_hz": modes.frequencies_hz, "damping_ratios": modes.damping_ratios,
            "creep_rates": modes.creep_rates,
            "supports": config.supports, "load_position_m": config.load_x,
            # Zero-frequency motions the supports leave, never among the modes.
            "rigid_body_modes": list(model.rigid_body_names),
            # The same records as `reduce --json` and the model files.
            "skipped_internal_modes": [
                {"frequency_hz": float(abs(z) / (2 * math.pi)),
                 "damping_ratio": float(-z.real / abs(z))} for z in modes.internal_eigenvalues],
            **extra,
        })
        return 0
    _print_text(name, what, config, model, modes, extra)
    return 0


def _modes(args, model) -> tuple:
    """The modes of the full or the condensed model, its state count, what it is (for
    the text) and the condensation's figures (empty for the full model)."""
    from acld import full_modes
    from acld.model.viscoelastic import full_model_name
    from acld.reduce.condense import condense_dissipation_coordinates

    reference = full_modes(model, args.modes, keep_internal=args.keep_internal_modes)
    if args.model != "condensed":
        # First-order internal coordinates (ADF) have no velocity state.
        return (reference.first(args.modes), 2 * model.n_total - model.first_order.size,
                f"{full_model_name(model.structure.viscoelastic)}, {model.n_physical} "
                f"physical DOFs + {model.n_dissipation} dissipation coordinates", {})
    condensed = condense_dissipation_coordinates(model, n_modes=args.modes, tol=args.tol,
                                                 max_iterations=args.max_iterations,
                                                 reference=reference)
    extra = {"iterations": condensed.iterations,
             "frequency_error": condensed.frequency_error,
             "damping_error": condensed.damping_error,
             "guyan_frequency_error": condensed.guyan.frequency_error,
             "guyan_damping_error": condensed.guyan.damping_error}
    return (condensed.structural_modes.first(args.modes), 2 * model.n_physical,
            f"condensed model, {model.n_physical} physical DOFs "
            f"({condensed.iterations} iterations of Eq. 26)", extra)


def _print_text(name, what, config, model, modes, extra) -> None:
    """The text output."""
    print(f"{name}: {what}")
    print(supports_line(config, model))
    print(f"{'mode':>4}  {'frequency (Hz)':>15}  {'damping ratio (%)':>18}")
    for i, (f, z) in enumerate(zip(modes.frequencies_hz, modes.damping_ratios), 1):
        print(f"{i:>4}  {f:>15.4f}  {100 * z:>18.5f}")
    if modes.creep_rates.size:
        rates = ", ".join(f"{r:.4g}" for r in modes.creep_rates[:6])
        more = " ..." if modes.creep_rates.size > 6 else ""
        print(f"creep modes ({modes.creep_rates.size}): decay rates {rates}{more} 1/s")
    if modes.internal_eigenvalues.size:
        listed = ", ".join(f"{abs(z) / 2 / 3.141592653589793:.4g} Hz ({-z.real / abs(z):.0%})"
                           for z in modes.internal_eigenvalues[:6])
        print(f"skipped GHM-internal modes ({modes.internal_eigenvalues.size}): {listed}"
              " (--keep-internal-modes keeps them)")
    if extra:
        print(f"largest error of these modes against the full model: frequency "
              f"{extra['frequency_error']:.2e}, damping ratio {extra['damping_error']:.2e} "
              f"(static start: {extra['guyan_frequency_error']:.2e}, "
              f"{extra['guyan_damping_error']:.2e})")
