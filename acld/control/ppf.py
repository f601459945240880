"""Stage: control from the patches' own charge. Positive position feedback (PPF).

Law: each patch's electrode charge ``q_p`` (C, :mod:`acld.reduce.outputs`) drives its own
voltage through one second-order filter per targeted mode, in positive feedback::

    v_p = sum_k g_pk w_k^2 / (s^2 + 2 z_k w_k s + w_k^2) q_p

Why PPF and not integral resonant control: charge sensing with voltage actuation is
collocated, ``G(s) = F^T (s^2 M + s D + K)^-1 F`` with the full GHM model's symmetric
``M, D, K`` and ``D >= 0``, so ``G`` is negative-imaginary (NI), and a PPF filter is
strictly NI with ``K(inf) = 0``. By Lanzon and Petersen (2008) the positive loop is then
stable, for every mode the reduced model truncated, if and only if
``lambda_max(G(0) K(0)) < 1``; ``G(0)`` costs one sparse solve on the full model. On
these beams most of ``G(0)`` is the piezo layer's own axial compliance, far above the
controlled band: the first mode carries only 4e-7 (structure 3) to 6e-5 (structure 1) of
it. That share bounds the coupling any collocated law can use. An integral law (IRC,
integral force feedback) adds damping in proportion to it (about half the pole-zero
gap); a tuned filter acts like a vibration absorber, whose damping grows like its square
root. So PPF damps far more within the same DC budget, and it rolls off at 40 dB/decade
above its band, so it excites no truncated mode.

Design rule (``design_ppf``):

1. Gains. ``K(0) = diag(k_p)`` with ``k_p`` proportional to ``1 / G_pp(0)`` (each patch
   weighted by its own static charge per volt), scaled so that ``lambda_max(G(0) K(0)) =
   1 - margin`` on the worst of the nominal model and its copies with every ``g_inf``
   scaled by ``vem_scales`` (default 0.5 and 2: a softer VEM frees the piezo and raises
   ``G(0)``). Patch ``p``'s ``k_p`` is split equally between the targeted modes. The
   default margin 0.2 leaves ``G(0)`` 25% to err beyond the VEM's range before the static
   loop diverges; 0.5 (the earlier default) lost 1.5x damping at 0.5x or 2x ``g_inf`` on
   4 more of 33 beams (``bench.ppf``).
2. Filters (:mod:`acld.control.ppf_tuning`): one per patch and target mode, placed and
   damped to maximise the worst gain in damping over the nominal and scaled models.

Units: the controller reads the charges in C and writes the voltages in V. Its state is
each filter's voltage and rate over ``w_k`` (V, V), so ``A`` holds ``+-w_k`` and the
closed loop stays well scaled.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sps
import scipy.sparse.linalg as spla

from acld.checks import integer, number
from acld.errors import ModelError, NumericalError

LAW = "ppf"
#: Default NI margin kept: ``lambda_max(G(0) K(0)) = 1 - DEFAULT_MARGIN``.
DEFAULT_MARGIN = 0.2
#: Factors on every ``g_inf`` at which the NI margin is kept too (about 10 degC of a VEM).
DEFAULT_VEM_SCALES = (0.5, 2.0)


@dataclass(frozen=True)
class PPFController:
    """A PPF controller ``xc' = A xc + B y``, ``v = C xc + D y``.

    Attributes
    ----------
    a, b, c, d : numpy.ndarray
        ``(n, n)``, ``(n, P)``, ``(P, n)``, ``(P, P)``. Input ``y``: the patches'
        charges (C); output ``v``: the patch voltages (V); state: per patch and target
        mode, the filter's voltage (V) and its rate divided by the filter frequency (V).
    input_names, input_units : tuple of str
        The sensors (``"charge_1 (C)"``, ...) and ``"C"``.
    output_names, output_units : tuple of str
        The voltages (``"voltage patch 0 (V)"``, ...) and ``"V"``.
    state_names : tuple of str
    metadata : dict
        ``law``, ``target_modes``, ``filter_frequencies_hz``, ``filter_damping_ratios``,
        ``gains_v_per_c``, ``static_gain_c_per_v`` (``G(0)``), ``ni_lambda_max``,
        ``ni_margin`` (``1 - lambda_max``), ``requested_margin``,
        ``ni_margin_at_vem_scales`` (``{"0.5": ..., "1": ..., "2": ...}``),
        ``open_loop_target_damping`` and ``predicted_closed_loop_target_damping`` (on
        the local plants of the design rule), and the reduced model's metadata.
    """

    a: np.ndarray
    b: np.ndarray
    c: np.ndarray
    d: np.ndarray
    input_names: tuple
    input_units: tuple
    output_names: tuple
    output_units: tuple
    state_names: tuple
    metadata: dict = field(default_factory=dict, compare=False)

    @property
    def n_states(self) -> int:
        return self.a.shape[0]

    @property
    def law(self) -> str:
        """``"ppf"``."""
        return LAW

    @property
    def sensors(self) -> tuple:
        """The sensors' spec items, ``("charge_1", "charge_2", ...)``, in input order."""
        from acld.reduce.outputs import output_key

        return tuple(output_key(n) for n in self.input_names)

    @property
    def sensor(self) -> str:
        """The sensors as one spec, e.g. ``"charge_1,charge_2"``."""
        return ",".join(self.sensors)

    def details(self) -> dict:
        """The law's figures for a controller file or ``--json`` (the metadata without
        the reduced model's)."""
        return {k: v for k, v in self.metadata.items() if k != "model"}

    @property
    def static_gain(self) -> np.ndarray:
        """``K(0) = D - C A^-1 B`` (V/C)."""
        return self.d - self.c @ np.linalg.solve(self.a, self.b)


