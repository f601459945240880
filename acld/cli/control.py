"""``acld control``: design a controller with one of the laws, close it on the full GHM
model (nominal and scaled VEM moduli) and write it only if every loop is stable."""

from __future__ import annotations

import contextlib
import sys

from acld.cli.options import (
    json_argument,
    library_default,
    load_beam,
    model_arguments,
    modes_argument,
    plot_arguments,
    print_json,
    reduction_arguments,
    require_controllable,
)
from acld.cli.weight_options import lq_weight_arguments, lq_weights

#: One line of ``acld --help``.
HELP = ("output feedback by a control law (lqg, hinf, ppf), closed on the full GHM model "
        "at nominal and scaled VEM moduli; writes the controller (.npz), and with --plot DIR "
        "its figures on the full model, only if stable")
#: What ``--output`` names (see :func:`acld.cli.checks.check_arguments`).
OUTPUT_KIND = (".npz",)


def law_arguments(p, sensor_choices=None) -> None:
    """The options every law shares, and the lqg law's (``acld lqg`` has them too).

    Parameters
    ----------
    p : argparse.ArgumentParser
    sensor_choices : tuple of str, optional
        Restrict ``--sensor`` to one of these (``acld lqg``); default a comma-separated
        list checked by the law.
    """
    from acld.control.laws import DEFAULT_RESIDUAL_MODES
    from acld.control.lqg import DEFAULT_PROCESS_NOISE, DEFAULT_SENSOR_NOISE, design_lqg
    from acld.control.lqr import METHODS
    from acld.control.verify import VEM_SCALES

    model_arguments(p, temperature_range=True)
    modes_argument(p, "retained (regulated) modes")
    if sensor_choices:
        p.add_argument("--sensor", choices=sensor_choices, required=True,
                       help="the measured output (m or m/s)")
    else:
        p.add_argument("--sensor", default=None,
                       help="measured outputs, comma-separated: tip_displacement (m), "
                            "tip_velocity (m/s), displacement@X (m), velocity@X (m/s), "
                            "strain@X (m/m), X in m from the root, charge or charge_K (C) "
                            "(default: the law's; ppf reads charge, hinf the tip outputs)")
    p.add_argument("--sensor-noise", type=float, default=None,
                   help="lqg: sensor noise, two-sided spectral density in m/sqrt(Hz) or "
                        "(m/s)/sqrt(Hz) (default %s)" % ", ".join(
                            f"{v:g} for {k}" for k, v in DEFAULT_SENSOR_NOISE.items()))
    p.add_argument("--process-noise", type=float, default=DEFAULT_PROCESS_NOISE,
                   help="lqg: tip force noise, two-sided spectral density (N/sqrt(Hz))")
    lq_weight_arguments(p, law="lqg")
    p.add_argument("--method", choices=METHODS, default=library_default(design_lqg, "method"),
                   help="lqg: Riccati solver (default auto: slycot where installed, then "
                        "scipy where its answer fails the verification)")
    p.add_argument("--rolloff", default=str(library_default(design_lqg, "rolloff")),
                   help="lqg: corner of the sensor's roll-off filter in units of the highest "
                        "regulated mode's |lambda| (-), or 'none' (the old, unsafe design)")
    p.add_argument("--residual-modes", type=int, default=DEFAULT_RESIDUAL_MODES,
                   help="lqg: modes above --modes in the estimator, not regulated, Q = 0 (-)")
    p.add_argument("--vem-scale", default=",".join(f"{v:g}" for v in VEM_SCALES),
                   metavar="LO,HI",
                   help="also close the loop on full models with every g_inf times LO "
                        "and times HI (-), or 'none'")
    p.add_argument("--allow-unstable", action="store_true",
                   help="write the controller even when a full-model loop is unstable")
    p.add_argument("--output", "--out", dest="output", required=True,
                   help="write the controller to this file (.npz)")
    plot_arguments(p, "the nominal full GHM model (the loop the controller was verified "
                      "on; written only with the controller)",
                   "simulated time of the --plot responses (s)")
    json_argument(p)
    reduction_arguments(p)


