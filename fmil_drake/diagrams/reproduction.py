"""The reproduction phase (paper Sec. 3.2 and 4, Figs. 5, 6, 7, 10).

``build_reproduction_diagram(scenario, skill)`` wires: the station
(:mod:`fmil_drake.diagrams.station`: the plant with the *real* board, which may sit
``reproduction.board_offset_m`` off the board the skill assumes, friction, the sensor model,
the momentum observer and Kalman filter), the :class:`SkillGenerator` (the skill's drawing
generated once, with BLS refinement around the scenario's obstacles), the desired joint
trajectory (pen-tip path -> joints, computed at build time, as a ``TrajectorySource``), the
:class:`ForceTrackingLayer` (normal offset from the sensorless force estimate), the adaptive
or conventional RBFNN controller, and loggers.  The loop reads only the station's measured
ports; its ``truth.`` ports go to the loggers and the task's contact probe.  The contact
ground truth (evaluation only) is computed after the simulation from the logged generalized
contact forces (:func:`~fmil_drake.systems.contact_truth.pen_contact_truth_from_log`), so no
Python runs for it per step.
"""
from __future__ import annotations

import copy
import time
from dataclasses import dataclass, field

import numpy as np
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.primitives import LogVectorOutput, TrajectorySource, VectorLogSink

from ..io.scenario import Scenario
from ..learning import ForceMotionSkill
from ..learning.obstacles import Sphere
from ..systems.contact_truth import PenTipSphere, pen_contact_truth_from_log
from ..systems.force_kalman_filter import ForceKalmanFilter, filtered_noise_std
from ..systems.force_layer import (
    ForceTrackingLayer,
    contact_threshold,
    drag_tables,
    normal_offset_maps,
    resolve_layer_config,
    search_stop,
    surface_tables,
)
from ..systems.momentum_observer import MomentumObserver
from ..systems.rbfnn_controller import (
    AdaptiveRBFNNController,
    ConventionalRBFNNController,
    resolve_gains,
)
from ..systems.skill_generator import SkillGenerator, Timeline
from ..world.posture import start_posture
from ..world.scene import SceneHandles, make_plant_model
from ..world.trajectory import ChainKinematics, JointTrajectory, tip_path_to_joint_trajectory
from .demonstration import advance, start_at_rest

CONTROLLERS = {"adaptive": AdaptiveRBFNNController, "conventional": ConventionalRBFNNController}
def start_pose_mass_matrix(model, q: np.ndarray) -> np.ndarray:
    """The model's mass matrix at ``q``."""
    ctx = model.CreateDefaultContext()
    model.SetPositions(ctx, q)
    return model.CalcMassMatrix(ctx)


def planned_mass_matrices(model, t: np.ndarray, q: np.ndarray, spacing_s: float | None
                          ) -> tuple[np.ndarray | None, np.ndarray]:
    """The model's mass matrix scheduled along a planned joint trajectory (times ``t``,
    configurations ``q`` (T, n)): knots about ``spacing_s`` apart (the first and the last
    sample included), ``(knot_times (K,), mass_matrices (K, n, n))``.  ``spacing_s`` null or
    not positive: ``(None, M(q[0]))``, the start pose's only."""
    t = np.asarray(t, float)
    q = np.asarray(q, float)
    if spacing_s is None or not spacing_s > 0 or len(t) < 2:
        return None, start_pose_mass_matrix(model, q[0])
    count = max(int(np.ceil((t[-1] - t[0]) / spacing_s)), 1) + 1
    idx = np.unique(np.searchsorted(t, np.linspace(t[0], t[-1], count)).clip(0, len(t) - 1))
    ctx = model.CreateDefaultContext()
    M = np.empty((len(idx), q.shape[1], q.shape[1]))
    for i, k in enumerate(idx):
        model.SetPositions(ctx, q[k])
        M[i] = model.CalcMassMatrix(ctx)
    return t[idx], M


