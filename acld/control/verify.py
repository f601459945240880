"""Stage: control, checked. A controller is closed on the full GHM model before it is written.

:func:`verify_controller` closes any output-feedback controller (``xc' = A xc + B y``,
``v = C xc + D y``, ``y`` the sensors in SI units, ``v`` the patch voltages in V) around

- the full GHM model the design was reduced from (:mod:`acld.control.closedloop`: dense
  eigenvalues of plant plus controller);
- the full GHM models whose every viscoelastic modulus ``g_inf`` is scaled by each of
  ``vem_scales`` (default :data:`VEM_SCALES`, 0.5 and 2: about what a VEM's modulus does
  over 10 degC), built here from the configuration;
- with ``temperature_range=(A, B)`` (degC), the full GHM models at
  :data:`TEMPERATURE_POINTS` temperatures evenly spaced from A to B, every GHM ``omega_k``
  divided by the layer's shift factor ``a_T`` (:mod:`acld.model.temperature`), plus the
  two midpoints beside the worst of them (:func:`temperature_samples`);

and computes the disk margins at the plant input on the full model
(:func:`input_disk_margins`). :meth:`Verification.refusal` is the one line a command
prints when a loop is unstable (the largest real part and the frequency of that pole), and
writes nothing.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from acld.control.closedloop import FullLoopCheck, check_output_feedback
# The responses moved to acld.control.response; re-exported for this module's callers.
from acld.control.response import (PencilSolver, controller_response,  # noqa: F401
                                   plant_frequency_response)
from acld.errors import ModelError
from acld.model.viscoelastic import full_model_name

#: Default ``g_inf`` factors of the robustness check (``acld control --vem-scale``).
VEM_SCALES = (0.5, 2.0)
#: Temperatures of ``acld control --temperature A:B`` before the refinement (A and B
#: included).
TEMPERATURE_POINTS = 5
#: Disk margins are evaluated up to this multiple of the highest retained ``|lambda|``.
DISK_MARGIN_SPAN = 10.0
#: Points of the log-spaced part of the disk-margin grid (before the clusters at poles).
DISK_MARGIN_POINTS = 100


def scaled_config(config, scale: float):
    """``config`` with every patch's ``g_inf`` multiplied by ``scale``.

    Parameters
    ----------
    config : acld.model.config.BeamConfig
    scale : float
        Positive factor.

    Returns
    -------
    acld.model.config.BeamConfig
    """
    from acld.checks import number

    scale = number("vem scale", scale, positive=True)
    patches = tuple(dataclasses.replace(
        p, viscoelastic=dataclasses.replace(p.viscoelastic, g_inf=p.viscoelastic.g_inf * scale))
        for p in config.patches)
    return dataclasses.replace(config, patches=patches,
                               source=f"{config.source} (g_inf x {scale:g})")


def config_at_temperature(config, temperature_c: float):
    """``config`` with every viscoelastic layer at ``temperature_c`` (degC).

    Each layer's reference GHM terms with every ``omega_k`` divided by its ``a_T``
    (:func:`acld.model.temperature.shifted_terms`), whatever temperature ``config`` was
    built at.

    Parameters
    ----------
    config : acld.model.config.BeamConfig
    temperature_c : float
        Temperature (degC).

    Returns
    -------
    acld.model.config.BeamConfig

    Raises
    ------
    ConfigError
        Naming ``patches[i].viscoelastic.temperature_shift`` where a layer has no
        temperature model, or the temperature a layer's model cannot describe.
    """
    from acld.errors import ConfigError
    from acld.model.config import GHM_OMEGA_RANGE_RAD_S
    from acld.model.temperature import shifted_terms

    patches = []
    for i, patch in enumerate(config.patches):
        vem = patch.viscoelastic
        if vem.temperature_shift is None:
            raise ConfigError(f"patches[{i}].viscoelastic.temperature_shift",
                              f"missing: the layer has no temperature model, so its "
                              f"modulus at {temperature_c:g} degC is unknown")
        terms = shifted_terms(vem.reference_ghm, vem.temperature_shift, temperature_c,
                              "--temperature", GHM_OMEGA_RANGE_RAD_S)
        patches.append(dataclasses.replace(patch, viscoelastic=dataclasses.replace(
            vem, ghm=terms, temperature=float(temperature_c))))
    return dataclasses.replace(config, patches=tuple(patches), temperature=float(temperature_c),
                               source=f"{config.source} (at {temperature_c:g} degC)")


def temperature_samples(low: float, high: float, points: int = TEMPERATURE_POINTS):
    """The temperatures (degC) a range is first checked at: ``points`` from ``low`` to
    ``high``, evenly spaced.

    Parameters
    ----------
    low, high : float
        The range (degC), ``low < high``.
    points : int
        At least 2.

    Returns
    -------
    numpy.ndarray
    """
    return np.linspace(float(low), float(high), max(int(points), 2))


@dataclass(frozen=True)
class RobustCase:
    """The loop closed on the full model of one VEM-modulus scale or one temperature.

    Attributes
    ----------
    vem_scale : float or None
        Factor on every ``g_inf``; ``None`` for a temperature case.
    check : FullLoopCheck
    temperature : float or None
        Temperature of every viscoelastic layer (degC); ``None`` for a scale case.
    """

    vem_scale: float | None
    check: FullLoopCheck
    temperature: float | None = None

    @property
    def stable(self) -> bool:
        """Whether the loop is stable on this scale's full model."""
        return self.check.stable

    @property
    def where(self) -> str:
        """How the model differs from the nominal one, for messages."""
        if self.temperature is not None:
            return f"at {self.temperature:g} degC"
        return f"with every g_inf x {self.vem_scale:g}"

    def as_dict(self) -> dict:
        """``vem_scale``, ``temperature_c``, ``stable``, ``max_real_part`` (1/s),
        ``worst_pole`` and the pole's frequency (Hz)."""
        re, im = self.check.worst_pole
        return {"vem_scale": self.vem_scale, "temperature_c": self.temperature,
                "stable": self.check.stable,
                "max_real_part": self.check.max_real_part, "worst_pole": [re, im],
                "worst_pole_frequency_hz": float(np.hypot(re, im) / (2 * np.pi))}


