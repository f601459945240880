"""Figures of a feedback loop: responses, voltages against their rating, and the loop's
frequency response (``acld lqr --plot DIR`` for the state feedback, ``acld control --plot
DIR`` for an output-feedback law closed on the full GHM model).

Every function here builds and returns a :class:`matplotlib.figure.Figure` (so that a
test can read its labels before it is written); :func:`write_lqr_figures` saves them.
Conventions of every Bode figure: the title names the input and the output, the phase is
:func:`acld.io.figures.bode_phase_deg` (unwrapped, in ``(-270, 90]`` at the lowest
frequency).

The loop is broken at the plant input (the patch voltages): with ``u = -K x``,
``L(s) = K (s I - A)^-1 B_v`` (``B_v`` in state units per V, ``K`` in V per state unit, so
``L`` is dimensionless), and the closed loop's return difference is ``I + L``. One voltage:
Bode and Nyquist of ``L``. Several: the singular values of ``L(i w)`` and the smallest of
``I + L(i w)`` (its inverse bounds the sensitivity at the plant input; a value near 0 is a
loop near instability). An output-feedback controller ``v = K(s) y`` (positive feedback,
:mod:`acld.control.closedloop`) on the full model ``y = G(s) v`` is broken at the same
place: ``L(i w) = -K(i w) G(i w)``, ``G`` evaluated sparse on the full GHM model
(:func:`acld.control.verify.plant_frequency_response`), as its disk margins are.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from acld.io.figures import bode_phase_deg, pyplot, save_figure

#: Files written by :func:`write_lqr_figures`, in a folder.
LQR_FIGURES = ("release.png", "tip_load.png", "voltages.png", "loop.png")


def check_figure_folder(folder, option: str = "--plot") -> Path:
    """Check, before any work, that the figures of :data:`LQR_FIGURES` can be written in
    ``folder`` (an existing folder, or a new one in an existing folder).

    Parameters
    ----------
    folder : str or pathlib.Path
    option : str
        The option's name for the message.

    Returns
    -------
    pathlib.Path

    Raises
    ------
    OutputError
        If the name is empty, names a file, or its parent folder is missing or not
        writable.
    """
    import os

    from acld.errors import OutputError

    if folder is None or str(folder) == "":
        raise OutputError(f"{option}: must be a folder name, got an empty string")
    folder = Path(folder)
    try:
        folder.exists()
    except OSError as exc:  # a name too long raises here, not "False"
        raise OutputError(f"{option}: cannot create a folder named {str(folder)[:60]}... "
                          f"({exc.strerror})") from None
    if folder.exists() and not folder.is_dir():
        raise OutputError(f"{option}: {folder} is a file, not a folder")
    where = folder if folder.is_dir() else (folder.parent if str(folder.parent) else Path("."))
    if not where.is_dir():
        raise OutputError(f"{option}: folder {where} does not exist")
    if not os.access(where, os.W_OK | os.X_OK):
        raise OutputError(f"{option}: folder {where} is not writable")
    # os.access says yes to root everywhere (/proc, /sys, a read-only mount), and says
    # nothing of a name too long: make and remove the folder itself (or a probe inside it),
    # so that nothing fails after the controller is written.
    import tempfile

    try:
        if folder.is_dir():
            os.rmdir(tempfile.mkdtemp(prefix=".acld-probe-", dir=folder))
        else:
            folder.mkdir()
            folder.rmdir()
    except OSError as exc:
        raise OutputError(f"{option}: cannot create a folder in {where} "
                          f"({exc.strerror})") from None
    for name in LQR_FIGURES:
        if (folder / name).is_dir():
            raise OutputError(f"{option}: {folder / name} is a folder, not a figure file")
    return folder


def loop_frequency_response(model, gain_v, frequencies_hz) -> np.ndarray:
    """``L(i w) = K (i w I - A)^-1 B_v``, the loop broken at the patch voltages.

    Parameters
    ----------
    model : acld.reduce.models.ReducedModel
    gain_v : array_like, shape (n_voltages, n_states)
        ``K`` in V per state unit.
    frequencies_hz : array_like

    Returns
    -------
    numpy.ndarray of complex, shape (n_frequencies, n_voltages, n_voltages)
    """
    k = np.asarray(gain_v, dtype=float)
    b_v = model.voltage_input_matrix()
    eye = np.eye(model.n_states)
    f = np.asarray(frequencies_hz, dtype=float)
    return np.stack([k @ np.linalg.solve(2j * np.pi * x * eye - model.a, b_v) for x in f])


def _time_axes(title: str, ylabel: str):
    fig, ax = pyplot().subplots(figsize=(7.5, 3.8))
    ax.set_xlabel("time (s)")
    ax.set_ylabel(ylabel)
    ax.set_title(title, fontsize=10)
    ax.grid(True, alpha=0.3)
    return fig, ax


def response_figure(curves: dict, title: str):
    """Tip displacement histories (mm) on one axis.

    Parameters
    ----------
    curves : dict
        Label -> :class:`acld.response.simulate.Response`.
    title : str

    Returns
    -------
    matplotlib.figure.Figure
    """
    fig, ax = _time_axes(title, "tip displacement (mm)")
    for label, r in curves.items():
        ax.plot(r.time_s, 1e3 * r.tip_displacement_m, lw=1.0, label=label)
    ax.legend(fontsize=8)
    fig.tight_layout()
    return fig


def voltages_figure(response, names, ratings_v, title: str):
    """Each patch voltage against its rating (dashed, both signs).

    Parameters
    ----------
    response : acld.response.simulate.Response
    names : sequence of str
        The voltages' names (the model's voltage input names).
    ratings_v : sequence of float
        Each patch's rating (V).
    title : str

    Returns
    -------
    matplotlib.figure.Figure
    """
    fig, ax = _time_axes(title, "voltage (V)")
    for i, (name, rating) in enumerate(zip(names, ratings_v)):
        line, = ax.plot(response.time_s, response.voltages_v[:, i], lw=1.0, label=name)
        ax.axhline(rating, color=line.get_color(), ls="--", lw=0.8,
                   label=f"rating of {name.split(' (')[0]}: +/-{rating:g} V")
        ax.axhline(-rating, color=line.get_color(), ls="--", lw=0.8)
    ax.legend(fontsize=8)
    fig.tight_layout()
    return fig


def loop_figure(frequencies_hz, loop, names, title: str, formula: str = "K (sI - A)^-1 B",
                note: str = ""):
    """Bode and Nyquist of a one-voltage loop, or singular values of a MIMO loop.

    Parameters
    ----------
    frequencies_hz : numpy.ndarray
    loop : numpy.ndarray of complex, shape (n_frequencies, m, m)
        :func:`loop_frequency_response` or :func:`output_loop_response`.
    names : sequence of str
        The voltages' names (where the loop is broken).
    title : str
    formula : str
        What ``L`` is, for the Bode title.
    note : str
        A second line of the Bode title (what ``G`` is).

    Returns
    -------
    matplotlib.figure.Figure
    """
    plt = pyplot()
    m = loop.shape[1]
    if m == 1:
        fig = plt.figure(figsize=(11, 5.5))
        ax_m, ax_p = fig.add_subplot(2, 2, 1), fig.add_subplot(2, 2, 3)
        ax_n = fig.add_subplot(1, 2, 2)
        g = loop[:, 0, 0]
        ax_m.loglog(frequencies_hz, np.abs(g), lw=1.2)
        ax_m.axhline(1.0, color="0.6", lw=0.8, ls=":")
        ax_p.semilogx(frequencies_hz, bode_phase_deg(g), lw=1.2)
        ax_m.set_ylabel("|L| (-)")
        ax_p.set_ylabel("phase of L (deg)")
        ax_p.set_xlabel("frequency (Hz)")
        ax_m.set_title(f"loop L = {formula} from {names[0]} back to {names[0]}"
                       + (f"\n{note}" if note else ""), fontsize=9)
        ax_n.plot(g.real, g.imag, lw=1.0, label="L(i w), w > 0")
        ax_n.plot(g.real, -g.imag, lw=0.8, ls="--", label="w < 0")
        ax_n.plot([-1], [0], "r+", ms=10, label="-1")
        ax_n.set_xlabel("Re L")
        ax_n.set_ylabel("Im L")
        ax_n.set_title("Nyquist of L (the closed loop is 1 + L)", fontsize=9)
        ax_n.legend(fontsize=8)
        for ax in (ax_m, ax_p, ax_n):
            ax.grid(True, which="both", alpha=0.3)
    else:
        fig, ax = plt.subplots(figsize=(7.5, 4.5))
        sv = np.linalg.svd(loop, compute_uv=False)
        rd = np.linalg.svd(np.eye(m) + loop, compute_uv=False)
        # A loop through fewer sensors than voltages has rank below m: its last singular
        # values are rounding (1e-18 of the first), named as zero instead of drawn.
        floor = 1e-10 * float(sv[:, 0].max())
        rank = int(np.count_nonzero((sv > floor).any(axis=0)))
        for i in range(m):
            if i < rank:
                ax.loglog(frequencies_hz, np.where(sv[:, i] > floor, sv[:, i], np.nan),
                          lw=1.2, label=f"sigma_{i + 1}(L)")
            else:
                ax.plot([], [], " ", label=f"sigma_{i + 1}(L) = 0 (L has rank {rank})")
        ax.loglog(frequencies_hz, rd[:, -1], "k--", lw=1.0, label="sigma_min(I + L)")
        ax.set_xlabel("frequency (Hz)")
        ax.set_ylabel("singular value (-)")
        ax.set_title(f"loop L = {formula} from the voltages ({', '.join(names)}) "
                     f"back to them" + (f"\n{note}" if note else ""), fontsize=9)
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    return fig


def _loop_grid(frequencies_hz, damping_ratios) -> np.ndarray:
    """A log grid from 1/20 of the first mode to twice the last, refined across each
    resonance (its half-power band is about ``2 zeta f`` wide: 201 points over
    ``+/- 20 zeta f``), so that the Nyquist curve of a lightly damped mode is smooth."""
    f = np.asarray(frequencies_hz, dtype=float)
    low, high = max(0.05 * f.min(), 0.01), 2.0 * f.max()
    grid = [np.logspace(np.log10(low), np.log10(high), 600)]
    for fk, zk in zip(f, np.maximum(np.asarray(damping_ratios, dtype=float), 1e-4)):
        grid.append(fk * (1.0 + zk * np.linspace(-20.0, 20.0, 201)))
    grid = np.unique(np.concatenate(grid))
    return grid[(grid >= low) & (grid <= high)]


def lqr_figures(model, gain_v, release_open, release_closed, tip_load_closed,
                tip_load_open, name: str) -> dict:
    """The figures of :data:`LQR_FIGURES`, built (not written).

    Parameters
    ----------
    model : acld.reduce.models.ReducedModel
    gain_v : numpy.ndarray
        ``K`` (V per state unit).
    release_open, release_closed : acld.response.simulate.Response
        Free vibration after the tip load's release, open and closed loop.
    tip_load_closed, tip_load_open : acld.response.simulate.Response
        Response to the tip load applied at ``t = 0``.
    name : str
        The beam's name, for the titles.

    Returns
    -------
    dict
        File name -> figure.
    """
    names = list(model.input_names[model.voltage_columns])
    f_hz = _loop_grid(model.frequencies_hz, model.damping_ratios)
    return {
        "release.png": response_figure({"open loop": release_open,
                                        "closed loop": release_closed},
                                       f"{name}: release of the static tip load"),
        "tip_load.png": response_figure({"open loop": tip_load_open,
                                         "closed loop": tip_load_closed},
                                        f"{name}: tip load applied at t = 0"),
        "voltages.png": voltages_figure(release_closed, names, model.voltage_ratings_v,
                                        f"{name}: control voltages after the release"),
        "loop.png": loop_figure(f_hz, loop_frequency_response(model, gain_v, f_hz), names,
                                f"{name}: LQR loop broken at the plant input"),
    }


def output_loop_response(full, plant, controller, sensors, frequencies_hz) -> np.ndarray:
    """``L(i w) = -K(i w) G(i w)``: an output-feedback loop broken at the patch voltages.

    Parameters
    ----------
    full : acld.model.ghm.GHMModel
        The full model (``G`` is evaluated on it, sparse).
    plant : acld.reduce.models.StateSpaceModel
        Its first-order model with the ``sensors`` among its outputs.
    controller : object with ``a, b, c, d``
        ``v = K(s) y`` in SI units.
    sensors : sequence of str
        The controller's inputs in order.
    frequencies_hz : array_like

    Returns
    -------
    numpy.ndarray of complex, shape (n_frequencies, n_voltages, n_voltages)
    """
    from acld.control.verify import controller_response, plant_frequency_response

    omega = 2 * np.pi * np.asarray(frequencies_hz, dtype=float)
    g = plant_frequency_response(full, plant, [plant.output_row(s) for s in sensors], omega)
    return -np.einsum("wij,wjk->wik", controller_response(controller, omega), g)


def control_figures(reduction, plant, controller, sensors, responses: dict, name: str,
                    law: str) -> dict:
    """The figures of ``acld control --plot`` (:data:`LQR_FIGURES`), built (not written).

    Parameters
    ----------
    reduction : acld.pipeline.Reduction
        Its ``reduced`` model names the voltages and their ratings, and sets the
        frequency grid; its ``full`` model is the plant of the loop figure.
    plant : acld.reduce.models.StateSpaceModel
        The full model's first-order model the responses were simulated on.
    controller : object with ``a, b, c, d``
    sensors : sequence of str
        The controller's inputs in order.
    responses : dict
        :func:`acld.response.output_feedback.loop_responses`.
    name : str
        The beam's name, for the titles.
    law : str
        The law's name, for the titles.

    Returns
    -------
    dict
        File name -> figure.
    """
    model = reduction.reduced
    names = list(model.input_names[model.voltage_columns])
    measured = ", ".join(plant.output_names[plant.output_row(s)] for s in sensors)
    where = f"{name}: {law} closed on the full GHM model"
    f_hz = _loop_grid(model.frequencies_hz, model.damping_ratios)
    loop = output_loop_response(reduction.full, plant, controller, sensors, f_hz)
    return {
        "release.png": response_figure({"open loop": responses["release_open"],
                                        "closed loop": responses["release_closed"]},
                                       f"{where}: release of the static tip load"),
        "tip_load.png": response_figure({"open loop": responses["load_open"],
                                         "closed loop": responses["load_closed"]},
                                        f"{where}: tip load applied at t = 0"),
        "voltages.png": voltages_figure(responses["release_closed"], names,
                                        model.voltage_ratings_v,
                                        f"{where}: control voltages after the release"),
        "loop.png": loop_figure(f_hz, loop, names, f"{where}: loop broken at the plant input",
                                formula="-K(s) G(s)",
                                note=f"G: voltages to {measured} (full GHM model), K: the "
                                     f"controller"),
    }


def write_lqr_figures(figures: dict, folder: str | Path) -> list[Path]:
    """Write :func:`lqr_figures` or :func:`control_figures` into ``folder`` (created if
    absent), each atomically.

    Parameters
    ----------
    figures : dict
        File name -> figure.
    folder : str or pathlib.Path

    Returns
    -------
    list of pathlib.Path
    """
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    return [save_figure(fig, folder / file) for file, fig in figures.items()]
