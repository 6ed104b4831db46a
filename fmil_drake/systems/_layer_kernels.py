"""Compiled per-update arithmetic of the force layer's law (numba;
:class:`~.force_layer.NormalOffsetAdmittance`).

Per update the law is a few dozen scalar branches, a 3-state Kalman update of the surface
plane and a few table rows scaled into the correction and the feed-forward, each of which
costs more as Python or as a numpy call than its arithmetic; here they are loops doing the
same arithmetic.  The port evaluations, the state reads and writes, and the re-tare's and the
insertion's phases stay in the system.  The system's constants travel in one array (``p``,
indexed by the names below), the update's intermediate values in another (``w``).  Compiled
on first use and cached on disk (``cache=True``).  (One module: numba's disk cache does not
see changes to a compiled function that another file's function calls.)
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

# Indices into the constants ``p`` (NormalOffsetAdmittance._params).  Flags are 1.0 / 0.0.
DT, T0, GRID, LAST, DRAW0, TOUCH, LIFT, K, LOSS, LOSSY, FEEDBACK, HOLD = range(12)
RETARE_S, HAS_LIMIT, LIMIT, SURFACE, AGE, FIT_FORCE, R = range(12, 19)
Q0, B0 = 19, 22  # (3 each: the plane's drift per update, its bounds)
DRAG, DRAG_AGE, DRAG_FORCE, DRAG_GAIN, MAX_MU, THRESHOLD, SEARCH_STOP = range(27, 34)
SEARCH_DELAY, GAIN, MAX_SPEED, SEARCH_SPEED, SEARCH_ACCEL, LANDING = range(34, 40)
STANDOFF, MAX_OFFSET, INSERTION, HAS_SEAT_LANDING, SEAT_LANDING, SEAT_TOL = range(40, 46)
CATCH_UP, GUARD_DECEL, GUARD, GUARD0, GUARD1, PLAN = range(46, 52)
N_PARAMS = 52

# Indices into the update's values ``w``: what :func:`sense` finds, what the system's Python
# phases (re-tare, insertion) change, what :func:`advance` uses.
W_FHAT, W_TOUCH, W_NO_CONTACT, W_IN_CONTACT, W_STOPPED, W_DELTA, W_K_NEXT = range(7)
W_PHASE, W_BASE, W_DEPTH, W_MU, W_FT, W_HAS_FT, W_STOP_T, W_PREV_RATE = range(7, 15)
W_TARE_DEPTH, W_RETARE, W_HAS_RETARE, W_INSERT, W_HAS_INSERT, W_FORCE = range(15, 21)
W_THETA = 23  # W_FORCE: 3, W_THETA: 3
N_W = 26

# :func:`sense`'s flags: which groups it changed, whether the plane is to be fitted, whether
# the system's Python phases are due.
F_STOP, F_CONTACT, F_DRAG, F_FIT, F_PHASES = 1, 2, 4, 8, 16


@njit(cache=True)
def index(t, lag, p):
    """The tables' row at time ``t`` (:meth:`~.force_layer.NormalOffsetAdmittance._index`)."""
    i = int(round((t - lag - p[T0]) / p[GRID]))
    return min(max(i, 0), int(p[LAST]))


@njit(cache=True)
def compression(force, F, D, k):
    """The tool's compression (m) pressing ``force`` (N): the curve ``F`` (N), ``D`` (m)
    where it has points (linear past its ends, :func:`numpy.interp` between), else f / k."""
    m = F.shape[0]
    if m == 0:
        return force / k
    if force >= F[m - 1]:
        return D[m - 1] + (force - F[m - 1]) * (D[m - 1] - D[m - 2]) / (F[m - 1] - F[m - 2])
    if force <= F[0]:
        return D[0] + (force - F[0]) * (D[1] - D[0]) / (F[1] - F[0])
    j = 0
    while F[j + 1] <= force:
        j += 1
    if F[j] == force:
        return D[j]
    slope = (D[j + 1] - D[j]) / (F[j + 1] - F[j])
    out = slope * (force - F[j]) + D[j]
    if math.isnan(out):  # (as numpy's interp)
        out = slope * (force - F[j + 1]) + D[j + 1]
        if math.isnan(out) and D[j] == D[j + 1]:
            out = D[j]
    return out


