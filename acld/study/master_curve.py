"""A master curve: GHM terms and a temperature shift fitted to data measured at several
temperatures (``acld fit-ghm`` with a ``temperature_c`` column; ``data`` files on load).

Time-temperature superposition (:mod:`acld.model.temperature`; Ferry, *Viscoelastic
Properties of Polymers*, 3rd ed. 1980, ch. 11): each isotherm ``G*(f, T)`` is the reference
curve at the reduced frequency ``f a_T``. The stages:

1. shift factors, one per temperature, without any model of the material: each isotherm
   is slid along ``log f`` onto its neighbour nearer the reference temperature until
   their ``log G'`` and ``log G''`` agree best where they overlap (linear interpolation in
   log-log), and the slides are chained from the reference (the classical method of
   reduced variables, Ferry 1980 section 11.A; ISO 10112's reduced-frequency nomogram);
2. the shift model through those factors: WLF's ``c1``, ``c2`` by nonlinear least squares
   on ``log10 a_T``, or Arrhenius's ``E_a`` by linear least squares;
3. :func:`acld.study.ghm_fit.fit_ghm` on all the data at the reduced frequencies of the
   fitted model, so that the terms and the shift the beam model uses are consistent, and
   the fit's errors are those of the whole model (GHM and shift) at every measured point.

Why shift factors first, rather than one joint fit of ``c1``, ``c2`` and the terms: the
factors come from the data alone, so a material that is not thermorheologically simple
shows as a poor fit of the shift model (reported, ``shift_rms_error``) rather than being
absorbed into the GHM terms; and the project's GHM fitter runs once, unchanged, instead of
inside an outer search over ``c1, c2`` that would repeat its multi-start fit hundreds of
times. Vertical shifts (``rho T``) are not made.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from acld.errors import ConfigError, NumericalError
from acld.model.temperature import (
    ACTIVATION_ENERGY_RANGE_J_PER_MOL,
    GAS_CONSTANT_J_PER_MOL_K,
    WLF_C1_RANGE,
    WLF_C2_RANGE_K,
    ZERO_CELSIUS_K,
    TemperatureShift,
)

#: Fewest points of two neighbouring isotherms that must overlap once slid together.
MIN_OVERLAP_POINTS = 3
#: Largest rms gap of log10 G', log10 G'' between two slid isotherms accepted (decades):
#: 0.05 decades is 12%, several times the scatter of a dynamic mechanical analysis.
MAX_MISFIT_DECADES = 0.05
#: Slides tried per isotherm before the optimum is refined.
_GRID = 1001


@dataclass(frozen=True)
class MasterCurveFit:
    """GHM terms at a reference temperature and the shift that carries them.

    Attributes
    ----------
    fit : acld.study.ghm_fit.GHMFit
        The terms at ``shift.reference_temperature``; its errors are at every measured
        point, at the fitted reduced frequencies.
    shift : acld.model.temperature.TemperatureShift
    temperatures_c : tuple of float
        The measured temperatures (degC).
    measured_log10_shifts : tuple of float
        ``log10 a_T`` of each, from the isotherms alone (stage 1).
    shift_rms_error : float
        Root-mean-square of the shift model's ``log10 a_T`` minus the measured ones
        (decades).
    """

    fit: object
    shift: TemperatureShift
    temperatures_c: tuple[float, ...]
    measured_log10_shifts: tuple[float, ...]
    shift_rms_error: float

    def shift_table(self) -> dict:
        """The ``temperature_shift`` table of a configuration."""
        s = self.shift
        table = {"model": s.model, "reference_temperature": s.reference_temperature}
        if s.model == "wlf":
            table.update(c1=s.c1, c2=s.c2)
        else:
            table["activation_energy"] = s.activation_energy
        return table

    def as_dict(self) -> dict:
        """Plain data (``--json``)."""
        return {**self.fit.as_dict(), "temperature_shift": self.shift_table(),
                "temperatures_c": list(self.temperatures_c),
                "measured_log10_shifts": list(self.measured_log10_shifts),
                "shift_rms_error": self.shift_rms_error}


def _log_curves(table, t: float) -> tuple:
    f, g1, g2 = table.isotherm(t)
    return np.log10(f), np.log10(g1), np.log10(g2)


def _misfit(moving, fixed, slide: float) -> float:
    """Mean square of the log-modulus gaps where the slid isotherm overlaps the fixed
    one; ``fixed`` holds cubic splines of its log moduli (error O(h^4) on smooth data,
    against O(h^2) for straight lines: 1e-3 decades of shift at 8 points a decade)."""
    x = moving[0] + slide
    inside = (x >= fixed[0][0]) & (x <= fixed[0][-1])
    if int(inside.sum()) < MIN_OVERLAP_POINTS:
        return math.inf
    d1 = fixed[1](x[inside]) - moving[1][inside]
    d2 = fixed[2](x[inside]) - moving[2][inside]
    return float(np.mean(d1 ** 2 + d2 ** 2))


def relative_slide(moving, fixed, name: str) -> float:
    """``log10 a(moving) - log10 a(fixed)``: the slide along ``log f`` that lays one
    isotherm on another (stage 1 of the module).

    Parameters
    ----------
    moving, fixed : tuple of numpy.ndarray
        ``(log10 f, log10 G', log10 G'')`` of each isotherm.
    name : str
        The moving isotherm, for messages.

    Returns
    -------
    float
    """
    from scipy.interpolate import CubicSpline
    from scipy.optimize import minimize_scalar

    fixed = (fixed[0], CubicSpline(fixed[0], fixed[1]), CubicSpline(fixed[0], fixed[2]))
    low = fixed[0][0] - moving[0][-1]
    high = fixed[0][-1] - moving[0][0]
    grid = np.linspace(low, high, _GRID)
    values = np.array([_misfit(moving, fixed, d) for d in grid])
    if not np.isfinite(values).any():
        raise NumericalError(f"{name}: its isotherm cannot be laid on its neighbour's "
                             f"with {MIN_OVERLAP_POINTS} points overlapping (measure over "
                             f"wider bands, or at closer temperatures)")
    best = int(np.nanargmin(values))
    step = grid[1] - grid[0]
    result = minimize_scalar(lambda d: _misfit(moving, fixed, d), method="bounded",
                             bounds=(grid[best] - step, grid[best] + step),
                             options={"xatol": 1e-10})
    slide, misfit = ((float(result.x), result.fun) if result.fun <= values[best]
                     else (float(grid[best]), values[best]))
    # A slide that leaves the curves apart is no superposition (too little overlap, or a
    # material that is not thermorheologically simple): refused, not used.
    if math.sqrt(misfit) > MAX_MISFIT_DECADES:
        raise NumericalError(f"{name}: its isotherm cannot be laid on its neighbour's: the "
                             f"best slide ({slide:.3g} decades) leaves them "
                             f"{math.sqrt(misfit):.3g} decades apart rms (at most "
                             f"{MAX_MISFIT_DECADES:g}; measure over wider bands, or at "
                             f"closer temperatures)")
    return slide


def measured_shifts(table, reference_temperature: float) -> np.ndarray:
    """``log10 a_T`` of every measured temperature from the isotherms alone.

    Parameters
    ----------
    table : acld.io.modulus_data.ModulusTable
    reference_temperature : float
        One of the measured temperatures (degC).

    Returns
    -------
    numpy.ndarray
        In the order of ``table.temperatures``.
    """
    temps = table.temperatures
    ref = temps.index(reference_temperature)
    shifts = np.zeros(len(temps))
    for order in (range(ref + 1, len(temps)), range(ref - 1, -1, -1)):
        for i in order:
            j = i - 1 if i > ref else i + 1  # the neighbour nearer the reference
            shifts[i] = shifts[j] + relative_slide(
                _log_curves(table, temps[i]), _log_curves(table, temps[j]),
                f"temperature_c {temps[i]:g}")
    return shifts


def fit_shift_model(temperatures_c, log10_shifts, reference_temperature: float,
                    model: str = "wlf") -> TemperatureShift:
    """The shift model through measured ``log10 a_T`` (stage 2 of the module).

    Parameters
    ----------
    temperatures_c, log10_shifts : array_like
        Measured temperatures (degC) and their ``log10 a_T``.
    reference_temperature : float
        ``T_ref`` (degC), where ``a_T = 1``.
    model : {"wlf", "arrhenius"}

    Returns
    -------
    TemperatureShift
    """
    from scipy.optimize import least_squares

    t = np.asarray(temperatures_c, dtype=float)
    y = np.asarray(log10_shifts, dtype=float)
    dt = t - reference_temperature
    if model == "arrhenius":
        x = (1 / (t + ZERO_CELSIUS_K) - 1 / (reference_temperature + ZERO_CELSIUS_K)) \
            / (GAS_CONSTANT_J_PER_MOL_K * math.log(10.0))
        energy = float(x @ y / (x @ x))
        low, high = ACTIVATION_ENERGY_RANGE_J_PER_MOL
        if not low <= energy <= high:
            raise NumericalError(f"--shift-model arrhenius: the fitted activation energy "
                                 f"{energy:g} J/mol is outside {low:g}..{high:g} J/mol")
        return TemperatureShift("arrhenius", reference_temperature, activation_energy=energy)
    if t.size < 3:
        raise ConfigError("temperature_c", f"a WLF fit needs at least 3 temperatures (got "
                                           f"{t.size}); use arrhenius for 2")
    # c2 above -min(dt): the fitted law has no singularity at any measured temperature.
    c2_low = max(WLF_C2_RANGE_K[0], -dt.min() + 1e-6)
    start = [17.44, max(51.6, c2_low * 1.5)]  # the "universal" constants (WLF 1955)

    def residual(p):
        return -p[0] * dt / (p[1] + dt) - y

    result = least_squares(residual, start, bounds=([WLF_C1_RANGE[0], c2_low],
                                                    [WLF_C1_RANGE[1], WLF_C2_RANGE_K[1]]),
                           x_scale="jac", xtol=1e-14, ftol=1e-14, gtol=1e-14)
    return TemperatureShift("wlf", reference_temperature, c1=float(result.x[0]),
                            c2=float(result.x[1]))


def fit_master_curve(table, terms="auto", reference_temperature: float | None = None,
                     model: str = "wlf", **fit_options) -> MasterCurveFit:
    """GHM terms and a temperature shift fitted to multi-temperature data (module).

    Parameters
    ----------
    table : acld.io.modulus_data.ModulusTable
        With at least two temperatures.
    terms : int or "auto"
        GHM terms (:func:`acld.study.ghm_fit.fit_ghm`).
    reference_temperature : float or None
        One of the measured temperatures (degC); default: the middle one.
    model : {"wlf", "arrhenius"}
        The shift model.
    **fit_options
        ``tolerance``, ``seed``, ``starts`` of :func:`acld.study.ghm_fit.fit_ghm`.

    Returns
    -------
    MasterCurveFit
    """
    from acld.study.ghm_fit import fit_ghm

    temps = table.temperatures
    if len(temps) < 2:
        raise ConfigError(table.path, "a master curve needs data at 2 or more temperatures "
                                      "(a temperature_c column)")
    if reference_temperature is None:
        reference_temperature = temps[(len(temps) - 1) // 2]
    if reference_temperature not in temps:
        listed = ", ".join(f"{t:g}" for t in temps)
        raise ConfigError("reference_temperature", f"must be one of the measured "
                                                   f"temperatures ({listed} degC; got "
                                                   f"{reference_temperature:g})")
    measured = measured_shifts(table, reference_temperature)
    shift = fit_shift_model(temps, measured, reference_temperature, model)
    rms = float(np.sqrt(np.mean((shift.log10_shift(np.array(temps)) - measured) ** 2)))
    f, g1, g2 = reduced_curve(table, shift)
    keep = np.r_[True, np.diff(f) > 0]  # two isotherms landing on one reduced frequency
    fit = fit_ghm(f[keep], g1[keep], g2[keep], terms=terms, **fit_options)
    return MasterCurveFit(fit, shift, temps, tuple(map(float, measured)), rms)


def reduced_curve(table, shift: TemperatureShift) -> tuple:
    """Every row of ``table`` at its reduced frequency ``f a_T(T)``, in increasing order
    (a stable sort: rows of one reduced frequency keep the table's order).

    Parameters
    ----------
    table : acld.io.modulus_data.ModulusTable
    shift : acld.model.temperature.TemperatureShift

    Returns
    -------
    tuple of numpy.ndarray
        ``(reduced frequency (Hz), storage (Pa), loss (Pa))``.
    """
    reduced = table.frequency_hz * shift.shift_factor(table.temperature_c)
    order = np.argsort(reduced, kind="stable")
    return reduced[order], table.storage_pa[order], table.loss_pa[order]
