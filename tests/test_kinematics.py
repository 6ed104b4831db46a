"""The UR5 model's kinematics agree with Universal Robots' published DH table; the start
posture is found by inverse kinematics where ``robot.q0`` does not clear the scene.

The reference forward kinematics below is computed independently of the URDF: straight from the
DH table, T_i = Rz(q_i) Tz(d_i) Tx(a_i) Rx(alpha_i).  The constant base transform between the
model's world frame and DH frame 0 is the identity (base_link *is* DH frame 0).
"""

from pathlib import Path

import numpy as np
import pytest
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import MultibodyPlant

from fmil_drake.io.scenario import load_scenario
from fmil_drake.paths import MODELS_PACKAGE, models_dir

DH_D = [0.089159, 0.0, 0.0, 0.10915, 0.09465, 0.0823]
DH_A = [0.0, -0.425, -0.39225, 0.0, 0.0, 0.0]
DH_ALPHA = [np.pi / 2, 0.0, 0.0, np.pi / 2, -np.pi / 2, 0.0]


def dh_transform(q, d, a, alpha):
    cq, sq, ca, sa = np.cos(q), np.sin(q), np.cos(alpha), np.sin(alpha)
    return np.array(
        [
            [cq, -sq * ca, sq * sa, a * cq],
            [sq, cq * ca, -cq * sa, a * sq],
            [0.0, sa, ca, d],
            [0.0, 0.0, 0.0, 1.0],
        ]
    )


def dh_frames(q):
    """World poses of DH frames 1..6."""
    T = np.eye(4)
    out = []
    for i in range(6):
        T = T @ dh_transform(q[i], DH_D[i], DH_A[i], DH_ALPHA[i])
        out.append(T.copy())
    return out


def ur5_alone():
    plant = MultibodyPlant(0.0)
    parser = Parser(plant)
    parser.package_map().Add(MODELS_PACKAGE, str(models_dir()))
    (ur5,) = parser.AddModels(url=f"package://{MODELS_PACKAGE}/ur5/ur5.urdf")
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("base_link", ur5))
    plant.Finalize()
    return plant


def test_flange_matches_dh_forward_kinematics():
    plant = ur5_alone()
    ctx = plant.CreateDefaultContext()
    tool0 = plant.GetFrameByName("tool0")
    rng = np.random.default_rng(0)
    for _ in range(50):
        q = rng.uniform(-np.pi, np.pi, 6)
        plant.SetPositions(ctx, q)
        X = plant.CalcRelativeTransform(ctx, plant.world_frame(), tool0)
        T = dh_frames(q)[-1]
        np.testing.assert_allclose(X.translation(), T[:3, 3], atol=1e-9, rtol=0)
        np.testing.assert_allclose(X.rotation().matrix(), T[:3, :3], atol=1e-9, rtol=0)


def test_zero_configuration_is_ur_stretched_pose():
    """At q = 0 the UR5 lies stretched along -x: flange at (a2 + a3, -(d4 + d6), d1 - d5)."""
    plant = ur5_alone()
    ctx = plant.CreateDefaultContext()
    X = plant.CalcRelativeTransform(ctx, plant.world_frame(), plant.GetFrameByName("tool0"))
    np.testing.assert_allclose(X.translation(), [-0.81725, -0.19145, -0.005491], atol=1e-12)


def test_pen_tip_is_on_tool_axis(scenario):
    from pydrake.systems.framework import DiagramBuilder

    from fmil_drake.world.scene import add_scene

    h = add_scene(DiagramBuilder(), scenario.cell())
    ctx = h.plant.CreateDefaultContext()
    X = h.plant.CalcRelativeTransform(ctx, h.tool0, h.pen_tip)
    np.testing.assert_allclose(X.translation(), [0, 0, 0.12], atol=1e-12)
    np.testing.assert_allclose(X.rotation().matrix(), np.eye(3), atol=1e-12)


# -- the start posture (fmil_drake.world.posture, issue 24) ------------------------------------
CASES = Path(__file__).parent / "scenarios"


def _start_distances(s, q):
    """Drake's exact signed distances (m) of the robot/tool to each obstacle at ``q``."""
    from fmil_drake.world.scene_checks import SceneProbe

    out: dict[str, float] = {}
    for _, _, target, d in SceneProbe(s.cell()).pairs(q, 0.5):
        if target != "surface":
            out[target] = min(out.get(target, np.inf), d)
    return out


