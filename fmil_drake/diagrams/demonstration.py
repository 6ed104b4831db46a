"""The demonstration phase (paper Sec. 2.1, Sec. 4 "demonstration and encoding", Fig. 3).

``build_demonstration_diagram`` wires the station (:mod:`fmil_drake.diagrams.station`: the
plant, friction, sensor model, momentum observer and Kalman filter on the tip force), the
teacher (a compliant Cartesian impedance drawing one LASA recording on the board with a
human-like pressing force, guiding the arm by hand: it reads the station's ``truth.`` ports),
the simulator's contact ground truth, and loggers.  ``record_demonstration`` simulates it and turns
the logs into a :class:`~fmil_drake.io.demonstrations.Demonstration`.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from pydrake.common import RandomGenerator
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.primitives import MatrixGain

from ..io.demonstrations import Demonstration
from ..io.scenario import Scenario, teaching_scenario
from ..systems.contact_truth import TRUTH_FIELDS, PenContactTruth
from ..systems.force_kalman_filter import ForceKalmanFilter
from ..systems.momentum_observer import MomentumObserver
from ..systems.teacher import CartesianImpedanceTeacher
from ..world.kinematics import solve_tip_ik
from ..world.posture import start_posture
from ..world.scene import SceneHandles, make_plant_model, true_contact_stiffness
from ..world.teacher_plan import teacher_path
from ..world.teaching import TeachingPath
from .signal_logs import LoggedSignal, log_signals, read_logs


@dataclass
class DemonstrationDiagram:
    diagram: Diagram
    scene: SceneHandles
    model: MultibodyPlant
    path: TeachingPath
    q_start: np.ndarray
    teacher: CartesianImpedanceTeacher
    observer: MomentumObserver
    kalman: ForceKalmanFilter
    #: Each logged signal's logger and rows (:mod:`.signal_logs`).
    logs: dict[str, LoggedSignal]
    shape: str
    recording: int
    #: The sensing profile's friction and sensor model (fmil_drake.world.sensing.RobotSensing).
    robot: object = None
    #: The contact plane (centre, outward normal) the ground truth measures the tip against
    #: (:meth:`~fmil_drake.tasks.Task.contact_surface`; None: the scene's board).
    contact_surface: tuple = None
    #: The station (fmil_drake.world.station.Station): plant, sensing, observer, filter.
    station: object = None


def teacher_period(scenario: Scenario) -> float:
    """The simulated teacher's update period: the control period, capped at
    ``teacher.max_period_s`` and kept a whole multiple of the plant step."""
    dt = scenario.simulation.time_step
    period = min(scenario.control_period_s, scenario.teacher.max_period_s)
    return max(dt, dt * int(round(period / dt)))


def teacher_friction(
    scenario: Scenario, model, path: TeachingPath, normal, q_start, count: int = 5
) -> dict:
    """What the teacher matches its stiffness to (:func:`~fmil_drake.systems.teacher.
    friction_matched`): the sensing profile's breakaway friction per joint (its Coulomb and
    offset torques: what a hand guiding the arm feels) and ``count`` poses along its path.
    Empty without friction or without the teacher's lag limits."""
    p, c = scenario.sensing_parameters, scenario.teacher
    if not p.has_friction or (c.friction_lag_m is None and c.friction_tilt_deg is None):
        return {}
    tip = model.GetFrameByName("tool_tip")
    poses, q = [], q_start
    for k in np.linspace(0, len(path.t) - 1, count + 1).astype(int)[1:]:
        q = solve_tip_ik(model, tip, path.position[k], normal, q)
        poses.append(q)
    return {"breakaway": np.abs(p.coulomb_friction) + np.abs(p.friction_offset), "poses": poses}


