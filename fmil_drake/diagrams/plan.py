"""The reproduction's plan (paper Sec. 4): everything its diagram is built from, as data.

:func:`plan_reproduction` turns a scenario and a learned skill into a :class:`ReproductionPlan`:
the generated drawing (DMP rollouts, BLS refinement around obstacles) on its timeline, the joint
path (IK), the force layer's settings and tables along that path, the RBFNN controller's gains
and starting weights, the latency compensation's mass-matrix schedule, the observer's friction
compensation and the filter's settings, and the identified model they came from.  It is pure
data (arrays and configuration dataclasses): :meth:`ReproductionPlan.save` writes it into the
run folder (``plan.npz``) and :meth:`ReproductionPlan.load` reads it back, so a run can be
rebuilt, inspected or compared without planning again.
:func:`fmil_drake.diagrams.reproduction.build_reproduction` only wires a station and a plan.
"""

from __future__ import annotations

import copy
import dataclasses
import importlib
import json
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..geometry import onto_plane
from ..io.scenario import Scenario
from ..learning import ForceMotionSkill, GeneratedTrajectory
from ..learning.obstacles import Sphere
from ..systems.force_kalman_filter import filtered_noise_std
from ..systems.force_layer import (
    DragTables,
    SurfaceTables,
    contact_threshold,
    drag_tables,
    insertion_tables,
    normal_offset_maps,
    resolve_layer_config,
    search_stop,
    surface_tables,
)
from ..systems.rbfnn_controller import resolve_gains
from ..systems.skill_generator import Timeline, pad_trajectory
from ..world.posture import start_posture
from ..world.scene import make_plant_model
from ..world.trajectory import ChainKinematics, JointTrajectory, tip_path_to_joint_trajectory

#: The plan file's format tag and version (``plan.npz``'s ``__plan__`` entry).
PLAN_FILE_FORMAT = "fmil_drake.ReproductionPlan"
PLAN_FILE_VERSION = 1


def start_pose_mass_matrix(model, q: np.ndarray) -> np.ndarray:
    """The model's mass matrix at ``q``."""
    ctx = model.CreateDefaultContext()
    model.SetPositions(ctx, q)
    return model.CalcMassMatrix(ctx)


