"""Free-space joint tracking with the RBFNN controllers (paper Fig. 6 a, c, d).

:func:`free_space_circle` makes a smooth joint trajectory (a small circle drawn in the air in
front of the board, pen perpendicular, through :func:`fmil_drake.world.trajectory.
tip_path_to_joint_trajectory`), and :func:`simulate_tracking` runs one controller on the real
scene (plant, board, obstacles) along it and returns the logs.  Used by the tests, the
benchmark and the adaptive-vs-conventional comparison.
"""
from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import LogVectorOutput, TrajectorySource

from ..io.scenario import Scenario
from ..world.scene import add_scene, make_plant_model
from ..systems.rbfnn_controller import AdaptiveRBFNNController, RBFNNConfig
from ..world.trajectory import JointTrajectory, circle_path, tip_path_to_joint_trajectory


def free_space_circle(scenario: Scenario, standoff_m: float = 0.02, radius_m: float = 0.03,
                      period_s: float = 2.5, duration_s: float = 6.0, ramp_s: float = 1.0
                      ) -> JointTrajectory:
    """Joint trajectory drawing a circle ``standoff_m`` in front of the board centre."""
    n = scenario.board_normal
    centre = np.asarray(scenario.board.center, float) + standoff_m * n
    dt = scenario.simulation.time_step
    t, p, pd, pdd = circle_path(centre, n, radius_m, period_s, duration_s, dt, ramp_s)
    model = make_plant_model(scenario)
    return tip_path_to_joint_trajectory(model, model.GetFrameByName("tool_tip"), t, p, pd, pdd,
                                        n, scenario.robot.q0)


@dataclass
class TrackingResult:
    t: np.ndarray
    q: np.ndarray           # (T, n) measured
    v: np.ndarray
    q_desired: np.ndarray   # (T, n)
    torque: np.ndarray      # (T, n) torque the plant applied
    weights: np.ndarray     # (T, n * m)
    wall_time_s: float
    #: (T, n): what the network itself commanded, W_k^T phi(A) with the weights then.
    network_torque: np.ndarray | None = None

    @property
    def error(self) -> np.ndarray:
        return self.q_desired - self.q

    def max_error_after(self, t_skip: float = 1.0) -> float:
        return float(np.abs(self.error[self.t >= t_skip]).max())


def simulate_tracking(scenario: Scenario, trajectory: JointTrajectory,
                      controller_cls=AdaptiveRBFNNController,
                      config: RBFNNConfig | None = None) -> TrackingResult:
    """Simulate ``controller_cls`` tracking ``trajectory`` on the scene, from rest on it, at
    the scenario's control period (gains derived from it where ``config`` leaves them null,
    the switching thresholds W_bar too, as in a reproduction: ``ideal_weight_bound``)."""
    from dataclasses import replace
    from .reproduction import start_pose_gains
    from ..systems.rbfnn_controller import ideal_weight_bound
    builder = DiagramBuilder()
    scene = add_scene(builder, scenario)
    plant = scene.plant
    dt = scenario.simulation.time_step
    period = scenario.control_period_s
    model = make_plant_model(scenario)
    gains = start_pose_gains(model, trajectory.q[0], config or scenario.rbfnn_config, period)
    if gains.w_bar is None:
        gains = replace(gains, w_bar=ideal_weight_bound(model, trajectory.samples(), gains))
    ctrl = builder.AddNamedSystem("rbfnn", controller_cls(trajectory.samples(), gains, period))
    source = builder.AddNamedSystem("desired",
                                    TrajectorySource(trajectory.as_piecewise_polynomial()))
    state = plant.get_state_output_port(scene.ur5)
    builder.Connect(state, ctrl.state_input)
    builder.Connect(source.get_output_port(), ctrl.desired_input)
    builder.Connect(ctrl.torque_output, plant.get_actuation_input_port(scene.ur5))
    # The torque the plant applied (its net actuation), not a re-evaluation of the command.
    logs = [LogVectorOutput(port, builder, dt) for port in
            (state, source.get_output_port(), plant.get_net_actuation_output_port(scene.ur5),
             ctrl.weights_output)]
    diagram = builder.Build()
    sim = Simulator(diagram)
    root = sim.get_mutable_context()
    plant_ctx = plant.GetMyMutableContextFromRoot(root)
    plant.SetPositions(plant_ctx, scene.ur5, trajectory.q[0])
    plant.SetVelocities(plant_ctx, scene.ur5, trajectory.qd[0])
    sim.Initialize()
    start = time.perf_counter()
    sim.AdvanceTo(trajectory.t[-1])
    wall = time.perf_counter() - start
    x, d, tau, w = (log.FindLog(root) for log in logs)
    n = trajectory.num_joints
    q, desired, weights = x.data()[:n].T, d.data().T, w.data().T
    phi = ctrl.network.phi_batch(np.hstack([q, desired[:, n:]]))
    network = np.einsum("tkm,tm->tk", weights.reshape(len(q), n, -1), phi)
    return TrackingResult(t=x.sample_times(), q=q, v=x.data()[n:].T,
                          q_desired=desired[:, :n], torque=tau.data().T, weights=weights,
                          wall_time_s=wall, network_torque=network)
