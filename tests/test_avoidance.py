"""Whole-arm obstacle avoidance learned by BLS enhancement nodes (paper Sec. 3.1, Fig. 4, 7, 8b).

The tip-only mechanism is tested in test_learning_obstacles.py; here the Drake side: the arm
and tool as sphere sets (ArmClearance), the whole-arm refinement end to end on short
drawings (an obstacle beside the wrist, a ball on a table-top drawing, a box and a cylinder),
the teacher steering around obstacles present while teaching, and random layouts (Fig. 7).
The default scenario's Fig. 4d is checked on the default run in test_reproduction.py.
"""

from __future__ import annotations

import copy
from pathlib import Path

import numpy as np
import pytest

from fmil_drake.io.scenario import (
    BoxObstacleConfig,
    CylinderObstacleConfig,
    ObstacleConfig,
    default_scenario,
    load_scenario,
)
from fmil_drake.run import pipeline
from fmil_drake.world.arm_clearance import arm_clearance_for
from fmil_drake.world.scene_checks import SceneCheckError, SceneProbe

CASES = Path(__file__).parent / "scenarios"


def tip_line(scenario, n=60):
    """A short straight stroke on the default board (tip positions, m)."""
    c = np.asarray(scenario.board.center)
    return c + np.outer(np.linspace(-0.08, 0.08, n), [0.0, 1.0, 0.6])


def test_sphere_sets_hold_the_collision_geometry(scenario):
    """The model's distance never exceeds Drake's exact signed distance (both the arm's cover
    and the obstacles' envelopes hold the true shapes), and for a sphere it is within a few
    mm of it (under 12 mm: the cylinders' sphere cover bulges at their ends)."""
    s = copy.deepcopy(scenario)
    s.obstacles = [
        ObstacleConfig(center=[0.35, 0.05, 0.40], radius=0.05),
        ObstacleConfig(box=BoxObstacleConfig(center=[0.33, 0.2, 0.5], size=[0.04, 0.04, 0.04])),
    ]
    probe = SceneProbe(s.cell())
    arm = arm_clearance_for(s.cell(), probe)
    path = tip_line(s)
    d, u = arm.clearance(path)
    q = arm.joint_path(path)
    exact = np.array(
        [min(dd for *_, target, dd in probe.pairs(qk, 1.0) if target != "surface") for qk in q]
    )
    assert np.all(d <= exact + 1e-9)
    sphere_only = np.array(
        [
            min(dd for *_, target, dd in probe.pairs(qk, 1.0) if target == "obstacles[0]")
            for qk in q
        ]
    )
    d0 = arm._distances(path)[1][:, :, 0].min(axis=1)
    assert np.all(d0 <= sphere_only + 1e-9)
    apart = sphere_only > 0.0  # (Drake reports penetration depth inside: not comparable)
    assert apart.sum() > 10 and np.max((sphere_only - d0)[apart]) < 0.012
    np.testing.assert_allclose(np.linalg.norm(u, axis=1), 1.0)


def test_the_pens_own_rotation_moves_no_other_link(scenario):
    """Why the refinement moves the tip path: the rotation about the pen axis (the task's one
    redundant direction) is wrist 3 alone for a tool coaxial with the flange, so it changes
    no other link's pose (docs/DESIGN.md, "Whole-arm avoidance")."""
    from fmil_drake.world.scene import make_plant_model

    model = make_plant_model(scenario.cell())
    ctx = model.CreateDefaultContext()
    q = np.asarray(scenario.robot.q0)
    poses = {}
    for dq in (0.0, 1.0):
        model.SetPositions(ctx, q + dq * np.eye(6)[5])
        poses[dq] = {
            b.name(): model.EvalBodyPoseInWorld(ctx, b)
            for b in (
                model.get_body(i)
                for i in model.GetBodyIndices(model.GetModelInstanceByName("ur5"))
            )
        }
        tip = model.GetFrameByName("tool_tip").CalcPoseInWorld(ctx)
        poses[dq]["tip"] = tip
    for name in poses[0.0]:
        moved = not np.allclose(
            poses[0.0][name].translation(), poses[1.0][name].translation(), atol=1e-12
        )
        turned = not np.allclose(
            poses[0.0][name].rotation().matrix()[:, 2],
            poses[1.0][name].rotation().matrix()[:, 2],
            atol=1e-12,
        )
        assert not moved, name
        if name not in ("wrist_3_link", "tool0", "flange", "ee_link"):
            assert not turned or name == "tip", name


