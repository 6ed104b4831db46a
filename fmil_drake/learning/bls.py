"""Broad Learning System with incremental enhancement nodes (paper Eq. 16-17; Chen & Liu 2017).

Model: feature nodes ``Z = [phi(X W_f1 + b_f1), ..., phi(X W_fn + b_fn)]`` (or a fixed feature map
supplied by the caller), enhancement nodes ``H_j = xi(Z W_ej + b_ej)``, and output
``Y = [Z | H] W`` with ``W = A^+ Y`` (Eq. 16), ``A = [Z | H]``.

Adding enhancement nodes ``H_new`` never refits from scratch (Eq. 17, Greville's column update):

    D = A^+ H_new,   C = H_new - A D
    B^T = C^+                                  if C is not numerically zero
    B^T = (I + D^T D)^-1 D^T A^+                otherwise
    A'^+ = [A^+ - D B^T ; B^T],   W' = [W - D B^T Y ; B^T Y]

(The second branch has a *plus* ``D^T D``; public reference codes get this sign wrong and test
``C == 0`` exactly; here the test is relative to the column norm and done column by column.)

With a ridge term ``lambda > 0`` the estimator is ``A^+_lambda = (A^T A + lambda I)^-1 A^T``; the
same block update stays exact if ``B^T = (H_new^T C + lambda I)^-1 C^T`` (the block inverse of the
regularized normal matrix, which reduces to ``C^+`` for ``lambda = 0``).  Either way the
predictions after incremental additions equal a retrain with all nodes up to round-off.

Node weights are drawn from per-node random streams (``SeedSequence(seed, spawn_key=(1, j))`` for
enhancement node ``j``), so node ``j`` is the same whether it was added at fit time or later; the
input and feature scalers are fitted once in :meth:`BroadLearningSystem.fit` and then frozen.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy.linalg import cho_factor, cho_solve

__all__ = ["BroadLearningSystem", "BLSConfig", "ACTIVATIONS"]


def _sigmoid(z: np.ndarray) -> np.ndarray:
    return 0.5 * (1.0 + np.tanh(0.5 * z))


ACTIVATIONS: dict[str, Callable[[np.ndarray], np.ndarray]] = {
    "tanh": np.tanh,
    "sigmoid": _sigmoid,
    "linear": lambda z: z,
}

#: a new column whose residual C is below this fraction of its norm counts as "C = 0" (Greville).
GREVILLE_RTOL: float = 1e-9


@dataclass(frozen=True)
class BLSConfig:
    """Hyper-parameters of a :class:`BroadLearningSystem` (defaults in brackets)."""

    n_feature_groups: int = 10  #: random feature-node groups [10] (ignored with a feature_map)
    nodes_per_group: int = 10  #: feature nodes per group [10]
    n_enhancement_nodes: int = 1  #: enhancement nodes at fit time [1, the paper's start]
    #: ridge lambda per sample (lambda = regularization * n_samples); 0: pseudo-inverse
    regularization: float = 1e-8
    feature_activation: str = "linear"  #: phi [linear, as in Chen & Liu's BLS]
    enhancement_activation: str = "tanh"  #: xi [tanh]
    enhancement_scale: float = 1.0  #: std of the enhancement pre-activation on the training data
    include_features: bool = True  #: feature nodes take part in the output layer [True]
    #: anchor every enhancement node at zero features: ``H_j(Z) = xi(pre_j(Z)) - xi(pre_j(0))``,
    #: so nodes on local features vanish where all features do (local detours) [False]
    anchored_enhancement: bool = False
    #: standardize the features on the training data before the enhancement layer [True];
    #: False for features already in [0, 1] that are 0 on most samples (local features)
    standardize_features: bool = True


@functools.lru_cache(maxsize=1024)
def _node_params(seed: int, j: int, n_z: int) -> tuple[np.ndarray, float]:
    """Enhancement node ``j``'s weights (n_z,) and bias from its own stream (module
    docstring), memoized: a refinement draws the same nodes every time it runs."""
    rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(1, j)))
    w = rng.standard_normal(n_z)
    w.setflags(write=False)
    return w, float(rng.standard_normal())


class BroadLearningSystem:
    """Broad Learning System regression with incremental enhancement nodes (Eq. 16-17).

    Parameters
    ----------
    config: hyper-parameters (:class:`BLSConfig`); keyword overrides of its fields are accepted.
    feature_map: optional fixed map ``X -> Z`` replacing the random feature nodes (the skill uses
        the DMP's Gaussian basis, the paper's "retained subset of Gaussian basis functions").
    seed: int seed or ``numpy.random.Generator`` (a Generator is consumed once for a base seed).
    """

    def __init__(
        self,
        config: BLSConfig | None = None,
        *,
        feature_map: Callable[[np.ndarray], np.ndarray] | None = None,
        seed: int | np.random.Generator | None = 0,
        **overrides: object,
    ) -> None:
        base = config or BLSConfig()
        if overrides:
            fields = base.__dataclass_fields__
            unknown = set(overrides) - set(fields)
            if unknown:
                raise TypeError(f"unknown BLS parameter(s): {', '.join(sorted(unknown))}")
            base = BLSConfig(**{**{k: getattr(base, k) for k in fields}, **overrides})  # type: ignore[arg-type]
        for name in ("feature_activation", "enhancement_activation"):
            if getattr(base, name) not in ACTIVATIONS:
                raise ValueError(
                    f"{name} must be one of {sorted(ACTIVATIONS)}, got {getattr(base, name)!r}"
                )
        if base.regularization < 0.0:
            raise ValueError("regularization must be >= 0")
        if base.n_enhancement_nodes < 0:
            raise ValueError("n_enhancement_nodes must be >= 0")
        self.config = base
        self.feature_map = feature_map
        if isinstance(seed, np.random.Generator):
            self.seed = int(seed.integers(0, 2**63 - 1))
        elif seed is None:
            self.seed = int(np.random.SeedSequence().entropy % (2**63 - 1))
        else:
            self.seed = int(seed)
        self._fitted = False

    # -- random parameters ---------------------------------------------------------------------
    def _stream(self, *key: int) -> np.random.Generator:
        return np.random.default_rng(np.random.SeedSequence(self.seed, spawn_key=key))

    def _enhancement_params(self, j: int, n_z: int) -> tuple[np.ndarray, float]:
        return _node_params(self.seed, int(j), int(n_z))

    # -- layers ---------------------------------------------------------------------------------
    def _features(self, X: np.ndarray) -> np.ndarray:
        if self.feature_map is not None:
            return np.asarray(self.feature_map(X), dtype=float)
        Xs = (X - self.x_center) / self.x_scale
        Xa = np.hstack([Xs, np.ones((Xs.shape[0], 1))])
        return ACTIVATIONS[self.config.feature_activation](Xa @ self.feature_weights)

    def _enhancement(
        self, Z: np.ndarray, start: int, stop: int, Zs: np.ndarray | None = None
    ) -> np.ndarray:
        """``Zs``: ``Z`` standardized already (the training features', kept by :meth:`fit`)."""
        if stop <= start:
            return np.zeros((Z.shape[0], 0))
        if Zs is None:
            Zs = self._standardized(Z)
        W = self.enhancement_weights[:, start:stop]
        b = self.enhancement_bias[start:stop]
        gain = self.config.enhancement_scale / np.sqrt(Z.shape[1] + 1.0)
        act = ACTIVATIONS[self.config.enhancement_activation]
        H = Zs @ W  # (Zs W + b) gain in place: the same operations, one temporary
        H += b
        H *= gain
        if act is np.tanh:
            np.tanh(H, out=H)
        else:
            H = act(H)
        if self.config.anchored_enhancement:
            H -= act(((-self.z_center / self.z_scale) @ W + b) * gain)[None, :]
        return H

    def _standardized(self, Z: np.ndarray) -> np.ndarray:
        """``(Z - z_center) / z_scale``; ``Z`` itself when the features are not standardized
        (center 0, scale 1: the same numbers, without two passes over them)."""
        if not self.config.standardize_features:
            return Z
        return (Z - self.z_center) / self.z_scale

    def _grow_node_params(self, n_total: int) -> None:
        have = self.enhancement_weights.shape[1]
        if n_total <= have:
            return
        n_z = self.z_center.shape[0]
        cols, bias = [], []
        for j in range(have, n_total):
            w, b = self._enhancement_params(j, n_z)
            cols.append(w)
            bias.append(b)
        self.enhancement_weights = np.hstack([self.enhancement_weights, np.column_stack(cols)])
        self.enhancement_bias = np.concatenate([self.enhancement_bias, bias])

    def transform(self, X: np.ndarray) -> np.ndarray:
        """The output-layer input ``A = [Z | H]`` for inputs ``X``."""
        self._check_fitted()
        X = self._as_2d(X, "X")
        Z = self._features(X)
        H = self._enhancement(Z, 0, self.n_enhancement_nodes)
        return np.hstack([Z, H]) if self.config.include_features else H

    # -- fitting --------------------------------------------------------------------------------
    @staticmethod
    def _as_2d(a: np.ndarray, name: str) -> np.ndarray:
        a = np.asarray(a, dtype=float)
        if a.ndim == 1:
            a = a[:, None]
        if a.ndim != 2:
            raise ValueError(f"{name} must be 1-D or 2-D, got shape {a.shape}")
        if not np.all(np.isfinite(a)):
            raise ValueError(f"{name} contains non-finite values")
        return a

    def _check_fitted(self) -> None:
        if not self._fitted:
            raise RuntimeError("BroadLearningSystem is not fitted: call fit(X, Y) first")

    def fit(
        self,
        X: np.ndarray,
        Y: np.ndarray,
        sample_weight: np.ndarray | None = None,
        column_map: Callable[[np.ndarray], np.ndarray] | None = None,
        ridge_samples: int | None = None,
    ) -> BroadLearningSystem:
        """Fit the output weights for ``n_enhancement_nodes`` nodes (Eq. 16); scalers are frozen
        here.

        ``sample_weight`` (n,) weights the squared error of each sample.  ``column_map``, a
        linear map applied to every column of ``A = [Z | H]`` (rows of X in, rows of Y out),
        fits the weights to what a linear system makes of the output instead of the output
        itself (e.g. the motion a forcing term produces); :meth:`predict` still gives the
        output.  New nodes' columns go through the same map.  ``ridge_samples``: the sample
        count of the ridge term (default: the rows of X).
        """
        X = self._as_2d(X, "X")
        Y = self._as_2d(Y, "Y")
        if column_map is None and X.shape[0] != Y.shape[0]:
            raise ValueError(f"X has {X.shape[0]} samples but Y has {Y.shape[0]}")
        self._column_map = column_map
        cfg = self.config
        self._y_was_1d = np.asarray(Y).ndim == 1
        if self.feature_map is None:
            self.x_center = X.mean(axis=0)
            span = X.std(axis=0)
            self.x_scale = np.where(span > 0.0, span, 1.0)
            rng = self._stream(0)
            n_f = cfg.n_feature_groups * cfg.nodes_per_group
            self.feature_weights = rng.standard_normal((X.shape[1] + 1, n_f)) / np.sqrt(
                X.shape[1] + 1.0
            )
        Z = self._features(X)
        if cfg.standardize_features:
            self.z_center = Z.mean(axis=0)
            zs = Z.std(axis=0)
            self.z_scale = np.where(zs > 0.0, zs, 1.0)
        else:
            self.z_center, self.z_scale = np.zeros(Z.shape[1]), np.ones(Z.shape[1])
        self.enhancement_weights = np.zeros((Z.shape[1], 0))
        self.enhancement_bias = np.zeros(0)
        self._grow_node_params(cfg.n_enhancement_nodes)
        self.n_enhancement_nodes = cfg.n_enhancement_nodes
        H = self._enhancement(Z, 0, self.n_enhancement_nodes)
        #: the enhancement columns on the training inputs, before any column_map (reused by
        #: a caller that evaluates the model there again: :meth:`training_enhancement`)
        self._H_blocks = [H]
        A = np.hstack([Z, H]) if cfg.include_features else H
        if A.shape[1] == 0:
            raise ValueError(
                "the BLS has no nodes: give features or at least one enhancement node"
            )
        if column_map is not None:
            A = np.asarray(column_map(A), dtype=float)
            if A.shape[0] != Y.shape[0]:
                raise ValueError(f"column_map gives {A.shape[0]} rows but Y has {Y.shape[0]}")
        self._sqrt_w = (
            None
            if sample_weight is None
            else np.sqrt(np.asarray(sample_weight, dtype=float)).reshape(-1, 1)
        )
        self._Z = Z
        self._Zs = None
        self._A = A if self._sqrt_w is None else A * self._sqrt_w
        self._Y = Y if self._sqrt_w is None else Y * self._sqrt_w
        self._lam = cfg.regularization * (X.shape[0] if ridge_samples is None else ridge_samples)
        self._pinv = self._initial_pinv(self._A)
        self.weights = self._pinv @ self._Y
        self._fitted = True
        return self

    def _initial_pinv(self, A: np.ndarray) -> np.ndarray:
        if self._lam > 0.0:
            gram = A.T @ A
            gram[np.diag_indices_from(gram)] += self._lam
            return cho_solve(cho_factor(gram), A.T)
        return np.linalg.pinv(A)

    def add_enhancement_nodes(self, k: int = 1) -> BroadLearningSystem:
        """Add ``k`` enhancement nodes and update the output weights incrementally (Eq. 17)."""
        self._check_fitted()
        if getattr(self, "_A", None) is None:
            raise RuntimeError("this BLS was rebuilt from a saved state and cannot grow; refit it")
        if int(k) != k or k < 1:
            raise ValueError(f"k must be a positive integer, got {k}")
        k = int(k)
        start = self.n_enhancement_nodes
        self._grow_node_params(start + k)
        if getattr(self, "_Zs", None) is None:
            self._Zs = self._standardized(self._Z)
        H = self._enhancement(self._Z, start, start + k, self._Zs)
        self._H_blocks.append(H)
        if getattr(self, "_column_map", None) is not None:
            H = np.asarray(self._column_map(H), dtype=float)
        if self._sqrt_w is not None:
            H = H * self._sqrt_w
        A, P, Y = self._A, self._pinv, self._Y
        if self._lam > 0.0:
            D = P @ H
            C = H - A @ D
            S = H.T @ C
            S = 0.5 * (S + S.T)
            S[np.diag_indices_from(S)] += self._lam
            Bt = C.T / S[0, 0] if k == 1 else np.linalg.solve(S, C.T)
            P = np.vstack([P - D @ Bt, Bt])
            A = np.hstack([A, H])
        else:
            for j in range(k):
                h = H[:, j : j + 1]
                d = P @ h
                c = h - A @ d
                if np.linalg.norm(c) > GREVILLE_RTOL * max(np.linalg.norm(h), 1e-300):
                    bt = c.T / float((c.T @ c)[0, 0])
                else:
                    bt = (d.T @ P) / (1.0 + float((d.T @ d)[0, 0]))
                P = np.vstack([P - d @ bt, bt])
                A = np.hstack([A, h])
        self._A, self._pinv = A, P
        self.weights = P @ Y
        self.n_enhancement_nodes = start + k
        return self

    def training_enhancement(self) -> list[np.ndarray]:
        """The enhancement columns ``H`` on the training inputs of :meth:`fit` (before any
        ``column_map``), as blocks of the nodes in the order they were added: what
        :meth:`transform` computes there again, without the features."""
        self._check_fitted()
        return list(getattr(self, "_H_blocks", None) or [])

    def predict(self, X: np.ndarray) -> np.ndarray:
        """Predictions ``[Z | H] W`` for inputs ``X`` (n, d_in); returns (n, d_out)."""
        return self.transform(X) @ self.weights

    def training_residual(self) -> float:
        """Root mean square (weighted) training residual of the current model."""
        self._check_fitted()
        return float(np.sqrt(np.mean((self._A @ self.weights - self._Y) ** 2)))

    # -- persistence ------------------------------------------------------------------------------
    def state(self) -> dict[str, np.ndarray]:
        """Arrays that define the fitted *predictor* (not the training matrices)."""
        self._check_fitted()
        out = {
            "z_center": self.z_center,
            "z_scale": self.z_scale,
            "enhancement_weights": self.enhancement_weights[:, : self.n_enhancement_nodes],
            "enhancement_bias": self.enhancement_bias[: self.n_enhancement_nodes],
            "weights": self.weights,
        }
        if self.feature_map is None:
            out.update(
                x_center=self.x_center, x_scale=self.x_scale, feature_weights=self.feature_weights
            )
        return out

    @classmethod
    def from_state(
        cls,
        state: dict[str, np.ndarray],
        config: BLSConfig,
        feature_map: Callable[[np.ndarray], np.ndarray] | None = None,
        seed: int = 0,
    ) -> BroadLearningSystem:
        """Rebuild a predictor from :meth:`state` (it predicts; it cannot grow further)."""
        bls = cls(config, feature_map=feature_map, seed=seed)
        for key, value in state.items():
            setattr(bls, key, np.asarray(value, dtype=float))
        bls.n_enhancement_nodes = int(bls.enhancement_bias.shape[0])
        bls._fitted = True
        bls._A = None  # type: ignore[assignment]
        return bls
