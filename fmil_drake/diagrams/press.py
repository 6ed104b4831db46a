"""The foundation's main job: move from the start pose to the board and press the pen.

A baseline built from Drake's own parts: ``JointStiffnessController`` (with gravity
compensation) tracks a joint trajectory from ``robot.q0`` to an approach pose and onto the board,
and a tip-force feed-forward ``J^T F`` (:class:`TipForceFeedforward`) presses with the scenario's
force.  The stiffness set-point on the board is placed at the expected equilibrium penetration
``F / k_contact`` (series stiffness of pen tip and board, read from the scene's proximity
properties), so in steady state the spring adds no force and the contact force equals the
commanded one.  The paper's pipeline (observer, skill, RBFNN controller) replaces this in the
reproduction diagram; this stays as the position-control baseline.
"""
from __future__ import annotations

import json
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.controllers import JointStiffnessController
from pydrake.systems.primitives import Adder, LogVectorOutput, TrajectorySource, VectorLogSink
from pydrake.trajectories import PiecewisePolynomial

from ..world.kinematics import solve_tip_ik
from ..run.plots import plot_press
from ..io.scenario import Scenario
from ..world.scene import SceneHandles, add_scene, contact_stiffness, make_plant_model
from ..systems.contact_truth import PenContactTruth
from ..systems.tip_force_feedforward import TipForceFeedforward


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


def press_plan(scenario: Scenario, scene: SceneHandles, model) -> tuple[PiecewisePolynomial,
                                                                        PiecewisePolynomial,
                                                                        np.ndarray]:
    """Joint set-point trajectory q(t), pressing-force profile f(t), and the press pose."""
    cfg = scenario.baseline
    n = scene.board_normal
    c = np.asarray(scenario.board.center, float)
    tip = model.GetFrameByName("tool_tip")
    q0 = np.asarray(scenario.robot.q0, float)
    q_approach = solve_tip_ik(model, tip, c + cfg.approach_standoff_m * n, n, q0)
    depth = scenario.force.goal_N / contact_stiffness(scene)
    q_press = solve_tip_ik(model, tip, c - depth * n, n, q_approach)
    t_a = cfg.approach_time_s
    t_t = t_a + cfg.touch_time_s
    t_r = t_t + cfg.ramp_time_s
    t_end = t_r + cfg.hold_time_s
    knots = np.column_stack([q0, q_approach, q_press, q_press])
    # Rest-to-rest cubic segments: zero velocity at every knot.
    q_traj = PiecewisePolynomial.CubicHermite([0.0, t_a, t_t, t_end], knots,
                                              np.zeros_like(knots))
    F = scenario.force.goal_N
    force = PiecewisePolynomial.FirstOrderHold([0.0, t_t, t_r, t_end],
                                               np.array([[0.0, 0.0, F, F]]))
    return q_traj, force, q_press


def build_press_diagram(scenario: Scenario) -> PressDiagram:
    """Plant + scene, JointStiffnessController, tip-force feed-forward, truth and loggers."""
    builder = DiagramBuilder()
    scene = add_scene(builder, scenario)
    plant = scene.plant
    model = make_plant_model(scenario)
    q_traj, force_traj, q_press = press_plan(scenario, scene, model)
    cfg = scenario.baseline
    kp = np.asarray(cfg.kp, float)
    ctx = model.CreateDefaultContext()
    model.SetPositions(ctx, q_press)
    kd = 2.0 * cfg.damping_ratio * np.sqrt(kp * np.diag(model.CalcMassMatrix(ctx)))

    stiffness = builder.AddNamedSystem("joint_stiffness", JointStiffnessController(model, kp, kd))
    # Output [q; qdot] of the cubic set-point: the controller's desired state.
    setpoint = builder.AddNamedSystem("setpoint",
                                      TrajectorySource(q_traj, output_derivative_order=1))
    force_cmd = builder.AddNamedSystem("pressing_force", TrajectorySource(force_traj))
    ff = builder.AddNamedSystem("force_feedforward",
                                TipForceFeedforward(model, model.GetFrameByName("tool_tip"),
                                                    scene.board_normal))
    total = builder.AddNamedSystem("torque_sum", Adder(2, model.num_actuators()))
    state = plant.get_state_output_port(scene.ur5)
    builder.Connect(state, stiffness.get_input_port_estimated_state())
    builder.Connect(setpoint.get_output_port(), stiffness.get_input_port_desired_state())
    builder.Connect(state, ff.state_input)
    builder.Connect(force_cmd.get_output_port(), ff.force_input)
    builder.Connect(stiffness.get_output_port_actuation(), total.get_input_port(0))
    builder.Connect(ff.torque_output, total.get_input_port(1))
    builder.Connect(total.get_output_port(), plant.get_actuation_input_port(scene.ur5))

    truth = builder.AddNamedSystem("contact_truth", PenContactTruth(
        plant, scene.pen_tip.body().index(), scene.board_surface.body().index(),
        scene.board_normal))
    builder.Connect(plant.get_contact_results_output_port(), truth.contact_results_input)
    dt = scenario.simulation.time_step
    state_log = LogVectorOutput(state, builder, dt)
    truth_log = LogVectorOutput(truth.truth_output, builder, dt)
    command_log = LogVectorOutput(force_cmd.get_output_port(), builder, dt)
    diagram = builder.Build()
    diagram.set_name("press")
    return PressDiagram(diagram, scene, state_log, truth_log, command_log,
                        touch_time=cfg.approach_time_s + cfg.touch_time_s,
                        end_time=q_traj.end_time(), q_press=q_press,
                        commanded_force=scenario.force.goal_N)


