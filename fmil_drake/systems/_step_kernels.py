"""Compiled per-step arithmetic of the momentum observer and the simulated teacher (numba;
:mod:`.momentum_observer`, :mod:`.teacher`).

Per update the observer's integration, its friction compensation and the tip-force solve,
and the teacher's impedance torque, are a few dozen operations on 3- and 6-vectors, each of
which costs more as a numpy call than its arithmetic; here they are loops doing the same
arithmetic.  Drake's multibody calls, the port evaluations and the state reads and writes
stay in the systems.  Compiled on first use and cached on disk (``cache=True``): later
processes load them.  (One module: numba's disk cache does not see changes to a compiled
function that another file's function calls.)
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True)
def joint_friction(w, i, viscous, zones, levels, offset):
    """Joint ``i``'s friction torque at velocity ``w``, as
    :meth:`~fmil_drake.world.sensing.FrictionModel.torque` (its terms as arrays: ``zones``
    and ``levels`` (2, n) the half-widths and levels of its two saturations)."""
    z0 = max(min(w / zones[0, i], 1.0), -1.0) * levels[0, i]
    z1 = max(min(w / zones[1, i], 1.0), -1.0) * levels[1, i]
    return -(viscous[i] * w + z0 + z1 + offset[i])


@njit(cache=True)
def smallest_eigenvalue_sym3(a, b, c, d, e, f):
    """Smallest eigenvalue of the symmetric 3x3 matrix [[a, d, f], [d, b, e], [f, e, c]]."""
    p1 = d * d + e * e + f * f
    m = (a + b + c) / 3.0
    if p1 == 0.0:
        return min(a, min(b, c))
    p = math.sqrt(((a - m) ** 2 + (b - m) ** 2 + (c - m) ** 2 + 2.0 * p1) / 6.0)
    # det((A - m I) / p) / 2, clipped to [-1, 1] against round-off.
    B00, B11, B22 = (a - m) / p, (b - m) / p, (c - m) / p
    r = 0.5 * (
        B00 * (B11 * B22 - (e / p) ** 2)
        - (d / p) * ((d / p) * B22 - (e / p) * (f / p))
        + (f / p) * ((d / p) * (e / p) - B11 * (f / p))
    )
    phi = math.acos(min(1.0, max(-1.0, r))) / 3.0
    return m + 2.0 * p * math.cos(phi + 2.0 * math.pi / 3.0)


@njit(cache=True)
def tip_force(J, tau, max_damping, singular_threshold, out):
    """``out`` = (J J^T + mu^2 I)^-1 J tau (:func:`~.momentum_observer.damped_tip_force`)."""
    n = J.shape[1]
    a00 = a01 = a02 = a11 = a12 = a22 = 0.0
    b0 = b1 = b2 = 0.0
    for k in range(n):
        j0, j1, j2 = J[0, k], J[1, k], J[2, k]
        a00 += j0 * j0
        a01 += j0 * j1
        a02 += j0 * j2
        a11 += j1 * j1
        a12 += j1 * j2
        a22 += j2 * j2
        t = tau[k]
        b0 += j0 * t
        b1 += j1 * t
        b2 += j2 * t
    thr2 = singular_threshold * singular_threshold
    c00 = c01 = c02 = det = 0.0
    for attempt in range(2):
        c00 = a11 * a22 - a12 * a12
        c01 = a02 * a12 - a01 * a22
        c02 = a01 * a12 - a02 * a11
        det = a00 * c00 + a01 * c01 + a02 * c02
        trace = a00 + a11 + a22
        if attempt == 1 or det >= thr2 * 0.25 * trace * trace:
            break
        s_min2 = max(smallest_eigenvalue_sym3(a00, a11, a22, a01, a12, a02), 0.0)
        if s_min2 >= thr2:
            break
        mu2 = max_damping * max_damping * (1.0 - s_min2 / thr2)
        a00, a11, a22 = a00 + mu2, a11 + mu2, a22 + mu2
    c11 = a00 * a22 - a02 * a02
    c12 = a01 * a02 - a00 * a12
    c22 = a00 * a11 - a01 * a01
    out[0] = (c00 * b0 + c01 * b1 + c02 * b2) / det
    out[1] = (c01 * b0 + c11 * b1 + c12 * b2) / det
    out[2] = (c02 * b0 + c12 * b1 + c22 * b2) / det


@njit(cache=True)
def observer_step(
    M,
    u,
    x,
    tau,
    r_prev,
    old,
    gain,
    dt,
    trapezoid,
    friction,
    viscous,
    zones,
    levels,
    offset,
    J,
    max_damping,
    singular_threshold,
    internal,
    r,
    force,
):
    """One update of :class:`~.momentum_observer.MomentumObserver` (its ``_update``): from the
    mass matrix ``M`` and ``u = tau_g - C v`` at the step's end state ``x = [q; v]``, the
    applied torque ``tau``, the last estimate ``r_prev`` and the integrator's memory ``old``
    ([I; u; v; M row-major] of the step's start), writes the new memory into ``internal``,
    the estimate into ``r`` and the tip force (tip Jacobian ``J``) into ``force``.  With
    ``friction``, the friction model's torque (:class:`~fmil_drake.world.sensing.
    FrictionModel`: ``viscous``, its zones' half-widths ``zones`` and levels ``levels``,
    ``offset``) at the step's mean velocity is added to ``tau``."""
    n = r.shape[0]
    vsum = np.empty(n)
    for i in range(n):
        vsum[i] = (x[n + i] + old[2 * n + i]) * 0.5
    tau_c = np.empty(n)
    for i in range(n):
        t = tau[i]
        if friction:
            t = joint_friction(vsum[i], i, viscous, zones, levels, offset) + t
        tau_c[i] = t
    half_dt = 0.5 * dt
    for i in range(n):
        s = 0.0
        p = 0.0
        for j in range(n):
            vj = x[n + j]
            s += (M[i, j] - old[3 * n + i * n + j]) * (vsum[j] if trapezoid else vj)
            p += M[i, j] * vj
        if trapezoid:
            # I_k = I_prev + dt tau + dt/2 (u + u_prev + r_prev) + dM (v + v_prev)/2
            I_k = old[i] + half_dt * old[n + i] + half_dt * u[i] + half_dt * r_prev[i]
            I_k += dt * tau_c[i]
            I_k += s
            ri = gain[i] * (p - I_k)
            I_k += half_dt * ri
        else:
            # Drake's semi-implicit Euler step: I_k = I_prev + dt (tau + u_prev + r_prev) + dM v
            I_k = (old[n + i] + r_prev[i] + tau_c[i]) * dt + old[i] + s
            ri = gain[i] * (p - I_k)
        internal[i] = I_k
        r[i] = ri
        internal[n + i] = u[i]
        internal[2 * n + i] = x[n + i]
        for j in range(n):
            internal[3 * n + i * n + j] = M[i, j]
    tip_force(J, r, max_damping, singular_threshold, force)


@njit(cache=True)
def friction_normal_push(J, v, viscous, zones, levels, offset, normal, max_cond2):
    """``normal . F_f`` of the tip wrench [m; F_f] that the friction torque at ``v``
    (:class:`~fmil_drake.world.sensing.FrictionModel`'s terms) amounts to, J^T [m; F_f] =
    tau_f, by LU with partial pivoting; and whether it is valid: False where a pivot is zero
    or ||J||_F^2 ||J^-1||_F^2 reaches ``max_cond2`` (the caller then solves by least
    squares, whose cut-off it keeps)."""
    n = J.shape[1]
    # [J^T | tau_f | I], eliminated in place.
    A = np.empty((n, 2 * n + 1))
    for i in range(n):
        A[i, n] = joint_friction(v[i], i, viscous, zones, levels, offset)
        for j in range(n):
            A[i, j] = J[j, i]
            A[i, n + 1 + j] = 1.0 if i == j else 0.0
    norm2 = 0.0
    for i in range(6):
        for j in range(n):
            norm2 += J[i, j] * J[i, j]
    for c in range(n):
        p = c
        for i in range(c + 1, n):
            if abs(A[i, c]) > abs(A[p, c]):
                p = i
        if A[p, c] == 0.0:
            return 0.0, False
        if p != c:
            for j in range(2 * n + 1):
                A[c, j], A[p, j] = A[p, j], A[c, j]
        for i in range(c + 1, n):
            f = A[i, c] / A[c, c]
            if f != 0.0:
                for j in range(c, 2 * n + 1):
                    A[i, j] -= f * A[c, j]
    for c in range(n - 1, -1, -1):
        for j in range(n, 2 * n + 1):
            s = A[c, j]
            for k in range(c + 1, n):
                s -= A[c, k] * A[k, j]
            A[c, j] = s / A[c, c]
    inv2 = 0.0
    for i in range(n):
        for j in range(n + 1, 2 * n + 1):
            inv2 += A[i, j] * A[i, j]
    if not norm2 * inv2 < max_cond2:
        return 0.0, False
    return normal[0] * A[3, n] + normal[1] * A[4, n] + normal[2] * A[5, n], True


@njit(cache=True)
def teacher_torque(
    X, J, x, g, wrench_gain, wrench_ref, axial_gain, normal, push, joint_ref, joint_gain, out
):
    """The teacher's joint torque (:meth:`~.teacher.CartesianImpedanceTeacher._torque`) into
    ``out``: from the tip pose ``X`` (4x4), its spatial Jacobian ``J`` (rows [w; v]), the
    state ``x = [q; v]``, the generalized gravity forces ``g`` and the pushing force's part
    ``push`` beyond the reference (N, along -normal), with the system's gains."""
    n = out.shape[0]
    z = np.empty(12)  # [axis; p; omega; pdot]
    for i in range(3):
        z[i] = X[i, 2]
        z[3 + i] = X[i, 3]
    for i in range(6):
        s = 0.0
        for j in range(n):
            s += J[i, j] * x[n + j]
        z[6 + i] = s
    W = np.empty(6)
    for i in range(6):
        s = 0.0
        for j in range(12):
            s += wrench_gain[i, j] * z[j]
        W[i] = s + wrench_ref[i]
    w_axial = axial_gain * (z[6] * z[0] + z[7] * z[1] + z[8] * z[2])
    for i in range(3):
        W[i] += w_axial * z[i]
        W[3 + i] -= push * normal[i]
    for j in range(n):
        s = 0.0
        for i in range(6):
            s += J[i, j] * W[i]
        s -= g[j]
        s += joint_ref[j]
        t = 0.0
        for k in range(2 * n):
            t += joint_gain[j, k] * x[k]
        out[j] = s + t


@njit(cache=True)
def rbfnn_step(
    x, d, ff, W, gains, C2, c0, mid, inv_half, inv_w2, modes, A, B, hist, tau, W_new, hist_new,
    leak, leak_new,
):  # fmt: skip
    """One update of the RBFNN controllers (:mod:`.rbfnn_controller`'s ``_update``): the torque
    ``P2 r + W^T phi (+ ff)``, saturated, into ``tau``; with ``modes[4]`` also the weight step
    into ``W_new`` (n m, joint-major), the predictor's shifted history into ``hist_new`` and
    the leak counters into ``leak_new``.  Returns whether the leak counters changed.

    ``x`` = [q; v] as measured (predicted as ``A x + B hist`` with ``modes[2]``), ``d`` =
    [Q_d; Qd_d; Qdd_d], ``ff`` the feed-forward torque (with ``modes[3]``), ``W`` the weights
    (n m).  ``gains`` (9, n), rows: P1, P2, the error's bound, the slope past the knee, pi /
    (2 iota^2), the effort limits, dt L, W_bar^2, the leak's divisor 1 / (1 + dt delta L).
    The network: ``C2`` (m0, 3n), ``c0`` (m0), ``mid``, ``inv_half`` (3n), ``inv_w2``
    (:class:`~fmil_drake.learning.rbf_network.RBFNetwork`'s expansion).  ``modes``: barrier
    (0 none, 1 clipped, 2 slope-capped), switching, predict, feed-forward, update, a constant
    node last."""
    n = tau.shape[0]
    m0 = c0.shape[0]
    m = W.shape[0] // n
    barrier, switching, predict, has_ff, update, bias = (
        modes[0], modes[1], modes[2], modes[3], modes[4], modes[5],
    )  # fmt: skip
    xs = np.empty(2 * n)
    if predict:
        H = hist.shape[0]
        for i in range(2 * n):
            s = 0.0
            for j in range(2 * n):
                s += A[i, j] * x[j]
            t = 0.0
            for j in range(H):
                t += B[i, j] * hist[j]
            xs[i] = s + t
    else:
        for i in range(2 * n):
            xs[i] = x[i]
    r = np.empty(n)
    for i in range(n):
        raw = d[i] - xs[i]
        if barrier:
            bound = gains[2, i]
            e = min(raw, bound)
            e = max(e, -bound)
            c = math.cos(e * e * gains[4, i])
            c *= c
            if barrier == 2:
                e = e / c + (raw - e) * gains[3, i]
            else:
                e = e / c
        else:
            e = raw
        r[i] = gains[0, i] * e + d[n + i] - xs[n + i]
    an = np.empty(3 * n)
    sq = 0.0
    for i in range(3 * n):
        a = xs[i] if i < n else d[i]
        v = (a - mid[i]) * inv_half[i]
        an[i] = v
        sq += v * v
    phi = np.empty(m)
    for j in range(m0):
        s = 0.0
        for i in range(3 * n):
            s += C2[j, i] * an[i]
        s = s + c0[j] - inv_w2 * sq
        phi[j] = math.exp(min(s, 0.0))
    if bias:
        phi[m - 1] = 1.0
    changed = False
    for k in range(n):
        s = 0.0
        wsq = 0.0
        for j in range(m):
            w = W[k * m + j]
            s += w * phi[j]
            wsq += w * w
        p2r = gains[1, k] * r[k]
        t = s + p2r
        if has_ff:
            t += ff[k]
        lim = gains[5, k]
        sat = max(min(t, lim), -lim)
        tau[k] = sat
        if not update:
            continue
        if predict:  # the feedback part, as the saturation leaves it; this command's row
            hist_new[hist.shape[0] - 3 * n + k] = p2r + (sat - t)
        on = (wsq >= gains[7, k]) if switching else True
        step = gains[6, k] * r[k]
        div = gains[8, k]
        for j in range(m):
            w = step * phi[j] + W[k * m + j]
            W_new[k * m + j] = w * div if on else w
        was = leak[2 * n + k] > 0.5
        leak_new[k] = leak[k] + (1.0 if (on and not was) else 0.0)
        leak_new[n + k] = leak[n + k] + (1.0 if on else 0.0)
        leak_new[2 * n + k] = 1.0 if on else 0.0
        if on or was:
            changed = True
    if update and predict:
        H = hist.shape[0]
        for i in range(H - 3 * n):
            hist_new[i] = hist[3 * n + i]
        for i in range(2 * n):
            hist_new[H - 2 * n + i] = d[n + i]
    return changed


def warm() -> None:
    """Compile (or load from the disk cache) every kernel for the argument types the systems
    pass (Drake's matrices are column-major, the discrete state's values read-only), so that
    a process that simulates later finds them ready (a test session's controller, before its
    workers start)."""
    n = 6
    F = np.asfortranarray
    M, J6, X = F(np.eye(n)), F(np.eye(n)), F(np.eye(4))
    J3 = F(np.eye(3, n))
    vec = lambda size: np.ones(size)  # noqa: E731
    frozen = np.ones(3 * n + n * n)
    frozen.flags.writeable = False
    r_prev = np.zeros(n)
    r_prev.flags.writeable = False
    zones, levels = np.ones((2, n)), np.ones((2, n))
    x = vec(2 * n)
    observer_step(
        M, vec(n), x, vec(n), r_prev, frozen, vec(n), 1e-3, True, True, vec(n), zones, levels,
        vec(n), J3, 0.02, 0.05, np.zeros(3 * n + n * n), np.zeros(n), np.zeros(3),
    )  # fmt: skip
    friction_normal_push(J6, x[n:], vec(n), zones, levels, vec(n), vec(3), 1e12)
    teacher_torque(
        X, J6, x, vec(n), np.zeros((6, 12)), vec(6), 0.0, vec(3), 0.0, vec(n),
        np.zeros((n, 2 * n)), np.empty(n),
    )  # fmt: skip
    m = 4
    frozen_w, frozen_h, frozen_leak = np.zeros(n * m), np.zeros(2 * 3 * n), np.zeros(3 * n)
    for a in (frozen_w, frozen_h, frozen_leak):
        a.flags.writeable = False
    rbfnn_step(
        x, vec(3 * n), vec(n), frozen_w, np.ones((9, n)), np.zeros((m, 3 * n)), np.zeros(m),
        vec(3 * n), vec(3 * n), 1.0, np.ones(6, np.int64), np.eye(2 * n),
        np.zeros((2 * n, 6 * n)), frozen_h, np.empty(n), np.empty(n * m), np.empty(6 * n),
        frozen_leak, np.empty(3 * n),
    )  # fmt: skip
