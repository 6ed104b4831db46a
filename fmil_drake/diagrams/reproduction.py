"""The reproduction phase (paper Sec. 3.2 and 4, Figs. 5-7, 10): a plan wired into a diagram.

``build_reproduction(station, plan)`` wires a :class:`~fmil_drake.world.station.Station` (the
plant with the *real* board, which may sit ``reproduction.board_offset_m`` off the board the
skill assumes, friction, the sensor model, the momentum observer and Kalman filter) and a
:class:`~fmil_drake.diagrams.plan.ReproductionPlan` (everything computed before: the generated
drawing, the joint path, the force layer's tables, the controller's gains): the
:class:`SkillGenerator` serving the plan's drawing, the joint trajectory as a
``TrajectorySource``, the :class:`ForceTrackingLayer` (normal offset from the sensorless force
estimate), the adaptive or conventional RBFNN controller, and loggers.  The loop reads only the
station's measured ports; its ``truth.`` ports go to the loggers and the task's contact probe.
The contact ground truth (evaluation only) is computed after the simulation from the logged
generalized contact forces (:func:`~fmil_drake.systems.contact_truth.pen_contact_truth_from_log`),
so no Python runs for it per step.  ``build_reproduction_diagram(scenario, skill)`` plans and
builds in one call.
"""

from __future__ import annotations

import copy
import time
from dataclasses import dataclass, field

import numpy as np
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.primitives import TrajectorySource

from ..geometry import onto_plane
from ..io.scenario import Scenario
from ..learning import ForceMotionSkill
from ..learning.obstacles import Sphere
from ..systems.contact_truth import PenTipSphere, pen_contact_truth_from_log
from ..systems.force_kalman_filter import ForceKalmanFilter
from ..systems.force_layer import ForceTrackingLayer
from ..systems.momentum_observer import MomentumObserver
from ..systems.rbfnn_controller import AdaptiveRBFNNController
from ..systems.skill_generator import SkillGenerator, Timeline
from ..world.scene import SceneHandles, make_plant_model
from ..world.station import Station, StationOptions
from ..world.trajectory import ChainKinematics, JointTrajectory
from .demonstration import advance, start_at_rest
from .plan import (  # noqa: F401  (re-exported: the planning's functions lived here)
    ReproductionPlan,
    _on_surface,
    approach_time,
    assumed_board,
    assumed_contact_stiffness,
    generation_kwargs,
    initial_weights,
    layer_settings,
    plan_inertia,
    plan_reproduction,
    planned_mass_matrices,
    real_board_scenario,
    reproduction_observer_model,
    reproduction_world,
    start_pose_gains,
    start_pose_inertia,
    start_pose_mass_matrix,
)
from .signal_logs import LoggedSignal, log_signals, read_logs


