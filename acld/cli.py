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

    name, config = _load(args)
    model = build_model(config, backend=args.backend)
    modes = full_modes(model).first(args.modes)
    if args.json:
        print(json.dumps({
            "config": name, "model": "full", "n_states": 2 * model.n_total,
            "n_physical": model.n_physical, "n_dissipation": model.n_dissipation,
            "frequencies_hz": modes.frequencies_hz.tolist(),
            "damping_ratios": modes.damping_ratios.tolist(),
            "creep_rates": modes.creep_rates.tolist(),
        }))
        return 0
    print(f"{name}: full GHM model, {model.n_physical} physical DOFs + "
          f"{model.n_dissipation} dissipation coordinates")
    print(f"{'mode':>4}  {'frequency (Hz)':>15}  {'damping ratio (%)':>18}")
    for i, (f, z) in enumerate(zip(modes.frequencies_hz, modes.damping_ratios), 1):
        print(f"{i:>4}  {f:>15.4f}  {100 * z:>18.5f}")
    if modes.creep_rates.size:
        rates = ", ".join(f"{r:.4g}" for r in modes.creep_rates[:6])
        more = " ..." if modes.creep_rates.size > 6 else ""
        print(f"creep modes ({modes.creep_rates.size}): decay rates {rates}{more} 1/s")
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


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``acld`` (exposed for the documentation test)."""
    from .config import PAPER_CONFIGS
    from .kernels import BACKENDS

    parser = argparse.ArgumentParser(prog="acld", description="ACLD cantilever beam models.")
    sub = parser.add_subparsers(dest="command", required=True)

    def model_args(p):
        p.add_argument("config", nargs="?", help="TOML configuration file")
        p.add_argument("--paper", choices=PAPER_CONFIGS, help="use a shipped paper beam")
        p.add_argument("--backend", choices=BACKENDS, default=None,
                       help="element kernels (default: c when built, else numpy)")

    modes = sub.add_parser("modes", help="natural frequencies and damping ratios")
    model_args(modes)
    modes.add_argument("--modes", type=int, default=4, help="number of modes (default 4)")
    modes.add_argument("--json", action="store_true", help="one JSON object on stdout")
    modes.set_defaults(run=_modes)

    table2 = sub.add_parser("table2", help="the paper's Table 2 against this model")
    table2.add_argument("--backend", choices=BACKENDS, default=None)
    table2.add_argument("--json", action="store_true")
    table2.set_defaults(run=_table2)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``acld`` console script; returns the exit code."""
    args = build_parser().parse_args(argv)
    try:
        return args.run(args)
    except AcldError as exc:
        print(f"acld: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except BrokenPipeError:  # e.g. `acld modes ... | head`
        return 0


if __name__ == "__main__":
    sys.exit(main())