def static_charge_gain(full) -> np.ndarray:
    """``G(0) = Q K^-1 F`` of the full GHM model (C/V), one sparse LU of ``K`` (bordered
    by the rigid-body modes where the beam has any).

    Parameters
    ----------
    full : acld.model.ghm.GHMModel

    Returns
    -------
    numpy.ndarray, shape (P, P)
        Symmetric positive definite (reciprocity: ``Q = F^T``).
    """
    from acld.model.supports import flexible_solve

    # With rigid-body modes the flexible response (the piezo forces are self-equilibrated,
    # R^T F = 0, so the rigid motion is neither driven nor sensed).
    rigid = getattr(full, "rigid_vectors", np.zeros((full.n_total, 0)))
    x = flexible_solve(full.stiffness, full.mass, rigid, np.asarray(full.piezo_force, float))
    return full.structure.piezo_charge @ x[:full.n_physical]


def charge_response(full, omega_rad_s: float) -> np.ndarray:
    """``G(i w) = Q (K - w^2 M + i w D)^-1 F`` of the full GHM model (C/V), one sparse LU.

    Parameters
    ----------
    full : acld.model.ghm.GHMModel
    omega_rad_s : float

    Returns
    -------
    numpy.ndarray of complex, shape (P, P)
    """
    w = float(omega_rad_s)
    pencil = sps.csc_matrix(full.stiffness - w * w * full.mass + 1j * w * full.damping)
    x = spla.splu(pencil).solve(np.asarray(full.piezo_force, dtype=complex))
    return full.structure.piezo_charge @ x[:full.n_physical]


def ni_lambda_max(static_plant, static_controller) -> float:
    """``lambda_max(G(0) K(0))``, the Lanzon-Petersen quantity (real for PSD factors).

    Parameters
    ----------
    static_plant, static_controller : array_like, shape (P, P)
        ``G(0)`` and ``K(0)``.

    Returns
    -------
    float
    """
    lam = np.linalg.eigvals(np.atleast_2d(static_plant) @ np.atleast_2d(static_controller))
    return float(np.max(lam.real))


def scale_vem(config, factor: float):
    """``config`` with every patch's ``g_inf`` times ``factor``
    (:func:`acld.control.verify.scaled_config`).

    Parameters
    ----------
    config : acld.model.config.BeamConfig
    factor : float
        Positive.
    """
    from acld.control.verify import scaled_config

    return scaled_config(config, factor)


def _scaled_models(full, vem_scales) -> dict:
    """``{scale: model}``: the full model and its copies with every ``g_inf`` scaled."""
    from acld.pipeline import build_model

    config = full.structure.mesh.config
    models = {1.0: full}
    for factor in vem_scales:
        models[float(factor)] = build_model(scale_vem(config, factor))
    return models


def _static_gain(factor: float, model) -> np.ndarray:
    """``G(0)`` (C/V), symmetrised and checked positive definite."""
    g = static_charge_gain(model)
    g = 0.5 * (g + g.T)
    if np.min(np.linalg.eigvalsh(g)) <= 0:
        raise NumericalError(f"ppf: G(0) at {factor:g} x g_inf is not positive definite "
                             f"(eigenvalues {np.linalg.eigvalsh(g)} C/V)")
    return g