@dataclass(frozen=True)
class DiskMargins:
    """Balanced (skew 0) disk margins of a loop broken at the plant input.

    Attributes
    ----------
    disk_margin : float
        ``alpha = min_w 1 / mu(S - I/2)``, ``S = (I + L)^-1`` (``mu`` the structured
        singular value for one complex scalar per loop; ``|.|`` for one voltage).
    gain_margin_db : float
        Simultaneous gain change of every loop (either way) the disk tolerates (dB).
    phase_margin_deg : float
        Simultaneous phase change of every loop it tolerates (degrees).
    frequency_rad_s : float
        Where ``alpha`` is smallest.
    n_loops : int
        Voltages (loops broken at once).
    points : int
        Frequencies evaluated.
    """

    disk_margin: float
    gain_margin_db: float
    phase_margin_deg: float
    frequency_rad_s: float
    n_loops: int
    points: int

    def as_dict(self) -> dict:
        """Plain values (``inf`` stays ``inf``; strict JSON writes ``null``)."""
        return dataclasses.asdict(self)


def disk_margin_from_alpha(alpha: float) -> tuple[float, float]:
    """Gain (dB) and phase (deg) margins of a balanced disk of size ``alpha``.

    The disk ``(1 + alpha delta / 2) / (1 - alpha delta / 2)``, ``|delta| <= 1``
    (Seiler, Packard and Gahinet 2020): real intercepts ``(2 -+ alpha) / (2 +- alpha)``.

    Parameters
    ----------
    alpha : float
        Disk margin (>= 0).

    Returns
    -------
    tuple of float
        ``(gain margin dB, phase margin deg)``; ``inf`` gain margin for ``alpha >= 2``.
    """
    phase = float(np.degrees(2 * np.arctan(alpha / 2)))
    if alpha >= 2:
        return np.inf, phase
    return float(20 * np.log10((2 + alpha) / (2 - alpha))), phase


