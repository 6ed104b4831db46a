"""Scene checks before any simulation (fmil_drake.world.scene_checks, fmil_drake.run.preflight).

Each case file in tests/scenarios/ reproduces a reported failure (the file's comment has the
measured geometry); each must be refused with one line naming the file, the field, the body and
the amount, before anything is simulated.  The passing scenarios must pass.
"""

import copy
from pathlib import Path

import numpy as np
import pytest

from fmil_drake.io.scenario import load_scenario
from fmil_drake.run.preflight import check_scenario, teacher_plans
from fmil_drake.world.scene import make_plant_model
from fmil_drake.world.scene_checks import (
    SceneCheckError,
    SceneProbe,
    contact_events,
    sweep_path,
    torque_check,
)
from fmil_drake.world.trajectory import tip_path_to_joint_trajectory

CASES = Path(__file__).parent / "scenarios"


def refusal(name: str) -> SceneCheckError:
    s = load_scenario(CASES / f"{name}.yaml")
    with pytest.raises(SceneCheckError) as e:
        check_scenario(s)
    msg = str(e.value)
    assert "\n" not in msg
    assert msg.startswith(str(CASES / f"{name}.yaml") + ": ")
    return e.value


@pytest.mark.parametrize(
    "name, check, field, words",
    [
        (
            "board_cuts_shoulder",
            "surface_contact",
            "board.center",
            ["cuts ur5 shoulder_link by 7.0 mm", "at the start pose"],
        ),
        (
            "obstacle_beside_wrist",
            "start_goal_clearance",
            "obstacles[0]",
            [
                "at the drawing's goal",
                "ur5 forearm_link is 55.6 mm from obstacles[0]",
                "d_min_m 60 mm + reproduction.clearance_margin_m 5 mm",
            ],
        ),
        ("force_300N", "torque", "force.goal_N", ["wrist_1_joint", "95 % of its 28 N m"]),
        (
            "start_in_obstacle_band",
            "start_goal_clearance",
            "obstacles[0]",
            ["start", "36 mm from", "d_min_m 60 mm", "reproduction.clearance_margin_m 5 mm"],
        ),
    ],
)
def test_impossible_scenarios_are_refused_before_simulating(name, check, field, words):
    e = refusal(name)
    first = e.findings[0]
    assert (first.check, first.field) == (check, field)
    for w in words:
        assert w in str(e), str(e)


def test_the_teachers_path_may_not_touch_an_obstacle(monkeypatch):
    """The teacher's planned path is checked too: a teacher that did not steer around the
    obstacle on its path (the steering switched off) is refused before simulating."""
    import fmil_drake.world.teacher_plan as teacher_plan

    monkeypatch.setattr(teacher_plan, "steer_around_obstacles", lambda path, teaching: path)
    e = refusal("obstacle_on_path")
    first = e.findings[0]
    assert (first.check, first.field) == ("obstacle_clearance", "obstacles[0]")
    for w in (
        "pen holder goes 25.0 mm into obstacles[0]",
        "t = 1.56 s",
        "the teacher's path may not touch an obstacle",
    ):
        assert w in str(e), str(e)


@pytest.mark.parametrize(
    "name", ["short_ok", "obstacle_on_path", "obstacle_near_wrist", "table_ball"]
)
def test_possible_scenarios_pass(name):
    check_scenario(load_scenario(CASES / f"{name}.yaml"))


def test_the_default_scenario_passes(scenario):
    check_scenario(scenario)


def test_the_board_moved_clear_of_the_shoulder_passes():
    s = load_scenario(CASES / "board_cuts_shoulder.yaml")
    s.board.center = [0.42, 0.0, 0.02]  # the same table, its edge clear of the shoulder
    check_scenario(s)


def test_force_goal_within_the_limits_passes_and_a_raised_goal_is_named():
    s = load_scenario(CASES / "force_300N.yaml")
    s.force.goal_N = 150.0
    check_scenario(s)
    s.reproduction.force_goal_N = 400.0  # only the reproduction asks for more
    with pytest.raises(SceneCheckError, match=r"reproduction\.force_goal_N: pressing 400 N"):
        check_scenario(s)


def test_unreachable_board_names_the_field(scenario):
    s = copy.deepcopy(scenario)
    s.board.center = [1.5, 0.1, 0.45]
    with pytest.raises(
        SceneCheckError,
        match=r"board\.center: demonstration 1's drawing is out "
        r"of the UR5's reach",
    ):
        check_scenario(s)


