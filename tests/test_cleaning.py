"""The cleaning task (paper Fig. 10): stroke patterns, coverage, and the skill wiping an
uncertain surface where position control alone fails."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from fmil_drake.io.scenario import load_scenario, scenario_from_dict
from fmil_drake.tasks.cleaning import CleaningConfig, disk_coverage, stroke_recording


def _resolved(pattern="zigzag"):
    """The packaged scenario's cleaning settings, derived values filled in."""
    from fmil_drake.tasks.cleaning import CleaningTask

    return CleaningTask().resolved(
        load_scenario("cleaning" if pattern == "zigzag" else "cleaning_circular")
    )


@pytest.mark.parametrize("pattern", ["zigzag", "circular"])
def test_the_strokes_cover_the_region_and_vary_like_a_person(pattern):
    """Seeded, varied between recordings, slower in the turns, and the band the sponge wipes
    at the force goal (its predicted patch) covers the region along them.  Would catch a
    stroke spacing wider than the patch, or curvatures read from resampling corners (they
    once slowed half the recording to a crawl, which the last check refuses)."""
    cfg = _resolved(pattern)
    t0, p0 = stroke_recording(cfg, np.random.default_rng([0, 0]))
    t0b, p0b = stroke_recording(cfg, np.random.default_rng([0, 0]))
    t1, p1 = stroke_recording(cfg, np.random.default_rng([0, 1]))
    assert np.array_equal(p0, p0b) and np.array_equal(t0, t0b)  # seeded
    assert not np.allclose(
        np.diff(t0), np.diff(np.interp(np.linspace(0, 1, len(t0)), np.linspace(0, 1, len(t1)), t1))
    )
    w, h = cfg.region_m
    over = (1 - cfg.edge_inset_fraction) * 0.5 * cfg.wiping_width_m  # the band's overhang
    assert np.all(np.abs(p0[:, 0]) <= 0.5 * w + over + 1e-9)
    assert np.all(np.abs(p0[:, 1]) <= 0.5 * h + over + 1e-9)
    frac, _, _ = disk_coverage(
        cfg,
        np.zeros(3),
        np.eye(3)[:, :2],
        np.column_stack([p0, np.zeros(len(p0))]),
        0.5 * cfg.wiping_width_m,
    )
    assert frac >= 0.97
    speed = np.linalg.norm(np.diff(p0, axis=0), axis=1) / np.diff(t0)
    assert np.percentile(speed, 10) < 0.8 * np.percentile(speed, 90)
    assert np.percentile(speed, 5) > 0.25 * np.median(speed)  # no crawl
    if pattern == "zigzag":  # the rows' spacing differs between recordings

        def rows(p):  # the most visited heights: the straight rows
            y, count = np.unique(p[:, 1].round(4), return_counts=True)
            return np.sort(y[np.argsort(count)[-5:]])

        assert not np.allclose(rows(p0), rows(p1))


def test_the_stroke_spacing_comes_from_the_predicted_patch():
    """The wiping width is where the predicted patch presses at least the wiping pressure at
    the force goal, and the spacing that width over 1 + jitter: a softer sponge (half the
    modulus) or a harder press wipes wider rows.  Would catch a spacing that ignores the
    sponge or the goal (a hand-set number)."""
    from dataclasses import replace

    from fmil_drake.tasks.cleaning import CleaningTask, SpongeContact

    task = CleaningTask()
    s = scenario_from_dict({"task": "cleaning"})
    sponge = task.sponge(s)
    cfg = task.resolved(s)
    p_wipe = task.wiping_pressure(s)
    assert p_wipe == pytest.approx(sponge.mean_pressure(task.coverage_force(s)))
    assert cfg.wiping_width_m == pytest.approx(2 * sponge.pressing_radius(s.force.goal_N, p_wipe))
    assert cfg.stroke_spacing_m == pytest.approx(cfg.wiping_width_m / (1 + cfg.spacing_jitter))
    soft = replace(sponge, modulus_Pa=0.5 * sponge.modulus_Pa)
    assert 2 * soft.pressing_radius(10.0, soft.mean_pressure(3.0)) > cfg.wiping_width_m
    harder = task.resolved(scenario_from_dict({"task": "cleaning", "force": {"goal_N": 20.0}}))
    assert harder.stroke_spacing_m > cfg.stroke_spacing_m
    assert isinstance(sponge, SpongeContact) and sponge.radius_m == pytest.approx(0.025)


