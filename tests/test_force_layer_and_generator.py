"""Unit checks of the skill generator and the force-tracking layer (default contexts, one
update)."""

import numpy as np
import pytest

from fmil_drake.learning import ForceMotionSkill, SkillConfig
from fmil_drake.systems.force_layer import ForceLayerConfig, ForceTrackingLayer
from fmil_drake.systems.skill_generator import SkillGenerator, Timeline

DT = 1e-3
NORMAL = np.array([-1.0, 0.0, 0.0])
#: The pen's admittance gain (m / (N s)), the ideal profile's.
ADMITTANCE = 1.0e-3


# --- skill generator ---------------------------------------------------------------------------
@pytest.fixture(scope="module")
def skill():
    t = np.linspace(0.0, 2.0, 2001)
    path = np.column_stack([np.full_like(t, 0.45), 0.1 + 0.05 * np.sin(t), 0.45 + 0.03 * t])
    force = 8.0 * np.clip(t / 0.5, 0.0, 1.0)
    return ForceMotionSkill.learn([(t, path, force)], SkillConfig(reproduction_nodes=0))


def expected_outputs(g, tl, k):
    """What the generator should serve at timeline sample ``k``, from the skill's own rollout
    ``g`` over the drawing: held at the start (approach) or the end (retreat), still, no force."""
    n_approach = int(round(tl.approach_s / tl.time_step))
    n_drawing = int(round(tl.drawing_s / tl.time_step))
    j = k - n_approach
    if j < 0:
        return np.concatenate([g.position[0], np.zeros(6)]), 0.0
    if j > n_drawing:
        return np.concatenate([g.position[-1], np.zeros(6)]), 0.0
    return np.concatenate([g.position[j], g.velocity[j], g.acceleration[j]]), g.force[j]


def drawing_rollout(skill, tl, **kwargs):
    return skill.generate(
        np.linspace(0.0, tl.drawing_s, int(round(tl.drawing_s / DT)) + 1), **kwargs
    )


def test_generator_serves_the_skill_rollout_at_every_step(skill):
    tl = Timeline(0.2, 2.0, 0.1, DT)
    gen = SkillGenerator(skill, tl)
    g = drawing_rollout(skill, tl)  # independent of the generator
    assert len(gen.samples["t"]) == 2301
    ctx = gen.CreateDefaultContext()
    for k in (0, 150, 199, 200, 201, 1234, 2199, 2200, 2201, 2300):
        motion, force = expected_outputs(g, tl, k)
        ctx.SetTime(k * DT)
        np.testing.assert_allclose(gen.desired_force_output.Eval(ctx), [force], rtol=0, atol=1e-12)
        np.testing.assert_allclose(gen.tip_motion_output.Eval(ctx), motion, rtol=0, atol=1e-12)
    # The drawing really moves and presses (the comparison above is not of constants).
    assert np.linalg.norm(g.position[-1] - g.position[0]) > 0.05
    assert g.force[1000] == pytest.approx(8.0, rel=0.02)
    # Between two samples the sources interpolate linearly (first-order hold).
    ctx.SetTime(1234.5 * DT)
    a, b = expected_outputs(g, tl, 1234)[0], expected_outputs(g, tl, 1235)[0]
    np.testing.assert_allclose(gen.tip_motion_output.Eval(ctx), 0.5 * (a + b), rtol=0, atol=1e-12)


def test_generator_sample_is_the_rollout_at_the_nearest_step(skill):
    """``sample(name, t)``: the sample at the step nearest each t, clamped to the timeline."""
    tl = Timeline(0.2, 2.0, 0.1, DT)
    gen = SkillGenerator(skill, tl)
    g = drawing_rollout(skill, tl)
    times = np.array([-0.5, 0.0, 0.1, 0.2, 0.2004, 0.9996, 1.7, 2.2, 2.25, 2.3, 7.0])
    steps = [0, 0, 100, 200, 200, 1000, 1700, 2200, 2250, 2300, 2300]
    pos = gen.sample("position", times)
    force = gen.sample("force", times)
    drawing = gen.sample("drawing", times)
    for i, k in enumerate(steps):
        motion, f = expected_outputs(g, tl, k)
        np.testing.assert_allclose(pos[i], motion[:3], rtol=0, atol=1e-15)
        assert force[i] == f
        assert drawing[i] == (200 <= k <= 2200)
    np.testing.assert_array_equal(gen.sample("velocity", [1.7])[0], g.velocity[1500])
    np.testing.assert_array_equal(gen.sample("acceleration", [0.1])[0], np.zeros(3))