def arguments(p) -> None:
    """Add the command's options to ``p``.

    Parameters
    ----------
    p : argparse.ArgumentParser
        The command's parser.
    """
    from acld.control.laws import LAWS

    p.add_argument("--law", choices=tuple(LAWS), default="lqg",
                   help="; ".join(f"{k}: {v.summary}" for k, v in LAWS.items()))
    p.add_argument("--target-modes", default=None,
                   help="ppf: the modes the filters are tuned to, 1-based, comma-separated "
                        "(default the first)")
    law_arguments(p)


#: ``--vem-scale``'s range: a VEM's modulus changes by a factor of about 10 over 10 degC;
#: three decades either way is far beyond any material and keeps every g_inf physical.
VEM_SCALE_RANGE = (1e-3, 1e3)
#: ``--rolloff``'s largest corner, in units of the highest regulated mode's ``|lambda|``.
ROLLOFF_MAX = 1e3


def _vem_scales(text: str) -> tuple:
    from acld.checks import number

    if text.strip().lower() == "none":
        return ()
    parts = text.split(",")
    try:
        values = tuple(number("--vem-scale", float(v), positive=True, minimum=VEM_SCALE_RANGE[0],
                              maximum=VEM_SCALE_RANGE[1]) for v in parts)
    except ValueError:
        from acld.errors import ModelError

        raise ModelError(f"--vem-scale: must be LO,HI (two positive numbers) or 'none', "
                         f"got {text!r}") from None
    if len(values) != 2:
        from acld.errors import ModelError

        raise ModelError(f"--vem-scale: must be LO,HI (two positive numbers) or 'none', "
                         f"got {len(values)} value(s)")
    return values


def _options(args) -> dict:
    """The laws' settings from the command line, checked before any work."""
    from acld.checks import integer, number
    from acld.control.lqg import NOISE_RANGE

    rolloff = args.rolloff
    # A corner beyond 1e3 |lambda| filters nothing the loop could see, and overflows the
    # filter's realisation long before 1e300.
    rolloff = None if str(rolloff).lower() == "none" else number(
        "--rolloff", _float("--rolloff", rolloff), positive=True, maximum=ROLLOFF_MAX)
    options = {
        "sensor_noise": (None if args.sensor_noise is None
                         else number("--sensor-noise", args.sensor_noise, positive=True,
                                     minimum=NOISE_RANGE[0], maximum=NOISE_RANGE[1])),
        "process_noise": number("--process-noise", args.process_noise, positive=True,
                                minimum=NOISE_RANGE[0], maximum=NOISE_RANGE[1]),
        "method": args.method, "rolloff": rolloff,
        "residual_modes": integer("--residual-modes", args.residual_modes, minimum=0,
                                  maximum=100),
    }
    if getattr(args, "target_modes", None):
        options["target_modes"] = tuple(integer("--target-modes", _float(
            "--target-modes", v), minimum=1) for v in args.target_modes.split(","))
    return options


def _float(option: str, text) -> float:
    from acld.errors import ModelError

    try:
        value = float(text)
    except (TypeError, ValueError):
        raise ModelError(f"{option}: must be a number, got {text!r}") from None
    return int(value) if option == "--target-modes" and value == int(value) else value


def run(args) -> int:
    """Run the command.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line.

    Returns
    -------
    int
        The exit code (0; errors and refused loops raise :class:`acld.errors.AcldError`).
    """
    return run_law(args, args.law)


def run_law(args, law_name: str) -> int:
    """Design, check and write one law's controller (``acld control`` and ``acld lqg``).

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line (the options of :func:`law_arguments`).
    law_name : str
        A key of :data:`acld.control.laws.LAWS`.

    Returns
    -------
    int
    """
    from acld.control.laws import save_controller

    output, n_modes, options, scales, span = _checked(args)
    name, config = load_beam(args)
    _check_temperatures(config, span)
    red, ctrl = _design(args, law_name, config, n_modes, options)
    verification = _verify(args, red, ctrl, config, scales, span)
    # The figures are built before anything is written, and written only with the
    # controller: a refused controller writes no figure.
    figures, peaks = (_figures(args, red, ctrl, name, law_name) if args.plot is not None
                      else (None, None))
    save_controller(ctrl, output)
    if figures is not None:
        from acld.io.loop_figures import write_lqr_figures

        figures = [str(p) for p in write_lqr_figures(figures, args.plot)]
        _warn_ratings(config, red.reduced, peaks)
    from acld.cli.control_output import print_text, result_dict

    result = result_dict(name, output, law_name, red.reduced, n_modes, ctrl, verification,
                         options)
    result.update(figures=figures,
                  release_peak_voltages_v=None if peaks is None else peaks.tolist())
    if args.json:
        print_json(result)
        return 0
    print_text(name, result, verification, ctrl, red.reduced, n_modes)
    return 0