@pytest.fixture(scope="module")
def pressed_sponge():
    """The sponge model pressed 6 mm into the rigid board (welded; continuous plant under
    hydroelastic contact), its contact results sampled by the task's probe for 0.1 s."""
    from pydrake.math import RigidTransform, RotationMatrix
    from pydrake.multibody.plant import AddMultibodyPlant, MultibodyPlantConfig
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.framework import DiagramBuilder

    from fmil_drake.tasks.cleaning import CleaningTask, contact_patch_probe
    from fmil_drake.world.scene import BOARD_URL, make_parser

    task = CleaningTask()
    scenario = scenario_from_dict({"task": "cleaning"})
    depth = 0.006
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlant(
        MultibodyPlantConfig(time_step=0.0, contact_model="hydroelastic_with_fallback"), builder
    )
    parser = make_parser(plant)
    (tool,) = parser.AddModels(url=task.tool_url)
    (board,) = parser.AddModels(url=BOARD_URL)
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("surface", board))
    tip = plant.GetFrameByName("tool_tip", tool).GetFixedPoseInBodyFrame()
    X_WT = RigidTransform(RotationMatrix.MakeXRotation(np.pi), [0.0, 0.0, -depth])
    plant.WeldFrames(
        plant.world_frame(), plant.GetFrameByName("tool", tool), X_WT.multiply(tip.inverse())
    )
    plant.Finalize()
    tool_ids = plant.GetCollisionGeometriesForBody(plant.GetBodyByName("tool", tool))
    board_ids = plant.GetCollisionGeometriesForBody(plant.GetBodyByName("board", board))
    # Both welded to the world: allow their contact, which Drake filters between anchored
    # bodies.
    from pydrake.geometry import CollisionFilterDeclaration, GeometrySet

    scene_graph.collision_filter_manager().Apply(
        CollisionFilterDeclaration().AllowBetween(GeometrySet(tool_ids), GeometrySet(board_ids))
    )
    probe = builder.AddSystem(
        contact_patch_probe(tool_ids, board_ids, 0.02, task.wiping_pressure(scenario))
    )
    builder.Connect(plant.get_contact_results_output_port(), probe.contact_results_input)
    sim = Simulator(builder.Build())
    sim.AdvanceTo(0.1)
    return task, scenario, depth, probe.result()


def test_the_simulated_patch_is_the_predicted_one(pressed_sponge):
    """Drake's contact surface of the sponge pressed 6 mm deep against the sponge law the
    teacher plans with (SpongeContact): the same force and patch area within 6 % (the 5 mm
    mesh presses 5 % below the smooth sphere).  Would catch a sponge model without its
    hydroelastic properties (a point contact: no patch at all), a board that is not rigid
    hydroelastic, or a modulus the law does not read."""
    task, scenario, depth, r = pressed_sponge
    sponge = task.sponge(scenario)
    assert len(r["t"]) >= 5 and np.all(r["patches"] == 1)
    assert r["force_N"][-1] == pytest.approx(sponge.force(depth), rel=0.06)
    d = sponge.depth(r["force_N"][-1])
    assert r["area_m2"][-1] == pytest.approx(np.pi * (2 * 0.025 * d - d * d), rel=0.06)


def test_coverage_counts_the_patch_faces_that_press(pressed_sponge):
    """The coverage from the probe's pressing faces: pressed 6 mm deep at the region's
    centre the wiped cells are the disk where the pressure is at least the wiping pressure
    (the law's radius at the measured force, within a cell), not the whole patch and not the
    50 mm face.  Would catch faces counted regardless of their pressure, a broken
    triangulation or rasterization (holes), or the pad's face counted instead."""
    from fmil_drake.tasks.cleaning import triangle_coverage

    task, scenario, depth, r = pressed_sponge
    sponge = task.sponge(scenario)
    cfg = CleaningConfig(region_m=[0.06, 0.06], coverage_cell_m=0.001)
    frac, cells, mask = triangle_coverage(cfg, np.zeros(3), np.eye(3)[:, :2], r["triangles"])
    rho = sponge.pressing_radius(r["force_N"][-1], task.wiping_pressure(scenario))
    patch = np.sqrt(r["area_m2"][-1] / np.pi)
    assert rho < 0.9 * patch
    wiped_radius = np.sqrt(frac * 0.06**2 / np.pi)
    assert wiped_radius == pytest.approx(rho, abs=0.0015)
    inside = np.linalg.norm(cells, axis=1) < rho - 0.003
    assert mask[inside].all()  # no holes
    assert not mask[np.linalg.norm(cells, axis=1) > patch + 0.001].any()


