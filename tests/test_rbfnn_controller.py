"""Adaptive and conventional RBFNN controllers (paper Sec. 3.2, Eq. 32-40)."""

import numpy as np
import pytest
from pydrake.systems.framework import DiagramBuilder

from fmil_drake.diagrams.tracking import free_space_circle, simulate_tracking
from fmil_drake.errors import InputError
from fmil_drake.systems.rbfnn_controller import (
    MAX_P2_RATIO,
    UR5_EFFORT_LIMITS,
    AdaptiveRBFNNController,
    ConventionalRBFNNController,
    RBFNetwork,
    RBFNNConfig,
    barrier_transform,
    resolve_gains,
)

DT = 2e-3
#: The UR5 + pen's mass-matrix diagonal near the ready pose (kg m^2).
M_DIAG = np.array([0.425, 1.075, 0.575, 0.0175, 0.0044, 1.3e-4])


def config(**cfg) -> RBFNNConfig:
    """Gains derived for DT and M_DIAG, the other fields as given."""
    return resolve_gains(RBFNNConfig(**cfg), M_DIAG, DT)


@pytest.fixture(scope="module")
def samples():
    """A synthetic desired trajectory (T, 18): smooth, deterministic."""
    rng = np.random.default_rng(0)
    t = np.linspace(0.0, 4.0, 4001)
    q0 = np.array([1.25, -0.96, -2.39, 0.21, 0.32, 0.0])
    amp = rng.uniform(0.02, 0.1, 6)
    w = 2 * np.pi / 2.0
    q = q0 + amp * np.sin(w * t)[:, None]
    qd = amp * w * np.cos(w * t)[:, None]
    qdd = -amp * w**2 * np.sin(w * t)[:, None]
    return np.hstack([q, qd, qdd])


def make(cls, samples, **cfg):
    c = cls(samples, config(**cfg), DT)
    ctx = c.CreateDefaultContext()
    return c, ctx


def torque_of(c, ctx):
    """The torque the controller holds after one update from this context's inputs."""
    state = c.AllocateDiscreteVariables()
    c.CalcForcedDiscreteVariableUpdate(ctx, state)
    return state.get_vector(1).get_value().copy()


def fix(c, ctx, x, d):
    c.state_input.FixValue(ctx, x)
    c.desired_input.FixValue(ctx, d)


def test_barrier_transform():
    iota = np.full(6, 0.02)
    E = np.array([1e-5, -1e-4, 0.005, -0.01, 0.015, 0.019])
    sigma = barrier_transform(E, iota)
    np.testing.assert_allclose(sigma, E / np.cos(np.pi * E**2 / (2 * iota**2)) ** 2)
    # It is the gradient of the barrier V = (iota^2 / pi) tan(pi E^2 / (2 iota^2)).
    V = lambda e: iota**2 / np.pi * np.tan(np.pi * e**2 / (2 * iota**2))  # noqa: E731
    h = 1e-9
    np.testing.assert_allclose(sigma, (V(E + h) - V(E - h)) / (2 * h), rtol=1e-5)
    assert abs(sigma[0] / E[0] - 1) < 1e-9  # ~E for small errors
    assert np.all(np.sign(sigma) == np.sign(E))  # never changes sign (unlike sin form)
    assert np.all(np.diff(barrier_transform(np.linspace(0, 0.0197, 200), iota[:1])) > 0)
    # Clipped at 0.99 iota: finite, large, odd.
    big = barrier_transform(np.array([0.05, -1.0]), iota[:2])
    edge = 0.99 * 0.02 / np.cos(np.pi * 0.99**2 / 2) ** 2
    np.testing.assert_allclose(big, [edge, -edge])


def test_network_placement(samples):
    net = RBFNetwork.from_samples(samples, 32, 2.0, 0.5, np.full(18, 0.05), True)
    assert net.num_nodes == 33 and net.centres.shape == (32, 18)
    assert np.abs(net.centres).max() <= 1.0 + 1e-12  # normalized to [-1, 1]
    # A centre's own input activates it fully; the bias node is always 1.
    a = net.mid + net.centres[5] / net.inv_half
    phi = net.phi(a).copy()
    assert phi[5] == pytest.approx(1.0) and phi[-1] == 1.0
    np.testing.assert_allclose(phi, net.phi_batch(a[None])[0], atol=1e-12)
    # Deterministic.
    again = RBFNetwork.from_samples(samples, 32, 2.0, 0.5, np.full(18, 0.05), True)
    np.testing.assert_array_equal(net.centres, again.centres)
    # A constant trajectory: one centre, the minimum width, no division by zero.
    still = RBFNetwork.from_samples(
        np.repeat(samples[:1], 10, 0), 32, 2.0, 0.5, np.full(18, 0.05), False
    )
    assert still.num_nodes == 1 and still.width == 0.5


def test_ports_and_sizes(samples):
    c, ctx = make(AdaptiveRBFNNController, samples, n_centres=16)
    assert c.state_input.size() == 12 and c.desired_input.size() == 18
    assert c.torque_output.size() == 6
    assert c.weights_output.size() == 6 * c.num_nodes == 6 * 17
    assert c.feedforward_input is None and c.num_input_ports() == 2
    cf = AdaptiveRBFNNController(samples, config(n_centres=16), DT, with_feedforward=True)
    assert cf.get_input_port(2).get_name() == "feedforward"
    # The torque is held over the period (a state): no direct feedthrough, no Python per step.
    for out in (c.torque_output, c.weights_output):
        assert not c.HasDirectFeedthrough(c.state_input.get_index(), out.get_index())