@pytest.fixture(scope="module")
def near_wrist(tmp_path_factory):
    s = load_scenario(CASES / "obstacle_near_wrist.yaml")
    out = tmp_path_factory.mktemp("near_wrist")
    return s, pipeline.run(s, out), out


def test_an_obstacle_beside_the_wrist_is_cleared_by_the_arm(near_wrist):
    """The tip path alone clears the obstacle by far; the learned path would bring the wrist
    within d_min (0 nodes); the nodes bend the drawing until the whole arm keeps d_min, and
    the simulated run (Drake's exact distances) keeps it."""
    s, m, _ = near_wrist
    assert m["status"] == "ok", m["failures"]
    hist = m["clearance_by_nodes_m"]
    assert hist[0] < s.d_min_m <= s.d_min_m + s.reproduction.clearance_margin_m <= hist[-1]
    assert m["min_obstacle_distance_m"] >= s.d_min_m
    assert m["avoidance_enhancement_nodes"] >= 1


def test_an_obstacle_the_arm_cannot_clear_is_refused_naming_the_link():
    s = load_scenario(CASES / "obstacle_beside_wrist.yaml")
    with pytest.raises(
        SceneCheckError, match=r"goal .* the ur5 forearm_link is 55\.6 mm from obstacles\[0\]"
    ):
        from fmil_drake.run.preflight import check_scenario

        check_scenario(s)


def test_an_uncleared_detour_is_refused_naming_the_obstacle_with_or_without_its_time():
    """The refusal's words for a refinement that cannot clear an obstacle: the body, its
    distance, the obstacle's field, the time where it is known, and the detour's aim where it
    keeps more than d_min + the margin.  (A detour's error without a time made the command
    line exit 1 formatting it: a ball just above the elbow of a wall drawing.)"""
    from fmil_drake.learning import ObstacleAvoidanceError

    s = default_scenario()
    e = ObstacleAvoidanceError("no detour")
    e.distance, e.body, e.obstacle, e.required = 0.048, "ur5 upper_arm_link", 0, 0.0685
    f = pipeline._avoidance_finding(s, e)
    assert f.field == "obstacles[0]" and "at t =" not in f.message, f.message
    assert "the best detour of the path leaves the ur5 upper_arm_link 48.0 mm" in f.message
    assert "(the detour aims at 68.5 mm, skill.detour.target_margin_m more)" in f.message
    e.t = 4.0
    assert "obstacles[0] at t = 4.00 s of the drawing" in pipeline._avoidance_finding(s, e).message


def test_a_detour_that_redraws_the_shape_is_refused_naming_the_link(near_wrist, monkeypatch):
    """The same skill with the obstacle 30 mm deeper into the wrist's way: keeping d_min
    would move the drawing by more than checks.max_shape_deviation_m; refused (exit 2)
    before simulating, naming the body."""
    s, _, out = near_wrist
    from fmil_drake.learning import ForceMotionSkill

    skill = ForceMotionSkill.load(out / "skill.npz")
    deeper = copy.deepcopy(s)
    deeper.obstacles = [ObstacleConfig(center=[0.28, 0.24, 0.24], radius=0.04)]
    with pytest.raises(
        SceneCheckError,
        match=r"obstacles\[0\]: keeping the ur5 wrist_1_link .* needs "
        r"the drawing moved by .* mm on average",
    ):
        pipeline.reproduce(deeper, skill)


def test_a_ball_on_a_table_top_drawing_gets_a_local_detour(tmp_path):
    s = load_scenario(CASES / "table_ball.yaml")
    m = pipeline.run(s, tmp_path / "run")
    assert m["status"] == "ok", m["failures"]
    assert m["clearance_by_nodes_m"][0] < 0.0 <= s.d_min_m <= m["clearance_by_nodes_m"][-1]
    assert m["shape_preservation_m"] < 0.002
    assert m["min_obstacle_distance_m"] >= s.d_min_m
    assert m["force_tracking_rmse_N"] < 1.0 and m["contact_fraction"] >= 0.99


