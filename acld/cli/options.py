"""What the commands share: exit codes, limits, the parser's look, shared options, the
beam a command reads, JSON output (the weights' options: :mod:`acld.cli.weight_options`)."""

from __future__ import annotations

import argparse
import inspect
import signal
import sys

from acld.cli.weight_options import (  # noqa: F401  (kept importable from here)
    LQR_R,
    WEIGHTS_HELP,
    lq_weight_arguments,
    lq_weights,
    weight_values,
    weight_vector,
)
from acld.errors import ConfigError, ModelError

EXIT_USAGE = 2
#: Exit codes of a run stopped by Ctrl-C (SIGINT) and by SIGTERM: 128 + the signal number.
EXIT_INTERRUPTED = 128 + signal.SIGINT
EXIT_TERMINATED = 128 + signal.SIGTERM
#: Most samples a simulation may take (100 s at 10 kHz): each costs a state vector of
#: memory and one matrix product.
MAX_SIMULATION_SAMPLES = 1_000_000
#: Bounds on the sizes of a run, far beyond any useful one, so that a typing slip
#: (``--particles 3000000``) is refused instead of exhausting memory or time.
MAX_CONDENSATION_ITERATIONS = 100_000
MAX_PSO_PARTICLES = 10_000
MAX_PSO_ITERATIONS = 10_000
MAX_EVALUATIONS = 1_000_000


def library_default(function, parameter: str):
    """The library's default of ``function``'s ``parameter`` (one definition).

    Parameters
    ----------
    function : callable
    parameter : str
        A parameter of ``function`` with a default.
    """
    return inspect.signature(function).parameters[parameter].default


class HelpFormatter(argparse.ArgumentDefaultsHelpFormatter):
    """Shows ``(default: X)`` where there is a default worth showing."""

    def _get_help_string(self, action):
        if action.default is None or action.default is False \
                or action.default is argparse.SUPPRESS:
            return action.help
        return super()._get_help_string(action)


class Parser(argparse.ArgumentParser):
    """Usage errors as one line, like every other error of the command line."""

    def error(self, message):
        """Print the usage error as one line and exit with 2.

        Parameters
        ----------
        message : str
        """
        self.exit(EXIT_USAGE, f"acld: error: {message} (see `{self.prog} --help`)\n")


def model_arguments(p, temperature_range: bool = False) -> None:
    """``CONFIG``, ``--paper``, ``--materials``, ``--temperature`` and ``--backend``: the
    beam a command builds.

    Parameters
    ----------
    p : argparse.ArgumentParser
        The command's parser.
    temperature_range : bool
        ``--temperature`` also takes ``A:B`` (a range the command checks itself; the text
        is kept for it to parse).
    """
    from acld.model.config import PAPER_CONFIGS
    from acld.model.kernels import BACKENDS

    p.add_argument("config", nargs="?", help="TOML configuration file (SI units)")
    p.add_argument("--paper", choices=PAPER_CONFIGS, help="use a shipped paper beam instead")
    p.add_argument("--materials", action="append", default=[], metavar="FILE",
                   help="a TOML file of named materials (material = \"NAME\" in a layer), "
                        "besides the shipped ones; may be repeated")
    p.add_argument("--temperature", type=str if temperature_range else float, default=None,
                   metavar="T or A:B" if temperature_range else None,
                   help="temperature of the viscoelastic layers (degC; replaces the "
                        "configuration's; default: each layer's reference temperature)"
                   + ("; A:B also closes the loop over that range (degC; "
                      "--temperature=-10:20 when A is negative)"
                      if temperature_range else ""))
    p.add_argument("--backend", choices=BACKENDS, default=None,
                   help="element kernels (default: c when built, else numpy)")


def reduction_arguments(p, method_flag: bool = False, route: bool = True) -> None:
    """The reduction's options (route, internal modes, condensation tolerance).

    Parameters
    ----------
    p : argparse.ArgumentParser
        The command's parser.
    method_flag : bool
        Accept ``--method`` as a spelling of ``--reduction``.
    route : bool
        Offer the route (``--reduction``) at all.
    """
    from acld.pipeline import REDUCTIONS, reduce_model

    if route:
        # `lqr` and `tune` already use --method for the Riccati solver and the tuner.
        flags = ("--reduction", "--method") if method_flag else ("--reduction",)
        p.add_argument(*flags, dest="reduction", choices=REDUCTIONS,
                       default=library_default(reduce_model, "method"),
                       help="modal: truncate the full GHM model's modes; condensation: "
                            "the paper's dynamic condensation (Eqs. 24-28) first")
    p.add_argument("--keep-internal-modes", action="store_true",
                   help="count GHM-internal oscillatory modes (mostly in the dissipation "
                        "coordinates) as modes")
    p.add_argument("--tol", type=float, default=library_default(reduce_model, "tol"),
                   help="condensation tolerance: largest relative error of the retained "
                        "modes' frequencies and damping ratios (-)")
    p.add_argument("--max-iterations", type=int,
                   default=library_default(reduce_model, "max_iterations"),
                   help="condensation iterations (Eq. 26) before giving up (-)")


