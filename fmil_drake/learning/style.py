"""Style modulation over several demonstrations (paper Eq. 26-31; Matsubara et al. 2011).

Given the forcing-term targets ``f_k(x)`` of K time-normalized demonstrations and their mean
``f_bar(x)`` (the shared baseline), the per-demonstration compensations
``Delta C_k = f_k - f_bar`` are stacked into ``Delta_D`` (K, M * D) and decomposed (Eq. 29)::

    Delta_D = U Sigma V^T  ~  S  Delta_S,     S = U_r Sigma_r  (K, r),   Delta_S = V_r^T  (r, M *
    D)

keeping the ``r`` components that carry ``energy`` of the squared singular values.  Each row of
``S`` is a demonstration's style coefficients; ``Delta_S`` is the style-invariant basis.  Each
basis component is represented on the extended state by least squares (Eq. 31), here the DMP's
phase-gated Gaussian features ``s psi(x)`` (the BLS feature layer; enhancement nodes are not needed
because the 200 Gaussians already span the components).  The style coefficients are then refined
by least squares against the *learned* components (the paper's "BLS refinement of S_k"), so that a
demonstration's coefficients reproduce its own forcing term as closely as the representation
allows.

A style ``sigma`` (r,) gives the forcing term ``f_bar + sum_i sigma_i Delta_S,i``; because the DMP
is linear, a convex combination of demonstrated styles yields the same combination of the
demonstrated trajectories.  Start, goal and start velocity follow the style through a least-squares
linear map.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .dmp import fit_forcing_weights
from .phase import GaussianBasis

__all__ = ["StyleConfig", "StyleModel"]


@dataclass(frozen=True)
class StyleConfig:
    """Parameters of the style model (defaults in brackets)."""

    energy: float = 0.999  #: keep components up to this fraction of sum(sigma^2) [0.999]
    max_components: int | None = None  #: cap on the number of style components [none]
    regularization: float = 1e-9  #: ridge of the component fits (relative) [1e-9]


class StyleModel:
    """SVD style model: coefficients ``styles`` (K, r), components as Gaussian weights (r, N,
    D)."""

    def __init__(self, basis: GaussianBasis, config: StyleConfig | None = None) -> None:
        self.basis = basis
        self.config = config or StyleConfig()
        self.styles: np.ndarray | None = None
        self.component_weights: np.ndarray | None = None
        self.extras_map: np.ndarray | None = None
        self.singular_values: np.ndarray | None = None

    @property
    def n_components(self) -> int:
        return 0 if self.styles is None else int(self.styles.shape[1])

    def fit(
        self, x: np.ndarray, deltas: np.ndarray, extras: np.ndarray | None = None
    ) -> StyleModel:
        """Fit from compensations ``deltas`` (K, M, D) at normalized times ``x`` (M,).

        ``extras`` (K, E): per-demonstration quantities (start, goal, ...) minus their mean, mapped
        linearly from the style coefficients.
        """
        deltas = np.asarray(deltas, dtype=float)
        k, m, d = deltas.shape
        if k < 2:
            raise ValueError("a style model needs at least 2 demonstrations")
        flat = deltas.reshape(k, m * d)
        u, sv, vt = np.linalg.svd(flat, full_matrices=False)
        total = float(np.sum(sv**2))
        if total == 0.0:
            r = 1
        else:
            cum = np.cumsum(sv**2) / total
            r = int(np.searchsorted(cum, min(self.config.energy, 1.0) - 1e-12) + 1)
        r = min(r, k, int(np.sum(sv > sv[0] * 1e-12)) if sv[0] > 0 else 1)
        if self.config.max_components is not None:
            r = min(r, int(self.config.max_components))
        self.singular_values = sv
        comps = vt[:r].reshape(r, m, d)  # style-invariant basis Delta_S (Eq. 29)
        targets = np.transpose(comps, (1, 0, 2)).reshape(m, r * d)
        # (N, r*D), Eq. 31
        w = fit_forcing_weights(self.basis, x, targets, None, self.config.regularization)
        self.component_weights = np.transpose(w.reshape(self.basis.n_basis, r, d), (1, 0, 2))
        learned = self.components(x)  # (r, M, D)
        basis_mat = learned.reshape(r, m * d).T  # (M*D, r)
        self.styles = np.linalg.lstsq(basis_mat, flat.T, rcond=None)[0].T  # refined S_k (K, r)
        if extras is not None:
            extras = np.asarray(extras, dtype=float).reshape(k, -1)
            self.extras_map = np.linalg.lstsq(self.styles, extras, rcond=None)[0]  # (r, E)
        else:
            self.extras_map = np.zeros((r, 0))
        return self

    def components(self, x: np.ndarray) -> np.ndarray:
        """Learned style components (r, n, D) at normalized times ``x``."""
        assert self.component_weights is not None
        s = self.basis.canonical.phase(x)
        return np.stack([s[:, None] * self.basis.combine(x, w) for w in self.component_weights])

    def weights_for(self, style: np.ndarray) -> np.ndarray:
        """Gaussian weights (N, D) of the style compensation ``sum_i sigma_i Delta_S,i``."""
        style = self.check_style(style)
        assert self.component_weights is not None
        return np.tensordot(style, self.component_weights, axes=(0, 0))

    def extras_for(self, style: np.ndarray) -> np.ndarray:
        assert self.extras_map is not None
        return self.check_style(style) @ self.extras_map

    def check_style(self, style: np.ndarray) -> np.ndarray:
        style = np.asarray(style, dtype=float).reshape(-1)
        if style.shape != (self.n_components,) or not np.all(np.isfinite(style)):
            raise ValueError(
                f"style must be {self.n_components} finite coefficients, got shape {style.shape}"
            )
        return style
