"""Scenario files: YAML loaded into dataclasses, unknown keys rejected, values validated.

The fields listed in ``shared/CONTRACT.md`` (demonstration, board, force, obstacles, d_min_m,
seed) are the public interface; the other sections configure the simulation and the
controllers and all have working defaults.  Units are SI everywhere.

>>> from fmil_drake.io.scenario import load_scenario
>>> s = load_scenario("my_scenario.yaml")          # doctest: +SKIP
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass, field, fields, replace
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..geometry import COVER_SPLITS as COVER_SPLITS  # re-exported: its old place
from ..geometry import (
    box_envelope_radius,
    box_sphere_cover,
    cylinder_envelope_radius,
    cylinder_sphere_cover,
)
from ..learning import SkillConfig
from ..learning.skill import check_skill_config
from ..paths import scenarios_dir
from ..systems.force_kalman_filter import KalmanConfig
from ..systems.force_layer import ForceLayerConfig, compression_curve_arrays
from ..systems.momentum_observer import ObserverConfig
from ..systems.rbfnn_config import RBFNNConfig
from ..systems.rbfnn_gains import MAX_P2_RATIO
from ..systems.teacher import TeacherConfig
from ..tasks.registry import get_task, reserve_names, task_config_type, task_names
from .events import (
    GoalMoveEvent,
    ObstacleMoveEvent,
    PushEvent,
    SurfaceMoveEvent,
    event_kind,
    validate_events,
)
from .settings import (
    MAX_CONTROL_PERIOD_S,
    PROFILE_CONTROLLER,
    PROFILE_PERIOD_S,
    ChecksConfig,
    ForceProfileConfig,
    IdentificationConfig,
    SensingConfig,
    SensingParameters,
    resolve,
)
from .typed_yaml import NAMED_BY, SECTION_TYPE, from_dict, load_yaml, read_user_file

#: The paper's start configuration q(0) (Sec. 5.1), as printed.  Its joint sign convention and
#: base placement are not published; in Universal Robots' DH convention (ours) no sign/offset
#: mapping we tried puts it in front of a board at the paper's obstacle positions, so it is kept
#: for reference only (docs/DESIGN.md, "Joint convention").
PAPER_Q0 = [0.657, 1.195, 0.392, 0.768, 1.571, 0.0]
#: Our default start: an elbow-up "ready" pose with the pen perpendicular to the default board,
#: 0.10 m in front of its centre (solved once with fmil_drake.world.kinematics.solve_tip_ik).
READY_Q0 = [1.254, -0.964, -2.391, 0.213, 0.317, 0.0]


@dataclass
class DemonstrationConfig:
    #: A LASA handwriting shape name (e.g. GShape), or a path to a recorded demonstration (.npz).
    shape: str = "GShape"
    #: How many of the shape's human recordings to demonstrate.
    n_demos: int = 3
    #: Drawing time of one demonstration.
    duration_s: float = 30.0
    #: "avoid": the obstacles are there while teaching and the teacher steers the arm and tool
    #: around them (paper Fig. 8b); "absent": they appear only for the reproduction.
    obstacles: str = "avoid"


@dataclass
class BoardConfig:
    #: Whiteboard surface centre in the robot base frame.
    center: list[float] = field(default_factory=lambda: [0.45, 0.10, 0.45])
    #: Outward normal of the writing surface (normalized on load).
    normal: list[float] = field(default_factory=lambda: [-1.0, 0.0, 0.0])
    #: The shape is scaled to this width on the board.
    drawing_width_m: float = 0.20


@dataclass
class ForceConfig:
    #: Desired pen pressing force during drawing.
    goal_N: float = 10.0


def obstacle_covers(obstacles) -> tuple[list[tuple[np.ndarray, float]], np.ndarray]:
    """Every obstacle's sphere cover (:meth:`ObstacleConfig.cover`) in one list, and the index
    of the obstacle each sphere belongs to."""
    spheres, owner = [], []
    for i, ob in enumerate(obstacles):
        cov = ob.cover()
        spheres += cov
        owner += [i] * len(cov)
    return spheres, np.asarray(owner, dtype=int)


@dataclass
class BoxObstacleConfig:
    """A box: centre (m), edge lengths (m) and roll-pitch-yaw (deg) in the robot base frame."""

    center: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    size: list[float] = field(default_factory=lambda: [0.1, 0.1, 0.1])
    rpy_deg: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])


@dataclass
class CylinderObstacleConfig:
    """A cylinder: centre (m), radius and length (m), axis direction (normalized on load)."""

    center: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    radius: float = 0.03
    length: float = 0.2
    axis: list[float] = field(default_factory=lambda: [0.0, 0.0, 1.0])


@dataclass
class ObstacleConfig:
    """One obstacle: a sphere (``center`` and ``radius``), or a ``box``, or a ``cylinder``.

    Clearance is checked against the true shape (Drake's signed distances); the refinement
    plans around its spherical envelope (:meth:`envelope`; paper Sec. 5.1, rule 4)."""

    center: list[float] | None = None
    radius: float | None = None
    box: BoxObstacleConfig | None = None
    cylinder: CylinderObstacleConfig | None = None

    @property
    def kind(self) -> str:
        return (
            "box"
            if self.box is not None
            else "cylinder"
            if self.cylinder is not None
            else "sphere"
        )

    def cover(self) -> list[tuple[np.ndarray, float]]:
        """Spheres (centre, radius) that together hold the shape: the sphere itself; a
        cylinder's spheres along its axis; a box's grid of cells, each in its circumscribed
        sphere.  Cells are about the shape's smallest size, but at most ``COVER_SPLITS`` per
        side (a long thin shape is not one huge sphere, nor hundreds of small ones).  The
        refinement plans around these (paper rule 4, spherical envelopes); the checks measure
        the true shape (:mod:`fmil_drake.geometry`)."""
        if self.box is not None:
            return box_sphere_cover(self.box.center, self.box.size, self.box.rpy_deg)
        if self.cylinder is not None:
            c = self.cylinder
            return cylinder_sphere_cover(c.center, c.radius, c.length, c.axis)
        return [(np.asarray(self.center, float), float(self.radius))]

    def envelope(self) -> tuple[list[float], float]:
        """Centre and radius of the smallest sphere about the shape's centre that holds it."""
        if self.box is not None:
            return list(self.box.center), box_envelope_radius(self.box.size)
        if self.cylinder is not None:
            c = self.cylinder
            return list(c.center), cylinder_envelope_radius(c.radius, c.length)
        return list(self.center), float(self.radius)


@dataclass
class EventConfig:
    """One entry of ``events:`` (:mod:`fmil_drake.io.events`): its time on the reproduction's
    clock and exactly one kind."""

    at_s: float = 0.0
    push: PushEvent | None = None
    obstacle_appears: ObstacleConfig | None = None
    obstacle_moves: ObstacleMoveEvent | None = None
    goal_moves: GoalMoveEvent | None = None
    surface_moves: SurfaceMoveEvent | None = None

    @property
    def kind(self) -> str:
        return event_kind(self)


@dataclass
class RobotConfig:
    #: The UR5's posture hint (rad): kept where the drawing's start pose it leads to clears
    #: the surface and the obstacles, else (and when null) the start posture is found by
    #: inverse kinematics (:mod:`fmil_drake.world.posture`).
    q0: list[float] | None = field(default_factory=lambda: list(READY_Q0))


@dataclass
class SimulationConfig:
    #: Discrete MultibodyPlant period (s); every discrete system runs at this period.
    time_step: float = 1e-3
    #: "point" or "hydroelastic_with_fallback" (see docs/DESIGN.md, "Contact model").
    contact_model: str = "point"
    #: Drake's discrete contact solver approximation: "lagged" (Drake's recommended one, and
    #: its default), "similar" or "sap".  "sap" and "similar" make a sliding contact glide
    #: above the surface (Drake's DiscreteContactApproximation docs): the sliding pen then
    #: floats, losing contact at light forces (docs/DESIGN.md, "Contact model").
    discrete_contact_approximation: str = "lagged"


#: The control period of the default ``sensing.profile`` (e-series): 2 ms, 500 Hz.  With
#: ``control.period_s`` null the period is the profile's
#: (:data:`~fmil_drake.io.settings.PROFILE_PERIOD_S`: ideal 1 ms, e-series 2 ms, cb3 8 ms).
DEFAULT_CONTROL_PERIOD_S = PROFILE_PERIOD_S["e-series"]


def _with_profile_defaults(config, profile: str, section: str):
    """A copy of ``config`` (the scenario's ``section``) with its null fields that
    :data:`PROFILE_CONTROLLER` names for the profile set to the profile's values (an unknown
    profile: the default one's; ``sensing.profile`` itself is checked by the validation)."""
    import copy

    table = PROFILE_CONTROLLER.get(profile, PROFILE_CONTROLLER[SensingConfig.profile])[section]
    out = copy.deepcopy(config)
    for name, value in table.items():
        if getattr(out, name) is None:
            setattr(out, name, value)
    return out


@dataclass
class ControlConfig:
    """The robot controller's rate (the plant's physics step is ``simulation.time_step``)."""

    #: Period (s) of the observer, Kalman filter, force layer, controller and teacher: they
    #: update once per period and their outputs are held in between.  A whole multiple of
    #: ``simulation.time_step``; null: the sensing profile's (ideal 0.001, e-series 0.002,
    #: cb3 0.008).
    period_s: float | None = None


@dataclass
class BaselinePressConfig:
    """The baseline press of the foundation demo (Drake's JointStiffnessController)."""

    #: Joint stiffness (N m / rad) of the six joints.
    kp: list[float] = field(default_factory=lambda: [400.0, 400.0, 300.0, 60.0, 60.0, 10.0])
    #: Damping ratio of each joint's stiffness with respect to its diagonal inertia.
    damping_ratio: float = 1.0
    #: Time to move from q0 to the approach pose (s), then to the surface.
    approach_time_s: float = 2.0
    #: Stand-off of the approach pose from the board along its normal (m).
    approach_standoff_m: float = 0.02
    touch_time_s: float = 1.0
    #: Force ramp duration and hold duration once touching (s).
    ramp_time_s: float = 1.0
    hold_time_s: float = 5.0


@dataclass
class SensorNoiseConfig:
    """Gaussian noise on the joint measurements the observer sees (robustness studies)."""

    q_std: float = 0.0
    v_std: float = 0.0


@dataclass
class RhythmChange:
    """From ``at_s`` into the skill's working phase on, the loop's new amplitude and/or
    frequency (null: unchanged)."""

    at_s: float = 0.0
    amplitude: float | None = None
    frequency_scale: float | None = None


@dataclass
class RhythmModulationConfig:
    """The learned loop's size and frequency in the reproduction (a skill learned with
    ``skill.rhythm.enabled``): relative to the demonstrated loop, changed while it runs by
    ``changes``, each blended in over ``change_s`` (a raised cosine: a step in the loop's
    forcing would be a step in the tool's acceleration, some 4 m/s^2 for a quarter more
    amplitude on the packaged loop)."""

    amplitude: float = 1.0
    frequency_scale: float = 1.0
    changes: list[RhythmChange] = field(default_factory=list)
    change_s: float = 1.0

    @property
    def is_default(self) -> bool:
        return self.amplitude == 1.0 and self.frequency_scale == 1.0 and not self.changes

    def values(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Amplitude and frequency scale (T,) at times ``t`` of the working phase."""
        t = np.asarray(t, float)
        amp = np.full(len(t), float(self.amplitude))
        freq = np.full(len(t), float(self.frequency_scale))

        def blended(values, at, new):
            # From the value just before the change to the new one, over change_s.
            k = int(np.searchsorted(t, at))
            before = values[max(k - 1, 0)]
            u = (
                np.clip((t - at) / self.change_s, 0.0, 1.0)
                if self.change_s > 0
                else np.ones_like(t)
            )
            w = 0.5 - 0.5 * np.cos(np.pi * u)
            return np.where(t >= at, before + w * (new - before), values)

        for c in sorted(self.changes, key=lambda c: c.at_s):
            if c.amplitude is not None:
                amp = blended(amp, c.at_s, float(c.amplitude))
            if c.frequency_scale is not None:
                freq = blended(freq, c.at_s, float(c.frequency_scale))
        return amp, freq


@dataclass
class ReproductionConfig:
    """How the learned skill is reproduced (defaults: the demonstrated drawing, same board)."""

    #: A registered controller (:data:`fmil_drake.systems.controllers.CONTROLLERS`): "adaptive"
    #: (paper Sec. 3.2), "conventional" RBFNN (Fig. 6d), "computed_torque" (Drake's
    #: InverseDynamicsController on the nominal model) or an ablation.
    controller: str = "adaptive"
    #: Force tracking from the sensorless estimate; false = plain position control (Fig. 10a).
    force_control: bool = True
    #: Drawing time (s); null: the demonstrations' duration.
    duration_s: float | None = None
    #: Pressing-force goal (N); null: force.goal_N.
    force_goal_N: float | None = None
    #: The drawing moved on the board (board-frame in-plane x, y; m) and scaled about the
    #: board centre (paper Fig. 5).
    shift_m: list[float] = field(default_factory=lambda: [0.0, 0.0])
    scale: float = 1.0
    #: The real board sits this far off the assumed one along its normal (m, positive: nearer
    #: the robot); paper Fig. 10, uncertain surface.
    board_offset_m: float = 0.0
    #: ... and tilted by this angle (deg) about the board's in-plane x axis through its
    #: centre (horizontal on a wall board; positive tips its top toward the robot), also
    #: unknown to the skill (paper Fig. 10).
    board_tilt_deg: float = 0.0
    #: ... and by this angle (deg) about the board's in-plane y axis through its centre.
    board_tilt_y_deg: float = 0.0
    #: BLS refinement around the scenario's obstacles (false: the plain skill, for comparison).
    obstacle_refinement: bool = True
    #: The skill stepped in the loop (fmil_drake.systems.online_generator: the DMPs at the
    #: control rate, the joint reference solved online) instead of served from the plan's
    #: samples; null: online where the scenario has events.
    online: bool | None = None
    #: Online: the skill waits while the tool is held back or pushed (phase stopping); the
    #: phase's rate is 1 / (1 + gain e^2), e the largest excess of the loop's errors over
    #: their bounds (fmil_drake.systems.phase_coupling): the joints' and the tip's over the
    #: verdict's (checks.max_joint_error_rad, max_tip_path_error_m), the force estimate's
    #: over phase_coupling_sigmas x the verdict's force RMSE bound, a detected push (see
    #: push_detection: while it lasts the force layer holds its offset too).
    phase_coupling: bool = True
    phase_coupling_gain: float = 9.0
    phase_coupling_sigmas: float = 3.0
    #: Online: a push elsewhere on the arm told from a tip force by the observer's residual
    #: (fmil_drake.systems.push_detector); while it lasts (and push_release_s after, at most
    #: push_max_hold_s) the force layer holds its offset instead of following the estimate
    #: the push corrupts.  The bound per joint: push_residual_sigmas x the identified model's
    #: residual RMS, at least push_residual_floor_Nm.  The phase coupling detects pushes
    #: too; this switch holds the layer without it.
    push_detection: bool = False
    push_residual_sigmas: float = 5.0
    push_residual_floor_Nm: float = 0.3
    push_release_s: float = 0.3
    push_max_hold_s: float = 2.0
    #: Online: an obstacle perception reports while the skill runs (obstacle_appears) has the
    #: remainder re-planned around it; the new plan takes over this long (s, simulated) after
    #: the report, the old one in force until then: the reaction time allowed the robot's
    #: planner (three frames of a 30 Hz camera).  The re-planning's measured compute (its
    #: thread's CPU time) is held to it (the verdict's replan_latency); its wall time, which
    #: other processes on a shared machine inflate, is reported as response_latency_s.
    replan_latency_s: float = 0.1
    #: The refinement clears the whole arm and tool by d_min_m plus this margin (what the
    #: controller's tracking error may take off it); the checks then hold d_min_m itself.
    clearance_margin_m: float = 0.005
    #: Time over the start point before drawing (the pen finds the board), and after it.
    #: Null: derived (:func:`fmil_drake.diagrams.reproduction.approach_time`): the tare, the
    #: search across the whole surface uncertainty at the derived search speed, and the
    #: touch-down's settling, and the re-tare near the surface.  A number: the tool searches
    #: from its standoff at once for that long (a short approach for a known surface).
    approach_s: float | None = None
    retreat_s: float = 0.5
    #: The learned loop's amplitude and frequency (skills with ``skill.rhythm.enabled``).
    rhythm: RhythmModulationConfig = field(default_factory=RhythmModulationConfig)


def _task_config_type(name: str) -> type:
    return task_config_type(name)


@dataclass
class Scenario:
    demonstration: DemonstrationConfig = field(default_factory=DemonstrationConfig)
    board: BoardConfig = field(default_factory=BoardConfig)
    force: ForceConfig = field(default_factory=ForceConfig)
    obstacles: list[ObstacleConfig] = field(default_factory=list)
    #: What happens while the skill runs (a push on a link; :mod:`fmil_drake.io.events`).
    events: list[EventConfig] = field(default_factory=list)
    #: Required clearance from every obstacle (m).
    d_min_m: float = 0.06
    seed: int = 0
    robot: RobotConfig = field(default_factory=RobotConfig)
    simulation: SimulationConfig = field(default_factory=SimulationConfig)
    baseline: BaselinePressConfig = field(default_factory=BaselinePressConfig)
    observer: ObserverConfig = field(default_factory=ObserverConfig)
    kalman: KalmanConfig = field(default_factory=KalmanConfig)
    teacher: TeacherConfig = field(default_factory=TeacherConfig)
    force_profile: ForceProfileConfig = field(default_factory=ForceProfileConfig)
    sensor_noise: SensorNoiseConfig = field(default_factory=SensorNoiseConfig)
    #: Learning settings (paper defaults: 200 basis functions, alpha 60, beta 15).  "uniform"
    #: spatial scaling lets a moved and scaled drawing keep its shape (Fig. 5).
    skill: SkillConfig = field(default_factory=lambda: SkillConfig(spatial_scaling="uniform"))
    reproduction: ReproductionConfig = field(default_factory=ReproductionConfig)
    force_layer: ForceLayerConfig = field(default_factory=ForceLayerConfig)
    rbfnn: RBFNNConfig = field(default_factory=RBFNNConfig)
    #: The limits every run is held to: scene checks before simulating, the verdict after.
    checks: ChecksConfig = field(default_factory=ChecksConfig)
    control: ControlConfig = field(default_factory=ControlConfig)
    #: The UR5 with a real controller's sensing (fmil_drake/world/sensing.py): ideal | e-series |
    #: cb3.
    sensing: SensingConfig = field(default_factory=SensingConfig)
    #: ``fmil-drake identify``'s excitation and fit (fmil_drake/world/identification.py).
    identification: IdentificationConfig = field(default_factory=IdentificationConfig)
    #: What the skill does (:mod:`fmil_drake.tasks`): drawing | cleaning | ...  The task's own
    #: settings are in a section named after it (``cleaning: {pattern: zigzag}``).
    task: str = "drawing"
    #: That section (the task's ``Config``; None: its defaults).  Not a YAML key of its own:
    #: it is read from and written to the section the ``task`` field names.
    task_config: object = field(
        default=None,
        init=False,
        repr=False,
        compare=False,
        metadata={NAMED_BY: "task", SECTION_TYPE: _task_config_type},
    )

    @property
    def reproduction_force_goal_N(self) -> float:
        """The reproduction's pressing-force goal: ``reproduction.force_goal_N``, or the
        demonstrated ``force.goal_N``."""
        goal = self.reproduction.force_goal_N
        return self.force.goal_N if goal is None else float(goal)

    @property
    def control_period_s(self) -> float:
        """The controller's period (``control.period_s``, or the sensing profile's)."""
        p = self.control.period_s
        if p is None:
            return PROFILE_PERIOD_S.get(self.sensing.profile, DEFAULT_CONTROL_PERIOD_S)
        return float(p)

    @property
    def rbfnn_config(self) -> RBFNNConfig:
        """``rbfnn`` with the fields it leaves null that follow the sensing profile filled in
        (:data:`~fmil_drake.io.settings.PROFILE_CONTROLLER`): what the controller is built
        from."""
        return _with_profile_defaults(self.rbfnn, self.sensing.profile, "rbfnn")

    @property
    def force_layer_config(self) -> ForceLayerConfig:
        """``force_layer`` with the fields it leaves null that follow the sensing profile
        filled in (:data:`~fmil_drake.io.settings.PROFILE_CONTROLLER`), and the contact
        stiffness prior, where null, the task's tool's at the reproduction's force goal."""
        out = _with_profile_defaults(self.force_layer, self.sensing.profile, "force_layer")
        if self.force_layer.derive_admittance:  # (null: derived from the contact loop)
            out.admittance_gain = self.force_layer.admittance_gain
        if out.nominal_stiffness_N_per_m is None:
            out.nominal_stiffness_N_per_m = float(
                task_of(self).stiffness_prior(self, self.reproduction_force_goal_N)
            )
        return out

    @property
    def sensing_parameters(self) -> SensingParameters:
        """The sensing profile with the scenario's overrides
        (:func:`~fmil_drake.io.settings.resolve`)."""
        return resolve(self.sensing)

    @property
    def board_normal(self) -> np.ndarray:
        """Unit outward normal of the writing surface."""
        n = np.asarray(self.board.normal, float)
        return n / np.linalg.norm(n)

    # The slices the world layer is given (below): built from this scenario as it stands (a
    # resolved one: :func:`resolve_scenario`).
    def cell(self) -> Cell:
        """The physical work cell (:class:`Cell`)."""
        return scenario_cell(self)

    def sensing_slice(self) -> Sensing:
        """The sensing, observer and filter settings (:class:`Sensing`)."""
        return scenario_sensing(self)

    def teaching_slice(self) -> Teaching:
        """The taught task in its cell (:class:`Teaching`)."""
        return scenario_teaching(self)

    def identification_slice(self) -> Identification:
        """What the identification needs (:class:`Identification`)."""
        return scenario_identification(self)


#: A task may not take the name of one of the scenario's own sections.
reserve_names(f.name for f in fields(Scenario))


# ---------------------------------------------------------------------------------------------
# Slices: what the world layer is given instead of the whole scenario
# ---------------------------------------------------------------------------------------------
# A world function (fmil_drake/world/) reads only the sections it is handed, taken from a
# resolved scenario (:func:`resolve_scenario`): it cannot read a property the load did not
# resolve, nor a section it does not use (tests/test_layout.py).  The slices are frozen; a
# variant world (the board moved away, no obstacles) is ``dataclasses.replace`` on a slice.
# What only the task knows (its fixture, its taught paths) comes bound to the scenario it was
# sliced from, as a callable; the ``*_key`` fields hold the plain data it depends on.


def _json(data) -> str:
    import json

    from .typed_yaml import to_dict

    return json.dumps(to_dict(data), sort_keys=True, default=str)


@dataclass(frozen=True)
class Cell:
    """The physical work cell: the robot, the work surface, the obstacles and the clearance
    they need, the task's tool and fixture, and the plant's simulation settings."""

    robot: RobotConfig
    board: BoardConfig
    obstacles: tuple[ObstacleConfig, ...]
    d_min_m: float
    simulation: SimulationConfig
    #: The task's name, its tool model (URL) and its section as plain data (JSON).
    task: str
    tool_url: str
    task_key: str
    #: Along which the tool presses (the task's ``contact_direction``: unit vector).
    contact_direction: tuple[float, float, float]
    #: The tool's roll about its own axis is free (``Task.tool_roll_free``); the task's path
    #: lies on the surface (``Task.path_on_surface``).
    tool_roll_free: bool
    path_on_surface: bool
    #: ``fixture(plant, parser, board)``: the task's fixture added to the plant about
    #: ``board`` (a :class:`BoardConfig`: the cell's, or a moved one).
    fixture: object = field(default=None, compare=False, repr=False)
    #: How error messages name the scenario (:func:`scenario_label`).
    label: str = field(default="scenario", compare=False)

    @property
    def board_normal(self) -> np.ndarray:
        """Unit outward normal of the work surface."""
        n = np.asarray(self.board.normal, float)
        return n / np.linalg.norm(n)

    def key(self) -> str:
        """The cell's content as JSON (cache keys)."""
        return _json(
            [
                self.robot,
                self.board,
                list(self.obstacles),
                self.d_min_m,
                self.simulation,
                self.task,
                self.tool_url,
                self.task_key,
                list(self.contact_direction),
                self.tool_roll_free,
                self.path_on_surface,
            ]
        )


@dataclass(frozen=True)
class Sensing:
    """What the robot's sensing and the observer and filter on it are built from: the
    resolved sensing profile (:class:`~fmil_drake.io.settings.SensingParameters`), the control
    period, the plant step, the observer, Kalman and extra-noise sections, and the seed."""

    profile: str
    parameters: SensingParameters
    control_period_s: float
    time_step: float
    observer: ObserverConfig
    kalman: KalmanConfig
    sensor_noise: SensorNoiseConfig
    seed: int
    #: The one posture model quantities are sized at (``robot.q0``, or the ready posture
    #: where it is null): the same in every world the scenario builds.
    reference_posture: tuple[float, ...]

    def key(self) -> str:
        """The content as JSON (cache keys)."""
        return _json(
            [
                self.profile,
                self.parameters,
                self.control_period_s,
                self.time_step,
                self.observer,
                self.kalman,
                self.sensor_noise,
                self.seed,
                list(self.reference_posture),
            ]
        )


@dataclass(frozen=True)
class Teaching:
    """The taught task in its cell: what the start posture is solved for
    (:mod:`fmil_drake.world.posture`) and what the teacher draws
    (:mod:`fmil_drake.world.teacher_plan`)."""

    #: The scenario's cell, and the one the demonstrations are taught in (without the
    #: obstacles when ``demonstration.obstacles`` is "absent").
    cell: Cell
    taught: Cell
    demonstration: DemonstrationConfig
    teacher: TeacherConfig
    #: The whole arm and tool keep this from every obstacle at the start (m):
    #: ``d_min_m`` plus the refinement's clearance margin where it refines.
    obstacle_need_m: float
    #: ``checks.surface_clearance_m``.
    surface_clearance_m: float
    #: The scenario field that sizes the task's path (``Task.extent_field``).
    extent_field: str
    #: ``path(recording)``: the task's taught path (``Task.teaching_path``), before any
    #: steering around the obstacles.
    path: object = field(compare=False, repr=False)
    #: What ``path`` depends on besides the cell (JSON).
    path_key: str = ""

    def as_taught(self) -> Teaching:
        """This taught task in the cell it is taught in (``self`` where that is its cell)."""
        if self.taught == self.cell:
            return self
        return replace(self, cell=self.taught)

    def with_hint(self, q0) -> Teaching:
        """The same with ``robot.q0`` set to ``q0`` (in both cells)."""
        return replace(
            self,
            cell=replace(self.cell, robot=replace(self.cell.robot, q0=q0)),
            taught=replace(self.taught, robot=replace(self.taught.robot, q0=q0)),
        )

    def key(self) -> str:
        """The content as JSON (cache keys)."""
        return _json(
            [
                self.cell.key(),
                self.taught.key(),
                self.demonstration,
                self.teacher,
                self.obstacle_need_m,
                self.surface_clearance_m,
                self.path_key,
            ]
        )


@dataclass(frozen=True)
class Identification:
    """What ``fmil-drake identify`` and the observer's identified model need: the cell, the
    sensing, the taught task (the start posture), the identification section, and the press
    test's force and the task's stiffness prior."""

    cell: Cell
    sensing: Sensing
    teaching: Teaching
    config: IdentificationConfig
    #: ``force.goal_N``: the press test presses at least this.
    force_goal_N: float
    #: ``stiffness_prior(force_N)``: the task's contact stiffness prior (N/m).
    stiffness_prior: object = field(compare=False, repr=False)


def scenario_cell(s: Scenario) -> Cell:
    """``s``'s :class:`Cell`."""
    task = task_of(s)

    def fixture(plant, parser, board, _s=s, _task=task):
        world = _s
        if board is not _s.board:
            world = copy.copy(_s)
            world.board = board
        _task.add_fixture(plant, parser, world)

    return Cell(
        robot=copy.deepcopy(s.robot),
        board=copy.deepcopy(s.board),
        obstacles=tuple(copy.deepcopy(s.obstacles)),
        d_min_m=float(s.d_min_m),
        simulation=copy.deepcopy(s.simulation),
        task=s.task,
        tool_url=task.tool_url,
        task_key=_json(task.settings(s)),
        contact_direction=tuple(float(x) for x in task.contact_direction(s)),
        tool_roll_free=bool(getattr(task, "tool_roll_free", True)),
        path_on_surface=bool(task.path_on_surface),
        fixture=fixture,
        label=scenario_label(s),
    )


def scenario_sensing(s: Scenario) -> Sensing:
    """``s``'s :class:`Sensing`."""
    q0 = s.robot.q0
    return Sensing(
        profile=s.sensing.profile,
        parameters=s.sensing_parameters,
        control_period_s=s.control_period_s,
        time_step=float(s.simulation.time_step),
        observer=copy.deepcopy(s.observer),
        kalman=copy.deepcopy(s.kalman),
        sensor_noise=copy.deepcopy(s.sensor_noise),
        seed=int(s.seed),
        reference_posture=tuple(float(x) for x in (READY_Q0 if q0 is None else q0)),
    )


def scenario_teaching(s: Scenario) -> Teaching:
    """``s``'s :class:`Teaching`."""
    task = task_of(s)
    rep = s.reproduction
    return Teaching(
        cell=s.cell(),
        taught=teaching_scenario(s).cell(),
        demonstration=copy.deepcopy(s.demonstration),
        teacher=copy.deepcopy(s.teacher),
        obstacle_need_m=float(
            s.d_min_m + (rep.clearance_margin_m if rep.obstacle_refinement else 0.0)
        ),
        surface_clearance_m=float(s.checks.surface_clearance_m),
        extent_field=task.extent_field,
        path=lambda recording, _s=s, _task=task: _task.teaching_path(_s, recording),
        path_key=_json([s.demonstration, s.force, s.force_profile, s.seed, s.board, s.simulation]),
    )


def scenario_identification(s: Scenario) -> Identification:
    """``s``'s :class:`Identification`."""
    task = task_of(s)
    return Identification(
        cell=s.cell(),
        sensing=s.sensing_slice(),
        teaching=s.teaching_slice(),
        config=copy.deepcopy(s.identification),
        force_goal_N=float(s.force.goal_N),
        stiffness_prior=lambda force_N, _s=s, _task=task: _task.stiffness_prior(_s, force_N),
    )


#: The real robots' real-time loop (s): UR e-Series 500 Hz, CB3 125 Hz (../shared/NOTES.md,
#: the RTDE guide).  Their controllers read the joints and send a command once per cycle, so a
#: control period is a whole number of cycles; a faster one is no robot's.
ROBOT_CYCLE_S = {"e-series": PROFILE_PERIOD_S["e-series"], "cb3": PROFILE_PERIOD_S["cb3"]}
#: The smallest plant step accepted (s): below it a run's steps and logs grow by orders of
#: magnitude for no change of the contact's physics at these stiffnesses.
MIN_TIME_STEP_S = 1.0e-4
#: The teacher's force profile: the most slow harmonics of its variation, and the highest
#: lift-off of the pen at the end of a stroke (m; a person lifts it a few millimetres).
MAX_PROFILE_HARMONICS = 100
MAX_LIFT_OFF_M = 0.1
#: The adaptive controller's network: the most Gaussian centres (48 by default; its update
#: per period grows with them) and placement samples.
MAX_RBF_CENTRES = 2000
MAX_RBF_PLACEMENT_SAMPLES = 1_000_000


def _vector(where: str, value: list[float], size: int) -> None:
    if len(value) != size:
        raise InputError(f"{where}: expected {size} numbers, got {len(value)}")


def _positive(where: str, value: float) -> None:
    if not value > 0:
        raise InputError(f"{where}: must be positive, got {value!r}")


def teaching_scenario(s: Scenario) -> Scenario:
    """The scene the demonstrations are taught in: without the obstacles when
    ``demonstration.obstacles`` is "absent" (they appear only for the reproduction)."""
    if s.demonstration.obstacles != "absent" or not s.obstacles:
        return s
    out = copy.copy(s)
    out.obstacles = []
    return out


def _check_obstacle(where: str, ob: ObstacleConfig) -> None:
    given = [
        k
        for k, v in (
            ("center/radius", ob.center is not None or ob.radius is not None),
            ("box", ob.box is not None),
            ("cylinder", ob.cylinder is not None),
        )
        if v
    ]
    if len(given) != 1:
        raise InputError(
            f"{where}: give exactly one shape: a sphere {{center, radius}}, "
            f"{{box: {{center, size, rpy_deg}}}} or {{cylinder: {{center, radius, "
            f"length, axis}}}}; got {' and '.join(given) or 'none'}"
        )
    if ob.box is not None:
        _vector(f"{where}.box.center", ob.box.center, 3)
        _vector(f"{where}.box.size", ob.box.size, 3)
        for j, v in enumerate(ob.box.size):
            _positive(f"{where}.box.size[{j}]", v)
        _vector(f"{where}.box.rpy_deg", ob.box.rpy_deg, 3)
    elif ob.cylinder is not None:
        c = ob.cylinder
        _vector(f"{where}.cylinder.center", c.center, 3)
        _positive(f"{where}.cylinder.radius", c.radius)
        _positive(f"{where}.cylinder.length", c.length)
        _vector(f"{where}.cylinder.axis", c.axis, 3)
        norm = math.sqrt(sum(x * x for x in c.axis))
        if norm < 1e-9:
            raise InputError(f"{where}.cylinder.axis: must be a nonzero vector")
        c.axis = [x / norm for x in c.axis]
    else:
        if ob.center is None or ob.radius is None:
            raise InputError(f"{where}: a sphere needs both center and radius")
        _vector(f"{where}.center", ob.center, 3)
        _positive(f"{where}.radius", ob.radius)


def validate(s: Scenario) -> Scenario:
    """Check values that types alone cannot; normalizes ``board.normal``. Returns ``s``."""
    _vector("board.center", s.board.center, 3)
    _vector("board.normal", s.board.normal, 3)
    norm = math.sqrt(sum(x * x for x in s.board.normal))
    if norm < 1e-9:
        raise InputError("board.normal: must be a nonzero vector")
    s.board.normal = [x / norm for x in s.board.normal]
    _positive("board.drawing_width_m", s.board.drawing_width_m)
    _positive("demonstration.duration_s", s.demonstration.duration_s)
    if not s.demonstration.n_demos >= 1:
        raise InputError(
            f"demonstration.n_demos: expected at least 1, got {s.demonstration.n_demos}"
        )
    if not s.force.goal_N >= 0:
        raise InputError(f"force.goal_N: must be >= 0, got {s.force.goal_N!r}")
    for i, ob in enumerate(s.obstacles):
        _check_obstacle(f"obstacles[{i}]", ob)
    if s.demonstration.obstacles not in ("avoid", "absent"):
        raise InputError(
            "demonstration.obstacles: expected 'avoid' (the teacher steers around "
            "the obstacles) or 'absent' (they appear only for the reproduction), "
            f"got {s.demonstration.obstacles!r}"
        )
    if not s.d_min_m >= 0:
        raise InputError(f"d_min_m: must be >= 0, got {s.d_min_m!r}")
    if not 0 <= s.seed < 2**32:
        raise InputError(f"seed: expected 0 to {2**32 - 1}, got {s.seed!r}")
    if s.robot.q0 is not None:
        _vector("robot.q0", s.robot.q0, 6)
    resolve(s.sensing)
    _positive("simulation.time_step", s.simulation.time_step)
    if s.simulation.time_step < MIN_TIME_STEP_S:
        raise InputError(
            f"simulation.time_step: at least {MIN_TIME_STEP_S:g} s (a tenth of the 1 ms the "
            f"derived settings are tested at), got {s.simulation.time_step:g} s"
        )
    _check_teaching_noise(s)
    _check_rbfnn(s)
    _check_identification(s)
    if s.control.period_s is not None:
        _positive("control.period_s", s.control.period_s)
        if s.control.period_s > MAX_CONTROL_PERIOD_S + 1e-12:
            raise InputError(
                f"control.period_s: at most {MAX_CONTROL_PERIOD_S:g} s (CB3's "
                f"125 Hz, the slowest rate the derived gains are tested at), got "
                f"{s.control.period_s:g} s"
            )
        robot_cycle = ROBOT_CYCLE_S.get(s.sensing.profile)
        cycles = s.control.period_s / robot_cycle if robot_cycle else 1.0
        if abs(cycles - round(cycles)) > 1e-9 or round(cycles) < 1:
            raise InputError(
                f"control.period_s: the {s.sensing.profile} controller's real-time loop runs "
                f"every {robot_cycle:g} s: a control period must be a whole multiple of it, got "
                f"{s.control.period_s:g} s (sensing.profile: ideal runs any multiple of "
                "simulation.time_step)"
            )
    ratio = s.control_period_s / s.simulation.time_step
    if ratio < 1.0 - 1e-9:  # a plant step longer than a control period
        raise InputError(
            f"simulation.time_step: at most the control period ({s.control_period_s:g} s), "
            f"got {s.simulation.time_step:g} s"
        )
    if abs(ratio - round(ratio)) > 1e-9 or round(ratio) < 1:
        raise InputError(
            f"control.period_s: must be a whole multiple of simulation.time_step "
            f"({s.simulation.time_step:g} s), got {s.control_period_s:g} s"
        )
    if s.sensing.friction_model_file:  # its schema, profile and rate, before simulating
        from .model_file import read_model_file

        try:
            read_model_file(s.sensing.friction_model_file, s.sensing.profile)
        except InputError as e:
            raise InputError(f"sensing.friction_model_file: {e}") from None
    if s.simulation.contact_model not in ("point", "hydroelastic_with_fallback"):
        raise InputError(
            "simulation.contact_model: expected 'point' or "
            f"'hydroelastic_with_fallback', got {s.simulation.contact_model!r}"
        )
    if s.simulation.discrete_contact_approximation not in ("sap", "lagged", "similar"):
        raise InputError(
            "simulation.discrete_contact_approximation: expected 'sap', 'lagged' "
            f"or 'similar', got {s.simulation.discrete_contact_approximation!r}"
        )
    _vector("baseline.kp", s.baseline.kp, 6)
    validate_events(s.events, check_obstacle=_check_obstacle)
    if s.reproduction.online is False and any(e.goal_moves is not None for e in s.events):
        raise InputError(
            "reproduction.online: false, but events move the goal: only the "
            "online skill reads a goal while it runs (leave it null)"
        )
    rep = s.reproduction
    from ..systems.controllers import controller_names

    if rep.controller not in controller_names():
        raise InputError(
            f"reproduction.controller: expected one of "
            f"{', '.join(map(repr, controller_names()))}, got {rep.controller!r}"
        )
    _vector("reproduction.shift_m", rep.shift_m, 2)
    for name in ("board_tilt_deg", "board_tilt_y_deg"):
        if not abs(getattr(rep, name)) <= 30.0:
            raise InputError(
                f"reproduction.{name}: expected at most 30 deg either way, got "
                f"{getattr(rep, name)!r}"
            )
    if rep.approach_s is not None:
        _positive("reproduction.approach_s", rep.approach_s)
    _within("reproduction.clearance_margin_m", rep.clearance_margin_m, 0.0, math.inf)
    fl = s.force_layer
    for name in ("standoff_m", "max_offset_m"):
        value = getattr(fl, name)
        if value is not None and not value >= 0:
            raise InputError(f"force_layer.{name}: must be >= 0 (or null: derived), got {value!r}")
    for name in ("admittance_gain", "search_speed", "touchdown_overshoot_N"):  # (divided by)
        value = getattr(fl, name)
        if value is not None and not value > 0:
            raise InputError(
                f"force_layer.{name}: must be positive (or null: derived), got {value!r}"
            )
    for name in (
        "surface_offset_uncertainty_m",
        "surface_tilt_uncertainty_deg",
        "standoff_margin_m",
        "max_speed",
        "max_search_speed",
        "surface_noise_m",
        "protective_force_factor",
    ):
        _positive(f"force_layer.{name}", getattr(fl, name))
    if fl.compression_curve is not None:
        try:
            compression_curve_arrays(fl.compression_curve)
        except ValueError as e:
            raise InputError(f"force_layer.compression_curve: {e}") from None
    if not 0.0 < fl.phase_margin_deg < 90.0:
        raise InputError(
            f"force_layer.phase_margin_deg: expected between 0 and 90, got {fl.phase_margin_deg!r}"
        )
    _positive("reproduction.scale", rep.scale)
    if rep.duration_s is not None:
        _positive("reproduction.duration_s", rep.duration_s)
    if rep.force_goal_N is not None and not rep.force_goal_N >= 0:
        raise InputError(f"reproduction.force_goal_N: must be >= 0, got {rep.force_goal_N!r}")
    _check_skill(s)
    for name in ("approach_time_s", "touch_time_s", "ramp_time_s", "hold_time_s"):
        _positive(f"baseline.{name}", getattr(s.baseline, name))
    task_of(s).validate(s)
    return s


def _within(where: str, value: float, low: float, high: float, why: str = "") -> None:
    if not low <= value <= high:
        bound = f">= {low:g}" if high == math.inf else f"{low:g} to {high:g}"
        raise InputError(f"{where}: expected {bound}{why}, got {value!r}")


def _check_teaching_noise(s: Scenario) -> None:
    """The teacher's force profile, the observer's and the filter's settings and the added
    measurement noise: values the simulation would divide by, or that make no force (a
    negative level or spread), are refused here, naming the field."""
    fp = s.force_profile
    for name in ("ramp_in_fraction", "ramp_out_fraction"):
        _positive(f"force_profile.{name}", getattr(fp, name))
    if not fp.ramp_in_fraction + fp.ramp_out_fraction <= 1.0:
        raise InputError(
            "force_profile.ramp_in_fraction + ramp_out_fraction: at most 1 (the ramps share "
            f"the drawing), got {fp.ramp_in_fraction + fp.ramp_out_fraction:g}"
        )
    _within("force_profile.variation", fp.variation, 0.0, 1.0, " (of the level)")
    _within("force_profile.level_spread", fp.level_spread, 0.0, 0.99, " (of the level)")
    _within("force_profile.harmonics", fp.harmonics, 0, MAX_PROFILE_HARMONICS)
    _within("force_profile.lift_off_m", fp.lift_off_m, 0.0, MAX_LIFT_OFF_M)
    _within("force_profile.speed_ramp_fraction", fp.speed_ramp_fraction, 0.0, 0.49)
    for name in ("q_std", "v_std"):
        _within(f"sensor_noise.{name}", getattr(s.sensor_noise, name), 0.0, math.inf)
    k = s.kalman
    _positive("kalman.measurement_std_N", k.measurement_std_N)
    _positive("kalman.jerk_psd", k.jerk_psd)
    if k.observer_lag_rate is not None:
        _positive("kalman.observer_lag_rate", k.observer_lag_rate)
    for name in ("friction_lag_m", "friction_tilt_deg"):  # (limits the stiffnesses divide by)
        value = getattr(s.teacher, name)
        if value is not None:
            _positive(f"teacher.{name}", value)
    ob = s.observer
    _vector("observer.gains", ob.gains, 6)
    for i, g in enumerate(ob.gains):
        _positive(f"observer.gains[{i}]", g)
    _within("observer.max_damping", ob.max_damping, 0.0, math.inf)
    _positive("observer.singular_threshold", ob.singular_threshold)


def _above_zero(where: str, value: float, high: float, closed: bool, why: str = "") -> None:
    """``0 < value < high`` (``<= high`` where ``closed``)."""
    if not (value > 0 and (value <= high if closed else value < high)):
        bound = f"at most {high:g}" if closed else f"below {high:g}"
        raise InputError(f"{where}: expected above 0 and {bound}{why}, got {value!r}")


def _check_rbfnn(s: Scenario) -> None:
    """The adaptive controller's settings its construction would refuse mid-run (exit 1) or
    divide by: the gains' ratios, the barrier's clip, the network's size and the
    adaptation's rates.  (A zero ``leak_rate`` switches the leak off.)"""
    r = s.rbfnn
    _above_zero("rbfnn.p1_ratio", r.p1_ratio, 1.0, False, " (P1 T below 1)")
    _above_zero("rbfnn.p2_ratio", r.p2_ratio, MAX_P2_RATIO, True, " (the velocity loop's limit)")
    _above_zero("rbfnn.barrier_clip", r.barrier_clip, 1.0, False)
    if r.barrier_max_loop_gain is not None:
        _positive("rbfnn.barrier_max_loop_gain", r.barrier_max_loop_gain)
    _within("rbfnn.n_centres", r.n_centres, 1, MAX_RBF_CENTRES)
    _within("rbfnn.placement_samples", r.placement_samples, 1, MAX_RBF_PLACEMENT_SAMPLES)
    for name in ("width_factor", "min_width", "adaptation_bandwidth", "adaptation_loop_ratio"):
        _positive(f"rbfnn.{name}", getattr(r, name))
    _above_zero("rbfnn.max_adaptation_per_period", r.max_adaptation_per_period, 1.0, False)
    _within("rbfnn.leak_rate", r.leak_rate, 0.0, math.inf)
    _positive("rbfnn.w_bar_ratio", r.w_bar_ratio)
    _within("rbfnn.compensated_delay_cycles", r.compensated_delay_cycles, 0.0, math.inf)
    if r.predictor_knot_spacing_s is not None:
        _positive("rbfnn.predictor_knot_spacing_s", r.predictor_knot_spacing_s)
    for i, v in enumerate(r.iota):
        _positive(f"rbfnn.iota[{i}]", v)
    for i, v in enumerate(r.effort_limits):
        _positive(f"rbfnn.effort_limits[{i}]", v)


def _check_identification(s: Scenario) -> None:
    """``identify``'s excitation, fit and press test: the values its runs and fits divide
    by, sample with or loop over (a zero excitation time, settling time or number of work
    points exited 1 mid-identification)."""
    c = s.identification
    _positive("identification.settle_s", c.settle_s)
    if not c.duration_s > c.settle_s:
        raise InputError(
            f"identification.duration_s: expected more than settle_s ({c.settle_s:g} s), got "
            f"{c.duration_s!r}"
        )
    _vector("identification.amplitude_rad", c.amplitude_rad, 6)
    for i, a in enumerate(c.amplitude_rad):
        _within(f"identification.amplitude_rad[{i}]", a, 0.0, math.inf)
    if not c.frequencies_hz:
        raise InputError("identification.frequencies_hz: expected at least one frequency")
    for i, f in enumerate(c.frequencies_hz):
        _positive(f"identification.frequencies_hz[{i}]", f)
    _above_zero("identification.work_area_fraction", c.work_area_fraction, 1.0, True)
    # (the counts' tops: orders of magnitude past the defaults, where a fit would take hours)
    _within("identification.work_points", c.work_points, 2, 10_000)
    _vector("identification.kp", c.kp, 6)
    for i, k in enumerate(c.kp):
        _positive(f"identification.kp[{i}]", k)
    for name in ("damping_ratio", "zone_guess_rad_s", "shape_tolerance", "press_duration_s"):
        _positive(f"identification.{name}", getattr(c, name))
    if not c.zone_max_rad_s >= c.zone_guess_rad_s:
        raise InputError(
            f"identification.zone_max_rad_s: expected at least zone_guess_rad_s "
            f"({c.zone_guess_rad_s:g}), got {c.zone_max_rad_s!r}"
        )
    _above_zero("identification.stribeck_coverage", c.stribeck_coverage, 1.0, True)
    _within("identification.shape_grid", c.shape_grid, 2, 1000)
    _within("identification.shape_starts", c.shape_starts, 1, 1000)
    _within("identification.fit_rounds", c.fit_rounds, 1, 100)
    _within("identification.press_bins", c.press_bins, 2, 100_000)
    for name in (
        "board_clearance_m",
        "stribeck_min_gain",
        "press_standoff_m",
        "press_force_floor_N",
        "press_min_force_N",
    ):
        _within(f"identification.{name}", getattr(c, name), 0.0, math.inf)
    if not 0 <= c.press_settle_s < c.press_duration_s:
        raise InputError(
            f"identification.press_settle_s: expected 0 to press_duration_s "
            f"({c.press_duration_s:g} s), got {c.press_settle_s!r}"
        )


def _check_skill(s: Scenario) -> None:
    """``skill.rhythm``, ``skill.time_alignment`` and ``reproduction.rhythm``."""
    r, rc = s.reproduction.rhythm, s.skill.rhythm
    if not r.is_default and not rc.enabled:
        raise InputError(
            "reproduction.rhythm: the skill has no loop to modulate (set "
            "skill.rhythm.enabled: true to learn one)"
        )
    if not r.amplitude >= 0:
        raise InputError(f"reproduction.rhythm.amplitude: must be >= 0, got {r.amplitude!r}")
    _positive("reproduction.rhythm.frequency_scale", r.frequency_scale)
    if not r.change_s >= 0:
        raise InputError(f"reproduction.rhythm.change_s: must be >= 0, got {r.change_s!r}")
    for i, c in enumerate(r.changes):
        where = f"reproduction.rhythm.changes[{i}]"
        if not c.at_s >= 0:
            raise InputError(
                f"{where}.at_s: must be >= 0 (s into the working phase), got {c.at_s!r}"
            )
        if c.amplitude is None and c.frequency_scale is None:
            raise InputError(f"{where}: changes nothing (give amplitude and/or frequency_scale)")
        if c.amplitude is not None and not c.amplitude >= 0:
            raise InputError(f"{where}.amplitude: must be >= 0, got {c.amplitude!r}")
        if c.frequency_scale is not None:
            _positive(f"{where}.frequency_scale", c.frequency_scale)
    try:
        check_skill_config(s.skill)
    except ValueError as e:
        raise InputError(f"skill.{e}") from None
    if s.skill.time_alignment not in ("none", "progress"):
        raise InputError(
            "skill.time_alignment: expected 'none' (equal normalized time, the "
            "paper) or 'progress' (equal shares of each demonstration's path), "
            f"got {s.skill.time_alignment!r}"
        )


def task_of(s: Scenario):
    """The scenario's task (:func:`fmil_drake.tasks.get_task`)."""
    return get_task(s.task)


#: The message for a scenario file without fields (``fmil-drake run`` would otherwise run the
#: bare dataclass defaults, which are not the packaged default scenario: no obstacles).
EMPTY_SCENARIO = (
    "the scenario file is empty (give at least one field; `fmil-drake run default` "
    "runs the packaged default scenario)"
)


def load_scenario(path: str | Path) -> Scenario:
    """Load and validate a scenario YAML file.

    ``path`` may also name a packaged scenario (e.g. ``default``: the files in
    ``fmil_drake/scenarios/``) when no such file exists.

    Accepted: UTF-8 text holding one YAML mapping with at least one field (see the dataclasses
    above); fields left out take their defaults.  Numbers may be written as YAML 1.2 floats
    (``6e-2``, ``1E3``, ``.5``); a bool or a quoted string is not a number.  A
    ``demonstration.shape`` ending in ``.npz`` is a recorded demonstration file: a relative
    path is read from the scenario file's folder (and stored as an absolute path), the file
    must exist, and ``demonstration.n_demos`` may only be left out or set to 1.

    The scenario returned has a plain attribute ``source_file``: the file read (not a field:
    :func:`~fmil_drake.io.typed_yaml.to_dict` leaves it out); see :func:`scenario_label`.

    Raises :class:`~fmil_drake.errors.InputError`, its message starting with the file path and
    naming the field at fault, for a missing or unreadable file, text that is not UTF-8,
    malformed YAML, a duplicate key, an empty file, a top level that is not a mapping, an
    unknown key, a value of the wrong type or out of range, or a missing demonstration file.
    """
    path, raw = read_user_file(path, scenarios_dir(), "scenario")
    try:
        scenario = _parse_scenario_file(raw, path.parent)
    except InputError as e:
        raise InputError(f"{path}: {e}") from None
    scenario.source_file = path
    return scenario


def _parse_scenario_file(raw: bytes, folder: Path) -> Scenario:
    """The scenario in file contents ``raw``; relative demonstration files are read from
    ``folder``.  Error messages name the field but not the file (the caller adds it)."""
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as e:
        line = raw.count(b"\n", 0, e.start) + 1
        raise InputError(f"not a UTF-8 text file (byte {e.start}, line {line})") from None
    data = load_yaml(text)
    if data is None or data == {}:
        raise InputError(EMPTY_SCENARIO)
    if not isinstance(data, dict):
        raise InputError(
            "top level: expected a mapping of scenario fields (`name: value` "
            f"lines), got {_describe(data)}"
        )
    _check_task_sections(data)
    scenario = from_dict(Scenario, with_task_defaults(data))
    _check_recorded_demonstration(scenario, data, folder)
    _resolve_model_file(scenario, folder)
    return validate(scenario)


def _resolve_model_file(s: Scenario, folder: Path | None) -> None:
    """A relative ``sensing.friction_model_file`` is read from the scenario file's
    ``folder`` (stored as an absolute path), as a relative demonstration file is."""
    name = s.sensing.friction_model_file
    if name and folder is not None and not Path(name).is_absolute():
        s.sensing.friction_model_file = str((folder / name).resolve())


def with_task_defaults(data: dict) -> dict:
    """``data`` (a scenario's plain data) on top of its task's
    :meth:`~fmil_drake.tasks.base.Task.scenario_defaults`: mappings merged field by field,
    anything else the scenario's.  An unknown task is left for the validation to name."""
    name = data.get("task", "drawing")
    if not isinstance(name, str) or name not in task_names():
        return data
    return _merged(get_task(name).scenario_defaults(data), data)


def _merged(base: dict, top: dict) -> dict:
    out = dict(base)
    for key, value in top.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = _merged(out[key], value)
        else:
            out[key] = value
    return out


def _check_task_sections(data: dict) -> None:
    """A section of another task than the one ``task`` names is a mistake worth naming."""
    task = data.get("task", "drawing")
    for name in task_names():
        if name in data and name != task:
            raise InputError(
                f"{name}: settings of the {name!r} task, but the scenario's task "
                f"is {task!r} (add `task: {name}`, or remove the section)"
            )


def _describe(value: object) -> str:
    """A short description of a YAML value for an error message."""
    if isinstance(value, list):
        return f"a list of {len(value)} items"
    text = repr(value)
    return text if len(text) <= 40 else text[:37] + "..."


def _check_recorded_demonstration(s: Scenario, data: dict, folder: Path | None) -> None:
    """For a ``demonstration.shape`` ending in ``.npz`` (a recorded demonstration file):
    reject an explicit ``n_demos`` other than 1 (``data`` is the scenario's plain data), make a
    relative path absolute from ``folder`` (``None``: leave it relative to the working
    directory) and check that the file exists."""
    shape = s.demonstration.shape
    if not shape.endswith(".npz"):
        return
    section = data.get("demonstration") or {}
    if section.get("n_demos", 1) != 1:
        raise InputError(
            "demonstration.n_demos: a recorded demonstration file holds one "
            "demonstration; remove n_demos (or set it to 1)"
        )
    file = Path(shape)
    if folder is not None and not file.is_absolute():
        file = (folder / file).resolve()
        s.demonstration.shape = str(file)
    if not file.is_file():
        problem = "is a folder, not a file" if file.exists() else "not found"
        raise InputError(f"demonstration.shape: demonstration file {problem}: {file.absolute()}")


def scenario_label(s: Scenario) -> str:
    """How error messages name scenario ``s``: the file :func:`load_scenario` read it from
    (its ``source_file`` attribute), else ``"scenario"`` (built by :func:`scenario_from_dict`
    or directly from the dataclasses)."""
    source = getattr(s, "source_file", None)
    return "scenario" if source is None else str(source)


def resolve_scenario(scenario: Scenario) -> Scenario:
    """A copy of ``scenario`` with what its sensing profile and its task decide written into
    its own sections: ``control.period_s``, the ``rbfnn`` and ``force_layer`` fields the
    profile fills (:data:`~fmil_drake.io.settings.PROFILE_CONTROLLER`), the tool's stiffness
    prior, and every ``sensing`` field the profile supplies.  What a run really used, read
    in one place: its sections then equal ``control_period_s``, ``rbfnn_config``,
    ``force_layer_config`` and ``sensing_parameters``.  Idempotent.  The pipeline resolves a
    scenario once, when a run starts (``run.json`` records the resolved one); a scenario
    changed after that is not resolved again."""
    import copy

    out = copy.deepcopy(scenario)
    out.control.period_s = scenario.control_period_s
    out.rbfnn = scenario.rbfnn_config
    out.force_layer = scenario.force_layer_config
    params = scenario.sensing_parameters
    for f in fields(out.sensing):
        if (
            f.name != "profile"
            and getattr(out.sensing, f.name) is None
            and hasattr(params, f.name)
        ):
            setattr(out.sensing, f.name, copy.deepcopy(getattr(params, f.name)))
    return out


def default_scenario() -> Scenario:
    """The packaged default scenario (``fmil_drake/scenarios/default.yaml``)."""
    return load_scenario(scenarios_dir() / "default.yaml")


def scenario_from_dict(data: dict) -> Scenario:
    """Build and validate a scenario from plain data (notebooks, tests).

    Checked as :func:`load_scenario` checks a file's contents, except that an empty mapping
    gives the dataclass defaults and a relative ``.npz`` demonstration path stays relative to
    the working directory.  The scenario has no ``source_file`` attribute.
    """
    _check_task_sections(data or {})
    scenario = from_dict(Scenario, with_task_defaults(data or {}))
    _check_recorded_demonstration(scenario, data or {}, None)
    return validate(scenario)
