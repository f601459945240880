"""Controllability and observability of a truncated modal model (paper section 3.2).

The paper's criteria for decoupled modal systems: the eigenvalues are distinct, every
mode's rows of ``B`` (voltage columns) are non-zero (controllable) and its columns of
``C`` are non-zero (observable). As a quantitative measure, the diagonal of the
controllability Gramian ``A W + W A^T + B B^T = 0`` per mode.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

from acld.errors import ModelError, NumericalError
from acld.reduce.models import ReducedModel

#: A mode whose input (output) norm is below this fraction of the largest is lost.
LOSS_TOLERANCE = 1e-8


@dataclass(frozen=True)
class ModalControllability:
    """Per retained oscillatory mode.

    Attributes
    ----------
    distinct : bool
        Eigenvalues pairwise distinct (relative separation above 1e-9).
    input_norms, output_norms : numpy.ndarray
        Norm of each mode's rows of ``B`` (voltages) and columns of ``C``.
    gramian : numpy.ndarray
        Sum of each mode's two diagonal entries of the controllability Gramian (NaN
        where the open loop is not asymptotically stable, e.g. a beam without VEM).
    uncontrollable, unobservable : tuple of int
        Mode numbers (1-based).
    """

    distinct: bool
    input_norms: np.ndarray
    output_norms: np.ndarray
    gramian: np.ndarray
    uncontrollable: tuple
    unobservable: tuple

    @property
    def ok(self) -> bool:
        """Distinct eigenvalues and every mode controllable and observable."""
        return self.distinct and not self.uncontrollable and not self.unobservable


def check_controllability(model: ReducedModel) -> ModalControllability:
    """Apply the section 3.2 criteria to the oscillatory modes of ``model``.

    Parameters
    ----------
    model : ReducedModel

    Returns
    -------
    ModalControllability
    """
    k = model.n_modes
    b = model.control_input_matrix()
    lam = model.eigenvalues
    gaps = np.abs(lam[:, None] - lam[None, :]) / np.abs(lam)[:, None]
    distinct = bool(np.all(gaps[~np.eye(k, dtype=bool)] > 1e-9)) if k > 1 else True
    inputs = np.array([np.linalg.norm(b[2 * j:2 * j + 2]) for j in range(k)])
    outputs = np.array([np.linalg.norm(model.c[:, 2 * j:2 * j + 2]) for j in range(k)])
    uncontrollable = tuple(int(j + 1) for j in np.flatnonzero(
        inputs <= LOSS_TOLERANCE * max(inputs.max(), 1e-300)))
    unobservable = tuple(int(j + 1) for j in np.flatnonzero(
        outputs <= LOSS_TOLERANCE * max(outputs.max(), 1e-300)))
    if np.linalg.eigvals(model.a).real.max() < 0:
        diag = np.diag(sla.solve_continuous_lyapunov(model.a, -b @ b.T))
        per_mode = np.array([diag[2 * j] + diag[2 * j + 1] for j in range(k)])
    else:  # undamped (no VEM): the infinite-horizon Gramian does not exist
        per_mode = np.full(k, np.nan)
    return ModalControllability(distinct, inputs, outputs, per_mode, uncontrollable,
                                unobservable)


def require_controllable(model: ReducedModel,
                         stabilisable_ok: bool = False) -> ModalControllability:
    """:func:`check_controllability`, raising if a retained mode is lost.

    Parameters
    ----------
    model : ReducedModel
    stabilisable_ok : bool
        Accept uncontrollable modes that are damped (an LQR needs only stabilisability),
        e.g. GHM-internal modes kept on request; an undamped uncontrollable mode is
        still refused. Unobservable modes are accepted then too.

    Raises
    ------
    ModelError
        If the model has no piezo voltage at all (a beam without active patches).
    NumericalError
        Naming the uncontrollable or unobservable modes with their input/output norms.
    """
    if model.n_voltages == 0:
        raise ModelError("controllability: the beam has no patches with a piezo layer, so no "
                         "voltage to control it with (add a [[patches]] table with "
                         "[patches.piezo])")
    report = check_controllability(model)
    if report.ok:
        return report
    if stabilisable_ok and report.distinct and all(
            model.damping_ratios[j - 1] > 0 for j in report.uncontrollable):
        return report
    parts = []
    if not report.distinct:
        parts.append("repeated eigenvalues")
    for name, modes, norms in (("uncontrollable", report.uncontrollable, report.input_norms),
                               ("unobservable", report.unobservable, report.output_norms)):
        for j in modes:
            parts.append(f"mode {j} ({model.frequencies_hz[j - 1]:.2f} Hz) is {name} "
                         f"(norm {norms[j - 1]:.2e} vs largest {norms.max():.2e})")
    raise NumericalError("controllability: " + "; ".join(parts))