def test_gains_derive_from_the_period_and_the_model():
    for period in (1e-3, 2e-3, 8e-3):
        g = resolve_gains(RBFNNConfig(), M_DIAG, period)
        np.testing.assert_allclose(np.asarray(g.p2) * period / M_DIAG, 0.6)
        np.testing.assert_allclose(np.asarray(g.p1) * period, 0.15)
        # The adaptation (an integral on r) sits a quarter of the velocity loop's bandwidth
        # P2 / M below it, and never above 100/s.
        assert g.adaptation_bandwidth == pytest.approx(min(100.0, 0.25 * 0.6 / period))
    # With latency the bandwidth follows the cut gains; given gains set it too.
    g = resolve_gains(RBFNNConfig(), M_DIAG, 8e-3, latency_cycles=1)
    assert g.adaptation_bandwidth == pytest.approx(0.25 * 0.6 / 3 / 8e-3)
    p2 = list(0.3 * M_DIAG / 2e-3)
    g = resolve_gains(RBFNNConfig(p2=p2), M_DIAG, 2e-3)
    assert g.adaptation_bandwidth == pytest.approx(0.25 * 0.3 / 2e-3)
    # Given gains are kept, and the P2 T / M_kk bound is a rule, not a warning.
    given = [170.0, 430.0, 230.0, 7.0, 1.75, 0.053]  # the old 1 ms gains
    assert resolve_gains(RBFNNConfig(p2=given), M_DIAG, 1e-3).p2 == given
    with pytest.raises(InputError, match=r"rbfnn\.p2\[5\]: P2 x control period / M_kk = 0\.82"):
        resolve_gains(RBFNNConfig(p2=given), M_DIAG, 2e-3)
    assert 0.6 <= MAX_P2_RATIO < 0.8
    with pytest.raises(ValueError, match="resolve_gains"):
        AdaptiveRBFNNController(np.zeros((10, 18)), RBFNNConfig(), DT)


