"""GHM terms fitted to measured complex shear modulus data (``acld fit-ghm``).

A material's measured storage and loss moduli at a set of frequencies become ``g_inf``
and N GHM terms ``(alpha, zeta, omega)`` of Eq. (18) (docs/paper-notes.md, section 2.8)::

    G*(s) = G_inf [1 + sum_k alpha_k (s^2 + 2 zeta_k omega_k s)
                                    / (s^2 + 2 zeta_k omega_k s + omega_k^2)],  s = i w

evaluated by the one definition :func:`acld.generated.kernels.ghm_modulus`.

The stages, one module each:

1. read (:func:`acld.io.modulus_data.read_modulus_csv`, also importable from here): CSV ->
   :class:`~acld.io.modulus_data.ModulusData`, every value checked;
2. the problem (:mod:`acld.study.ghm_problem`): for given ``zeta_k, omega_k`` the model is
   linear in ``G_inf`` and ``G_inf alpha_k``, so non-negative least squares gives those
   exactly (the "variable projection" start); the residual's analytic Jacobian;
3. starts and the number of terms (:mod:`acld.study.ghm_terms`, :mod:`acld.study.ghm_starts`):
   deterministic starts (the poles of a rational fit, log-spaced over the data band, the
   previous fit plus one term where it misses most) and seeded random draws;
4. fit (:func:`fit_ghm`, here): :func:`scipy.optimize.least_squares` over the logarithms
   of all ``3N + 1`` parameters (so each stays positive), bounded, with the analytic
   Jacobian; the best of the starts is kept, for ``N = 1, 2, ...`` in turn.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from acld.checks import integer, number, seed as check_seed
from acld.model.config import GHMTerm
from acld.errors import ModelError
from acld.generated.kernels import ghm_modulus
from acld.io.modulus_data import MAX_CSV_BYTES, ModulusData, read_modulus_csv
from acld.io.progress import Progress
from acld.study.ghm_problem import GHMProblem
from acld.study.ghm_terms import select_terms

__all__ = [
    "DEFAULT_STARTS",
    "DEFAULT_TOLERANCE",
    "MAX_CSV_BYTES",
    "MAX_TERMS",
    "GHMFit",
    "ModulusData",
    "fit_ghm",
    "plot_fit",
    "read_modulus_csv",
    "toml_snippet",
]

#: The most GHM terms ``terms="auto"`` tries (each adds 3 parameters and, in the beam
#: model, ``rank(Kv)`` dissipation coordinates).
MAX_TERMS = 6
#: Default ``--tolerance``: the largest relative ``|G*|`` and loss factor error ``auto``
#: accepts.
DEFAULT_TOLERANCE = 0.06
#: Starts per number of terms (the best is kept).
DEFAULT_STARTS = 8


@dataclass(frozen=True)
class GHMFit:
    """A fitted GHM material and how well it matches the data.

    The errors are relative, at the data frequencies: the modulus error is
    ``| |G*_fit| - |G*_data| | / |G*_data|`` and the loss factor error
    ``| eta_fit - eta_data | / eta_data`` with ``eta = G'' / G'`` (every measured loss
    factor is positive, so both are defined).

    Parameters
    ----------
    g_inf : float
        Static modulus ``G_inf`` (Pa).
    terms : tuple of acld.model.config.GHMTerm
        The fitted terms, ``omega`` increasing.
    max_modulus_error, rms_modulus_error : float
        Largest and root-mean-square relative ``|G*|`` error (-).
    max_loss_factor_error, rms_loss_factor_error : float
        Largest and root-mean-square relative loss factor error (-).
    n_starts : int
        Starts tried for this number of terms.
    seconds : float
        Wall time of the whole fit (s), every number of terms tried included.
    tried : tuple of (int, float, float)
        ``(number of terms, max_modulus_error, max_loss_factor_error)`` of every number of
        terms fitted on the way, ending with this one.
    """

    g_inf: float
    terms: tuple[GHMTerm, ...]
    max_modulus_error: float
    max_loss_factor_error: float
    rms_modulus_error: float
    rms_loss_factor_error: float
    n_starts: int
    seconds: float
    tried: tuple[tuple[int, float, float], ...] = ()

    @property
    def n_terms(self) -> int:
        """Number of GHM terms."""
        return len(self.terms)

    def modulus(self, frequency_hz) -> np.ndarray:
        """The fitted complex modulus ``G*(i 2 pi f)`` (Pa), Eq. (18).

        Parameters
        ----------
        frequency_hz : array_like
            Frequencies (Hz).
        """
        s = 2j * np.pi * np.asarray(frequency_hz, dtype=float)
        return ghm_modulus(s, self.g_inf, _term_array(self.terms))

    def ghm_table(self) -> list[dict]:
        """The terms as the configuration's ``ghm`` key: ``[{alpha, zeta, omega}, ...]``."""
        return [{"alpha": t.alpha, "zeta": t.zeta, "omega": t.omega} for t in self.terms]

    def as_dict(self) -> dict:
        """The fit as plain data (the ``--json`` output)."""
        return {"g_inf": self.g_inf, "ghm": self.ghm_table(),
                "n_terms": self.n_terms,
                "max_modulus_error": self.max_modulus_error,
                "max_loss_factor_error": self.max_loss_factor_error,
                "rms_modulus_error": self.rms_modulus_error,
                "rms_loss_factor_error": self.rms_loss_factor_error,
                "n_starts": self.n_starts, "seconds": self.seconds,
                "tried": [{"terms": n, "max_modulus_error": e, "max_loss_factor_error": l}
                          for n, e, l in self.tried]}


