"""Canonical system and phase-domain Gaussian basis (paper Eq. 12 and Eq. 13).

The canonical system ``tau * ds/dt = -phi * s`` with ``s(0) = 1`` (paper Eq. 12) has the closed
form ``s(t) = exp(-phi * (t - t0) / tau)``.  Everything here works on the *normalized time*
``x = (t - t0) / tau`` in [0, 1], so the phase is ``s(x) = exp(-phi * x)`` and is the same for
every duration: that is what makes temporal scaling (a new ``tau``) and the sharing of phase
between the motion and the force DMP (paper Eq. 14) exact.

The basis functions are the paper's normalized Gaussians *in the phase* (Eq. 13)::

    psi_j(s) = exp(-(s - b_j)^2 / (2 c_j)) / sum_i exp(-(s - b_i)^2 / (2 c_i))

with centres ``b_j = s(x_j)`` equally spaced in normalized time and variances
``c_j = (phi * b_j * sigma_x)^2``, i.e. every Gaussian is about ``sigma_x`` wide in normalized
time. Because each Gaussian is negligible more than a few widths from its centre, the basis is
evaluated on a band of ``2 K + 1`` neighbouring centres only (exact to about 1e-10 of the
normalized value); this keeps evaluation linear in the number of samples instead of samples x
basis.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["CanonicalSystem", "GaussianBasis", "normalized_time"]

#: The band reaches out until every neglected Gaussian is below exp(-BAND_EXPONENT) of its peak.
BAND_EXPONENT: float = 27.0


def normalized_time(
    t: np.ndarray, t0: float | None = None, tau: float | None = None
) -> np.ndarray:
    """Map times ``t`` to normalized time ``x = (t - t0) / tau`` (default: t's own start and
    span)."""
    t = np.asarray(t, dtype=float)
    start = float(t[0]) if t0 is None else float(t0)
    span = float(t[-1] - t[0]) if tau is None else float(tau)
    if not span > 0.0:
        raise ValueError(f"duration tau must be positive, got {span}")
    return (t - start) / span


@dataclass(frozen=True)
class CanonicalSystem:
    """Canonical system ``tau * s' = -phi * s``, ``s(0) = 1`` (paper Eq. 12), in closed form.

    ``s_end`` is the phase reached at the end of the movement (``x = 1``); the decay rate is
    ``phi = -ln(s_end)``.
    """

    s_end: float = 0.01

    def __post_init__(self) -> None:
        if not 0.0 < self.s_end < 1.0:
            raise ValueError(f"s_end must be in (0, 1), got {self.s_end}")

    @property
    def phi(self) -> float:
        """Decay rate ``phi`` of Eq. 12."""
        return -math.log(self.s_end)

    def phase(self, x: np.ndarray) -> np.ndarray:
        """Phase ``s(x) = exp(-phi * x)`` at normalized times ``x``."""
        return np.exp(-self.phi * np.asarray(x, dtype=float))

    def phase_of_time(self, t: np.ndarray, t0: float, tau: float) -> np.ndarray:
        """Phase ``s(t) = exp(-phi * (t - t0) / tau)`` (closed-form solution of Eq. 12)."""
        return self.phase(normalized_time(t, t0, tau))


class GaussianBasis:
    """Normalized Gaussian basis functions in the phase (paper Eq. 13), band-evaluated.

    Parameters
    ----------
    n_basis: number of Gaussians ``N_psi``.
    canonical: the canonical system that defines ``s(x)``.
    width: width of each Gaussian in units of the spacing between centres (in normalized time).
    """

    def __init__(self, n_basis: int, canonical: CanonicalSystem, width: float = 1.0) -> None:
        if int(n_basis) != n_basis or n_basis < 2:
            raise ValueError(f"n_basis must be an integer >= 2, got {n_basis}")
        if not width > 0.0:
            raise ValueError(f"basis width must be positive, got {width}")
        self.n_basis = int(n_basis)
        self.canonical = canonical
        self.width = float(width)
        self.spacing = 1.0 / (self.n_basis - 1)
        self.x_centers = np.linspace(0.0, 1.0, self.n_basis)
        self.centers = canonical.phase(self.x_centers)  # b_j
        sigma_x = self.width * self.spacing
        self.variances = (canonical.phi * self.centers * sigma_x) ** 2  # c_j
        self.half_band = self._half_band(canonical.phi, sigma_x)

    def _half_band(self, phi: float, sigma_x: float) -> int:
        """Smallest K such that a Gaussian K+1 centres away is below exp(-BAND_EXPONENT).

        In normalized time the Gaussians decay more slowly on their late side (``s`` saturates at
        0), so the band is sized for that side: ``((1 - exp(-phi k dx)) / (phi sigma_x))^2 / 2``.
        """
        for k in range(1, self.n_basis):
            gap = (1.0 - math.exp(-phi * k * self.spacing)) / (phi * sigma_x)
            if 0.5 * gap * gap >= BAND_EXPONENT:
                return k
        return self.n_basis - 1

    def band(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Normalized basis values on the band of centres nearest to each ``x``.

        Returns ``(idx, values)``, both of shape ``(n, 2K+1)``: ``values[i, k]`` is
        ``psi_{idx[i, k]}(s(x_i))``; entries whose centre index falls outside the basis have value
        0 (and a clipped, valid index).  Each row sums to 1.
        """
        x = np.asarray(x, dtype=float).reshape(-1)
        s = self.canonical.phase(x)
        nearest = np.clip(np.rint(x / self.spacing), 0, self.n_basis - 1).astype(np.intp)
        offsets = np.arange(-self.half_band, self.half_band + 1, dtype=np.intp)
        raw = nearest[:, None] + offsets[None, :]
        valid = (raw >= 0) & (raw < self.n_basis)
        idx = np.clip(raw, 0, self.n_basis - 1)
        expo = -((s[:, None] - self.centers[idx]) ** 2) / (2.0 * self.variances[idx])
        expo = np.where(valid, expo, -np.inf)
        expo -= expo.max(axis=1, keepdims=True)  # log-sum-exp style: the normalization never 0/0
        values = np.exp(expo)
        values /= values.sum(axis=1, keepdims=True)
        return idx, values

    def dense(self, x: np.ndarray) -> np.ndarray:
        """Normalized basis matrix ``Psi`` of shape ``(n, n_basis)`` at normalized times ``x``."""
        idx, values = self.band(x)
        n = idx.shape[0]
        flat = (np.arange(n, dtype=np.intp)[:, None] * self.n_basis + idx).reshape(-1)
        out = np.bincount(flat, weights=values.reshape(-1), minlength=n * self.n_basis)
        return out.reshape(n, self.n_basis)

    def combine(self, x: np.ndarray, weights: np.ndarray) -> np.ndarray:
        """``sum_j w_j psi_j(s(x))`` for weights of shape ``(n_basis, D)``; returns ``(n, D)``."""
        idx, values = self.band(x)
        weights = np.asarray(weights, dtype=float)
        return np.einsum("nk,nkd->nd", values, weights[idx])