def planned_mass_matrices(
    model, t: np.ndarray, q: np.ndarray, spacing_s: float | None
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


def start_pose_gains(
    model, q: np.ndarray, config, period: float, latency_cycles: int = 0, viscous_friction=None
):
    """The RBFNN gains for ``period`` and the measurement latency (:func:`resolve_gains`)
    from :func:`start_pose_inertia`."""
    return resolve_gains(
        config, start_pose_inertia(model, q, period, viscous_friction), period, latency_cycles
    )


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
    m = RBFNetwork.from_samples(
        samples,
        gains.n_centres,
        gains.width_factor,
        gains.min_width,
        floors,
        True,
        gains.placement_samples,
    ).num_nodes
    W = np.zeros((n, m))
    W[:, -1] = holding_torque(model, q)
    return W.reshape(-1)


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
    real.board.center = [
        float(v) for v in np.asarray(scenario.board.center) + off * scenario.board_normal
    ]
    n = scenario.board_normal
    R = board_pose(scenario.board.center, n).rotation().matrix()
    for axis, deg in (
        (R[:, 0], scenario.reproduction.board_tilt_deg),
        (R[:, 1], scenario.reproduction.board_tilt_y_deg),
    ):
        tilt = np.radians(deg)
        if tilt:  # Rodrigues about the in-plane axis (perpendicular to n)
            n = np.cos(tilt) * n + np.sin(tilt) * np.cross(axis, n)
    real.board.normal = [float(v) for v in n / np.linalg.norm(n)]
    from ..io.scenario import task_of

    return task_of(scenario).reproduction_world(real)


def reproduction_world(scenario: Scenario) -> Scenario:
    """The reproduction's real world: :func:`real_board_scenario`, with any obstacle that
    appears while the skill runs (``obstacle_appears`` events) an object in it from the
    start (the plan does not know of it; perception reports it at its time)."""
    from ..io.events import with_appeared

    real = real_board_scenario(scenario)
    return with_appeared(real) or real


def generation_kwargs(
    scenario: Scenario, skill: ForceMotionSkill, timeline: Timeline | None = None
) -> dict:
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

        kwargs["obstacles"] = [
            Sphere(np.asarray(c, float), r) for c, r in obstacle_covers(scenario.obstacles)[0]
        ]
        kwargs["d_min"] = scenario.d_min_m + rep.clearance_margin_m
        if task.path_on_surface:
            kwargs["plane_normal"] = n
        kwargs["clearance_model"] = arm_clearance_for(
            scenario.cell(), q_start=start_posture(scenario.teaching_slice())
        )
    return kwargs


def assumed_contact_stiffness(
    scenario: Scenario, layer_cfg, identified: dict | None = None
) -> float | None:
    """The contact stiffness (N/m) the force layer's feed-forward assumes: the press test's
    (``fmil-drake identify``; ``identified``: the identified model's data, else the
    scenario's) where the sensing profile identifies its model and
    ``force_layer.identified_stiffness`` is on, else None (the layer's prior,
    ``force_layer.nominal_stiffness_N_per_m``).  Never the simulator's material."""
    p = scenario.sensing_parameters
    if not (
        layer_cfg.identified_stiffness
        and p.friction_compensation == "identified"
        and p.has_friction
    ):
        return None
    if identified is None:
        from ..world.identification import identified_model

        identified = identified_model(scenario.identification_slice())
    contact = identified.get("contact")
    return None if not contact else float(contact["stiffness_N_per_m"])


def _on_surface(samples: dict, c: np.ndarray, n: np.ndarray) -> tuple[np.ndarray, ...]:
    """Project the generated path onto the assumed board surface (the learned path lies at the
    demonstrations' contact compression; the force layer sets the depth)."""
    P = np.eye(3) - np.outer(n, n)
    p = onto_plane(samples["position"], c, n)
    return p, samples["velocity"] @ P, samples["acceleration"] @ P


def layer_settings(
    scenario: Scenario,
    obs_model,
    task,
    centre: np.ndarray,
    normal: np.ndarray,
    start: np.ndarray,
    identified: dict | None = None,
):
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
    q0 = start_posture(scenario.teaching_slice())
    kalman_cfg = kalman_config(scenario.sensing_slice(), obs_model, q0)
    noise = filtered_noise_std(period, kalman_cfg) if sensing.has_sensor_model else 0.0
    threshold = contact_threshold(cfg, noise)
    stiffness = assumed_contact_stiffness(scenario, cfg, identified)
    k = float(cfg.nominal_stiffness_N_per_m if stiffness is None else stiffness)
    loop = ContactLoop(
        period,
        measurement_age_s(sensing, period),
        kalman_cfg,
        float(np.mean(scenario.observer.gains)),
    )
    d = np.asarray(start, float) - centre
    lever = float(np.linalg.norm(d - (d @ normal) * normal)) if task.path_on_surface else 0.0
    max_offset = cfg.max_offset_m
    goal = scenario.reproduction_force_goal_N
    loop_k, damping = task.contact_loop_prior(scenario, goal)
    if cfg.compression_curve is None:
        cfg.compression_curve = task.compression_prior(scenario)
    if cfg.contact_dissipation_s_per_m is None:
        cfg.contact_dissipation_s_per_m = task.dissipation_prior(scenario)
    resolved = resolve_layer_config(
        cfg, loop, k, search_stop(cfg, threshold), goal, lever, lever, loop_k, damping
    )
    resolved.max_offset_m = max_offset  # (from the path: plan_reproduction)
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
        total += (
            retare_s
            + cfg.standoff_margin_m / cfg.search_speed
            + 2.0 * ramp
            + cfg.standoff_margin_m / land
            + settle
            + cfg.search_delay_s
        )
    return float(total)


@dataclass
class ReproductionPlan:
    """What a reproduction's diagram is built from, computed before it is built (paper Sec.
    4: the skill generated for the scene, mapped to the joints, the force layer and the
    controller set for it).  Arrays: T samples on the plant's time grid, n joints."""

    #: Approach, drawing, retreat (s) and the plant's time step.
    timeline: Timeline
    #: The generated drawing (DMP rollouts with the BLS refinement), from t = 0 of the drawing.
    generated: GeneratedTrajectory
    #: Wall time of the generation itself (s).
    generation_time_s: float
    #: The tool tip's desired path (T, 3, world frame) on the assumed surface (or in space).
    path: np.ndarray
    #: The desired joint motion (T samples) the controller tracks before the layer's offset.
    joints: JointTrajectory
    #: The direction the force layer regulates along (3, the assumed surface's outward normal).
    normal: np.ndarray
    #: Joint change per metre along -normal (T, n) and its row map, depth per joint change (T, n).
    normal_map: np.ndarray
    depth_map: np.ndarray
    #: The contact stiffness the layer assumes (N/m: press test or prior, never the simulator's).
    stiffness_N_per_m: float
    #: The force layer's settings with every derived value filled in.
    layer: object
    #: Standard deviation of the filtered force estimate's noise (N; 0 without a sensor model).
    layer_noise_std_N: float
    #: The surface estimate's and the drag feed-forward's tables along the path (or None).
    surface: SurfaceTables | None
    drag: DragTables | None
    #: The layer's protective force limit (N).
    force_limit_N: float
    #: The layer holds its standoff until ``hold_until_s`` (the tare) and re-tares for
    #: ``retare_s`` near the surface (0: never).
    hold_until_s: float
    retare_s: float
    #: The controller (``reproduction.controller``) and its resolved gains (an RBFNN config).
    controller: str
    gains: object
    #: The network's starting weights (flattened n x nodes) or None (zeros).
    initial_weights: np.ndarray | None
    #: The latency compensation's model: the mass matrix (n, n) at the start pose, or (K, n,
    #: n) scheduled at ``mass_matrix_times`` (K,) along the path; the viscous friction (n,).
    mass_matrix: np.ndarray
    mass_matrix_times: np.ndarray | None
    viscous_friction: np.ndarray | None
    #: How old a measurement is when the loop reads it (s) and the control period (s).
    measurement_age_s: float
    control_period_s: float
    #: The Kalman filter's settings, its tare (s), the friction model the observer compensates
    #: (a FrictionModel, or None) and whether the controller feeds it forward.
    kalman: object
    kalman_tare_s: float
    observer_friction: object
    friction_feedforward: bool
    #: The start pose (n): the path's first knot backed off by the standoff.
    q_initial: np.ndarray
    #: The identified model's data the plan used (``friction_model.json``'s), or None.
    identified: dict | None = None
    #: Seed of the sensor noise.
    seed: int = 0
    #: The online skill (reproduction.online), or None: the drawing served from the samples.
    online: object = None
    #: The insertion's tables (a path in space: a plug into a socket), or None.
    insertion: object = None

    @property
    def samples(self) -> dict[str, np.ndarray]:
        """The generated drawing placed on the whole timeline (what the generator serves)."""
        return pad_trajectory(self.generated, self.timeline)

    def save(self, path: str | Path) -> Path:
        """Write the plan to ``path`` (``.npz``: its arrays, and its structure as JSON)."""
        arrays: dict[str, np.ndarray] = {}
        tree = _encode(self, arrays, "plan")
        meta = {"format": PLAN_FILE_FORMAT, "version": PLAN_FILE_VERSION, "plan": tree}
        path = Path(path)
        with open(path, "wb") as f:
            np.savez_compressed(f, __plan__=np.array(json.dumps(meta)), **arrays)
        return path

    @classmethod
    def load(cls, path: str | Path) -> ReproductionPlan:
        """Read a plan :meth:`save` wrote.  Raises ``ValueError`` for another file."""
        with np.load(path, allow_pickle=False) as f:
            if "__plan__" not in f.files:
                raise ValueError(f"{path}: not a reproduction plan (no __plan__ entry)")
            meta = json.loads(str(f["__plan__"]))
            if meta.get("format") != PLAN_FILE_FORMAT or meta.get("version") != PLAN_FILE_VERSION:
                raise ValueError(
                    f"{path}: a {meta.get('format')} v{meta.get('version')} file, "
                    f"not a {PLAN_FILE_FORMAT} v{PLAN_FILE_VERSION}"
                )
            plan = _decode(meta["plan"], {k: f[k] for k in f.files if k != "__plan__"})
        if not isinstance(plan, cls):
            raise ValueError(f"{path}: holds a {type(plan).__name__}, not a plan")
        return plan


def _encode(value, arrays: dict, key: str):
    """``value`` as JSON data, its arrays put in ``arrays`` under dotted keys."""
    if value is None or isinstance(value, (bool, int, float, str)):
        return value
    if isinstance(value, np.ndarray):
        arrays[key] = value
        return {"__array__": key}
    if isinstance(value, np.generic):
        return value.item()
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        cls = type(value)
        if not cls.__module__.startswith("fmil_drake."):
            raise TypeError(f"{key}: a {cls.__module__}.{cls.__qualname__} cannot be saved")
        return {
            "__dataclass__": f"{cls.__module__}:{cls.__qualname__}",
            "fields": {
                f.name: _encode(getattr(value, f.name), arrays, f"{key}.{f.name}")
                for f in dataclasses.fields(value)
            },
        }
    if isinstance(value, tuple):
        return {"__tuple__": [_encode(v, arrays, f"{key}.{i}") for i, v in enumerate(value)]}
    if isinstance(value, list):
        return [_encode(v, arrays, f"{key}.{i}") for i, v in enumerate(value)]
    if isinstance(value, dict):
        if not all(isinstance(k, str) for k in value):
            raise TypeError(f"{key}: only string keys can be saved")
        return {"__dict__": {k: _encode(v, arrays, f"{key}.{k}") for k, v in value.items()}}
    raise TypeError(f"{key}: a {type(value).__name__} cannot be saved in a plan")


def _decode(data, arrays: dict):
    if isinstance(data, list):
        return [_decode(v, arrays) for v in data]
    if not isinstance(data, dict):
        return data
    if "__array__" in data:
        return np.array(arrays[data["__array__"]])
    if "__tuple__" in data:
        return tuple(_decode(v, arrays) for v in data["__tuple__"])
    if "__dict__" in data:
        return {k: _decode(v, arrays) for k, v in data["__dict__"].items()}
    if "__dataclass__" in data:
        module, _, name = data["__dataclass__"].partition(":")
        if not module.startswith("fmil_drake."):
            raise ValueError(f"a plan names {module}, outside fmil_drake")
        cls = importlib.import_module(module)
        for part in name.split("."):
            cls = getattr(cls, part)
        if not dataclasses.is_dataclass(cls):
            raise ValueError(f"a plan names {data['__dataclass__']}, not a dataclass")
        fields = {k: _decode(v, arrays) for k, v in data["fields"].items()}
        init = {f.name for f in dataclasses.fields(cls) if f.init}
        obj = cls(**{k: v for k, v in fields.items() if k in init})
        for k, v in fields.items():
            if k not in init:
                setattr(obj, k, v)
        return obj
    raise ValueError(f"unexpected entry in a plan: {sorted(data)}")


def identified_for(scenario: Scenario) -> dict | None:
    """The identified model's data ``scenario``'s sensing uses (its ``friction_model_file``,
    else :func:`~fmil_drake.world.identification.identified_model`), or None where the
    profile identifies nothing."""
    p = scenario.sensing_parameters
    if p.friction_compensation != "identified" or not p.has_friction:
        return None
    from ..world.identification import identified_model

    return identified_model(scenario.identification_slice())


def reproduction_observer_model(scenario: Scenario, identified: dict | None):
    """The observer's robot model for ``scenario`` with the identified corrections in
    ``identified`` (not read again)."""
    from ..world.identification import observer_model

    links = (identified or {}).get("links")
    return observer_model(
        scenario.identification_slice(),
        scenario.sensing_parameters,
        corrected=bool(links),
        links=links or None,
    )


@dataclass
class OnlinePlan:
    """What the online skill is built from (:mod:`fmil_drake.learning.online`): the forcing
    term on the phase grid (N, 4: motion and force, the BLS refinement in it), the nominal
    duration ``tau`` (s), the gains per dim, the goal dynamics' gain, the phase coupling's
    gain (0: off) and joint-error bound (rad), the start state (``OnlineState.as_vector``),
    the pen's rotation the joint solver keeps (3, 3), the surface the path is projected on
    (centre, normal;
    None: a path in space) and the first sample's joints."""

    forcing: np.ndarray
    tau: float
    alpha: np.ndarray
    beta: np.ndarray
    goal_gain: float
    coupling_gain: float
    joint_bound_rad: float
    #: The push detector's residual bounds per joint (N m), or None: no detection.
    push_bounds_Nm: np.ndarray | None
    push_release_s: float
    push_max_hold_s: float
    start: np.ndarray
    pen_rotation: np.ndarray
    surface: tuple | None
    q0: np.ndarray
    #: How the remainder is re-planned when perception reports an obstacle (scenario events
    #: ``obstacle_appears``), or None: nothing to re-plan.
    replan: OnlineReplan | None = None
    #: The phase coupling's tool and force bounds (m, N; :func:`coupling_force_bound`), and
    #: whether a detected push gates the force estimate (``reproduction.phase_coupling`` or
    #: ``push_detection``).
    tip_bound_m: float | None = None
    force_bound_N: float | None = None
    push_gate: bool = False


@dataclass
class OnlineReplan:
    """What the online re-planning around a reported obstacle is built from (as the offline
    refinement's, :func:`generation_kwargs`): the obstacles known before the run, the
    clearance the whole arm must keep (m: ``d_min_m`` plus the margin), the plane the detour
    keeps to (None: in space), the start posture the arm's joint path is solved from, the
    skill's detour, enhancement-node and steering settings and canonical system, and the
    latency budget (s): the new plan takes over that long after the report."""

    known: list
    required_m: float
    plane_normal: np.ndarray | None
    q_start: np.ndarray
    detour: object
    nodes: object
    steering: object
    canonical: object
    latency_s: float
    #: The scripted perception's reports [(at_s, ObstacleConfig)]: the scenario's events,
    #: played on the loop's input port at their times (the planning does not read them).
    reports: list = dataclasses.field(default_factory=list)


def online_replan(scenario: Scenario, skill: ForceMotionSkill) -> OnlineReplan | None:
    """:class:`OnlineReplan` of a scenario where an obstacle appears (None elsewhere, or with
    ``reproduction.obstacle_refinement`` off)."""
    from dataclasses import asdict

    from ..errors import InputError
    from ..io.events import appearing_obstacles
    from ..io.scenario import task_of
    from ..learning.augmented import AugmentationConfig

    rep = scenario.reproduction
    if not appearing_obstacles(scenario.events) or not rep.obstacle_refinement:
        return None
    if not (rep.replan_latency_s >= 0.0):
        raise InputError(
            f"reproduction.replan_latency_s: expected >= 0 s, got {rep.replan_latency_s!r}"
        )
    cfg = skill.config
    _, n = assumed_board(scenario)
    return OnlineReplan(
        known=copy.deepcopy(list(scenario.obstacles)),
        required_m=float(scenario.d_min_m + rep.clearance_margin_m),
        plane_normal=np.asarray(n, float) if task_of(scenario).path_on_surface else None,
        q_start=np.asarray(start_posture(scenario.teaching_slice()), float),
        detour=cfg.detour,
        nodes=AugmentationConfig(**{**asdict(cfg.avoidance), "seed": cfg.seed}),
        steering=cfg.steering,
        canonical=skill.motion.canonical,
        latency_s=float(rep.replan_latency_s),
        reports=[(t, copy.deepcopy(o)) for t, o in appearing_obstacles(scenario.events)],
    )


def uses_online_skill(scenario: Scenario) -> bool:
    """``reproduction.online``, or (null) whether the scenario has events."""
    on = scenario.reproduction.online
    return bool(scenario.events) if on is None else bool(on)


def online_plan(scenario: Scenario, skill: ForceMotionSkill, plan: ReproductionPlan) -> OnlinePlan:
    """The online skill of ``plan``'s drawing (the skill's goal as the generation took it)."""
    from ..errors import InputError
    from ..io.scenario import task_of
    from ..learning.online import OnlineSkill
    from ..learning.phase import normalized_time
    from ..world.trajectory import pen_rotation

    if getattr(skill, "rhythm", None) is not None:
        raise InputError(
            "reproduction.online: a rhythmic skill (a loop on a carrier) is not "
            "stepped online; set reproduction.online: false"
        )
    kwargs = generation_kwargs(scenario, skill, plan.timeline)
    m = skill.motion
    start = kwargs.get("start")
    goal = kwargs.get("goal")
    if goal is None:
        goal = m.goal if start is None else np.asarray(start, float) + (m.goal - m.y0)
    fd = skill.force.dmp
    kf = skill.force.scale_for(kwargs.get("force_goal"))
    g = plan.generated
    rep = scenario.reproduction
    online, state = OnlineSkill.from_generated(
        g,
        np.asarray(goal, float),
        kf * fd.forcing(normalized_time(g.t)),
        kf * fd.goal,
        (m.alpha, fd.alpha),
        (m.beta, fd.beta),
        goal_gain=m.alpha / 4.0,
        coupling_gain=rep.phase_coupling_gain if rep.phase_coupling else 0.0,
    )
    model = make_plant_model(scenario.cell())
    kin = ChainKinematics.from_plant(model, model.GetFrameByName("tool_tip"))
    k0 = plan.timeline.index(plan.timeline.drawing_start)
    q0 = plan.joints.q[k0]
    R = pen_rotation(kin.fk(q0[None])[0][0], plan.normal)
    task = task_of(scenario)
    c, _ = assumed_board(scenario)
    return OnlinePlan(
        forcing=online.forcing,
        tau=online.tau,
        alpha=online.alpha,
        beta=online.beta,
        goal_gain=online.goal_gain,
        coupling_gain=online.coupling_gain,
        joint_bound_rad=float(scenario.checks.max_joint_error_rad),
        push_bounds_Nm=push_bounds(rep, plan.identified, plan.joints.num_joints),
        push_release_s=float(rep.push_release_s),
        push_max_hold_s=float(rep.push_max_hold_s),
        start=state.as_vector(),
        pen_rotation=R,
        surface=(np.asarray(c, float), np.asarray(plan.normal, float))
        if task.path_on_surface
        else None,
        q0=q0.copy(),
        replan=online_replan(scenario, skill),
        tip_bound_m=float(scenario.checks.max_tip_path_error_m),
        force_bound_N=coupling_force_bound(scenario),
        push_gate=bool(rep.push_detection or rep.phase_coupling),
    )


def coupling_force_bound(scenario: Scenario) -> float:
    """The phase coupling's force-error bound (N): ``reproduction.phase_coupling_sigmas``
    times the verdict's force-tracking RMSE bound (``max(floor, fraction x goal)``), the
    error normal tracking stays within."""
    c = scenario.checks
    rmse = max(c.force_rmse_floor_N, c.force_rmse_fraction * scenario.reproduction_force_goal_N)
    return float(scenario.reproduction.phase_coupling_sigmas * rmse)


def push_bounds(rep, identified: dict | None, n: int) -> np.ndarray | None:
    """The push detector's residual bounds (N m, per joint): ``push_residual_sigmas`` times
    the identified model's residual RMS, at least ``push_residual_floor_Nm`` (the floor alone
    where nothing was identified); None with ``push_detection`` and ``phase_coupling`` off
    (the phase waits on a detected push)."""
    if not (rep.push_detection or rep.phase_coupling):
        return None
    rms = np.zeros(n)
    if identified is not None and identified.get("rms_residual_Nm") is not None:
        rms = np.asarray(identified["rms_residual_Nm"], float)
    return np.maximum(rep.push_residual_sigmas * rms, rep.push_residual_floor_Nm)


def plan_reproduction(
    scenario: Scenario, skill: ForceMotionSkill, identified: dict | None = None
) -> ReproductionPlan:
    """The plan of ``scenario``'s reproduction of ``skill``: generate the drawing, map it to
    the joints, derive the force layer's settings and tables and the controller's gains
    (and, for an online skill, :class:`OnlinePlan`).  ``identified``: the identified model's
    data (``friction_model.json``) where the sensing profile compensates identified friction
    (None: :func:`identified_for` the scenario)."""
    plan = _offline_plan(scenario, skill, identified)
    if uses_online_skill(scenario):
        plan.online = online_plan(scenario, skill, plan)
    return plan


def _offline_plan(
    scenario: Scenario, skill: ForceMotionSkill, identified: dict | None = None
) -> ReproductionPlan:
    from ..io.scenario import task_of
    from ..world.identification import observer_friction
    from ..world.sensing import FrictionModel, kalman_config, measurement_age_s

    rep = scenario.reproduction
    dt = scenario.simulation.time_step
    period = scenario.control_period_s
    task = task_of(scenario)
    sensing = scenario.sensing_parameters
    if identified is None:
        identified = identified_for(scenario)
    c, _ = assumed_board(scenario)
    #: The direction the force layer regulates (the assumed surface's normal by default); the
    #: tool's axis is kept along -n.
    n = np.asarray(task.contact_direction(scenario), float)
    drawing_s = scenario.demonstration.duration_s if rep.duration_s is None else rep.duration_s
    model = make_plant_model(scenario.cell())
    obs_model = reproduction_observer_model(scenario, identified)
    tip = model.GetFrameByName("tool_tip")

    # The force layer's derived settings (force_loop), then the timeline: its approach
    # covers the tare and the search across the surface's uncertainty.
    provisional = Timeline(1.0, drawing_s, rep.retreat_s, dt)
    kwargs = generation_kwargs(scenario, skill, provisional)
    start = np.asarray(kwargs.get("start", skill.motion.y0), float)
    layer_cfg, loop, _, _, k_layer = layer_settings(
        scenario, obs_model, task, c, n, start, identified
    )
    # A derived approach holds the standoff for the tare and re-tares near the surface; a
    # fixed one searches at once.
    derived = rep.approach_s is None
    retare = (
        sensing.tare_s
        if derived
        and layer_cfg.retare_near_surface
        and layer_cfg.force_feedback
        and rep.force_control
        else 0.0
    )
    approach = (
        approach_time(layer_cfg, loop, k_layer, sensing.tare_s, retare)
        if derived
        else rep.approach_s
    )
    timeline = Timeline(approach, drawing_s, rep.retreat_s, dt)
    clock = time.perf_counter()
    generated = skill.generate(
        timeline.drawing_times(), dt=dt, **generation_kwargs(scenario, skill, timeline)
    )
    generation_time = time.perf_counter() - clock

    samples = pad_trajectory(generated, timeline)
    if task.path_on_surface:
        p, v, a = _on_surface(samples, c, n)
    else:  # a path in space (an approach, an insertion): as generated
        p, v, a = samples["position"], samples["velocity"], samples["acceleration"]
    kin = ChainKinematics.from_plant(model, tip)
    traj = tip_path_to_joint_trajectory(
        model,
        tip,
        samples["t"],
        p,
        v,
        a,
        n,
        start_posture(scenario.teaching_slice()),
        kinematics=kin,
    )
    jacobian = kin.jacobian(traj.q)  # (once: the normal maps and the drag's)
    g, h = normal_offset_maps(kin, traj.q, n, jacobian=jacobian)
    if layer_cfg.max_offset_m is None:
        from ..systems.force_loop import standoff

        lever = float(np.linalg.norm((p - c) - np.outer((p - c) @ n, n), axis=1).max())
        layer_cfg = dataclasses.replace(
            layer_cfg,
            max_offset_m=standoff(
                layer_cfg.surface_offset_uncertainty_m,
                layer_cfg.surface_tilt_uncertainty_deg,
                lever,
                layer_cfg.standoff_margin_m,
            ),
        )
    if not rep.force_control:
        layer_cfg.force_feedback = False
    q_initial = traj.q[0] + g[0] * (-layer_cfg.standoff_m)
    # The filter's noise model at the start pose (the derivation above took it at the start
    # posture, before the standoff was known).
    kalman_cfg = kalman_config(scenario.sensing_slice(), obs_model, q_initial)
    noise = filtered_noise_std(period, kalman_cfg) if sensing.has_sensor_model else 0.0
    from ..world.scene import board_pose

    age = measurement_age_s(sensing, period)
    surface = (
        surface_tables(h, traj.q, p, v, c, board_pose(c, n).rotation().matrix()[:, :2], age)
        if task.path_on_surface
        else None
    )
    drag = (
        drag_tables(jacobian, v, layer_cfg.drag_min_speed_m_s, age)
        if task.path_on_surface and layer_cfg.drag_compensation
        else None
    )
    force_limit = (
        layer_cfg.protective_force_factor * float(np.max(samples["force"]))
        + layer_cfg.protective_force_margin_N
    )
    compensation = (
        FrictionModel.from_dict(identified["friction"])
        if identified is not None
        else observer_friction(scenario.identification_slice(), obs_model)["friction"]
    )
    viscous = None if compensation is None else np.asarray(compensation.viscous, float)
    # The latency compensation's model: the mass matrix at the start pose, or scheduled
    # along the planned joint trajectory (known before the run; the loop's model).  Scheduled,
    # the gains hold at the lightest knot (plan_inertia).
    rbfnn = scenario.rbfnn_config
    if rbfnn.latency_compensation and age > 0 and rbfnn.predictor_knot_spacing_s:
        knot_times, mass_matrix = planned_mass_matrices(
            obs_model, traj.t, traj.q, rbfnn.predictor_knot_spacing_s
        )
        inertia = plan_inertia(mass_matrix, period, viscous)
    else:
        knot_times, mass_matrix = None, start_pose_mass_matrix(obs_model, q_initial)
        inertia = start_pose_inertia(obs_model, q_initial, period, viscous)
    gains = resolve_gains(rbfnn, inertia, period, sensing.loop_delay_cycles)
    if gains.w_bar is None:
        from ..systems.rbfnn_controller import ideal_weight_bound

        gains = dataclasses.replace(
            gains, w_bar=ideal_weight_bound(obs_model, traj.samples(), gains)
        )
    return ReproductionPlan(
        timeline=timeline,
        generated=generated,
        generation_time_s=generation_time,
        path=p,
        joints=traj,
        normal=n,
        normal_map=g,
        depth_map=h,
        stiffness_N_per_m=float(k_layer),
        layer=layer_cfg,
        layer_noise_std_N=float(noise),
        surface=surface,
        drag=drag,
        force_limit_N=float(force_limit),
        hold_until_s=sensing.tare_s if derived else 0.0,
        retare_s=float(retare),
        controller=rep.controller,
        gains=gains,
        initial_weights=initial_weights(obs_model, q_initial, gains, traj.samples(), sensing),
        mass_matrix=mass_matrix,
        mass_matrix_times=knot_times,
        viscous_friction=viscous,
        measurement_age_s=float(age),
        control_period_s=float(period),
        kalman=kalman_cfg,
        kalman_tare_s=float(sensing.tare_s),
        observer_friction=compensation,
        friction_feedforward=bool(sensing.friction_feedforward and compensation is not None),
        q_initial=q_initial,
        identified=copy.deepcopy(identified),
        seed=int(scenario.seed),
        insertion=None if task.path_on_surface else insertion_tables(jacobian, p, n),
    )
