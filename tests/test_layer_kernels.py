"""The force layer's compiled kernels (fmil_drake/systems/_layer_kernels.py) against the
arithmetic they replace, written here in numpy (the layer's Python of before), on seeded
random inputs and their edge cases."""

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
    """The layer's _outputs_for of before (numpy)."""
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