def test_the_start_posture_clears_an_obstacle_that_robot_q0s_does_not():
    """A table drawing with a ball beside the forearm of robot.q0's start pose was refused
    (issue 24: the forearm 8.5 mm from it, 65 mm needed); the other wrist branch clears it,
    and the scenario passes the pre-flight.  Would catch: no search (the hint kept), a search
    without the distance constraints or the sphere covers' check (a posture still inside the
    band), or callers that still solve from ``robot.q0``."""
    from fmil_drake.run.preflight import check_scenario
    from fmil_drake.world.kinematics import solve_tip_ik
    from fmil_drake.world.posture import find_start_posture
    from fmil_drake.world.scene import make_plant_model

    s = load_scenario(CASES / "table_obstacle_near_forearm.yaml")
    p = find_start_posture(s.teaching_slice())
    assert p.found and p.clear and p.tried >= 2
    assert p.hint_closest.body == "ur5 forearm_link" and p.hint_closest.distance < 0.02
    need = s.d_min_m + s.reproduction.clearance_margin_m
    model = make_plant_model(s.cell())
    tip = model.GetFrameByName("tool_tip")
    q_hint = solve_tip_ik(model, tip, p.start, s.board_normal, s.robot.q0)
    q = solve_tip_ik(model, tip, p.start, s.board_normal, p.q)
    np.testing.assert_allclose(q, p.q, atol=1e-5)  # a start pose itself
    assert _start_distances(s, q_hint)["obstacles[0]"] < need
    assert _start_distances(s, q)["obstacles[0]"] >= need
    check_scenario(s)