def build_demonstration_diagram(
    scenario: Scenario, recording: int = 0, observer_model: MultibodyPlant | None = None
) -> DemonstrationDiagram:
    """Plant + teacher + observer + Kalman filter + ground truth + loggers for one recording.

    ``observer_model`` (default: an exact model of the robot) lets the observer run on a model
    that differs from the simulated plant.  ``scenario.sensor_noise`` adds Gaussian noise to the
    q, v the robot measures (the station's).
    """
    from ..io.scenario import task_of
    from .station import FROM_SCENARIO, StationOptions, make_station

    builder = DiagramBuilder()
    teaching = teaching_scenario(scenario)
    model = make_plant_model(scenario.cell())
    dt = scenario.simulation.time_step
    path = teacher_path(scenario.teaching_slice(), recording)
    n = teaching.board_normal
    q_start = solve_tip_ik(
        model,
        model.GetFrameByName("tool_tip"),
        path.position[0],
        n,
        start_posture(scenario.teaching_slice()),
    )

    # The robot (the sensing profile: friction in the plant, current-based torque, encoders,
    # noise, latency; the exact signals under "ideal"), its observer and filter.
    station = make_station(
        scenario,
        builder,
        StationOptions(
            world=teaching,
            model=model,
            kalman_pose=q_start,
            observer_model=FROM_SCENARIO if observer_model is None else observer_model,
        ),
    )
    scene, plant = station.scene, station.plant
    teacher = builder.AddNamedSystem(
        "teacher",
        CartesianImpedanceTeacher(
            model,
            model.GetFrameByName("tool_tip"),
            n,
            path.t,
            path.position + np.outer(path.lift, n),
            path.velocity,
            path.force,
            q_start,
            scenario.teacher,
            true_contact_stiffness(scene),
            teacher_period(scenario),
            **teacher_friction(scenario, model, path, n, q_start),
            # The hand feels the joints' friction as it moves the arm (the plant's own).
            friction=station.sensing.simulated_friction,
        ),
    )
    # The teacher guides the arm by hand: it feels its true motion (and, below, the pen's
    # pressure) through the station's truth ports.
    state = station.port("truth.state")
    builder.Connect(state, teacher.state_input)
    builder.Connect(teacher.torque_output, station.actuation_input)

    truth = builder.AddNamedSystem(
        "contact_truth",
        PenContactTruth(
            plant, scene.pen_tip.body().index(), scene.board_surface.body().index(), n
        ),
    )
    builder.Connect(station.port("truth.contact_results"), truth.contact_results_input)
    # The teacher's hand feels the pen's pressure (not the robot: nothing records this path).
    felt = builder.AddNamedSystem(
        "teacher_feel", MatrixGain(np.eye(len(TRUTH_FIELDS))[[TRUTH_FIELDS.index("normal_force")]])
    )
    builder.Connect(truth.truth_output, felt.get_input_port())
    builder.Connect(felt.get_output_port(), teacher.felt_force_input)

    signals = {
        name: (station.port(port), dt)
        for name, port in (
            ("state", "truth.state"),
            ("tau_applied", "truth.torque_applied"),
            ("tau_measured", "ur5.torque_measured"),
            ("tau_ext_estimate", "ur5.external_torque_estimated"),
            ("tau_ext_true", "truth.contact_forces"),
            ("force_estimate", "tool.force_estimated"),
            ("force_filtered", "tool.force_filtered"),
        )
    }
    signals["force_command"] = (teacher.force_command_output, dt)
    logs = log_signals(builder, signals)  # one logger for the plant step's signals
    diagram = builder.Build()
    diagram.set_name("demonstration")
    return DemonstrationDiagram(
        diagram,
        scene,
        model,
        path,
        q_start,
        teacher,
        station.observer,
        station.kalman,
        logs,
        task_of(scenario).demonstration_label(scenario),
        recording,
        station.sensing,
        task_of(scenario).contact_surface(teaching),
        station,
    )


@dataclass
class SimulationLogs:
    """Logged signals (each (T, width)) on a common time grid, plus the timing."""

    t: np.ndarray
    data: dict[str, np.ndarray]
    wall_time_s: float

    @property
    def realtime_factor(self) -> float:
        return float(self.t[-1] - self.t[0]) / self.wall_time_s


def advance(sim: Simulator, t_end: float, progress=None, chunks: int = 20) -> None:
    """``sim.AdvanceTo(t_end)``, reporting ``progress(t, t_end)`` every ``t_end / chunks``."""
    if progress is None:
        sim.AdvanceTo(t_end)
        return
    t = sim.get_context().get_time()
    step = max(t_end / chunks, 1e-3)
    while t < t_end - 1e-9:
        t = min(t + step, t_end)
        sim.AdvanceTo(t)
        progress(t, t_end)


