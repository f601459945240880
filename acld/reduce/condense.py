"""Stage: reduce (physical space). Iterative dynamic condensation, paper Eqs. (23)-(28).

Input: a :class:`~acld.model.ghm.GHMModel`. Output: :class:`CondensedModel`, the physical
coordinates only (masters), the GHM dissipation coordinates (slaves) condensed out by
``X_s = R X_m`` with

    R^0     = -K_ss^-1 K_sm                                   (Eq. 25, static / Guyan)
    R^(i+1) = K_ss^-1 [(M_sm + M_ss R^i) (M_R^i)^-1 K_R^i - K_sm]   (Eq. 26)

and ``M_R, D_R, K_R, F_R`` of Eq. (28). For the paper's beams ``R`` itself never settles
(the slave dynamics near ``omega = 1e4 rad/s`` lie below the highest master modes; see
docs/paper-notes.md), so convergence is judged on what the condensation is for: the retained modes'
frequencies and damping ratios, against the full GHM model.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from acld.checks import integer, number
from acld.errors import ModelError, NumericalError
from acld.model.ghm import GHMModel
from acld.model.viscoelastic import refuse_first_order
from acld.modes.modal import ModalResult, modal_analysis


#: Defaults of :func:`condense_dissipation_coordinates` (and of the CLI).
DEFAULT_TOLERANCE = 5e-5
DEFAULT_MAX_ITERATIONS = 300
#: Iterations after which the convergence rate is judged, and the window it is judged on.
STAGNATION_START = 8
STAGNATION_WINDOW = 4


@dataclass(frozen=True)
class CondensationStep:
    """Largest relative errors of the retained modes after one iteration.

    Attributes
    ----------
    iteration : int
        Iterations of Eq. (26) done (0: the static start of Eq. 25).
    frequency_error, damping_error : float
        Largest relative error of the retained modes' frequencies and damping ratios
        against the full GHM model.
    r_change : float
        ``||R_i - R_(i-1)|| / ||R_(i-1)||`` (0 at the start).
    """

    iteration: int
    frequency_error: float
    damping_error: float
    r_change: float


@dataclass(frozen=True)
class CondensedModel:
    """``M_R X'' + D_R X' + K_R X = F_cR V + F_dR f`` on the physical DOFs (Eq. 27).

    Attributes
    ----------
    ghm : GHMModel
        The full model it came from.
    mass, damping, stiffness : numpy.ndarray
        ``M_R, D_R, K_R`` (dense, ``n_physical`` square).
    piezo_force : numpy.ndarray, shape (n_physical, n_patches)
        ``F_cR`` per volt.
    transformation : numpy.ndarray
        The final ``R`` (slaves from masters).
    iterations : int
        Iterations of Eq. (26) after the static start.
    history : tuple of CondensationStep
        Errors after each iteration, the Guyan start first.
    modes : ModalResult
        Modes of the condensed model (all of them).
    reference : ModalResult
        The retained modes of the full GHM model it was judged against.
    """

    ghm: GHMModel
    mass: np.ndarray
    damping: np.ndarray
    stiffness: np.ndarray
    piezo_force: np.ndarray
    transformation: np.ndarray
    iterations: int
    history: tuple = field(repr=False)
    modes: ModalResult = field(repr=False)
    reference: ModalResult = field(repr=False)

    @property
    def tip_dof(self) -> int:
        """The tip's transverse DOF (the masters keep the physical numbering)."""
        return self.ghm.tip_dof

    @property
    def frequency_error(self) -> float:
        """Largest relative frequency error of the retained modes against the full model."""
        return self.history[-1].frequency_error

    @property
    def damping_error(self) -> float:
        """Largest relative damping-ratio error of the retained modes."""
        return self.history[-1].damping_error

    @property
    def structural_modes(self) -> ModalResult:
        """The condensed model's modes that are the structure's: those matched to the
        full model's retained modes (:func:`matched`), in their order, with the
        remnants of GHM-internal modes among them as ``internal_eigenvalues`` (where a
        lightly damped layer leaves them oscillatory, they sit between the structural
        ones, and listing modes by position would show them as modes)."""
        pick = matched(self.modes, self.reference)
        lam = self.modes.eigenvalues
        rest = np.setdiff1d(np.arange(lam.size), pick)
        skipped = lam[rest[np.abs(lam[rest]) <= np.abs(lam[pick]).max()]] if pick.size else lam[:0]
        return ModalResult(lam[pick], self.modes.frequencies_hz[pick],
                           self.modes.damping_ratios[pick], self.modes.creep_rates, skipped)

    @property
    def guyan(self) -> CondensationStep:
        """Errors of the static (Guyan) condensation, Eq. (25) alone."""
        return self.history[0]


