"""The least-squares problem of a GHM fit: the model ``G*(s)`` over log parameters, its
residual and analytic Jacobian, the exact linear part of a start, and the fit's errors.

The parameter vector is ``x = [log G_inf, log alpha_1, log zeta_1, log omega_1, ...]``
(every parameter positive), the modulus is Eq. (18) by the one definition
:func:`acld.generated.kernels.ghm_modulus`, and the residual is the relative complex error
``(G*_fit - G*_data) / |G*_data|`` (why: :func:`acld.study.ghm_fit.fit_ghm`).
"""

from __future__ import annotations

import math

import numpy as np

from acld.generated.kernels import ghm_modulus
from acld.io.modulus_data import ModulusData

# Bounds of the search, in units of the data: omega_k within two decades of the measured
# band (a term further out is a constant or zero there and cannot be identified), zeta_k
# between a sharp resonance and an overdamped term whose two poles are 4e4 apart.
OMEGA_DECADES = 2.0
ZETA_BOUNDS = (1e-2, 1e2)
ALPHA_BOUNDS = (1e-9, 1e9)
G_INF_SPAN = (1e-6, 10.0)  # times the smallest and the largest measured |G*|


class GHMProblem:
    """The data and bounds of one fit, in the log parameters of the solver.

    Parameters
    ----------
    data : acld.io.modulus_data.ModulusData
        The measured modulus (every quantity of the fit is relative to it).
    """

    def __init__(self, data: ModulusData):
        self.data = data
        self.s = 2j * np.pi * data.frequency_hz
        self.g_data = data.storage_pa + 1j * data.loss_pa
        self.scale = np.abs(self.g_data)
        w = 2 * np.pi * data.frequency_hz
        self.omega_band = (w[0], w[-1])
        span = 10.0 ** OMEGA_DECADES
        self.term_lower = np.log([ALPHA_BOUNDS[0], ZETA_BOUNDS[0], w[0] / span])
        self.term_upper = np.log([ALPHA_BOUNDS[1], ZETA_BOUNDS[1], w[-1] * span])
        self.g_bounds = np.log([G_INF_SPAN[0] * self.scale.min(),
                                G_INF_SPAN[1] * self.scale.max()])

    def bounds(self, n: int) -> tuple[np.ndarray, np.ndarray]:
        """Lower and upper bounds of ``x`` for ``n`` terms.

        Parameters
        ----------
        n : int
            Number of terms.
        """
        return (np.concatenate([[self.g_bounds[0]], np.tile(self.term_lower, n)]),
                np.concatenate([[self.g_bounds[1]], np.tile(self.term_upper, n)]))

    @staticmethod
    def unpack(x: np.ndarray) -> tuple[float, np.ndarray]:
        """``(G_inf, terms)`` of ``x``; ``terms`` has rows ``alpha, zeta, omega``.

        Parameters
        ----------
        x : numpy.ndarray
            Log parameters.
        """
        return float(np.exp(x[0])), np.exp(x[1:]).reshape(-1, 3)

    def model(self, x: np.ndarray) -> np.ndarray:
        """The modulus of ``x`` at the data frequencies, Eq. (18).

        Parameters
        ----------
        x : numpy.ndarray
            Log parameters.
        """
        g_inf, terms = self.unpack(x)
        return ghm_modulus(self.s, g_inf, terms)

    def term_responses(self, zeta_omega: np.ndarray) -> np.ndarray:
        """``h_k(s)`` of each term (columns): the generated one-term modulus with
        ``G_inf = alpha = 1``, less one.

        Parameters
        ----------
        zeta_omega : numpy.ndarray
            Rows ``zeta_k, omega_k``.
        """
        return np.stack([ghm_modulus(self.s, 1.0, [[1.0, z, w]]) - 1.0
                         for z, w in zeta_omega], axis=1)

    def residual(self, x: np.ndarray) -> np.ndarray:
        """Real and imaginary parts of ``(G_fit - G_data) / |G_data|``.

        Parameters
        ----------
        x : numpy.ndarray
            Log parameters.
        """
        r = (self.model(x) - self.g_data) / self.scale
        return np.concatenate([r.real, r.imag])

    def jacobian(self, x: np.ndarray) -> np.ndarray:
        """The analytic Jacobian of :meth:`residual` with respect to ``x``.

        Parameters
        ----------
        x : numpy.ndarray
            Log parameters.
        """
        g_inf, terms = self.unpack(x)
        h = self.term_responses(terms[:, 1:])
        alpha, zeta, omega = terms[:, 0], terms[:, 1], terms[:, 2]
        s = self.s[:, None]
        # With h = 1 - omega^2 / D and D = s^2 + 2 zeta omega s + omega^2:
        # dh/dzeta = 2 s (1 - h)^2 / omega, dh/domega = -2 s (s + zeta omega) (1 - h)^2 / omega^3;
        # each column is d G / d log(parameter).
        q = (1.0 - h) ** 2
        d_alpha = g_inf * alpha * h
        d_zeta = g_inf * alpha * zeta * 2 * s * q / omega
        d_omega = -g_inf * alpha * 2 * s * (s + zeta * omega) * q / omega ** 2
        columns = np.empty((self.s.size, x.size), dtype=complex)
        columns[:, 0] = ghm_modulus(self.s, g_inf, terms)
        columns[:, 1::3], columns[:, 2::3], columns[:, 3::3] = d_alpha, d_zeta, d_omega
        columns /= self.scale[:, None]
        return np.concatenate([columns.real, columns.imag])

    def linear_start(self, zeta_omega: np.ndarray) -> np.ndarray:
        """Log parameters whose ``G_inf, alpha_k`` solve the linear problem for the given
        ``zeta_k, omega_k`` exactly (non-negative least squares), clipped into the bounds.

        Parameters
        ----------
        zeta_omega : numpy.ndarray
            Rows ``zeta_k, omega_k``.
        """
        from scipy.optimize import nnls  # here, so the CLI's parser stays quick to build

        n = zeta_omega.shape[0]
        a = np.column_stack([np.ones(self.s.size), self.term_responses(zeta_omega)])
        a = a / self.scale[:, None]
        b = self.g_data / self.scale
        coefficients, _ = nnls(np.concatenate([a.real, a.imag]),
                               np.concatenate([b.real, b.imag]), maxiter=50 * (n + 1))
        lower, upper = self.bounds(n)
        g_inf = max(coefficients[0], np.exp(lower[0]))
        terms = np.column_stack([coefficients[1:] / g_inf, zeta_omega])
        x = np.concatenate([[np.log(g_inf)],
                            np.log(np.maximum(terms, np.exp(self.term_lower))).ravel()])
        margin = 1e-6 * (upper - lower)
        return np.clip(x, lower + margin, upper - margin)

    def linear_cost(self, zeta_omega: np.ndarray) -> float:
        """The squared residual of :meth:`linear_start` (a start's quality).

        Parameters
        ----------
        zeta_omega : array_like
            Rows ``zeta_k, omega_k``.
        """
        r = self.residual(self.linear_start(np.asarray(zeta_omega, dtype=float)))
        return float(r @ r)

    def errors(self, x: np.ndarray) -> tuple[float, float, float, float]:
        """Largest relative ``|G*|`` and loss factor errors, then their rms values.

        Parameters
        ----------
        x : numpy.ndarray
            Log parameters.
        """
        g = self.model(x)
        modulus = np.abs(np.abs(g) - self.scale) / self.scale
        eta_data = self.data.loss_factor
        loss = np.abs(g.imag / g.real - eta_data) / eta_data
        return (float(modulus.max()), float(loss.max()),
                float(np.sqrt(np.mean(modulus ** 2))), float(np.sqrt(np.mean(loss ** 2))))

    def solve(self, x0: np.ndarray) -> tuple[float, np.ndarray]:
        """One bounded least-squares run from ``x0``: ``(cost, x)``, ``(inf, x0)`` where
        the cost is not finite.

        Parameters
        ----------
        x0 : numpy.ndarray
            Starting log parameters.
        """
        from scipy.optimize import least_squares

        lower, upper = self.bounds((x0.size - 1) // 3)
        # Stop at a 1e-6 relative decrease of the cost: in the flat valleys of nearly
        # redundant terms the solver otherwise crawls for thousands of steps for digits the
        # errors do not show (measured: the same errors to 5 digits, 5-10x faster). A zero
        # residual (exact GHM data) never meets this test and converges to rounding.
        result = least_squares(self.residual, x0, jac=self.jacobian, bounds=(lower, upper),
                               method="trf", x_scale=1.0, ftol=1e-6, xtol=1e-8, gtol=1e-10,
                               max_nfev=100 * x0.size)
        cost = float(result.cost)
        if not math.isfinite(cost):
            return math.inf, x0
        return cost, result.x