def _check_sensors(sensors, names) -> None:
    if sensors is None:
        return
    given = tuple(t.strip() for item in ([sensors] if isinstance(sensors, str) else sensors)
                  for t in str(item).split(","))
    own = tuple(names)
    if given not in (("charge",), own):
        raise ModelError(f"sensors: the ppf law reads each patch's own charge (charge, or "
                         f"{','.join(own)}), got {','.join(given)}")


def _charge_names(reduced) -> list[str]:
    """``charge_K`` of each voltage input, in input order (K the patch, from 1)."""
    from acld.reduce.models import voltage_patch

    return [f"charge_{voltage_patch(n) + 1}"
            for n in reduced.input_names[reduced.voltage_columns]]


def _charge_rows(reduced) -> list[int]:
    try:
        return [reduced.output_row(n) for n in _charge_names(reduced)]
    except ModelError:
        raise ModelError("ppf: the reduced model must carry every patch's charge "
                         "(reduce_model(..., outputs='charge'); acld reduce --outputs "
                         "charge)") from None


def filter_state_space(freqs, zetas, gains):
    """State space of the PPF filters, ``v_p = sum_k g_pk w_k^2 / (s^2 + 2 z_k w_k s +
    w_k^2) q_p``.

    Per patch ``p`` and mode ``k`` the states are ``[v_pk, v_pk' / w_k]`` (V), so each
    2x2 block is ``[[0, w], [-w, -2 z w]]`` and ``K(0) = diag(sum_k g_pk)``.

    Parameters
    ----------
    freqs : array_like, shape (K,)
        Filter frequencies ``w_k`` (rad/s).
    zetas : array_like, shape (K,)
        Filter damping ratios ``z_k``.
    gains : numpy.ndarray, shape (P, K)
        ``g_pk`` (V/C).

    Returns
    -------
    tuple of numpy.ndarray
        ``(A, B, C, D)``: input the charges (C), output the voltages (V).
    """
    n_p, n_k = gains.shape
    n = 2 * n_p * n_k
    a, b, c = np.zeros((n, n)), np.zeros((n, n_p)), np.zeros((n_p, n))
    for p in range(n_p):
        for k in range(n_k):
            i = 2 * (p * n_k + k)
            w, z = freqs[k], zetas[k]
            a[i:i + 2, i:i + 2] = [[0.0, w], [-w, -2 * z * w]]
            b[i + 1, p] = gains[p, k] * w
            c[p, i] = 1.0
    return a, b, c, np.zeros((n_p, n_p))


def design_ppf(reduction, target_modes=(1,), margin: float = DEFAULT_MARGIN,
               sensors=None, vem_scales=DEFAULT_VEM_SCALES,
               robust: bool = True) -> PPFController:
    """Positive position feedback from each patch's charge to its own voltage.

    Parameters
    ----------
    reduction : acld.pipeline.Reduction
        From ``reduce_model(config, n_modes, outputs="charge")``: its reduced model must
        carry every patch's charge (``charge_1 .. charge_P``, C), and its full GHM model
        gives ``G(0)``.
    target_modes : sequence of int
        Modes to damp, numbered from 1 among the reduced model's modes (default the
        first).
    margin : float
        NI margin kept, ``1 - lambda_max(G(0) K(0))``, in ``(0, 1)``; 0.2 means the loop
        diverges statically at 1.25 times the gain.
    sensors : sequence of str, optional
        Only each patch's own charge is allowed: ``None``, ``("charge",)`` or
        ``("charge_1", ..., "charge_P")`` (the law is decentralised and collocated).
    vem_scales : sequence of float
        Factors on every patch's ``g_inf`` at which the NI margin must hold too (one
        sparse solve each): the gain is set by the worst of them and the nominal model.
        ``()``: nominal only.
    robust : bool
        Tune the filters for the worst gain in damping over the nominal model and the
        ``vem_scales`` copies (each copy's target modes computed by the sparse route:
        about 0.05 s each at 100 elements); ``False``: the nominal model alone (sharper,
        and detuned when the modulus moves).

    Returns
    -------
    PPFController
        ``xc' = A xc + B y``, ``v = C xc + D y`` (``y`` in C, ``v`` in V); its metadata
        holds the law, filters, ``G(0)`` and the NI margin at every scale. Stable on the
        full GHM model by the NI theorem (module docstring);
        ``acld.control.closedloop.check_output_feedback(reduction, controller)`` confirms
        it from the poles.

    Raises
    ------
    ModelError
        For a bad argument, a model without charge outputs or without patches.
    NumericalError
        If ``G(0)`` is not positive definite (no NI margin can be kept).
    """
    from acld.control.ppf_tuning import tune_filters

    reduced = reduction.reduced
    margin, targets = _check_request(reduced, target_modes, margin, sensors)
    models = _scaled_models(reduction.full, vem_scales)
    statics = {f: _static_gain(f, m) for f, m in models.items()}
    k0 = _ni_gains(statics, margin)
    gains = np.repeat(k0[:, None] / len(targets), len(targets), axis=1)
    freqs, zetas, ctrl, predicted = tune_filters(reduced, models, targets, k0, gains,
                                                 robust=robust and len(models) > 1)
    return _controller(reduction, ctrl, targets, freqs, zetas, gains, statics, margin,
                       predicted, robust and len(models) > 1)


