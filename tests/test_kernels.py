"""The refined generation's compiled shortcuts give the numbers of the plain computations.

numpy side (learning/_kernels.py, learning/detour.py): the Gaussian features from few
exponentials, a node column's response from its (rows, values), the first non-zero row, the
pushes' FFT smoothing.  Drake side (world/arm_clearance.py): the bounded minimum along a
sequence of candidate paths (each bounded by what the one before met) and the unrefined
path measured again after another.
"""

from __future__ import annotations

import copy

import numpy as np
import pytest
from scipy.ndimage import gaussian_filter1d

from fmil_drake.learning import _kernels as K
from fmil_drake.learning.detour import LocalFeatures, _smooth
from fmil_drake.learning.dmp import rest_position_rollout, rest_response_coefficients


def test_gaussian_features_on_a_uniform_grid_are_the_exponentials():
    """Would catch a wrong recurrence (ratio, block restart, spacing) or a block across a gap
    taken as uniform: the features equal exp(-z^2 / 2) to ~1e-13 relative, exactly where
    the samples are not uniform."""
    x = np.arange(30001) / 30000.0
    for windows in ([(0.0, 0.42)], [(0.05, 0.2), (0.5, 0.6)]):
        f = LocalFeatures(windows, 40.0, 1.5, 24)
        xr = x[f.support(x)]
        ref = np.exp(-0.5 * ((xr[:, None] - f.centres[None, :]) / f.sigma) ** 2)
        got = f.dense(xr)
        big = ref > 1e-200
        np.testing.assert_allclose(got[big], ref[big], rtol=1e-12, atol=0.0)
        assert np.all(got[~big] <= 1e-190)
    rng = np.random.default_rng(0)
    xs = np.sort(rng.random(500))  # not a grid: the exponentials themselves
    np.testing.assert_array_equal(
        f.dense(xs), np.exp(-0.5 * ((xs[:, None] - f.centres) / f.sigma) ** 2)
    )


def test_a_local_columns_response_is_the_full_forcings():
    """Would catch a shifted or dropped input sample in rest_response_rows: the response
    from (rows, values) is rest_response's of the zero-filled forcing, bit for bit."""
    t = np.arange(4001) * 1e-3
    rng = np.random.default_rng(1)
    rows = np.sort(rng.choice(np.arange(3, 3990), 900, replace=False)).astype(np.int64)
    V = rng.standard_normal((len(rows), 2))
    V[:5] = 0.0  # the first rows zero: the recursion starts later
    idx = np.unique(np.append(np.arange(0, len(t), 20), len(t) - 1))
    j = K.first_nonzero_row(V)
    assert j == 5 and K.first_nonzero_row(np.zeros((4, 2))) == 4
    first = int(rows[j]) - 1
    coeffs = rest_response_coefficients(t[first:], 4.0, 25.0, 6.25)
    F = np.zeros((len(t), 2))
    F[rows] = V
    np.testing.assert_array_equal(
        K.rest_response_rows(V, rows, len(t), idx, first, *coeffs),
        K.rest_response(F, idx, first, *coeffs),
    )
    # ... and both the numpy rollout's (the recursion itself, not only its two forms).
    y = rest_position_rollout(t[first:], F[first:], 4.0, 25.0, 6.25)
    ref = np.zeros((len(idx), 2))
    ref[idx >= first] = y[idx[idx >= first] - first]
    np.testing.assert_allclose(K.rest_response(F, idx, first, *coeffs), ref, rtol=0, atol=1e-12)


def test_the_pushes_smoothing_is_the_gaussian_filter():
    """Would catch a transform too short (wrapped sums) or a misplaced output window:
    _smooth is gaussian_filter1d (nearest, truncate 4) to round-off, short inputs too."""
    rng = np.random.default_rng(2)
    for n, sigma in ((853, 49.03), (40, 98.05), (3, 12.0), (1, 5.0)):
        a = rng.random((n, 3))
        ref = gaussian_filter1d(a, sigma, axis=0, mode="nearest", truncate=4.0)
        np.testing.assert_allclose(_smooth(a, sigma), ref, rtol=0, atol=1e-14)


def test_bounded_minima_along_candidates_and_the_path_again(scenario):
    """Would catch a bound that remembers too much (a candidate's minimum missed) or a kept
    path restored wrongly: along a sequence of candidate paths, each near the one before,
    min_clearance is the full evaluation's minimum over the moved rows; measuring the first
    path in full again afterwards gives its first numbers exactly."""
    from fmil_drake.io.scenario import ObstacleConfig
    from fmil_drake.world.arm_clearance import arm_clearance_for

    s = copy.deepcopy(scenario)
    s.obstacles = [ObstacleConfig(center=[0.35, 0.05, 0.40], radius=0.05)]
    arm = arm_clearance_for(s.cell())
    fresh = arm_clearance_for(s.cell())
    c = np.asarray(s.board.center)
    path = c + np.outer(np.linspace(-0.08, 0.08, 600), [0.0, 1.0, 0.6])
    d0 = arm.clearance(path)[0].copy()
    target = path + np.outer(
        0.012 * np.exp(-0.5 * ((np.arange(600) - 300) / 50.0) ** 2), [0, 1, 0]
    )
    # the stored rows become the target's, as after a detour target's pushes
    arm.clearance_gradient(target, below=float(d0.max()) + 1.0)
    # bumps that move, grow and shrink: rows met before, rows new to the sequence
    for amp, at, width in (
        (0.002, 280, 45.0),
        (0.009, 330, 30.0),
        (0.004, 250, 90.0),
        (0.011, 300, 20.0),
        (0.003, 300, 120.0),
        (0.0085, 270, 40.0),
    ):
        bump = amp * np.exp(-0.5 * ((np.arange(600) - at) / width) ** 2)
        moved = path + np.outer(np.where(bump > 1e-7, bump, 0.0), [0.0, 1.0, 0.0])
        rows = np.flatnonzero(np.abs(moved - target).max(axis=1) > 0)
        d_true = fresh.clearance(moved)[0][rows]
        assert arm.min_clearance(moved[rows], warm_rows=rows) == pytest.approx(
            d_true.min(), abs=1e-9
        )
        # what it remembers: lower bounds of the clearances at these positions, exact where
        # it solved them (at least the first pass's 16)
        known_d, known_p = arm._known
        assert np.all(known_d[rows] <= d_true + 1e-9)
        assert np.isclose(known_d[rows], d_true, rtol=0, atol=1e-9).sum() >= 16
        np.testing.assert_array_equal(known_p[rows], arm._project(moved[rows]))
    np.testing.assert_array_equal(arm.clearance(path)[0], d0)