def test_a_reproduction_moved_out_of_reach_is_refused_before_demonstrating(scenario):
    """Issue 27: ``reproduction.shift_m: [0.8, 0]`` ran the demonstrations, then exited 1
    from the reproduction's IK naming no field."""
    s = copy.deepcopy(scenario)
    s.reproduction.shift_m = [0.8, 0.0]
    with pytest.raises(
        SceneCheckError,
        match=r"reproduction\.shift_m: the reproduced drawing "
        r"\(moved \[0\.8, 0\.0\] m .* out of the UR5's reach",
    ):
        check_scenario(s)
    s.reproduction.shift_m = [0.0, 0.0]
    s.reproduction.scale = 6.0
    with pytest.raises(SceneCheckError, match=r"reproduction\.scale: "):
        check_scenario(s)


def test_a_cleaning_region_beyond_reach_names_the_region():
    """Issue 27: a 2 x 2 m region was refused as "board.center: ... out of reach", though the
    centre is within reach."""
    s = load_scenario("cleaning")
    s.task_config.region_m = [2.0, 2.0]
    with pytest.raises(
        SceneCheckError,
        match=r"cleaning\.region_m: demonstration 1's .* out of "
        r"the UR5's reach",
    ):
        check_scenario(s)


def test_a_drawing_too_fast_for_the_joints_names_the_duration(scenario):
    s = copy.deepcopy(scenario)
    s.demonstration.duration_s = 0.3
    with pytest.raises(SceneCheckError, match=r"demonstration\.duration_s: .*velocity beyond"):
        check_scenario(s)