def test_torque_law_and_feedforward(samples):
    cfg = dict(n_centres=16)
    c = AdaptiveRBFNNController(samples, config(**cfg), DT, with_feedforward=True)
    ctx = c.CreateDefaultContext()
    d = samples[700]
    x = np.hstack([d[:6] - [1e-3, -2e-3, 5e-4, 0, 1e-4, -1e-4], d[6:12] + 0.01])
    fix(c, ctx, x, d)
    ff = np.array([0.5, -0.5, 1.0, 0.1, -0.1, 0.01])
    c.feedforward_input.FixValue(ctx, ff)
    rng = np.random.default_rng(3)
    W = rng.normal(0, 0.1, (6, c.num_nodes))
    ctx.SetDiscreteState(0, W.ravel())
    cf = c.config
    E = d[:6] - x[:6]
    r = d[6:12] + np.asarray(cf.p1) * barrier_transform(E, np.asarray(cf.iota)) - x[6:]
    phi = c.network.phi_batch(np.hstack([x[:6], d[6:]])[None])[0]
    expected = np.asarray(cf.p2) * r + W @ phi + ff
    np.testing.assert_allclose(torque_of(c, ctx), expected, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(c.weights_output.Eval(ctx), W.ravel())
    # The output serves the held torque: what the last update computed, until the next.
    ctx.SetDiscreteState(1, expected)
    np.testing.assert_array_equal(c.torque_output.Eval(ctx), expected)


def test_torque_saturates_at_effort_limits(samples):
    for cls in (AdaptiveRBFNNController, ConventionalRBFNNController):
        c, ctx = make(cls, samples, n_centres=8)
        d = samples[0]
        sign = np.array([1, -1, 1, -1, 1, -1])
        fix(c, ctx, np.hstack([d[:6] - 0.5 * sign, d[6:12] - 1e3 * sign]), d)
        np.testing.assert_allclose(torque_of(c, ctx), sign * np.asarray(UR5_EFFORT_LIMITS))


def _one_update(c, ctx):
    state = c.AllocateDiscreteVariables()
    c.CalcForcedDiscreteVariableUpdate(ctx, state)
    return state.get_vector(0).get_value().reshape(6, c.num_nodes)


def test_weight_law_step(samples):
    """W+ = (W + dt L phi r) / (1 + dt L delta), delta = 0 below the threshold."""
    c, ctx = make(AdaptiveRBFNNController, samples, n_centres=16)
    d = samples[1500]
    x = np.hstack([d[:6] - 2e-4, d[6:12] - 1e-3])
    fix(c, ctx, x, d)
    W = np.random.default_rng(4).normal(0, 0.2, (6, c.num_nodes))
    ctx.SetDiscreteState(0, W.ravel())
    cf = c.config
    r = d[6:12] + np.asarray(cf.p1) * barrier_transform(d[:6] - x[:6], np.asarray(cf.iota)) - x[6:]
    phi = c.network.phi_batch(np.hstack([x[:6], d[6:]])[None])[0]
    phi_sq_max = (c.network.phi_batch(samples[::2]) ** 2).sum(axis=1).max()
    L = cf.adaptation_bandwidth * np.asarray(cf.p2) / phi_sq_max
    np.testing.assert_allclose(c.learning_rate, L, rtol=1e-3)
    W_next = _one_update(c, ctx)
    np.testing.assert_allclose(
        W_next, W + DT * c.learning_rate[:, None] * np.outer(r, phi), rtol=1e-12, atol=1e-15
    )
    # The torque of the same update is computed from the same signals, with the old weights.
    np.testing.assert_allclose(
        torque_of(c, ctx), np.asarray(cf.p2) * r + W @ phi, rtol=1e-12, atol=1e-12
    )
    # The P2-normalized step bound: one step changes the network torque by at most
    # gamma dt times the proportional torque.
    assert np.all(
        np.abs(DT * c.learning_rate * (phi @ phi) * r)
        <= cf.adaptation_bandwidth * DT * np.abs(np.asarray(cf.p2) * r) + 1e-15
    )


def test_switching_delta_modification(samples):
    c, ctx = make(AdaptiveRBFNNController, samples, n_centres=16)
    conv, conv_ctx = make(ConventionalRBFNNController, samples, n_centres=16)
    d = samples[100]
    x = np.hstack([d[:6], d[6:12]])  # zero error: r = 0, only the leak acts
    fix(c, ctx, x, d)
    fix(conv, conv_ctx, x, d)
    w_bar = c.w_bar
    direction = np.random.default_rng(5).normal(size=(6, c.num_nodes))
    direction /= np.linalg.norm(direction, axis=1, keepdims=True)
    leak = 1.0 / (1.0 + DT * c.config.leak_rate)
    np.testing.assert_allclose(c.learning_rate * c.delta_bar, c.config.leak_rate)
    for scale, on in ((0.999, False), (1.001, True)):
        W = scale * w_bar[:, None] * direction
        ctx.SetDiscreteState(0, W.ravel())
        conv_ctx.SetDiscreteState(0, W.ravel())
        np.testing.assert_array_equal(c.leak_active(W), np.full(6, on))
        np.testing.assert_allclose(_one_update(c, ctx), W * (leak if on else 1.0), rtol=1e-12)
        # Conventional: the leak is always on.
        np.testing.assert_allclose(_one_update(conv, conv_ctx), W * leak, rtol=1e-12)
    # Mixed: only the joints above their threshold leak.
    W = w_bar[:, None] * direction * np.array([0.5, 2, 0.5, 2, 0.5, 2])[:, None]
    ctx.SetDiscreteState(0, W.ravel())
    factor = np.where([False, True, False, True, False, True], leak, 1.0)[:, None]
    np.testing.assert_allclose(_one_update(c, ctx), W * factor, rtol=1e-12)


def test_conventional_uses_the_linear_error(samples):
    c, ctx = make(ConventionalRBFNNController, samples, n_centres=8, effort_limits=[1e4] * 6)
    d = samples[10]
    E = np.full(6, 0.015)  # 0.75 iota: the barrier would amplify it
    fix(c, ctx, np.hstack([d[:6] - E, d[6:12]]), d)
    np.testing.assert_allclose(
        torque_of(c, ctx), np.asarray(c.config.p2) * np.asarray(c.config.p1) * E
    )
    a, actx = make(AdaptiveRBFNNController, samples, n_centres=8, effort_limits=[1e4] * 6)
    fix(a, actx, np.hstack([d[:6] - E, d[6:12]]), d)
    assert np.all(np.abs(torque_of(a, actx)) > 1.5 * np.abs(torque_of(c, ctx)))


def test_config_validation(samples):
    with pytest.raises(ValueError, match="gamma \\* dt < 1"):
        AdaptiveRBFNNController(
            samples, RBFNNConfig(adaptation_bandwidth=2000.0, p1=[1.0] * 6, p2=[1.0] * 6), DT
        )
    with pytest.raises(ValueError, match="RBFNNConfig.p1: expected 6 values"):
        AdaptiveRBFNNController(samples, RBFNNConfig(p1=[1.0, 2.0], p2=[1.0] * 6), DT)
    with pytest.raises(ValueError, match="desired_samples"):
        AdaptiveRBFNNController(samples[:, :10], None, DT)


# ----------------------------------------------------------------------------- system level
@pytest.fixture(scope="module")
def tracking(request):
    """Both controllers on the real scene, a 3 cm circle 2 cm in front of the board, 6 s."""
    from fmil_drake.io.scenario import default_scenario

    s = default_scenario()
    traj = free_space_circle(s, standoff_m=0.02, radius_m=0.03, period_s=2.5, duration_s=6.0)
    return {
        cls: simulate_tracking(s, traj, cls)
        for cls in (AdaptiveRBFNNController, ConventionalRBFNNController)
    }


def test_free_space_tracking_adaptive_beats_conventional_at_the_default_leak(tracking):
    """The paper's Fig. 6 comparison: the conventional controller at the default fixed leak
    (``rbfnn.leak_rate``).  Against the conventional's best leak (a grid) it is a tie in free
    space (benchmarks/compare_controllers.py --conditions, docs/RESULTS.md): this test says
    only that the switching beats a leak that is always on at that rate."""
    adaptive = tracking[AdaptiveRBFNNController].max_error_after(1.0)
    conventional = tracking[ConventionalRBFNNController].max_error_after(1.0)
    print(
        f"max joint tracking error after 1 s: adaptive {adaptive:.3e} rad, "
        f"conventional {conventional:.3e} rad"
    )
    assert adaptive < 5e-4  # paper Fig. 6
    assert adaptive < conventional


def test_free_space_tracking_respects_effort_limits(tracking):
    for r in tracking.values():
        assert np.all(np.abs(r.torque) <= np.asarray(UR5_EFFORT_LIMITS) + 1e-9)
        assert np.all(np.isfinite(r.weights))


def test_free_space_tracking_the_network_carries_the_load(tracking):
    """Gravity is not in the controller: over the last 2 s the adaptive network's own torque
    (W^T phi) is the nominal model's holding torque on the loaded joints (more than 1 N m:
    here shoulder lift 2 N m, elbow 15 N m) within 20 % (the circle's inertial torque is the
    rest: 13 % and 2 % measured) and the feedback carries under 10 % of it (4 % and 1 %).
    The conventional controller's fixed leak holds its weights short of that, so its feedback
    carries more (20 % measured): the switching delta-modification's effect."""
    from fmil_drake.io.scenario import default_scenario
    from fmil_drake.world.scene import make_plant_model
    from fmil_drake.world.sensing import holding_torque

    model = make_plant_model(default_scenario().cell())
    shares = {}
    for cls, r in tracking.items():
        late = r.t >= r.t[-1] - 2.0
        hold = np.array([holding_torque(model, q) for q in r.q[late][::50]])
        loaded = np.abs(hold).mean(axis=0) > 1.0
        assert loaded.sum() >= 2, hold.mean(axis=0)
        hold = hold[:, loaded]
        net = r.network_torque[late][::50][:, loaded]
        feedback = (r.torque - r.network_torque)[late][::50][:, loaded]
        scale = np.abs(hold).mean(axis=0)
        err = np.abs(net - hold).mean(axis=0) / scale
        shares[cls] = np.abs(feedback).mean(axis=0) / scale
        print(f"{cls.__name__}: network vs holding torque {err}, feedback share {shares[cls]}")
        if cls is AdaptiveRBFNNController:
            assert np.all(err < 0.2) and np.all(shares[cls] < 0.1), (err, shares[cls])
    assert np.all(shares[ConventionalRBFNNController] > 2 * shares[AdaptiveRBFNNController])


def test_free_space_tracking_is_deterministic(tracking):
    from fmil_drake.io.scenario import default_scenario

    s = default_scenario()
    traj = free_space_circle(s, standoff_m=0.02, radius_m=0.03, period_s=2.5, duration_s=1.0)
    a = simulate_tracking(s, traj)
    b = simulate_tracking(s, traj)
    np.testing.assert_array_equal(a.q, b.q)
    np.testing.assert_array_equal(a.weights, b.weights)


def test_builds_without_algebraic_loop():
    """Controller between the plant's state and actuation: Build() succeeds."""
    from pydrake.systems.primitives import ConstantVectorSource

    from fmil_drake.io.scenario import default_scenario
    from fmil_drake.world.scene import add_scene

    s = default_scenario()
    b = DiagramBuilder()
    scene = add_scene(b, s.cell())
    samples = np.tile(np.hstack([s.robot.q0, np.zeros(12)]), (10, 1))
    c = b.AddSystem(
        AdaptiveRBFNNController(samples, config(n_centres=4), DT, with_feedforward=True)
    )
    src = b.AddSystem(ConstantVectorSource(samples[0]))
    ff = b.AddSystem(ConstantVectorSource(np.zeros(6)))
    b.Connect(scene.plant.get_state_output_port(scene.ur5), c.state_input)
    b.Connect(src.get_output_port(), c.desired_input)
    b.Connect(ff.get_output_port(), c.feedforward_input)
    b.Connect(c.torque_output, scene.plant.get_actuation_input_port(scene.ur5))
    b.Build()


def test_the_compiled_step_is_the_law_in_every_variant(samples):
    """The update is one compiled loop (``_step_kernels.rbfnn_step``); against the law written
    in numpy (barrier clipped, slope-capped or off, switching or a fixed leak, latency
    prediction, feed-forward, saturation, the bias node), the torque, the weights, the
    predictor's history and the leak counters agree to round-off.  A wrong index, a branch
    on the wrong variant or the old weights in the step would fail it."""
    from fmil_drake.systems.rbfnn_controller import (
        AdaptiveRBFNNWithoutBarrier,
        AdaptiveRBFNNWithoutSwitching,
        barrier_knee,
    )

    rng = np.random.default_rng(11)
    n = 6
    variants = [
        (AdaptiveRBFNNController, {}),
        (AdaptiveRBFNNController, dict(barrier_max_slope=[3.0] * n, bias_node=False)),
        (ConventionalRBFNNController, {}),
        (AdaptiveRBFNNWithoutBarrier, {}),
        (AdaptiveRBFNNWithoutSwitching, dict(effort_limits=[2.0] * n)),
        (AdaptiveRBFNNController, dict(latency_compensation=True)),
    ]
    for cls, extra in variants:
        cfg = config(n_centres=12, **extra)
        kw = {}
        if cfg.latency_compensation:
            kw = dict(measurement_age_s=2 * DT, mass_matrix=np.diag(M_DIAG))
            kw["viscous_friction"] = np.full(n, 0.3)
        c = cls(samples, cfg, DT, with_feedforward=True, **kw)
        ctx = c.CreateDefaultContext()
        ctx.SetTime(0.37)
        d = samples[900]
        x = np.hstack([d[:n] + rng.normal(0, 0.01, n), d[n : 2 * n] + rng.normal(0, 0.05, n)])
        ff = rng.normal(0, 1.0, n)
        fix(c, ctx, x, d)
        c.feedforward_input.FixValue(ctx, ff)
        m = c.num_nodes
        W = rng.normal(0, 1.0, (n, m))  # joints 1, 3, 5 above their threshold
        W *= (c.w_bar * np.tile([0.5, 2.0], n // 2) / np.linalg.norm(W, axis=1))[:, None]
        ctx.SetDiscreteState(0, W.ravel())
        leak0 = np.r_[np.arange(n), 2 * np.arange(n), np.tile([1.0, 0.0], n // 2)]
        ctx.SetDiscreteState(2, leak0)
        xs = x
        if c.predictor is not None:
            hist = rng.normal(0, 0.5, c.predictor.count * 3 * n)
            ctx.SetDiscreteState(3, hist)
            xs = c.predictor.predict_state(x, hist, 0.37).copy()
        # The law in numpy.
        E = d[:n] - xs[:n]
        if cls._barrier:
            knee = None
            if cfg.barrier_max_slope is not None:
                knee = barrier_knee(np.asarray(cfg.iota), cfg.barrier_max_slope, cfg.barrier_clip)
            E = barrier_transform(E, np.asarray(cfg.iota), cfg.barrier_clip, knee)
        r = d[n : 2 * n] + np.asarray(cfg.p1) * E - xs[n:]
        phi = c.network.phi_batch(np.hstack([xs[:n], d[n:]])[None])[0]
        raw = W @ phi + np.asarray(cfg.p2) * r + ff
        limit = np.asarray(cfg.effort_limits)
        tau = np.clip(raw, -limit, limit)
        on = c.leak_active(W)
        W_next = W + DT * c.learning_rate[:, None] * np.outer(r, phi)
        W_next[on] /= 1.0 + DT * cfg.leak_rate
        state = c.AllocateDiscreteVariables()
        c.CalcForcedDiscreteVariableUpdate(ctx, state)
        got = [state.get_vector(i).get_value() for i in range(state.num_groups())]
        np.testing.assert_allclose(got[1], tau, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(got[0], W_next.ravel(), rtol=1e-12, atol=1e-14)
        was = leak0[2 * n :] > 0.5
        np.testing.assert_array_equal(
            got[2], np.r_[leak0[:n] + (on & ~was), leak0[n : 2 * n] + on, on]
        )
        if c.predictor is not None:
            fb = np.asarray(cfg.p2) * r + (tau - raw)
            np.testing.assert_allclose(
                got[3], np.r_[hist[3 * n :], fb, d[n:]], rtol=1e-12, atol=1e-12
            )
        assert on.any() and (~on).any() or not cls._switching, (cls, on)


def test_two_contexts_of_one_controller_do_not_mix(samples):
    """Everything a step needs lives in the Context: interleaving two contexts gives each the
    same result as running it alone."""
    c, _ = make(AdaptiveRBFNNController, samples, n_centres=8)
    runs = []
    for interleave in (False, True):
        ctxs = [c.CreateDefaultContext() for _ in range(2)]
        for k, ctx in enumerate(ctxs):
            d = samples[200 + 300 * k]
            fix(c, ctx, np.hstack([d[:6] - 1e-3 * (k + 1), d[6:12]]), d)
        out = [[], []]
        order = [(0, i) for i in range(5)] + [(1, i) for i in range(5)]
        if interleave:
            order = [(j, i) for i in range(5) for j in (0, 1)]
        for j, _ in order:
            state = c.AllocateDiscreteVariables()
            c.CalcForcedDiscreteVariableUpdate(ctxs[j], state)
            ctxs[j].SetDiscreteState(state)
            out[j].append(c.torque_output.Eval(ctxs[j]).copy())
        runs.append(out)
    np.testing.assert_array_equal(np.array(runs[0]), np.array(runs[1]))


def test_state_predictor_integrates_the_linear_model():
    """The latency compensation's prediction: without friction a double integrator of the
    desired acceleration plus the feedback torque over the inertia; with viscous friction the
    exact solution of M udot = f - Fv u (checked against a fine Euler integration)."""
    from fmil_drake.systems.rbfnn_controller import StatePredictor

    M = np.diag([2.0, 0.5])
    p = StatePredictor(0.004, 0.002, M)
    assert p.segments == pytest.approx([0.002, 0.002])
    q, v = np.array([0.1, -0.2]), np.array([0.3, 0.0])
    f, vd, ad = np.array([1.0, -0.5]), np.array([0.3, 0.1]), np.array([2.0, 0.0])
    hist = np.tile(np.concatenate([f, vd, ad]), (2, 1))
    hist[1, 2:4] = vd + ad * 0.002  # the next command's desired velocity
    qp, vp = p.predict(q, v, hist)
    acc = ad + f / np.diag(M)
    np.testing.assert_allclose(vp, v + acc * 0.004, atol=1e-12)
    np.testing.assert_allclose(qp, q + v * 0.004 + 0.5 * acc * 0.004**2, atol=1e-12)
    # Viscous friction, an age that is not a whole number of periods (the oldest segment).
    Fv = np.array([4.0, 1.5])
    p = StatePredictor(0.005, 0.002, M, Fv)
    assert p.segments == pytest.approx([0.001, 0.002, 0.002])
    hist = np.array([np.concatenate([f * k, vd, ad]) for k in (1.0, 0.5, -1.0)])
    qp, vp = p.predict(q, v, hist)
    qe, ve, h, Minv = q.copy(), v.copy(), 1e-7, np.linalg.inv(M)
    for seg, row in zip(p.segments, hist):
        fk, vdk, adk = row[:2], row[2:4], row[4:]
        vd_t = vdk.copy()
        for _ in range(int(round(seg / h))):
            u = ve - vd_t
            a = adk + Minv @ (fk - Fv * u)
            qe += h * ve
            ve += h * a
            vd_t += h * adk
    np.testing.assert_allclose(vp, ve, atol=1e-6)
    np.testing.assert_allclose(qp, qe, atol=1e-9)


def test_composed_prediction_is_the_segment_by_segment_one():
    """The controller's prediction (``predict_state``: the segments' maps composed at build
    time, one product per knot) equals the segment-by-segment ``predict`` up to round-off,
    scheduled or not, with a partial oldest segment; would catch a wrong composition (a
    segment's map left out or applied in the wrong order, the wrong knot)."""
    from fmil_drake.systems.rbfnn_controller import StatePredictor

    rng = np.random.default_rng(3)
    n = 3
    X = rng.normal(size=(4, n, n))
    M = X @ X.transpose(0, 2, 1) + n * np.eye(n)
    for age, kw in (
        (0.005, dict(mass_matrix=M, knot_times=[0.0, 0.5, 1.0, 2.0])),
        (0.004, dict(mass_matrix=M[0])),
    ):
        p = StatePredictor(age, 0.002, viscous_friction=rng.uniform(0, 3, n), **kw)
        for t in (0.1, 0.8, 1.4, 5.0):
            q, v = rng.normal(size=n), rng.normal(size=n)
            hist = rng.normal(size=(p.count, 3 * n)) * 20
            expected = np.concatenate(p.predict(q, v, hist, t))
            got = p.predict_state(np.concatenate([q, v]), hist.ravel(), t)
            np.testing.assert_allclose(got, expected, rtol=0, atol=1e-12)


def test_latency_compensation_keeps_the_zero_latency_gains():
    """With the prediction on, the gains are those of the residual delay (none by default);
    off, the full delay cuts them (:func:`latency_gain_factor`)."""
    on = resolve_gains(RBFNNConfig(latency_compensation=True), M_DIAG, 0.002, 1)
    off = resolve_gains(RBFNNConfig(latency_compensation=False), M_DIAG, 0.002, 1)
    free = resolve_gains(RBFNNConfig(), M_DIAG, 0.002, 0)
    np.testing.assert_allclose(on.p2, free.p2)
    np.testing.assert_allclose(np.asarray(off.p2) / free.p2, 1 / 3)


def _euler_prediction(q, v, hist, segments, M, Fv=None, h=1e-7):
    """The true state after the commands in ``hist`` under the mass matrix ``M``: a fine Euler
    integration of M udot = f - Fv u about the desired motion (the predictor's model)."""
    n = len(q)
    Fv = np.zeros(n) if Fv is None else Fv
    qe, ve, Minv = np.array(q, float), np.array(v, float), np.linalg.inv(M)
    for seg, row in zip(segments, hist):
        fk, vdk, adk = row[:n], row[n : 2 * n], row[2 * n :]
        vd_t = vdk.copy()
        for _ in range(int(round(seg / h))):
            a = adk + Minv @ (fk - Fv * (ve - vd_t))
            qe += h * ve
            ve += h * a
            vd_t += h * adk
    return qe, ve


def test_scheduled_predictor_follows_the_mass_matrix_along_the_plan():
    """Scheduled along a planned motion (one mass matrix per knot time), the prediction uses
    the knot nearest to the middle of the predicted interval: where the arm's mass matrix has
    moved away from the start pose's, it predicts the state the commands really produce,
    which the start pose's fixed matrix misses (by the ratio of the inertias)."""
    from fmil_drake.systems.rbfnn_controller import StatePredictor

    Ma = np.array([[2.0, 0.3], [0.3, 0.5]])  # the start pose
    Mb = np.array([[1.3, -0.2], [-0.2, 0.45]])  # the plan's pose from t = 1 s on
    Fv = np.array([4.0, 1.5])
    fixed = StatePredictor(0.004, 0.002, Ma, Fv)
    sched = StatePredictor(
        0.004, 0.002, np.array([Ma, Ma, Mb, Mb]), Fv, knot_times=[0.0, 0.5, 1.0, 2.0]
    )
    assert sched.scheduled and not fixed.scheduled
    # The knot nearest to t - age / 2.
    assert [sched.knot(t) for t in (0.0, 0.2, 0.6, 0.751, 0.753, 1.501, 1.503, 9.0)] == [
        0,
        0,
        1,
        1,
        2,
        2,
        3,
        3,
    ]
    q, v = np.array([0.1, -0.2]), np.array([0.3, 0.0])
    f, vd, ad = np.array([20.0, -5.0]), np.array([0.3, 0.1]), np.array([2.0, 0.0])
    hist = np.array([np.concatenate([f * k, vd, ad]) for k in (1.0, -0.5)])
    for t, M in ((0.3, Ma), (1.5, Mb)):
        qe, ve = _euler_prediction(q, v, hist, sched.segments, M, Fv)
        qs, vs = sched.predict(q, v, hist, t)
        qf, vf = fixed.predict(q, v, hist, t)
        np.testing.assert_allclose(vs, ve, atol=1e-6)
        np.testing.assert_allclose(qs, qe, atol=1e-9)
        if M is Ma:  # at the start pose both are the same model
            np.testing.assert_allclose(vf, vs, atol=1e-12)
        else:  # away from it the fixed matrix is off by far more than the tolerance
            assert np.abs(vf - ve).max() > 100 * np.abs(vs - ve).max() > 0
            assert np.abs(vf - ve).max() > 1e-3
    with pytest.raises(ValueError):
        StatePredictor(0.004, 0.002, np.array([Ma, Mb]), Fv, knot_times=[1.0, 0.0])
    with pytest.raises(ValueError):
        StatePredictor(0.004, 0.002, Ma, Fv, knot_times=[0.0])


def test_controller_schedules_the_prediction_by_its_context_time(samples):
    """The controller picks the knot from the Context's time (no state on the object): built
    with a schedule that moves from one mass matrix to another at t = 1 s, its command at
    t = 0.2 s is that of a controller built with the first matrix alone, at t = 1.5 s that
    of one built with the second."""
    n = 6
    Ma = np.diag(M_DIAG)
    Mb = np.diag(M_DIAG * np.array([0.7, 0.7, 0.9, 1.0, 1.0, 1.0]))
    Mb[0, 1] = Mb[1, 0] = 0.05
    cfg = config(latency_compensation=True)
    kw = dict(measurement_age_s=2 * DT, viscous_friction=np.full(n, 0.5))

    def build(M, times=None):
        return AdaptiveRBFNNController(
            samples, cfg, DT, mass_matrix=M, mass_matrix_times=times, **kw
        )

    sched = build(np.array([Ma, Ma, Mb]), [0.0, 0.9, 1.1])
    fixed = {"a": build(Ma), "b": build(Mb)}
    x = np.concatenate([samples[100, :n] + 1e-3, samples[100, n : 2 * n] - 2e-3])
    d = samples[101]
    hist = np.tile(np.concatenate([np.array([3.0, -4.0, 2.0, 0.2, 0.1, 0.01]), d[n:]]), 2)

    def command(c, t):
        ctx = c.CreateDefaultContext()
        ctx.SetTime(t)
        fix(c, ctx, x, d)
        ctx.SetDiscreteState(3, hist)  # the predictor's history of commands
        return torque_of(c, ctx)

    for t, which in ((0.2, "a"), (1.5, "b")):
        np.testing.assert_allclose(command(sched, t), command(fixed[which], t), atol=1e-12)
    assert np.abs(command(fixed["a"], 1.5) - command(fixed["b"], 1.5)).max() > 1e-3


def test_planned_mass_matrices_follow_the_plan():
    """The schedule the reproduction builds: knots about the spacing apart from the first to
    the last sample, each the model's mass matrix at the planned configuration; null spacing
    gives the start pose's matrix alone."""
    from fmil_drake.diagrams.reproduction import planned_mass_matrices, start_pose_mass_matrix
    from fmil_drake.io.scenario import default_scenario
    from fmil_drake.world.scene import make_plant_model

    s = default_scenario()
    model = make_plant_model(s.cell())
    t = np.linspace(0.0, 2.0, 2001)
    q = np.asarray(s.robot.q0) + np.outer(np.sin(np.pi * t / 2.0), [0.3, -0.4, 0.5, 0.2, 0.3, 0.1])
    times, M = planned_mass_matrices(model, t, q, 0.25)
    assert times[0] == 0.0 and times[-1] == 2.0 and len(times) == 9
    np.testing.assert_allclose(np.diff(times), 0.25, atol=1e-3)
    for tk, Mk in zip(times, M):
        np.testing.assert_allclose(Mk, start_pose_mass_matrix(model, q[np.searchsorted(t, tk)]))
    assert np.abs(M[4] - M[0]).max() > 1e-2  # the motion changes the arm's inertia
    none, M0 = planned_mass_matrices(model, t, q, None)
    assert none is None
    np.testing.assert_allclose(M0, M[0])


def test_compensated_gains_hold_at_the_lightest_knot():
    """With the schedule, the inertia the gains are derived from is each joint's smallest
    mass-matrix diagonal over the knots plus T Fv (diagrams.reproduction.plan_inertia), so
    P2 T / (M_kk + T Fv) stays at the derived ratio wherever the plan goes; at the start pose
    alone the shoulder's ratio rises where the arm gets lighter (the tilted board's 1.87 ->
    1.15)."""
    from fmil_drake.diagrams.reproduction import plan_inertia, start_pose_inertia

    M = np.stack(
        [
            np.diag([2.0, 1.9, 0.5, 0.1, 0.1, 0.01]),
            np.diag([1.0, 1.2, 0.6, 0.1, 0.2, 0.01]),
            np.diag([1.5, 1.1, 0.4, 0.2, 0.1, 0.02]),
        ]
    )
    fv = np.array([4.0, 10.0, 4.0, 3.0, 1.0, 2.0])
    np.testing.assert_allclose(
        plan_inertia(M, 0.002, fv), [1.0, 1.1, 0.4, 0.1, 0.1, 0.01] + 0.002 * fv
    )
    np.testing.assert_allclose(plan_inertia(M, 0.002), [1.0, 1.1, 0.4, 0.1, 0.1, 0.01])
    from fmil_drake.diagrams.reproduction import planned_mass_matrices
    from fmil_drake.io.scenario import default_scenario
    from fmil_drake.world.scene import make_plant_model

    s = default_scenario()
    model = make_plant_model(s.cell())
    t = np.linspace(0.0, 2.0, 2001)
    q = np.asarray(s.robot.q0) + np.outer(np.sin(np.pi * t / 2.0), [0.3, -0.4, 0.5, 0.2, 0.3, 0.1])
    _, Ms = planned_mass_matrices(model, t, q, 0.25)
    lightest = plan_inertia(Ms, 0.002, fv)
    assert np.all(lightest <= start_pose_inertia(model, q[0], 0.002, fv) + 1e-12)
    assert np.any(lightest < start_pose_inertia(model, q[0], 0.002, fv) - 1e-3)
    gains = resolve_gains(RBFNNConfig(latency_compensation=True), lightest, 0.002, 1)
    ratio = np.asarray(gains.p2) * 0.002 / (np.diagonal(Ms, axis1=1, axis2=2) + 0.002 * fv)
    assert ratio.max() <= RBFNNConfig().p2_ratio + 1e-9


# ------------------------------------------- the mechanisms where they act (issue 25, item 1)
def _stress(name, duration_s):
    """A condition of ``benchmarks/compare_controllers.py --conditions``, its event at 1 s."""
    from fmil_drake.diagrams.tracking import stress_conditions
    from fmil_drake.io.scenario import default_scenario

    s = default_scenario()
    _, circle, cond = stress_conditions(duration_s=duration_s, start_s=1.0)[name]
    return s, free_space_circle(s, **circle), cond


def test_barrier_keeps_the_error_inside_iota_when_a_payload_is_picked_up():
    """The ``payload`` condition (0.25 kg picked up 5 cm off the tool axis, unknown to the
    controller): the barrier keeps the wrist's error inside iota (0.90 iota measured) and
    carries a large share of the adaptation (22 %); the same controller with the linear error
    leaves the bound (1.72 iota).  Catches a barrier that is not applied, one that no longer
    grows toward iota, or a payload that does not reach the plant."""
    from fmil_drake.systems.rbfnn_controller import AdaptiveRBFNNWithoutBarrier

    s, traj, cond = _stress("payload", 1.4)
    on = simulate_tracking(s, traj, AdaptiveRBFNNController, conditions=cond)
    off = simulate_tracking(s, traj, AdaptiveRBFNNWithoutBarrier, conditions=cond)
    print(
        f"max |E| / iota: barrier {on.max_error_over_iota():.3f}, "
        f"none {off.max_error_over_iota():.3f}; barrier share {on.barrier_share_after(1.0):.3f}"
    )
    assert on.max_error_over_iota() < 0.95
    assert off.max_error_over_iota() > 1.3
    assert on.barrier_share_after(1.0) > 0.05
    assert off.barrier_share_after(1.0) == 0.0
    # Before the payload the two are the same controller in effect (the error is small).
    before = on.t < 1.0
    assert np.abs(on.error[before] - off.error[before]).max() < 1e-5


def test_barrier_slope_cap_keeps_a_payload_it_cannot_hold_stable():
    """The ``payload-heavy`` condition (0.5 kg, 5 cm off the tool axis): no controller keeps
    the wrist inside iota.  With the plain clip at 0.99 iota the barrier's slope reaches 2e5
    and the 2 ms loop diverges (measured: 199 iota, 4 rad, within 0.6 s of the pick-up); with
    the slope capped where the joint loop's omega_n T reaches ``barrier_max_loop_gain`` the
    error stays bounded (1.2 iota measured; without the barrier 3.9 iota in the benchmark).
    Catches a cap that is not applied, or one derived so high that it is no cap."""
    from dataclasses import replace

    s, traj, cond = _stress("payload-heavy", 1.6)
    capped = simulate_tracking(s, traj, AdaptiveRBFNNController, conditions=cond)
    clipped = simulate_tracking(
        s,
        traj,
        AdaptiveRBFNNController,
        replace(s.rbfnn_config, barrier_max_loop_gain=None),
        conditions=cond,
    )
    print(
        f"max |E| / iota: capped {capped.max_error_over_iota():.2f}, "
        f"plain clip {clipped.max_error_over_iota():.2f}"
    )
    assert capped.max_error_over_iota() < 2.0
    assert clipped.max_error_over_iota() > 10.0


def test_switching_bounds_the_weights_under_a_disturbance_the_network_cannot_represent():
    """The ``sine-torque`` condition (a 0.7 Hz joint torque, not a function of the network's
    input): with the switching delta-modification the leak comes on (on 2 % of the updates,
    11 % on the worst joint, measured) and holds every |W_k| near its threshold W_bar_k (1.01
    measured); with the leak never on (infinite thresholds) the weights drift past it (wrist
    2: 2.7 W_bar in 3 s) for the same error.  Catches a leak that never switches on, or one
    that does not act when on."""
    from dataclasses import replace

    s, traj, cond = _stress("sine-torque", 4.0)
    sw = simulate_tracking(s, traj, AdaptiveRBFNNController, conditions=cond)
    never = simulate_tracking(
        s,
        traj,
        AdaptiveRBFNNController,
        replace(s.rbfnn_config, w_bar=[np.inf] * 6),
        conditions=cond,
    )
    w_sw = (sw.weight_norms.max(axis=0) / sw.w_bar).max()
    w_never = (never.weight_norms.max(axis=0) / sw.w_bar).max()
    mean, worst = sw.leak_on_fraction_after(1.0)
    print(
        f"max |W| / W_bar: switching {w_sw:.2f}, leak never {w_never:.2f}; "
        f"leak on {mean:.3f} (worst joint {worst:.3f})"
    )
    assert mean > 0.005 and worst > 0.05
    assert never.leak_on_fraction_after(1.0) == (0.0, 0.0)
    assert w_sw < 1.1
    assert w_never > 2.0
    # The switching does not buy the bound with accuracy here.
    assert sw.max_error_after(1.0) < 1.05 * never.max_error_after(1.0)


def test_computed_torque_baseline_tracks_on_the_exact_model():
    """Drake's InverseDynamicsController in the harness (the benchmark's baseline) with the
    RBFNN's bandwidth, on the exact model: the nominal circle within 5e-4 rad (0.24 mrad
    measured, as the adaptive RBFNN).  Catches wrong gains or a wrong wiring of the desired
    acceleration (the error then grows with the circle's acceleration)."""
    from pydrake.systems.controllers import InverseDynamicsController

    s, traj, _ = _stress("nominal", 2.2)
    r = simulate_tracking(s, traj, InverseDynamicsController)
    assert r.max_error_after(1.0) < 5e-4
    assert r.adaptation is None and r.weights.shape[1] == 0


def test_tracking_conditions_are_strict():
    from fmil_drake.diagrams.tracking import TrackingConditions

    with pytest.raises(InputError, match="payload_kg"):
        TrackingConditions(payload_kg=-1.0)
    with pytest.raises(InputError, match="payload_offset_m"):
        TrackingConditions(payload_offset_m=[0.0, 0.1])
    with pytest.raises(InputError, match="model_mass_scale"):
        TrackingConditions(model_mass_scale=0.0)
    with pytest.raises(InputError, match="disturbance_end_s"):
        TrackingConditions(
            disturbance_torque=[1.0] * 6, disturbance_start_s=2.0, disturbance_end_s=1.0
        )
    with pytest.raises(TypeError):
        TrackingConditions(payload=1.0)  # an unknown field
    c = TrackingConditions(
        disturbance_torque=[1.0] * 6, disturbance_start_s=1.0, disturbance_end_s=2.0
    )
    np.testing.assert_array_equal(
        c.disturbance(np.array([0.5, 1.0, 1.5, 2.0]), 6)[:, 0], [0.0, 1.0, 1.0, 0.0]
    )
    with pytest.raises(InputError, match="disturbance_torque needs 6"):
        TrackingConditions(disturbance_torque=[1.0]).disturbance(np.zeros(1), 6)


def test_every_registered_controller_has_the_common_ports():
    """The registry's controllers all take desired (3n), measured state (2n) and
    feed-forward (n) and give torque (n); the computed-torque one computes
    ``ID(q, v, Qdd_d + kp E + kd Ed) + feedforward`` with Drake's InverseDynamics (would catch a
    port of another size, a sign error in the feedback or a dropped feed-forward)."""
    from fmil_drake.io.scenario import default_scenario
    from fmil_drake.systems.controllers import (
        CONTROLLERS,
        ControllerInputs,
        make_controller,
    )
    from fmil_drake.world.scene import make_plant_model

    s = default_scenario()
    model = make_plant_model(s.cell())
    n = 6
    q0 = np.asarray(s.robot.q0, float)
    samples = np.hstack([np.tile(q0, (50, 1)), np.zeros((50, 2 * n))])
    samples[:, 0] += np.linspace(0.0, 0.1, 50)
    ctx = model.CreateDefaultContext()
    model.SetPositions(ctx, q0)
    M = model.CalcMassMatrix(ctx)
    gains = resolve_gains(s.rbfnn_config, np.diag(M), 0.002)
    inputs = ControllerInputs(samples, gains, 0.002, model=model, mass_matrix=M)
    assert {"adaptive", "conventional", "computed_torque"} <= set(CONTROLLERS)
    for name in CONTROLLERS:
        c = make_controller(name, inputs)
        sizes = (
            c.desired_input.size(),
            c.state_input.size(),
            c.feedforward_input.size(),
            c.torque_output.size(),
        )
        assert sizes == (3 * n, 2 * n, n, n), name
    c = make_controller("computed_torque", inputs)
    cc = c.CreateDefaultContext()
    q, v = q0 + 0.01, np.full(n, 0.02)
    desired = np.concatenate([q0, np.zeros(n), np.full(n, 0.3)])
    ff = np.arange(n, dtype=float)
    c.desired_input.FixValue(cc, desired)
    c.state_input.FixValue(cc, np.concatenate([q, v]))
    c.feedforward_input.FixValue(cc, ff)
    tau = c.hold.get_input_port().Eval(c.hold.GetMyContextFromRoot(cc))
    model.SetPositions(ctx, q)
    model.SetVelocities(ctx, v)
    vd = 0.3 + c.kp * (q0 - q) + c.kd * (0.0 - v)
    from pydrake.multibody.tree import MultibodyForces

    forces = MultibodyForces(model)
    model.CalcForceElementsContribution(ctx, forces)  # gravity
    expected = model.CalcInverseDynamics(ctx, vd, forces) + ff
    np.testing.assert_allclose(tau, expected, atol=1e-9)
    with pytest.raises(ValueError, match="unknown controller"):
        make_controller("pid", inputs)
