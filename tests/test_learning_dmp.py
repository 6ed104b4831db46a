"""DMP and force DMP (paper Eq. 11-15): reproduction, goal convergence, temporal scaling."""

from __future__ import annotations

import numpy as np
import pytest

from fmil_drake.io.datasets import load_shape
from fmil_drake.learning.dmp import DMP, ForceDMP, contact_level, linear_rollout
from fmil_drake.learning.phase import CanonicalSystem, GaussianBasis

LASA_SHAPES = ["GShape", "Sshape", "Angle", "Snake", "heee", "WShape"]


def ramp_hold_ramp(t: np.ndarray, level: float = 10.0, ramp: float = 2.0) -> np.ndarray:
    """0 -> level over `ramp` s, hold, level -> 0 over the last `ramp` s (smoothstep ramps)."""
    dur = t[-1] - t[0]
    up = np.clip((t - t[0]) / ramp, 0.0, 1.0)
    down = np.clip((t[-1] - t) / ramp, 0.0, 1.0)
    smooth = lambda u: u * u * (3.0 - 2.0 * u)  # noqa: E731
    assert dur > 2 * ramp
    return level * smooth(up) * smooth(down)


@pytest.mark.parametrize("name", LASA_SHAPES)
def test_dmp_reproduces_lasa_shape(name: str) -> None:
    rec = load_shape(name)[2]
    dmp = DMP(2, n_basis=200).fit(rec.t, rec.pos)
    y, yd, ydd = dmp.rollout(rec.t)
    assert y.shape == yd.shape == ydd.shape == rec.pos.shape
    mean_dist = np.linalg.norm(y - rec.pos, axis=1).mean()
    assert mean_dist < 0.01 * rec.size


def test_too_few_basis_functions_do_not_reproduce() -> None:
    """The reproduction test can fail: 5 basis functions cannot draw the S."""
    rec = load_shape("Sshape")[0]
    y, _, _ = DMP(2, n_basis=5).fit(rec.t, rec.pos).rollout(rec.t)
    assert np.linalg.norm(y - rec.pos, axis=1).mean() > 0.01 * rec.size


def test_dmp_converges_to_new_goal() -> None:
    rec = load_shape("GShape")[0]
    dmp = DMP(2).fit(rec.t, rec.pos)
    tau = rec.t[-1] - rec.t[0]
    goal = rec.pos[-1] + np.array([5.0, -8.0])
    t = np.linspace(0.0, 3.0 * tau, 3000)
    y, yd, _ = dmp.rollout(t, goal=goal, duration=tau)
    assert np.linalg.norm(y[-1] - goal) < 1e-3 * rec.size
    assert np.linalg.norm(yd[-1]) < 1e-3 * rec.size / tau
    # and the start is kept
    assert np.allclose(y[0], rec.pos[0], rtol=0, atol=1e-12)


def test_dmp_new_start_translates_shape() -> None:
    rec = load_shape("Sshape")[1]
    dmp = DMP(2).fit(rec.t, rec.pos)
    shift = np.array([12.0, -3.0])
    y, _, _ = dmp.rollout(rec.t, y0=rec.pos[0] + shift, goal=rec.pos[-1] + shift)
    assert np.linalg.norm(y - (rec.pos + shift), axis=1).mean() < 0.01 * rec.size


def test_diagonal_scaling_scales_shape() -> None:
    t = np.linspace(0.0, 2.0, 801)
    y = np.column_stack([np.sin(np.pi * t / 4.0), t / 2.0 + 0.2 * np.sin(np.pi * t)])
    dmp = DMP(2, spatial_scaling="diagonal").fit(t, y)
    y2, _, _ = dmp.rollout(t, y0=2.0 * y[0], goal=2.0 * y[-1])
    assert np.max(np.abs(y2 - 2.0 * y)) < 1e-3


def test_dmp_temporal_scaling() -> None:
    rec = load_shape("Angle")[0]
    dmp = DMP(2).fit(rec.t, rec.pos)
    tau = rec.t[-1] - rec.t[0]
    t1 = np.linspace(0.0, tau, 4001)
    t2 = np.linspace(0.0, 2.0 * tau, 8001)
    y1, yd1, ydd1 = dmp.rollout(t1)
    y2, yd2, ydd2 = dmp.rollout(t2)
    assert np.max(np.abs(y2[::2] - y1)) < 1e-5 * rec.size
    assert np.allclose(yd2[::2], 0.5 * yd1, atol=1e-5 * np.abs(yd1).max())
    assert np.allclose(ydd2[::2], 0.25 * ydd1, atol=1e-4 * np.abs(ydd1).max())


def test_nonzero_start_and_end_velocity() -> None:
    t = np.linspace(0.0, 3.0, 3001)
    y = np.column_stack([np.sin(t), np.cos(2.0 * t), 0.3 * t])  # moving at both ends
    dmp = DMP(3).fit(t, y)
    yr, ydr, _ = dmp.rollout(t)
    assert np.max(np.abs(yr - y)) < 1e-4
    assert np.allclose(ydr[0], [1.0, 0.0, 0.3], atol=1e-6)
    assert np.allclose(ydr[-1], [np.cos(3.0), -2.0 * np.sin(6.0), 0.3], atol=1e-2)


