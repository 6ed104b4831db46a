"""A Gaussian RBF network on a normalized input (paper Eq. 38-39): numpy only.

The adaptive controller (:mod:`fmil_drake.systems.rbfnn_controller`) learns its weights online;
this module only places the nodes and evaluates them.
"""

from __future__ import annotations

import numpy as np

__all__ = ["RBFNetwork"]


class RBFNetwork:
    """Gaussian RBF nodes on a normalized input, placed from samples of that input.

    ``phi(a) = [exp(-|(a - mid) / half - h_j|^2 / width^2)]_j`` (+ a constant 1 last when
    ``bias``).  :meth:`from_samples` sets ``mid``/``half`` from the samples' range (half-ranges
    floored by ``min_half``), centres ``h_j`` by farthest-point sampling of the normalized
    samples (deterministic; stops early when the samples are exhausted), and the width from
    the median nearest-neighbour distance of the centres.
    """

    def __init__(
        self, centres: np.ndarray, width: float, mid: np.ndarray, half: np.ndarray, bias: bool
    ):
        self.centres = np.ascontiguousarray(centres, float)  # (m, d), normalized units
        self.width = float(width)
        self.mid = np.asarray(mid, float)
        self.inv_half = 1.0 / np.asarray(half, float)
        self.bias = bool(bias)
        self._inv_w2 = 1.0 / self.width**2
        # |an - h|^2 / w^2 = |an|^2 / w^2 - (2 / w^2) h.an + |h|^2 / w^2: one mat-vec.
        self._C2 = 2.0 * self._inv_w2 * self.centres
        self._c0 = -self._inv_w2 * (self.centres**2).sum(axis=1)
        self._out = np.ones(self.num_nodes)
        self._an = np.empty(self.centres.shape[1])
        self._ex = np.empty(len(self.centres))

    @property
    def num_nodes(self) -> int:
        return len(self.centres) + int(self.bias)

    @property
    def expansion(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, float]:
        """(C2, c0, mid, inv_half, inv_w2): the exponent of node j at input a is
        ``C2[j] . an + c0[j] - inv_w2 |an|^2`` with ``an = (a - mid) inv_half`` (what
        :meth:`phi` evaluates; a compiled law evaluates the same)."""
        return self._C2, self._c0, self.mid, self.inv_half, self._inv_w2

    @classmethod
    def from_samples(
        cls,
        samples: np.ndarray,
        n_centres: int,
        width_factor: float,
        min_width: float,
        min_half: np.ndarray,
        bias: bool,
        max_samples: int = 4000,
    ) -> RBFNetwork:
        X = np.asarray(samples, float)
        if len(X) > max_samples:
            X = X[np.linspace(0, len(X) - 1, max_samples).astype(int)]
        lo, hi = X.min(axis=0), X.max(axis=0)
        mid = 0.5 * (lo + hi)
        half = np.maximum(0.5 * (hi - lo), min_half)
        Xn = (X - mid) / half
        chosen = [0]
        dist = np.linalg.norm(Xn - Xn[0], axis=1)
        while len(chosen) < n_centres:
            j = int(np.argmax(dist))
            if dist[j] < 1e-9:
                break
            chosen.append(j)
            dist = np.minimum(dist, np.linalg.norm(Xn - Xn[j], axis=1))
        C = Xn[chosen]
        if len(C) > 1:
            D = np.linalg.norm(C[:, None] - C[None], axis=2)
            np.fill_diagonal(D, np.inf)
            width = max(width_factor * float(np.median(D.min(axis=1))), min_width)
        else:
            width = min_width
        return cls(C, width, mid, half, bias)

    def phi(self, a: np.ndarray) -> np.ndarray:
        """Node activations at input ``a`` (d,). Returns an internal buffer: copy to keep."""
        an = self._an
        np.subtract(a, self.mid, out=an)
        an *= self.inv_half
        ex = self._ex
        np.dot(self._C2, an, out=ex)
        ex += self._c0
        ex -= self._inv_w2 * an.dot(an)
        np.minimum(ex, 0.0, out=ex)  # round-off of the expansion at a centre
        np.exp(ex, out=self._out[: len(ex)])
        return self._out

    def phi_batch(self, A: np.ndarray) -> np.ndarray:
        """Activations (N, num_nodes) for inputs A (N, d)."""
        An = (np.asarray(A, float) - self.mid) * self.inv_half
        d2 = ((An[:, None, :] - self.centres[None]) ** 2).sum(axis=2)
        out = np.exp(-d2 * self._inv_w2)
        if self.bias:
            out = np.hstack([out, np.ones((len(out), 1))])
        return out
