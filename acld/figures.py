"""Figures (matplotlib, Agg backend), each written atomically as PNG.

Imported only by the commands that draw, so that ``import acld`` and the modal commands
stay free of matplotlib.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from .files import write_atomic  # noqa: E402


def save_figure(fig, path: str | Path) -> Path:
    """Write ``fig`` to ``path`` (PNG) atomically and close it."""
    try:
        return write_atomic(path, lambda f: fig.savefig(f, format="png", dpi=110))
    finally:
        plt.close(fig)


def plot_bode(frequencies_hz: np.ndarray, curves: dict[str, np.ndarray], title: str,
              path: str | Path, resonances_hz: np.ndarray | None = None) -> Path:
    """Magnitude and phase of several FRFs on one frequency axis (paper Figs. 5-6).

    Parameters
    ----------
    frequencies_hz : numpy.ndarray
    curves : dict
        Label -> complex FRF at ``frequencies_hz``.
    title : str
    path : str or pathlib.Path
    resonances_hz : numpy.ndarray, optional
        Marked with dotted lines.
    """
    fig, (ax_m, ax_p) = plt.subplots(2, 1, sharex=True, figsize=(7.5, 6.0))
    styles = ["-", "--", ":", "-."]
    for i, (label, g) in enumerate(curves.items()):
        ax_m.loglog(frequencies_hz, np.abs(g), styles[i % 4], label=label, lw=1.4)
        ax_p.semilogx(frequencies_hz, np.degrees(np.unwrap(np.angle(g))), styles[i % 4],
                      lw=1.4)
    for f in ([] if resonances_hz is None else resonances_hz):
        for ax in (ax_m, ax_p):
            ax.axvline(f, color="0.8", lw=0.8, ls=":")
    ax_m.set_ylabel("|tip displacement / voltage| (m/V)")
    ax_p.set_ylabel("phase (deg)")
    ax_p.set_xlabel("frequency (Hz)")
    ax_m.set_title(title)
    ax_m.legend(fontsize=8)
    for ax in (ax_m, ax_p):
        ax.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    return save_figure(fig, path)


def plot_time(curves: dict[str, tuple[np.ndarray, np.ndarray]], ylabel: str, title: str,
              path: str | Path) -> Path:
    """Time histories on one axis.

    Parameters
    ----------
    curves : dict
        Label -> ``(time_s, values)``.
    ylabel, title : str
    path : str or pathlib.Path
        PNG written atomically.
    """
    fig, ax = plt.subplots(figsize=(7.5, 3.8))
    for label, (t, y) in curves.items():
        ax.plot(t, y, lw=1.0, label=label)
    ax.set_xlabel("time (s)")
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    return save_figure(fig, path)


def plot_spectrum(curves: dict[str, tuple[np.ndarray, np.ndarray]], title: str,
                  path: str | Path, f_max: float) -> Path:
    """Amplitude spectra.

    Parameters
    ----------
    curves : dict
        Label -> ``(frequencies_hz, amplitude_v)``.
    title : str
    path : str or pathlib.Path
    f_max : float
        Upper end of the frequency axis (Hz).
    """
    fig, ax = plt.subplots(figsize=(7.5, 3.8))
    for label, (f, a) in curves.items():
        keep = f <= f_max
        ax.plot(f[keep], a[keep], lw=1.0, label=label)
    ax.set_xlabel("frequency (Hz)")
    ax.set_ylabel("voltage amplitude (V)")
    ax.set_title(title)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    return save_figure(fig, path)


def plot_histories(curves: dict[str, np.ndarray], title: str, path: str | Path) -> Path:
    """Best objective against objective evaluations, one curve per tuner.

    Parameters
    ----------
    curves : dict
        Label -> ``(evaluations, best values)``.
    title : str
    path : str or pathlib.Path
    """
    fig, ax = plt.subplots(figsize=(7.0, 3.8))
    for label, values in curves.items():
        x, y = values
        ax.plot(x, y, lw=1.2, label=label, marker=".", ms=3)
    ax.set_xscale("log")
    ax.set_xlabel("objective evaluations")
    ax.set_ylabel("best objective")
    ax.set_title(title)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    return save_figure(fig, path)