@dataclass
class ReproductionDiagram:
    diagram: Diagram
    scene: SceneHandles
    generator: SkillGenerator
    joint_trajectory: JointTrajectory
    layer: ForceTrackingLayer
    controller: AdaptiveRBFNNController
    observer: MomentumObserver
    kalman: ForceKalmanFilter
    #: Each logged signal's logger and rows (:mod:`.signal_logs`: one logger per period).
    logs: dict[str, LoggedSignal]
    timeline: Timeline
    q_initial: np.ndarray
    generation_time_s: float
    #: The drawing on the assumed board surface (T, 3), what the pen should trace.
    path: np.ndarray = field(repr=False, default=None)
    #: The station (fmil_drake.world.station.Station): plant, sensing, observer, filter.
    station: object = field(repr=False, default=None)
    #: Arm kinematics to the pen tip and the tip's sphere: with the scene's (real) board, what
    #: the tip path and the ground truth are computed from after the simulation.
    kinematics: ChainKinematics = field(repr=False, default=None)
    tip_sphere: PenTipSphere = field(repr=False, default=None)
    #: The sensing profile's friction and sensor model (fmil_drake.world.sensing.RobotSensing), and
    #: the robot model (its gravity holds the arm at t = 0).
    robot: object = field(repr=False, default=None)
    model: object = field(repr=False, default=None)
    #: Seed of the sensor noise (``RandomSource``: the scenario's seed).
    seed: int = 0
    #: The real world's contact plane (centre, outward normal) the ground truth measures the
    #: tip against (:meth:`~fmil_drake.tasks.Task.contact_surface`; None: the scene's board).
    contact_surface: tuple = None
    #: The force layer's protective limit (N) and the settings it was built with (derived
    #: values filled in).
    layer_force_limit_N: float | None = None
    layer_config: object = field(repr=False, default=None)
    #: The materials' friction coefficient of the tool on the surface (evaluation only).
    tool_friction: float | None = None
    #: The task's contact probe (:meth:`~fmil_drake.tasks.Task.contact_probe`; evaluation
    #: only), or None.
    contact_probe: object = field(repr=False, default=None)
    #: The plan the diagram was wired from (:class:`~fmil_drake.diagrams.plan.ReproductionPlan`).
    plan: ReproductionPlan = field(repr=False, default=None)
    #: The online skill generator in the loop (reproduction.online), or None (``generator``
    #: then serves the plan's drawing; online it is the plan's drawing, not in the diagram).
    online: object = field(repr=False, default=None)


def _add_friction_feedforward(builder, feedforward, traj, friction):
    """``feedforward`` plus the friction model's torque to overcome at the desired joint
    velocities (known along the whole trajectory: a ``TrajectorySource``, C++ per step)."""
    from pydrake.systems.primitives import Adder
    from pydrake.trajectories import PiecewisePolynomial

    n = traj.num_joints
    qd = traj.samples()[:, n : 2 * n]
    table = -np.array([friction.torque(v) for v in qd])
    source = builder.AddNamedSystem(
        "friction_feedforward",
        TrajectorySource(PiecewisePolynomial.FirstOrderHold(traj.t, table.T)),
    )
    total = builder.AddNamedSystem("feedforward_sum", Adder(2, n))
    builder.Connect(feedforward, total.get_input_port(0))
    builder.Connect(source.get_output_port(), total.get_input_port(1))
    return total.get_output_port()


def reproduction_station(scenario: Scenario, plan: ReproductionPlan) -> Station:
    """The station of ``scenario``'s reproduction (not yet in a diagram): the real board, the
    observer's model with the plan's identified corrections, its friction compensation and
    the filter's settings the plan derived (its ``world_scenario``: the real world's
    scenario, :func:`~fmil_drake.diagrams.station.station_for`)."""
    from .station import station_for

    return station_for(
        scenario,
        StationOptions(
            world=reproduction_world(scenario),
            model=make_plant_model(scenario.cell()),
            observer_model=reproduction_observer_model(scenario, plan.identified),
            observer_friction=plan.observer_friction,
            kalman=plan.kalman,
            kalman_tare_s=plan.kalman_tare_s,
        ),
    )


