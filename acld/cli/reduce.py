"""``acld reduce``: a reduced modal model (.npz or .mat)."""

from __future__ import annotations

import sys
from pathlib import Path

from acld.cli.options import (
    json_argument,
    library_default,
    load_beam,
    model_arguments,
    modes_argument,
    print_json,
    reduction_arguments,
)
from acld.io.formats import FIGURE_SUFFIXES, MODEL_SUFFIXES

#: One line of ``acld --help``.
HELP = ("reduced modal model: the full GHM model's lowest modes (--method condensation: "
        "the paper's condensation first), written as .npz or .mat")
#: What ``--output`` names (see :func:`acld.cli.checks.check_arguments`).
OUTPUT_KIND = MODEL_SUFFIXES


def arguments(p) -> None:
    """Add the command's options to ``p``.

    Parameters
    ----------
    p : argparse.ArgumentParser
        The command's parser.
    """
    from acld.pipeline import CORRECTIONS, reduce_model
    from acld.reduce.outputs import DEFAULT_OUTPUTS
    from acld.reduce.truncate import NORMALISATIONS

    model_arguments(p)
    modes_argument(p, "retained modes")
    p.add_argument("--output", "--out", dest="output",
                   help=f"write the model to this file ({', '.join(MODEL_SUFFIXES)})")
    p.add_argument("--normalisation", choices=NORMALISATIONS,
                   default=library_default(reduce_model, "normalisation"),
                   help="scaling of the modal states")
    p.add_argument("--correction", choices=CORRECTIONS,
                   default=library_default(reduce_model, "correction"),
                   help="quasi-static correction of the truncation")
    p.add_argument("--outputs", default=",".join(DEFAULT_OUTPUTS), metavar="SPEC",
                   help="the model's outputs, a comma list of tip_displacement, "
                        "tip_velocity, charge (each patch's, C), charge_K, displacement@X, "
                        "velocity@X, strain@X (X in m from the root; m, m/s, m/m)")
    p.add_argument("--bode", help="write a Bode plot (full vs reduced, voltage to the first "
                                  f"output, e.g. tip displacement in m/V) to this file "
                                  f"({', '.join(FIGURE_SUFFIXES)})")
    p.add_argument("--sample-rate", type=float, default=None, metavar="HZ",
                   help="also write the model sampled at this rate (Hz) with a zero-order "
                        "hold (each input held over a sample): Ad, Bd, dt, sample_rate_hz "
                        "beside A, B in --output; 1e-3..1e9 Hz")
    json_argument(p)
    reduction_arguments(p, method_flag=True)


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
    from acld.reduce.controllability import check_controllability

    name, red = _reduce(args)
    model = red.reduced
    report = check_controllability(model)
    discrete = (model.to_discrete(args.sample_rate) if args.sample_rate is not None
                else None)
    _write(args, red, name, discrete)
    summary = _summary(args, name, red, report, discrete)
    if args.json:
        print_json(summary)
    else:
        _print_text(args, name, red, report, discrete, summary)
    _warnings(args, model, report, discrete)
    return 0


def _reduce(args) -> tuple:
    """The beam's name and its reduction, the output spec checked first."""
    from acld import reduce_model
    from acld.errors import ModelError
    from acld.reduce.outputs import split_spec

    # Output paths were checked before the work (check_arguments); the model's format
    # follows its ending. The output spec's form too, here; its positions and patch
    # numbers once the beam is read, before any model is built.
    try:
        outputs = split_spec(args.outputs)
    except ModelError as exc:
        raise ModelError(f"--{exc}") from None
    _check_sample_rate(args)
    name, config = load_beam(args)
    try:
        red = reduce_model(config, n_modes=args.modes, normalisation=args.normalisation,
                           correction=args.correction, method=args.reduction, tol=args.tol,
                           max_iterations=args.max_iterations,
                           keep_internal=args.keep_internal_modes, backend=args.backend,
                           outputs=outputs)
    except ModelError as exc:
        raise ModelError(f"--{exc}") if str(exc).startswith("outputs: ") else exc from None
    return name, red


