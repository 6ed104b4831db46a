"""The foundation's main job: move from the start pose to the board and press the pen.

A baseline built from Drake's own parts: ``JointStiffnessController`` (with gravity
compensation) tracks a joint trajectory from ``robot.q0`` to an approach pose and onto the board,
and a tip-force feed-forward ``J^T F`` (:class:`TipForceFeedforward`) presses with the scenario's
force.  The stiffness set-point on the board is placed at the expected equilibrium penetration
``F / k`` with the contact stiffness the robot knows (:func:`assumed_stiffness`: the press
test's, else the force layer's prior; never the simulator's material), so in steady state the
spring adds no force and the contact force equals the commanded one as far as ``k`` is right:
a wrong ``k`` shows as a force error, as it would on a real robot.  The paper's pipeline
(observer, skill, RBFNN controller) replaces this in the reproduction diagram; this stays as
the position-control baseline.  Its job (checks, verdict,
run folder: ``fmil-drake press``) is :mod:`fmil_drake.run.baseline`.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from pydrake.systems.analysis import Simulator
from pydrake.systems.controllers import JointStiffnessController
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.primitives import Adder, LogVectorOutput, TrajectorySource, VectorLogSink
from pydrake.trajectories import PiecewisePolynomial

from ..io.scenario import Scenario
from ..systems.contact_truth import PenContactTruth
from ..systems.tip_force_feedforward import TipForceFeedforward
from ..world.kinematics import solve_tip_ik
from ..world.posture import find_start_posture, start_posture
from ..world.scene import SceneHandles, add_scene, make_plant_model


@dataclass
class PressDiagram:
    diagram: Diagram
    scene: SceneHandles
    state_log: VectorLogSink
    truth_log: VectorLogSink
    command_log: VectorLogSink
    #: Time at which the set-point reaches the board, and the end of the press.
    touch_time: float
    end_time: float
    q_press: np.ndarray
    commanded_force: float
    #: Where the arm rests before the press (the set-point's first knot).
    q_rest: np.ndarray | None = None


def assumed_stiffness(scenario: Scenario) -> float:
    """The contact stiffness (N/m) the baseline places its set-point with: the identified
    model's press test where the sensing profile identifies one (as the force layer uses),
    else the force layer's prior ``nominal_stiffness_N_per_m``."""
    from .plan import assumed_contact_stiffness

    cfg = scenario.force_layer_config
    k = assumed_contact_stiffness(scenario, cfg)
    return float(cfg.nominal_stiffness_N_per_m if k is None else k)


def press_rest_posture(scenario: Scenario, q_approach: np.ndarray) -> np.ndarray:
    """Where the press starts: ``robot.q0`` where that is the scenario's start posture (as
    given), else the approach pose itself (the posture found for it,
    :mod:`fmil_drake.world.posture`, is on the board: no rest pose to come from)."""
    if scenario.robot.q0 is not None and not find_start_posture(scenario.teaching_slice()).found:
        return np.asarray(scenario.robot.q0, float)
    return np.asarray(q_approach, float)


def press_plan(
    scenario: Scenario, scene: SceneHandles, model
) -> tuple[PiecewisePolynomial, PiecewisePolynomial, np.ndarray]:
    """Joint set-point trajectory q(t), pressing-force profile f(t), and the press pose."""
    cfg = scenario.baseline
    n = scene.board_normal
    c = np.asarray(scenario.board.center, float)
    tip = model.GetFrameByName("tool_tip")
    q_approach = solve_tip_ik(
        model, tip, c + cfg.approach_standoff_m * n, n, start_posture(scenario.teaching_slice())
    )
    q0 = press_rest_posture(scenario, q_approach)
    depth = scenario.force.goal_N / assumed_stiffness(scenario)
    q_press = solve_tip_ik(model, tip, c - depth * n, n, q_approach)
    t_a = cfg.approach_time_s
    t_t = t_a + cfg.touch_time_s
    t_r = t_t + cfg.ramp_time_s
    t_end = t_r + cfg.hold_time_s
    knots = np.column_stack([q0, q_approach, q_press, q_press])
    # Rest-to-rest cubic segments: zero velocity at every knot.
    q_traj = PiecewisePolynomial.CubicHermite([0.0, t_a, t_t, t_end], knots, np.zeros_like(knots))
    F = scenario.force.goal_N
    force = PiecewisePolynomial.FirstOrderHold(
        [0.0, t_t, t_r, t_end], np.array([[0.0, 0.0, F, F]])
    )
    return q_traj, force, q_press