def start_at_rest(diagram, context, scene, q, robot=None, model=None, seed: int = 0) -> None:
    """Seed the diagram's random sources, put the arm at rest at ``q`` and, with a sensing
    ``robot``, start its measurements there (holding the arm against gravity)."""
    diagram.SetRandomContext(context, RandomGenerator(seed))
    plant_ctx = scene.plant.GetMyMutableContextFromRoot(context)
    scene.plant.SetPositions(plant_ctx, scene.ur5, q)
    scene.plant.SetVelocities(plant_ctx, scene.ur5, np.zeros(len(q)))
    if robot is not None:
        from ..world.sensing import holding_torque

        robot.set_initial_measurements(
            diagram, context, np.concatenate([q, np.zeros(len(q))]), holding_torque(model, q)
        )


def simulate(
    dd: DemonstrationDiagram, scenario: Scenario, end_time: float | None = None, progress=None
) -> SimulationLogs:
    """Run the demonstration diagram from the start pose (at rest) to ``end_time``."""
    sim = Simulator(dd.diagram)
    context = sim.get_mutable_context()
    start_at_rest(dd.diagram, context, dd.scene, dd.q_start, dd.robot, dd.model, scenario.seed)
    sim.Initialize()
    t_end = float(dd.path.t[-1]) if end_time is None else end_time
    start = time.perf_counter()
    advance(sim, t_end, progress)
    wall = time.perf_counter() - start
    data, times = read_logs(dd.logs, context)
    return SimulationLogs(t=times["state"], data=data, wall_time_s=wall)


def to_demonstration(dd: DemonstrationDiagram, logs: SimulationLogs) -> Demonstration:
    """The recorded demonstration: measured signals, FK tip pose, estimates, ground truth."""
    model, nq = dd.model, dd.model.num_positions()
    ctx = model.CreateDefaultContext()
    tip = model.GetFrameByName("tool_tip")
    q = logs.data["state"][:, :nq]
    positions = np.empty((len(q), 3))
    axes = np.empty((len(q), 3))
    for i, qi in enumerate(q):
        model.SetPositions(ctx, qi)
        X = model.CalcRelativeTransform(ctx, model.world_frame(), tip)
        positions[i] = X.translation()
        axes[i] = X.rotation().matrix()[:, 2]
    n = dd.scene.board_normal
    # Ground truth from the logged generalized contact forces (no Python per step for it;
    # equal to the per-step ContactResults reading, tests/test_contact_truth.py).
    from ..systems.contact_truth import PenTipSphere, pen_contact_truth_from_log
    from ..world.trajectory import ChainKinematics

    kin = ChainKinematics.from_plant(model, tip)
    sphere = PenTipSphere.from_scene(dd.scene.plant, dd.scene.scene_graph, dd.scene.pen_tip)
    centre, normal = (
        dd.contact_surface
        if dd.contact_surface is not None
        else (dd.scene.X_W_board.translation(), dd.scene.board_normal)
    )
    truth = pen_contact_truth_from_log(kin, q, logs.data["tau_ext_true"], sphere, centre, normal)
    logs.data["truth"] = truth
    filtered = logs.data["force_filtered"]
    return Demonstration(
        shape=dd.shape,
        recording=dd.recording,
        t=logs.t,
        q=q,
        v=logs.data["state"][:, nq:],
        tau_applied=logs.data["tau_applied"],
        tip_position=positions,
        tip_axis=axes,
        tau_ext_estimate=logs.data["tau_ext_estimate"],
        force_estimate=logs.data["force_estimate"],
        force_filtered=filtered,
        pressing_force=filtered @ n,
        force_command=logs.data["force_command"][:, 0],
        true_force=truth[:, :3],
        true_pressing_force=truth[:, 3],
        in_contact=truth[:, 5] > 0.5,
        board_center=np.asarray(dd.scene.X_W_board.translation()),
        board_normal=np.asarray(n),
    )


def record_demonstration(
    scenario: Scenario,
    recording: int = 0,
    observer_model: MultibodyPlant | None = None,
    progress=None,
) -> tuple[Demonstration, SimulationLogs]:
    """Build, simulate and record one demonstration (and return the raw logs too)."""
    dd = build_demonstration_diagram(scenario, recording, observer_model)
    logs = simulate(dd, scenario, progress=progress)
    return to_demonstration(dd, logs), logs