def _checked(args) -> tuple:
    """The output path, ``--modes``, the laws' settings, the VEM scales, the temperature
    range (``--temperature A:B``; a single ``--temperature`` is left for the beam) and
    the figure folder, checked before any work."""
    from acld.checks import integer
    from acld.io.files import check_output_path

    output = check_output_path(args.output, "--output", (".npz",))
    n_modes = integer("--modes", args.modes, minimum=1)
    options = _options(args)
    scales = _vem_scales(args.vem_scale)
    span = _temperature_span(args)
    if args.plot is not None:
        from acld.io.loop_figures import check_figure_folder

        check_figure_folder(args.plot)
    return output, n_modes, options, scales, span


def _temperature_span(args):
    """``--temperature``: ``A:B`` is returned as ``(A, B)`` (degC, ``A < B``) and the beam
    built at its own temperature; a single value stays in ``args`` as a number."""
    from acld.checks import number
    from acld.errors import ConfigError, ModelError

    text = args.temperature
    if text is None:
        return None
    parts = str(text).split(":")
    rule = "must be T or A:B (degC, A < B)"
    try:
        values = [number("--temperature", float(v), minimum=-273.15) for v in parts]
    except (ValueError, ModelError):
        raise ConfigError("--temperature", f"{rule}, above -273.15, got {text!r}") from None
    if len(values) == 1:
        args.temperature = values[0]
        return None
    if len(values) != 2 or not values[0] < values[1]:
        raise ConfigError("--temperature", f"{rule}, got {text!r}")
    args.temperature = None
    return tuple(values)


def _check_temperatures(config, span) -> None:
    """Every layer has a temperature model that describes the whole range (before any
    work; the models depend on the range's ends monotonically, so the ends suffice)."""
    from acld.control.verify import config_at_temperature
    from acld.errors import ConfigError

    if span is None:
        return
    for t in span:
        try:
            config_at_temperature(config, t)
        except ConfigError as exc:
            key = "" if exc.key == "--temperature" else f"{exc.key} "
            raise ConfigError("--temperature", f"{key}{exc.rule}") from None


def _design(args, law_name, config, n_modes, options) -> tuple:
    """The reduction (with the law's extra modes and the sensors) and the controller."""
    from acld import build_model, reduce_model
    from acld.control.laws import LAWS, design
    from acld.reduce.statespace import check_dense_size

    # Every law is checked on the dense full model: refuse before the work if that
    # cannot fit (the model alone is quick to build).
    check_dense_size(build_model(config, backend=args.backend).mass.shape[0],
                     f"{law_name}'s check on the full model")
    law = LAWS[law_name]
    if law_name != "lqg":
        options["residual_modes"] = 0
    sensors = (_sensors(args.sensor, config, options) if args.sensor is not None
               else law.default_sensors)
    outputs = list(sensors)
    if law_name == "lqg":  # a non-tip sensor's default noise is scaled from a tip output's
        outputs += [t for t in ("tip_displacement", "tip_velocity") if t not in sensors]
    with _named_as_typed({"outputs": "--sensor"}):
        red = reduce_model(config, n_modes=n_modes + law.extra_modes(options),
                           method=args.reduction, tol=args.tol,
                           max_iterations=args.max_iterations,
                           keep_internal=args.keep_internal_modes, backend=args.backend,
                           outputs=",".join(outputs))
    require_controllable(red.reduced, args)
    if law_name == "lqg":
        q, r = lq_weights(args, _Regulated(red.reduced, n_modes))
        options.update(q=q, r=r)
    with _named_as_typed({"sensor": "--sensor", "sensors": "--sensor",
                          "target_modes": "--target-modes"}):
        return red, design(law_name, red, sensors, options)