@njit(cache=True)
def lossy_static_force(f_s, f_t, p, F, D):
    """One step of the lossy law's static force toward ``f_t``
    (the layer's lossy feed-forward)."""
    f = max(f_s, 1e-3)
    h = 1e-3 * max(f, 1.0)
    k_s = p[K]
    k = (
        2.0
        * h
        / max(compression(f + h, F, D, k_s) - compression(max(f - h, 0.0), F, D, k_s), 1e-12)
    )
    tau = p[LOSS] * f / k
    return f_s + (f_t - f_s) * (1.0 - np.exp(-p[DT] / max(tau, 1e-9)))


@njit(cache=True)
def feedforward(t, f_d, f_static, has_static, draw1, p, F, D):
    """(the pressing force fed forward at ``t``, the force target's compression)
    (:meth:`~.force_layer.NormalOffsetAdmittance._feedforward`)."""
    if p[DRAW0] <= t <= draw1:
        target = max(f_static if has_static else f_d, p[TOUCH])
        return f_d, compression(target, F, D, p[K])
    if t < p[DRAW0]:
        return 0.0, compression(p[TOUCH], F, D, p[K])
    lift = p[LIFT]
    fade = max(0.0, 1.0 - (t - draw1) / lift) if lift > 0 else 0.0
    return 0.0, fade * compression(p[TOUCH], F, D, p[K])


@njit(cache=True)
def outputs_for(
    k, t, delta_i, rate, f_d, theta, stopped, stop_t, mu, fs, lag, draw1, p, F, D, g, h, uv,
    uv_rate, lat_maps, lat, lat_rate, plan, drag_map, c, ff,
):  # fmt: skip
    """The correction into ``c`` (3n) and the feed-forward torque into ``ff`` (n) for row
    ``k`` at ``t`` (:meth:`~.force_layer.NormalOffsetAdmittance._outputs_for`); ``c``'s
    last n (the acceleration rows) are zero unless the plan is halted."""
    n = g.shape[1]
    pressing, delta_ff = feedforward(t, f_d, fs, p[LOSSY] > 0.0, draw1, p, F, D)
    if stopped:
        pressing, delta_ff = 0.0, 0.0
    halt = stopped and p[PLAN] > 0.0
    at = index(stop_t, lag, p) if halt else k
    if p[SURFACE] > 0.0:
        delta_ff += uv[at, 0] * theta[0] + uv[at, 1] * theta[1] + uv[at, 2] * theta[2]
        if not halt:
            rate += uv_rate[k, 0] * theta[0] + uv_rate[k, 1] * theta[1] + uv_rate[k, 2] * theta[2]
    depth = delta_ff + delta_i
    for j in range(n):
        c[j] = g[at, j] * depth
        c[n + j] = g[at, j] * rate
    if p[INSERTION] > 0.0:
        for j in range(n):
            c[j] += lat_maps[at, j, 0] * lat[0] + lat_maps[at, j, 1] * lat[1]
            c[n + j] += lat_maps[k, j, 0] * lat_rate[0] + lat_maps[k, j, 1] * lat_rate[1]
    if halt:  # reference = plan[at] + g delta: undo the plan's progress
        for j in range(n):
            c[j] += plan[at, j] - plan[k, j]
            c[n + j] -= plan[k, n + j]
            c[2 * n + j] = -plan[k, 2 * n + j]
    else:  # (``c`` is a scratch buffer: nothing of an earlier run's halt stays in it)
        for j in range(n):
            c[2 * n + j] = 0.0
    if p[DRAG] > 0.0 and pressing != 0.0 and mu != 0.0:
        s = pressing * mu
        for j in range(n):
            ff[j] = drag_map[at, j] * s + h[at, j] * pressing
    else:
        for j in range(n):
            ff[j] = h[at, j] * pressing


@njit(cache=True)
def depth_under(w, p, uv):
    """The plane's depth under the tool at the next row (``W_BASE``) and the reference's
    depth there now (``W_DEPTH``), from ``w``'s plane and offset."""
    base = 0.0
    if p[SURFACE] > 0.0:
        kn = int(w[W_K_NEXT])
        base = uv[kn, 0] * w[W_THETA] + uv[kn, 1] * w[W_THETA + 1] + uv[kn, 2] * w[W_THETA + 2]
    w[W_BASE] = base
    w[W_DEPTH] = w[W_DELTA] + base