def start_pose_inertia(model, q: np.ndarray, period: float, viscous_friction=None) -> np.ndarray:
    """Per joint, the inertia a torque meets over one control ``period`` at the start pose
    ``q``: the model's mass-matrix diagonal plus ``period`` times the joints' known viscous
    friction (N m s/rad, e.g. identified): over one period a joint with viscous friction Fv
    responds to a torque like an inertia M_kk + T Fv (the damping is implicit in the
    physics), which is what bounds the explicit velocity loop."""
    return _period_inertia(np.diag(start_pose_mass_matrix(model, q)), period, viscous_friction)


def _period_inertia(mass_diagonal, period: float, viscous_friction=None) -> np.ndarray:
    inertia = np.array(mass_diagonal, float)
    if viscous_friction is not None:
        inertia += period * np.maximum(np.asarray(viscous_friction, float), 0.0)
    return inertia


def plan_inertia(mass_matrices: np.ndarray, period: float, viscous_friction=None) -> np.ndarray:
    """:func:`start_pose_inertia` at the lightest along a plan: per joint, the smallest
    mass-matrix diagonal over ``mass_matrices`` (K, n, n) (:func:`planned_mass_matrices`'
    knots) plus ``period`` times the viscous friction.  The latency-free gains of the
    compensated controller sit near the velocity loop's stability limit, so they must hold
    where the arm is lightest, not only where it starts: on a board tilted 25 deg the
    shoulder's M_11 drops from 1.87 at the start to 1.15 along the drawing, and the start
    pose's gains made it oscillate at its effort limit from 8.5 s."""
    diagonals = np.diagonal(np.asarray(mass_matrices, float), axis1=1, axis2=2)
    return _period_inertia(diagonals.min(axis=0), period, viscous_friction)


def start_pose_gains(model, q: np.ndarray, config, period: float, latency_cycles: int = 0,
                     viscous_friction=None):
    """The RBFNN gains for ``period`` and the measurement latency (:func:`resolve_gains`)
    from :func:`start_pose_inertia`."""
    return resolve_gains(config, start_pose_inertia(model, q, period, viscous_friction),
                         period, latency_cycles)


def initial_weights(model, q: np.ndarray, gains, samples: np.ndarray, sensing):
    """The network's starting weights: zero under ``ideal`` (the paper's controller learns
    gravity from nothing); with a real controller's latency the arm must not drop while the
    network learns (the fall drives the barrier's gain up and the delayed loop unstable), so
    the constant node starts at the nominal model's gravity torque at the start pose, as a
    UR controller's own gravity compensation would (None: zeros)."""
    if not sensing.has_sensor_model or not gains.bias_node:
        return None
    from ..systems.rbfnn_controller import RBFNetwork
    from ..world.sensing import holding_torque
    n = len(q)
    floors = np.repeat(np.asarray(gains.min_half_range, float), n)
    m = RBFNetwork.from_samples(samples, gains.n_centres, gains.width_factor, gains.min_width,
                                floors, True, gains.placement_samples).num_nodes
    W = np.zeros((n, m))
    W[:, -1] = holding_torque(model, q)
    return W.reshape(-1)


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
    logs: dict[str, VectorLogSink]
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


def assumed_board(scenario: Scenario) -> tuple[np.ndarray, np.ndarray]:
    """Centre and unit normal of the board the skill assumes (the scenario's board)."""
    return np.asarray(scenario.board.center, float), scenario.board_normal


def real_board_scenario(scenario: Scenario) -> Scenario:
    """The scenario with the board where it really is (``reproduction.board_offset_m`` along
    the outward normal: positive = nearer the robot than the skill assumes; tilted by
    ``reproduction.board_tilt_deg`` about its in-plane x axis through the centre, then by
    ``reproduction.board_tilt_y_deg`` about its in-plane y axis)."""
    from ..world.scene import board_pose
    real = copy.deepcopy(scenario)
    off = scenario.reproduction.board_offset_m
    real.board.center = [float(v) for v in np.asarray(scenario.board.center)
                         + off * scenario.board_normal]
    n = scenario.board_normal
    R = board_pose(scenario.board.center, n).rotation().matrix()
    for axis, deg in ((R[:, 0], scenario.reproduction.board_tilt_deg),
                      (R[:, 1], scenario.reproduction.board_tilt_y_deg)):
        tilt = np.radians(deg)
        if tilt:        # Rodrigues about the in-plane axis (perpendicular to n)
            n = np.cos(tilt) * n + np.sin(tilt) * np.cross(axis, n)
    real.board.normal = [float(v) for v in n / np.linalg.norm(n)]
    from ..io.scenario import task_of
    return task_of(scenario).reproduction_world(real)


