"""Stage: control from the patches' charge, the PPF filters' tuning (:mod:`acld.control.ppf`).

Near target mode ``k`` the plant is the reduced model's pair of that mode plus the rest of
the full model's charge response at ``|lambda_k|``, ``R_k = G(i |lambda_k|) - G_k(i
|lambda_k|)`` (one sparse complex solve; lossy, as the VEM shears when the piezo
stretches). Its real part closes a nearly static positive loop around each filter that
lowers the filter's frequency by ``sqrt(1 - k_p Re R_k,pp)``. So the filter of mode ``k``
sits at ``w_k = rho_k |lambda_k| / sqrt(1 - k_p Re R_k,pp)`` with damping ``z_k = s_k
sqrt(c_k)``, ``c_k`` mode ``k``'s coupling (its share of ``G_pp(0)`` times ``k_p``, the
largest over the patches).

``rho_k`` and ``s_k`` maximise the *worst* gain in damping over the nominal model and its
copies with every ``g_inf`` scaled (default 0.5 and 2): the gain is the ratio of the
closed-loop damping (the least damped pole within :data:`BAND` of ``|lambda_k|``: the mode
and its filters) to that model's own open-loop damping, each on its own local plant with
every filter in the loop. A filter tuned to the nominal model alone is sharper (its
damping is about the open loop's) and detunes when the modulus moves the mode's damping
by 2x (0.5x to 2x ``g_inf``): on 33 beams 33/24/14 of them kept 1.5x at 1x/0.5x/2x; tuned
for the worst, 33/29/29 (``bench.ppf``, NI margin 0.2).

The search: a grid over ``rho in 1 +- 0.3`` and ``1 +- 3 sqrt(c_k)`` and ``s in [0.1,
10]`` (log), a finer grid around the best point, then a Nelder-Mead polish within ``rho
in [0.5, 2]`` and ``s in [0.1, 10]`` (a filter with no damping would not be strictly NI),
mode by mode. With several targets a second sweep (fine grid and polish) settles the
filters' interaction.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import minimize

from acld.control.ppf import _charge_rows, charge_response, filter_state_space

#: A closed-loop pole counts toward mode ``k`` within this relative distance of ``|lambda_k|``.
BAND = 0.3


def tune_filters(reduced, models: dict, targets, k0, gains, robust: bool = True):
    """The filters of :func:`acld.control.ppf.design_ppf`, tuned (module docstring).

    Parameters
    ----------
    reduced : acld.reduce.models.ReducedModel
        The design model (with every patch's charge).
    models : dict
        ``{vem scale: full GHM model}``, the nominal one under ``1.0``.
    targets : numpy.ndarray of int
        Target modes, 0-based.
    k0 : numpy.ndarray, shape (P,)
        Each patch's static gain ``K(0)`` (V/C).
    gains : numpy.ndarray, shape (P, K)
        ``g_pk`` (V/C).
    robust : bool
        Maximise the worst gain over every model of ``models``; ``False``: the nominal
        model's alone.

    Returns
    -------
    tuple
        ``(freqs, zetas, (A, B, C, D), predicted)``: the filters' frequencies (rad/s) and
        damping ratios, their state space, and each target's closed-loop damping on its
        nominal local plant.
    """
    rows = _charge_rows(reduced)
    b_v, c_q = reduced.b[:, reduced.voltage_columns], reduced.c[rows]
    lam = reduced.eigenvalues[targets]
    nominal = _local_plants(models[1.0], reduced, targets)
    sets = [nominal] + ([_local_plants(m, None, targets) for f, m in models.items()
                         if f != 1.0] if robust else [])
    coupling = _coupling(reduced, c_q, b_v, targets, k0)
    shift = np.array([1.0 / np.sqrt(max(1.0 - float(np.max(k0 * np.diag(p[3]).real)), 1e-6))
                      for p in nominal[0]])

    def ctrl_of(rho, s):
        return filter_state_space(rho * np.abs(lam) * shift, s * np.sqrt(coupling), gains)

    def gain_of(j):  # mode j's worst gain in damping (its own filters mostly set it)
        def gain(rho, s):
            ctrl = ctrl_of(rho, s)
            return min(_local_damping(plants[j], ctrl, mus[j]) / max(opens[j], 1e-12)
                       for plants, mus, opens in sets)
        return gain

    rho, s = np.ones(len(targets)), np.ones(len(targets))
    # Filters of other modes interact through the residual: a second sweep settles them.
    for sweep in range(1 if len(targets) == 1 else 2):
        for j in range(len(targets)):
            rho[j], s[j] = _search(gain_of(j), rho, s, j, np.sqrt(coupling[j]),
                                   coarse=sweep == 0)
    ctrl = ctrl_of(rho, s)
    predicted = [_local_damping(p, ctrl, mu) for p, mu in zip(nominal[0], lam)]
    return rho * np.abs(lam) * shift, s * np.sqrt(coupling), ctrl, predicted


def _own_modes(full, n: int):
    """A (VEM-scaled) full model's lowest ``n`` modes, truncated with the charge outputs.
    The sparse route (shift-invert near the lowest modes) is 10x faster than the dense
    one at 100 elements (0.055 s against 0.6 s) and verified the same way; a model too
    small for it takes the dense route."""
    from acld.errors import AcldError
    from acld.pipeline import model_modes
    from acld.reduce.truncate import truncate_modes

    try:
        modes = model_modes(full, n, method="sparse" if full.n_total > 200 else "auto")
    except AcldError:
        modes = model_modes(full, n)
    return truncate_modes(full, modes, n, outputs="charge")


def _local_plants(full, reduced, targets):
    """``(plants, eigenvalues, open-loop damping)`` of the targets; ``reduced=None``:
    from this (VEM-scaled) full model's own modes (its modes in the same order)."""
    if reduced is None:
        reduced = _own_modes(full, int(max(targets)) + 1)
    rows = _charge_rows(reduced)
    b_v, c_q = reduced.b[:, reduced.voltage_columns], reduced.c[rows]
    lam = reduced.eigenvalues[targets]
    return ([_local_plant(full, reduced, c_q, b_v, k) for k in targets], lam,
            -lam.real / np.abs(lam))



def _local_plant(full, reduced, c_q, b_v, k: int):
    """``(A_k, B_k, C_k, R_k)``: mode ``k``'s pair of the reduced model and the rest of
    the full model's charge response at ``|lambda_k|`` (complex, valid near it)."""
    sl = slice(2 * k, 2 * k + 2)
    a, b, c = reduced.a[sl, sl], b_v[sl], c_q[:, sl]
    w = abs(reduced.eigenvalues[k])
    own = c @ np.linalg.solve(1j * w * np.eye(2) - a, b)
    return a, b, c, charge_response(full, w) - own



def _local_damping(plant, ctrl, mu) -> float:
    """Smallest damping ratio of the poles near ``mu`` (``Im > 0``) of the positive loop
    of a local plant (:func:`_local_plant`) and the filters."""
    a, b, c, residual = plant
    ac, bc, cc, _ = ctrl
    n = a.shape[0]
    # Filled in place: np.block cost a third of the tuning (about 500 loops a design).
    loop = np.empty((n + ac.shape[0],) * 2, dtype=complex)
    loop[:n, :n], loop[:n, n:] = a, b @ cc
    loop[n:, :n], loop[n:, n:] = bc @ c, ac + bc @ residual @ cc
    lam = np.linalg.eigvals(loop)
    near = lam[(lam.imag > 0) & (np.abs(np.abs(lam) - abs(mu)) <= BAND * abs(mu))]
    if near.size == 0:
        return -np.inf
    return float(np.min(-near.real / np.abs(near)))



def _coupling(reduced, c_q, b_v, targets, k0) -> np.ndarray:
    """Per target mode, ``max_p k_p G_k,pp(0)``: the mode's static charge share times the
    gain (the dimensionless coupling that sets the achievable damping)."""
    out = []
    for k in targets:
        sl = slice(2 * k, 2 * k + 2)
        share = -c_q[:, sl] @ np.linalg.solve(reduced.a[sl, sl], b_v[sl])
        out.append(max(float(np.max(np.abs(np.diag(share)) * k0)), 1e-12))
    return np.array(out)



def _search(objective, rho, s, j, width, coarse=True):
    """Mode ``j``'s ``(rho, s)``: a grid over ``rho`` in ``1 +- 0.3`` and ``1 +- 3 width``
    and ``s`` in ``[0.1, 10]`` (log), a finer grid around the best point, then a
    Nelder-Mead polish within the bounds."""
    best = (objective(rho, s), rho[j], s[j])
    step_r, ratio = max(0.05, 0.75 * width), 10 ** 0.25
    if coarse:
        r_grid = np.unique(np.concatenate([1.0 + np.linspace(-0.3, 0.3, 13),
                                           1.0 + 3.0 * width * np.linspace(-1, 1, 9)]))
        best = _grid_best(objective, rho, s, j, r_grid, np.logspace(-1, 1, 9), best)
    step_r, ratio = step_r / 4, ratio ** 0.25
    best = _grid_best(objective, rho, s, j, best[1] + step_r * np.linspace(-4, 4, 9),
                      best[2] * ratio ** np.linspace(-4, 4, 9), best)

    def negative(v):
        trial_r, trial_s = rho.copy(), s.copy()
        trial_r[j], trial_s[j] = v[0], np.exp(v[1])
        return -objective(trial_r, trial_s)

    # The optimum balances the two hybrid poles (a ridge): polish it off the grid.
    # s stays in [0.1, 10]: an undamped filter is not strictly NI, and fragile.
    polished = minimize(negative, [best[1], np.log(best[2])], method="Nelder-Mead",
                        bounds=[(0.5, 2.0), (np.log(0.1), np.log(10.0))],
                        options={"xatol": 1e-6, "fatol": 1e-9, "maxfev": 200})
    if -polished.fun > best[0]:
        return float(polished.x[0]), float(np.exp(polished.x[1]))
    return best[1], best[2]



def _grid_best(objective, rho, s, j, r_grid, s_grid, best):
    """The best of ``best`` and the grid points (``rho`` in [0.5, 2], ``s`` in [0.1, 10])."""
    for r in np.clip(r_grid, 0.5, 2.0):
        for z in np.clip(s_grid, 0.1, 10.0):
            trial_r, trial_s = rho.copy(), s.copy()
            trial_r[j], trial_s[j] = r, z
            value = objective(trial_r, trial_s)
            if value > best[0]:
                best = (value, r, z)
    return best


