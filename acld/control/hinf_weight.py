"""Stage: control, robust. The H-infinity law's uncertainty weight and its frequency grid
(:mod:`acld.control.hinf`).

The truncation error ``sigma_max(G_full - G_r)`` is measured on :func:`error_grid`; a
weight ``W(s) = k ((s + w_z) / (s + w_p))^r`` bounds it at every point of the part of the
grid it is fitted on (:func:`weight_candidates`, least ``k`` for each shape).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: Ratios of the weight's pole to its zero tried.
WEIGHT_POLE_RATIOS = (10.0, 100.0)
#: Orders and zero positions (in units of the highest retained ``|lambda|``) tried.
WEIGHT_ORDERS = (2, 3, 4)
WEIGHT_ZEROS = (0.25, 0.5, 1.0, 1.5, 2.0)


@dataclass(frozen=True)
class UncertaintyWeight:
    """``W(s) = k ((s + w_z) / (s + w_p))^r``, a bound on the truncation error.

    Attributes
    ----------
    gain : float
        ``k`` (sensor units per V: the high-frequency gain).
    zero_rad_s, pole_rad_s : float
    order : int
    max_error : float
        Largest ``sigma(Delta)`` on the grid (sensor units per V).
    band_bound : float
        Largest ``|W|`` over the retained band.
    """

    gain: float
    zero_rad_s: float
    pole_rad_s: float
    order: int
    max_error: float
    band_bound: float

    def magnitude(self, omega) -> np.ndarray:
        """``|W(i w)|`` at ``omega`` (rad/s).

        Parameters
        ----------
        omega : array_like
        """
        s = 1j * np.asarray(omega, dtype=float)
        return self.gain * np.abs(((s + self.zero_rad_s) / (s + self.pole_rad_s)) ** self.order)

    def state_space(self):
        """A cascade of first-order sections ``(s + w_z) / (s + w_p)`` times ``k``.

        Returns
        -------
        tuple of numpy.ndarray
            ``(A, B, C, D)``, one input, one output, ``order`` states.
        """
        r, wz, wp = self.order, self.zero_rad_s, self.pole_rad_s
        # Section i: x_i' = -w_p x_i + beta u_i, y_i = u_i - beta x_i, beta^2 = w_p - w_z
        # (balanced: B and C of one size, where b = 1, c = (w_z - w_p) k spans 1e8).
        beta = np.sqrt(wp - wz)
        a = np.tril(np.full((r, r), wz - wp), -1) - wp * np.eye(r)
        b = np.full((r, 1), beta)
        c = np.full((1, r), -beta * self.gain)
        return a, b, c, np.array([[self.gain]])


def error_grid(reduced, all_eigenvalues) -> np.ndarray:
    """The frequencies (rad/s) on which the truncation error is measured (module docstring).

    Parameters
    ----------
    reduced : acld.reduce.models.ReducedModel
    all_eigenvalues : array_like of complex
        The full model's modes (``Im > 0``).

    Returns
    -------
    numpy.ndarray
    """
    size = np.abs(reduced.eigenvalues)
    modes = np.asarray(all_eigenvalues)
    # Up to 100 times the top retained mode, and past every mode of the full model (the
    # nearly undamped axial modes reach 200 times it on these beams).
    lo = 0.1 * size.min()
    hi = max(100 * size.max(), 1.5 * float(np.abs(modes).max(initial=0.0)))
    grid = [np.logspace(np.log10(lo), np.log10(hi), 400)]
    spread = np.sinh(np.linspace(-3, 3, 9))
    for z in modes:
        if abs(z) <= hi:
            grid.append(z.imag + max(-z.real, 1e-9 * abs(z)) * spread)
    w = np.concatenate(grid)
    return np.unique(w[w > 0])


def fit_weight(error, omega, band) -> UncertaintyWeight:
    """The weight of the module docstring over ``error = sigma(Delta(i omega))``: the
    candidate of :func:`weight_candidates` with the smallest bound over the band.

    Parameters
    ----------
    error : array_like
        ``sigma_max(Delta)`` at each frequency.
    omega : array_like
        rad/s.
    band : tuple of float
        ``(lowest, highest)`` retained ``|lambda|`` (rad/s).

    Returns
    -------
    UncertaintyWeight
    """
    return weight_candidates(error, omega, band)[0]


def weight_candidates(error, omega, band) -> list:
    """Every weight ``k ((s + w_z) / (s + w_p))^r`` of :data:`WEIGHT_ORDERS`,
    :data:`WEIGHT_ZEROS` and :data:`WEIGHT_POLE_RATIOS` with the least ``k`` that bounds
    ``error`` at every point of ``omega``, the smallest bound over the band first.

    Parameters
    ----------
    error : array_like
        ``sigma_max(Delta)`` at each frequency.
    omega : array_like
        rad/s.
    band : tuple of float
        ``(lowest, highest)`` retained ``|lambda|`` (rad/s).

    Returns
    -------
    list of UncertaintyWeight
    """
    error, omega = np.asarray(error, dtype=float), np.asarray(omega, dtype=float)
    inside = (omega >= band[0]) & (omega <= band[1])
    out = []
    for ratio in WEIGHT_POLE_RATIOS:
        for order in WEIGHT_ORDERS:
            for factor in WEIGHT_ZEROS:
                wz = factor * band[1]
                shape = np.abs(((1j * omega + wz) / (1j * omega + ratio * wz)) ** order)
                k = float(np.max(error / shape))
                bound = float(np.max(k * shape[inside])) if inside.any() else k
                out.append(UncertaintyWeight(gain=k, zero_rad_s=wz, pole_rad_s=ratio * wz,
                                             order=order, max_error=float(error.max()),
                                             band_bound=bound))
    return sorted(out, key=lambda w: w.band_bound)


def modal_peaks(reduced) -> np.ndarray:
    """Each retained mode's open-loop peak from the tip force: ``|x_k(i |lambda_k|)|`` per N
    (the two scaled states of mode ``k``), the performance weight's normalisation.

    Parameters
    ----------
    reduced : acld.reduce.models.ReducedModel

    Returns
    -------
    numpy.ndarray, shape (n_modes,)
    """
    from acld.reduce.statespace import frequency_response

    n = reduced.n_states
    g_d = reduced.disturbance_input()[:, None]
    resp = frequency_response(reduced.a, g_d, np.eye(n), np.zeros((n, 1)),
                              np.abs(reduced.eigenvalues) / (2 * np.pi))
    return np.array([np.linalg.norm(resp[k, 2 * k:2 * k + 2, 0])
                     for k in range(reduced.n_modes)])