@njit(cache=True)
def sense(
    t, lag, draw1, f_d, raw, x, plane, stop, contact, tare, drag, normal, p, uv, drag_dir,
    drag_full, w, stop_out, drag_out,
):  # fmt: skip
    """The update's first part (:meth:`~.force_layer.NormalOffsetAdmittance._update`): the
    estimate's normal force, contact, the protective stop, the drag's coefficient, the force
    target; into ``w`` (and ``stop_out``, ``drag_out`` where they change).  Returns the
    flags ``F_*``: whether the plane is to be fitted (:func:`fit`) and whether the re-tare's
    or insertion's phases are due."""
    flags = 0
    f_hat = 0.0
    for i in range(3):
        f = raw[i] - tare[1] * normal[i]
        w[W_FORCE + i] = f
        f_hat += f * normal[i]
    searching = x[2] >= p[SEARCH_DELAY]
    touching = f_hat >= (p[SEARCH_STOP] if searching else p[THRESHOLD])
    dt = p[DT]
    no_contact_s = 0.0 if touching else x[2] + dt
    in_contact_s = contact[0] + dt if touching else 0.0
    if in_contact_s != contact[0]:
        flags |= F_CONTACT
    stopped = stop[0] > 0.5
    stop_t = stop[1]
    if not stopped and p[HAS_LIMIT] > 0.0:
        f0, f1, f2 = w[W_FORCE], w[W_FORCE + 1], w[W_FORCE + 2]
        norm = math.sqrt(f0 * f0 + f1 * f1 + f2 * f2)
        if norm > p[LIMIT]:
            stopped = True
            stop_out[0], stop_out[1], stop_out[2] = 1.0, t, norm
            stop_t = t
            flags |= F_STOP
    k_next = index(t + dt, lag, p)
    phase = int(tare[0]) if p[RETARE_S] > 0 else 3
    if (
        p[SURFACE] > 0.0
        and not stopped
        and p[FEEDBACK] > 0.0
        and (phase == 0 or phase == 3)
        and t >= p[HOLD]
        and in_contact_s >= p[SEARCH_DELAY]
        and f_hat >= p[FIT_FORCE]
        and t <= draw1
    ):
        flags |= F_FIT
    mu = 0.0
    if p[DRAG] > 0.0:
        mu = drag[0]
        if (
            not stopped
            and p[DRAW0] <= t <= draw1
            and in_contact_s >= p[SEARCH_DELAY]
            and f_hat >= p[DRAG_FORCE]
        ):
            k_then = index(t - p[DRAG_AGE], lag, p)
            if drag_full[k_then]:
                # The drag on the tool opposes its motion: -mu f_n along the direction.
                along = 0.0
                for i in range(3):
                    along += w[W_FORCE + i] * drag_dir[k_then, i]
                sample = -along / f_hat
                gain = max(p[DRAG_GAIN], 1.0 / (drag[1] + 1.0))
                mu = min(max(mu + gain * (sample - mu), 0.0), p[MAX_MU])
                drag_out[0], drag_out[1] = mu, drag[1] + 1.0
                flags |= F_DRAG
    if p[DRAW0] <= t <= draw1:
        f_t, has_ft = max(f_d, p[TOUCH]), True
    elif t < p[DRAW0]:
        f_t, has_ft = p[TOUCH], True  # approach: find the board, then hold a light touch
    else:
        f_t, has_ft = 0.0, False  # after the drawing: lift off and retreat
    if stopped:
        has_ft = False
    if p[INSERTION] > 0.0 or (phase < 3 and not stopped and t < p[DRAW0]):
        flags |= F_PHASES
    w[W_FHAT] = f_hat
    w[W_TOUCH] = 1.0 if touching else 0.0
    w[W_NO_CONTACT] = no_contact_s
    w[W_IN_CONTACT] = in_contact_s
    w[W_STOPPED] = 1.0 if stopped else 0.0
    w[W_DELTA] = x[0]
    w[W_K_NEXT] = k_next
    w[W_PHASE] = phase
    w[W_MU] = mu
    w[W_FT] = f_t
    w[W_HAS_FT] = 1.0 if has_ft else 0.0
    w[W_STOP_T] = stop_t
    w[W_PREV_RATE] = x[1]
    w[W_TARE_DEPTH] = tare[5]
    w[W_HAS_RETARE] = 0.0
    w[W_HAS_INSERT] = 0.0
    for i in range(3):
        w[W_THETA + i] = plane[i]
    depth_under(w, p, uv)
    return flags