def _add_online_skill(builder, station: Station, plan: ReproductionPlan):
    """The online skill generator and its joint reference (the tip path projected on the
    assumed surface, where the task draws on one, as the plan's is)."""
    from ..learning.online import OnlineSkill, OnlineState
    from ..systems.online_generator import OnlineSkillGenerator
    from ..systems.online_joint_reference import OnlineJointReference
    from ..world.trajectory import OnlineTipIK

    o = plan.online
    skill = OnlineSkill(o.forcing, o.tau, o.alpha, o.beta, o.goal_gain, o.coupling_gain)
    period = plan.control_period_s
    replan = getattr(o, "replan", None)
    generator = builder.AddNamedSystem(
        "online_skill_generator",
        OnlineSkillGenerator(
            skill,
            OnlineState.from_vector(o.start, skill.dims),
            period,
            drawing_start_s=plan.timeline.drawing_start,
            replanner=None if replan is None else _remainder_replanner(station, plan),
            replan_latency_s=0.0 if replan is None else replan.latency_s,
        ),
    )
    if replan is not None:  # perception: the obstacle set, from a scripted source
        from ..systems.perception import ScriptedObstacleSource

        seen = builder.AddNamedSystem(
            "perception", ScriptedObstacleSource(replan.known, replan.reports)
        )
        builder.Connect(seen.obstacles_output, generator.obstacles_input)
    kin = ChainKinematics.from_plant(station.model, station.model.GetFrameByName("tool_tip"))
    ik = OnlineTipIK(kin, o.pen_rotation)
    if o.surface is not None:
        c, n = (np.asarray(v, float) for v in o.surface)
        P = np.eye(3) - np.outer(n, n)

        def solve(q, p, pd, pdd):
            return ik(q, onto_plane(p, c, n), P @ pd, P @ pdd)
    else:
        solve = ik
    reference = builder.AddNamedSystem(
        "online_joint_reference", OnlineJointReference(solve, o.q0, period)
    )
    builder.Connect(generator.tip_motion_output, reference.tip_motion_input)
    moves = sorted(
        (e for e in station.world_scenario.events if e.goal_moves is not None),
        key=lambda e: e.at_s,
    )
    if moves:  # perception: the told goal, as a scripted source
        from pydrake.trajectories import PiecewisePolynomial

        goal = np.asarray(o.start[2 : 2 + skill.dims - 1], float)
        times, goals = [0.0], [goal.copy()]
        for e in moves:
            shift = np.asarray(e.goal_moves.shift_m, float)
            if o.surface is not None:  # the drawing's place moves on the surface
                n = np.asarray(o.surface[1], float)
                shift = shift - (shift @ n) * n
            goal = goal + shift
            times.append(float(e.at_s))
            goals.append(goal.copy())
        times.append(max(times[-1], plan.timeline.total_s) + 1.0)
        goals.append(goal.copy())
        told = builder.AddNamedSystem(
            "told_goal",
            TrajectorySource(PiecewisePolynomial.ZeroOrderHold(times, np.array(goals).T)),
        )
        builder.Connect(told.get_output_port(), generator.goal_input)
    return generator, reference


