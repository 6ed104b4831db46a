"""BLS-augmented forcing term (paper Eq. 18-25), refined by incremental enhancement nodes.

The paper extends the DMP forcing term with enhancement features ``chi_j(s) = zeta(Phi(s) W_j +
gamma_j)`` computed from a retained subset of the Gaussian basis, so that the new forcing term is
the old one plus a learned compensation (Eq. 23)::

    f_new(s) = f(s) + Delta C(s),        Delta C(s) = Omega_new^T Xi_E(s)

and nodes are added until the reproduced trajectory meets a target.  Implemented here as a
:class:`~fmil_drake.learning.bls.BroadLearningSystem` on the normalized time ``x``:

* feature nodes ``Z(x)``: ``n_features`` normalized Gaussians in the phase, a coarse subset of the
  DMP's basis (``Psi`` restricted to every k-th centre, widened to the new spacing);
* enhancement nodes ``H_j(x) = zeta(Z(x) W_j + gamma_j)`` with random ``W_j, gamma_j``;
* the compensation carries the phase factor on every term, ``Delta C(x) = s(x) [Z | H] Omega``, so
  it vanishes as ``s -> 0`` and goal convergence is kept;
* weights by ridge least squares on the target ``Delta C_D`` (Eq. 25-26), fitted as
  ``[Z | H] Omega ~ Delta C_D / s`` with sample weights ``s^2`` (the error of Delta C itself).

The paper's normalization by ``Pi = sum psi + sum chi`` (Eq. 19-21) is not used: it makes every
column depend on every node, which rules out the exact Greville increment (see
docs/DESIGN.md).  With a plane normal the compensation is projected into the plane.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from .bls import BLSConfig, BroadLearningSystem
from .phase import CanonicalSystem, GaussianBasis

__all__ = ["AugmentationConfig", "AugmentedForcing", "refine_until", "RefinementStep"]


@dataclass(frozen=True)
class AugmentationConfig:
    """Parameters of the BLS compensation term (defaults in brackets)."""

    n_features: int = 20  #: coarse Gaussian feature nodes n_z [20]
    feature_width: float = 1.0  #: their width in units of their spacing [1]
    initial_nodes: int = 1  #: enhancement nodes to start with [1, the paper's]
    max_nodes: int = 60  #: give up refining beyond this many enhancement nodes [60]
    nodes_per_step: int = 1  #: nodes added per refinement step [1]
    regularization: float = 1e-6  #: ridge lambda per sample [1e-6]
    #: std of the enhancement pre-activation (sharpness of the nodes) [4]
    enhancement_scale: float = 4.0
    activation: str = "tanh"  #: enhancement activation zeta [tanh]
    seed: int = 0  #: seed of the random enhancement weights [0]
    #: the feature nodes take part in the output (False: the enhancement nodes alone) [True]
    include_features: bool = True
    #: every node is 0 where all features are 0 (local features: local compensation) [False]
    anchored: bool = False


class AugmentedForcing:
    """Learned compensation ``Delta C(x) = s(x) [Z(x) | H(x)] Omega`` (paper Eq. 18-25)."""

    def __init__(
        self,
        canonical: CanonicalSystem,
        n_dims: int,
        config: AugmentationConfig | None = None,
        plane_normal: np.ndarray | None = None,
        features=None,
    ) -> None:
        """``features``: an object with ``dense(x) -> (n, n_z)`` replacing the coarse normalized
        Gaussians (e.g. :class:`~fmil_drake.learning.detour.LocalFeatures`)."""
        self.config = config or AugmentationConfig()
        self.canonical = canonical
        self.n_dims = int(n_dims)
        self.plane_normal = None if plane_normal is None else _unit(plane_normal)
        self.features = (
            features
            if features is not None
            else GaussianBasis(self.config.n_features, canonical, self.config.feature_width)
        )
        self.bls = BroadLearningSystem(
            BLSConfig(
                n_enhancement_nodes=self.config.initial_nodes,
                regularization=self.config.regularization,
                enhancement_activation=self.config.activation,
                enhancement_scale=self.config.enhancement_scale,
                include_features=self.config.include_features,
                anchored_enhancement=self.config.anchored,
                standardize_features=not self.config.anchored,
            ),
            feature_map=self._feature_map,
            seed=self.config.seed,
        )

    def _feature_map(self, X: np.ndarray) -> np.ndarray:
        return self.features.dense(np.asarray(X, dtype=float)[:, 0])

    @property
    def n_nodes(self) -> int:
        """Number of enhancement nodes."""
        return self.bls.n_enhancement_nodes

    def fit(
        self, x: np.ndarray, target: np.ndarray, sample_weight: np.ndarray | None = None
    ) -> AugmentedForcing:
        """Fit the compensation to ``target`` ``Delta C_D`` (M, D) at normalized times ``x``
        (M,)."""
        x = np.asarray(x, dtype=float).reshape(-1)
        target = np.asarray(target, dtype=float).reshape(x.shape[0], self.n_dims)
        s = self.canonical.phase(x)
        w = s**2 if sample_weight is None else s**2 * np.asarray(sample_weight, dtype=float)
        self.bls.fit(x[:, None], target / s[:, None], sample_weight=w)
        return self

    def fit_response(
        self, x: np.ndarray, response: Callable[[np.ndarray], np.ndarray], target: np.ndarray
    ) -> AugmentedForcing:
        """Fit the compensation so that the *motion* it produces matches ``target``.

        ``x`` (T,) are the normalized times of the whole rollout; ``response(F)`` maps
        forcing columns F (T, m) to the motion they produce, sampled at the fit rows (M, m),
        a linear map (the DMP's transformation system from rest); ``target`` (M, D) the
        motion change wanted there (Eq. 25's objective weighted by the rollout).  Greville
        increments stay exact: each new node's column goes through ``response`` too."""
        x = np.asarray(x, dtype=float).reshape(-1)
        s = self.canonical.phase(x)[:, None]
        if self._local():
            # Anchored nodes on local features: the columns are computed where the features
            # are (support) and 0 elsewhere, as the compensation (:meth:`frozen`) is; the
            # ridge term stays that of all the rollout's samples.
            where = np.flatnonzero(self.features.support(x))
            rows = where  # one window: a slice, not a gather (the same numbers)
            if where.size and where[-1] - where[0] + 1 == where.size:
                rows = slice(int(where[0]), int(where[-1]) + 1)
            sr = s[rows]
            self._fit_grid = (x, rows, sr)  # :meth:`frozen` at these times reuses them

            at_rows = getattr(response, "at_rows", None)  # the same map, without F

            def column_map(A: np.ndarray) -> np.ndarray:
                if at_rows is not None:
                    return at_rows(where, sr * A)
                F = np.zeros((x.shape[0], A.shape[1]))
                F[rows] = sr * A
                return response(F)

            self.bls.fit(
                x[rows, None],
                np.asarray(target, dtype=float),
                column_map=column_map,
                ridge_samples=x.shape[0],
            )
            return self
        self.bls.fit(
            x[:, None], np.asarray(target, dtype=float), column_map=lambda A: response(s * A)
        )
        return self

    def _local(self) -> bool:
        """Anchored enhancement nodes alone on features with a support: 0 away from it."""
        return (
            getattr(self.features, "support", None) is not None
            and self.config.anchored
            and not self.config.include_features
        )

    def fitted_response(self) -> np.ndarray:
        """After :meth:`fit_response`: the motion change (M, D) the compensation produces at
        the fit rows (in the plane, with a plane normal)."""
        out = self.bls._A @ self.bls.weights
        if self.plane_normal is not None:
            out = out - np.outer(out @ self.plane_normal, self.plane_normal)
        return out

    def add_nodes(self, k: int | None = None) -> AugmentedForcing:
        """Add enhancement nodes (Greville increment, Eq. 17); default
        ``config.nodes_per_step``."""
        self.bls.add_enhancement_nodes(self.config.nodes_per_step if k is None else k)
        return self

    def __call__(self, x: np.ndarray) -> np.ndarray:
        """Compensation ``Delta C`` (n, D) at normalized times ``x``."""
        x = np.asarray(x, dtype=float).reshape(-1)
        out = self.canonical.phase(x)[:, None] * self.bls.predict(x[:, None])
        if self.plane_normal is not None:
            out -= np.outer(out @ self.plane_normal, self.plane_normal)
        return out

    def frozen(self) -> Callable[[np.ndarray], np.ndarray]:
        """The compensation as it is now (later nodes do not change it): ``x -> Delta C``."""
        bls, n = self.bls, self.n_nodes
        weights = bls.weights.copy()
        normal = self.plane_normal

        support = getattr(self.features, "support", None)
        local = self._local()
        grid = getattr(self, "_fit_grid", None) if local else None
        blocks = bls.training_enhancement() if grid is not None else None

        def on_grid(x: np.ndarray) -> np.ndarray | None:
            """At the fit's own times: the compensation on its support rows, from the
            fit's enhancement columns (not computed again); None at other times."""
            if grid is None or x.shape != grid[0].shape or not np.array_equal(x, grid[0]):
                return None
            H = np.hstack(blocks)[:, :n]
            part = grid[2] * (H @ weights)
            if normal is not None:  # 0 elsewhere: projected where it is not
                part -= np.outer(part @ normal, normal)
            return part

        def add_into(x: np.ndarray, f: np.ndarray) -> None:
            """``f += compensation(x)`` (0 off the support: only the support rows)."""
            x = np.asarray(x, dtype=float).reshape(-1)
            part = on_grid(x)
            if part is None:
                f += compensation(x)
            else:
                f[grid[1]] += part

        def compensation(x: np.ndarray) -> np.ndarray:
            x = np.asarray(x, dtype=float).reshape(-1)
            out = np.zeros((x.shape[0], self.n_dims))
            part = on_grid(x)
            if part is not None:
                out[grid[1]] = part
                return out
            rows = support(x) if local else slice(None)  # anchored local nodes: 0 elsewhere
            xr = x[rows]
            Z = bls._features(xr[:, None])
            H = bls._enhancement(Z, 0, n)
            A = np.hstack([Z, H]) if bls.config.include_features else H
            out[rows] = self.canonical.phase(xr)[:, None] * (A @ weights)
            if normal is not None:
                out -= np.outer(out @ normal, normal)
            return out

        compensation.add_into = add_into  # type: ignore[attr-defined]
        return compensation

    def state(self) -> dict[str, np.ndarray]:
        st = {f"bls_{k}": v for k, v in self.bls.state().items()}
        if self.plane_normal is not None:
            st["plane_normal"] = self.plane_normal
        return st

    @classmethod
    def from_state(
        cls,
        state: dict[str, np.ndarray],
        canonical: CanonicalSystem,
        n_dims: int,
        config: AugmentationConfig,
    ) -> AugmentedForcing:
        aug = cls(canonical, n_dims, config, state.get("plane_normal"))
        bls_state = {k[4:]: v for k, v in state.items() if k.startswith("bls_")}
        aug.bls = BroadLearningSystem.from_state(
            bls_state, aug.bls.config, aug._feature_map, config.seed
        )
        return aug


def _unit(v: np.ndarray) -> np.ndarray:
    v = np.asarray(v, dtype=float).reshape(-1)
    n = float(np.linalg.norm(v))
    if not np.isfinite(n) or n < 1e-12:
        raise ValueError(f"plane normal must be a non-zero finite vector, got {v}")
    return v / n


@dataclass(frozen=True)
class RefinementStep:
    """One entry of a refinement history: enhancement nodes and the metric they reached."""

    nodes: int
    metric: float


@dataclass
class RefinementResult:
    history: list[RefinementStep] = field(default_factory=list)
    met: bool = False


def refine_until(
    aug: AugmentedForcing,
    metric: Callable[[AugmentedForcing], float],
    target: float,
    max_nodes: int | None = None,
) -> RefinementResult:
    """Add enhancement nodes until ``metric(aug) >= target`` or ``max_nodes`` is reached.

    Returns the history ``[(nodes, metric), ...]`` (the paper's Fig. 4d) and whether it was met.
    """
    limit = aug.config.max_nodes if max_nodes is None else int(max_nodes)
    result = RefinementResult()
    while True:
        value = float(metric(aug))
        result.history.append(RefinementStep(aug.n_nodes, value))
        if value >= target:
            result.met = True
            return result
        if aug.n_nodes >= limit:
            return result
        aug.add_nodes(min(aug.config.nodes_per_step, limit - aug.n_nodes))