def test_generator_regenerates_for_a_new_force_goal(skill):
    tl = Timeline(0.2, 2.0, 0.1, DT)
    gen = SkillGenerator(skill, tl)
    ctx = gen.CreateDefaultContext()
    ctx.SetTime(0.2 + 1.5)
    before = gen.desired_force_output.Eval(ctx)[0]
    gen.regenerate(force_goal=4.0)  # before creating the simulation's context
    fresh = gen.CreateDefaultContext()
    fresh.SetTime(0.2 + 1.5)
    after = gen.desired_force_output.Eval(fresh)[0]
    assert before == pytest.approx(8.0, rel=0.02)
    assert after == pytest.approx(4.0, rel=0.02)
    # Both equal the skill's own rollouts for those goals, at drawing time 1.5 s (step 1500).
    assert before == pytest.approx(drawing_rollout(skill, tl).force[1500], abs=1e-12)
    g4 = drawing_rollout(skill, tl, force_goal=4.0)
    assert after == pytest.approx(g4.force[1500], abs=1e-12)
    np.testing.assert_allclose(gen.sample("force", [1.7]), [g4.force[1500]], rtol=0, atol=1e-15)
    # The motion is the one of the default goal: a new force goal leaves it unchanged.
    np.testing.assert_allclose(
        gen.tip_motion_output.Eval(fresh),
        expected_outputs(drawing_rollout(skill, tl), tl, 1700)[0],
        rtol=0,
        atol=1e-12,
    )


# --- force-tracking layer --------------------------------------------------------------------
def resolved_config(**changes):
    """A layer config with the fields a scenario derives (resolve_layer_config) set by hand."""
    values = dict(
        admittance_gain=ADMITTANCE,
        search_speed=0.005,
        standoff_m=0.005,
        max_offset_m=0.02,
        lift_time_s=0.1,
    )
    values.update(changes)
    return ForceLayerConfig(**values)


def make_layer(config=None, T=1000, n=6):
    times = np.arange(T) * DT
    rng = np.random.default_rng(0)
    g = rng.normal(size=(T, n))
    h = rng.normal(size=(T, n))
    cfg = config or resolved_config()
    layer = ForceTrackingLayer(times, g, h, NORMAL, 5.0e4, (0.2, 0.8), cfg, DT)
    return layer, g, h, cfg


def step(layer, t, offset, f_d, f_hat, desired=None):
    """One update of the layer's law at time t from offset state ``offset``; returns the new
    offset state, the correction and feed-forward for t + dt, and the reference at t + dt."""
    ctx = layer.CreateDefaultContext()
    ctx.SetTime(t)
    n = layer.feedforward_output.size()
    layer.desired_force_input.FixValue(ctx, [f_d])
    layer.force_estimate_input.FixValue(ctx, f_hat * NORMAL)  # the board pushes along n
    layer.desired_state_input.FixValue(ctx, np.zeros(3 * n) if desired is None else desired)
    law = layer.admittance
    sub = law.GetMyMutableContextFromRoot(ctx)
    sub.SetDiscreteState(0, offset)
    new = law.EvalUniquePeriodicDiscreteUpdate(sub)
    sub.SetDiscreteState(new)
    ctx.SetTime(t + DT)
    return (
        new.get_vector(0).value().copy(),
        law.correction_output.Eval(sub),
        layer.feedforward_output.Eval(ctx),
        layer.reference_output.Eval(ctx),
    )


def test_layer_admittance_step_while_drawing():
    layer, g, h, cfg = make_layer()
    t, f_d, f_hat, delta_i = 0.5, 10.0, 8.0, 1e-4
    offset, corr, ff, ref = step(layer, t, [delta_i, 0.0, 0.0], f_d, f_hat)
    rate = cfg.admittance_gain * (f_d - f_hat)
    np.testing.assert_allclose(offset, [delta_i + DT * rate, rate, 0.0], rtol=1e-12)
    k = 501  # the sample the outputs are ready for
    delta = f_d / 5.0e4 + offset[0]
    np.testing.assert_allclose(corr[:6], g[k] * delta, rtol=1e-12)
    np.testing.assert_allclose(corr[6:12], g[k] * rate, rtol=1e-12)
    np.testing.assert_allclose(corr[12:], 0.0)
    np.testing.assert_allclose(ff, h[k] * f_d, rtol=1e-12)


