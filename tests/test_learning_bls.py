"""Broad Learning System (paper Eq. 16-17): incremental Greville update = retraining."""

from __future__ import annotations

import numpy as np
import pytest

from fmil_drake.learning.bls import BLSConfig, BroadLearningSystem


def target(X: np.ndarray) -> np.ndarray:
    return np.column_stack(
        [np.sin(2.0 * X[:, 0]) + X[:, 1] ** 2, np.tanh(3.0 * X[:, 0] * X[:, 1])]
    )


@pytest.fixture
def data():
    rng = np.random.default_rng(42)
    X = rng.uniform(-1.0, 1.0, (400, 2))
    Xt = rng.uniform(-1.0, 1.0, (300, 2))
    return X, target(X), Xt, target(Xt)


def rel(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.linalg.norm(a - b) / np.linalg.norm(b))


@pytest.mark.parametrize("reg", [1e-6, 0.0])
def test_incremental_equals_retrained(data, reg: float) -> None:
    X, Y, Xt, _ = data
    cfg = BLSConfig(
        n_feature_groups=4,
        nodes_per_group=5,
        n_enhancement_nodes=1,
        regularization=reg,
        enhancement_scale=2.0,
    )
    inc = BroadLearningSystem(cfg, seed=7).fit(X, Y)
    for k in (1, 3, 5, 10, 20):
        inc.add_enhancement_nodes(k)
    assert inc.n_enhancement_nodes == 40
    full = BroadLearningSystem(
        BLSConfig(**{**cfg.__dict__, "n_enhancement_nodes": 40}), seed=7
    ).fit(X, Y)
    assert rel(inc.predict(Xt), full.predict(Xt)) < 1e-6
    assert rel(inc.predict(X), full.predict(X)) < 1e-6


def test_enhancement_nodes_learn_the_known_answer(data) -> None:
    X, Y, Xt, Yt = data
    cfg = BLSConfig(
        n_feature_groups=4,
        nodes_per_group=5,
        n_enhancement_nodes=1,
        regularization=1e-6,
        enhancement_scale=2.0,
    )
    bls = BroadLearningSystem(cfg, seed=3).fit(X, Y)
    err_1 = rel(bls.predict(Xt), Yt)
    bls.add_enhancement_nodes(99)
    err_100 = rel(bls.predict(Xt), Yt)
    assert err_1 > 0.2  # linear features + one node cannot represent the target
    assert err_100 < 0.02
    assert err_100 < 0.1 * err_1


def ridge_lstsq(
    A: np.ndarray, Y: np.ndarray, lam: float, w: np.ndarray | None = None
) -> np.ndarray:
    """argmin_W sum_i w_i |A_i W - Y_i|^2 + lam |W|^2 by numpy's lstsq on the stacked system
    (minimum-norm solution for lam = 0), independent of the BLS's own solver."""
    sw = np.ones((A.shape[0], 1)) if w is None else np.sqrt(w)[:, None]
    n = A.shape[1]
    M = np.vstack([sw * A, np.sqrt(lam) * np.eye(n)])
    R = np.vstack([sw * Y, np.zeros((n, Y.shape[1]))])
    return np.linalg.lstsq(M, R, rcond=None)[0]