def _write(args, red, name, discrete) -> None:
    """``--bode`` and ``--output``: the figure first (it is the likelier to fail, e.g. the
    plotting backend), then the model; if the model cannot be written either, the new
    figure goes too: a failed command leaves neither of its outputs."""
    from acld.io.model import save_by_suffix

    if args.bode is not None:
        bode_figure(red, args.bode, name)
    if args.output is not None:
        try:
            save_by_suffix(red.reduced, args.output, discrete=discrete)
        except BaseException:
            if args.bode is not None:
                Path(args.bode).unlink(missing_ok=True)
            raise


def _summary(args, name, red, report, discrete) -> dict:
    """The ``--json`` object."""
    model = red.reduced
    return {
        "config": name, "output": args.output,
        "n_states": model.a.shape[0], "frequencies_hz": model.frequencies_hz,
        "outputs": list(model.output_names), "output_units": list(model.output_units),
        "damping_ratios": model.damping_ratios,
        "method": red.method,
        "errors_against_full_model": model.metadata["errors_against_full_model"],
        "condensation": model.metadata.get("condensation"),
        "skipped_internal_modes": model.metadata["full_model"]["skipped_internal_modes"],
        "controllable": not report.uncontrollable, "observable": not report.unobservable,
        "uncontrollable_modes": list(report.uncontrollable),
        "unobservable_modes": list(report.unobservable),
        "gramian_diagonal": report.gramian,
        "load_position_m": model.metadata["load_position_m"],
        # Zero-frequency motions of the supports: not in the reduced model.
        "rigid_body_modes": model.metadata["rigid_body_modes"],
        "discrete": _discrete_summary(discrete),
    }


def _print_text(args, name, red, report, discrete, summary) -> None:
    """The text output."""
    model, c = red.reduced, summary["condensation"]
    print(f"{name}: {model.n_modes}-mode model, {model.a.shape[0]} states "
          f"({red.method} reduction, {model.normalisation} normalisation, "
          f"correction {args.correction})")
    print(f"outputs: {', '.join(model.output_names)}")
    if summary["rigid_body_modes"]:
        print(f"rigid-body modes (not in the model, 0 Hz): "
              f"{', '.join(summary['rigid_body_modes'])}")
    if c is not None:
        print(f"condensation: {c['iterations']} iterations, retained-mode errors "
              f"{c['frequency_error']:.2e} (frequency), {c['damping_error']:.2e} "
              f"(damping)")
    for skipped in summary["skipped_internal_modes"]:
        print(f"  skipped GHM-internal mode: {skipped['frequency_hz']:.4g} Hz, damping "
              f"{100 * skipped['damping_ratio']:.1f}% (physical energy share "
              f"{skipped['physical_share']:.2e})")
    for i, (f, z, g) in enumerate(zip(model.frequencies_hz, model.damping_ratios,
                                      report.gramian), 1):
        print(f"  mode {i}: {f:10.3f} Hz  damping {100 * z:8.4f}%  gramian {g:.3e}")
    if args.output is not None:
        print(f"wrote {args.output}" + ("" if discrete is None else
              f" (with Ad, Bd: zero-order hold at {discrete.sample_rate_hz:g} Hz, "
              f"dt = {discrete.dt:g} s)"))


def _warnings(args, model, report, discrete) -> None:
    """Aliasing of the sampled model; modes the voltage cannot reach or the output see."""
    if discrete is not None and args.sample_rate < 2 * float(model.frequencies_hz.max()):
        print(f"acld: warning: --sample-rate {args.sample_rate:g} Hz is below twice the "
              f"highest retained mode ({model.frequencies_hz.max():.4g} Hz): that mode "
              f"aliases", file=sys.stderr)
    for kind, modes in (("uncontrollable", report.uncontrollable),
                        ("unobservable", report.unobservable)):
        if modes:
            print(f"acld: warning: retained mode(s) {', '.join(map(str, modes))} {kind} "
                  f"from the piezo voltage", file=sys.stderr)


