"""Stage: reduce (state space). Complex modal decoupling and truncation, paper section 3.2.

Input: the modes of the full GHM model (:func:`truncate_modes`, the default route: a
:class:`~acld.modes.spectrum.ModeSet` with eigenvectors, dense or sparse) or any first-order
:class:`~acld.reduce.models.StateSpaceModel` (:func:`modal_truncation`, e.g. the paper's
condensed model). Output: :class:`ReducedModel`, the lowest ``k`` oscillatory modes in
real modal coordinates (Eq. 31-33, corrected as in
docs/paper-notes.md). For a mode with eigenvalue ``sigma + i omega_d`` and complex modal coordinate
``eta``, the real pair is ``z1 = Im(eta)/omega_d``, ``z2 = Re(eta) + (sigma/omega_d)
Im(eta)``, so ``z1' = z2`` and the block is ``[[0, 1], [-|lambda|^2, 2 sigma]]``.

Normalisation (complex eigenvectors have arbitrary scale and phase, and Q means nothing
until it is fixed):

``"reference"`` (default)
    Each eigenvector is scaled so that ``z1`` *is* the mode's contribution to the tip
    displacement (m) and ``z2`` its tip velocity (m/s). The states are then divided by
    reference values, ``z1 / d_ref`` and ``z2 / (|lambda| d_ref)`` with ``d_ref = 1 mm``,
    and the voltage by ``V_ref = 100 V`` (Bryson's rule: a state or input at its reference
    value costs 1), so the paper's weight range ``[0.01, 100]`` is meaningful. The tip
    displacement is ``d_ref * sum(z1_hat)``.
``"unit"``
    Each eigenvector has unit 2-norm with its largest component real and positive;
    states and voltage are not scaled.

State order: ``[z1_1, z2_1, z1_2, z2_2, ...]`` (``Q1..Q8`` for four modes), then any
retained creep states.

Quasi-static corrections (options; the paper truncates only):

``static_correction``
    ``D`` carries the DC contribution of everything truncated (residual flexibility), so
    the DC gain is exact.
``static_correction`` with ``dc_gain``
    Match a given DC gain instead, e.g. the full GHM model's: the iterated condensation
    is accurate at the retained eigenvalues but not exactly at DC.
``creep_modes``
    Also keep, as first-order real states, the GHM creep modes (real eigenvalues) slower
    than the highest retained oscillatory mode that contribute to the tip displacement.
    For the paper's beams one such mode (155-163 Hz) carries a large share of the static
    voltage-to-tip gain, which a constant ``D`` cannot follow across the band. A creep
    state is always the mode's tip displacement (divided by ``d_ref`` under "reference").

In a truncated model the displacement rows of ``B`` no longer sum to zero, so under a
constant force the velocity output is not exactly zero (for the paper's beams under 1% of
``omega_1`` times the deflection); with the input off, ``z1' = z2`` holds exactly.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

from acld.checks import integer, number, one_of
from acld.errors import NumericalError
from acld.modes.modal import REAL_TOLERANCE, oscillatory_indices
from acld.reduce.models import TIP_DISPLACEMENT, ReducedModel, StateSpaceModel
from acld.reduce.outputs import output_unit

NORMALISATIONS = ("reference", "unit")
#: Reference tip displacement (m) and voltage (V) of the "reference" normalisation.
REFERENCE_DISPLACEMENT_M = 1e-3
REFERENCE_VOLTAGE_V = 100.0
#: A creep mode is kept when its DC share of the tip displacement is at least this.
CREEP_SHARE = 1e-3


@dataclass(frozen=True)
class ModalData:
    """Per retained mode, the complex quantities the real modal model is built from.

    For right eigenvector ``v`` and left ``w`` (``w v = 1``) of the first-order system.

    Attributes
    ----------
    eigenvalues : numpy.ndarray of complex, shape (k,)
    rows : numpy.ndarray, shape (k, n_inputs)
        ``w B``.
    cols : numpy.ndarray, shape (n_outputs, k)
        ``C v``.
    filters : numpy.ndarray, shape (k, n_source_states)
        ``w`` in the source's state coordinates.
    unit : numpy.ndarray, shape (k,)
        The factor giving ``v`` unit norm with its largest entry real and positive.
    creep_eigenvalues, creep_rows, creep_cols, creep_filters : numpy.ndarray
        The same for the retained real (creep) modes, real-valued.
    """

    eigenvalues: np.ndarray
    rows: np.ndarray
    cols: np.ndarray
    filters: np.ndarray
    unit: np.ndarray
    creep_eigenvalues: np.ndarray
    creep_rows: np.ndarray
    creep_cols: np.ndarray
    creep_filters: np.ndarray


def _state_names(k: int) -> tuple:
    names = []
    for mode in range(1, k + 1):
        names += [f"mode {mode} displacement", f"mode {mode} velocity"]
    return tuple(names)


def _unit_factor(vector: np.ndarray) -> complex:
    big = vector[np.argmax(np.abs(vector))]
    return np.conj(big) / abs(big) / np.linalg.norm(vector)


def _check_options(n_modes, normalisation, reference_displacement, reference_voltage):
    one_of("normalisation", normalisation, NORMALISATIONS)
    integer("modes", n_modes, minimum=1)
    number("reference_displacement", reference_displacement, positive=True)
    number("reference_voltage", reference_voltage, positive=True)


def modal_truncation(model: StateSpaceModel, n_modes: int = 4,
                     normalisation: str = "reference", static_correction: bool = False,
                     creep_modes: bool = False, dc_gain: np.ndarray | None = None,
                     reference_displacement: float = REFERENCE_DISPLACEMENT_M,
                     reference_voltage: float = REFERENCE_VOLTAGE_V,
                     targets: np.ndarray | None = None,
                     static_rows=None) -> ReducedModel:
    """Decouple a first-order ``model`` into complex modes and keep the lowest pairs.

    Parameters
    ----------
    model : StateSpaceModel
        Its first two outputs must be the tip displacement then the tip velocity (the
        reference normalisation and the creep share read them); any others follow
        (:meth:`acld.reduce.outputs.OutputSet.with_tip`).
    n_modes : int
        Oscillatory modes to keep.
    normalisation : {"reference", "unit"}
        See the module docstring.
    static_correction : bool
        Put the quasi-static (residual flexibility) contribution of the truncated modes in
        ``D`` so that the DC gain equals the full model's.
    creep_modes : bool
        Also retain the slow creep modes that reach the tip (see the module docstring).
    dc_gain : numpy.ndarray, optional
        The DC gain (outputs x inputs) that ``static_correction`` matches; default the
        DC gain of ``model`` itself. Pass the full GHM model's to correct the
        condensation's static error as well.
    reference_displacement : float
        ``d_ref`` (m) of the "reference" normalisation.
    reference_voltage : float
        ``V_ref`` (V) of the "reference" normalisation.
    targets : numpy.ndarray of complex, optional
        Keep the modes nearest these eigenvalues (e.g. the full model's structural modes,
        so that a condensed model's remnants of GHM-internal modes are not retained)
        instead of the lowest ``n_modes``.
    static_rows : array_like of bool or int, optional
        Outputs whose ``D`` the static correction sets (those with a static gain, e.g.
        :attr:`acld.reduce.outputs.OutputSet.displacement_like`); default the tip
        displacement only.

    Returns
    -------
    ReducedModel

    Raises
    ------
    ModelError
        For a bad argument or more modes than the model has.
    NumericalError
        If a retained mode has no tip displacement (the "reference" normalisation is then
        undefined) or the eigenvectors are numerically dependent.
    """
    _check_options(n_modes, normalisation, reference_displacement, reference_voltage)
    lam, vectors = sla.eig(model.a)
    osc = oscillatory_indices(lam)
    if n_modes > osc.size:
        from acld.errors import ModelError

        raise ModelError(f"modes: {n_modes} requested but the model has only {osc.size} "
                         f"oscillatory modes")
    condition = np.linalg.cond(vectors)
    if not np.isfinite(condition) or condition > 1e12:
        raise NumericalError(f"truncation: eigenvector matrix is nearly singular "
                             f"(condition number {condition:.2e}); the modes are not "
                             f"separable")
    left = np.linalg.inv(vectors)  # rows: left eigenvectors with W V = I
    keep = osc[:n_modes]
    if targets is not None:
        targets = np.asarray(targets)[:n_modes]
        keep = np.array([osc[int(np.argmin(np.abs(lam[osc] - mu)))] for mu in targets])
        keep = keep[np.argsort(np.abs(lam[keep]), kind="stable")]
    dc = model.dc_gain() if (static_correction or creep_modes) else None
    creep = (_slow_creep(lam, vectors.T, left, model.b, model.c, dc,
                         np.abs(lam[keep[-1]])) if creep_modes else np.zeros(0, dtype=int))
    data = ModalData(
        eigenvalues=lam[keep], rows=left[keep] @ model.b, cols=model.c @ vectors[:, keep],
        filters=left[keep], unit=np.array([_unit_factor(vectors[:, i]) for i in keep]),
        creep_eigenvalues=lam[creep].real, creep_rows=(left[creep] @ model.b).real,
        creep_cols=(model.c @ vectors[:, creep]).real, creep_filters=left[creep].real)
    target = dc if dc_gain is None else np.asarray(dc_gain, dtype=float)
    return assemble_modal_model(data, model.d, model.input_names, model.output_names,
                                normalisation, static_correction, target,
                                reference_displacement, reference_voltage,
                                static_rows=static_rows, output_units=model.output_units)


def truncate_modes(model, modes, n_modes: int = 4, normalisation: str = "reference",
                   static_correction: bool = False, creep_modes: bool = False,
                   reference_displacement: float = REFERENCE_DISPLACEMENT_M,
                   reference_voltage: float = REFERENCE_VOLTAGE_V,
                   outputs=None) -> ReducedModel:
    """The reduced model from the full GHM model's own modes (no state matrix formed).

    With the state ``Y = [X'; X]`` of :func:`acld.reduce.statespace.full_state_space`, a mode
    ``(l, phi)`` normalised ``phi^T (2 l M + D) phi = 1`` has the right eigenvector
    ``[l phi; phi]`` and the left eigenvector ``[phi^T M, -phi^T K / l]`` (symmetric
    matrices, :mod:`acld.modes.spectrum`), so ``w B = phi^T F`` and ``C v`` is the tip entry of
    ``phi`` (displacement) and of ``l phi`` (velocity). The retained modes are exactly the
    full model's; the static correction uses one sparse solve ``K x = F``.

    Parameters
    ----------
    model : GHMModel
        The full model (its inputs: each patch's voltage, then a tip force).
    modes : ModeSet
        Its modes (:func:`acld.modes.spectrum.lowest_modes`), at least ``n_modes``.
    n_modes : int
    normalisation : {"reference", "unit"}
    static_correction : bool
        ``D`` matches the full model's DC gain of the tip displacement.
    creep_modes : bool
        Also retain the computed creep modes slower than the highest retained mode that
        carry at least ``CREEP_SHARE`` of the static tip displacement of an input.
    reference_displacement, reference_voltage : float
        ``d_ref`` (m) and ``V_ref`` (V) of the "reference" normalisation.
    outputs : str or sequence of str or OutputSet, optional
        The reduced model's outputs (:mod:`acld.reduce.outputs`); default the tip
        displacement and velocity. The static correction sets ``D`` of every output
        with a static gain (displacements, strains, charges).

    Returns
    -------
    ReducedModel
        With ``modal_filter`` in the coordinates ``Y = [X'; X]`` of the full model
        (``[X_s'; X]`` with first-order coordinates, :func:`acld.modes.modal.state_matrix`).
    """
    from acld.reduce.models import input_names
    from acld.reduce.outputs import build_outputs, select

    _check_options(n_modes, normalisation, reference_displacement, reference_voltage)
    modes = modes.first(n_modes)
    forces = full_model_inputs(model)
    user = build_outputs(outputs, model.structure)
    wanted = user.with_tip()
    m, k = model.mass, model.stiffness
    # First-order coordinates (no mass, acld.model.viscoelastic) have no velocity state:
    # the left eigenvector on Y = [X_s'; X] is [(M phi)_s, -(K phi) / l].
    second = np.setdiff1d(np.arange(model.n_total), model.first_order)

    def quantities(lam, phi):
        rows = phi.T @ forces
        cols = wanted.modal_columns(phi, lam)
        filters = np.hstack([(m @ phi)[second].T, -(k @ phi).T / lam[:, None]])
        return rows, cols, filters

    lam = modes.eigenvalues
    rows, cols, filters = quantities(lam, modes.vectors)
    unit = np.array([_unit_factor(np.concatenate([l * v, v]))
                     for l, v in zip(lam, modes.vectors.T)])
    dc = (static_output_gain(model, forces, wanted) if (static_correction or creep_modes)
          else None)
    c_lam, c_rows, c_cols, c_filters = (np.zeros(0), np.zeros((0, forces.shape[1])),
                                        np.zeros((len(wanted.outputs), 0)),
                                        np.zeros((0, second.size + model.n_total)))
    if creep_modes and modes.creep_eigenvalues.size:
        c_lam = modes.creep_eigenvalues.astype(complex)
        c_rows, c_cols, c_filters = quantities(c_lam, modes.creep_vectors)
        chosen = _slow_creep(c_lam, None, None, None, None, dc, np.abs(lam[-1]),
                             rows=c_rows, cols=c_cols)
        # A real mode's normalised vector may be imaginary: scale its products real.
        c_lam, c_rows, c_cols, c_filters = (c_lam[chosen].real, c_rows[chosen],
                                            c_cols[:, chosen], c_filters[chosen])
        tip_part = c_cols[0]
        c_rows = (c_rows * tip_part[:, None]).real
        c_filters = (c_filters * tip_part[:, None]).real
        c_cols = (c_cols / tip_part[None, :]).real
    data = ModalData(eigenvalues=lam, rows=rows, cols=cols, filters=filters, unit=unit,
                     creep_eigenvalues=c_lam, creep_rows=c_rows, creep_cols=c_cols,
                     creep_filters=c_filters)
    reduced = assemble_modal_model(data, np.zeros((len(wanted.outputs), forces.shape[1])),
                                   input_names(forces.shape[1] - 1,
                                               model.structure.mesh.config.voltage_patches),
                                   wanted.names, normalisation, static_correction, dc,
                                   reference_displacement, reference_voltage,
                                   static_rows=wanted.displacement_like,
                                   output_units=wanted.units)
    return select(reduced, range(2, len(wanted.outputs)), user)


def full_model_inputs(model) -> np.ndarray:
    """``F`` of the full model: each patch's piezo force per volt, then a unit tip force.

    Parameters
    ----------
    model : GHMModel
    """
    forces = np.zeros((model.n_total, model.piezo_force.shape[1] + 1))
    forces[:, :-1] = model.piezo_force
    forces[model.tip_dof, -1] = 1.0
    return forces


def static_output_gain(model, forces: np.ndarray, outputs) -> np.ndarray:
    """DC gain (outputs x inputs) of the full model for any outputs: ``C_X K^-1 F``
    (velocities 0). One sparse LU of ``K``; the flexible response where the beam has
    rigid-body modes (as :func:`static_tip_gain`).

    Parameters
    ----------
    model : GHMModel
    forces : numpy.ndarray
        ``F`` (:func:`full_model_inputs`).
    outputs : acld.reduce.outputs.OutputSet
    """
    from acld.model.supports import flexible_solve

    rigid = getattr(model, "rigid_vectors", np.zeros((model.stiffness.shape[0], 0)))
    x = flexible_solve(model.stiffness, model.mass, rigid, np.asarray(forces, dtype=float))
    return outputs.rows(0, model.n_total) @ x


def static_tip_gain(model, forces: np.ndarray) -> np.ndarray:
    """DC gain (outputs x inputs) of the full model: tip displacement of ``K^-1 F``, and
    zero velocity. One sparse LU of ``K``. A beam with rigid-body modes has no static
    response to a load that accelerates it; its flexible (inertia-relief) response is
    taken instead (:func:`acld.model.supports.flexible_solve`), the DC gain of the
    flexible modes the reduced model holds.

    Parameters
    ----------
    model : GHMModel
    forces : numpy.ndarray
        ``F`` (:func:`full_model_inputs`).
    """
    from acld.model.supports import flexible_solve

    rigid = getattr(model, "rigid_vectors", np.zeros((model.stiffness.shape[0], 0)))
    x = flexible_solve(model.stiffness, model.mass, rigid, forces)
    return np.vstack([x[model.tip_dof], np.zeros(forces.shape[1])])


def _slow_creep(lam, right_rows, left, b, c, dc, cutoff, rows=None, cols=None) -> np.ndarray:
    """Real modes slower than ``cutoff`` whose DC share of the tip displacement is at least
    ``CREEP_SHARE`` for some input, slowest first."""
    lam = np.asarray(lam)
    real = np.flatnonzero(np.abs(lam.imag) <= REAL_TOLERANCE * np.abs(lam))
    real = real[np.abs(lam[real]) < cutoff]
    if real.size == 0:
        return real
    if rows is None:
        rows = left[real] @ b
        cols = c @ right_rows[real].T
    else:
        rows, cols = rows[real], cols[:, real]
    scale = np.maximum(np.abs(dc[TIP_DISPLACEMENT]), 1e-300)
    share = np.max(np.abs(cols[TIP_DISPLACEMENT][:, None] * rows / lam[real, None]) / scale,
                   axis=1)
    chosen = real[share >= CREEP_SHARE]
    return chosen[np.argsort(-lam[chosen].real, kind="stable")]


def assemble_modal_model(data: ModalData, d_matrix, input_names, output_names,
                         normalisation, static_correction, dc_gain,
                         reference_displacement, reference_voltage, static_rows=None,
                         output_units=None) -> ReducedModel:
    """The real modal model of Eqs. (31)-(33) from per-mode complex quantities.

    Parameters
    ----------
    data : ModalData
    d_matrix : numpy.ndarray
        ``D`` of the source model.
    input_names, output_names : tuple of str
    normalisation : {"reference", "unit"}
    static_correction : bool
    dc_gain : numpy.ndarray or None
        The DC gain the static correction matches.
    reference_displacement, reference_voltage : float
    static_rows : array_like of bool or int, optional
        Outputs whose ``D`` the static correction sets; default the tip displacement.
    output_units : tuple of str, optional
        Default: read from the names' parentheses.

    Returns
    -------
    ReducedModel
    """
    a, b, c, filters, scale = _modal_blocks(data, normalisation, reference_displacement)
    d = np.array(d_matrix, dtype=float, copy=True)
    if static_correction:
        reduced_dc = d - c @ np.linalg.solve(a, b)
        rows = [TIP_DISPLACEMENT] if static_rows is None else np.asarray(static_rows)
        d[rows] += (np.asarray(dc_gain) - reduced_dc)[rows]
    k = data.eigenvalues.size
    lam = data.eigenvalues
    mag = np.abs(lam)
    return ReducedModel(
        a=a, b=b, c=c, d=d, eigenvalues=lam, frequencies_hz=mag / (2 * np.pi),
        damping_ratios=-lam.real / mag, state_scale=scale,
        voltage_scale=reference_voltage if normalisation == "reference" else 1.0,
        normalisation=normalisation, static_correction=bool(static_correction),
        input_names=tuple(input_names), output_names=tuple(output_names),
        output_units=(tuple(output_units) if output_units is not None
                      else tuple(output_unit(n) for n in output_names)),
        state_names=_state_names(k) + tuple(f"creep {r:.4g}/s displacement"
                                            for r in data.creep_eigenvalues),
        reference_displacement=(reference_displacement if normalisation == "reference"
                                else 1.0),
        modal_filter=filters)


def _modal_blocks(data: ModalData, normalisation, reference_displacement):
    """``A, B, C``, the modal filter and the state scale of the real modal model.

    Each complex pair gives a 2x2 block of Eq. (31) (displacement and velocity of the
    mode), each real creep eigenvalue one state; the states are then scaled by
    ``S = diag(scale)``: ``A_hat = S^-1 A S``, ``B_hat = S^-1 B``, ``C_hat = C S``.
    """
    k = data.eigenvalues.size
    n_creep = data.creep_eigenvalues.size
    size = 2 * k + n_creep
    a = np.zeros((size, size))
    b = np.zeros((size, data.rows.shape[1]))
    c = np.zeros((data.cols.shape[0], size))
    filters = np.zeros((size, data.filters.shape[1]))
    scale = np.ones(size)
    for j, mu in enumerate(data.eigenvalues):
        sigma, omega = mu.real, mu.imag
        col, row, psi = data.cols[:, j], data.rows[j], data.filters[j]
        if normalisation == "reference":
            factor = _reference_factor(data, j, col, omega)
            scale[2 * j:2 * j + 2] = [reference_displacement, abs(mu) * reference_displacement]
        else:
            factor = data.unit[j]
        col, row, psi = col * factor, row / factor, psi / factor
        a[2 * j:2 * j + 2, 2 * j:2 * j + 2] = [[0.0, 1.0], [-abs(mu) ** 2, 2 * sigma]]
        b[2 * j] = row.imag / omega
        b[2 * j + 1] = row.real + sigma / omega * row.imag
        c[:, 2 * j] = 2 * (-sigma * col.real - omega * col.imag)
        c[:, 2 * j + 1] = 2 * col.real
        filters[2 * j] = psi.imag / omega
        filters[2 * j + 1] = psi.real + sigma / omega * psi.imag
    for i in range(n_creep):
        j = 2 * k + i
        tip = data.creep_cols[TIP_DISPLACEMENT, i]
        a[j, j] = data.creep_eigenvalues[i]
        b[j] = data.creep_rows[i] * tip  # the state is the mode's tip displacement (m)
        c[:, j] = data.creep_cols[:, i] / tip
        filters[j] = data.creep_filters[i] * tip
        if normalisation == "reference":
            scale[j] = reference_displacement
    a = a * scale[None, :] / scale[:, None]
    return a, b / scale[:, None], c * scale[None, :], filters / scale[:, None], scale


def _reference_factor(data: ModalData, j: int, col, omega: float) -> complex:
    """The factor that makes mode ``j``'s first state its tip displacement (m)."""
    tip = col[TIP_DISPLACEMENT]
    if abs(tip) <= 1e-12 * max(np.max(np.abs(data.cols[TIP_DISPLACEMENT])), 1e-300):
        raise NumericalError(f"truncation: mode {j + 1} ({omega / 2 / np.pi:.2f} Hz) "
                             f"has no tip displacement (|C phi| = {abs(tip):.2e}); "
                             f"use normalisation='unit'")
    return (-0.5j / omega) / tip  # then C_tip phi = -i / (2 omega): z1 = tip disp
