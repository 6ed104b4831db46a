"""The force layer's compiled kernels (fmil_drake/systems/_layer_kernels.py) against a
reference of the same law written here in numpy and plain Python, on seeded random inputs
and their edge cases."""

import numpy as np
import pytest

from fmil_drake.systems import _layer_kernels as K

RNG = np.random.default_rng(7)
CURVE = np.array([0.0, 2.0, 5.0, 12.0, 30.0]), np.array([0.0, 1.5e-3, 3.0e-3, 4.5e-3, 6.0e-3])
NONE = np.zeros(0), np.zeros(0)


def frozen(a):
    """A read-only copy (the discrete state's values reach the kernels so)."""
    a = np.array(a, float)
    a.flags.writeable = False
    return a


def compression_ref(force, curve, k):
    if curve is None:
        return force / k
    F, D = curve
    if force >= F[-1]:
        return float(D[-1] + (force - F[-1]) * (D[-1] - D[-2]) / (F[-1] - F[-2]))
    if force <= F[0]:
        return float(D[0] + (force - F[0]) * (D[1] - D[0]) / (F[1] - F[0]))
    return float(np.interp(force, F, D))


def params(**values):
    p = np.zeros(K.N_PARAMS)
    p[K.DT], p[K.GRID], p[K.LAST], p[K.K], p[K.TOUCH], p[K.LIFT] = 2e-3, 1e-3, 49, 2e4, 1.0, 0.3
    for name, value in values.items():
        p[getattr(K, name)] = value
    return p


def test_compression_matches_interp_and_its_extrapolation():
    """The curve's interpolation and its linear extension past both ends, and f / k without
    a curve (would catch an off-by-one segment, a wrong end's slope, a lost point)."""
    forces = np.r_[RNG.uniform(-5.0, 40.0, 200), CURVE[0], -1.0, 30.0, 31.0, 1e-12]
    for f in forces:
        assert K.compression(f, *CURVE, 2e4) == pytest.approx(
            compression_ref(f, CURVE, 2e4), rel=1e-14, abs=1e-18
        )
        assert K.compression(f, *NONE, 2e4) == f / 2e4


def test_index_rounds_as_python():
    """The tables' row: Python's round (half to even), clipped to the table (would catch a
    floor, a round half up, a missing clip or the lag's sign)."""
    p = params(T0=0.1, LAST=49)
    for t in np.r_[RNG.uniform(0.0, 0.2, 100), 0.1005, 0.1015, 0.0, 0.5]:
        for lag in (0.0, 0.0037):
            ref = min(max(int(round((t - lag - 0.1) / 1e-3)), 0), 49)
            assert K.index(t, lag, p) == ref


def test_feedforward_and_lossy_static_force():
    """The feed-forward's phases (approach, drawing, with the lossy law's static force, the
    lift-off's fade) and one step of the lossy law (would catch a phase's boundary or the
    fade, a slope by the wrong difference)."""
    p = params(DRAW0=0.2, LOSS=0.5, LOSSY=1.0)
    draw1, touch = 0.8, 1.0
    c = lambda f: compression_ref(f, CURVE, 2e4)  # noqa: E731
    assert K.feedforward(0.1, 5.0, 0.0, False, draw1, p, *CURVE) == (0.0, c(touch))
    assert K.feedforward(0.2, 5.0, 0.0, False, draw1, p, *CURVE) == (5.0, c(5.0))
    assert K.feedforward(0.5, 0.5, 0.0, False, draw1, p, *CURVE) == (0.5, c(touch))
    assert K.feedforward(0.5, 5.0, 7.0, True, draw1, p, *CURVE) == (5.0, c(7.0))
    pressing, depth = K.feedforward(0.95, 5.0, 0.0, False, draw1, p, *CURVE)
    assert pressing == 0.0 and depth == pytest.approx(0.5 * c(touch), rel=1e-12)
    assert K.feedforward(1.2, 5.0, 0.0, False, draw1, p, *CURVE) == (0.0, 0.0)
    for f_s, f_t in [(0.0, 5.0), (4.0, 12.0), (20.0, 3.0), (40.0, 40.0)]:
        f = max(f_s, 1e-3)
        h = 1e-3 * max(f, 1.0)
        k = 2.0 * h / max(c(f + h) - c(max(f - h, 0.0)), 1e-12)
        ref = f_s + (f_t - f_s) * (1.0 - np.exp(-2e-3 / max(0.5 * f / k, 1e-9)))
        assert K.lossy_static_force(f_s, f_t, p, *CURVE) == pytest.approx(ref, rel=1e-13)