def test_linear_rollout_matches_closed_form() -> None:
    """f = 0, beta = alpha/4: critically damped, y = g + (e0 + (ed0 + w e0) t) exp(-w t)."""
    alpha, beta, tau = 60.0, 15.0, 4.0
    w = alpha / (2.0 * tau)
    t = np.linspace(0.0, 2.0, 2001)
    y0, yd0, g = np.array([1.0, -2.0]), np.array([0.5, 3.0]), np.array([0.2, 0.1])
    y, yd, _ = linear_rollout(t, np.zeros((t.size, 2)), y0, yd0, g, tau, alpha, beta)
    e0 = y0 - g
    exact = g + (e0 + (yd0 + w * e0) * t[:, None]) * np.exp(-w * t[:, None])
    assert np.max(np.abs(y - exact)) < 1e-10
    # the non-uniform grid takes the per-step path and agrees
    tn = np.sort(np.concatenate([t, [0.0005, 1.2345]]))
    yn, _, _ = linear_rollout(tn, np.zeros((tn.size, 2)), y0, yd0, g, tau, alpha, beta)
    exact_n = g + (e0 + (yd0 + w * e0) * tn[:, None]) * np.exp(-w * tn[:, None])
    assert np.max(np.abs(yn - exact_n)) < 1e-10


def test_the_compiled_rollout_is_the_exact_step_recursion() -> None:
    """With a forcing term, the uniform grid's compiled loop (learning/_kernels.py) gives the
    FOH step ``x[k+1] = Phi x[k] + G0 u[k] + G1 u[k+1]`` run sample by sample, and the
    acceleration of the transformation system; catches a wrong coefficient, column or
    sample in the kernel."""
    from fmil_drake.learning.dmp import _foh_matrices, rest_position_rollout

    alpha, beta, tau = 60.0, 15.0, 3.0
    t = np.linspace(0.0, 0.4, 401)
    rng = np.random.default_rng(3)
    f = rng.standard_normal((t.size, 3))
    y0, yd0, g = rng.standard_normal(3), rng.standard_normal(3), rng.standard_normal(3)
    y, yd, ydd = linear_rollout(t, f, y0, yd0, g, tau, alpha, beta)
    phi, g0, g1 = _foh_matrices(tau, alpha, beta, t[1] - t[0])
    u = f + alpha * beta * g
    x = np.stack([y0, tau * yd0])  # (2, 3): position, v = tau yd
    for k in range(t.size - 1):
        assert np.allclose(y[k], x[0], atol=1e-9) and np.allclose(yd[k], x[1] / tau, atol=1e-8)
        x = phi @ x + np.outer(g0, u[k]) + np.outer(g1, u[k + 1])
    assert np.allclose(y[-1], x[0], atol=1e-9) and np.allclose(yd[-1], x[1] / tau, atol=1e-8)
    assert np.allclose(ydd, (alpha * (beta * (g - y) - tau * yd) + f) / tau**2, atol=1e-9)
    # a forcing column's response from rest: the same recursion with zero start and goal
    z = np.zeros(3)
    np.testing.assert_allclose(
        rest_position_rollout(t, f, tau, alpha, beta),
        linear_rollout(t, f, z, z, z, tau, alpha, beta)[0],
        atol=1e-12,
    )


def test_tabulated_forcing_matches_direct_evaluation() -> None:
    rec = load_shape("Snake")[0]
    dmp = DMP(2).fit(rec.t, rec.pos)
    x = np.random.default_rng(0).uniform(0.0, 1.0, 2000)
    exact = dmp.forcing_exact(x)
    assert np.max(np.abs(dmp.forcing(x) - exact)) < 1e-4 * np.abs(exact).max()


def test_basis_is_normalized_and_band_exact() -> None:
    basis = GaussianBasis(50, CanonicalSystem(0.01))
    x = np.linspace(-0.1, 1.1, 501)
    dense = basis.dense(x)
    assert np.allclose(dense.sum(axis=1), 1.0)
    s = basis.canonical.phase(x)
    full = np.exp(-((s[:, None] - basis.centers) ** 2) / (2.0 * basis.variances))
    full /= full.sum(axis=1, keepdims=True)
    inside = (x >= 0) & (x <= 1)
    assert np.max(np.abs(dense[inside] - full[inside])) < 1e-9