def modes_argument(p, what: str) -> None:
    """``--modes``: how many modes.

    Parameters
    ----------
    p : argparse.ArgumentParser
        The command's parser.
    what : str
        What the modes are, for the help.
    """
    from acld.pipeline import reduce_model

    p.add_argument("--modes", type=int, default=library_default(reduce_model, "n_modes"),
                   help=f"{what} (-)")


def json_argument(p) -> None:
    """``--json``: one JSON object on stdout.

    Parameters
    ----------
    p : argparse.ArgumentParser
        The command's parser.
    """
    p.add_argument("--json", action="store_true", help="one JSON object on stdout")


def quiet_argument(p) -> None:
    """``--quiet``: no progress bar (a bar is drawn only when stderr is a terminal).

    Parameters
    ----------
    p : argparse.ArgumentParser
        The command's parser.
    """
    p.add_argument("--quiet", "-q", action="store_true",
                   help="no progress bar or stage messages on stderr (they are drawn only "
                        "when stderr is a terminal, and never with --json)")


def show_progress(args) -> bool:
    """Whether a command draws its progress: not with ``--json`` or ``--quiet``.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line.

    Returns
    -------
    bool
    """
    return not (getattr(args, "json", False) or getattr(args, "quiet", False))


def load_beam(args) -> tuple[str, object]:
    """The configuration a command reads: ``CONFIG`` or ``--paper``.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line.

    Returns
    -------
    tuple
        ``(name, BeamConfig)``: a name for the output and the configuration.
    """
    from acld.model.config import load_config, parse_config

    temperature = _temperature(args)
    if args.paper and args.config:
        raise ConfigError("--paper", "give either CONFIG or --paper, not both")
    if args.paper:
        if temperature is None:
            from acld.model.config import paper_config

            return f"paper:{args.paper}", paper_config(args.paper)
        return f"paper:{args.paper}", parse_config(design_document(args), f"paper:{args.paper}")
    if not args.config:
        raise ConfigError("CONFIG", "a configuration file or --paper NAME is required")
    return args.config, load_config(args.config, args.materials, temperature)


def _temperature(args) -> float | None:
    """``--temperature`` checked (degC), before any work; ``--materials`` with a paper
    beam (which names none) refused."""
    from acld import checks
    from acld.errors import ModelError

    if args.paper and args.materials:
        raise ConfigError("--materials", "goes with CONFIG: the paper beams name no "
                                         "materials")
    if args.temperature is None:
        return None
    try:
        return checks.number("--temperature", args.temperature, minimum=-273.15)
    except ModelError as exc:
        raise ConfigError("--temperature", str(exc).split(": ", 1)[1]) from None


def print_json(value) -> None:
    """Print ``value`` as strict JSON (``null`` for inf/nan).

    Parameters
    ----------
    value : object
        Made of dicts, lists, numbers, strings and NumPy arrays.
    """
    from acld.io.files import dumps_json

    print(dumps_json(value))


def require_controllable(model, args) -> None:
    """Refuse a model whose retained modes the piezo cannot reach; with
    ``--keep-internal-modes``, accept damped ones (an LQR needs stabilisability only) and
    say so.

    Parameters
    ----------
    model : acld.reduce.models.ReducedModel
    args : argparse.Namespace
        The parsed command line.
    """
    from acld.reduce.controllability import require_controllable

    report = require_controllable(model, stabilisable_ok=args.keep_internal_modes)
    if report.uncontrollable:
        print(f"acld: warning: retained mode(s) "
              f"{', '.join(map(str, report.uncontrollable))} cannot be reached by the piezo "
              f"voltage (damped: the design goes on)", file=sys.stderr)


#: Simulated time (s) of the responses of ``acld lqr`` and of ``acld control --plot``. A
#: response not settled within it prints as "not settled within the window": the paper's
#: open loops (damping about 0.5%) need about 5 s.
RESPONSE_DURATION_S = 2.0