def _term_array(terms) -> np.ndarray:
    return np.array([[t.alpha, t.zeta, t.omega] for t in terms], dtype=float)


def toml_snippet(fit: GHMFit) -> str:
    """The fitted ``g_inf`` and ``ghm`` keys, to paste under ``[patches.viscoelastic]``.

    Parameters
    ----------
    fit : GHMFit

    Returns
    -------
    str
        A comment with the errors, then ``g_inf = ...`` and ``ghm = [...]`` (each float
        written by ``repr``, so it reads back bit for bit).
    """
    from acld.io.toml import keys_snippet

    return keys_snippet([("g_inf", fit.g_inf, "Pa"), ("ghm", fit.ghm_table(), "")],
                        f"{fit.n_terms}-term GHM fit: max |G*| error "
                        f"{100 * fit.max_modulus_error:.2f}%, max loss factor error "
                        f"{100 * fit.max_loss_factor_error:.2f}%")


def _checked_data(frequency_hz, storage_pa, loss_pa) -> ModulusData:
    """The arguments of :func:`fit_ghm` as checked arrays (``ModelError``: a bad argument;
    a file's values are checked, naming its line, by the reader)."""
    arrays = []
    for label, values in (("frequency_hz", frequency_hz), ("storage_pa", storage_pa),
                          ("loss_pa", loss_pa)):
        try:
            a = np.asarray(values, dtype=float)
        except (TypeError, ValueError):
            raise ModelError(f"{label}: must be an array of numbers") from None
        if a.ndim != 1:
            raise ModelError(f"{label}: must be one-dimensional (got shape {a.shape})")
        if not np.all(np.isfinite(a)) or not np.all(a > 0):
            bad = a[~(np.isfinite(a) & (a > 0))][0]
            raise ModelError(f"{label}: must be finite and positive (got {bad:g})")
        arrays.append(a)
    if not arrays[0].size == arrays[1].size == arrays[2].size:
        raise ModelError(f"frequency_hz, storage_pa, loss_pa: must have one length (got "
                         f"{arrays[0].size}, {arrays[1].size}, {arrays[2].size})")
    if np.any(np.diff(arrays[0]) <= 0):
        raise ModelError("frequency_hz: must increase strictly")
    return ModulusData(*arrays)