#: Accepted ``--sample-rate`` values (Hz), inclusive.
SAMPLE_RATE_RANGE_HZ = (1e-3, 1e9)


def _check_sample_rate(args) -> None:
    """``--sample-rate``: a positive rate, and an ``--output`` to write the model to."""
    if args.sample_rate is None:
        return
    from acld.checks import number
    from acld.errors import ModelError

    # Beyond these the sampled model is meaningless in float64: at 1e300 Hz Ad rounds to I
    # exactly, at 1e-300 Hz expm overflows (a traceback); any real target lies between.
    number("--sample-rate", args.sample_rate, minimum=SAMPLE_RATE_RANGE_HZ[0],
           maximum=SAMPLE_RATE_RANGE_HZ[1])
    if args.output is None:
        raise ModelError("--sample-rate: give --output too (the sampled model is written "
                         "beside the continuous one)")


def _discrete_summary(discrete) -> dict | None:
    """The sampled model in the JSON summary (``None`` without ``--sample-rate``)."""
    if discrete is None:
        return None
    import numpy as np

    return {"sample_rate_hz": discrete.sample_rate_hz, "dt_s": discrete.dt, "method": "zoh",
            "largest_pole_modulus": float(np.abs(np.linalg.eigvals(discrete.a)).max())}


def bode_figure(red, path, name) -> None:
    """Write the Bode figure of the full and the reduced model (first voltage to the
    model's first output, e.g. the tip displacement).

    Parameters
    ----------
    red : acld.pipeline.Reduction
    path : str
        The figure file.
    name : str
        The beam's name, for the title.
    """
    import numpy as np
    import scipy.sparse as sps
    import scipy.sparse.linalg as spla

    from acld.io.figures import plot_bode
    from acld.reduce.outputs import build_outputs, output_key
    from acld.reduce.statespace import frequency_response

    model, full = red.reduced, red.full
    f = np.logspace(0, np.log10(3 * model.frequencies_hz[-1]), 400)
    first = build_outputs([output_key(model.output_names[0])], full.structure)
    rows = [first.rows(order, full.n_total)[0] for order in (0, 1)]
    reduced = frequency_response(model.a, model.b, model.c, model.d, f)
    curves = {}
    for column in range(model.n_voltages):
        force = full.piezo_force[:, column].astype(complex)
        response = np.empty(f.size, dtype=complex)
        for i, w in enumerate(2 * np.pi * f):
            x = spla.splu(sps.csc_matrix(full.stiffness - w * w * full.mass
                                         + 1j * w * full.damping)).solve(force)
            response[i] = rows[0] @ x + 1j * w * (rows[1] @ x)
        source = f" {model.input_names[column]}" if model.n_voltages > 1 else ""
        curves[f"full GHM model{source}"] = response
        curves[f"reduced ({model.n_modes} modes){source}"] = reduced[:, 0, column]
    what, unit = output_key(model.output_names[0]).replace("_", " "), model.output_units[0]
    inputs = (model.input_names[0] if model.n_voltages == 1
              else "each patch voltage (V), named in the legend")
    short = name.rsplit("/", 1)[-1]
    plot_bode(f, curves, f"{short}: {what} per {inputs}", path, model.frequencies_hz,
              ylabel=f"|{what} / voltage| ({unit}/V)")
    low = np.abs(reduced[0, 0, :model.n_voltages])
    full_low = np.abs([curves[k][0] for k in curves if k.startswith("full")])
    worst = float(np.max(np.abs(low / full_low - 1)))
    if worst > 0.1:
        print(f"acld: warning: the reduced model's gain at {f[0]:g} Hz is {100 * worst:.0f}% "
              f"off the full model's (truncated modes' static share); --correction static "
              f"or creep restores it", file=sys.stderr)