@contextlib.contextmanager
def _named_as_typed(names: dict):
    """Re-word a library error that names a keyword argument by the option the user typed
    (``outputs: ...`` is ``--sensor: ...`` here)."""
    from acld.errors import ModelError

    try:
        yield
    except ModelError as exc:
        text = str(exc)
        for key, option in names.items():
            if text.startswith(key + ":"):
                raise ModelError(option + text[len(key):]) from None
        raise


def _verify(args, red, ctrl, config, scales, span):
    """The loops on the full models; an unstable one refused (or, with
    ``--allow-unstable``, a warning)."""
    from acld.control.verify import verify_controller
    from acld.errors import AcldError

    verification = verify_controller(red, ctrl, config, scales, backend=args.backend,
                                     temperature_range=span)
    refusal = verification.refusal()
    if refusal and not args.allow_unstable:
        raise AcldError(refusal)
    if refusal:
        print(f"acld: warning: {refusal.split('; nothing written')[0]}; written anyway "
              f"(--allow-unstable)", file=sys.stderr)
    return verification


def _figures(args, red, ctrl, name, law_name) -> tuple:
    """``--plot DIR``: the figures of the controller closed on the nominal full GHM model
    (:func:`acld.io.loop_figures.control_figures`), built, not written, and each patch's
    peak voltage (V) after the release."""
    from acld.control.objectives import RELEASE_DISPLACEMENT_M
    from acld.control.verify import controller_sensors
    from acld.io.loop_figures import control_figures
    from acld.reduce.statespace import full_state_space
    from acld.response.output_feedback import loop_responses, tip_force_for_deflection

    sensors = list(controller_sensors(ctrl))
    outputs = ["tip_displacement"] + [s for s in sensors if s != "tip_displacement"]
    plant = full_state_space(red.full, outputs=outputs)
    load = tip_force_for_deflection(plant, RELEASE_DISPLACEMENT_M)
    responses = loop_responses(plant, ctrl, sensors, load, args.duration)
    peaks = abs(responses["release_closed"].voltages_v).max(axis=0)
    return control_figures(red, plant, ctrl, sensors, responses, name, law_name), peaks


def _warn_ratings(config, model, peaks) -> None:
    """One warning line per patch whose simulated peak voltage exceeds its rating."""
    for i, (peak, rating) in enumerate(zip(peaks, model.voltage_ratings_v)):
        if peak > rating:
            print(f"acld: warning: patch {config.voltage_patches[i]} peak voltage "
                  f"{peak:.0f} V after the release (full model, --plot) exceeds its rating "
                  f"{rating:g} V", file=sys.stderr)


def _sensors(text: str, config, options) -> tuple:
    """``--sensor``'s items (:mod:`acld.reduce.outputs`), checked against the beam before
    any work: a known kind, a position on the beam, no item twice; ``--sensor-noise``
    only with one sensor."""
    from acld.control.lqg_sensors import sensor_list
    from acld.errors import ModelError

    try:
        sensors = sensor_list(text)
    except ModelError as exc:
        raise ModelError(f"--sensor: {str(exc).removeprefix('sensor: ')}") from None
    twice = [s for s in sensors if s.startswith("charge_")] if "charge" in sensors else []
    if twice:
        raise ModelError(f"--sensor: {twice[0]!r} is listed twice (charge reads every "
                         f"patch's)")
    length = config.beam.length
    for s in sensors:
        kind, at, where = s.partition("@")
        if at and not 0.0 <= float(where) <= length:
            raise ModelError(f"--sensor: {s!r}: X must lie on the beam, 0 <= X <= "
                             f"{length:g} m (got {float(where):g})")
    if options.get("sensor_noise") is not None and len(sensors) > 1:
        raise ModelError(f"--sensor-noise: one value is for one sensor; with "
                         f"{len(sensors)} ({', '.join(sensors)}) each takes its default "
                         f"(the tip sensor's first-mode signal-to-noise ratio)")
    return sensors


class _Regulated:
    """The sizes the weights are checked against: the regulated modes only."""

    def __init__(self, model, n_modes):
        self.n_states, self.n_voltages = 2 * n_modes, model.n_voltages