def _check_request(reduced, target_modes, margin, sensors):
    """``(margin, 0-based targets)``, checked; the model must carry every charge."""
    margin = number("margin", margin, minimum=0.0)
    if not 0.0 < margin < 1.0:
        raise ModelError(f"margin: must lie in (0, 1) (got {margin:g})")
    if reduced.n_voltages < 1:
        raise ModelError("ppf: the beam has no patch")
    targets = _targets(target_modes, reduced.n_modes)
    _check_sensors(sensors, _charge_names(reduced))
    _charge_rows(reduced)
    return margin, targets


def _ni_gains(statics: dict, margin: float) -> np.ndarray:
    """Each patch's ``k_p`` (V/C): ``1 / G_pp(0)`` scaled so that ``lambda_max(G(0) K(0))
    = 1 - margin`` on the worst model (a softer VEM frees the piezo, ``G(0)`` grows)."""
    weights = 1.0 / np.diag(statics[1.0])
    return weights * (1.0 - margin) / max(ni_lambda_max(g, np.diag(weights))
                                          for g in statics.values())


def _targets(target_modes, n_modes: int) -> np.ndarray:
    modes = [integer("target_modes", m, minimum=1, maximum=n_modes) for m in
             np.atleast_1d(np.asarray(target_modes, dtype=object)).tolist()]
    if not modes or len(set(modes)) != len(modes):
        raise ModelError(f"target_modes: must be distinct modes in 1..{n_modes} "
                         f"(got {list(target_modes)!r})")
    return np.array(sorted(modes)) - 1




def _controller(reduction, ctrl, targets, freqs, zetas, gains, statics, margin, damping,
                robust):
    reduced = reduction.reduced
    a, b, c, d = ctrl
    n_p = gains.shape[0]
    names = []
    for p in range(n_p):
        for k in targets:
            names += [f"filter patch {p} mode {k + 1} voltage (V)",
                      f"filter patch {p} mode {k + 1} rate / frequency (V)"]
    static = d - c @ np.linalg.solve(a, b)
    g0 = statics[1.0]
    lam_max = ni_lambda_max(g0, static)
    meta = {
        "law": LAW, "target_modes": [int(k) + 1 for k in targets],
        "filter_frequencies_hz": (np.asarray(freqs) / (2 * np.pi)).tolist(),
        "filter_damping_ratios": np.asarray(zetas).tolist(),
        "gains_v_per_c": gains.tolist(), "static_gain_c_per_v": g0.tolist(),
        "ni_lambda_max": lam_max, "ni_margin": 1.0 - lam_max, "requested_margin": margin,
        "tuned_over_vem_scales": bool(robust),
        "ni_margin_at_vem_scales": {f"{f:g}": 1.0 - ni_lambda_max(g, static)
                                    for f, g in statics.items()},
        "open_loop_target_damping": reduced.damping_ratios[targets].tolist(),
        "predicted_closed_loop_target_damping": np.asarray(damping).tolist(),
        "model": dict(reduced.metadata),
    }
    return PPFController(
        a=a, b=b, c=c, d=d,
        input_names=tuple(f"{n} (C)" for n in _charge_names(reduced)),
        input_units=("C",) * n_p,
        output_names=tuple(reduced.input_names[reduced.voltage_columns]),
        output_units=("V",) * n_p, state_names=tuple(names), metadata=meta)