@njit(cache=True)
def fit(t, lag, measured, plane, p, uv, sq, srow, F, D, w, plane_out):
    """One Kalman update of the plane ``plane`` ([theta (3), covariance (9), samples]) into
    ``plane_out`` from where the tool is now (the measured joints ``measured`` = [q; v] of
    ``AGE`` ago along the tables' depth row, less the force's compression); ``w``'s offset
    takes the plane's change at the next row back, its plane becomes the new one
    (:meth:`~.force_layer.NormalOffsetAdmittance._update`)."""
    k = index(t - p[AGE], lag, p)
    n = sq.shape[1]
    f_hat = w[W_FHAT]
    if p[LOSS] > 0:  # the static part of a lossy contact's force
        rate = 0.0
        for j in range(n):
            rate += srow[k, j] * measured[n + j]
        f_hat = f_hat / max(1.0 + p[LOSS] * rate, 0.5)
    depth = 0.0
    for j in range(n):
        depth += srow[k, j] * (measured[j] - sq[k, j])
    depth -= compression(f_hat, F, D, p[K])
    P = np.empty((3, 3))
    Pphi = np.empty(3)
    for i in range(3):
        s = 0.0
        for j in range(3):
            P[i, j] = plane[3 + 3 * i + j] + (p[Q0 + i] if i == j else 0.0)
            s += P[i, j] * uv[k, j]
        Pphi[i] = s
    s = 0.0
    predicted = 0.0
    for i in range(3):
        s += uv[k, i] * Pphi[i]
        predicted += uv[k, i] * plane[i]
    s += p[R]
    innovation = depth - predicted
    for i in range(3):
        gain = Pphi[i] / s
        est = plane[i] + gain * innovation
        bound = p[B0 + i]
        if est < -bound:
            est = -bound
        if est > bound:
            est = bound
        plane_out[i] = est
        for j in range(3):
            plane_out[3 + 3 * i + j] = P[i, j] - gain * Pphi[j]
    plane_out[12] = plane[12] + 1.0
    # The reference stays where it is at the next row: delta_i takes back the change there.
    kn = int(w[W_K_NEXT])
    change = 0.0
    for i in range(3):
        change += uv[kn, i] * (plane_out[i] - plane[i])
    w[W_DELTA] -= change
    for i in range(3):
        w[W_THETA + i] = plane_out[i]
    depth_under(w, p, uv)


