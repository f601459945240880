"""code_aster's free-layer verification case sdll151 against its analytic solution.

The case (code_aster test suite, ``astest/sdll151a.comm`` and its analytic companion
``astest/sdll151a.py``, EDF R&D, GPL): a steel cantilever, ``L = 0.15 m``, width
``0.01 m``, ``H1 = 1 mm``, ``E1 = 2.1e11 Pa`` with a hysteretic loss factor 0.001,
``rho1 = 7800 kg/m^3``, under a free viscoelastic layer ``H2 = 2 mm``, ``rho2 = 1200
kg/m^3``, ``nu = 0.45``, whose Young's storage modulus and loss factor are tabulated at 7
frequencies (:data:`TABLE_HZ`, :data:`TABLE_STORAGE_PA`, :data:`TABLE_LOSS_FACTOR`) and
interpolated linearly between them.

Analytic solution (coded here from the formula, not copied): Oberst's free-layer
rigidity (Oberst 1952; Ross, Kerwin and Ungar 1959), with complex moduli
``E1* = E1 (1 + i eta1)``, ``E2* = E2(f) (1 + i eta2(f))``, ``e = E2* / E1*``,
``h = H2 / H1``::

    (E I)* = E1 I1 [1 + e h^3 + 3 (1 + h)^2 e h / (1 + e h)]

and for the cantilever's mode ``n`` (``lambda_n`` the roots of ``cos cosh + 1 = 0``) the
fixed point ``f_n = lambda_n^2 / (2 pi L^2) sqrt(Re (E I)*(f_n) / m)``, ``m = (rho1 H1 +
rho2 H2) b``, with the damping ratio ``eta_n / 2``, ``eta_n = Im (E I)* / Re (E I)*``.
code_aster tests its modes 1-3 in bending within 1%, 1%, 2% in frequency and 12%, 10%,
10% in damping of these values; we hold all three frequencies to 1%.

Our model: a free layer (:mod:`codegen.free`) over the whole beam; its GHM shear modulus
is fitted (:func:`acld.study.ghm_fit.fit_ghm`) to ``G(f) = E2(f) / (2 (1 + nu))`` with
the loss factor unchanged, with :data:`GHM_TERMS` terms on the table resampled at
:data:`RESAMPLED_POINTS` evenly spaced frequencies by the same linear interpolation (7
points fix at most 2 terms, and a fit to them alone misses the loss factor at the modes by
up to 15%; on a log-spaced resampling the low decade, where the loss factor is highest,
takes the fit, and the damping of modes 1 and 3 misses by 9-15%). The fit still misses
the table's loss factor by about -1%, -5% and +8% at the three modes (a sum of smooth
terms against a piecewise-linear table), which is most of our damping difference.
Our base beam has no loss factor (the model has no structural damping); code_aster's
formula lets the steel's ``eta1 = 0.001`` enter only through ``e = E2* / E1*`` (the
prefactor is the real ``E1 I1``), which changes its damping ratios by under 0.3%;
:func:`oberst_modes` with ``eta1 = 0`` gives the reference without it.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from acld.errors import NumericalError
from acld.model.config import (BaseBeam, BeamConfig, GHMTerm, Patch,
                               ViscoelasticLayer)

SOURCE = ("code_aster sdll151 (astest/sdll151a): Oberst (1952) free-layer formula on "
          "the tabulated E(f), eta(f); ours: 16 elements, 5 GHM terms fitted")
LENGTH_M, WIDTH_M = 0.15, 0.01
STEEL = {"thickness": 1.0e-3, "youngs_modulus": 2.1e11, "density": 7800.0,
         "loss_factor": 0.001}
LAYER = {"thickness": 2.0e-3, "density": 1200.0, "poisson_ratio": 0.45}
TABLE_HZ = np.array([1.0, 10.0, 50.0, 100.0, 500.0, 1000.0, 1500.0])
TABLE_STORAGE_PA = np.array([23.2, 58.0, 145.0, 203.0, 348.0, 435.0, 464.0]) * 1e6
TABLE_LOSS_FACTOR = np.array([1.1, 0.85, 0.7, 0.6, 0.4, 0.35, 0.34])
#: code_aster's tolerances for bending modes 1-3 (frequency: 1% for all three here).
FREQUENCY_TOLERANCE = 0.01
DAMPING_TOLERANCES = (0.12, 0.10, 0.10)
#: The resampled table the GHM terms are fitted to, and the number of terms.
RESAMPLED_POINTS = 100
GHM_TERMS = 5
#: Converged: 16 -> 32 elements moves the frequencies by < 1e-5 and the damping ratios by
#: < 2e-4 (relative), far inside the tolerances; each element carries 15 dissipation
#: coordinates (5 terms x 3 strain samples), so 64 would cost 10x the time for nothing.
ELEMENTS = 16


def cantilever_roots(count: int) -> np.ndarray:
    """``lambda_n`` of ``cos cosh + 1 = 0`` (the Euler-Bernoulli cantilever).

    Parameters
    ----------
    count : int
    """
    from acld.study.validation import euler_bernoulli_roots

    return euler_bernoulli_roots("clamped-free", count)


def table_modulus(frequency_hz) -> tuple[np.ndarray, np.ndarray]:
    """The layer's Young's storage modulus (Pa) and loss factor by the table's linear
    interpolation (constant outside it, as ``numpy.interp``).

    Parameters
    ----------
    frequency_hz : array_like
    """
    f = np.asarray(frequency_hz, dtype=float)
    return (np.interp(f, TABLE_HZ, TABLE_STORAGE_PA),
            np.interp(f, TABLE_HZ, TABLE_LOSS_FACTOR))


def oberst_rigidity(e2: complex, eta1: float = STEEL["loss_factor"]) -> complex:
    """``(E I)*`` of the two-layer section for the layer's complex modulus ``e2`` (Pa).

    Parameters
    ----------
    e2 : complex
    eta1 : float
        The steel's loss factor.
    """
    e1 = STEEL["youngs_modulus"] * complex(1.0, eta1)
    i1 = WIDTH_M * STEEL["thickness"] ** 3 / 12
    e, h = e2 / e1, LAYER["thickness"] / STEEL["thickness"]
    return STEEL["youngs_modulus"] * i1 * (1 + e * h ** 3 + 3 * (1 + h) ** 2 * e * h
                                            / (1 + e * h))


def oberst_modes(count: int = 3, eta1: float = STEEL["loss_factor"]):
    """The analytic frequencies (Hz) and damping ratios of bending modes ``1..count``.

    Parameters
    ----------
    count : int
    eta1 : float
        The steel's loss factor (the case's 0.001; 0 for an undamped base beam).

    Returns
    -------
    tuple of numpy.ndarray
        ``(frequencies_hz, damping_ratios)``.
    """
    mass = (STEEL["density"] * STEEL["thickness"]
            + LAYER["density"] * LAYER["thickness"]) * WIDTH_M
    freqs, zetas = [], []
    for lam in cantilever_roots(count):
        f = 10.0
        for _ in range(200):  # a contraction: E2 grows slowly with f
            storage, eta2 = table_modulus(f)
            ei = oberst_rigidity(storage * complex(1.0, eta2), eta1)
            new = lam ** 2 / (2 * np.pi * LENGTH_M ** 2) * np.sqrt(ei.real / mass)
            if abs(new - f) <= 1e-12 * f:
                break
            f = new
        else:
            raise NumericalError(f"validate: Oberst's fixed point did not converge "
                                 f"(lambda {lam:g})")
        freqs.append(new)
        zetas.append(ei.imag / ei.real / 2)
    return np.array(freqs), np.array(zetas)


@functools.lru_cache(maxsize=4)
def fitted_layer_terms(points: int = RESAMPLED_POINTS, terms: int = GHM_TERMS):
    """GHM fit of the layer's shear modulus ``E2* / (2 (1 + nu))`` on the resampled table
    (deterministic, seed 0, so it is kept for the session: the fit is most of the case's
    time).

    Parameters
    ----------
    points, terms : int

    Returns
    -------
    acld.study.ghm_fit.GHMFit
    """
    from acld.io.modulus_data import shear_factor, shear_moduli
    from acld.study.ghm_fit import fit_ghm

    f = np.linspace(TABLE_HZ[0], TABLE_HZ[-1], points)
    storage, eta = table_modulus(f)
    # the conversion of extension data that every modulus table gets
    g_storage, g_loss = shear_moduli(storage, eta, True, shear_factor(LAYER["poisson_ratio"]))
    return fit_ghm(f, g_storage, g_loss, terms=terms, seed=0)


def sdll151_config(fit=None, elements: int = ELEMENTS) -> BeamConfig:
    """The case as one of our configurations: a cantilever under a free layer.

    Parameters
    ----------
    fit : acld.study.ghm_fit.GHMFit, optional
        Default :func:`fitted_layer_terms`.
    elements : int
    """
    fit = fitted_layer_terms() if fit is None else fit
    beam = BaseBeam(length=LENGTH_M, width=WIDTH_M, thickness=STEEL["thickness"],
                    youngs_modulus=STEEL["youngs_modulus"], density=STEEL["density"])
    vem = ViscoelasticLayer(thickness=LAYER["thickness"], density=LAYER["density"],
                            width=WIDTH_M, g_inf=fit.g_inf,
                            ghm=tuple(GHMTerm(t.alpha, t.zeta, t.omega) for t in fit.terms),
                            poisson_ratio=LAYER["poisson_ratio"])
    patch = Patch(start=0.0, length=LENGTH_M, viscoelastic=vem, piezo=None)
    return BeamConfig(beam=beam, elements=elements, patches=(patch,),
                      source="code_aster sdll151: steel cantilever under a free layer")


@dataclass(frozen=True)
class Sdll151Result:
    """Reference and ours for bending modes 1-3.

    Attributes
    ----------
    reference_hz, reference_damping, ours_hz, ours_damping : numpy.ndarray
    fit : acld.study.ghm_fit.GHMFit
    """

    reference_hz: np.ndarray
    reference_damping: np.ndarray
    ours_hz: np.ndarray
    ours_damping: np.ndarray
    fit: object


def sdll151(elements: int = ELEMENTS, fit=None) -> Sdll151Result:
    """Run the case: the analytic reference and our model's bending modes 1-3.

    Parameters
    ----------
    elements : int
    fit : acld.study.ghm_fit.GHMFit, optional
    """
    from acld.study.validation import bending_modes

    fit = fitted_layer_terms() if fit is None else fit
    ref_f, ref_z = oberst_modes(3)
    freq, zeta = bending_modes(sdll151_config(fit, elements), n_modes=6)
    return Sdll151Result(ref_f, ref_z, freq[:3], zeta[:3], fit)


def sdll151_checks(elements: int = ELEMENTS) -> list:
    """The case's rows of ``acld validate``.

    Parameters
    ----------
    elements : int
    """
    from acld.study.validation import Check

    r = sdll151(elements)
    out = []
    for n in range(3):
        out.append(Check("sdll151 free layer", SOURCE, f"mode {n + 1} frequency (Hz)",
                         float(r.reference_hz[n]), float(r.ours_hz[n]), FREQUENCY_TOLERANCE))
        out.append(Check("sdll151 free layer", SOURCE, f"mode {n + 1} damping ratio",
                         float(r.reference_damping[n]), float(r.ours_damping[n]),
                         DAMPING_TOLERANCES[n]))
    return out