def test_force_dmp_ramp_hold_ramp_and_new_goal() -> None:
    t = np.linspace(0.0, 30.0, 30001)
    force = ramp_hold_ramp(t, 10.0)
    fdmp = ForceDMP().fit(t, force)
    assert abs(fdmp.reference_level - 10.0) < 1e-9
    f, fd, _ = fdmp.rollout(t)
    assert np.max(np.abs(f - force)) < 0.01 * 10.0
    f15, fd15, _ = fdmp.rollout(t, force_goal=15.0)
    hold = (t > 3.0) & (t < 27.0)
    assert np.max(np.abs(f15[hold] - 15.0)) < 0.01 * 15.0
    assert np.allclose(f15, 1.5 * f, rtol=0, atol=1e-9)
    assert abs(f15[0]) < 1e-6 and abs(f15[-1]) < 0.01 * 15.0
    # the same profile in half the time (shared tau): the force rate doubles
    th = np.linspace(0.0, 15.0, 15001)
    fh, fdh, _ = fdmp.rollout(th)
    assert np.allclose(fh, f[::2], rtol=0, atol=1e-5)  # 3.9e-6 measured
    assert np.allclose(fdh, 2.0 * fd[::2], rtol=0, atol=1e-4)  # 5.1e-5 measured


def test_contact_level_and_zero_force_goal_error() -> None:
    t = np.linspace(0.0, 1.0, 101)
    assert contact_level(np.zeros(5)) == 0.0
    fdmp = ForceDMP(n_basis=20).fit(t, np.zeros_like(t))
    with pytest.raises(ValueError, match="zero"):
        fdmp.rollout(t, force_goal=5.0)


def test_dmp_input_errors() -> None:
    dmp = DMP(3)
    with pytest.raises(RuntimeError, match="not fitted"):
        dmp.rollout(np.linspace(0, 1, 10))
    t = np.linspace(0.0, 1.0, 50)
    with pytest.raises(ValueError, match="shape"):
        dmp.fit(t, np.zeros((50, 2)))
    with pytest.raises(ValueError, match="increasing"):
        dmp.fit(t[::-1], np.zeros((50, 3)))
    bad = np.zeros((50, 3))
    bad[3, 1] = np.nan
    with pytest.raises(ValueError, match="non-finite"):
        dmp.fit(t, bad)


def test_first_order_hold_undoes_a_held_signal() -> None:
    """A signal sampled every 8 plant steps and held (the CB3's 125 Hz estimate on the 1 kHz
    grid) becomes the linear interpolation of its samples; a signal that changes at every
    sample, and one that barely changes, are left alone."""
    from fmil_drake.learning.dmp import first_order_hold, hold_stride

    t = np.arange(0.0, 2.0, 1e-3)
    smooth = 5.0 + np.sin(2 * np.pi * 0.7 * t)
    held = smooth[(np.arange(len(t)) // 8) * 8]
    assert hold_stride(held) == 8 and hold_stride(smooth) == 1
    out = first_order_hold(held)
    # Each held value at the middle of its hold (index 8 k + 4), linear in between.
    knots = np.arange(4, len(t) - 8, 8)
    np.testing.assert_allclose(out[knots], smooth[knots - 4], atol=1e-9)
    linear = np.interp(np.arange(len(t)), knots, smooth[knots - 4])
    np.testing.assert_allclose(out[knots[0] : knots[-1]], linear[knots[0] : knots[-1]], atol=1e-9)
    assert np.all(out[:5] == held[0])  # starts as flat as held
    assert np.abs(held - smooth).max() > 1e-2
    np.testing.assert_array_equal(first_order_hold(smooth), smooth)
    step = np.r_[np.zeros(10), np.ones(10)]  # one change: nothing to tell
    np.testing.assert_array_equal(first_order_hold(step), step)
    np.testing.assert_allclose(
        first_order_hold(np.column_stack([held, 2 * held])), np.column_stack([out, 2 * out])
    )


def test_a_held_force_is_learned_as_its_samples_interpolated() -> None:
    """Learned from a force held every 8 samples, the force DMP misses the profile by a
    staircase's second differences (0.088 N at worst here); learned from its first-order
    hold, as from the profile itself half a hold (4 ms) later."""
    from fmil_drake.learning import ForceMotionSkill, SkillConfig
    from fmil_drake.learning.dmp import first_order_hold

    T = 10.0
    t = np.arange(0.0, T + 1e-9, 1e-3)
    pos = np.column_stack(
        [0.1 * np.sin(2 * np.pi * t / T), 0.05 * (1 - np.cos(2 * np.pi * t / T)), np.zeros_like(t)]
    )
    force = ramp_hold_ramp(t, 10.0, 1.0) * (1 + 0.1 * np.sin(2 * np.pi * 0.3 * t))
    held = force[(np.arange(len(t)) // 8) * 8]
    cfg = SkillConfig(reproduction_nodes=0)

    def worst(f, delay=0.0):
        g = ForceMotionSkill.learn([(t, pos, f)], cfg).generate(T)
        return np.abs(g.force - np.interp(g.t - delay, t, force)).max()

    exact, staircase = worst(force), worst(held)
    interpolated = worst(first_order_hold(held), 0.004)
    print(
        f"worst force error: exact {exact:.4f} N, staircase {staircase:.4f} N, "
        f"interpolated {interpolated:.4f} N"
    )
    assert staircase > 0.05
    assert interpolated < 0.2 * staircase and interpolated < 1.5 * exact + 1e-3