def _remainder_replanner(station: Station, plan: ReproductionPlan):
    """``replan(skill, state, obstacles) -> (skill or None, info)``: the remainder refined
    around the reported obstacles (:func:`~fmil_drake.learning.online.refine_remainder`),
    measured on the whole arm (:class:`~fmil_drake.world.arm_clearance.ArmClearance`, built
    here once: the robot's sphere sets; the obstacles set per report) on the assumed surface.
    At the first report its joint path starts from the plan's joints along the remainder
    (the skill still the plan's), later ones from scratch.  It also computes the force
    layer's tables along the new path (the generator hands them over at the switch)."""
    from ..io.scenario import obstacle_covers
    from ..learning.obstacles import ObstacleAvoidanceError
    from ..learning.online import refine_remainder
    from ..world.arm_clearance import arm_clearance_for

    o, r = plan.online, plan.online.replan
    clearance = arm_clearance_for(_cell_of(station.world), q_start=r.q_start)
    if o.surface is not None:
        clearance.board_centre = np.asarray(o.surface[0], float)
        clearance.normal = np.asarray(o.surface[1], float)

    # The force layer's tables along the re-planned remainder (as _offline_plan makes them
    # along the plan): the joints at the detour's check rows (warm Newton, the clearance
    # model's), interpolated onto the layer's grid.
    from ..systems.force_layer import drag_tables, normal_offset_maps
    from ..world.scene import board_pose

    k_start = plan.timeline.index(plan.timeline.drawing_start)
    n = np.asarray(plan.normal, float)
    stride = max(1, r.detour.check_stride)
    axes = None
    if o.surface is not None:
        axes = board_pose(o.surface[0], n).rotation().matrix()[:, :2]
    cfg = plan.layer

    def layer_tables(res):
        p, v = res.refined, res.velocity
        if o.surface is not None:
            c = np.asarray(o.surface[0], float)
            p = onto_plane(p, c, n)
            v = v - (v @ n)[:, None] * n
        M = len(p)
        idx = np.unique(np.append(np.arange(0, M, stride), M - 1))
        q_idx = clearance.joint_path(p[idx])
        J_idx = clearance.kin.jacobian(q_idx)
        g_idx, h_idx = normal_offset_maps(clearance.kin, q_idx, n, jacobian=J_idx)
        rows = np.arange(M)
        j = np.clip(np.searchsorted(idx, rows, side="right") - 1, 0, len(idx) - 2)
        w = (rows - idx[j]) / (idx[j + 1] - idx[j])

        def lerp(a):
            wb = w.reshape((-1,) + (1,) * (a.ndim - 1))
            return (1.0 - wb) * a[j] + wb * a[j + 1]

        q, g, h = lerp(q_idx), lerp(g_idx), lerp(h_idx)
        dt = plan.timeline.time_step
        qd = np.gradient(q, dt, axis=0)
        out = {"g": g, "h": h, "plan": np.hstack([q, qd, np.gradient(qd, dt, axis=0)])}
        if axes is not None:
            uv = (p - np.asarray(o.surface[0], float)) @ axes
            out.update(
                sq=q,
                srow=h,
                uv=np.c_[np.ones(M), uv],
                uv_rate=np.c_[np.zeros(M), v @ axes],
            )
            if cfg.drag_min_speed_m_s:
                drag = drag_tables(J_idx, v[idx], cfg.drag_min_speed_m_s)
                speed = np.linalg.norm(v, axis=1)  # drag_tables' direction, every row
                scale = np.minimum(speed / cfg.drag_min_speed_m_s, 1.0) / np.maximum(speed, 1e-12)
                full = v * scale[:, None]
                out.update(
                    drag_map=lerp(drag.torque_map),
                    drag_dir=full,
                    drag_full=np.linalg.norm(full, axis=1) >= 1.0 - 1e-9,
                )
        return k_start + res.first, out

    first_report = [True]

    def replan(skill, state, obstacles):
        covers, owner = obstacle_covers(obstacles)
        clearance.set_obstacles(covers, owner)
        if first_report[0]:  # the skill is still the plan's: its joints are known
            first_report[0] = False
            n_grid = len(o.forcing) - 1
            k0 = min(int(np.ceil(state.s * n_grid - 1e-9)), n_grid - 2)
            M = n_grid - k0 + 1
            idx = k0 + np.unique(np.append(np.arange(0, M, stride), M - 1))
            clearance.prime(
                plan.generated.position[idx], plan.joints.q[k_start + idx], o.pen_rotation
            )
        spheres = [Sphere(np.asarray(c, float), float(rad)) for c, rad in covers]
        try:
            res = refine_remainder(
                skill,
                state,
                clearance,
                r.required_m,
                spheres,
                r.plane_normal,
                r.canonical,
                r.detour,
                r.nodes,
                r.steering,
            )
        except ObstacleAvoidanceError as e:  # the remainder's start too close: no detour
            return None, {"nodes": 0, "met": False, "clearance_m": None, "error": str(e)}
        tables = None if res.forcing is None else layer_tables(res)
        info = {
            "layer_tables": tables,
            "nodes": int(res.nodes),
            "met": bool(res.met),
            "clearance_m": float(next(h.metric for h in res.history if h.nodes == res.nodes)),
            "clearance_by_nodes_m": [float(h.metric) for h in res.history],
            "first_sample": int(res.first),
            "refined": res.refined,
            "unrefined": res.unrefined,
        }
        return (None if res.forcing is None else skill.with_forcing(res.forcing)), info

    _warm_up(replan, plan)
    first_report[0] = True  # (the warm-up's does not count)
    return replan