def generation_kwargs(scenario: Scenario, skill: ForceMotionSkill,
                      timeline: Timeline | None = None) -> dict:
    """Start, goal, force goal and obstacles of the drawing, from the scenario.

    ``reproduction.shift_m`` moves the drawing on the board (in-plane x, y of the board frame)
    and ``reproduction.scale`` scales it about the board centre (paper Fig. 5).  With
    obstacles the BLS refinement clears the whole arm and tool
    (:mod:`fmil_drake.world.arm_clearance`) by ``d_min_m`` plus
    ``reproduction.clearance_margin_m`` (what tracking may lose of it), planning around the
    obstacles' sphere covers.
    """
    from ..world.scene import board_pose
    rep = scenario.reproduction
    c, n = assumed_board(scenario)
    R = board_pose(c, n).rotation().matrix()
    shift = R[:, 0] * rep.shift_m[0] + R[:, 1] * rep.shift_m[1]
    y0, g = skill.motion.y0, skill.motion.goal
    kwargs: dict = {"force_goal": scenario.reproduction_force_goal_N}
    if rep.scale != 1.0 or np.any(shift != 0.0):
        kwargs["start"] = c + shift + rep.scale * (y0 - c)
        kwargs["goal"] = c + shift + rep.scale * (g - c)
    if getattr(skill, "rhythm", None) is not None and timeline is not None:
        # The loop's amplitude and frequency over the working phase (run-time changes).
        amp, freq = rep.rhythm.values(timeline.drawing_times())
        kwargs["rhythm_amplitude"], kwargs["rhythm_frequency_scale"] = amp, freq
    from ..io.scenario import task_of
    task = task_of(scenario)
    kwargs.update(task.generation_targets(scenario, skill))
    if scenario.obstacles and rep.obstacle_refinement:
        from ..io.scenario import obstacle_covers
        from ..world.arm_clearance import arm_clearance_for
        kwargs["obstacles"] = [Sphere(np.asarray(c, float), r)
                               for c, r in obstacle_covers(scenario.obstacles)[0]]
        kwargs["d_min"] = scenario.d_min_m + rep.clearance_margin_m
        if task.path_on_surface:
            kwargs["plane_normal"] = n
        kwargs["clearance_model"] = arm_clearance_for(scenario, q_start=start_posture(scenario))
    return kwargs


def contact_stiffness(scenario: Scenario, layer_cfg) -> float | None:
    """The contact stiffness the force layer's feed-forward assumes: the press test's
    (``fmil-drake identify``) where the sensing profile identifies its model and
    ``force_layer.identified_stiffness`` is on, else None (the layer's prior,
    ``force_layer.nominal_stiffness_N_per_m``).  Never the simulator's material."""
    from ..world.identification import identified_model
    p = scenario.sensing_parameters
    if not (layer_cfg.identified_stiffness and p.friction_compensation == "identified"
            and p.has_friction):
        return None
    contact = identified_model(scenario).get("contact")
    return None if not contact else float(contact["stiffness_N_per_m"])


def _add_friction_feedforward(builder, feedforward, traj, friction):
    """``feedforward`` plus the friction model's torque to overcome at the desired joint
    velocities (known along the whole trajectory: a ``TrajectorySource``, C++ per step)."""
    from pydrake.systems.primitives import Adder
    from pydrake.trajectories import PiecewisePolynomial
    n = traj.num_joints
    qd = traj.samples()[:, n:2 * n]
    table = -np.array([friction.torque(v) for v in qd])
    source = builder.AddNamedSystem("friction_feedforward", TrajectorySource(
        PiecewisePolynomial.FirstOrderHold(traj.t, table.T)))
    total = builder.AddNamedSystem("feedforward_sum", Adder(2, n))
    builder.Connect(feedforward, total.get_input_port(0))
    builder.Connect(source.get_output_port(), total.get_input_port(1))
    return total.get_output_port()


