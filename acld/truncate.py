"""Stage: reduce (state space). Complex modal decoupling and truncation, paper section 3.2.

Input: a :class:`~acld.statespace.StateSpaceModel`. Output: :class:`ReducedModel`, the
lowest ``k`` oscillatory modes in real modal coordinates (Eq. 31-33, corrected as in
NOTES.md). For a mode with eigenvalue ``sigma + i omega_d`` and complex modal coordinate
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
    For the paper's beams one such mode (about 160 Hz) carries some 30% of the static
    voltage-to-tip gain, which a constant ``D`` cannot follow across the band. A creep
    state is always the mode's tip displacement (divided by ``d_ref`` under "reference").

In a truncated model the displacement rows of ``B`` no longer sum to zero, so under a
constant force the velocity output is not exactly zero (for the paper's beams under 1% of
``omega_1`` times the deflection); with the input off, ``z1' = z2`` holds exactly.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg as sla

from .errors import ModelError, NumericalError
from .modal import REAL_TOLERANCE, oscillatory_indices
from .models import ReducedModel, StateSpaceModel

NORMALISATIONS = ("reference", "unit")
#: Reference tip displacement (m) and voltage (V) of the "reference" normalisation.
REFERENCE_DISPLACEMENT_M = 1e-3
REFERENCE_VOLTAGE_V = 100.0


def _state_names(k: int) -> tuple:
    names = []
    for mode in range(1, k + 1):
        names += [f"mode {mode} displacement", f"mode {mode} velocity"]
    return tuple(names)


def modal_truncation(model: StateSpaceModel, n_modes: int = 4,
                     normalisation: str = "reference", static_correction: bool = False,
                     creep_modes: bool = False, dc_gain: np.ndarray | None = None,
                     reference_displacement: float = REFERENCE_DISPLACEMENT_M,
                     reference_voltage: float = REFERENCE_VOLTAGE_V) -> ReducedModel:
    """Decouple ``model`` into complex modes and keep the lowest ``n_modes`` pairs.

    Parameters
    ----------
    model : StateSpaceModel
        Outputs must be tip displacement then tip velocity.
    n_modes : int
        Oscillatory modes to keep.
    normalisation : {"reference", "unit"}
        See the module docstring.
    static_correction : bool
        Put the quasi-static (residual flexibility) contribution of the truncated modes in
        ``D`` so that the DC gain equals the full model's.
    dc_gain : numpy.ndarray, optional
        The DC gain (outputs x inputs) that ``static_correction`` matches; default the
        DC gain of ``model`` itself. Pass the full GHM model's to correct the
        condensation's static error as well.
    creep_modes : bool
        Also retain the slow creep modes that reach the tip (see the module docstring).
    reference_displacement : float
        ``d_ref`` (m) of the "reference" normalisation.
    reference_voltage : float
        ``V_ref`` (V) of the "reference" normalisation.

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
    if normalisation not in NORMALISATIONS:
        raise ModelError(f"normalisation: unknown {normalisation!r} "
                         f"(choose from {', '.join(NORMALISATIONS)})")
    if isinstance(n_modes, bool) or not isinstance(n_modes, (int, np.integer)) or n_modes < 1:
        raise ModelError(f"modes: must be a positive integer, got {n_modes!r}")
    for name, value in (("reference_displacement", reference_displacement),
                        ("reference_voltage", reference_voltage)):
        if not value > 0:
            raise ModelError(f"{name}: must be positive, got {value!r}")
    lam, vectors = sla.eig(model.a)
    osc = oscillatory_indices(lam)
    if n_modes > osc.size:
        raise ModelError(f"modes: {n_modes} requested but the model has only {osc.size} "
                         f"oscillatory modes")
    condition = np.linalg.cond(vectors)
    if not np.isfinite(condition) or condition > 1e12:
        raise NumericalError(f"truncation: eigenvector matrix is nearly singular "
                             f"(condition number {condition:.2e}); the modes are not "
                             f"separable")
    left = np.linalg.inv(vectors)  # rows: left eigenvectors with W V = I
    keep = osc[:n_modes]
    creep = _slow_creep_modes(model, lam, vectors, left, np.abs(lam[keep[-1]])) \
        if creep_modes else np.zeros(0, dtype=int)
    n_in = model.b.shape[1]
    size = 2 * n_modes + creep.size
    a = np.zeros((size, size))
    b = np.zeros((size, n_in))
    c = np.zeros((model.c.shape[0], size))
    modal_filter = np.zeros((size, model.a.shape[0]))
    scale = np.ones(size)
    for j, index in enumerate(keep):
        mu = lam[index]
        sigma, omega = mu.real, mu.imag
        phi, psi = vectors[:, index], left[index]
        if normalisation == "reference":
            tip = model.c[0] @ phi
            if abs(tip) <= 1e-12 * np.max(np.abs(model.c[0])) * np.max(np.abs(phi)):
                raise NumericalError(f"truncation: mode {j + 1} ({omega / 2 / np.pi:.2f} Hz) "
                                     f"has no tip displacement (|C phi| = {abs(tip):.2e}); "
                                     f"use normalisation='unit'")
            factor = (-0.5j / omega) / tip  # then C_tip phi = -i / (2 omega): z1 = tip disp
            scale[2 * j:2 * j + 2] = [reference_displacement, abs(mu) * reference_displacement]
        else:
            big = phi[np.argmax(np.abs(phi))]
            factor = np.conj(big) / abs(big) / np.linalg.norm(phi)
        phi, psi = phi * factor, psi / factor
        row = psi @ model.b
        col = model.c @ phi
        a[2 * j:2 * j + 2, 2 * j:2 * j + 2] = [[0.0, 1.0], [-abs(mu) ** 2, 2 * sigma]]
        b[2 * j] = row.imag / omega
        b[2 * j + 1] = row.real + sigma / omega * row.imag
        modal_filter[2 * j] = psi.imag / omega
        modal_filter[2 * j + 1] = psi.real + sigma / omega * psi.imag
        c[:, 2 * j] = 2 * (-sigma * col.real - omega * col.imag)
        c[:, 2 * j + 1] = 2 * col.real
    for j, index in enumerate(creep, start=2 * n_modes):
        phi, psi = vectors[:, index].real, left[index].real
        tip = model.c[0] @ phi
        factor = 1.0 / tip  # the state is the mode's tip displacement (m)
        a[j, j] = lam[index].real
        b[j] = (psi / factor) @ model.b
        modal_filter[j] = psi / factor
        c[:, j] = model.c @ (phi * factor)
        if normalisation == "reference":
            scale[j] = reference_displacement
    # Scaled states x_hat = S^-1 z: A_hat = S^-1 A S, B_hat = S^-1 B, C_hat = C S.
    a = a * scale[None, :] / scale[:, None]
    b = b / scale[:, None]
    modal_filter = modal_filter / scale[:, None]
    c = c * scale[None, :]
    d = np.array(model.d, dtype=float, copy=True)
    if static_correction:
        full_dc = model.dc_gain() if dc_gain is None else np.asarray(dc_gain, dtype=float)
        reduced_dc = d - c @ np.linalg.solve(a, b)
        d[0] += (full_dc - reduced_dc)[0]  # displacement only: a velocity has no DC gain
    mag = np.abs(lam[keep])
    return ReducedModel(
        a=a, b=b, c=c, d=d, eigenvalues=lam[keep], frequencies_hz=mag / (2 * np.pi),
        damping_ratios=-lam[keep].real / mag, state_scale=scale,
        voltage_scale=reference_voltage if normalisation == "reference" else 1.0,
        normalisation=normalisation, static_correction=bool(static_correction),
        input_names=tuple(model.input_names), output_names=tuple(model.output_names),
        state_names=_state_names(n_modes) + tuple(f"creep {lam[i].real:.4g}/s displacement"
                                                  for i in creep),
        reference_displacement=(reference_displacement if normalisation == "reference"
                                else 1.0),
        modal_filter=modal_filter)


def _slow_creep_modes(model, lam, vectors, left, cutoff) -> np.ndarray:
    """Real modes slower than ``cutoff`` whose DC share of the tip displacement is >= 0.1%."""
    real = np.flatnonzero(np.abs(lam.imag) <= REAL_TOLERANCE * np.abs(lam))
    real = real[np.abs(lam[real]) < cutoff]
    dc = np.abs(model.dc_gain()[0])
    share = np.array([np.max(np.abs((model.c[0] @ vectors[:, i]) * (left[i] @ model.b)
                                    / lam[i]) / np.maximum(dc, 1e-300)) for i in real])
    chosen = real[share >= 1e-3] if real.size else real
    return chosen[np.argsort(-lam[chosen].real, kind="stable")]