def test_a_start_no_posture_clears_is_refused_naming_the_link(tmp_path, capsys):
    """A ball beside the wrist, where every posture with the pen on the drawing's start puts
    it: refused before simulating, exit 2, one line naming the link and the obstacle and that
    no posture clears it.  Would catch: a search that reports a posture it did not measure,
    or a refusal that exits 1 or names no link."""
    import yaml

    from fmil_drake.app.cli import main

    data = yaml.safe_load((CASES / "table_obstacle_near_forearm.yaml").read_text())
    data["obstacles"] = [{"center": [0.548, 0.10, 0.30], "radius": 0.03}]
    data["demonstration"]["obstacles"] = "absent"
    path = tmp_path / "wrist_ball.yaml"
    path.write_text(yaml.safe_dump(data))
    out = tmp_path / "out"
    assert main(["run", str(path), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0, err
    for words in (
        "obstacles[0]:",
        "no posture of the arm clears it",
        "ur5 wrist_1_link",
        "from obstacles[0]",
        "postures the inverse kinematics finds",
    ):
        assert words in err, err
    assert not out.exists()


def test_a_surface_no_posture_clears_names_the_link():
    """The table's edge through the shoulder (pan-invariant): every posture cuts it, and the
    search says which link, by how much.  Would catch: a 'found' posture that is not clear."""
    from fmil_drake.world.posture import find_start_posture

    p = find_start_posture(load_scenario(CASES / "board_cuts_shoulder.yaml").teaching_slice())
    assert not p.clear and not p.found and p.tried >= 2
    assert (p.closest.body, p.closest.target) == ("ur5 shoulder_link", "the work surface")
    assert p.closest.distance == pytest.approx(-0.007, abs=5e-4)


@pytest.mark.parametrize("name", ["default", "cleaning", "plugging"])
def test_a_packaged_scenarios_start_posture_is_its_robot_q0(name):
    """Where robot.q0 clears everything it is the start posture, unchanged (the packaged
    scenarios' figures stay).  Would catch: a search that replaces a working hint."""
    from fmil_drake.world.posture import find_start_posture, start_posture

    s = load_scenario(name)
    p = find_start_posture(s.teaching_slice())
    assert p.clear and not p.found
    assert start_posture(s.teaching_slice()).tolist() == list(s.robot.q0)


def test_a_null_robot_q0_loads_and_the_posture_is_found(tmp_path):
    """``robot: {q0: null}``: no hint; the posture is found clear of the ball and the table.
    Would catch: a null q0 refused on load, or a caller that reads it unchecked."""
    import yaml

    from fmil_drake.world.posture import find_start_posture

    data = yaml.safe_load((CASES / "table_obstacle_near_forearm.yaml").read_text())
    data["robot"] = {"q0": None}
    path = tmp_path / "no_hint.yaml"
    path.write_text(yaml.safe_dump(data))
    s = load_scenario(path)
    assert s.robot.q0 is None
    p = find_start_posture(s.teaching_slice())
    assert p.found and p.clear and p.closest.margin >= 0.0


def _wall_trapezoid_with_a_sphere(obstacles: str):
    """drawing_battery's trial 4 (issue 24): a Trapezoid on a wall turned 8 deg, a sphere
    beside the path that appears only for the reproduction, the posture found by IK."""
    from fmil_drake.io.scenario import scenario_from_dict
    from fmil_drake.io.typed_yaml import to_dict

    data = to_dict(load_scenario("default"))
    data["robot"]["q0"] = None
    data["board"]["center"] = [0.4678, 0.02, 0.4569]
    data["board"]["normal"] = [-0.9907, 0.1357, 0.0]
    data["demonstration"].update(
        shape="Trapezoid", duration_s=5.443824715757826, n_demos=1, obstacles=obstacles
    )
    data["force"]["goal_N"] = 4.14041100844458
    data["obstacles"] = [{"center": [0.4484, -0.0435, 0.5657], "radius": 0.0366}]
    return scenario_from_dict(data)


def test_the_reproduction_keeps_the_taught_posture_where_it_clears_the_new_obstacle():
    """A sphere that appears only for the reproduction: the skill was taught from the posture
    found without it, which clears the sphere too, so the reproduction starts from it.  The
    search with the sphere took another branch (the upper arm 7.7 mm from the wall at the
    start, 24 mm into it along the planned reproduction: trial 4 refused).  Would catch: a
    reproduction posture searched again with the obstacles, or the taught path measured
    against obstacles the reproduction steers around."""
    from fmil_drake.io.scenario import teaching_scenario
    from fmil_drake.world.posture import find_start_posture

    s = _wall_trapezoid_with_a_sphere("absent")
    taught = find_start_posture(teaching_scenario(s).teaching_slice())
    p = find_start_posture(s.teaching_slice())
    assert p.clear and taught.clear
    np.testing.assert_allclose(p.q, taught.q)
    assert p.closest.body == "pen holder"  # no arm link nearest the wall at the start
    assert p.closest.distance > 0.012


def test_a_robot_q0_whose_path_cuts_the_surface_is_searched_past():
    """The default robot.q0 on a low table clears the start, but along a 6 s GShape the upper
    arm cut the table by 21 mm (refused, "robot.q0 chooses the arm's posture"); the search
    finds a posture whose path clears.  Would catch: the hint kept on its start alone."""
    from fmil_drake.io.scenario import scenario_from_dict
    from fmil_drake.io.typed_yaml import to_dict
    from fmil_drake.world.posture import find_start_posture

    data = to_dict(load_scenario("default"))
    data["board"]["center"] = [0.45, 0.1, 0.05]
    data["board"]["normal"] = [0.0, 0.0, 1.0]
    data["demonstration"].update(shape="GShape", duration_s=6.0, n_demos=1)
    data["obstacles"] = []
    s = scenario_from_dict(data)
    p = find_start_posture(s.teaching_slice())
    assert p.found and p.clear and p.path_margin == 0.0
    assert p.hint_closest is not None  # the hint's start itself cleared


def test_a_posture_whose_joints_couple_into_a_light_mode_loses_to_an_equally_clear_one():
    """plugging_battery's trial 9 (a 54 deg panel): the posture nearest the hint couples the
    elbow and wrist 1 so that one mode of the arm has 31 % of the inertia the controller's
    per-joint gains are sized on; the wrist rang at its torque limits for 26 % of the steps
    and pushed 88 N at an 18.7 N push.  An equally clear posture (the arm 5 cm off the panel
    along the path) keeps 37 % and seats the plug at 20 N.  Would catch: the ranking by
    clearance and nearness to the hint alone."""
    from fmil_drake.io.scenario import scenario_from_dict
    from fmil_drake.io.typed_yaml import to_dict
    from fmil_drake.world.posture import MIN_MODE_SHARE, _Search, find_start_posture

    data = to_dict(load_scenario("plugging"))
    data["robot"]["q0"] = None
    data["obstacles"] = []
    data["board"]["center"] = [0.4391, 0.1148, 0.2982]
    data["board"]["normal"] = [-0.806, 0.0995, 0.5835]
    data["demonstration"].update(duration_s=7.572689197811017, n_demos=1)
    data["force"]["goal_N"] = 18.69306227419939
    data["plugging"].update(
        reproduction_socket_offset_m=[-0.010774564070967774, 0.023748692860987443],
        reproduction_socket_rotation_deg=-6.775902016446748,
        socket_position_error_m=[-0.0006317338264030723, 0.0014480801430610088],
        socket_rotation_error_deg=-2.8500005603480814,
        socket_tilt_error_deg=-2.4996646117420074,
    )
    teaching = scenario_from_dict(data).teaching_slice()
    p = find_start_posture(teaching)
    assert p.found and p.clear and p.path_margin == 0.0
    assert _Search(teaching)._mode_share(p.q) >= MIN_MODE_SHARE
