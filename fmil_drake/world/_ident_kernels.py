"""Compiled inner loop of the identification's friction-shape search (numba).

:func:`~fmil_drake.world.identification._joint_shape` evaluates its variable-projection cost
some ten thousand times per identification, each a pass over the whole record.  In numpy one
evaluation is two saturations, two ``scipy.signal.lfilter`` calls, a column stack and the
normal equations; here one loop does the same arithmetic in one pass without allocating:
the saturation ``clip(v / speed, -1, 1)``, the first-order lag with ``lfilter``'s own
recurrence (direct form II transposed: ``y = z + b0 x``, ``z = b1 x - a1 y``, so the lagged
columns are the same to the bit), the Gram sums and a small solve.  Only the sums' order
differs from the BLAS products (round-off).  Compiled on first use and cached on disk
(``cache=True``): later processes load it.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def shape_cost(v, r, b0, b1, a1, va, vb, rr):
    """The residual's sum of squares ``rr - x . A^T r`` after the least-squares levels ``x``
    of the lagged columns ``A = [lag(-v), lag(-sat(v / va)), lag(-sat(v / vb))]`` (the last
    left out where ``vb <= 0``); NaN where the normal equations are exactly singular (the
    caller then solves them another way)."""
    m = 3 if vb > 0.0 else 2
    G = np.zeros((3, 3))
    h = np.zeros(3)
    zv = 0.0
    za = 0.0
    zb = 0.0
    g00 = 0.0
    g01 = 0.0
    g02 = 0.0
    g11 = 0.0
    g12 = 0.0
    g22 = 0.0
    h0 = 0.0
    h1 = 0.0
    h2 = 0.0
    for i in range(v.shape[0]):
        vi = v[i]
        ri = r[i]
        xv = -vi
        yv = zv + b0 * xv
        zv = xv * b1 - yv * a1
        xa = -max(min(vi / va, 1.0), -1.0)
        ya = za + b0 * xa
        za = xa * b1 - ya * a1
        g00 += yv * yv
        g01 += yv * ya
        g11 += ya * ya
        h0 += yv * ri
        h1 += ya * ri
        if m == 3:
            xb = -max(min(vi / vb, 1.0), -1.0)
            yb = zb + b0 * xb
            zb = xb * b1 - yb * a1
            g02 += yv * yb
            g12 += ya * yb
            g22 += yb * yb
            h2 += yb * ri
    G[0, 0], G[0, 1], G[0, 2] = g00, g01, g02
    G[1, 0], G[1, 1], G[1, 2] = g01, g11, g12
    G[2, 0], G[2, 1], G[2, 2] = g02, g12, g22
    h[0], h[1], h[2] = h0, h1, h2
    x = h.copy()
    # Gaussian elimination with partial pivoting on the m x m block.
    for k in range(m):
        piv = k
        big = abs(G[k, k])
        for i in range(k + 1, m):
            if abs(G[i, k]) > big:
                big = abs(G[i, k])
                piv = i
        if big == 0.0:
            return np.nan
        if piv != k:
            for j in range(m):
                G[k, j], G[piv, j] = G[piv, j], G[k, j]
            x[k], x[piv] = x[piv], x[k]
        for i in range(k + 1, m):
            f = G[i, k] / G[k, k]
            for j in range(k + 1, m):
                G[i, j] -= f * G[k, j]
            x[i] -= f * x[k]
    for k in range(m - 1, -1, -1):
        acc = x[k]
        for i in range(k + 1, m):
            acc -= G[k, i] * x[i]
        x[k] = acc / G[k, k]
    fit = 0.0
    for k in range(m):
        fit += x[k] * h[k]
    return rr - fit


@njit(cache=True)
def first_order_lag(x, b0, b1, a1):
    """``scipy.signal.lfilter([b0, b1], [1, a1], x)`` of a 1-D ``x``, with its recurrence
    (for the tests' check that :func:`shape_cost` filters as ``lfilter`` does)."""
    y = np.empty_like(x)
    z = 0.0
    for i in range(x.shape[0]):
        y[i] = z + b0 * x[i]
        z = x[i] * b1 - y[i] * a1
    return y
