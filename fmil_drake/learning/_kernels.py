"""Compiled per-sample loops of the obstacle refinement (numba; :mod:`.detour`).

Each refined generation runs the detour target's push step a dozen times and a forcing
column's response once per enhancement node; in numpy these are tens of small array
operations each.  Here they are single loops doing the same arithmetic.  Compiled on first
use and cached on disk (``cache=True``): later processes load them.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def push_steps(d, u, grad, need, normal, has_normal, max_gain):
    """The Gauss-Newton pushes of :func:`~fmil_drake.learning.detour.detour_target`.

    Per sample short of ``need`` (clearance ``d``): the clearance's gradient ``grad`` (in the
    plane of ``normal`` when ``has_normal``) inverted, ``grad / |grad|^2``, times the deficit;
    where the gradient is weaker than ``1 / max_gain``, the escape direction ``u`` moved into
    the plane and scaled by 1 / |in-plane part| (capped at ``max_gain``).  Returns the steps
    (N, 3) (0 where nothing is short), the deficits, their norms, and the first and last
    sample short of ``need`` (-1 when none is)."""
    N = d.shape[0]
    step = np.zeros((N, 3))
    deficit = np.zeros(N)
    size = np.zeros(N)
    weak2 = (1.0 / max_gain) ** 2
    first, last = -1, -1
    for k in range(N):
        df = need - d[k]
        if not df > 0.0:
            continue
        deficit[k] = df
        if first < 0:
            first = k
        last = k
        g0, g1, g2 = grad[k, 0], grad[k, 1], grad[k, 2]
        if has_normal:
            gn = g0 * normal[0] + g1 * normal[1] + g2 * normal[2]
            g0, g1, g2 = g0 - gn * normal[0], g1 - gn * normal[1], g2 - gn * normal[2]
        gg = g0 * g0 + g1 * g1 + g2 * g2
        if gg < weak2:
            v0, v1, v2 = u[k, 0], u[k, 1], u[k, 2]
            if has_normal:
                un = v0 * normal[0] + v1 * normal[1] + v2 * normal[2]
                v0, v1, v2 = v0 - un * normal[0], v1 - un * normal[1], v2 - un * normal[2]
                nv = np.sqrt(v0 * v0 + v1 * v1 + v2 * v2)
                a = max(nv, 1e-12)
                b = max(nv, 1.0 / max_gain)
                v0, v1, v2 = v0 / a / b, v1 / a / b, v2 / a / b
        else:
            s = max(gg, 1e-12)
            v0, v1, v2 = g0 / s, g1 / s, g2 / s
        step[k, 0], step[k, 1], step[k, 2] = v0 * df, v1 * df, v2 * df
        size[k] = np.sqrt(step[k, 0] ** 2 + step[k, 1] ** 2 + step[k, 2] ** 2)
    return step, deficit, size, first, last


@njit(cache=True)
def apply_pushes(y, lo, direction, magnitude):
    """``y[lo:lo + len(direction)] += unit(direction) * magnitude`` (0 where the direction
    vanishes)."""
    for k in range(direction.shape[0]):
        n = np.sqrt(direction[k, 0] ** 2 + direction[k, 1] ** 2 + direction[k, 2] ** 2)
        if n > 1e-12:
            for a in range(3):
                y[lo + k, a] += direction[k, a] / n * magnitude[k]


@njit(cache=True)
def rest_response(F, idx, first, b0, b1, b2, a1, a2, g0, g1):
    """The position from rest of ``F`` (T, m) from sample ``first`` on (the FOH recursion of
    :func:`~fmil_drake.learning.dmp.rest_position_rollout`: its first step, then the
    second-order filter ``lfilter`` runs, in its transposed direct form), at the samples
    ``idx`` (0 before ``first``): :func:`rest_response_rows` with every sample a row."""
    T = F.shape[0]
    return rest_response_rows(F, np.arange(T), T, idx, first, b0, b1, b2, a1, a2, g0, g1)


@njit(cache=True)
def first_nonzero_row(V):
    """The first row of ``V`` (R, m) with a non-zero entry (R when there is none)."""
    for i in range(V.shape[0]):
        for j in range(V.shape[1]):
            if V[i, j] != 0.0:
                return i
    return V.shape[0]


@njit(cache=True)
def rest_response_rows(V, rows, T, idx, first, b0, b1, b2, a1, a2, g0, g1):
    """The position from rest (:func:`rest_response`) of the forcing ``F`` (T, m) that is
    ``V`` (R, m) at the sorted samples ``rows`` (R,) and 0 elsewhere, without making ``F``."""
    R, m = V.shape
    out = np.zeros((idx.shape[0], m))
    start = 0
    while start < R and rows[start] < first:
        start += 1
    for j in range(m):
        ptr = start
        u0 = 0.0
        if ptr < R and rows[ptr] == first:
            u0 = V[ptr, j]
            ptr += 1
        u1 = 0.0
        if ptr < R and rows[ptr] == first + 1:
            u1 = V[ptr, j]
            ptr += 1
        y0 = 0.0
        y1 = g0 * u0 + g1 * u1
        z0 = b1 * u1 - a1 * y1 + b2 * u0 - a2 * y0
        z1 = b2 * u1 - a2 * y1
        i = 0
        while i < idx.shape[0] and idx[i] < first:
            i += 1
        while i < idx.shape[0] and idx[i] <= first + 1:
            out[i, j] = y0 if idx[i] == first else y1
            i += 1
        for n in range(first + 2, T):
            x = 0.0
            if ptr < R and rows[ptr] == n:
                x = V[ptr, j]
                ptr += 1
            yn = z0 + b0 * x
            z0 = z1 + x * b1 - yn * a1
            z1 = x * b2 - yn * a2
            while i < idx.shape[0] and idx[i] == n:
                out[i, j] = yn
                i += 1
    return out


@njit(cache=True)
def rollout_uniform(
    forcing,
    y0,
    v0,
    goal,
    alpha,
    beta,
    tau,
    p00,
    p01,
    p10,
    p11,
    g00,
    g01,
    g10,
    g11,
    b0,
    b1,
    b2,
    a1,
    a2,
):
    """:func:`~fmil_drake.learning.dmp.linear_rollout` on a uniform grid (the FOH step
    ``Phi = [[p00, p01], [p10, p11]]``, ``G0 = [g00, g01]``, ``G1 = [g10, g11]``; the position
    filter ``b / [1, a1, a2]``), the same arithmetic in one loop per column: ``y``, ``yd``,
    ``ydd`` (n, d)."""
    n, d = forcing.shape
    y = np.empty((n, d))
    v = np.empty((n, d))
    ab = alpha * beta
    tau2 = tau**2
    ag = np.empty(d)
    z0 = np.empty(d)
    z1 = np.empty(d)
    for j in range(d):  # the columns side by side: independent recursions
        ag[j] = ab * goal[j]
        u0 = forcing[0, j] + ag[j]
        u1 = forcing[1, j] + ag[j]
        y[0, j] = y0[j]
        v[0, j] = v0[j]
        y[1, j] = p00 * y0[j] + p01 * v0[j] + g00 * u0 + g10 * u1
        v[1, j] = p10 * y0[j] + p11 * v0[j] + g01 * u0 + g11 * u1
        z0[j] = b1 * u1 - a1 * y[1, j] + b2 * u0 - a2 * y[0, j]
        z1[j] = b2 * u1 - a2 * y[1, j]
    if n > 2:
        for k in range(2, n):
            for j in range(d):
                x = forcing[k, j] + ag[j]
                yk = z0[j] + b0 * x
                z0[j] = z1[j] + x * b1 - yk * a1
                z1[j] = x * b2 - yk * a2
                y[k, j] = yk
        for k in range(1, n - 1):
            for j in range(d):
                uk = forcing[k, j] + ag[j]
                un = forcing[k + 1, j] + ag[j]
                v[k, j] = (y[k + 1, j] - y[k, j] * p00 - uk * g00 - un * g10) / p01
        for j in range(d):
            um = forcing[n - 2, j] + ag[j]
            ul = forcing[n - 1, j] + ag[j]
            v[n - 1, j] = p10 * y[n - 2, j] + p11 * v[n - 2, j] + g01 * um + g11 * ul
    ydd = np.empty((n, d))
    for k in range(n):
        for j in range(d):
            ydd[k, j] = (((goal[j] - y[k, j]) * beta - v[k, j]) * alpha + forcing[k, j]) / tau2
            v[k, j] = v[k, j] / tau  # the velocity, in place
    return y, v, ydd


@njit(cache=True)
def gaussians(x, centres, sigma, h, block, tol):
    """``exp(-0.5 ((x[i] - centres[k]) / sigma)^2)`` (M, K), with few exponentials where
    ``x`` is a uniform grid of spacing ``h``: in each block of ``block`` samples that lie
    within ``tol`` of ``x[i0] + j h``, ``g(i0 + j) = g(i0) r^j E_j`` with
    ``r = exp(-z0 h / sigma)`` and ``E_j = exp(-(j h / sigma)^2 / 2)`` (the same exponent
    split in three; relative error ~ ``block`` round-offs); elsewhere the exponential
    itself."""
    M, K = x.shape[0], centres.shape[0]
    out = np.empty((M, K))
    dl = h / sigma
    E = np.empty(block)
    for j in range(block):
        E[j] = np.exp(-0.5 * (j * dl) ** 2)
    g0 = np.empty(K)
    r = np.empty(K)
    rj = np.empty(K)
    i0 = 0
    while i0 < M:
        i1 = min(i0 + block, M)
        uniform = h > 0.0
        for i in range(i0 + 1, i1):
            if abs(x[i] - (x[i0] + (i - i0) * h)) > tol:
                uniform = False
                break
        if uniform:
            for k in range(K):
                z0 = (x[i0] - centres[k]) / sigma
                g0[k] = np.exp(-0.5 * z0 * z0)
                r[k] = np.exp(-z0 * dl)
                rj[k] = 1.0
            for j in range(i1 - i0):
                for k in range(K):
                    out[i0 + j, k] = g0[k] * rj[k] * E[j]
                    rj[k] *= r[k]
        else:
            for i in range(i0, i1):
                for k in range(K):
                    z = (x[i] - centres[k]) / sigma
                    out[i, k] = np.exp(-0.5 * z * z)
        i0 = i1
    return out
