"""The identification's compiled shape columns (fmil_drake.world._ident_kernels) against numpy.

Cheap (synthetic data, no simulation).  Would catch a kernel whose lag recurrence is not
``lfilter``'s or whose saturation differs (its columns, and so the fit, would no longer be
numpy's to the bit), or a ``_ShapeCost`` that stops using the same columns and algebra."""

import numpy as np
import pytest
from scipy.signal import lfilter

from fmil_drake.world._ident_kernels import lagged_saturations
from fmil_drake.world.identification import _ShapeCost, observer_lag_filter


def _record(seed: int = 0, T: int = 4000):
    """A joint speed and a residual made of the model's own lagged columns (shape va 0.03,
    vb 0.1) plus noise; ``r`` is a strided column, as the fit passes it."""
    rng = np.random.default_rng(seed)
    t = np.arange(T) * 0.002
    v = 0.2 * np.sin(2 * np.pi * 0.4 * t) + 0.05 * np.sin(2 * np.pi * 1.3 * t + 1.0)
    lag = observer_lag_filter(150.0, 0.002)
    cols = np.column_stack([-v, -np.clip(v / 0.03, -1, 1), -np.clip(v / 0.1, -1, 1)])
    r = lfilter(*lag, cols, axis=0) @ np.array([5.0, 3.0, 1.5]) + 0.05 * rng.normal(size=T)
    return v, np.column_stack([r, -r])[:, 0], lag


def _numpy_cost(v, r, lag, va, vb):
    """The cost as numpy computes it (the reference the kernel must match to the bit)."""
    speeds = [va] + ([vb] if vb is not None else [])
    A = np.column_stack(
        [lfilter(*lag, -v)] + [lfilter(*lag, -np.clip(v / s, -1, 1)) for s in speeds]
    )
    Ar = A.T @ r
    try:
        x = np.linalg.solve(A.T @ A, Ar)
    except np.linalg.LinAlgError:  # vb beyond every speed: sat(v / vb) is the viscous column
        x = np.linalg.lstsq(A, r, rcond=None)[0]
    return float(r @ r) - float(x @ Ar)


def test_the_kernels_columns_are_lfilters_to_the_bit():
    v, _, (b, a) = _record()
    A = np.zeros((len(v), 3))
    lagged_saturations(v, b[0], b[1], a[1], 0.03, 0.1, A)
    assert np.array_equal(A[:, 1], lfilter(b, a, -np.clip(v / 0.03, -1, 1)))
    assert np.array_equal(A[:, 2], lfilter(b, a, -np.clip(v / 0.1, -1, 1)))
    assert not A[:, 0].any()  # column 0 (the viscous one) is the caller's


@pytest.mark.parametrize("va, vb", [(0.03, 0.1), (0.01, None), (0.2, 0.35), (0.005, 0.5)])
def test_the_compiled_cost_is_numpys_to_the_bit(va, vb):
    v, r, lag = _record()
    cost = _ShapeCost(v, r, lag)
    assert cost(0.02, 0.05) > 0.0  # the buffers are reused: an earlier shape leaves nothing
    assert cost(va, vb) == _numpy_cost(v, r, lag, va, vb)