def test_obstacles_present_while_teaching_are_never_touched(tmp_path):
    """The teacher steers around the sphere on its path (paper Fig. 8b): no robot or tool
    contact with it in the demonstration, which passes its own checks."""
    s = load_scenario(CASES / "obstacle_on_path.yaml")
    s.demonstration.duration_s = 15.0
    s.sensing.profile, s.control.period_s = "ideal", 0.002  # the teacher is tested, not sensing
    ((demo, events),) = pipeline.record_demonstrations(s)
    assert [e for e in events if e.target.startswith("obstacles")] == []
    failures, _ = pipeline.check_demonstrations(s, [(demo, events)])
    assert failures == [], failures
    from fmil_drake.world.scene_checks import sweep_path

    close = sweep_path(
        SceneProbe(s.cell()), demo.t, demo.q, {"surface": -np.inf, "obstacles": 0.0}
    )
    assert not close, close


def test_a_box_and_a_cylinder_are_cleared(near_wrist):
    """Other shapes: the refinement plans around their spherical envelopes; the exact
    distances to the true shapes keep d_min along the planned path."""
    s, _, out = near_wrist
    from fmil_drake.diagrams.reproduction import build_reproduction_diagram
    from fmil_drake.learning import ForceMotionSkill
    from fmil_drake.run.preflight import check_reproduction_plan

    skill = ForceMotionSkill.load(out / "skill.npz")
    shapes = copy.deepcopy(s)
    # Each within 31 mm of the learned path's arm (on its spherical envelope), off its ends.
    shapes.obstacles = [
        ObstacleConfig(
            box=BoxObstacleConfig(
                center=[0.43, 0.217, 0.574], size=[0.04, 0.03, 0.03], rpy_deg=[0.0, 0.0, 30.0]
            )
        ),
        ObstacleConfig(
            cylinder=CylinderObstacleConfig(
                center=[0.43, 0.104, 0.278], radius=0.015, length=0.05, axis=[1.0, 0.0, 0.0]
            )
        ),
    ]
    rd = build_reproduction_diagram(shapes, skill)
    g = rd.generator.generated
    assert g.avoidance_history[0].metric < shapes.d_min_m <= g.avoidance_history[-1].metric
    check_reproduction_plan(shapes, rd)  # exact distances: raises if d_min is not kept


def test_random_layouts_keep_d_min_or_say_why(near_wrist):
    """Fig. 7 on the packaged layout generator: 20 seeded layouts of 1-2 spheres near the
    drawing (paper rules (1)-(4)).  Each refined plan keeps d_min by Drake's exact distances
    along its joint path (every 10 ms), or is refused with a reason naming an obstacle."""
    from fmil_drake.diagrams.reproduction import _on_surface, assumed_board, generation_kwargs
    from fmil_drake.learning import ForceMotionSkill, ObstacleAvoidanceError
    from fmil_drake.trials.layouts import LayoutSite, random_layout
    from fmil_drake.world.scene import make_plant_model
    from fmil_drake.world.scene_checks import check_path
    from fmil_drake.world.trajectory import tip_path_to_joint_trajectory

    s, _, out = near_wrist
    skill = ForceMotionSkill.load(out / "skill.npz")
    model = make_plant_model(s.cell())
    tip = model.GetFrameByName("tool_tip")
    c, n = assumed_board(s)
    site = LayoutSite(s)
    rng = np.random.default_rng(0)
    ok, refused = 0, []
    for _ in range(20):
        trial = copy.deepcopy(s)
        trial.obstacles = random_layout(trial, rng, count=(1, 2), radius=(0.03, 0.05), site=site)
        try:
            g = skill.generate(skill.duration, **generation_kwargs(trial, skill))
        except ObstacleAvoidanceError as e:
            assert "obstacles[" in str(e), str(e)
            refused.append(str(e))
            continue
        k = slice(None, None, 10)
        p, v, a = _on_surface(
            {
                "position": g.position[k],
                "velocity": g.velocity[k],
                "acceleration": g.acceleration[k],
            },
            c,
            n,
        )
        traj = tip_path_to_joint_trajectory(model, tip, g.t[k], p, v, a, n, s.robot.q0)
        found = check_path(
            SceneProbe(trial.cell()),
            traj.t,
            traj.q,
            what="along the plan",
            d_min=s.d_min_m,
            surface_clearance=0.0,
            stride_s=0.05,
        )
        assert [f for f in found if f.check == "obstacle_clearance"] == [], found
        ok += 1
    assert ok >= 12, refused