@dataclass
class PressResult:
    t: np.ndarray
    state: np.ndarray        # (T, 12)
    truth: np.ndarray        # (T, 6), fields of PenContactTruth
    commanded: np.ndarray    # (T,)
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
    d.scene.plant.SetPositions(plant_ctx, d.scene.ur5, scenario.robot.q0)
    sim.Initialize()
    t_end = d.end_time if end_time is None else end_time
    start = time.perf_counter()
    sim.AdvanceTo(t_end)
    wall = time.perf_counter() - start
    root = sim.get_context()
    logs = [x.FindLog(root) for x in (d.state_log, d.truth_log, d.command_log)]
    return PressResult(t=logs[0].sample_times(), state=logs[0].data().T, truth=logs[1].data().T,
                       commanded=logs[2].data()[0], wall_time_s=wall, sim_time_s=t_end,
                       touch_time=d.touch_time, commanded_force=d.commanded_force)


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
        "contact_force_error_pct": float(100 * abs(f.mean() - r.commanded_force)
                                         / max(r.commanded_force, 1e-12)),
        "contact_force_std_N": float(f.std()),
        "time_to_contact_s": float(r.t[first]) if first is not None else None,
        "contact_fraction_after_touch": float(in_contact[after].mean()),
        "max_penetration_m": float(r.truth[:, 4].max()),
        "realtime_factor": r.realtime_factor,
    }


def check_press(scenario: Scenario) -> None:
    """The press's scene checks before simulating: its set-point path (start pose, approach,
    press) against the surface and the obstacles, and the pressing torque at the press pose.
    Raises :class:`~fmil_drake.world.scene_checks.SceneCheckError` (exit 2)."""
    from ..errors import UnreachableError
    from ..io.scenario import scenario_label
    from ..world.scene_checks import Finding, SceneCheckError, SceneProbe, check_path, torque_check
    probe = SceneProbe(scenario)
    model = make_plant_model(scenario)
    label = scenario_label(scenario)
    try:
        q_traj, _, q_press = press_plan(scenario, probe.scene, model)
    except UnreachableError as e:
        raise SceneCheckError(label, [Finding("reachability", "board.center",
                                              f"the press is out of the UR5's reach: {e}")])
    t = np.arange(0.0, q_traj.end_time(), scenario.checks.path_stride_s)
    q = np.array([q_traj.value(x).ravel() for x in t])
    cfg = scenario.checks
    findings = check_path(probe, t[:1], q[:1], what="at the start pose", d_min=0.0,
                          surface_clearance=cfg.surface_clearance_m, stride_s=cfg.path_stride_s)
    findings += check_path(probe, t, q, what="along the press", d_min=scenario.d_min_m,
                           surface_clearance=cfg.surface_clearance_m,
                           stride_s=cfg.path_stride_s)
    names = [model.get_joint(j).name() for j in model.GetJointIndices()
             if model.get_joint(j).num_positions() == 1]
    zero = np.zeros((1, len(q_press)))
    findings += torque_check(model, model.GetFrameByName("tool_tip"), t[-1:], q_press[None],
                             zero, zero, scenario.force.goal_N * probe.scene.board_normal[None],
                             model.GetEffortUpperLimits(), cfg.torque_fraction,
                             what=f"pressing {scenario.force.goal_N:g} N at the press pose",
                             field="force.goal_N", joint_names=names)
    if findings:
        raise SceneCheckError(label, findings)


def press_failures(scenario: Scenario, r: PressResult, metrics: dict) -> list[dict]:
    """The press's verdict: no contact but the tool tip's (the contact watch), the force
    reached within max(1 N, 10 %) of the command, contact held after the touch."""
    from ..world.scene_checks import SceneProbe, contact_events
    from ..run.verdict import contact_failures, failure
    cfg = scenario.checks
    n = r.state.shape[1] // 2
    events = contact_events(SceneProbe(scenario), r.t, r.state[:, :n],
                            stride_s=cfg.path_stride_s)
    metrics["unintended_contacts"] = [{"phase": "press", **e.as_dict()} for e in events]
    out = contact_failures(events, "press")
    limit = max(cfg.force_rmse_floor_N, cfg.force_rmse_fraction * r.commanded_force)
    err = abs(metrics["contact_force_N"] - r.commanded_force)
    if not err <= limit:
        out.append(failure("force_tracking", err, limit,
                           f"the held contact force is {metrics['contact_force_N']:.2f} N, "
                           f"commanded {r.commanded_force:g} N", r.t[-1]))
    frac = metrics["contact_fraction_after_touch"]
    if frac < cfg.min_contact_fraction:
        out.append(failure("contact_lost", frac, cfg.min_contact_fraction,
                           f"the tool touched the surface for only {frac * 100:.0f} % of the "
                           "press after the touch", r.touch_time))
    return out


def run_press_job(scenario: Scenario, out_dir: Path) -> dict:
    """Check, simulate the press and judge it; write ``metrics.json`` (with ``status`` and
    ``failures``), ``press_log.npz`` and ``contact_force.png`` into a
    :class:`~fmil_drake.io.run_folder.RunFolder`."""
    from ..io.run_folder import RunFolder
    from ..io.typed_yaml import to_dict
    folder = RunFolder(out_dir)
    check_press(scenario)
    with folder as work:
        r = simulate_press(scenario)
        metrics = press_metrics(r)
        failures = press_failures(scenario, r, metrics)
        metrics["status"] = "failed" if failures else "ok"
        metrics["failures"] = failures
        np.savez(work / "press_log.npz", t=r.t, state=r.state, truth=r.truth,
                 commanded=r.commanded)
        (work / "metrics.json").write_text(json.dumps(metrics, indent=2) + "\n")
        plot_press(r.t, r.commanded, r.truth[:, 3], work / "contact_force.png")
        folder.commit(metrics["status"], to_dict(scenario))
    return metrics