def plot_arguments(p, plant: str, duration_help: str) -> None:
    """``--plot DIR`` and ``--duration``: the figures of a loop
    (:mod:`acld.io.loop_figures`), for ``acld lqr`` and ``acld control``.

    Parameters
    ----------
    p : argparse.ArgumentParser
        The command's parser.
    plant : str
        What the loop is closed on, for the help.
    duration_help : str
        What ``--duration`` sets, for the help.
    """
    p.add_argument("--duration", type=float, default=RESPONSE_DURATION_S, help=duration_help)
    p.add_argument("--plot", metavar="DIR",
                   help=f"write release.png, tip_load.png (tip displacement after the "
                        f"release of the static tip load and under it applied at t = 0, "
                        f"open and closed loop), voltages.png (after the release, against "
                        f"each rating) and loop.png (the loop broken at the voltages: Bode "
                        f"and Nyquist, or singular values for several patches), the loop "
                        f"closed on {plant}, into this folder")


def full_loop_entries(red, gain) -> dict:
    """``lqr --json`` keys of the state feedback closed on the reduction's source model;
    warns on stderr when that loop is unstable.

    Parameters
    ----------
    red : acld.pipeline.Reduction
    gain : numpy.ndarray
        Voltages x states, V per state unit.

    Returns
    -------
    dict
    """
    from acld.control.closedloop import check_state_feedback

    try:
        check = check_state_feedback(red, gain)
    except ModelError as exc:  # too large for the dense loop: say so, do not fail the design
        print(f"acld: warning: the loop was not checked on the full model ({exc})",
              file=sys.stderr)
        return {"full_model_closed_loop_poles": None, "full_model_stable": None,
                "full_model_max_real_part": None,
                "full_model_summary": f"not checked: {exc}"}
    warn_unstable(check)
    return {"full_model_closed_loop_poles": check.poles.tolist(),
            "full_model_stable": check.stable,
            "full_model_max_real_part": check.max_real_part,
            "full_model_summary": check.summary}


def warn_unstable(check) -> None:
    """One warning line on stderr when a closed loop is unstable.

    Parameters
    ----------
    check : acld.control.closedloop.FullLoopCheck
    """
    if not check.stable:
        print(f"acld: warning: {check.summary}", file=sys.stderr)


def design_arguments(p, vary_help: str, weight_defaults: tuple) -> None:
    """What ``sweep`` and ``optimise`` share: the beam, the varied keys, the LQR weights.

    Parameters
    ----------
    p : argparse.ArgumentParser
        The command's parser.
    vary_help : str
        The help of ``--vary``.
    weight_defaults : tuple of str
        What the help says of the defaults of ``--q`` and ``--r``.
    """
    from acld.study.point import make_settings

    model_arguments(p)
    p.add_argument("--vary", action="append", required=True, help=vary_help)
    modes_argument(p, "modes per design")
    lq_weight_arguments(p, per_patch_r=False, defaults=weight_defaults)
    p.add_argument("--release-deflection", type=float,
                   default=library_default(make_settings, "release_deflection_m"),
                   help="tip deflection (at the load position) held by a load there and "
                        "released with the LQR on, "
                        "for the peak voltage (m)")


def design_weights(args, default_q=None, default_r=None) -> tuple:
    """``(q, r)`` from --weights or --q/--r (each ``None`` where not given).

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line.
    default_q, default_r : optional
        Used where neither is given.

    Returns
    -------
    tuple
    """
    from acld.io.weights import read_weights

    if args.weights is not None:
        if args.q is not None or args.r is not None:
            raise ConfigError("--weights", "give --weights or --q/--r, not both")
        weights = read_weights(args.weights)
        return weights.q, weights.r
    q = default_q if args.q is None else weight_vector(args.q, 2 * args.modes).tolist()
    return q, default_r if args.r is None else args.r


def design_document(args) -> dict:
    """The TOML document a sweep or an optimisation varies: ``CONFIG`` or ``--paper``.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line.

    Returns
    -------
    dict
    """
    from acld.study.grid import load_document, paper_document

    temperature = _temperature(args)
    if args.paper and args.config:
        raise ConfigError("--paper", "give either CONFIG or --paper, not both")
    if args.paper:
        return paper_document(args.paper, temperature)
    if not args.config:
        raise ConfigError("CONFIG", "a configuration file or --paper NAME is required")
    return load_document(args.config, args.materials, temperature)