def test_the_clearance_gradient_is_the_derivative(scenario):
    """The refinement's Gauss-Newton pushes use ArmClearance's analytic gradient of the
    clearance with respect to the tip (in the surface's plane): it matches central
    differences through the model's own joint-path solve."""
    s = copy.deepcopy(scenario)
    s.obstacles = [ObstacleConfig(center=[0.35, 0.05, 0.40], radius=0.05)]
    arm = arm_clearance_for(s.cell())
    path = tip_line(s, 40)
    d, u, g = arm.clearance_gradient(path)
    h, rows = 1e-6, np.arange(len(path))
    fd = np.column_stack(
        [
            (
                arm.clearance(path + h * e, warm_rows=rows)[0]
                - arm.clearance(path - h * e, warm_rows=rows)[0]
            )
            / (2 * h)
            for e in np.eye(3)
        ]
    )
    P = np.eye(3) - np.outer(s.board_normal, s.board_normal)
    np.testing.assert_allclose(g @ P, fd @ P, atol=1e-6)
    assert np.abs(fd @ P).max() > 0.3


def test_cached_and_bounded_clearance_match_the_plain_evaluation(scenario):
    """Issue 13's shortcuts change no result: the joint path from scratch (every sample at
    once) is the sequential path IK's; a path moved in part, solved only where it moved, reads
    as on a fresh model; the bounded minimum (min_clearance) and the gradient below a need are
    those of the full evaluation."""
    from fmil_drake.world.trajectory import tip_path_to_joint_trajectory

    s = copy.deepcopy(scenario)
    s.obstacles = [ObstacleConfig(center=[0.35, 0.05, 0.40], radius=0.05)]
    arm = arm_clearance_for(s.cell())
    path = tip_line(s, 120)
    d0, _ = arm.clearance(path)
    p = arm._project(path)
    zeros = np.zeros_like(p)
    seq = tip_path_to_joint_trajectory(
        arm.model,
        arm.tip,
        np.arange(len(p)) * 1e-9,
        p,
        zeros,
        zeros,
        arm.normal,
        arm.q_start,
        kinematics=arm.kin,
    )
    np.testing.assert_allclose(arm.joint_path(path), seq.q, atol=1e-8)
    bump = 0.01 * np.exp(-0.5 * ((np.arange(len(path)) - 60) / 8.0) ** 2)
    moved = path + np.outer(np.where(bump > 1e-9, bump, 0.0), [0.0, 1.0, 0.0])
    fresh = arm_clearance_for(s.cell()).clearance(moved)[0]
    rows = np.flatnonzero(np.abs(moved - path).max(axis=1) > 0)
    assert 0 < len(rows) < len(path)
    assert arm.min_clearance(moved[rows], warm_rows=rows) == pytest.approx(
        fresh[rows].min(), abs=1e-9
    )
    need = float(np.percentile(d0, 30))
    d_b, _, g_b = arm.clearance_gradient(moved, below=need)
    d_full, _, g_full = arm_clearance_for(s.cell()).clearance_gradient(moved)
    low = d_full < need
    assert low.any() and np.all(d_b[~low] >= need - 1e-12)
    np.testing.assert_allclose(d_b[low], d_full[low], atol=1e-9)
    np.testing.assert_allclose(g_b[low], g_full[low], atol=1e-7)
    np.testing.assert_allclose(arm.clearance(moved)[0], fresh, atol=1e-9)