def _reduced(r, blocks):
    (a_mm, a_ms, a_sm, a_ss) = blocks
    # Eq. (28): A_R = A_mm + R^T A_sm + R^T A_ss R + A_ms R
    return a_mm + r.T @ a_sm + r.T @ a_ss @ r + a_ms @ r


def matched(modes: ModalResult, reference: ModalResult) -> np.ndarray:
    """For each reference mode, the index of the nearest eigenvalue of ``modes``.

    The reference lists structural modes only (GHM-internal ones are skipped,
    :mod:`acld.modes.spectrum`), while a condensed model's eigenvalues may include what is left
    of internal modes: modes are matched by eigenvalue, not by position.

    Parameters
    ----------
    modes, reference : ModalResult
    """
    lam = modes.eigenvalues
    return np.array([int(np.argmin(np.abs(lam - mu))) for mu in reference.eigenvalues],
                    dtype=int)


def _errors(modes: ModalResult, reference: ModalResult) -> tuple[float, float]:
    if modes.eigenvalues.size < reference.eigenvalues.size:
        return np.inf, np.inf
    pick = matched(modes, reference)
    f = np.max(np.abs(modes.frequencies_hz[pick] / reference.frequencies_hz - 1))
    z = np.max(np.abs(modes.damping_ratios[pick] / reference.damping_ratios - 1))
    return float(f), float(z)


def condense_dissipation_coordinates(model: GHMModel, n_modes: int = 4,
                                     tol: float = DEFAULT_TOLERANCE,
                                     max_iterations: int = DEFAULT_MAX_ITERATIONS,
                                     reference: ModalResult | None = None) -> CondensedModel:
    """Condense the GHM dissipation coordinates out of ``model`` (Eqs. 24-28).

    Parameters
    ----------
    model : GHMModel
    n_modes : int
        Retained modes whose accuracy decides convergence.
    tol : float
        Largest relative error allowed in the retained modes' frequencies and damping
        ratios against the full model.
    max_iterations : int
        Iterations of Eq. (26) before giving up.
    reference : ModalResult, optional
        The full model's retained modes, if already computed.

    Returns
    -------
    CondensedModel

    Raises
    ------
    NumericalError
        If ``tol`` is not reached in ``max_iterations``, or as soon as the convergence
        rate shows it will not be (:func:`_check_progress`); the message gives the errors
        of the static start and of the last iterations.
    ModelError
        For invalid arguments.
    """
    tol = number("tol", tol, positive=True)
    max_iterations = integer("max_iterations", max_iterations, minimum=0)
    if model.rigid_body_names:
        # Its dense modal analyses would meet the zero eigenvalues of the rigid-body
        # motions; the modal route removes them (acld.modes.spectrum).
        raise ModelError(f"method: the condensation route needs a beam without rigid-body "
                         f"modes ({model.structure.mesh.config.supports} has "
                         f"{', '.join(model.rigid_body_names)}); use the modal route")
    refuse_first_order(model.structure.viscoelastic, "method: the condensation route",
                       "Eq. (26) iterates on the inverse of their mass block")
    n = model.n_physical
    if reference is None:
        reference = modal_analysis(model.mass, model.damping, model.stiffness)
    reference = reference.first(n_modes)
    m, d, k = (a.toarray() for a in (model.mass, model.damping, model.stiffness))
    split = lambda a: (a[:n, :n], a[:n, n:], a[n:, :n], a[n:, n:])  # noqa: E731
    mb, db, kb = split(m), split(d), split(k)
    force = model.piezo_force
    if model.n_dissipation == 0:
        modes = modal_analysis(m, d, k)
        f_err, z_err = _errors(modes, reference)
        step = CondensationStep(0, f_err, z_err if np.isfinite(z_err) else 0.0, 0.0)
        return CondensedModel(model, m, d, k, force.copy(), np.zeros((0, n)), 0, (step,),
                              modes, reference)

    k_ss, k_sm, m_ss, m_sm = kb[3], kb[2], mb[3], mb[2]
    r = -np.linalg.solve(k_ss, k_sm)  # Eq. (25)
    history, change = [], 0.0
    for iteration in range(max_iterations + 1):
        m_r, d_r, k_r = _reduced(r, mb), _reduced(r, db), _reduced(r, kb)
        modes = modal_analysis(m_r, d_r, k_r)
        f_err, z_err = _errors(modes, reference)
        history.append(CondensationStep(iteration, f_err, z_err, change))
        if max(f_err, z_err) <= tol:
            f_r = force[:n] + r.T @ force[n:]  # Eq. (28)
            return CondensedModel(model, m_r, d_r, k_r, f_r, r, iteration, tuple(history),
                                  modes, reference)
        if iteration == max_iterations:
            break
        _check_progress(history, tol, max_iterations)
        r_next = np.linalg.solve(k_ss, (m_sm + m_ss @ r) @ np.linalg.solve(m_r, k_r) - k_sm)
        change = float(np.linalg.norm(r_next - r) / np.linalg.norm(r))
        r = r_next
    g, last = history[0], history[-1]
    raise NumericalError(
        f"condensation: tolerance {tol:g} not reached in {max_iterations} iterations; "
        f"retained-mode errors (frequency, damping ratio): static start {g.frequency_error:.2e},"
        f" {g.damping_error:.2e}; last {last.frequency_error:.2e}, {last.damping_error:.2e};"
        f" last relative change of R {last.r_change:.2e}")


