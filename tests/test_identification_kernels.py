"""The identification's compiled shape cost (fmil_drake.world._ident_kernels) against numpy.

Cheap (synthetic data, no simulation).  Would catch a kernel whose lag recurrence is not
``lfilter``'s (the lagged columns would differ in more than the last bits), whose saturation,
Gram sums or solve are wrong, or a ``_ShapeCost`` that stops using the same columns."""

import numpy as np
import pytest
from scipy.signal import lfilter

from fmil_drake.world._ident_kernels import first_order_lag
from fmil_drake.world.identification import _ShapeCost, observer_lag_filter


def _record(seed: int = 0, T: int = 4000):
    """A smooth joint speed and a residual made of the model's own lagged columns (true
    shape va 0.03, vb 0.1) plus noise: the fitted cost is far below ``r . r``, where the
    cancellation makes round-off show."""
    rng = np.random.default_rng(seed)
    t = np.arange(T) * 0.002
    v = 0.2 * np.sin(2 * np.pi * 0.4 * t) + 0.05 * np.sin(2 * np.pi * 1.3 * t + 1.0)
    lag = observer_lag_filter(150.0, 0.002)
    cols = np.column_stack([-v, -np.clip(v / 0.03, -1, 1), -np.clip(v / 0.1, -1, 1)])
    r = lfilter(*lag, cols, axis=0) @ np.array([5.0, 3.0, 1.5]) + 0.05 * rng.normal(size=T)
    return v, r, lag


def test_the_kernels_lag_is_lfilters_to_the_bit():
    v, _, (b, a) = _record()
    x = -np.clip(v / 0.03, -1, 1)
    assert np.array_equal(first_order_lag(x, b[0], b[1], a[1]), lfilter(b, a, x))


@pytest.mark.parametrize("va, vb", [(0.03, 0.1), (0.01, None), (0.2, 0.35), (0.005, 0.5)])
def test_the_compiled_cost_is_numpys_to_round_off(va, vb):
    v, r, lag = _record()
    cost = _ShapeCost(v, r, lag)
    compiled, reference = cost(va, vb), cost._numpy(va, vb)
    assert compiled == pytest.approx(reference, rel=1e-9, abs=1e-12 * cost.rr)
    assert _ShapeCost(v, r, None)(va, vb) > 0.0  # the numpy path without a lag still runs