def test_the_force_layer_prior_is_the_sponges_secant_stiffness():
    """The force layer's prior for the sponge is derived, not tuned: the sponge's F / d(F) at
    the reproduction's force goal (the layer's depth is f / k), filled in where
    force_layer.nominal_stiffness_N_per_m is null (the packaged scenarios leave it so); a
    lighter goal presses the quadratic contact less deep, so its secant is softer.  Would
    catch a prior left at the point contact's value after the sponge's modulus changed, or
    one that does not follow the goal."""
    from fmil_drake.tasks.cleaning import CleaningTask

    for name in ("cleaning", "cleaning_circular"):
        s = load_scenario(name)
        assert s.force_layer.nominal_stiffness_N_per_m is None
        k = CleaningTask().sponge(s).secant_stiffness(s.force.goal_N)
        assert s.force_layer_config.nominal_stiffness_N_per_m == pytest.approx(k, rel=1e-9)
        assert s.simulation.contact_model == "hydroelastic_with_fallback"
        s.reproduction.force_goal_N = 4.0
        assert s.force_layer_config.nominal_stiffness_N_per_m < 0.7 * k


def test_the_force_layer_loop_follows_the_sponge_to_the_goal():
    """The admittance's loop sees the sponge's law at the goal: its tangent stiffness and
    its damping (Hunt and Crossley's, read from the tool model with its modulus) both grow
    with the force, so the gain derived for a 25 N wipe is under half the 5 N one and keeps
    the same gain margin, which the 5 N gain at 25 N does not have.  The feed-forward's and
    the surface estimate's compression is the law's depth, not f / k.  Would catch a gain
    fixed for one force (the chatter at 20-27 N) or a prior that drops the damping."""
    from fmil_drake.systems import force_loop
    from fmil_drake.systems.force_kalman_filter import KalmanConfig
    from fmil_drake.systems.force_layer import resolve_layer_config
    from fmil_drake.tasks.cleaning import CleaningTask

    task = CleaningTask()
    s = load_scenario("cleaning")
    sponge = task.sponge(s)
    assert sponge.dissipation_s_per_m == pytest.approx(15.0)
    assert task.dissipation_prior(s) == sponge.dissipation_s_per_m
    forces, depths = task.compression_prior(s)
    assert np.interp(10.0, forces, depths) == pytest.approx(sponge.depth(10.0), rel=1e-3)
    loop = force_loop.ContactLoop(
        0.002, 0.004, KalmanConfig(measurement_std_N=0.2, observer_lag_rate=150.0), 150.0
    )
    cfg = s.force_layer_config
    gains = {}
    for goal in (5.0, 25.0):
        k, c = task.contact_loop_prior(s, goal)
        assert k == pytest.approx(sponge.tangent_stiffness(goal))
        assert c == pytest.approx(15.0 * goal)
        out = resolve_layer_config(cfg, loop, 2.0e3, 0.3, goal, 0.0, 0.0, k, c)
        gains[goal] = out.admittance_gain
        assert force_loop.gain_margin(loop, gains[goal], k, c) == pytest.approx(
            cfg.min_gain_margin, rel=1e-3
        )
    assert gains[25.0] < 0.5 * gains[5.0]
    assert force_loop.gain_margin(loop, gains[5.0], *task.contact_loop_prior(s, 25.0)) < 1.0


def test_a_cleaning_scenario_that_names_only_its_work_gets_the_tasks_settings():
    """A user's cleaning scenario naming only the task, the region, the surface and the force
    resolves to the settings the packaged one runs with (the task's defaults: contact model,
    force layer, checks, controller, press test), and the packaged file holds none of them;
    a field the user gives wins over the task's.  Would catch task defaults that are not
    applied, or applied over the user's."""
    from fmil_drake.io.scenario import scenario_from_dict
    from fmil_drake.io.typed_yaml import to_dict

    data = {
        "task": "cleaning",
        "cleaning": {"pattern": "zigzag", "region_m": [0.12, 0.08]},
        "board": {"center": [0.5, -0.1, 0.0], "normal": [0.0, 0.0, 1.0]},
        "force": {"goal_N": 6.0},
    }
    s = scenario_from_dict(data)
    packaged = load_scenario("cleaning")
    for section in ("simulation", "checks", "rbfnn", "identification"):
        assert to_dict(getattr(s, section)) == to_dict(getattr(packaged, section)), section
    assert s.force_layer.admittance_gain is None and packaged.force_layer.admittance_gain is None
    assert s.force_layer.derive_admittance and packaged.force_layer.derive_admittance
    assert s.force_layer_config.admittance_gain is None  # (derived by the plan, not the profile)
    assert s.simulation.contact_model == "hydroelastic_with_fallback"
    assert s.robot.q0 == packaged.robot.q0  # the table's posture hint
    text = (Path(__file__).parents[1] / "fmil_drake/scenarios/cleaning.yaml").read_text()
    assert "force_layer:" not in text and "identification:" not in text
    assert "robot:" not in text
    mine = scenario_from_dict({**data, "force_layer": {"admittance_gain": 0.003}})
    assert mine.force_layer.admittance_gain == 0.003
    assert mine.force_layer.standoff_m == packaged.force_layer.standoff_m


