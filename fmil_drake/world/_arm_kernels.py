"""Compiled per-sample loops of :class:`~fmil_drake.world.arm_clearance.ArmClearance` (numba).

The whole-arm clearance solves a 6-joint Newton IK and measures some 70 spheres against the
obstacles at every checked sample, a few hundred samples at a time, dozens of times per
refined generation.  In numpy each Newton iteration is ~100 small array operations; here one
loop per sample does the same arithmetic (the same iteration, step limit and tolerances as
:meth:`ArmClearance._rows`, which documents it) without them.  Compiled on first use and cached
on disk (``cache=True``): later processes load it.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def project(path, centre, normal):
    """``path - ((path - centre) . normal) normal`` per row (N, 3): the tip path onto the
    surface (:meth:`ArmClearance._project`) in one pass."""
    N = path.shape[0]
    out = np.empty((N, 3))
    for k in range(N):
        h = (
            (path[k, 0] - centre[0]) * normal[0]
            + (path[k, 1] - centre[1]) * normal[1]
            + (path[k, 2] - centre[2]) * normal[2]
        )
        for a in range(3):
            out[k, a] = path[k, a] - h * normal[a]
    return out


@njit(cache=True)
def _solve6(A, b, m):
    """Solve ``A x = b`` in place (A (n, n), b (n, m)) by Gaussian elimination with partial
    pivoting; False when a pivot is exactly 0."""
    n = A.shape[0]
    for k in range(n):
        piv = k
        big = abs(A[k, k])
        for i in range(k + 1, n):
            if abs(A[i, k]) > big:
                big = abs(A[i, k])
                piv = i
        if big == 0.0:
            return False
        if piv != k:
            for j in range(n):
                A[k, j], A[piv, j] = A[piv, j], A[k, j]
            for j in range(m):
                b[k, j], b[piv, j] = b[piv, j], b[k, j]
        inv = 1.0 / A[k, k]
        for i in range(k + 1, n):
            f = A[i, k] * inv
            if f != 0.0:
                for j in range(k + 1, n):
                    A[i, j] -= f * A[k, j]
                for j in range(m):
                    b[i, j] -= f * b[k, j]
    for k in range(n - 1, -1, -1):
        for j in range(m):
            acc = b[k, j]
            for i in range(k + 1, n):
                acc -= A[k, i] * b[i, j]
            b[k, j] = acc / A[k, k]
    return True


@njit(cache=True)
def _geometry(q, axes, points, K, K2, R_tip0, p_tip0, Rs, ps, z, o, R_tip, p_tip):
    """:meth:`ChainKinematics.geometry` (prefixes too) of one sample, into the outputs."""
    n = q.shape[0]
    R = np.eye(3)
    p = np.zeros(3)
    for a in range(3):
        ps[0, a] = 0.0
        for b in range(3):
            Rs[0, a, b] = R[a, b]
    RK = np.empty((3, 3))
    RK2 = np.empty((3, 3))
    for i in range(n):
        si = np.sin(q[i])
        ci = 1.0 - np.cos(q[i])
        for a in range(3):
            za = 0.0
            oa = 0.0
            for b in range(3):
                za += R[a, b] * axes[i, b]
                oa += R[a, b] * points[i, b]
            z[i, a] = za
            o[i, a] = oa + p[a]
        for a in range(3):
            for b in range(3):
                s1 = 0.0
                s2 = 0.0
                for c in range(3):
                    s1 += R[a, c] * K[i, c, b]
                    s2 += R[a, c] * K2[i, c, b]
                RK[a, b] = s1
                RK2[a, b] = s2
        for a in range(3):
            for b in range(3):
                R[a, b] = R[a, b] + si * RK[a, b] + ci * RK2[a, b]
        for a in range(3):
            acc = 0.0
            for b in range(3):
                acc += R[a, b] * points[i, b]
            p[a] = o[i, a] - acc
            ps[i + 1, a] = p[a]
            for b in range(3):
                Rs[i + 1, a, b] = R[a, b]
    for a in range(3):
        acc = 0.0
        for b in range(3):
            acc += R[a, b] * p_tip0[b]
        p_tip[a] = acc + p[a]
        for b in range(3):
            s1 = 0.0
            for c in range(3):
                s1 += R[a, c] * R_tip0[c, b]
            R_tip[a, b] = s1


@njit(cache=True)
def _jacobian(p_tip, z, o, J):
    """Tip Jacobian (6, n), rows [w; v] (:meth:`ChainKinematics._jacobian_from`)."""
    n = z.shape[0]
    for i in range(n):
        d0 = p_tip[0] - o[i, 0]
        d1 = p_tip[1] - o[i, 1]
        d2 = p_tip[2] - o[i, 2]
        J[0, i] = z[i, 0]
        J[1, i] = z[i, 1]
        J[2, i] = z[i, 2]
        J[3, i] = z[i, 1] * d2 - z[i, 2] * d1
        J[4, i] = z[i, 2] * d0 - z[i, 0] * d2
        J[5, i] = z[i, 0] * d1 - z[i, 1] * d0


@njit(cache=True)
def _rotation_error(Rd, R, e):
    """:func:`~fmil_drake.world.trajectory._rotation_error` of one sample into ``e[:3]``."""
    E = np.empty((3, 3))
    for a in range(3):
        for b in range(3):
            acc = 0.0
            for c in range(3):
                acc += Rd[a, c] * R[b, c]
            E[a, b] = acc
    v0 = 0.5 * (E[2, 1] - E[1, 2])
    v1 = 0.5 * (E[0, 2] - E[2, 0])
    v2 = 0.5 * (E[1, 0] - E[0, 1])
    s = np.sqrt(v0 * v0 + v1 * v1 + v2 * v2)
    c = 0.5 * (E[0, 0] + E[1, 1] + E[2, 2] - 1.0)
    scale = np.arctan2(s, c) / s if s > 1e-12 else 1.0
    e[0] = v0 * scale
    e[1] = v1 * scale
    e[2] = v2 * scale


@njit(cache=True)
def _first_order_row(p_tip, z, o, dp, max_step, J, rhs, dq):
    """One sample's ``J^-1 [0; dp]`` into ``dq`` (n,), its largest joint step limited to
    ``max_step``; False on a zero pivot."""
    n = z.shape[0]
    _jacobian(p_tip, z, o, J)
    for a in range(3):
        rhs[a, 0] = 0.0
        rhs[3 + a, 0] = dp[a]
    if not _solve6(J, rhs, 1):
        return False
    big = 0.0
    for i in range(n):
        big = max(big, abs(rhs[i, 0]))
    f = min(1.0, max_step / max(big, 1e-300))
    for i in range(n):
        dq[i] = rhs[i, 0] * f
    return True


@njit(cache=True)
def _solve_row(
    p,
    q,
    Rd,
    axes,
    points,
    K,
    K2,
    R_tip0,
    p_tip0,
    pos_tol,
    ang_tol,
    max_iter,
    max_step,
    centres0,
    radii,
    prefix,
    obs_c,
    obs_r,
    runs,
    run_c,
    run_r,
    Rs,
    ps,
    R_tip,
    J,
    e,
    C,
    z,
    o,
    p_tip,
    Cs,
    u,
):
    """One sample of :func:`solve_rows`: Newton from ``q`` (n,, updated in place) to the tip
    position ``p`` (3,), then the closest sphere pair; the kinematics into ``z``, ``o``,
    ``p_tip``, that sphere's centre into ``Cs``, the escape direction into ``u``.  Returns
    ``ok``, the clearance, the sphere and the obstacle."""
    n = q.shape[0]
    n_obs = obs_c.shape[0]
    for it in range(max_iter + 1):
        _geometry(q, axes, points, K, K2, R_tip0, p_tip0, Rs, ps, z, o, R_tip, p_tip)
        _rotation_error(Rd, R_tip, e[:, 0])
        ep = 0.0
        ea = 0.0
        for a in range(3):
            e[3 + a, 0] = p[a] - p_tip[a]
            ep = max(ep, abs(e[3 + a, 0]))
            ea = max(ea, abs(e[a, 0]))
        if ep < pos_tol and ea < ang_tol:
            break
        if it == max_iter:
            return False, 0.0, 0, 0
        _jacobian(p_tip, z, o, J)
        if not _solve6(J, e, 1):
            return False, 0.0, 0, 0
        big = 0.0
        for i in range(n):
            big = max(big, abs(e[i, 0]))
        f = min(1.0, max_step / max(big, 1e-300))
        for i in range(n):
            q[i] += e[i, 0] * f
    # Each run of spheres moved by the same joints has a bounding sphere: its distance to
    # the nearest obstacle bounds theirs from below.  The runs are visited nearest first;
    # those bound to be farther than the closest pair so far are skipped (the same pair,
    # but for exact ties between runs).
    n_runs = runs.shape[0] - 1
    lb = np.empty(n_runs)
    order = np.empty(n_runs, np.int64)
    for r in range(n_runs):
        kk = prefix[runs[r]]
        for a in range(3):
            acc = ps[kk, a]
            for b in range(3):
                acc += Rs[kk, a, b] * run_c[r, b]
            C[a] = acc
        low = np.inf
        for b in range(n_obs):
            dx = C[0] - obs_c[b, 0]
            dy = C[1] - obs_c[b, 1]
            dz = C[2] - obs_c[b, 2]
            low = min(low, np.sqrt(dx * dx + dy * dy + dz * dz) - run_r[r] - obs_r[b])
        lb[r] = low
        t = r  # insertion sort by bound (a handful of runs)
        while t > 0 and lb[order[t - 1]] > low:
            order[t] = order[t - 1]
            t -= 1
        order[t] = r
    best = np.inf
    s_best = 0
    o_best = 0
    for t in range(n_runs):
        r = order[t]
        if lb[r] > best + 1e-9:
            break  # this run and the later ones: farther than the closest pair
        for j in range(runs[r], runs[r + 1]):
            kk = prefix[j]
            for a in range(3):
                acc = ps[kk, a]
                for b in range(3):
                    acc += Rs[kk, a, b] * centres0[j, b]
                C[a] = acc
            for b in range(n_obs):
                dx = C[0] - obs_c[b, 0]
                dy = C[1] - obs_c[b, 1]
                dz = C[2] - obs_c[b, 2]
                sq = dx * dx + dy * dy + dz * dz
                reach = best + radii[j] + obs_r[b]
                if reach > 0.0 and sq > reach * reach * (1.0 + 1e-9):
                    continue  # farther than the closest pair so far: no square root
                dist = np.sqrt(sq) - radii[j] - obs_r[b]
                if dist < best:
                    best = dist
                    s_best = j
                    o_best = b
                    Cs[0], Cs[1], Cs[2] = C[0], C[1], C[2]
    dx = Cs[0] - obs_c[o_best, 0]
    dy = Cs[1] - obs_c[o_best, 1]
    dz = Cs[2] - obs_c[o_best, 2]
    norm = max(np.sqrt(dx * dx + dy * dy + dz * dz), 1e-12)
    u[0], u[1], u[2] = dx / norm, dy / norm, dz / norm
    return True, best, s_best, o_best


@njit(cache=True)
def _gradient_row(p_tip, z, o, Cs, u, moved_by, J, X, grad):
    """One sample of :func:`clearance_gradient` into ``grad`` (3,); False on a zero pivot."""
    n = z.shape[0]
    _jacobian(p_tip, z, o, J)
    X[:] = 0.0
    X[3, 0] = 1.0
    X[4, 1] = 1.0
    X[5, 2] = 1.0
    if not _solve6(J, X, 3):
        return False
    grad[:] = 0.0
    for i in range(min(n, moved_by)):
        dx = Cs[0] - o[i, 0]
        dy = Cs[1] - o[i, 1]
        dz = Cs[2] - o[i, 2]
        j0 = z[i, 1] * dz - z[i, 2] * dy
        j1 = z[i, 2] * dx - z[i, 0] * dz
        j2 = z[i, 0] * dy - z[i, 1] * dx
        w = u[0] * j0 + u[1] * j1 + u[2] * j2
        for b in range(3):
            grad[b] += w * X[i, b]
    return True


@njit(cache=True)
def first_order_step(p_tip, z, o, dp, max_step):
    """Newton's warm start of :meth:`ArmClearance._update`: ``J^-1 [0; dp]`` per sample,
    its largest joint step limited to ``max_step``.  (N, n); ``ok`` False on a zero pivot."""
    N, n = z.shape[0], z.shape[1]
    dq = np.zeros((N, n))
    J = np.empty((6, n))
    rhs = np.empty((6, 1))
    for k in range(N):
        if not _first_order_row(p_tip[k], z[k], o[k], dp[k], max_step, J, rhs, dq[k]):
            return dq, False
    return dq, True


@njit(cache=True)
def solve_rows(
    p,
    q_guess,
    R_d,
    axes,
    points,
    K,
    K2,
    R_tip0,
    p_tip0,
    pos_tol,
    ang_tol,
    max_iter,
    max_step,
    centres0,
    radii,
    prefix,
    obs_c,
    obs_r,
    runs,
    run_c,
    run_r,
):
    """:meth:`ArmClearance._rows`: Newton on the tip pose from ``q_guess`` (N, n) to the tip
    positions ``p`` (N, 3) at the pen rotation ``R_d`` (1 or N, 3, 3), then the closest
    robot sphere - obstacle sphere pair.  Returns ``ok`` (all converged), q, clearance d,
    escape direction u, sphere s, obstacle b, that sphere's centre, tip position, joint axes
    and axis points."""
    N, n = q_guess.shape[0], q_guess.shape[1]
    q = q_guess.copy()
    d = np.empty(N)
    u = np.zeros((N, 3))
    s_idx = np.zeros(N, np.int64)
    o_idx = np.zeros(N, np.int64)
    Cs = np.zeros((N, 3))
    p_tip = np.empty((N, 3))
    z = np.empty((N, n, 3))
    o = np.empty((N, n, 3))
    Rs = np.empty((n + 1, 3, 3))
    ps = np.empty((n + 1, 3))
    R_tip = np.empty((3, 3))
    J = np.empty((6, n))
    e = np.empty((6, 1))
    C = np.empty(3)
    for k in range(N):
        Rd = R_d[0] if R_d.shape[0] == 1 else R_d[k]
        ok, dk, sk, ok_o = _solve_row(
            p[k],
            q[k],
            Rd,
            axes,
            points,
            K,
            K2,
            R_tip0,
            p_tip0,
            pos_tol,
            ang_tol,
            max_iter,
            max_step,
            centres0,
            radii,
            prefix,
            obs_c,
            obs_r,
            runs,
            run_c,
            run_r,
            Rs,
            ps,
            R_tip,
            J,
            e,
            C,
            z[k],
            o[k],
            p_tip[k],
            Cs[k],
            u[k],
        )
        if not ok:
            return (False, q, d, u, s_idx, o_idx, Cs, p_tip, z, o)
        d[k], s_idx[k], o_idx[k] = dk, sk, ok_o
    return (True, q, d, u, s_idx, o_idx, Cs, p_tip, z, o)


@njit(cache=True)
def clearance_gradient(p_tip, z, o, Cs, u, moved_by):
    """:meth:`ArmClearance.clearance_gradient`'s gradient (N, 3): ``u . J_s J^-1 [0; I]``,
    the closest sphere's point Jacobian through its first ``moved_by`` joints (NaN on a zero
    pivot)."""
    N, n = z.shape[0], z.shape[1]
    grad = np.zeros((N, 3))
    J = np.empty((6, n))
    X = np.empty((6, 3))
    for k in range(N):
        if not _gradient_row(p_tip[k], z[k], o[k], Cs[k], u[k], moved_by[k], J, X, grad[k]):
            grad[k, :] = np.nan
    return grad


@njit(cache=True)
def refresh_below(
    p,
    cp,
    cq,
    cd,
    cu,
    cs,
    co,
    cCs,
    cpt,
    cz,
    coa,
    gain,
    below,
    R_d,
    axes,
    points,
    K,
    K2,
    R_tip0,
    p_tip0,
    pos_tol,
    ang_tol,
    max_iter,
    max_step,
    centres0,
    radii,
    prefix,
    obs_c,
    obs_r,
    runs,
    run_c,
    run_r,
):
    """:meth:`ArmClearance.clearance_gradient` with ``below`` on a path of the stored length:
    the stored rows (``c*``) that ``p`` moved are solved again from where they were
    (:func:`first_order_step`, :func:`solve_rows`) and stored, except those whose clearance is
    bound to stay at or above ``below`` (``d - gain |dp|``: reported as that bound, not
    solved); then the gradient where the clearance is below ``below`` (NaN on a zero pivot).
    Returns ``ok`` (the stored rows are changed only then), the clearance, escape directions
    and gradient."""
    N, n = p.shape[0], cq.shape[1]
    d = cd.copy()
    grad = np.zeros((N, 3))
    solve = np.empty(N, np.int64)
    n_solve = 0
    for k in range(N):
        if p[k, 0] == cp[k, 0] and p[k, 1] == cp[k, 1] and p[k, 2] == cp[k, 2]:
            continue  # not moved
        dx, dy, dz = p[k, 0] - cp[k, 0], p[k, 1] - cp[k, 1], p[k, 2] - cp[k, 2]
        b = cd[k] - gain * np.sqrt(dx * dx + dy * dy + dz * dz)
        if b >= below:
            d[k] = b
        else:
            solve[n_solve] = k
            n_solve += 1
    # solved into temporaries first: the stored rows change only when all converge
    tq = np.empty((n_solve, n))
    td = np.empty(n_solve)
    ts = np.empty(n_solve, np.int64)
    to_ = np.empty(n_solve, np.int64)
    tu = np.empty((n_solve, 3))
    tCs = np.empty((n_solve, 3))
    tpt = np.empty((n_solve, 3))
    tz = np.empty((n_solve, n, 3))
    toa = np.empty((n_solve, n, 3))
    Rs = np.empty((n + 1, 3, 3))
    ps = np.empty((n + 1, 3))
    R_tip = np.empty((3, 3))
    J = np.empty((6, n))
    e = np.empty((6, 1))
    C = np.empty(3)
    dp = np.empty(3)
    dq = np.empty(n)
    Rd = R_d[0]
    for i in range(n_solve):
        k = solve[i]
        for a in range(3):
            dp[a] = p[k, a] - cp[k, a]
        if not _first_order_row(cpt[k], cz[k], coa[k], dp, max_step, J, e, dq):
            return False, d, cu, grad
        for j in range(n):
            tq[i, j] = cq[k, j] + dq[j]
        ok, td[i], ts[i], to_[i] = _solve_row(
            p[k],
            tq[i],
            Rd,
            axes,
            points,
            K,
            K2,
            R_tip0,
            p_tip0,
            pos_tol,
            ang_tol,
            max_iter,
            max_step,
            centres0,
            radii,
            prefix,
            obs_c,
            obs_r,
            runs,
            run_c,
            run_r,
            Rs,
            ps,
            R_tip,
            J,
            e,
            C,
            tz[i],
            toa[i],
            tpt[i],
            tCs[i],
            tu[i],
        )
        if not ok:
            return False, d, cu, grad
    for i in range(n_solve):
        k = solve[i]
        cp[k] = p[k]
        cq[k] = tq[i]
        cd[k] = td[i]
        d[k] = td[i]
        cu[k] = tu[i]
        cs[k] = ts[i]
        co[k] = to_[i]
        cCs[k] = tCs[i]
        cpt[k] = tpt[i]
        cz[k] = tz[i]
        coa[k] = toa[i]
    X = np.empty((6, 3))
    for k in range(N):
        if d[k] < below:
            if not _gradient_row(
                cpt[k], cz[k], coa[k], cCs[k], cu[k], prefix[cs[k]], J, X, grad[k]
            ):
                grad[k, :] = np.nan
    return True, d, cu.copy(), grad


@njit(cache=True)
def bounded_min(
    p,
    rows,
    bound,
    first,
    best,
    solved,
    cp,
    cq,
    cpt,
    cz,
    coa,
    R_d,
    axes,
    points,
    K,
    K2,
    R_tip0,
    p_tip0,
    pos_tol,
    ang_tol,
    max_iter,
    max_step,
    centres0,
    radii,
    prefix,
    obs_c,
    obs_r,
    runs,
    run_c,
    run_r,
):
    """:meth:`ArmClearance.min_clearance`'s two passes: the stored rows ``rows`` moved to
    ``p`` are solved (from where they were stored), first those of ``first`` whose ``bound``
    is below ``best``, then every other one whose bound is below the smallest clearance
    found.  Returns ``ok`` (False when Newton fails) and that smallest clearance (or
    ``best``); ``solved`` (M,) gets the clearance of each row solved (the others untouched)."""
    M, n = rows.shape[0], cq.shape[1]
    done = np.zeros(M, np.bool_)
    sel = np.empty(M, np.int64)
    Rs = np.empty((n + 1, 3, 3))
    ps = np.empty((n + 1, 3))
    R_tip = np.empty((3, 3))
    J = np.empty((6, n))
    e = np.empty((6, 1))
    C = np.empty(3)
    dp = np.empty(3)
    dq = np.empty(n)
    q = np.empty(n)
    z = np.empty((n, 3))
    o = np.empty((n, 3))
    p_tip = np.empty(3)
    Cs = np.empty(3)
    u = np.empty(3)
    Rd = R_d[0]
    for stage in range(2):
        m = 0
        if stage == 0:
            for i in range(first.shape[0]):
                if bound[first[i]] < best:
                    sel[m] = first[i]
                    m += 1
        else:
            for i in range(M):
                if not done[i] and bound[i] < best:
                    sel[m] = i
                    m += 1
        found = np.inf
        for t in range(m):
            i = sel[t]
            k = rows[i]
            for a in range(3):
                dp[a] = p[i, a] - cp[k, a]
            if not _first_order_row(cpt[k], cz[k], coa[k], dp, max_step, J, e, dq):
                return False, best
            for j in range(n):
                q[j] = cq[k, j] + dq[j]
            ok, dk, _, _ = _solve_row(
                p[i],
                q,
                Rd,
                axes,
                points,
                K,
                K2,
                R_tip0,
                p_tip0,
                pos_tol,
                ang_tol,
                max_iter,
                max_step,
                centres0,
                radii,
                prefix,
                obs_c,
                obs_r,
                runs,
                run_c,
                run_r,
                Rs,
                ps,
                R_tip,
                J,
                e,
                C,
                z,
                o,
                p_tip,
                Cs,
                u,
            )
            if not ok:
                return False, best
            solved[i] = dk
            found = min(found, dk)
        if m:
            best = min(best, found)
        for t in range(m):
            done[sel[t]] = True
    return True, best


@njit(cache=True)
def bounded_min_of(
    p,
    rows,
    cd,
    gain,
    n_first,
    best,
    known_d,
    known_p,
    cp,
    cq,
    cpt,
    cz,
    coa,
    R_d,
    axes,
    points,
    K,
    K2,
    R_tip0,
    p_tip0,
    pos_tol,
    ang_tol,
    max_iter,
    max_step,
    centres0,
    radii,
    prefix,
    obs_c,
    obs_r,
    runs,
    run_c,
    run_r,
):
    """:func:`bounded_min` with its bounds made here: ``cd[rows] - gain |p - cp[rows]|`` per
    row, or, where higher, ``known_d - gain |p - known_p|`` (a lower bound of the clearance
    at ``known_p``, per stored row: -inf where none is known), the ``n_first`` lowest first
    (:meth:`ArmClearance.min_clearance`).  Then ``known_d``, ``known_p`` of the rows become
    their clearance where solved, their bound elsewhere, at ``p``."""
    M = rows.shape[0]
    bound = np.empty(M)
    for i in range(M):
        k = rows[i]
        dx, dy, dz = p[i, 0] - cp[k, 0], p[i, 1] - cp[k, 1], p[i, 2] - cp[k, 2]
        bound[i] = cd[k] - gain * np.sqrt(dx * dx + dy * dy + dz * dz)
        if known_d[k] > -np.inf:
            dx, dy, dz = p[i, 0] - known_p[k, 0], p[i, 1] - known_p[k, 1], p[i, 2] - known_p[k, 2]
            bound[i] = max(bound[i], known_d[k] - gain * np.sqrt(dx * dx + dy * dy + dz * dz))
    first = np.argsort(bound)[: min(n_first, M)]
    solved = np.full(M, np.nan)
    ok, out = bounded_min(
        p,
        rows,
        bound,
        first,
        best,
        solved,
        cp,
        cq,
        cpt,
        cz,
        coa,
        R_d,
        axes,
        points,
        K,
        K2,
        R_tip0,
        p_tip0,
        pos_tol,
        ang_tol,
        max_iter,
        max_step,
        centres0,
        radii,
        prefix,
        obs_c,
        obs_r,
        runs,
        run_c,
        run_r,
    )
    if ok:
        for i in range(M):
            k = rows[i]
            known_d[k] = bound[i] if np.isnan(solved[i]) else solved[i]
            for a in range(3):
                known_p[k, a] = p[i, a]
    return ok, out