def test_refusal_through_the_cli_is_one_line_exit_2_and_writes_nothing(tmp_path, capsys):
    from fmil_drake.app.cli import main

    out = tmp_path / "out"
    assert main(["run", str(CASES / "board_cuts_shoulder.yaml"), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "board.center: the work surface cuts ur5 shoulder_link" in err
    assert not out.exists() and list(tmp_path.iterdir()) == []


# --- the mechanisms ------------------------------------------------------------------------
@pytest.fixture(scope="module")
def wrist_case():
    """The obstacle-beside-the-wrist scenario and its demonstration's planned joint path."""
    s = load_scenario(CASES / "obstacle_beside_wrist.yaml")
    s.demonstration.obstacles = "absent"  # the teacher's path straight through (no steering)
    (plan,) = teacher_plans(s)
    model = make_plant_model(s.cell())
    tip = model.GetFrameByName("tool_tip")
    traj = tip_path_to_joint_trajectory(
        model,
        tip,
        plan.t,
        plan.position,
        plan.velocity,
        plan.acceleration,
        s.board_normal,
        s.robot.q0,
    )
    return s, SceneProbe(s.cell()), traj


def test_probe_names_robot_bodies_and_the_tool_tip(wrist_case):
    _, probe, _ = wrist_case
    names = set(probe.names.values())
    assert {"ur5 shoulder_link", "ur5 wrist_3_link", "pen holder", "pen tip"} <= names
    assert probe.names[probe.tip] == "pen tip"


def test_sweep_misses_nothing_between_coarse_samples(wrist_case):
    """A coarse stride far longer than the contact: the refined sweep still finds the exact
    per-sample minimum (compared with a brute-force pass over every sample)."""
    _, probe, traj = wrist_case
    t, q = traj.t[2000:3500], traj.q[2000:3500]
    coarse = sweep_path(probe, t, q, {"surface": 0.0, "obstacles": 0.06}, stride_s=0.5)
    brute = {}
    for k in range(len(t)):
        for _gid, robot, target, d in probe.pairs(q[k], 0.06):
            if target != "surface" and d < brute.get((robot, target), np.inf):
                brute[(robot, target)] = d
    assert set(coarse) == set(brute)
    for key, d in brute.items():
        assert coarse[key].distance == pytest.approx(d, abs=1e-12), key


def test_contact_watch_finds_the_arm_in_the_obstacle(wrist_case):
    s, probe, traj = wrist_case
    events = contact_events(probe, traj.t, traj.q)
    bodies = {e.robot for e in events}
    assert {"ur5 forearm_link", "ur5 wrist_1_link", "ur5 wrist_2_link"} <= bodies
    fore = next(e for e in events if e.robot == "ur5 forearm_link")
    assert fore.target == "obstacles[0]" and fore.t_start < 2.70 < fore.t_end
    assert fore.max_depth_m == pytest.approx(0.0442, abs=5e-4)
    # Without the obstacle nothing but the tip touches anything.
    clear = copy.deepcopy(s)
    clear.obstacles = []
    assert contact_events(SceneProbe(clear.cell()), traj.t, traj.q) == []


def test_contact_force_is_recovered_from_the_generalized_contact_forces(wrist_case):
    """tau_c = J_tip^T F_tip + J_c^T n f with known forces: the watch recovers f."""
    from pydrake.multibody.tree import JacobianWrtVariable

    from fmil_drake.world.scene_checks import _peak_contact_force
    from fmil_drake.world.trajectory import ChainKinematics

    s, probe, traj = wrist_case
    events = contact_events(probe, traj.t, traj.q)
    e = next(e for e in events if e.robot == "ur5 forearm_link")
    e.samples = e.samples[len(e.samples) // 2 :][:1]
    k = e.samples[0]
    model = make_plant_model(s.cell())
    kin = ChainKinematics.from_plant(model, model.GetFrameByName("tool_tip"))
    plant, ctx = probe.scene.plant, probe._plant_context
    ((gid, _, p_W, n_W),) = [
        c for c in probe.penetrations(traj.q[k - 1]) if "forearm" in probe.names[c[0]]
    ]
    body = plant.GetBodyFromFrameId(probe.scene.scene_graph.model_inspector().GetFrameId(gid))
    plant.SetPositions(ctx, probe.scene.ur5, traj.q[k - 1])
    Jc = plant.CalcJacobianTranslationalVelocity(
        ctx,
        JacobianWrtVariable.kV,
        body.body_frame(),
        body.EvalPoseInWorld(ctx).inverse().multiply(p_W),
        plant.world_frame(),
        plant.world_frame(),
    )
    F_tip, f = np.array([10.0, 0.5, -0.3]), 42.0
    tau = np.zeros((len(traj.t), 6))
    tau[k] = kin.jacobian(traj.q[k - 1][None])[0][3:].T @ F_tip + Jc.T @ (f * n_W)
    assert _peak_contact_force(probe, kin, traj.q, tau, e) == pytest.approx(f, rel=1e-9)


def test_torque_check_passes_at_the_limit_and_fails_above(scenario):
    model = make_plant_model(scenario.cell())
    tip = model.GetFrameByName("tool_tip")
    q = np.asarray(scenario.robot.q0)[None]
    zero = np.zeros((1, 6))
    names = [f"j{i}" for i in range(6)]
    effort = model.GetEffortUpperLimits()
    args = (model, tip, np.zeros(1), q, zero, zero, np.zeros((1, 3)))
    assert torque_check(*args, effort, 1.0, what="holding", field="f", joint_names=names) == []
    (f,) = torque_check(*args, effort * 0.01, 1.0, what="holding", field="f", joint_names=names)
    assert f.check == "torque" and f.value > 1.0 and f.limit == 1.0


def test_contact_watch_sees_the_pen_hit_an_obstacle_in_a_simulated_demonstration(monkeypatch):
    """Simulated anyway (the pre-check would refuse it): with the teacher's steering switched
    off the pen runs into the obstacle on the teacher's path.  The watch names the bodies and
    the span, recovers a large force, and the demonstration's verdict fails with
    unintended_contact."""
    import fmil_drake.world.teacher_plan as teacher_plan
    from fmil_drake.run import pipeline

    monkeypatch.setattr(teacher_plan, "steer_around_obstacles", lambda path, teaching: path)
    s = load_scenario(CASES / "obstacle_on_path.yaml")
    s.demonstration.duration_s = 3.0
    ((demo, events),) = pipeline.record_demonstrations(s)
    pen = [e for e in events if e.robot.startswith("pen") and e.target == "obstacles[0]"]
    assert pen, events
    assert pen[0].t_end - pen[0].t_start > 0.1 and pen[0].peak_force_N > 50.0
    failures, contacts = pipeline.check_demonstrations(s, [(demo, events)])
    assert "unintended_contact" in [f["check"] for f in failures]
    assert contacts[0]["phase"] == "demonstration 1"
