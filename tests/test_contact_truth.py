"""Ground truth of the pen contact: the after-the-fact form equals the per-step ContactResults
one."""

from conftest import hold_arm

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import LogVectorOutput
from pydrake.trajectories import PiecewisePolynomial

from fmil_drake.io.scenario import default_scenario
from fmil_drake.systems.contact_truth import (
    PenContactTruth,
    PenTipSphere,
    pen_contact_truth_from_log,
)
from fmil_drake.world.kinematics import solve_tip_ik
from fmil_drake.world.scene import add_scene, make_plant_model
from fmil_drake.world.trajectory import ChainKinematics


@pytest.fixture(scope="module")
def sliding_press():
    """The pen comes down onto the board, presses and slides 3 cm, then lifts off."""
    scenario = default_scenario()
    builder = DiagramBuilder()
    scene = add_scene(builder, scenario.cell())
    plant = scene.plant
    model = make_plant_model(scenario.cell())
    tip = model.GetFrameByName("tool_tip")
    c, n = np.asarray(scenario.board.center, float), scenario.board_normal
    side = np.cross(n, [0.0, 0.0, 1.0])
    side /= np.linalg.norm(side)
    q_up = solve_tip_ik(model, tip, c + 0.002 * n, n, scenario.robot.q0)
    q_in = solve_tip_ik(model, tip, c - 0.0004 * n, n, q_up)
    q_slid = solve_tip_ik(model, tip, c - 0.0004 * n + 0.03 * side, n, q_in)
    q_off = solve_tip_ik(model, tip, c + 0.003 * n + 0.03 * side, n, q_slid)
    knots = np.column_stack([q_up, q_in, q_in, q_slid, q_off])
    q_traj = PiecewisePolynomial.CubicShapePreserving(
        [0.0, 0.3, 0.5, 1.1, 1.4], knots, zero_end_point_derivatives=True
    )
    hold_arm(builder, scene, model, q_traj, scenario.baseline.kp, damping_ratio=0.7)
    state = plant.get_state_output_port(scene.ur5)
    truth = builder.AddSystem(
        PenContactTruth(plant, scene.pen_tip.body().index(), scene.board_surface.body().index(), n)
    )
    builder.Connect(plant.get_contact_results_output_port(), truth.contact_results_input)
    dt = scenario.simulation.time_step
    logs = {
        "state": LogVectorOutput(state, builder, dt),
        "truth": LogVectorOutput(truth.truth_output, builder, dt),
        "contact_forces": LogVectorOutput(
            plant.get_generalized_contact_forces_output_port(scene.ur5), builder, dt
        ),
    }
    sim = Simulator(builder.Build())
    plant.SetPositions(
        plant.GetMyMutableContextFromRoot(sim.get_mutable_context()), scene.ur5, q_up
    )
    sim.Initialize()
    sim.AdvanceTo(1.5)
    data = {k: v.FindLog(sim.get_context()).data().T for k, v in logs.items()}
    sphere = PenTipSphere.from_scene(plant, scene.scene_graph, scene.pen_tip)
    return data, ChainKinematics.from_plant(model, tip), sphere, c, n


def test_tip_sphere_read_from_the_model(sliding_press):
    sphere = sliding_press[2]
    assert sphere.radius == pytest.approx(0.002)
    np.testing.assert_allclose(sphere.centre_in_tip, [0.0, 0.0, -0.002], atol=1e-12)


def test_offline_truth_equals_contact_results(sliding_press):
    data, kin, sphere, c, n = sliding_press
    per_step = data["truth"]
    offline = pen_contact_truth_from_log(
        kin, data["state"][:, :6], data["contact_forces"], sphere, c, n
    )
    touching = per_step[:, 5] > 0.5
    assert touching.mean() > 0.5 and (~touching).sum() > 100  # both phases present
    assert per_step[touching, 3].max() > 2.0  # a real press
    # Sampled contact outputs at t_k come from the step t_{k-1} -> t_k, whose contact problem
    # was posed at q_{k-1}: pen_contact_truth_from_log pairs them so.
    np.testing.assert_allclose(offline[:, :4], per_step[:, :4], atol=1e-9)  # 4e-15 seen
    np.testing.assert_allclose(offline[:, 4], per_step[:, 4], atol=1e-12)
    np.testing.assert_array_equal(offline[:, 5], per_step[:, 5])