def fit_ref(plane, depth, phi, Q, R, bound):
    theta = plane[:3]
    P = plane[3:12].reshape(3, 3) + np.diag(Q)
    Pphi = P @ phi
    gain = Pphi / (phi @ Pphi + R)
    out = np.empty(13)
    out[:3] = np.clip(theta + gain * (depth - phi @ theta), -bound, bound)
    out[3:12] = (P - np.outer(gain, Pphi)).ravel()
    out[12] = plane[12] + 1.0
    return out


@pytest.mark.parametrize("loss", [0.0, 0.8])
def test_fit_is_the_plane_kalman_update_and_takes_the_change_back(loss):
    """The plane's Kalman update from the measured depth less the compression (of the static
    force on a lossy pad), its bounds (hit by a far depth), and the offset taking the plane's
    change at the next row back (would catch a transposed covariance, a lost drift term, the
    bounds' sign, the row of the measurement's age)."""
    T, n = 50, 6
    uv = np.c_[np.ones(T), RNG.uniform(-0.1, 0.1, (T, 2))]
    sq, srow = RNG.normal(size=(T, n)), RNG.normal(size=(T, n))
    Q, R, bound = np.array([1e-9, 2e-6, 3e-6]), 4e-8, np.array([0.02, 0.1, 0.12])
    p = params(SURFACE=1.0, AGE=0.004, R=R, LOSS=loss)
    p[K.Q0 : K.Q0 + 3], p[K.B0 : K.B0 + 3] = Q, bound
    for trial in range(40):
        A = RNG.normal(size=(3, 3)) * 1e-3
        plane = np.r_[RNG.normal(size=3) * 0.01, (A @ A.T).ravel(), trial]
        measured = RNG.normal(size=2 * n) * (1.0 if trial % 4 else 30.0)  # far: bounds
        t, lag, f_hat = RNG.uniform(0.0, 0.05), RNG.choice([0.0, 0.003]), RNG.uniform(1, 20)
        w = np.zeros(K.N_W)
        w[K.W_FHAT], w[K.W_DELTA], w[K.W_K_NEXT] = f_hat, -1e-3, K.index(t + 2e-3, lag, p)
        out = np.zeros(13)
        K.fit(t, lag, measured, frozen(plane), p, uv, sq, srow, *CURVE, w, out)
        k = min(max(int(round((t - 0.004 - lag) / 1e-3)), 0), T - 1)
        static = f_hat / max(1.0 + loss * (srow[k] @ measured[n:]), 0.5) if loss else f_hat
        depth = srow[k] @ (measured[:n] - sq[k]) - compression_ref(static, CURVE, 2e4)
        ref = fit_ref(plane, depth, uv[k], Q, R, bound)
        np.testing.assert_allclose(out, ref, rtol=1e-11, atol=1e-18)
        kn = int(w[K.W_K_NEXT])
        assert w[K.W_DELTA] == pytest.approx(-1e-3 - uv[kn] @ (ref[:3] - plane[:3]), abs=1e-15)
        np.testing.assert_array_equal(w[K.W_THETA : K.W_THETA + 3], out[:3])
        assert w[K.W_BASE] == pytest.approx(uv[kn] @ out[:3], abs=1e-15)
    assert (np.abs(out[:3]) <= bound).all()