@pytest.mark.parametrize("reg, weighted", [(1e-6, False), (1e-6, True), (0.0, False)])
def test_grown_weights_are_the_least_squares_solution(data, reg: float, weighted: bool) -> None:
    """After Greville additions the output weights are the (ridge, weighted) least-squares
    solution on the model's own [Z | H] (rank 23 of 40: linear features of 2-D inputs), solved
    directly with numpy; for lam = 0 the minimum-norm one."""
    X, Y, _, _ = data
    w = np.linspace(0.5, 2.0, X.shape[0]) if weighted else None
    cfg = BLSConfig(
        n_feature_groups=4,
        nodes_per_group=5,
        n_enhancement_nodes=1,
        regularization=reg,
        enhancement_scale=2.0,
    )
    bls = BroadLearningSystem(cfg, seed=7).fit(X, Y, w)
    for k in (1, 3, 5, 10):
        bls.add_enhancement_nodes(k)
    A = bls.transform(X)
    assert A.shape == (X.shape[0], 20 + 20)
    W = ridge_lstsq(A, Y, reg * X.shape[0], w)
    # 5e-11 measured
    np.testing.assert_allclose(bls.weights, W, rtol=0, atol=1e-9 * np.abs(W).max())
    sw = np.ones((X.shape[0], 1)) if w is None else np.sqrt(w)[:, None]
    assert bls.training_residual() == pytest.approx(
        np.sqrt(np.mean((sw * (A @ W - Y)) ** 2)), rel=1e-9
    )
    assert np.allclose(bls.predict(X), A @ W, rtol=0, atol=1e-7 * np.abs(Y).max())


def test_greville_second_branch(data) -> None:
    """More columns than samples: every new column lies in range(A), so C = 0 (second branch)."""
    rng = np.random.default_rng(0)
    X = rng.uniform(-1.0, 1.0, (25, 2))
    Y = target(X)
    Xt = rng.uniform(-1.0, 1.0, (50, 2))
    cfg = BLSConfig(
        n_feature_groups=6,
        nodes_per_group=5,
        n_enhancement_nodes=2,
        regularization=0.0,
        feature_activation="tanh",
    )
    inc = BroadLearningSystem(cfg, seed=1).fit(X, Y)
    A = inc.transform(X)
    assert np.linalg.matrix_rank(A) == X.shape[0]  # full row rank already
    inc.add_enhancement_nodes(6)
    full = BroadLearningSystem(
        BLSConfig(**{**cfg.__dict__, "n_enhancement_nodes": 8}), seed=1
    ).fit(X, Y)
    # minimum-norm solutions agree off the training set too
    assert rel(inc.predict(Xt), full.predict(Xt)) < 1e-6
    assert np.allclose(inc.weights, full.weights, atol=1e-8 * np.abs(full.weights).max())


def test_seed_and_generator_reproducible(data) -> None:
    X, Y, Xt, _ = data
    a = BroadLearningSystem(seed=5).fit(X, Y).predict(Xt)
    b = BroadLearningSystem(seed=5).fit(X, Y).predict(Xt)
    c = BroadLearningSystem(seed=6).fit(X, Y).predict(Xt)
    assert np.array_equal(a, b) and not np.allclose(a, c)
    g1 = BroadLearningSystem(seed=np.random.default_rng(9)).fit(X, Y).predict(Xt)
    g2 = BroadLearningSystem(seed=np.random.default_rng(9)).fit(X, Y).predict(Xt)
    assert np.array_equal(g1, g2)


def test_sample_weights_and_feature_map(data) -> None:
    X, Y, Xt, _ = data
    fmap = lambda x: np.column_stack([x, x**2, np.ones(len(x))])  # noqa: E731
    w = np.linspace(0.5, 2.0, X.shape[0])
    inc = BroadLearningSystem(
        feature_map=fmap, n_enhancement_nodes=1, regularization=1e-6, seed=2
    ).fit(X, Y, w)
    inc.add_enhancement_nodes(5)
    full = BroadLearningSystem(
        feature_map=fmap, n_enhancement_nodes=6, regularization=1e-6, seed=2
    ).fit(X, Y, w)
    assert rel(inc.predict(Xt), full.predict(Xt)) < 1e-6


def test_bls_errors(data) -> None:
    X, Y, _, _ = data
    with pytest.raises(RuntimeError, match="not fitted"):
        BroadLearningSystem().predict(X)
    with pytest.raises(ValueError, match="samples"):
        BroadLearningSystem().fit(X, Y[:10])
    with pytest.raises(TypeError, match="unknown BLS parameter"):
        BroadLearningSystem(n_nodes=3)
    with pytest.raises(ValueError, match="positive integer"):
        BroadLearningSystem().fit(X, Y).add_enhancement_nodes(0)