def fit_ghm(frequency_hz, storage_pa, loss_pa, terms: int | str = "auto",
            tolerance: float = DEFAULT_TOLERANCE, seed: int = 0,
            starts: int = DEFAULT_STARTS, progress: bool = False) -> GHMFit:
    """Fit ``G_inf`` and GHM terms (Eq. 18) to measured complex modulus data.

    The residual is the relative complex error ``(G*_fit - G*_data) / |G*_data|`` at each
    frequency (real and imaginary parts). It is scale free, so a decade of modulus at
    high frequency does not outweigh the low end; its real and imaginary parts are, to
    first order, the relative ``|G*|`` error and the phase error, which bounds the loss factor
    error (``d eta / eta = (1 + eta^2) / eta d phase``); and it is linear in ``G_inf`` and
    ``G_inf alpha_k``, which gives every start its exact linear part. The fit runs over
    the logarithms of the parameters (all positive), bounded (``omega_k`` within two
    decades of the data band, ``1e-2 <= zeta_k <= 1e2``), with the analytic Jacobian.

    For ``N`` terms the fits of ``1 .. N-1`` terms are made first: each extends the
    previous best by one term where it misses the data most, beside the log-spaced and
    seeded random starts; the best of ``starts`` least-squares runs is kept. A fixed
    ``terms=N`` and ``"auto"`` stopping at ``N`` therefore give the same fit.

    Parameters
    ----------
    frequency_hz : array_like
        Frequencies (Hz), positive, strictly increasing.
    storage_pa, loss_pa : array_like
        Storage and loss modulus (Pa) at those frequencies, positive.
    terms : int or "auto"
        Number of GHM terms (1 to 6), or ``"auto"``: the least number whose largest
        relative ``|G*|`` error and largest relative loss factor error are both within
        ``tolerance``.
    tolerance : float
        Largest relative ``|G*|`` and loss factor error ``"auto"`` accepts (ignored for a
        fixed number).
    seed : int
        Seed of the random starts; a seed gives one result.
    starts : int
        Least-squares starts per number of terms.
    progress : bool
        Draw a bar with an ETA on stderr (one step per start; with ``"auto"`` the total
        assumes every number of terms is tried) when stderr is a terminal.

    Returns
    -------
    GHMFit

    Raises
    ------
    ModelError
        Bad arguments, or fewer data points than the ``3N + 1`` parameters.
    NumericalError
        ``"auto"``: no number of terms up to 6 (or as many as the data allow) reaches
        ``tolerance``; the message gives the best errors reached and those of each.
    """
    started = time.perf_counter()
    data = _checked_data(frequency_hz, storage_pa, loss_pa)
    seed = check_seed(seed)
    starts = integer("starts", starts, minimum=1)
    tolerance = number("tolerance", tolerance, positive=True)
    most, fixed = _term_count(terms, data.frequency_hz.size)
    # The fit runs on the data divided by their largest |G*| (every quantity of the fit is
    # relative, so this changes nothing but keeps any finite moduli, 1e300 Pa included,
    # far from overflow); G_inf is scaled back at the end.
    unit = float(np.max(np.hypot(data.storage_pa, data.loss_pa)))
    problem = GHMProblem(ModulusData(data.frequency_hz, data.storage_pa / unit,
                                     data.loss_pa / unit))
    with Progress(most * starts, "fit-ghm", enabled=progress, unit="start") as bar:
        x, errors, tried = select_terms(problem, most, None if fixed else tolerance, seed,
                                        starts, bar)
    g_inf, values = problem.unpack(x)
    values = values[np.argsort(values[:, 2])]
    return GHMFit(g_inf=g_inf * unit, terms=tuple(GHMTerm(*map(float, t)) for t in values),
                  max_modulus_error=errors[0], max_loss_factor_error=errors[1],
                  rms_modulus_error=errors[2], rms_loss_factor_error=errors[3],
                  n_starts=starts, seconds=time.perf_counter() - started, tried=tuple(tried))


def _term_count(terms, n_points: int) -> tuple[int, bool]:
    """The most terms to fit and whether that number is fixed (else ``"auto"``)."""
    if terms == "auto":
        most = min(MAX_TERMS, (n_points - 1) // 3)
        if most < 1:
            raise ModelError(f"data: {n_points} points, a fit needs at least 4 "
                             f"(G_inf and one GHM term)")
        return most, False
    target = integer("terms", terms, minimum=1, maximum=MAX_TERMS)
    if 3 * target + 1 > n_points:
        raise ModelError(f"terms: {target} terms have {3 * target + 1} parameters, more "
                         f"than the {n_points} data points")
    return target, True


def plot_fit(fit: GHMFit, data: ModulusData, path: str | Path, title: str = "") -> Path:
    """Storage modulus and loss factor, data and fit, on log axes, written as PNG.

    Matplotlib is imported here only, so that ``import acld`` stays free of it.

    Parameters
    ----------
    fit : GHMFit
    data : ModulusData
        The measured points (markers).
    path : str or pathlib.Path
        PNG file, written atomically.
    title : str
        Figure title.

    Returns
    -------
    pathlib.Path
    """
    from acld.io.figures import pyplot, save_figure

    plt = pyplot()

    f = np.geomspace(data.frequency_hz[0], data.frequency_hz[-1], 400)
    g = fit.modulus(f)
    fig, (ax_g, ax_eta) = plt.subplots(2, 1, sharex=True, figsize=(7.0, 6.0))
    ax_g.loglog(data.frequency_hz, data.storage_pa, "o", ms=4, mfc="none", label="data")
    ax_g.loglog(f, g.real, "-", lw=1.4, label=f"{fit.n_terms}-term GHM fit")
    ax_eta.loglog(data.frequency_hz, data.loss_factor, "o", ms=4, mfc="none")
    ax_eta.loglog(f, g.imag / g.real, "-", lw=1.4)
    ax_g.set_ylabel("storage modulus G' (Pa)")
    ax_eta.set_ylabel("loss factor G''/G'")
    ax_eta.set_xlabel("frequency (Hz)")
    ax_g.set_title(title or f"{fit.n_terms}-term GHM fit: max |G*| error "
                            f"{100 * fit.max_modulus_error:.2f}%, loss factor "
                            f"{100 * fit.max_loss_factor_error:.2f}%", fontsize=10)
    ax_g.legend(fontsize=8)
    for ax in (ax_g, ax_eta):
        ax.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    return save_figure(fig, path)