def test_the_coverage_force_follows_the_goal_unless_given():
    """A wiped cell needs half the force goal, at most 3 N, unless the scenario says: at a
    4 N goal the taught profile is under 3 N for a fifth of the wiping (a person's pressure
    varies about the goal), and a fixed 3 N failed that wipe (coverage 0.941 against 0.992
    at 2 N; docs/RESULTS.md)."""
    from fmil_drake.errors import InputError
    from fmil_drake.tasks.cleaning import CleaningTask

    task = CleaningTask()
    for goal, expected in ((4.0, 2.0), (10.0, 3.0), (25.0, 3.0)):
        s = scenario_from_dict({"task": "cleaning", "force": {"goal_N": goal}})
        assert task.coverage_force(s) == pytest.approx(expected)
    s = scenario_from_dict(
        {"task": "cleaning", "force": {"goal_N": 4.0}, "cleaning": {"coverage_force_N": 3.5}}
    )
    assert task.coverage_force(s) == 3.5
    with pytest.raises(InputError, match="cleaning.coverage_force_fraction"):
        scenario_from_dict({"task": "cleaning", "cleaning": {"coverage_force_fraction": 0.0}})


def _short(region_m=(0.16, 0.10), duration_s=24.0, **reproduction):
    """The packaged cleaning scenario on short settings: one demonstration, the ideal sensing
    at 2 ms (the task is tested here, the sensing elsewhere)."""
    s = load_scenario("cleaning")
    from fmil_drake.io.typed_yaml import to_dict

    d = to_dict(s)
    d["cleaning"]["region_m"] = list(region_m)
    d["demonstration"].update(n_demos=1, duration_s=duration_s)
    d["sensing"] = {"profile": "ideal"}
    d["control"] = {"period_s": 0.002}
    d["reproduction"].update(reproduction)
    return scenario_from_dict(d)


def test_cleaning_wipes_an_uncertain_surface(tmp_path):
    """A 12 x 8 cm region, one 16 s demonstration (measured: coverage 0.978, force 0.55 N
    RMS).  10 mm lower than assumed and tilted 5 deg, unknown to the skill: the region is
    wiped, counted from the
    hydroelastic contact surfaces the simulation computed (coverage >= 0.95, the patches'
    mean area the sponge's near the goal), the force within 1 N RMS and the pad in contact
    >= 98 %.  Would catch a coverage that counts an assumed face, a probe that samples no
    patch, or strokes too far apart for the real patch."""
    from fmil_drake.run.pipeline import run

    m = run(_short((0.12, 0.08), 16.0, board_offset_m=-0.01, board_tilt_deg=5.0), tmp_path / "run")
    assert m["status"] == "ok", m["failures"]
    assert m["coverage_footprint"] == "contact_surface"
    assert m["coverage_fraction"] >= 0.95
    # The sampled patches are the sponge's at about the goal (the law: 8.5e-4 m^2 at 10 N).
    assert 5e-4 < m["contact_patch_area_mean_m2"] < 1.1e-3
    assert m["force_tracking_rmse_N"] <= 1.0
    assert m["contact_fraction"] >= 0.98
    assert (tmp_path / "run" / "coverage.png").is_file()


def test_position_control_alone_fails_on_the_lower_surface(tmp_path):
    """Fig. 10a: the same skill without force control wipes air over most of the region.
    (Under point contact, the sponge's overlap with the surface counted: the test is the
    position control's, and a hydroelastic run costs twice as much.)"""
    from fmil_drake.io.typed_yaml import to_dict
    from fmil_drake.run.pipeline import run

    d = to_dict(_short((0.10, 0.06), 10.0, board_offset_m=-0.01, force_control=False))
    d["simulation"]["contact_model"] = "point"
    m = run(scenario_from_dict(d), tmp_path / "run")
    assert m["status"] == "failed"
    checks = {f["check"] for f in m["failures"]}
    assert "coverage" in checks
    assert m["coverage_fraction"] < 0.5