def _warm_up(replan, plan: ReproductionPlan) -> None:
    """One re-planning before the run, around a made-up sphere on the path's middle (its
    result dropped): what loads on a first call (compiled kernels, caches) loads here, so
    that the timed re-planning in the loop measures the planning itself, as on a robot whose
    planner is up before the task starts."""
    from ..io.scenario import ObstacleConfig
    from ..learning.online import OnlineSkill, OnlineState

    o = plan.online
    skill = OnlineSkill(o.forcing, o.tau, o.alpha, o.beta, o.goal_gain, o.coupling_gain)
    start = OnlineState.from_vector(o.start, skill.dims)
    k = len(plan.generated.t) // 2
    radius = 0.03
    centre = plan.generated.position[k] - radius * np.asarray(plan.normal, float)
    ball = ObstacleConfig(center=[float(v) for v in centre], radius=radius)
    try:
        replan(skill, start, tuple(o.replan.known) + (ball,))
    except Exception:  # noqa: BLE001  (a warm-up: whatever it meets, the run decides)
        pass


def _cell_of(world):
    """The world's cell (a :class:`~fmil_drake.io.scenario.Cell`), from a scenario or a cell."""
    cell = getattr(world, "cell", None)
    return cell() if callable(cell) else world


def _add_push_detection(
    builder, station: Station, plan: ReproductionPlan, filtered, desired_force
):
    """The push detector on the observer's outputs and (``push_gate``) the gate on the
    filtered estimate the layer reads; returns the detector and the estimate's port."""
    from ..systems.push_detector import EstimateGate, PushDetector

    kin = ChainKinematics.from_plant(
        station.observer_model, station.observer_model.GetFrameByName("tool_tip")
    )
    n = plan.joints.num_joints
    detector = builder.AddNamedSystem(
        "push_detector",
        PushDetector(n, lambda q: kin.jacobian(q[None])[0][3:6], plan.online.push_bounds_Nm),
    )
    builder.Connect(station.port("ur5.state_measured"), detector.measured_state_input)
    builder.Connect(station.port("ur5.external_torque_estimated"), detector.external_torque_input)
    builder.Connect(station.port("tool.force_estimated"), detector.tip_force_input)
    if not plan.online.push_gate:  # the detector for the phase coupling alone
        return detector, filtered
    gate = builder.AddNamedSystem(
        "estimate_gate",
        EstimateGate(
            plan.control_period_s,
            plan.online.push_release_s,
            plan.online.push_max_hold_s,
            plan.normal,
        ),
    )
    builder.Connect(filtered, gate.force_input)
    builder.Connect(desired_force, gate.desired_force_input)
    builder.Connect(detector.ratio_output, gate.push_ratio_input)
    return detector, gate.force_output


def _add_phase_coupling(
    builder, generator, layer, station: Station, plan: ReproductionPlan, push, filtered
):
    """The phase waits on how far the tool is held back (measured joints and tip against the
    layer's reference, the filtered estimate against the desired force) and while a push
    lasts; returns the coupling system."""
    from ..systems.force_layer import contact_threshold
    from ..systems.phase_coupling import PhaseCouplingError

    o = plan.online
    kin = ChainKinematics.from_plant(station.model, station.model.GetFrameByName("tool_tip"))
    coupling = builder.AddNamedSystem(
        "phase_coupling",
        PhaseCouplingError(
            plan.joints.num_joints,
            o.joint_bound_rad,
            tip=None if o.tip_bound_m is None else (lambda q: kin.fk(q[None])[1][0]),
            tip_bound_m=o.tip_bound_m,
            direction=None if o.force_bound_N is None else plan.normal,
            force_bound_N=o.force_bound_N,
            contact_N=contact_threshold(plan.layer, plan.layer_noise_std_N),
        ),
    )
    builder.Connect(layer.reference_output, coupling.reference_input)
    builder.Connect(station.port("ur5.state_measured"), coupling.measured_state_input)
    builder.Connect(filtered, coupling.force_estimate_input)
    builder.Connect(generator.desired_force_output, coupling.desired_force_input)
    if push is not None:
        builder.Connect(push.ratio_output, coupling.push_ratio_input)
    builder.Connect(coupling.error_output, generator.coupling_error_input)
    return coupling