def _alpha(l_w) -> float:
    """``1 / mu(S - I/2)`` at one frequency (``l_w`` = ``L(i w)``, ``m x m``)."""
    m = l_w.shape[0]
    if not np.all(np.isfinite(l_w)):  # a pole of L on the grid: S = 0 there
        return 2.0
    eye = np.eye(m)
    st = np.linalg.inv(eye + l_w) - eye / 2
    if m == 1:
        size = abs(st[0, 0])
    else:  # the upper bound of mu that python-control's disk_margins uses (SLICOT)
        from slycot import ab13md

        size = ab13md(st, np.ones(m, dtype=int), 2 * np.ones(m, dtype=int))[0]
    return np.inf if size == 0 else 1.0 / size


def disk_margins_from_response(loop, omega) -> DiskMargins:
    """Balanced disk margins from the loop's frequency response ``L(i w)``.

    Parameters
    ----------
    loop : numpy.ndarray of complex, shape (n_w, m, m)
        ``L(i w)`` in the negative-feedback convention (closed loop ``I + L``).
    omega : array_like, shape (n_w,)
        Frequencies (rad/s).

    Returns
    -------
    DiskMargins
    """
    loop = np.asarray(loop, dtype=complex)
    omega = np.asarray(omega, dtype=float)
    m = loop.shape[1]
    alphas = np.array([_alpha(l_w) for l_w in loop])
    i = int(np.argmin(alphas))
    gm, pm = disk_margin_from_alpha(alphas[i])
    return DiskMargins(disk_margin=float(alphas[i]), gain_margin_db=gm, phase_margin_deg=pm,
                       frequency_rad_s=float(omega[i]), n_loops=m, points=int(omega.size))


def disk_margin_grid(reduced, poles) -> np.ndarray:
    """Frequencies (rad/s) of :func:`input_disk_margins`: a log grid from 1/100 of the
    lowest to :data:`DISK_MARGIN_SPAN` times the highest retained ``|lambda|``, plus 9
    points within a few hundred half-power bandwidths of each closed-loop pole below it.

    Parameters
    ----------
    reduced : acld.reduce.models.ReducedModel
    poles : numpy.ndarray, shape (k, 2)
        Closed-loop poles ``[re, im]`` (rad/s).

    Returns
    -------
    numpy.ndarray
    """
    size = np.abs(reduced.eigenvalues)
    lo, hi = 0.01 * size.min(), DISK_MARGIN_SPAN * size.max()
    grid = [np.logspace(np.log10(lo), np.log10(hi), DISK_MARGIN_POINTS)]
    spread = np.sinh(np.linspace(-6, 6, 9))
    for re, im in np.asarray(poles).reshape(-1, 2):
        if 0 < im <= hi:
            grid.append(im + max(abs(re), 1e-9 * im) * spread)
    w = np.concatenate(grid)
    return np.unique(w[(w > 0) & (w <= hi)])


def controller_sensors(controller) -> tuple:
    """The spec items of the outputs a controller reads, in input order.

    Parameters
    ----------
    controller : object
        With ``sensors`` or ``input_names`` (output names, :mod:`acld.reduce.outputs`).

    Returns
    -------
    tuple of str
    """
    from acld.reduce.outputs import output_key

    return tuple(getattr(controller, "sensors", None) or
                 [output_key(n) for n in controller.input_names])