@njit(cache=True)
def offset_rate(t, w, p, to_seat, lag, F, D):
    """The offset's rate: the re-tare's or the insertion's where they impose one, else the
    law's (hold, lift-off, scripted approach, admittance, search, landing), then the
    insertion's catch-up and guard (:meth:`~.force_layer.NormalOffsetAdmittance._update`)."""
    dt = p[DT]
    delta_i = w[W_DELTA]
    has_ft = w[W_HAS_FT] > 0.0
    f_t = w[W_FT]
    f_hat = w[W_FHAT]
    prev = w[W_PREV_RATE]
    touching = w[W_TOUCH] > 0.0
    no_contact_s = w[W_NO_CONTACT]
    phase = int(w[W_PHASE])
    insertion = p[INSERTION] > 0.0
    if w[W_HAS_RETARE] > 0.0:
        rate = w[W_RETARE]
    elif w[W_HAS_INSERT] > 0.0:
        rate = w[W_INSERT]
    elif t < p[HOLD] and has_ft:
        rate = 0.0  # hold the standoff in free space while the estimate tares
    elif not has_ft:  # lift off: the retreat's speed ramps up over lift_time_s
        if p[LIFT] <= 0:
            rate = -p[SEARCH_SPEED]
        else:
            rate = max(-p[SEARCH_SPEED], min(prev, 0.0) - p[SEARCH_SPEED] * dt / p[LIFT])
    elif p[FEEDBACK] <= 0.0:
        rate = p[SEARCH_SPEED] if delta_i < 0.0 else 0.0  # scripted approach, then hold
        if delta_i + dt * rate > 0.0:
            rate = -delta_i / dt
    elif f_t < p[THRESHOLD] and f_hat < p[THRESHOLD]:
        rate = 0.0  # no force wanted and none felt (motion in free space): hold
    else:
        rate = min(max(p[GAIN] * (f_t - f_hat), -p[MAX_SPEED]), p[MAX_SPEED])
        if touching and phase == 0 and p[RETARE_S] > 0 and t < p[DRAW0]:
            rate = max(rate, 0.0)  # the first touch only stops the search
        if no_contact_s >= p[SEARCH_DELAY]:
            ramp = p[SEARCH_SPEED] if p[LIFT] <= 0 else max(prev, 0.0) + p[SEARCH_ACCEL] * dt
            speed = p[SEARCH_SPEED]
            if (
                insertion
                and p[HAS_SEAT_LANDING] > 0.0
                and to_seat[index(t, lag, p)] - delta_i <= p[STANDOFF] + p[SEAT_TOL]
            ):
                speed = min(speed, p[SEAT_LANDING])
            if p[RETARE_S] > 0 and phase == 3 and t < p[DRAW0]:
                # Landing again where the surface was found: down to the landing speed over
                # the last of the gap.
                gap = max(w[W_TARE_DEPTH] - compression(p[TOUCH], F, D, p[K]) - w[W_DEPTH], 0.0)
                speed = min(speed, p[LANDING] + np.sqrt(2.0 * p[SEARCH_ACCEL] * gap))
            rate = max(rate, min(speed, ramp))
    if (
        insertion
        and w[W_HAS_INSERT] <= 0.0
        and has_ft
        and delta_i < -p[STANDOFF]
        and no_contact_s >= p[SEARCH_DELAY]
    ):
        # Held back from the plan and free: back to the standoff behind it, slowing to its end.
        gap = -p[STANDOFF] - delta_i
        rate = max(
            rate,
            min(
                p[CATCH_UP],
                np.sqrt(2.0 * p[GUARD_DECEL] * gap),
                max(prev, 0.0) + p[GUARD_DECEL] * dt,
                gap / dt,
            ),
        )
    if insertion and p[GUARD] > 0.0 and has_ft:
        # The guard: the reference's speed toward the seat capped, in contact the
        # admittance's (backing off).
        k = index(t, lag, p)
        left = to_seat[k] - delta_i
        if left >= p[GUARD0]:
            plan_speed = (to_seat[k] - to_seat[index(t + dt, lag, p)]) / dt
            if touching and left <= p[GUARD1]:
                cap = min(p[GAIN] * (f_t - f_hat), 0.0)
            else:
                cap = np.sqrt(
                    p[SEARCH_SPEED] ** 2 + 2.0 * p[GUARD_DECEL] * max(left - p[GUARD1], 0.0)
                )
            rate = min(rate, cap - plan_speed)
    return rate


@njit(cache=True)
def advance(
    t, lag, draw1, f_d, fs_state, w, p, F, D, g, h, uv, uv_rate, lat_maps, lat, lat_rate,
    plan, drag_map, to_seat, offset, c, ff, fs_out,
):  # fmt: skip
    """The update's second part: the offset's rate and its new value into ``offset``, the
    lossy feed-forward's static force into ``fs_out``, the correction and the feed-forward
    for the next step into ``c`` and ``ff`` (:meth:`~.force_layer.NormalOffsetAdmittance.
    _update`)."""
    dt = p[DT]
    rate = offset_rate(t, w, p, to_seat, lag, F, D)
    fs = 0.0
    if p[LOSSY] > 0.0:
        fs = lossy_static_force(fs_state[0], max(f_d, p[TOUCH]), p, F, D)
        fs_out[0] = fs
    delta_i = w[W_DELTA]
    base = w[W_BASE]
    stopped = w[W_STOPPED] > 0.0
    new = min(max(delta_i + dt * rate, -p[STANDOFF] - p[MAX_OFFSET] - base), p[MAX_OFFSET] - base)
    if t > draw1 or stopped:  # the retreat ends at the standoff; held back farther, it stays
        new = max(new, min(delta_i, -p[STANDOFF]))
    offset[0], offset[1], offset[2] = new, (new - delta_i) / dt, w[W_NO_CONTACT]
    t1 = t + dt
    outputs_for(
        index(t1, lag, p), t1, new, offset[1], f_d, w[W_THETA : W_THETA + 3], stopped,
        w[W_STOP_T], w[W_MU], fs, lag, draw1, p, F, D, g, h, uv, uv_rate, lat_maps, lat,
        lat_rate, plan, drag_map, c, ff,
    )  # fmt: skip