def build_reproduction(
    station: Station, plan: ReproductionPlan, meshcat=None
) -> ReproductionDiagram:
    """Wire ``station`` (:func:`reproduction_station`) and ``plan``: the generator serving the
    plan's drawing, the joint trajectory, force layer, controller and loggers.  Nothing is
    planned here."""
    from ..io.scenario import task_of
    from ..world.scene import contact_friction

    builder = DiagramBuilder()
    builder.AddSystem(station)
    real = station.world_scenario
    task = task_of(real)
    dt, period = plan.timeline.time_step, plan.control_period_s
    traj = plan.joints
    generator = SkillGenerator(
        timeline=plan.timeline, generated=plan.generated, generation_time_s=plan.generation_time_s
    )
    online = None
    if plan.online is None:  # the plan's drawing, served from its samples
        builder.AddNamedSystem("skill_generator", generator)
        desired_force = generator.desired_force_output
        source = builder.AddNamedSystem(
            "joint_trajectory", TrajectorySource(traj.as_piecewise_polynomial())
        )
        desired_state = source.get_output_port()
    else:  # the skill stepped in the loop, its joints solved online
        online, reference = _add_online_skill(builder, station, plan)
        desired_force = online.desired_force_output
        desired_state = reference.desired_state_output
    tl = plan.timeline
    layer = builder.AddNamedSystem(
        "force_layer",
        ForceTrackingLayer(
            traj.t,
            plan.normal_map,
            plan.depth_map,
            plan.normal,
            plan.stiffness_N_per_m,
            (tl.drawing_start, tl.drawing_end),
            copy.deepcopy(plan.layer),
            period,
            plan.layer_noise_std_N,
            surface=plan.surface,
            hold_until_s=plan.hold_until_s,
            force_limit_N=plan.force_limit_N,
            retare_s=plan.retare_s,
            plan=traj.samples(),
            drag=plan.drag,
            insertion=plan.insertion,
        ),
    )
    from ..systems.controllers import ControllerInputs, make_controller

    controller = builder.AddNamedSystem(
        plan.controller if plan.controller == "computed_torque" else f"{plan.controller}_rbfnn",
        make_controller(
            plan.controller,
            ControllerInputs(
                traj.samples(),
                plan.gains,
                period,
                model=station.observer_model,
                initial_weights=plan.initial_weights,
                measurement_age_s=plan.measurement_age_s,
                mass_matrix=plan.mass_matrix,
                mass_matrix_times=plan.mass_matrix_times,
                viscous_friction=plan.viscous_friction,
            ),
        ),
    )
    # The robot: friction in the plant, what it measures (current-based torque, encoders,
    # noise, latency: the sensing profile; the exact signals under "ideal"), its observer
    # and filter.  The loop reads the measured ports only; truth.* is for evaluation.
    scene, plant = station.scene, station.plant
    measured = station.port("ur5.state_measured")
    filtered = station.port("tool.force_filtered")
    state = station.port("truth.state")
    applied = station.port("truth.torque_applied")
    builder.Connect(desired_state, layer.desired_state_input)
    builder.Connect(desired_force, layer.desired_force_input)
    push = coupling = None
    if online is not None:  # the layer reads its tables where the phase is
        from ..systems.phase_coupling import PlanClock

        clock = builder.AddNamedSystem(
            "plan_clock", PlanClock(plan.timeline.drawing_start, plan.online.tau)
        )
        builder.Connect(online.phase_output, clock.phase_input)
        builder.Connect(clock.plan_time_output, layer.plan_time_input)
    if online is not None and plan.online.push_bounds_Nm is not None:
        push, filtered = _add_push_detection(builder, station, plan, filtered, desired_force)
    if online is not None and plan.online.coupling_gain > 0:
        coupling = _add_phase_coupling(builder, online, layer, station, plan, push, filtered)
    if online is not None and getattr(plan.online, "replan", None) is not None:

        def follow(entry, layer=layer):  # the layer's tables follow the new plan's path
            if entry.get("layer_tables") is not None:
                layer.admittance.follow_path(*entry["layer_tables"])

        online.on_switch = follow
    builder.Connect(filtered, layer.force_estimate_input)
    builder.Connect(measured, layer.measured_state_input)
    builder.Connect(layer.reference_output, controller.desired_input)
    feedforward = layer.feedforward_output
    if plan.friction_feedforward:
        feedforward = _add_friction_feedforward(builder, feedforward, traj, plan.observer_friction)
    builder.Connect(feedforward, controller.feedforward_input)
    builder.Connect(measured, controller.state_input)
    builder.Connect(controller.torque_output, station.actuation_input)
    # The world's events that act through the plant (a person's push): the robot does not
    # know of them (they are not in the plan); the observer sees their torque.
    pushes = [e for e in real.events if e.push is not None]
    if pushes:
        from ..systems.push import Push, PushSource

        def push_of(e):
            body = plant.GetBodyByName(e.push.link, scene.ur5)
            point = body.default_com() if e.push.point_m is None else e.push.point_m
            return Push(
                body.index(),
                tuple(e.push.force_N),
                float(e.at_s),
                float(e.push.duration_s),
                tuple(np.asarray(point, float)),
            )

        source = builder.AddNamedSystem("pushes", PushSource([push_of(e) for e in pushes]))
        builder.Connect(source.spatial_force_output, station.applied_spatial_force_input)
    signals = {
        "state": (state, dt),
        # The loop's own signals change once per control period: logged at it (held on the
        # plant's grid after the run).  The reference is the joint trajectory (known) plus
        # the layer's held correction, rebuilt after the run.
        "correction": (layer.correction_output, period),
        "tau_applied": (applied, period),
        "force_filtered": (station.port("tool.force_filtered"), period),
        "tau_ext_estimate": (station.port("ur5.external_torque_estimated"), period),
        "state_measured": (measured, period),
        "offset": (layer.offset_output, period),
        # The plane and the protective stop: the last sample is what the metrics read (the
        # plane stops updating with the drawing, the stop is latched): 10 Hz.
        "plane": (layer.plane_output, 0.1),
        "protective": (layer.protective_output, 0.1),
        "tare": (layer.tare_output, 0.1),
        "drag": (layer.drag_output, 0.1),
        # Ground truth, evaluated after the simulation (pen_contact_truth_from_log).
        "contact_forces": (station.port("truth.contact_forces"), dt),
    }
    if controller.weights_output is not None:  # an RBFNN: its network and its leak
        # The network weights are large (n x nodes): logged at 10 Hz.
        signals["weights"] = (controller.weights_output, 0.1)
        signals["leak"] = (controller.leak_output, 0.1)
    if online is not None:  # what the online skill asked, for the evaluation
        signals["online_desired_state"] = (desired_state, period)
        signals["online_desired_force"] = (desired_force, period)
        signals["online_tip_motion"] = (online.tip_motion_output, period)
        signals["online_phase"] = (online.phase_output, period)
    if push is not None:
        signals["push_ratio"] = (push.ratio_output, period)
    if coupling is not None:
        signals["coupling_error"] = (coupling.error_output, period)
    # One logger per period (signal_logs): the same samples for a fraction of the events.
    logs = log_signals(builder, signals)
    # The task's own evaluation of the contact (e.g. the cleaning's contact patches).
    contact_probe = task.contact_probe(real, scene)
    if contact_probe is not None:
        builder.AddNamedSystem("contact_probe", contact_probe)
        builder.Connect(station.port("truth.contact_results"), contact_probe.contact_results_input)
    if meshcat is not None:
        from pydrake.geometry import MeshcatVisualizer

        MeshcatVisualizer.AddToBuilder(builder, station.port("truth.query_object"), meshcat)
    diagram = builder.Build()
    diagram.set_name("reproduction")
    kin = ChainKinematics.from_plant(station.model, station.model.GetFrameByName("tool_tip"))
    return ReproductionDiagram(
        diagram,
        scene,
        generator,
        traj,
        layer,
        controller,
        station.observer,
        station.kalman,
        logs,
        plan.timeline,
        plan.q_initial,
        plan.generation_time_s,
        path=plan.path,
        station=station,
        kinematics=kin,
        tip_sphere=PenTipSphere.from_scene(plant, scene.scene_graph, scene.pen_tip),
        robot=station.sensing,
        model=station.model,
        seed=plan.seed,
        contact_surface=task.contact_surface(real),
        layer_force_limit_N=plan.force_limit_N,
        layer_config=plan.layer,
        tool_friction=contact_friction(scene),
        contact_probe=contact_probe,
        plan=plan,
        online=online,
    )