def input_disk_margins(full, plant, controller, reduced, poles) -> DiskMargins:
    """Disk margins at the plant input, on the full model: ``L = -K(s) G(s)``.

    The loop is broken at the voltages: ``v -> G -> y -> K -> v`` in positive feedback
    (``v = K y``), so the negative-feedback loop is ``L = -K G`` (``m x m``).

    Parameters
    ----------
    full : acld.model.ghm.GHMModel
    plant : acld.reduce.models.StateSpaceModel
        Its first-order model.
    controller : object with ``a, b, c, d`` and ``sensors`` (or ``input_names``)
    reduced : acld.reduce.models.ReducedModel
        Sets the grid (:func:`disk_margin_grid`).
    poles : numpy.ndarray
        Closed-loop poles ``[re, im]`` on the full model (sets the clusters).

    Returns
    -------
    DiskMargins
        The grid's smallest disk, refined by Brent's method between the grid's neighbours
        of its minimum.
    """
    from scipy.optimize import minimize_scalar

    rows = [plant.output_row(s) for s in controller_sensors(controller)]
    solver = PencilSolver(full.stiffness, full.mass, full.damping)  # once for every w

    def loop_at(w):
        w = np.atleast_1d(w)
        g = plant_frequency_response(full, plant, rows, w, solver=solver)
        return -np.einsum("wij,wjk->wik", controller_response(controller, w), g)

    omega = disk_margin_grid(reduced, poles)
    coarse = disk_margins_from_response(loop_at(omega), omega)
    # Refine the smallest disk between the grid's neighbours of its minimum (Brent).
    i = int(np.searchsorted(omega, coarse.frequency_rad_s))
    lo, hi = omega[max(i - 1, 0)], omega[min(i + 1, omega.size - 1)]
    if hi <= lo:
        return coarse
    best = minimize_scalar(lambda w: _alpha(loop_at(w)[0]), bounds=(lo, hi),
                           method="bounded", options={"xatol": 1e-9 * hi})
    if best.fun >= coarse.disk_margin:
        return dataclasses.replace(coarse, points=coarse.points + int(best.nfev))
    gm, pm = disk_margin_from_alpha(best.fun)
    return DiskMargins(disk_margin=float(best.fun), gain_margin_db=gm, phase_margin_deg=pm,
                       frequency_rad_s=float(best.x), n_loops=coarse.n_loops,
                       points=coarse.points + int(best.nfev))


@dataclass(frozen=True)
class Verification:
    """A controller closed on the full model, at nominal and at scaled VEM moduli.

    Attributes
    ----------
    nominal : FullLoopCheck
    robust : tuple of RobustCase
    disk_margins : DiskMargins or None
        ``None`` when not computed.
    """

    nominal: FullLoopCheck
    robust: tuple
    disk_margins: DiskMargins | None

    @property
    def stable(self) -> bool:
        """Stable on the nominal full model and on every scaled one."""
        return self.nominal.stable and all(c.stable for c in self.robust)

    def refusal(self) -> str | None:
        """One line naming the first unstable loop, its largest real part and the frequency
        of that pole; ``None`` when every loop is stable."""
        cases = [("", self.nominal)] + [(f" {c.where}", c.check) for c in self.robust]
        for where, check in cases:
            if not check.stable:
                re, im = check.worst_pole
                return (f"the loop closed on the full model{where} is unstable: largest "
                        f"real part {check.max_real_part:+.4g} 1/s, pole at "
                        f"{np.hypot(re, im) / (2 * np.pi):.5g} Hz ({re:.4g} + {im:.4g}i rad/s)"
                        f"; nothing written (--allow-unstable writes it anyway)")
        return None

    def robust_list(self) -> list:
        """``robust`` of the commands' JSON: one entry per VEM scale and temperature."""
        return [c.as_dict() for c in self.robust]


