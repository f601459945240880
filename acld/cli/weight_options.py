"""The LQR weights' options, one definition for every command that designs an LQR
(``lqr``, ``control``/``lqg``, ``sweep``, ``optimise``): ``--q``, ``--r``, ``--weights``,
and the weight diagonals they give."""

from __future__ import annotations

from acld.errors import ModelError

#: ``R`` of ``acld lqr``: the voltage weight in units of V_ref.
LQR_R = 0.01
#: ``--weights``: the one schema of :mod:`acld.io.weights`.
WEIGHTS_HELP = ('read q and r from a weights file (.json): one of `acld tune --output`, or '
                '{"q": number or list, "r": number or list}; instead of --q, --r')


def lq_weight_arguments(p, per_patch_r: bool = True,
                        defaults: tuple = ("default 1", f"default {LQR_R:g}"),
                        law: str = "") -> None:
    """``--q``, ``--r`` and ``--weights``: the LQR weights of every command that designs
    one (lqr, control, lqg, sweep, optimise).

    Parameters
    ----------
    p : argparse.ArgumentParser
        The command's parser.
    per_patch_r : bool
        ``--r`` takes one value or one per patch (a string, checked against the model);
        ``False``: one number for every patch (a design study, whose patch count is
        known only per design; one per patch through ``--weights``).
    defaults : tuple of str
        What the help says of the defaults of ``--q`` and ``--r`` (those of ``acld
        lqr``, Q = 1 and R = :data:`LQR_R`, unless a command states its own).
    law : str
        The law the weights belong to, for the help (``"lqg"`` in ``acld control``).
    """
    from acld.reduce.truncate import REFERENCE_VOLTAGE_V

    who = f"{law}: " if law else ""
    p.add_argument("--q", default=None,
                   help=f"{who}LQR Q diagonal on the scaled modal states: one value or one "
                        f"per state (-, >= 0; {defaults[0]})")
    if per_patch_r:
        p.add_argument("--r", default=None,
                       help=f"{who}LQR R diagonal: weight of each patch voltage in units of "
                            f"V_ref = {REFERENCE_VOLTAGE_V:g} V, one value or one per patch "
                            f"(-, > 0; {defaults[1]})")
    else:
        p.add_argument("--r", type=float, default=None,
                       help=f"{who}LQR R: weight of every patch voltage in units of V_ref = "
                            f"{REFERENCE_VOLTAGE_V:g} V, one value (-, > 0; {defaults[1]}; "
                            f"one per patch: --weights)")
    p.add_argument("--weights", default=None, help=who + WEIGHTS_HELP)


def lq_weights(args, model):
    """``(q, r)`` diagonals for ``model`` from ``--weights`` or ``--q``/``--r``.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line.
    model : acld.reduce.models.ReducedModel
        Gives the number of states and voltages.

    Returns
    -------
    tuple
        ``(q, r)``, NumPy arrays.
    """
    n, m = model.n_states, model.n_voltages
    if args.weights is not None:
        if args.q is not None or args.r is not None:
            raise ModelError("--weights: give either a weights file or --q/--r, not both")
        from acld.io.weights import load_weights

        q, r, _ = load_weights(args.weights, n, m)
        return q, r
    return (weight_vector("1" if args.q is None else args.q, n, "--q"),
            weight_vector(str(LQR_R) if args.r is None else args.r, m, "--r", positive=True))


def weight_values(text: str, option: str = "--q", positive: bool = False) -> list[float]:
    """The numbers of ``--q`` (each finite and >= 0) or ``--r`` (``positive``: > 0),
    before their count is known.

    Parameters
    ----------
    text : str
        One number or comma-separated numbers.
    option : str
        The option's name, for errors.
    positive : bool
        Require > 0 instead of >= 0.

    Returns
    -------
    list of float
    """
    from acld.checks import number

    try:
        values = [float(v) for v in text.split(",")]
    except ValueError:
        raise ModelError(f"{option}: must be a number or comma-separated numbers, "
                         f"got {text!r}") from None
    if positive:
        return [number(option, v, positive=True) for v in values]
    return [number(option, v, minimum=0.0) for v in values]


def weight_vector(text: str, n: int, option: str = "--q", positive: bool = False):
    """A weight diagonal of ``n`` entries from one value or ``n`` values.

    Parameters
    ----------
    text : str
        One number or comma-separated numbers.
    n : int
        Entries wanted.
    option : str
        The option's name, for errors.
    positive : bool
        Require > 0 instead of >= 0.

    Returns
    -------
    numpy.ndarray
    """
    import numpy as np

    values = weight_values(text, option, positive)
    if len(values) == 1:
        values = values * n
    if len(values) != n:
        raise ModelError(f"{option}: needs {'1 value' if n == 1 else f'1 or {n} values'}, "
                         f"got {len(values)}")
    return np.array(values)