def _check_progress(history: list, tol: float, max_iterations: int) -> None:
    """Stop early when the error's recent rate cannot reach ``tol`` in the iterations left.

    The rate is the geometric mean factor per iteration over the last
    ``STAGNATION_WINDOW`` iterations. Eq. (26) uses ``M`` and ``K`` only, so on multi-term
    GHM layers and root patches the damping error falls only like ``1/iteration``
    (factor -> 1): hundreds of dense eigen-solves would be spent to fail.
    """
    i = len(history) - 1
    if i < STAGNATION_START:
        return
    err = [max(h.frequency_error, h.damping_error) for h in history]
    now, before = err[-1], err[-1 - STAGNATION_WINDOW]
    if now <= tol:
        return
    rate = (now / before) ** (1.0 / STAGNATION_WINDOW) if before > 0 else 0.0
    # Algebraic convergence: error x iteration roughly constant over the window.
    algebraic = 0.7 < now * i / (before * (i - STAGNATION_WINDOW)) < 1.3
    if algebraic:
        needed = i * (now / tol - 1)
    elif rate < 1.0:
        needed = np.log(tol / now) / np.log(rate)
    else:
        needed = np.inf
    if i + needed <= max_iterations:
        return
    if algebraic:
        how = "falls only like 1/iteration"
    elif rate < 1.0:
        how = f"falls by only a factor {rate:.4f} per iteration"
    else:
        how = f"does not fall (it grows by a factor {rate:.4f} per iteration)"
    reach = (f"tol {tol:g} would need about {needed:.3g} more iterations (limit "
             f"{max_iterations})" if np.isfinite(needed) else f"tol {tol:g} cannot be reached")
    g = history[0]
    raise NumericalError(
        f"condensation: stagnates after {i} iterations: the retained-mode error "
        f"(frequency {history[-1].frequency_error:.2e}, damping ratio "
        f"{history[-1].damping_error:.2e}; static start {g.frequency_error:.2e}, "
        f"{g.damping_error:.2e}) {how}, so {reach}; Eq. (26) iterates on M and K only, "
        f"which converges slowly or not at all on some beams: use the modal reduction "
        f"instead (reduce --method modal; lqr, lqg, tune --reduction modal; modes --model "
        f"full)")