def verify_controller(reduction, controller, config=None, vem_scales=VEM_SCALES,
                      margins: bool = True, backend: str | None = None,
                      temperature_range=None) -> Verification:
    """Close ``controller`` on the full model, at nominal and at scaled VEM moduli.

    Parameters
    ----------
    reduction : acld.pipeline.Reduction
        The design's reduction (its ``full`` model is the nominal plant).
    controller : object with ``a, b, c, d`` and ``sensors`` (or ``input_names``)
        Output feedback, ``v = K y`` (positive feedback, :mod:`acld.control.closedloop`).
    config : acld.model.config.BeamConfig, optional
        The configuration the scaled models are built from (required with ``vem_scales``
        or ``temperature_range``).
    vem_scales : sequence of float
        Factors on every ``g_inf``; empty for none.
    margins : bool
        Compute the disk margins at the plant input on the nominal full model.
    backend : {"numpy", "c"}, optional
        Element kernels of the scaled models.
    temperature_range : tuple of float, optional
        ``(A, B)`` (degC): also close the loop at :func:`temperature_samples` of the range
        and at the two midpoints beside the sample whose least-damped pole is nearest the
        imaginary axis (where the loop is least stable; the finer grid checks that it does
        not peak between samples).

    Returns
    -------
    Verification

    Raises
    ------
    ModelError
        For a scale without a configuration, or a non-positive scale.
    """
    from acld.reduce.statespace import full_state_space

    sensors = list(controller_sensors(controller))
    plant = full_state_space(reduction.full, outputs=sensors)
    full_name = full_model_name(reduction.full.structure.viscoelastic)
    nominal = check_output_feedback(reduction, controller, plant=plant, name=full_name)
    if (len(vem_scales) or temperature_range is not None) and config is None:
        raise ModelError("vem_scales: the configuration is needed to build the scaled models")
    cases = [_case(reduction, controller, scaled_config(config, s), sensors, backend,
                   full_name, vem_scale=float(s)) for s in vem_scales]
    if temperature_range is not None:
        cases += _temperature_cases(reduction, controller, config, sensors, backend,
                                    full_name, temperature_range)
    disk = (input_disk_margins(reduction.full, plant, controller, reduction.reduced,
                               nominal.poles) if margins else None)
    return Verification(nominal=nominal, robust=tuple(cases), disk_margins=disk)


def _case(reduction, controller, config, sensors, backend, full_name, vem_scale=None,
          temperature=None) -> RobustCase:
    """The loop closed on the full model of ``config``."""
    from acld.pipeline import build_model
    from acld.reduce.statespace import full_state_space

    model = build_model(config, backend=backend)
    name = (f"{full_name}, g_inf x {vem_scale:g}" if temperature is None
            else f"{full_name} at {temperature:g} degC")
    check = check_output_feedback(reduction, controller,
                                  plant=full_state_space(model, outputs=sensors), name=name)
    return RobustCase(vem_scale=vem_scale, check=check, temperature=temperature)


def _temperature_cases(reduction, controller, config, sensors, backend, full_name,
                       span) -> list:
    """The loops at :func:`temperature_samples` of ``span`` and the two midpoints beside
    the worst, in temperature order."""
    samples = temperature_samples(*span)
    configs = [config_at_temperature(config, t) for t in samples]  # refused before work
    cases = [_case(reduction, controller, c, sensors, backend, full_name,
                   temperature=float(t)) for t, c in zip(samples, configs)]
    worst = int(np.argmax([_least_damping(c.check) for c in cases]))
    between = [0.5 * (samples[j] + samples[j + 1]) for j in (worst - 1, worst)
               if 0 <= j < samples.size - 1]
    cases += [_case(reduction, controller, config_at_temperature(config, t), sensors,
                    backend, full_name, temperature=float(t)) for t in between]
    return sorted(cases, key=lambda c: c.temperature)


def _least_damping(check: FullLoopCheck) -> float:
    """How near the loop is to instability: ``max re / |lambda|`` over its poles, the
    undamped ones within the eigenvalue accuracy left out (they sit at 0 on every model
    and would tie every sample); positive when unstable."""
    from acld.control.closedloop import MARGINAL_TOLERANCE

    re, im = check.poles[:, 0], check.poles[:, 1]
    size = np.maximum(np.hypot(re, im), np.finfo(float).tiny)
    ratio = re / size
    resolved = ratio[np.abs(ratio) > MARGINAL_TOLERANCE]
    return float(resolved.max()) if resolved.size else 0.0