def outputs_ref(k, t, delta_i, rate, f_d, theta, stopped, stop_t, mu, fs, tabs, p, c0):
    """Reference of the correction and feed-forward for a sample (numpy)."""
    g, h, uv, uv_rate, lat_maps, lat, lat_rate, plan, drag_map = tabs
    n = g.shape[1]
    c = c0.copy()
    draw1 = 0.8
    if p[K.DRAW0] <= t <= draw1:
        target = max(fs if p[K.LOSSY] else f_d, p[K.TOUCH])
        pressing, delta_ff = f_d, compression_ref(target, CURVE, p[K.K])
    elif t < p[K.DRAW0]:
        pressing, delta_ff = 0.0, compression_ref(p[K.TOUCH], CURVE, p[K.K])
    else:
        fade = max(0.0, 1.0 - (t - draw1) / p[K.LIFT])
        pressing, delta_ff = 0.0, fade * compression_ref(p[K.TOUCH], CURVE, p[K.K])
    if stopped:
        pressing, delta_ff = 0.0, 0.0
    halt = stopped and p[K.PLAN] > 0
    at = K.index(stop_t, 0.0, p) if halt else k
    delta_ff += uv[at] @ theta
    if not halt:
        rate += uv_rate[k] @ theta
    c[:n] = g[at] * (delta_ff + delta_i)
    c[n : 2 * n] = g[at] * rate
    c[:n] += lat_maps[at] @ lat
    c[n : 2 * n] += lat_maps[k] @ lat_rate
    if halt:
        c[:n] += plan[at, :n] - plan[k, :n]
        c[n : 2 * n] -= plan[k, n : 2 * n]
        c[2 * n :] = -plan[k, 2 * n :]
    else:  # the acceleration rows: zero but where a halt undoes the plan's
        c[2 * n :] = 0.0
    if pressing and mu:
        return c, drag_map[at] * (pressing * mu) + h[at] * pressing
    return c, h[at] * pressing