def test_continuous_wiping_in_circles_with_a_rhythm(tmp_path):
    """The circular pattern with the rhythm (skill.rhythm): the loop is learned once (the
    teacher's 20 mm circles), and the reproduction wipes 1.25 times as long as the teacher at
    the learned pace (more turns, not slower ones), in loops a quarter larger at 0.8 of the
    pace from half-way (a change while it wipes), on the packaged uncertain surface (8 mm
    lower, tilted 4 deg): a 12 x 8 cm region, a 16 s demonstration, 20 s of wiping (measured:
    coverage 0.980, force 0.33 N RMS, 10.1 turns).  (At 10 mm and 5 deg the force layer's
    0.004 lags the tilt under the loops, 1.08 N RMS: docs/RESULTS.md.)"""
    from fmil_drake.io.typed_yaml import to_dict
    from fmil_drake.run.pipeline import run

    d = to_dict(_short((0.12, 0.08), 16.0, board_offset_m=-0.008, board_tilt_deg=4.0))
    d["cleaning"].update(pattern="circular", edge_inset_fraction=0.3)
    d["skill"]["rhythm"] = {"enabled": True}
    d["reproduction"].update(
        duration_s=20.0,
        rhythm={"changes": [{"at_s": 10.0, "amplitude": 1.25, "frequency_scale": 0.8}]},
    )
    m = run(scenario_from_dict(d), tmp_path / "run")
    assert m["status"] == "ok", m["failures"]
    assert m["coverage_footprint"] == "contact_surface"
    assert m["coverage_fraction"] >= 0.95
    assert m["rhythm_loop_radius_m"] == pytest.approx(0.02, abs=0.002)
    period = m["rhythm_period_s"]
    assert m["rhythm_turns"] == pytest.approx(10.0 / period + 0.8 * 10.0 / period, abs=1.5)


def _pressed_depth(lossy: bool):
    """The force layer alone (no plant), its desired force ramped from the light touch to
    25 N over 0.2 s while drawing: the feed-forward depth it commands, per control step."""
    from pydrake.systems.analysis import Simulator

    from fmil_drake.systems.force_layer import ForceLayerConfig, NormalOffsetAdmittance
    from fmil_drake.tasks.cleaning import CleaningTask

    s = load_scenario("cleaning")
    task = CleaningTask()
    dt, t = 0.002, np.arange(0.0, 0.6, 0.002)
    cfg = ForceLayerConfig(
        admittance_gain=1e-12,  # (the admittance holds: the feed-forward alone)
        search_speed=0.008,
        standoff_m=0.0,
        max_offset_m=0.03,
        surface_estimate=False,
        drag_compensation=False,
        protective_stop=False,
        compression_curve=task.compression_prior(s),
        contact_dissipation_s_per_m=task.dissipation_prior(s),
        lossy_feedforward=lossy,
    )
    g = np.zeros((len(t), 6))
    g[:, 0] = 1.0
    layer = NormalOffsetAdmittance(t, g, g, [1.0, 0.0, 0.0], 5e3, (0.0, 0.6), cfg, dt)
    sim = Simulator(layer)
    ctx = sim.get_mutable_context()
    layer.force_estimate_input.FixValue(ctx, [5.0, 0.0, 0.0])  # (in contact)
    layer.measured_state_input.FixValue(ctx, np.zeros(12))
    goal = np.interp(t, [0.1, 0.3], [1.0, 25.0])
    depth = []
    for k, tk in enumerate(t):
        layer.desired_force_input.FixValue(ctx, [goal[k]])
        sim.AdvanceTo(tk)
        out = layer.correction_output.Eval(ctx)[0] - layer.offset_output.Eval(ctx)[0]
        depth.append(out)
    return t, goal, np.array(depth), task.sponge(s)


def test_the_feedforward_presses_a_lossy_pad_with_the_target_not_more():
    """A sponge pressed at a rate v pushes F_s(d) (1 + D v) (Hunt and Crossley, D = 15 s/m):
    the layer's feed-forward depth follows that law, so the force it presses along a fast
    rise (1 to 25 N in 0.2 s) is the target within 1 N; the static depth of the target
    (``lossy_feedforward`` off) overshoots it by the loss's share, over 5 N at the rise's
    end (the touch-down error of the 20-27 N wipes).  Would catch a feed-forward that
    leaves out the pad's loss."""
    peaks = {}
    for lossy in (True, False):
        t, goal, depth, sponge = _pressed_depth(lossy)
        rate = np.gradient(depth, t)
        force = np.array([sponge.force(d) for d in depth]) * (
            1 + sponge.dissipation_s_per_m * rate
        )
        # (the output at t_k is the depth for the target read at t_k - dt)
        err = force[1:] - goal[:-1]
        peaks[lossy] = np.abs(err[t[1:] > 0.05]).max()
    assert peaks[True] < 1.0
    assert peaks[False] > 5.0