def _on_surface(samples: dict, c: np.ndarray, n: np.ndarray) -> tuple[np.ndarray, ...]:
    """Project the generated path onto the assumed board surface (the learned path lies at the
    demonstrations' contact compression; the force layer sets the depth)."""
    P = np.eye(3) - np.outer(n, n)
    p = samples["position"] - ((samples["position"] - c) @ n)[:, None] * n
    return p, samples["velocity"] @ P, samples["acceleration"] @ P


def layer_settings(scenario: Scenario, obs_model, task, centre: np.ndarray,
                   normal: np.ndarray, start: np.ndarray):
    """The force layer's settings with what it derives filled in (all but the offset's
    bound, which needs the path), and what they were derived from:
    ``(config, loop, contact threshold (N), Kalman config, stiffness (N/m))``."""
    from ..systems.force_loop import ContactLoop
    from ..world.sensing import kalman_config, measurement_age_s
    sensing = scenario.sensing_parameters
    period = scenario.control_period_s
    cfg = scenario.force_layer_config
    if cfg.derive_admittance:
        cfg.admittance_gain = scenario.force_layer.admittance_gain
    q0 = start_posture(scenario)
    kalman_cfg = kalman_config(scenario, obs_model, q0)
    noise = (filtered_noise_std(period, kalman_cfg) if sensing.has_sensor_model else 0.0)
    threshold = contact_threshold(cfg, noise)
    stiffness = contact_stiffness(scenario, cfg)
    k = float(cfg.nominal_stiffness_N_per_m if stiffness is None else stiffness)
    loop = ContactLoop(period, measurement_age_s(sensing, period), kalman_cfg,
                       float(np.mean(scenario.observer.gains)))
    d = np.asarray(start, float) - centre
    lever = float(np.linalg.norm(d - (d @ normal) * normal)) if task.path_on_surface else 0.0
    max_offset = cfg.max_offset_m
    resolved = resolve_layer_config(cfg, loop, k, search_stop(cfg, threshold),
                                    scenario.reproduction_force_goal_N, lever, lever)
    resolved.max_offset_m = max_offset         # (from the path: build_reproduction_diagram)
    return resolved, loop, threshold, kalman_cfg, k


def approach_time(cfg, loop, stiffness: float, tare_s: float, retare_s: float = 0.0) -> float:
    """The approach's duration (s) when the scenario leaves it null: the tare (the tool
    holds its standoff, in free space), the search from the standoff across the surface's
    whole uncertainty at the start point at the search speed, and the touch-down's settling
    (five time constants of the contact loop, at least ``search_delay_s``); with a re-tare
    near the surface (``retare_s`` > 0), the lift, the tare again and the second landing."""
    search = (2.0 * cfg.standoff_m - cfg.standoff_margin_m) / cfg.search_speed
    settle = max(5.0 / (cfg.admittance_gain * stiffness), cfg.search_delay_s)
    total = tare_s + search + settle + cfg.search_delay_s
    if retare_s > 0:
        ramp = cfg.search_speed / max(cfg.search_speed, cfg.max_search_speed) * cfg.lift_time_s
        land = cfg.landing_speed or cfg.search_speed
        total += (retare_s + cfg.standoff_margin_m / cfg.search_speed + 2.0 * ramp
                  + cfg.standoff_margin_m / land + settle + cfg.search_delay_s)
    return float(total)