def build_press_diagram(scenario: Scenario) -> PressDiagram:
    """Plant + scene, JointStiffnessController, tip-force feed-forward, truth and loggers."""
    builder = DiagramBuilder()
    scene = add_scene(builder, scenario.cell())
    plant = scene.plant
    model = make_plant_model(scenario.cell())
    q_traj, force_traj, q_press = press_plan(scenario, scene, model)
    cfg = scenario.baseline
    kp = np.asarray(cfg.kp, float)
    ctx = model.CreateDefaultContext()
    model.SetPositions(ctx, q_press)
    kd = 2.0 * cfg.damping_ratio * np.sqrt(kp * np.diag(model.CalcMassMatrix(ctx)))

    stiffness = builder.AddNamedSystem("joint_stiffness", JointStiffnessController(model, kp, kd))
    # Output [q; qdot] of the cubic set-point: the controller's desired state.
    setpoint = builder.AddNamedSystem(
        "setpoint", TrajectorySource(q_traj, output_derivative_order=1)
    )
    force_cmd = builder.AddNamedSystem("pressing_force", TrajectorySource(force_traj))
    ff = builder.AddNamedSystem(
        "force_feedforward",
        TipForceFeedforward(model, model.GetFrameByName("tool_tip"), scene.board_normal),
    )
    total = builder.AddNamedSystem("torque_sum", Adder(2, model.num_actuators()))
    state = plant.get_state_output_port(scene.ur5)
    builder.Connect(state, stiffness.get_input_port_estimated_state())
    builder.Connect(setpoint.get_output_port(), stiffness.get_input_port_desired_state())
    builder.Connect(state, ff.state_input)
    builder.Connect(force_cmd.get_output_port(), ff.force_input)
    builder.Connect(stiffness.get_output_port_actuation(), total.get_input_port(0))
    builder.Connect(ff.torque_output, total.get_input_port(1))
    builder.Connect(total.get_output_port(), plant.get_actuation_input_port(scene.ur5))

    truth = builder.AddNamedSystem(
        "contact_truth",
        PenContactTruth(
            plant,
            scene.pen_tip.body().index(),
            scene.board_surface.body().index(),
            scene.board_normal,
        ),
    )
    builder.Connect(plant.get_contact_results_output_port(), truth.contact_results_input)
    dt = scenario.simulation.time_step
    state_log = LogVectorOutput(state, builder, dt)
    truth_log = LogVectorOutput(truth.truth_output, builder, dt)
    command_log = LogVectorOutput(force_cmd.get_output_port(), builder, dt)
    diagram = builder.Build()
    diagram.set_name("press")
    return PressDiagram(
        diagram,
        scene,
        state_log,
        truth_log,
        command_log,
        touch_time=cfg.approach_time_s + cfg.touch_time_s,
        end_time=q_traj.end_time(),
        q_press=q_press,
        commanded_force=scenario.force.goal_N,
        q_rest=np.asarray(q_traj.value(0.0), float).ravel(),
    )


@dataclass
class PressResult:
    t: np.ndarray
    state: np.ndarray  # (T, 12)
    truth: np.ndarray  # (T, 6), fields of PenContactTruth
    commanded: np.ndarray  # (T,)
    wall_time_s: float
    sim_time_s: float
    touch_time: float
    commanded_force: float

    @property
    def realtime_factor(self) -> float:
        return self.sim_time_s / self.wall_time_s


def simulate_press(scenario: Scenario, end_time: float | None = None) -> PressResult:
    """Build and simulate the baseline press; returns the logs."""
    d = build_press_diagram(scenario)
    sim = Simulator(d.diagram)
    plant_ctx = d.scene.plant.GetMyMutableContextFromRoot(sim.get_mutable_context())
    d.scene.plant.SetPositions(plant_ctx, d.scene.ur5, d.q_rest)
    sim.Initialize()
    t_end = d.end_time if end_time is None else end_time
    start = time.perf_counter()
    sim.AdvanceTo(t_end)
    wall = time.perf_counter() - start
    root = sim.get_context()
    logs = [x.FindLog(root) for x in (d.state_log, d.truth_log, d.command_log)]
    return PressResult(
        t=logs[0].sample_times(),
        state=logs[0].data().T,
        truth=logs[1].data().T,
        commanded=logs[2].data()[0],
        wall_time_s=wall,
        sim_time_s=t_end,
        touch_time=d.touch_time,
        commanded_force=d.commanded_force,
    )


def press_metrics(r: PressResult, settle_s: float = 1.0) -> dict:
    """Contact force reached, its error, time to contact, penetration, stability, speed."""
    in_contact = r.truth[:, 5] > 0.5
    first = int(np.argmax(in_contact)) if in_contact.any() else None
    hold = r.t >= r.t[-1] - settle_s
    f = r.truth[hold, 3]
    after = r.t >= r.touch_time + settle_s
    return {
        "commanded_force_N": r.commanded_force,
        "contact_force_N": float(f.mean()),
        "contact_force_error_pct": float(
            100 * abs(f.mean() - r.commanded_force) / max(r.commanded_force, 1e-12)
        ),
        "contact_force_std_N": float(f.std()),
        "time_to_contact_s": float(r.t[first]) if first is not None else None,
        "contact_fraction_after_touch": float(in_contact[after].mean()),
        "max_penetration_m": float(r.truth[:, 4].max()),
        "realtime_factor": r.realtime_factor,
    }