def test_follow_path_reaches_the_compiled_update():
    """The online re-plan swaps the layer's tables from a row on (``follow_path``); the
    compiled update reads those same arrays, so the next update's correction and
    feed-forward come from the new rows, the rows before it untouched.  A kernel working on
    a copy of the tables would keep serving the old path."""
    layer, g, h, cfg = make_layer()
    law = layer.admittance
    g_new, h_new = -2.0 * g[400:], 3.0 * h[400:]
    law.follow_path(400, {"g": g_new, "h": h_new, "not_a_table": np.zeros(5)})
    t, f_d, f_hat = 0.5, 10.0, 8.0
    offset, corr, ff, _ = step(layer, t, [1e-4, 0.0, 0.0], f_d, f_hat)
    delta = f_d / 5.0e4 + offset[0]
    np.testing.assert_allclose(corr[:6], g_new[101] * delta, rtol=1e-12)
    np.testing.assert_allclose(ff, h_new[101] * f_d, rtol=1e-12)
    before = step(layer, 0.3, [1e-4, 0.0, 0.0], f_d, f_hat)
    np.testing.assert_allclose(before[1][:6], g[301] * (f_d / 5.0e4 + before[0][0]), rtol=1e-12)


def test_layer_reference_is_desired_plus_correction():
    layer, g, h, cfg = make_layer()
    desired = np.arange(18.0)
    _, corr, _, ref = step(layer, 0.5, [0.0, 0.0, 0.0], 10.0, 10.0, desired)
    # f_d = f_hat and no offset: no admittance rate, the correction is the static deflection
    # f_d / k_env along g at the sample the outputs are for (501), written out here.
    expected = np.concatenate([g[501] * (10.0 / 5.0e4), np.zeros(12)])
    np.testing.assert_allclose(corr, expected, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(ref, desired + expected, rtol=1e-12)


def test_layer_searches_when_the_estimate_shows_no_contact():
    layer, g, h, cfg = make_layer()
    # Contact lost just now: the admittance rate, clipped; no search yet (hysteresis).
    offset, *_ = step(layer, 0.5, [0.0, 0.0, 0.0], 1.0, 0.0)
    assert offset[1] == pytest.approx(min(cfg.admittance_gain * 1.0, cfg.max_speed))
    assert offset[2] == pytest.approx(DT)
    # No contact for longer than the search delay: advance at the search speed, ramped up
    # from rest as the fastest search would over lift_time_s ...
    offset, *_ = step(layer, 0.5, [0.0, 0.0, cfg.search_delay_s], 1.0, 0.0)
    ramp = max(cfg.search_speed, cfg.max_search_speed) * DT / cfg.lift_time_s
    assert offset[1] == pytest.approx(max(cfg.admittance_gain * 1.0, ramp))
    assert offset[1] < cfg.search_speed
    offset, *_ = step(layer, 0.5, [0.0, 0.5 * cfg.search_speed, cfg.search_delay_s], 1.0, 0.0)
    assert offset[1] == pytest.approx(0.5 * cfg.search_speed + ramp)
    # ... and held once there.
    offset, *_ = step(layer, 0.5, [0.0, cfg.search_speed, cfg.search_delay_s], 1.0, 0.0)
    assert offset[1] == pytest.approx(cfg.search_speed)
    # A search stops at the light touch, not at the threshold (false contacts in motion).
    offset, *_ = step(layer, 0.5, [0.0, cfg.search_speed, cfg.search_delay_s], 1.0, 0.5)
    assert offset[2] > cfg.search_delay_s and offset[1] == pytest.approx(cfg.search_speed)
    offset, *_ = step(layer, 0.5, [0.0, cfg.search_speed, cfg.search_delay_s], 1.0, 1.0)
    assert offset[2] == 0.0 and offset[1] < cfg.search_speed


def test_layer_retreats_after_the_drawing():
    layer, g, h, cfg = make_layer()
    # Lift-off (the drawing ended at 0.8 s): the retreat's speed ramps up, never a step ...
    offset, corr, ff, _ = step(layer, 0.8 + DT, [1e-4, 0.0, 0.0], 0.0, 10.0)
    assert offset[1] == pytest.approx(-cfg.search_speed * DT / cfg.lift_time_s)
    # ... and the force target's feed-forward depth fades out over lift_time_s.
    t = 0.8 + 0.5 * cfg.lift_time_s
    _, corr, _, _ = step(layer, t - DT, [1e-4, -cfg.search_speed, 0.0], 0.0, 10.0)
    k = int(round(t / DT))
    half = 0.5 * cfg.touch_force_N / 5.0e4
    np.testing.assert_allclose(corr[:6], g[k] * (1e-4 - DT * cfg.search_speed + half), rtol=1e-9)
    # After it: the search speed, no feed-forward.
    offset, corr, ff, _ = step(layer, 0.9, [1e-4, -cfg.search_speed, 0.0], 0.0, 10.0)
    assert offset[1] == pytest.approx(-cfg.search_speed)
    np.testing.assert_allclose(corr[:6], g[901] * offset[0], rtol=1e-12)
    np.testing.assert_allclose(ff, 0.0)
    # lift_time_s 0: the old steps.
    layer0, *_ = make_layer(resolved_config(lift_time_s=0.0))
    offset, *_ = step(layer0, 0.8 + DT, [1e-4, 0.0, 0.0], 0.0, 10.0)
    assert offset[1] == pytest.approx(-cfg.search_speed)


def test_layer_without_force_feedback_is_a_scripted_approach():
    layer, g, h, cfg = make_layer(resolved_config(force_feedback=False))
    offset, *_ = step(layer, 0.1, [-0.003, 0.0, 0.0], 0.0, 50.0)  # ignores the estimate
    assert offset[1] == pytest.approx(cfg.search_speed)
    offset, *_ = step(layer, 0.5, [-1e-6, 0.0, 0.0], 10.0, 50.0)  # stops at the surface
    assert offset[0] == pytest.approx(0.0, abs=1e-15)


def test_layer_initialization_sets_the_first_outputs():
    layer, g, h, cfg = make_layer()
    ctx = layer.CreateDefaultContext()
    layer.desired_force_input.FixValue(ctx, [0.0])
    layer.force_estimate_input.FixValue(ctx, np.zeros(3))
    layer.desired_state_input.FixValue(ctx, np.zeros(18))
    # Before any event the default state already holds the t = 0 correction: the standoff,
    # where the plan starts the arm (no step of the light touch's compression).
    expected = g[0] * (-cfg.standoff_m)
    np.testing.assert_allclose(layer.reference_output.Eval(ctx)[:6], expected, rtol=1e-12)
    np.testing.assert_allclose(layer.feedforward_output.Eval(ctx), 0.0)


def test_layer_refuses_an_unresolved_admittance():
    """A scenario's null admittance is the sensing profile's; a layer built from the raw
    config (not ``Scenario.force_layer_config``) says so instead of running without one."""
    with pytest.raises(ValueError, match="resolve_layer_config"):
        make_layer(ForceLayerConfig())


def test_contact_threshold_is_derived_from_the_estimates_noise():
    """Null: three standard deviations of the free-space estimate, at least the floor (the
    former fixed 0.3 N) and at most the light touch; a given threshold is kept."""
    from fmil_drake.systems.force_layer import contact_threshold

    cfg = ForceLayerConfig()
    assert cfg.contact_threshold_N is None
    assert contact_threshold(cfg, 0.0) == pytest.approx(cfg.min_contact_threshold_N)  # ideal
    assert contact_threshold(cfg, 0.101) == pytest.approx(0.303)  # e-series
    assert contact_threshold(cfg, 0.2) == pytest.approx(0.6)
    assert contact_threshold(cfg, 0.509) == pytest.approx(cfg.touch_force_N)  # cb3
    plug = ForceLayerConfig(touch_force_N=0.0)  # no touch held: the floor still applies
    assert contact_threshold(plug, 0.509) == pytest.approx(1.527)
    assert contact_threshold(ForceLayerConfig(contact_threshold_N=3.0), 0.509) == 3.0
    # The layer uses it: an estimate of 0.5 N counts as contact at 0.3 N, not at 1 N.
    quiet, *_ = make_layer()
    noisy = ForceTrackingLayer(
        np.arange(1000) * DT,
        np.ones((1000, 6)),
        np.ones((1000, 6)),
        NORMAL,
        5.0e4,
        (0.2, 0.8),
        resolved_config(),
        DT,
        0.509,
    )
    assert quiet.admittance.contact_threshold_N == pytest.approx(0.3)
    assert noisy.admittance.contact_threshold_N == pytest.approx(1.0)
    assert step(quiet, 0.5, [0.0, 0.0, 0.04], 1.0, 0.5)[0][2] == 0.0
    assert step(noisy, 0.5, [0.0, 0.0, 0.04], 1.0, 0.5)[0][2] == pytest.approx(0.04 + DT)


def test_surface_estimate_finds_a_tilted_plane_and_never_jumps_the_reference():
    """The layer's plane, fitted from the measured depth less the force's compression, finds
    a surface 4 mm further than assumed and tilted (slope 0.05 along u) while the tool moves
    over it; each update leaves the reference where it was (delta_i takes the change back),
    so the depth under the tool only changes as the tool moves."""
    from fmil_drake.systems.force_layer import SurfaceTables

    T, n, k = 1000, 6, 5.0e4
    times = np.arange(T) * DT
    g = np.zeros((T, n))
    g[:, 0] = 1.0  # joint 0 moves the tip along -n, 1:1
    h = g.copy()
    uv = np.c_[np.linspace(-0.05, 0.05, T), np.zeros(T)]
    tables = SurfaceTables(
        q=np.zeros((T, n)),
        depth_row=g.copy(),
        uv=uv,
        uv_rate=np.c_[np.full(T, 0.1 / (T * DT)), np.zeros(T)],
    )
    cfg = resolved_config(surface_estimate=True)
    law = ForceTrackingLayer(
        times, g, h, NORMAL, k, (0.0, 0.95), cfg, DT, surface=tables
    ).admittance
    true = np.array([0.004, 0.05, 0.0])  # depth (m) = 0.004 + 0.05 u
    ctx = law.CreateDefaultContext()
    law.desired_force_input.FixValue(ctx, [5.0])
    previous = None
    for i in range(900):
        t = i * DT
        ctx.SetTime(t)
        surface = np.r_[1.0, uv[i]] @ true
        # The tool presses 5 N: it sits 5 N / k below the surface.
        law.measured_state_input.FixValue(ctx, np.r_[surface + 5.0 / k, np.zeros(2 * n - 1)])
        law.force_estimate_input.FixValue(ctx, 5.0 * NORMAL)
        before = law.correction_output.Eval(ctx)[0]
        new = law.EvalUniquePeriodicDiscreteUpdate(ctx)
        ctx.SetDiscreteState(new)
        if previous is not None and i > 100:
            # The reference moves by the plane's slope times the tool's motion, at most.
            assert abs(law.correction_output.Eval(ctx)[0] - before) < 5e-5
        previous = before
    plane = law.plane_output.Eval(ctx)
    assert abs(plane[0] - true[0]) < 2e-4 and abs(plane[1] - true[1]) < 5e-3, plane[:3]
    assert plane[12] > 800  # samples fitted


def test_surface_estimate_reads_a_lossy_pads_law():
    """On a sponge (its compression curve, its force F (1 + d v) while pressed in at v) the
    plane is the surface: the fit takes the curve's depth of the force's static part, and the
    feed-forward presses to the curve's depth.  Would catch f / k on a nonlinear pad, or the
    damping's share of the force taken for compression (0.36 mm here, at 10 mm/s)."""
    from fmil_drake.systems.force_layer import SurfaceTables
    from fmil_drake.tasks.cleaning import SpongeContact

    pad = SpongeContact(radius_m=0.025, modulus_Pa=1.0e5, dissipation_s_per_m=15.0)
    depths = np.linspace(0.0, 0.02, 81)
    curve = [[pad.force(d) for d in depths], depths.tolist()]
    T, n, f_static, speed = 1000, 6, 5.0, 0.01
    times = np.arange(T) * DT
    g = np.zeros((T, n))
    g[:, 0] = 1.0
    uv = np.c_[np.linspace(-0.05, 0.05, T), np.zeros(T)]
    tables = SurfaceTables(
        q=np.zeros((T, n)),
        depth_row=g.copy(),
        uv=uv,
        uv_rate=np.c_[np.full(T, 0.1 / (T * DT)), np.zeros(T)],
    )
    cfg = resolved_config(
        surface_estimate=True, compression_curve=curve, contact_dissipation_s_per_m=15.0
    )
    law = ForceTrackingLayer(
        times, g, g.copy(), NORMAL, 2.0e3, (0.0, 0.95), cfg, DT, surface=tables
    ).admittance
    true = np.array([0.004, 0.05, 0.0])
    ctx = law.CreateDefaultContext()
    law.desired_force_input.FixValue(ctx, [f_static])
    for i in range(900):
        ctx.SetTime(i * DT)
        surface = np.r_[1.0, uv[i]] @ true
        state = np.zeros(2 * n)
        state[0], state[n] = surface + pad.depth(f_static), speed
        law.measured_state_input.FixValue(ctx, state)
        law.force_estimate_input.FixValue(ctx, f_static * (1.0 + 15.0 * speed) * NORMAL)
        ctx.SetDiscreteState(law.EvalUniquePeriodicDiscreteUpdate(ctx))
    plane = law.plane_output.Eval(ctx)
    assert abs(plane[0] - true[0]) < 2e-4 and abs(plane[1] - true[1]) < 5e-3, plane[:3]
    assert law._feedforward(0.5, 10.0)[1] == pytest.approx(pad.depth(10.0), rel=2e-3)
    # A curve with a repeated point (the interpolation would divide by zero) is refused.
    curve[0][40] = curve[0][39]
    bad = resolved_config(surface_estimate=True, compression_curve=curve)
    with pytest.raises(ValueError, match="compression_curve: the forces must increase"):
        ForceTrackingLayer(times, g, g.copy(), NORMAL, 2.0e3, (0.0, 0.95), bad, DT)


def test_protective_stop_retracts_past_the_limit():
    """Past the force limit the layer latches a stop, with its time and force, and retracts
    at the search speed to the standoff, whatever the force target."""
    layer = ForceTrackingLayer(
        np.arange(1000) * DT,
        np.ones((1000, 6)),
        np.ones((1000, 6)),
        NORMAL,
        5.0e4,
        (0.2, 0.8),
        resolved_config(protective_stop=True),
        DT,
        force_limit_N=25.0,
    )
    law = layer.admittance
    ctx = law.CreateDefaultContext()
    ctx.SetTime(0.5)
    law.desired_force_input.FixValue(ctx, [10.0])
    law.force_estimate_input.FixValue(ctx, 20.0 * NORMAL)
    ctx.SetDiscreteState(0, [1e-3, 0.0, 0.0])
    new = law.EvalUniquePeriodicDiscreteUpdate(ctx)
    assert new.get_vector(5).value()[0] == 0.0  # below the limit: no stop
    law.force_estimate_input.FixValue(ctx, 30.0 * NORMAL)
    new = law.EvalUniquePeriodicDiscreteUpdate(ctx)
    np.testing.assert_allclose(new.get_vector(5).value(), [1.0, 0.5, 30.0])
    assert new.get_vector(0).value()[1] < 0.0  # retracting
    ctx.SetDiscreteState(new)
    law.force_estimate_input.FixValue(ctx, 0.0 * NORMAL)  # retracted: no force, still stopped
    for i in range(2000):
        ctx.SetTime(0.5 + i * DT)
        ctx.SetDiscreteState(law.EvalUniquePeriodicDiscreteUpdate(ctx))
    assert ctx.get_discrete_state(0).value()[0] == pytest.approx(-resolved_config().standoff_m)


def test_protective_stop_halts_the_plan_it_is_given():
    """With the plan (the desired joint state on the layer's grid) a stop also holds the
    reference where the plan was when it came: desired + correction stays at plan[stop] +
    g[stop] delta, at rest, while the plan itself moves on."""
    T, n = 3000, 6
    rng = np.random.default_rng(1)
    g = rng.normal(size=(T, n))
    t_grid = np.arange(T) * DT
    q = np.outer(t_grid, np.arange(1.0, n + 1.0))  # the plan moves on, qd = const
    plan = np.hstack([q, np.tile(np.arange(1.0, n + 1.0), (T, 1)), np.zeros((T, n))])
    layer = ForceTrackingLayer(
        t_grid,
        g,
        g,
        NORMAL,
        5.0e4,
        (0.2, 0.8),
        resolved_config(protective_stop=True),
        DT,
        force_limit_N=25.0,
        plan=plan,
    )
    law = layer.admittance
    ctx = law.CreateDefaultContext()
    law.desired_force_input.FixValue(ctx, [10.0])
    law.force_estimate_input.FixValue(ctx, 30.0 * NORMAL)
    ctx.SetTime(0.5)
    ctx.SetDiscreteState(0, [1e-3, 0.0, 0.0])
    ctx.SetDiscreteState(law.EvalUniquePeriodicDiscreteUpdate(ctx))
    law.force_estimate_input.FixValue(ctx, 0.0 * NORMAL)
    for i in range(1, 1500):  # the retreat to the standoff at the search speed
        ctx.SetTime(0.5 + i * DT)
        ctx.SetDiscreteState(law.EvalUniquePeriodicDiscreteUpdate(ctx))
    k = int(round(ctx.get_time() / DT)) + 1  # the sample the outputs are for
    ks = 500
    delta = ctx.get_discrete_state(0).value()[0]
    reference = plan[k] + law.correction_output.Eval(ctx)
    np.testing.assert_allclose(reference[:n], plan[ks, :n] + g[ks] * delta, atol=1e-12)
    np.testing.assert_allclose(reference[n:], 0.0, atol=1e-12)  # at rest: the retreat is over
    assert delta == pytest.approx(-resolved_config().standoff_m)
    # Without the plan the stop only retracts: the reference follows the plan on.
    free = ForceTrackingLayer(
        t_grid,
        g,
        g,
        NORMAL,
        5.0e4,
        (0.2, 0.8),
        resolved_config(protective_stop=True),
        DT,
        force_limit_N=25.0,
    )
    c = free.admittance.CreateDefaultContext()
    free.admittance.desired_force_input.FixValue(c, [10.0])
    free.admittance.force_estimate_input.FixValue(c, 30.0 * NORMAL)
    c.SetTime(0.5)
    c.SetDiscreteState(free.admittance.EvalUniquePeriodicDiscreteUpdate(c))
    np.testing.assert_allclose(free.admittance.correction_output.Eval(c)[2 * n :], 0.0)
    # A new run of the halted layer starts from its own context: no acceleration of the
    # earlier run's halt is left in its correction (state in the Context, not the object).
    assert np.abs(law.correction_output.Eval(ctx)[2 * n :]).max() == 0.0  # (plan qdd = 0)
    plan[:, 2 * n :] = 1.0  # a plan that accelerates: the halt undoes it
    fresh = law.CreateDefaultContext()
    law.desired_force_input.FixValue(fresh, [10.0])
    law.force_estimate_input.FixValue(fresh, 30.0 * NORMAL)
    fresh.SetTime(0.5)
    fresh.SetDiscreteState(law.EvalUniquePeriodicDiscreteUpdate(fresh))
    np.testing.assert_allclose(law.correction_output.Eval(fresh)[2 * n :], -1.0)  # halted
    again = law.CreateDefaultContext()
    law.desired_force_input.FixValue(again, [10.0])
    law.force_estimate_input.FixValue(again, 5.0 * NORMAL)  # under the limit: no stop
    again.SetTime(0.5)
    again.SetDiscreteState(law.EvalUniquePeriodicDiscreteUpdate(again))
    np.testing.assert_allclose(law.correction_output.Eval(again)[2 * n :], 0.0)


def test_after_the_drawing_an_offset_held_back_does_not_jump_to_the_standoff():
    """The retreat after the drawing (or a stop) ends at the standoff; an offset held back
    farther (a plug short of its seat, 17 mm behind the plan) stays there instead of jumping
    to the standoff in one update: that step drove the arm 16 mm into a jammed socket (joint
    reference speeds of 14-23 rad/s).  One near the surface still retreats at its rate."""
    layer = ForceTrackingLayer(
        np.arange(1000) * DT, np.ones((1000, 6)), np.ones((1000, 6)), NORMAL, 5.0e4,
        (0.2, 0.8), resolved_config(), DT,
    )  # fmt: skip
    law, standoff = layer.admittance, resolved_config().standoff_m
    for start in (-0.017, -0.5 * standoff):
        ctx = law.CreateDefaultContext()
        ctx.SetTime(0.9)  # after the drawing
        law.desired_force_input.FixValue(ctx, [0.0])
        law.force_estimate_input.FixValue(ctx, 0.0 * NORMAL)
        ctx.SetDiscreteState(0, [start, 0.0, 1.0])
        new = law.EvalUniquePeriodicDiscreteUpdate(ctx).get_vector(0).value()[0]
        if start < -standoff:
            assert new == pytest.approx(start), new  # held where it was
        else:
            assert -standoff <= new < start  # retreating, not past the standoff


def test_retare_lifts_zeroes_the_estimate_again_and_lands():
    """With a re-tare: once the tool holds contact it lifts standoff_margin_m off the surface
    it found (no step in the reference's speed), averages the estimate there for the tare's
    time, takes that bias off from then on, and lands again."""
    cfg = resolved_config(landing_speed=0.002)
    layer = ForceTrackingLayer(
        np.arange(3000) * DT,
        np.ones((3000, 6)),
        np.ones((3000, 6)),
        NORMAL,
        5.0e4,
        (2.5, 2.9),
        cfg,
        DT,
        retare_s=0.2,
    )
    law = layer.admittance
    ctx = law.CreateDefaultContext()
    law.desired_force_input.FixValue(ctx, [0.0])
    surface = 0.0  # the real surface at delta = 0
    phases, rates, deltas = [], [], []
    for i in range(2400):
        t = i * DT
        ctx.SetTime(t)
        delta = ctx.get_discrete_state(0).value()[0]
        contact = 5.0e4 * max(delta - surface, 0.0)
        # The estimate reads the contact plus a bias of 0.4 N the first tare missed.
        law.force_estimate_input.FixValue(ctx, (contact + 0.4) * NORMAL)
        ctx.SetDiscreteState(law.EvalUniquePeriodicDiscreteUpdate(ctx))
        phases.append(law.tare_output.Eval(ctx)[0])
        rates.append(ctx.get_discrete_state(0).value()[1])
        deltas.append(ctx.get_discrete_state(0).value()[0])
    tare = law.tare_output.Eval(ctx)
    assert sorted(set(phases)) == [0.0, 1.0, 2.0, 3.0]
    assert tare[1] == pytest.approx(0.4, abs=1e-9) and tare[6] == pytest.approx(0.4, abs=1e-9)
    depth_found = tare[5]
    assert depth_found > 0.0  # the touch compresses the contact
    # While lifting and taring the reference's speed changes per step by at most a few times
    # the search's acceleration (the discrete stop; a step to the search speed would be a
    # hundred), and it stops (taring) standoff_margin_m above the contact.
    phases = np.array(phases)
    lifting = (phases[1:] == 1.0) | (phases[1:] == 2.0)
    assert lifting.sum() > 100
    step_change = np.abs(np.diff(rates))[lifting]
    assert step_change.max() <= 3.0 * cfg.max_search_speed / cfg.lift_time_s * DT
    assert np.all(np.array(rates)[1:][phases[1:] == 2.0] == 0.0)
    held = np.array(deltas)[phases == 2.0]
    np.testing.assert_allclose(
        held, depth_found - cfg.touch_force_N / 5.0e4 - cfg.standoff_margin_m, atol=1e-6
    )
    # Back in contact at the end, holding the light touch on the corrected estimate.
    delta = ctx.get_discrete_state(0).value()[0]
    assert 5.0e4 * (delta - surface) == pytest.approx(cfg.touch_force_N, abs=0.2)


def _drag_layer(T=1000, **changes):
    """A layer drawing from 0.2 to 0.8 s along +y at full speed except over 0.2-0.3 s, where
    the plan is at half the speed below which mu is not updated."""
    from fmil_drake.systems.force_layer import DragTables

    times = np.arange(T) * DT
    rng = np.random.default_rng(1)
    direction = np.tile([0.0, 1.0, 0.0], (T, 1))
    direction[200:300] *= 0.5
    drag = DragTables(direction=direction, torque_map=rng.normal(size=(T, 6)))
    h = rng.normal(size=(T, 6))
    layer = ForceTrackingLayer(
        times,
        np.ones((T, 6)),
        h,
        NORMAL,
        5.0e4,
        (0.2, 0.8),
        resolved_config(**changes),
        DT,
        drag=drag,
    )
    return layer, h, drag


def _run_drag(layer, t0, steps, force):
    law = layer.admittance
    ctx = law.CreateDefaultContext()
    law.desired_force_input.FixValue(ctx, [10.0])
    law.force_estimate_input.FixValue(ctx, force)
    ctx.SetDiscreteState(0, [1e-3, 0.0, 0.0])
    ctx.SetDiscreteState(4, [1.0])  # in contact for a second already
    for i in range(steps):
        ctx.SetTime(t0 + i * DT)
        ctx.SetDiscreteState(law.EvalUniquePeriodicDiscreteUpdate(ctx))
    return ctx


def test_drag_feedforward_learns_the_friction_coefficient():
    """While drawing in contact, mu is estimated from the force estimate's component against
    the planned motion over its normal part, and the feed-forward pushes mu f_d along the
    motion (J_v^T direction); not where the plan moves too slowly, not when switched off."""
    force = 10.0 * NORMAL - 2.0 * np.array([0.0, 1.0, 0.0])  # mu = 0.2 on the pen
    layer, h, drag = _drag_layer(drag_estimate_rate=50.0)
    ctx = _run_drag(layer, 0.3, 400, force)
    mu, updates = ctx.get_discrete_state(7).value()
    assert mu == pytest.approx(0.2, rel=1e-6) and updates == 400
    k = layer.admittance._index(ctx.get_time() + DT)
    np.testing.assert_allclose(
        ctx.get_discrete_state(2).value(), h[k] * 10.0 + drag.torque_map[k] * 10.0 * mu, rtol=1e-9
    )
    np.testing.assert_allclose(layer.admittance.drag_output.Eval(ctx), [mu, 400])
    # The slow stretch: mu is not updated (the direction is not trusted there).
    ctx = _run_drag(layer, 0.2, 100, force)
    assert ctx.get_discrete_state(7).value()[1] == 0
    # Off: no estimate, the feed-forward is the pressing force's alone.
    layer, h, drag = _drag_layer(drag_estimate_rate=50.0, drag_compensation=False)
    ctx = _run_drag(layer, 0.3, 400, force)
    np.testing.assert_allclose(ctx.get_discrete_state(7).value(), [0.0, 0.0])
    k = layer.admittance._index(ctx.get_time() + DT)
    np.testing.assert_allclose(ctx.get_discrete_state(2).value(), h[k] * 10.0, rtol=1e-12)


def test_drag_tables_follow_the_plan():
    """drag_tables: the direction is the tip velocity's, faded in below the minimum speed, and
    the torque map is J_v^T of it."""
    from fmil_drake.systems.force_layer import drag_tables

    v = np.array([[0.0, 0.004, 0.0], [0.001, 0.0, 0.0], [0.0, 0.0, 0.0]])
    t = drag_tables(np.broadcast_to(np.arange(36.0).reshape(6, 6), (3, 6, 6)), v, 2e-3)
    np.testing.assert_allclose(t.direction, [[0, 1, 0], [0.5, 0, 0], [0, 0, 0]])
    J = np.arange(36.0).reshape(6, 6)
    np.testing.assert_allclose(t.torque_map, t.direction @ J[3:, :])