def test_outputs_for_matches_the_numpy_law():
    """The correction and the feed-forward for a row: the plane's depth and rate, the
    insertion's lateral offset, a protective stop's halt of the plan, the drag's push
    (would catch a row read at the wrong index, the halt's signs, a lost term)."""
    T, n = 50, 6
    tabs = (
        RNG.normal(size=(T, n)), RNG.normal(size=(T, n)), RNG.normal(size=(T, 3)),
        RNG.normal(size=(T, 3)), RNG.normal(size=(T, n, 2)), RNG.normal(size=2),
        RNG.normal(size=2), RNG.normal(size=(T, 3 * n)), RNG.normal(size=(T, n)),
    )  # fmt: skip
    p = params(DRAW0=0.01, SURFACE=1.0, INSERTION=1.0, DRAG=1.0, PLAN=1.0, LOSSY=1.0)
    for trial in range(60):
        k, t = int(RNG.integers(T)), RNG.choice([0.005, 0.02, 0.81, 0.9, 2.0])
        stopped, mu = trial % 3 == 0, RNG.choice([0.0, 0.3])
        args = (k, t, RNG.normal() * 1e-3, RNG.normal() * 1e-2, RNG.uniform(0, 20))
        theta = RNG.normal(size=3) * 1e-3
        rest = (stopped, RNG.uniform(0, 0.05), mu, RNG.uniform(0, 20))
        c0 = RNG.normal(size=3 * n)
        c, ff = c0.copy(), np.zeros(n)
        K.outputs_for(*args, theta, *rest, 0.0, 0.8, p, *CURVE, *tabs, c, ff)
        c_ref, ff_ref = outputs_ref(*args, theta, *rest, tabs, p, c0)
        np.testing.assert_allclose(c, c_ref, rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(ff, ff_ref, rtol=1e-12, atol=1e-15)


def sense_ref(t, draw1, f_d, raw, normal, x, stop, contact, tare, drag, c, tables):
    """Reference of the update's first part (Python), with its constants ``c``."""
    drag_dir, drag_full, index = tables
    force = raw - tare[1] * normal
    f_hat = float(force @ normal)
    searching = x[2] >= c["delay"]
    touching = f_hat >= (c["stop_N"] if searching else c["threshold"])
    no_contact_s = 0.0 if touching else x[2] + c["dt"]
    in_contact_s = contact[0] + c["dt"] if touching else 0.0
    stopped = stop[0] > 0.5
    stop_t, new_stop = stop[1], None
    if not stopped and c["limit"] is not None and float(np.sqrt(force @ force)) > c["limit"]:
        stopped, stop_t = True, t
        new_stop = [1.0, t, float(np.linalg.norm(force))]
    phase = int(tare[0]) if c["retare_s"] > 0 else 3
    fit = (
        not stopped
        and phase in (0, 3)
        and t >= c["hold"]
        and in_contact_s >= c["delay"]
        and f_hat >= c["fit_force"]
        and t <= draw1
    )
    mu, new_drag = float(drag[0]), None
    if (
        not stopped
        and c["draw0"] <= t <= draw1
        and in_contact_s >= c["delay"]
        and f_hat >= c["drag_force"]
    ):
        k_then = index(t - c["drag_age"])
        if drag_full[k_then]:
            sample = -float(force @ drag_dir[k_then]) / f_hat
            gain = max(c["drag_gain"], 1.0 / (drag[1] + 1.0))
            mu = min(max(mu + gain * (sample - mu), 0.0), c["max_mu"])
            new_drag = [mu, drag[1] + 1.0]
    if c["draw0"] <= t <= draw1:
        f_t = max(f_d, c["touch"])
    elif t < c["draw0"]:
        f_t = c["touch"]
    else:
        f_t = None
    if stopped:
        f_t = None
    return dict(
        f_hat=f_hat, touching=touching, no_contact_s=no_contact_s, in_contact_s=in_contact_s,
        stopped=stopped, stop_t=stop_t, new_stop=new_stop, fit=fit, mu=mu, new_drag=new_drag,
        f_t=f_t, phase=phase, force=force,
    )  # fmt: skip


def test_sense_matches_the_python_law_over_its_branches():
    """Contact (the search's stop at the light touch), the contact times, the protective
    stop, the plane fit's and the drag's conditions, the drag's coefficient and the force
    target, on random states across their thresholds (would catch a threshold's wrong
    side, the stop's norm, the drag's gain or index, the target's phases)."""
    T = 50
    c = dict(
        dt=2e-3, delay=0.05, stop_N=1.0, threshold=0.3, limit=25.0, retare_s=0.1, hold=0.01,
        fit_force=0.5, draw0=0.02, drag_force=0.5, drag_age=0.004, drag_gain=1e-3, max_mu=1.0,
        touch=1.0,
    )  # fmt: skip
    p = params(
        SEARCH_DELAY=c["delay"], SEARCH_STOP=c["stop_N"], THRESHOLD=c["threshold"],
        HAS_LIMIT=1.0, LIMIT=c["limit"], RETARE_S=c["retare_s"], HOLD=c["hold"],
        FIT_FORCE=c["fit_force"], DRAW0=c["draw0"], DRAG=1.0, DRAG_FORCE=c["drag_force"],
        DRAG_AGE=c["drag_age"], DRAG_GAIN=c["drag_gain"], MAX_MU=c["max_mu"], SURFACE=1.0,
        FEEDBACK=1.0, TOUCH=c["touch"],
    )  # fmt: skip
    uv, drag_dir = RNG.normal(size=(T, 3)), RNG.normal(size=(T, 3))
    drag_full = RNG.random(T) < 0.7
    index = lambda t: K.index(t, 0.0, p)  # noqa: E731
    normal = np.array([0.0, 0.0, 1.0])
    for trial in range(300):
        t, draw1, f_d = RNG.uniform(0.0, 0.06), 0.04, RNG.uniform(0.0, 12.0)
        raw = RNG.normal(size=3) * 3 + normal * RNG.choice([0.2, 0.8, 1.2, 5.0, 30.0])
        x = frozen([1e-3, 2e-3, RNG.choice([0.0, 0.049, 0.05, 0.2])])
        stop = frozen([float(trial % 7 == 0), 0.003, 30.0])
        contact = frozen([RNG.choice([0.0, 0.048, 0.2])])
        tare = frozen([RNG.choice([0.0, 1.0, 3.0]), RNG.normal() * 0.3, 0, 0, 0, 0.01, 0])
        drag = frozen([RNG.uniform(0, 0.5), RNG.choice([0.0, 5.0, 3000.0])])
        plane = frozen(RNG.normal(size=13))
        w, stop_out, drag_out = np.zeros(K.N_W), np.zeros(3), np.zeros(2)
        flags = K.sense(
            t, 0.0, draw1, f_d, raw, x, plane, stop, contact, tare, drag, normal, p, uv,
            drag_dir, drag_full, w, stop_out, drag_out,
        )  # fmt: skip
        ref = sense_ref(
            t, draw1, f_d, raw, normal, x, stop, contact, tare, drag, c,
            (drag_dir, drag_full, index),
        )  # fmt: skip
        assert w[K.W_FHAT] == pytest.approx(ref["f_hat"], rel=1e-14, abs=1e-14)
        assert (w[K.W_TOUCH] > 0, w[K.W_STOPPED] > 0) == (ref["touching"], ref["stopped"])
        assert (w[K.W_NO_CONTACT], w[K.W_IN_CONTACT]) == (ref["no_contact_s"], ref["in_contact_s"])
        assert (w[K.W_STOP_T], int(w[K.W_PHASE])) == (ref["stop_t"], ref["phase"])
        assert bool(flags & K.F_STOP) == (ref["new_stop"] is not None)
        if ref["new_stop"] is not None:
            np.testing.assert_allclose(stop_out, ref["new_stop"], rtol=1e-14)
        assert bool(flags & K.F_FIT) == ref["fit"]
        assert bool(flags & K.F_CONTACT) == (ref["in_contact_s"] != contact[0])
        assert bool(flags & K.F_DRAG) == (ref["new_drag"] is not None)
        assert w[K.W_MU] == pytest.approx(ref["mu"], rel=1e-13, abs=1e-15)
        if ref["new_drag"] is not None:
            np.testing.assert_allclose(drag_out, ref["new_drag"], rtol=1e-13)
        assert (w[K.W_HAS_FT] > 0) == (ref["f_t"] is not None)
        if ref["f_t"] is not None:
            assert w[K.W_FT] == ref["f_t"]
        np.testing.assert_allclose(w[K.W_FORCE : K.W_FORCE + 3], ref["force"], rtol=1e-15)
        phases = ref["phase"] < 3 and not ref["stopped"] and t < c["draw0"]
        assert bool(flags & K.F_PHASES) == phases


def rate_ref(t, s, c, to_seat, index):
    """Reference of the offset's rate (Python): the law's branches, the
    insertion's catch-up and its guard (``s``: the update's values, ``c``: the constants)."""
    dt, delta_i, f_t, f_hat, prev = c["dt"], s["delta_i"], s["f_t"], s["f_hat"], s["prev"]
    touching, no_contact_s, phase = s["touching"], s["no_contact_s"], s["phase"]
    ins = c["insertion"]
    if s["retare"] is not None:
        rate = s["retare"]
    elif s["insert"] is not None:
        rate = s["insert"]
    elif t < c["hold"] and f_t is not None:
        rate = 0.0
    elif f_t is None:
        rate = max(-c["search"], min(prev, 0.0) - c["search"] * dt / c["lift"])
    elif not c["feedback"]:
        rate = c["search"] if delta_i < 0.0 else 0.0
        if delta_i + dt * rate > 0.0:
            rate = -delta_i / dt
    elif f_t < c["threshold"] and f_hat < c["threshold"]:
        rate = 0.0
    else:
        rate = min(max(c["gain"] * (f_t - f_hat), -c["max_speed"]), c["max_speed"])
        if touching and phase == 0 and c["retare_s"] > 0 and t < c["draw0"]:
            rate = max(rate, 0.0)
        if no_contact_s >= c["delay"]:
            ramp = max(prev, 0.0) + c["accel"] * dt
            speed = c["search"]
            if ins and to_seat[index(t)] - delta_i <= c["standoff"] + c["seat_tol"]:
                speed = min(speed, c["seat_landing"])
            if c["retare_s"] > 0 and phase == 3 and t < c["draw0"]:
                gap = max(s["tare_depth"] - compression_ref(1.0, CURVE, 2e4) - s["depth"], 0.0)
                speed = min(speed, c["landing"] + np.sqrt(2.0 * c["accel"] * gap))
            rate = max(rate, min(speed, ramp))
    if (
        ins
        and s["insert"] is None
        and f_t is not None
        and delta_i < -c["standoff"]
        and no_contact_s >= c["delay"]
    ):
        gap = -c["standoff"] - delta_i
        rate = max(
            rate,
            min(
                c["catch_up"],
                np.sqrt(2.0 * c["decel"] * gap),
                max(prev, 0.0) + c["decel"] * dt,
                gap / dt,
            ),
        )
    if ins and f_t is not None:
        k = index(t)
        left = to_seat[k] - delta_i
        if left >= c["guard"][0]:
            plan_speed = (to_seat[k] - to_seat[index(t + dt)]) / dt
            if touching and left <= c["guard"][1]:
                cap = min(c["gain"] * (f_t - f_hat), 0.0)
            else:
                cap = np.sqrt(c["search"] ** 2 + 2.0 * c["decel"] * max(left - c["guard"][1], 0.0))
            rate = min(rate, cap - plan_speed)
    return rate


@pytest.mark.parametrize("insertion", [False, True])
@pytest.mark.parametrize("feedback", [True, False])
def test_offset_rate_matches_the_python_law_over_its_branches(insertion, feedback):
    """The offset's rate: the re-tare's and the insertion's own, the hold, the lift-off, the
    scripted approach, the admittance, the search and its ramp, the landing, the seat's
    landing speed, the insertion's catch-up and guard (would catch a branch's order or
    condition, a ramp's or a cap's arithmetic)."""
    T = 50
    c = dict(
        dt=2e-3, hold=0.01, search=0.008, lift=0.3, feedback=feedback, threshold=0.3,
        gain=1e-3, max_speed=0.01, retare_s=0.1, draw0=0.03, delay=0.05, accel=0.03,
        standoff=0.004, seat_tol=0.002, seat_landing=0.003, landing=0.002, catch_up=0.03,
        decel=0.1, guard=(0.001, 0.006), insertion=insertion,
    )  # fmt: skip
    p = params(
        HOLD=c["hold"], SEARCH_SPEED=c["search"], LIFT=c["lift"], FEEDBACK=float(feedback),
        THRESHOLD=c["threshold"], GAIN=c["gain"], MAX_SPEED=c["max_speed"],
        RETARE_S=c["retare_s"], DRAW0=c["draw0"], SEARCH_DELAY=c["delay"],
        SEARCH_ACCEL=c["accel"], STANDOFF=c["standoff"], SEAT_TOL=c["seat_tol"],
        HAS_SEAT_LANDING=1.0, SEAT_LANDING=c["seat_landing"], LANDING=c["landing"],
        CATCH_UP=c["catch_up"], GUARD_DECEL=c["decel"], GUARD=1.0, GUARD0=c["guard"][0],
        GUARD1=c["guard"][1], INSERTION=float(insertion),
    )  # fmt: skip
    to_seat = np.linspace(0.02, 0.0, T)
    index = lambda t: K.index(t, 0.0, p)  # noqa: E731
    seen = set()
    for _trial in range(400):
        t = RNG.choice([0.005, 0.02, 0.04, 0.045])
        override = RNG.choice(["none", "none", "none", "retare", "insert"])
        s = dict(
            delta_i=RNG.choice([-0.01, -0.003, 0.0, 0.002, 0.012, 0.017]) + RNG.normal() * 1e-4,
            f_t=RNG.choice([None, 0.1, 1.0, 5.0]), f_hat=RNG.choice([0.0, 0.2, 2.0, 8.0]),
            prev=RNG.choice([-0.006, 0.0, 0.004]), touching=bool(RNG.random() < 0.5),
            no_contact_s=RNG.choice([0.0, 0.06]), phase=int(RNG.choice([0, 1, 3])),
            retare=RNG.normal() * 1e-3 if override == "retare" else None,
            insert=RNG.normal() * 1e-3 if override == "insert" else None,
            tare_depth=RNG.uniform(0.0, 0.01), depth=RNG.uniform(0.0, 0.01),
        )  # fmt: skip
        w = np.zeros(K.N_W)
        w[K.W_DELTA], w[K.W_FHAT], w[K.W_PREV_RATE] = s["delta_i"], s["f_hat"], s["prev"]
        w[K.W_FT], w[K.W_HAS_FT] = (0.0, 0.0) if s["f_t"] is None else (s["f_t"], 1.0)
        w[K.W_TOUCH], w[K.W_NO_CONTACT] = float(s["touching"]), s["no_contact_s"]
        w[K.W_PHASE], w[K.W_TARE_DEPTH], w[K.W_DEPTH] = s["phase"], s["tare_depth"], s["depth"]
        for name, key in (("RETARE", "retare"), ("INSERT", "insert")):
            if s[key] is not None:
                w[getattr(K, f"W_{name}")], w[getattr(K, f"W_HAS_{name}")] = s[key], 1.0
        rate = K.offset_rate(t, w, p, to_seat, 0.0, *CURVE)
        assert rate == pytest.approx(rate_ref(t, s, c, to_seat, index), rel=1e-13, abs=1e-16)
        seen.add(round(rate, 12))
    assert len(seen) > 20  # (many branches taken)