@njit(cache=True)
def update(
    t, lag, draw1, f_d, raw, x, plane, stop, contact, tare, drag, measured, fs_state, normal,
    p, F, D, g, h, uv, uv_rate, sq, srow, drag_dir, drag_full, lat_maps, lat, lat_rate, plan,
    drag_map, to_seat, w, stop_out, drag_out, plane_out, offset, c, ff, fs_out,
):  # fmt: skip
    """The whole update in one call: :func:`sense`, :func:`fit` where it is due (``measured``
    is read only then), and :func:`advance` unless the re-tare's or the insertion's phases
    are due (``F_PHASES``: the system runs them, then :func:`advance`).  Returns
    :func:`sense`'s flags."""
    flags = sense(
        t, lag, draw1, f_d, raw, x, plane, stop, contact, tare, drag, normal, p, uv, drag_dir,
        drag_full, w, stop_out, drag_out,
    )  # fmt: skip
    if flags & F_FIT:
        fit(t, lag, measured, plane, p, uv, sq, srow, F, D, w, plane_out)
    if not flags & F_PHASES:
        advance(
            t, lag, draw1, f_d, fs_state, w, p, F, D, g, h, uv, uv_rate, lat_maps, lat,
            lat_rate, plan, drag_map, to_seat, offset, c, ff, fs_out,
        )  # fmt: skip
    return flags


def warm() -> None:
    """Compile (or load from the disk cache) every kernel for the argument types the system
    passes (the discrete state's values read-only), so that a process that simulates later
    finds them ready (a test session's controller, before its workers start)."""
    n, T = 6, 4

    def frozen(a):
        a = np.array(a, float)
        a.flags.writeable = False
        return a

    p = np.zeros(N_PARAMS)
    p[GRID], p[LAST], p[K], p[DT], p[R] = 1e-3, T - 1, 1e4, 2e-3, 1e-8
    w = np.zeros(N_W)
    curve = np.array([0.0, 1.0]), np.array([0.0, 1e-3])
    tab2, tab3 = np.zeros((T, n)), np.zeros((T, 3))
    lat_maps, to_seat, full = np.zeros((T, n, 2)), np.zeros(T), np.zeros(T, bool)
    sense(
        0.0, 0.0, 1.0, 1.0, np.zeros(3), frozen(np.zeros(3)), frozen(np.zeros(13)),
        frozen(np.zeros(3)), frozen(np.zeros(1)), frozen(np.zeros(7)), frozen(np.zeros(2)),
        np.ones(3), p, tab3, tab3, full, w, np.zeros(3), np.zeros(2),
    )  # fmt: skip
    plane = frozen(np.zeros(13))
    update(
        0.0, 0.0, 1.0, 1.0, np.zeros(3), frozen(np.zeros(3)), plane, frozen(np.zeros(3)),
        frozen(np.zeros(1)), frozen(np.zeros(7)), frozen(np.zeros(2)), np.zeros(2 * n),
        frozen(np.zeros(1)), np.ones(3), p, *curve, tab2, tab2, tab3, tab3, tab2, tab2, tab3,
        full, lat_maps, np.zeros(2), np.zeros(2), np.zeros((T, 3 * n)), tab2, to_seat, w,
        np.zeros(3), np.zeros(2), np.zeros(13), np.zeros(3), np.zeros(3 * n), np.zeros(n),
        np.zeros(1),
    )  # fmt: skip
    fit(0.0, 0.0, np.zeros(2 * n), plane, p, tab3, tab2, tab2, *curve, w, np.zeros(13))
    advance(
        0.0, 0.0, 1.0, 1.0, frozen(np.zeros(1)), w, p, *curve, tab2, tab2, tab3, tab3,
        lat_maps, np.zeros(2), np.zeros(2), np.zeros((T, 3 * n)), tab2, to_seat, np.zeros(3),
        np.zeros(3 * n), np.zeros(n), np.zeros(1),
    )  # fmt: skip
    outputs_for(
        0, 0.0, 0.0, 0.0, 0.0, np.zeros(3), False, 0.0, 0.0, 0.0, 0.0, 1.0, p, *curve, tab2,
        tab2, tab3, tab3, lat_maps, np.zeros(2), np.zeros(2), np.zeros((T, 3 * n)), tab2,
        np.zeros(3 * n), np.zeros(n),
    )  # fmt: skip
    feedforward(0.0, 1.0, 0.0, False, 1.0, p, *curve)
    lossy_static_force(1.0, 2.0, p, *curve)
    compression(1.0, *curve, 1e4)