def build_reproduction_diagram(
    scenario: Scenario, skill: ForceMotionSkill, meshcat=None
) -> ReproductionDiagram:
    """Plan ``scenario``'s reproduction of ``skill`` (:func:`plan_reproduction`) and wire it
    with its station (:func:`build_reproduction`)."""
    plan = plan_reproduction(scenario, skill)
    return build_reproduction(reproduction_station(scenario, plan), plan, meshcat)


@dataclass
class ReproductionLogs:
    t: np.ndarray
    data: dict[str, np.ndarray]
    weights_t: np.ndarray
    wall_time_s: float
    sim_time_s: float
    #: The task's contact probe's result (ReproductionDiagram.contact_probe), or None.
    contact: object = None

    @property
    def realtime_factor(self) -> float:
        return self.sim_time_s / self.wall_time_s


def simulate_reproduction(rd: ReproductionDiagram, progress=None) -> ReproductionLogs:
    """Simulate from rest at the start pose to the end of the timeline."""
    sim = Simulator(rd.diagram)
    root = sim.get_mutable_context()
    if rd.robot is not None:
        start_at_rest(rd.diagram, root, rd.scene, rd.q_initial, rd.robot, rd.model, rd.seed)
    else:  # the ideal sensing: no random sources to seed
        plant_ctx = rd.scene.plant.GetMyMutableContextFromRoot(root)
        rd.scene.plant.SetPositions(plant_ctx, rd.scene.ur5, rd.q_initial)
        rd.scene.plant.SetVelocities(plant_ctx, rd.scene.ur5, np.zeros(len(rd.q_initial)))
    sim.Initialize()
    t_end = rd.timeline.total_s
    start = time.perf_counter()
    advance(sim, t_end, progress)
    wall = time.perf_counter() - start
    data, times = read_logs(rd.logs, root)
    t = times["state"]
    wt = times.pop("weights", np.zeros(0))
    times.pop("leak", None)
    for name, ts in times.items():  # signals logged at the control period: held values
        if len(ts) != len(t):  # on the plant's time grid
            k = np.clip(np.searchsorted(ts, t + 1e-9, side="right") - 1, 0, len(ts) - 1)
            data[name] = data[name][k]
    n = len(rd.q_initial)
    planned = (
        data.pop("online_desired_state")
        if "online_desired_state" in data
        else rd.joint_trajectory.samples()[rd.timeline.index(t)]
    )
    data["reference"] = planned + data.pop("correction")
    centre, normal = (
        rd.contact_surface
        if rd.contact_surface is not None
        else (rd.scene.X_W_board.translation(), rd.scene.board_normal)
    )
    data["truth"] = pen_contact_truth_from_log(
        rd.kinematics, data["state"][:, :n], data["contact_forces"], rd.tip_sphere, centre, normal
    )
    contact = None if rd.contact_probe is None else rd.contact_probe.result()
    return ReproductionLogs(
        t=t, data=data, weights_t=wt, wall_time_s=wall, sim_time_s=t_end, contact=contact
    )