def build_reproduction_diagram(scenario: Scenario, skill: ForceMotionSkill,
                               meshcat=None) -> ReproductionDiagram:
    """Plant, skill generator, joint trajectory, force layer, controller, observer, filter,
    ground truth and loggers for the scenario's reproduction of ``skill``."""
    rep = scenario.reproduction
    dt = scenario.simulation.time_step
    period = scenario.control_period_s
    from ..io.scenario import task_of
    task = task_of(scenario)
    c, _ = assumed_board(scenario)
    #: The direction the force layer regulates (the assumed surface's normal by default); the
    #: tool's axis is kept along -n.
    n = np.asarray(task.contact_direction(scenario), float)
    drawing_s = (scenario.demonstration.duration_s if rep.duration_s is None
                 else rep.duration_s)

    from ..world.identification import observer_friction, observer_model
    from ..world.sensing import kalman_config, measurement_age_s
    from .station import StationOptions, make_station
    builder = DiagramBuilder()
    sensing = scenario.sensing_parameters
    real = real_board_scenario(scenario)
    model = make_plant_model(scenario)
    tip = model.GetFrameByName("tool_tip")

    # The force layer's derived settings (force_loop), then the timeline: its approach
    # covers the tare and the search across the surface's uncertainty.
    obs_model = observer_model(scenario, sensing)
    provisional = Timeline(1.0, drawing_s, rep.retreat_s, dt)
    kwargs = generation_kwargs(scenario, skill, provisional)
    start = np.asarray(kwargs.get("start", skill.motion.y0), float)
    layer_cfg, loop, threshold, kalman_cfg, k_layer = layer_settings(
        scenario, obs_model, task, c, n, start)
    # A derived approach holds the standoff for the tare and re-tares near the surface; a
    # fixed one searches at once.
    derived = rep.approach_s is None
    retare = (sensing.tare_s if derived and layer_cfg.retare_near_surface
              and layer_cfg.force_feedback and rep.force_control else 0.0)
    approach = (approach_time(layer_cfg, loop, k_layer, sensing.tare_s, retare)
                if derived else rep.approach_s)
    timeline = Timeline(approach, drawing_s, rep.retreat_s, dt)
    generator = builder.AddNamedSystem("skill_generator", SkillGenerator(
        skill, timeline, **generation_kwargs(scenario, skill, timeline)))
    generation_time = generator.generation_time_s

    samples = generator.samples
    if task.path_on_surface:
        p, v, a = _on_surface(samples, c, n)
    else:       # a path in space (an approach, an insertion): as generated
        p, v, a = samples["position"], samples["velocity"], samples["acceleration"]
    kin = ChainKinematics.from_plant(model, tip)
    traj = tip_path_to_joint_trajectory(model, tip, samples["t"], p, v, a, n,
                                        start_posture(scenario), kinematics=kin)
    jacobian = kin.jacobian(traj.q)           # (once: the normal maps and the drag's)
    g, h = normal_offset_maps(kin, traj.q, n, jacobian=jacobian)
    source = builder.AddNamedSystem("joint_trajectory",
                                    TrajectorySource(traj.as_piecewise_polynomial()))
    if layer_cfg.max_offset_m is None:
        from dataclasses import replace

        from ..systems.force_loop import standoff
        lever = float(np.linalg.norm((p - c) - np.outer((p - c) @ n, n), axis=1).max())
        layer_cfg = replace(layer_cfg, max_offset_m=standoff(
            layer_cfg.surface_offset_uncertainty_m, layer_cfg.surface_tilt_uncertainty_deg,
            lever, layer_cfg.standoff_margin_m))
    if not rep.force_control:
        layer_cfg.force_feedback = False
    q_initial = traj.q[0] + g[0] * (-layer_cfg.standoff_m)
    # The filter's noise model at the start pose (the derivation above took it at the start
    # posture, before the standoff was known).
    kalman_cfg = kalman_config(scenario, obs_model, q_initial)
    noise = (filtered_noise_std(period, kalman_cfg) if sensing.has_sensor_model else 0.0)
    from ..world.scene import board_pose, contact_friction
    surface = (surface_tables(h, traj.q, p, v, c, board_pose(c, n).rotation().matrix()[:, :2],
                              measurement_age_s(sensing, period))
               if task.path_on_surface else None)
    drag = (drag_tables(jacobian, v, layer_cfg.drag_min_speed_m_s,
                        measurement_age_s(sensing, period))
            if task.path_on_surface and layer_cfg.drag_compensation else None)
    force_limit = (layer_cfg.protective_force_factor * float(np.max(samples["force"]))
                   + layer_cfg.protective_force_margin_N)
    layer = builder.AddNamedSystem("force_layer", ForceTrackingLayer(
        traj.t, g, h, n, k_layer, (timeline.drawing_start, timeline.drawing_end), layer_cfg,
        period, noise, surface=surface, hold_until_s=sensing.tare_s if derived else 0.0,
        force_limit_N=force_limit, retare_s=retare, plan=traj.samples(), drag=drag))
    compensation = observer_friction(scenario, obs_model)["friction"]
    viscous = None if compensation is None else compensation.viscous
    # The latency compensation's model: the mass matrix at the start pose, or scheduled
    # along the planned joint trajectory (known before the run; the loop's model).  Scheduled,
    # the gains hold at the lightest knot (plan_inertia).
    rbfnn = scenario.rbfnn_config
    age = measurement_age_s(sensing, period)
    if rbfnn.latency_compensation and age > 0 and rbfnn.predictor_knot_spacing_s:
        knot_times, mass_matrix = planned_mass_matrices(
            obs_model, traj.t, traj.q, rbfnn.predictor_knot_spacing_s)
        inertia = plan_inertia(mass_matrix, period, viscous)
    else:
        knot_times, mass_matrix = None, start_pose_mass_matrix(obs_model, q_initial)
        inertia = start_pose_inertia(obs_model, q_initial, period, viscous)
    gains = resolve_gains(rbfnn, inertia, period, sensing.loop_delay_cycles)
    if gains.w_bar is None:
        from dataclasses import replace

        from ..systems.rbfnn_controller import ideal_weight_bound
        gains = replace(gains, w_bar=ideal_weight_bound(obs_model, traj.samples(), gains))
    controller = builder.AddNamedSystem(f"{rep.controller}_rbfnn", CONTROLLERS[rep.controller](
        traj.samples(), gains, period, with_feedforward=True,
        initial_weights=initial_weights(obs_model, q_initial, gains, traj.samples(), sensing),
        measurement_age_s=age, mass_matrix=mass_matrix, viscous_friction=viscous,
        mass_matrix_times=knot_times))
    # The robot: friction in the plant, what it measures (current-based torque, encoders,
    # noise, latency: the sensing profile; the exact signals under "ideal"), its observer
    # and filter.  The loop reads the measured ports only; truth.* is for evaluation.
    station = make_station(scenario, builder, StationOptions(
        world=real, model=model, observer_model=obs_model, observer_friction=compensation,
        kalman=kalman_cfg, kalman_tare_s=sensing.tare_s))
    scene, plant = station.scene, station.plant
    measured = station.port("ur5.state_measured")
    filtered = station.port("tool.force_filtered")
    state = station.port("truth.state")
    applied = station.port("truth.torque_applied")
    builder.Connect(source.get_output_port(), layer.desired_state_input)
    builder.Connect(generator.desired_force_output, layer.desired_force_input)
    builder.Connect(filtered, layer.force_estimate_input)
    builder.Connect(measured, layer.measured_state_input)
    builder.Connect(layer.reference_output, controller.desired_input)
    feedforward = layer.feedforward_output
    if sensing.friction_feedforward and compensation is not None:
        feedforward = _add_friction_feedforward(builder, feedforward, traj, compensation)
    builder.Connect(feedforward, controller.feedforward_input)
    builder.Connect(measured, controller.state_input)
    builder.Connect(controller.torque_output, station.actuation_input)

    logs = {
        "state": LogVectorOutput(state, builder, dt),
        # The loop's own signals change once per control period: logged at it (held on the
        # plant's grid after the run).  The reference is the joint trajectory (known) plus
        # the layer's held correction, rebuilt after the run.
        "correction": LogVectorOutput(layer.correction_output, builder, period),
        "tau_applied": LogVectorOutput(applied, builder, period),
        "force_filtered": LogVectorOutput(filtered, builder, period),
        "tau_ext_estimate": LogVectorOutput(station.port("ur5.external_torque_estimated"),
                                            builder, period),
        "state_measured": LogVectorOutput(measured, builder, period),
        "offset": LogVectorOutput(layer.offset_output, builder, period),
        # The plane and the protective stop: the last sample is what the metrics read (the
        # plane stops updating with the drawing, the stop is latched): 10 Hz.
        "plane": LogVectorOutput(layer.plane_output, builder, 0.1),
        "protective": LogVectorOutput(layer.protective_output, builder, 0.1),
        "tare": LogVectorOutput(layer.tare_output, builder, 0.1),
        "drag": LogVectorOutput(layer.drag_output, builder, 0.1),
        # Ground truth, evaluated after the simulation (pen_contact_truth_from_log).
        "contact_forces": LogVectorOutput(station.port("truth.contact_forces"), builder, dt),
        # The network weights are large (n x nodes): logged at 10 Hz.
        "weights": LogVectorOutput(controller.weights_output, builder, 0.1),
        "leak": LogVectorOutput(controller.leak_output, builder, 0.1),
    }
    for name, sink in logs.items():
        sink.set_name(f"log_{name}")
    # The task's own evaluation of the contact (e.g. the cleaning's contact patches).
    contact_probe = task.contact_probe(real, scene)
    if contact_probe is not None:
        builder.AddNamedSystem("contact_probe", contact_probe)
        builder.Connect(station.port("truth.contact_results"),
                        contact_probe.contact_results_input)
    if meshcat is not None:
        from pydrake.geometry import MeshcatVisualizer
        MeshcatVisualizer.AddToBuilder(builder, station.port("truth.query_object"), meshcat)
    diagram = builder.Build()
    diagram.set_name("reproduction")
    return ReproductionDiagram(diagram, scene, generator, traj, layer, controller,
                               station.observer, station.kalman, logs, timeline, q_initial,
                               generation_time, path=p, station=station, kinematics=kin,
                               tip_sphere=PenTipSphere.from_scene(plant, scene.scene_graph,
                                                                  scene.pen_tip),
                               robot=station.sensing, model=model, seed=scenario.seed,
                               contact_surface=task.contact_surface(real),
                               layer_force_limit_N=force_limit, layer_config=layer_cfg,
                               tool_friction=contact_friction(scene),
                               contact_probe=contact_probe)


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
    else:       # the ideal sensing: no random sources to seed
        plant_ctx = rd.scene.plant.GetMyMutableContextFromRoot(root)
        rd.scene.plant.SetPositions(plant_ctx, rd.scene.ur5, rd.q_initial)
        rd.scene.plant.SetVelocities(plant_ctx, rd.scene.ur5, np.zeros(len(rd.q_initial)))
    sim.Initialize()
    t_end = rd.timeline.total_s
    start = time.perf_counter()
    advance(sim, t_end, progress)
    wall = time.perf_counter() - start
    data, times = {}, {}
    for name, sink in rd.logs.items():
        log = sink.FindLog(root)
        data[name] = log.data().T.copy()
        times[name] = log.sample_times()
    t, wt = times["state"], times.pop("weights")
    times.pop("leak")
    for name, ts in times.items():      # signals logged at the control period: held values
        if len(ts) != len(t):           # on the plant's time grid
            k = np.clip(np.searchsorted(ts, t + 1e-9, side="right") - 1, 0, len(ts) - 1)
            data[name] = data[name][k]
    n = len(rd.q_initial)
    data["reference"] = (rd.joint_trajectory.samples()[rd.timeline.index(t)]
                         + data.pop("correction"))
    centre, normal = (rd.contact_surface if rd.contact_surface is not None else
                      (rd.scene.X_W_board.translation(), rd.scene.board_normal))
    data["truth"] = pen_contact_truth_from_log(rd.kinematics, data["state"][:, :n],
                                               data["contact_forces"], rd.tip_sphere,
                                               centre, normal)
    contact = None if rd.contact_probe is None else rd.contact_probe.result()
    return ReproductionLogs(t=t, data=data, weights_t=wt, wall_time_s=wall, sim_time_s=t_end,
                            contact=contact)
