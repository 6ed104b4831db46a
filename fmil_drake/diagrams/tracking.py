"""Free-space joint tracking with the RBFNN controllers (paper Fig. 6 a, c, d).

:func:`free_space_circle` makes a smooth joint trajectory (a small circle drawn in the air in
front of the board, pen perpendicular, through :func:`fmil_drake.world.trajectory.
tip_path_to_joint_trajectory`), and :func:`simulate_tracking` runs one controller on the real
scene (plant, board, obstacles) along it and returns the logs.  Used by the tests, the
benchmark and the adaptive-vs-conventional comparison.

:class:`TrackingConditions` adds what a real skill meets and the nominal run does not: a
payload picked up mid-skill that the controller is not told of, a nominal model whose masses
are off, a joint disturbance torque (``benchmarks/compare_controllers.py --conditions``).
The computed-torque baseline (Drake's ``InverseDynamicsController`` on the nominal model)
runs in the same harness.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import LogVectorOutput, TrajectorySource

from ..errors import InputError
from ..io.scenario import Scenario
from ..systems.rbfnn_config import RBFNNConfig
from ..systems.rbfnn_controller import AdaptiveRBFNNController
from ..world.posture import start_posture
from ..world.scene import add_scene, make_plant_model
from ..world.trajectory import JointTrajectory, circle_path, tip_path_to_joint_trajectory


def free_space_circle(
    scenario: Scenario,
    standoff_m: float = 0.02,
    radius_m: float = 0.03,
    period_s: float = 2.5,
    duration_s: float = 6.0,
    ramp_s: float = 1.0,
) -> JointTrajectory:
    """Joint trajectory drawing a circle ``standoff_m`` in front of the board centre."""
    n = scenario.board_normal
    centre = np.asarray(scenario.board.center, float) + standoff_m * n
    dt = scenario.simulation.time_step
    t, p, pd, pdd = circle_path(centre, n, radius_m, period_s, duration_s, dt, ramp_s)
    model = make_plant_model(scenario.cell())
    return tip_path_to_joint_trajectory(
        model,
        model.GetFrameByName("tool_tip"),
        t,
        p,
        pd,
        pdd,
        n,
        start_posture(scenario.teaching_slice()),
    )


@dataclass
class TrackingConditions:
    """What a free-space run adds to the nominal one (all off by default).  Strict: a field
    of the wrong kind or out of range raises :class:`~fmil_drake.errors.InputError` naming it.
    Nothing here reaches the controller: it is the world's, not the controller's knowledge."""

    #: A payload (kg) the tool picks up at ``payload_time_s``, a point mass at
    #: ``payload_offset_m`` from the tool tip (in the tip's frame, m).
    payload_kg: float = 0.0
    payload_time_s: float = 0.0
    payload_offset_m: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    #: The nominal model the controllers are given (gains, switching thresholds, the
    #: computed-torque baseline's model): every arm link's mass and inertia times this
    #: (:func:`~fmil_drake.world.scene.make_plant_model`); the plant keeps its own.
    model_mass_scale: float = 1.0
    #: A joint disturbance torque (N m, one per joint) on the plant's generalized-force input
    #: from ``disturbance_start_s`` to ``disturbance_end_s`` (null: to the end): constant, or
    #: with ``disturbance_frequency_hz`` > 0 a sine of that amplitude.
    disturbance_torque: list[float] | None = None
    disturbance_start_s: float = 0.0
    disturbance_end_s: float | None = None
    disturbance_frequency_hz: float = 0.0

    def __post_init__(self):
        def bad(name, why):
            raise InputError(f"tracking conditions: {name} {why}")

        for name in (
            "payload_kg",
            "payload_time_s",
            "model_mass_scale",
            "disturbance_start_s",
            "disturbance_frequency_hz",
        ):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not np.isfinite(v):
                bad(name, f"must be a finite number, got {v!r}")
            if v < 0:
                bad(name, f"must not be negative, got {v!r}")
        if self.model_mass_scale <= 0:
            bad("model_mass_scale", "must be positive")
        if len(self.payload_offset_m) != 3:
            bad("payload_offset_m", "needs 3 values (x, y, z in the tool tip's frame)")
        if self.disturbance_end_s is not None and not (
            self.disturbance_end_s > self.disturbance_start_s
        ):
            bad("disturbance_end_s", "must be after disturbance_start_s")

    def disturbance(self, t: np.ndarray, n: int) -> np.ndarray:
        """The disturbance torque (len(t), n) at times ``t``."""
        t = np.asarray(t, float)
        if self.disturbance_torque is None:
            return np.zeros((len(t), n))
        amp = np.asarray(self.disturbance_torque, float)
        if amp.shape != (n,):
            raise InputError(f"tracking conditions: disturbance_torque needs {n} values")
        on = t >= self.disturbance_start_s
        if self.disturbance_end_s is not None:
            on &= t < self.disturbance_end_s
        wave = (
            np.sin(2 * np.pi * self.disturbance_frequency_hz * (t - self.disturbance_start_s))
            if self.disturbance_frequency_hz > 0
            else np.ones_like(t)
        )
        return (on * wave)[:, None] * amp[None, :]


def stress_conditions(
    duration_s: float = 10.0, start_s: float = 3.0
) -> dict[str, tuple[str, dict, TrackingConditions]]:
    """The conditions of ``benchmarks/compare_controllers.py --conditions``: name ->
    (what it is, :func:`free_space_circle` keyword arguments, :class:`TrackingConditions`),
    every event at ``start_s`` into a run of ``duration_s``."""
    circle = dict(duration_s=duration_s)
    fast = dict(standoff_m=0.05, radius_m=0.13, period_s=1.0, duration_s=duration_s)
    off_axis = [0.05, 0.0, 0.0]
    step = [5.0, 5.0, 5.0, 1.0, 1.0, 0.05]
    sine = [3.0, 3.0, 3.0, 0.5, 0.5, 0.02]
    return {
        "nominal": ("3 cm circle, 2.5 s, the model exact", circle, TrackingConditions()),
        "payload": (
            "0.25 kg picked up 5 cm off the tool axis",
            circle,
            TrackingConditions(payload_kg=0.25, payload_time_s=start_s, payload_offset_m=off_axis),
        ),
        "payload-heavy": (
            "0.5 kg picked up 5 cm off the tool axis",
            circle,
            TrackingConditions(payload_kg=0.5, payload_time_s=start_s, payload_offset_m=off_axis),
        ),
        "model-30%": (
            "nominal model's link masses x 0.7",
            circle,
            TrackingConditions(model_mass_scale=0.7),
        ),
        "model+30%": (
            "nominal model's link masses x 1.3",
            circle,
            TrackingConditions(model_mass_scale=1.3),
        ),
        "step-torque": (
            f"joint torque step {step} N m",
            circle,
            TrackingConditions(disturbance_torque=step, disturbance_start_s=start_s),
        ),
        "sine-torque": (
            f"joint torque sine {sine} N m, 0.7 Hz",
            circle,
            TrackingConditions(
                disturbance_torque=sine, disturbance_start_s=start_s, disturbance_frequency_hz=0.7
            ),
        ),
        "fast": (
            "13 cm circle in 1 s: joints at up to 0.98 of the velocity limit",
            fast,
            TrackingConditions(),
        ),
    }


@dataclass
class TrackingResult:
    t: np.ndarray
    q: np.ndarray  # (T, n) measured
    v: np.ndarray
    q_desired: np.ndarray  # (T, n)
    torque: np.ndarray  # (T, n) torque the plant applied
    weights: np.ndarray  # (T, n * m)
    wall_time_s: float
    #: (T, n): what the network itself commanded, W_k^T phi(A) with the weights then.
    network_torque: np.ndarray | None = None
    #: The barrier half-widths iota (n) and the switching thresholds W_bar (n) in use.
    iota: np.ndarray | None = None
    w_bar: np.ndarray | None = None
    #: (T,): the log samples that are control instants (where the weights took a step).
    control_sample: np.ndarray | None = None
    #: (T, n), per weight step: its size |r_k| |phi| and the barrier's part of it
    #: P1_k |sigma(E_k) - E_k| |phi| (zero without a barrier).
    adaptation: np.ndarray | None = None
    barrier_adaptation: np.ndarray | None = None
    #: (T, n): the controller's count of updates with the leak on, so far.
    leak_updates: np.ndarray | None = None

    @property
    def error(self) -> np.ndarray:
        return self.q_desired - self.q

    def max_error_after(self, t_skip: float = 1.0) -> float:
        return float(np.abs(self.error[self.t >= t_skip]).max())

    def rms_error_after(self, t_skip: float = 1.0) -> float:
        """The worst joint's RMS error after ``t_skip``."""
        return float(np.sqrt((self.error[self.t >= t_skip] ** 2).mean(axis=0)).max())

    def max_error_over_iota(self) -> float:
        """max_k max_t |E_k| / iota_k over the whole run (below 1: the constraint held)."""
        return float((np.abs(self.error) / self.iota).max())

    @property
    def weight_norms(self) -> np.ndarray:
        """(T, n): |W_k|."""
        return np.linalg.norm(self.weights.reshape(len(self.t), len(self.iota), -1), axis=2)

    def barrier_share_after(self, t_skip: float = 1.0) -> float:
        """The barrier's share of the adaptation after ``t_skip``: per joint, the barrier's
        part of the weight steps over their size (sums over the steps), the largest."""
        k = self.control_sample & (self.t >= t_skip)
        total = self.adaptation[k].sum(axis=0)
        part = self.barrier_adaptation[k].sum(axis=0)
        return float(np.max(part / np.maximum(total, 1e-300)))

    def leak_on_fraction_after(self, t_skip: float = 1.0) -> tuple[float, float]:
        """Fraction of the weight updates after ``t_skip`` with the leak on: all joints
        together, and the joint with the most."""
        k = np.flatnonzero(self.t >= t_skip)
        updates = int((self.control_sample[k[0] :]).sum())
        on = self.leak_updates[-1] - self.leak_updates[k[0]]
        frac = on / max(updates, 1)
        return float(frac.mean()), float(frac.max())


def _add_payload(plant, plant_ctx, tip_frame, mass: float, offset) -> None:
    """The tool's body takes on a point mass ``mass`` at ``offset`` from ``tip_frame``."""
    from pydrake.multibody.tree import SpatialInertia, UnitInertia

    body = tip_frame.body()
    p = tip_frame.GetFixedPoseInBodyFrame() @ np.asarray(offset, float)
    M = body.CalcSpatialInertiaInBodyFrame(plant_ctx)
    M += SpatialInertia(mass, p, UnitInertia.PointMass(p))
    body.SetSpatialInertiaInBodyFrame(plant_ctx, M)


def controller_name(controller) -> str:
    """The registry's name (:data:`fmil_drake.systems.controllers.CONTROLLERS`) of
    ``controller``: a name, an RBFNN controller class, or Drake's
    ``InverseDynamicsController`` (the computed-torque baseline)."""
    if isinstance(controller, str):
        return controller
    from pydrake.systems.controllers import InverseDynamicsController

    from ..systems import rbfnn_controller as r

    names = {
        r.AdaptiveRBFNNController: "adaptive",
        r.ConventionalRBFNNController: "conventional",
        r.AdaptiveRBFNNWithoutBarrier: "adaptive_without_barrier",
        r.AdaptiveRBFNNWithoutSwitching: "adaptive_without_switching",
        InverseDynamicsController: "computed_torque",
    }
    if controller not in names:
        raise ValueError(f"{controller!r}: not a registered controller")
    return names[controller]


def zero_torque(builder, n: int):
    """A constant zero torque (n) output port: the feed-forward a tracking test leaves off."""
    from pydrake.systems.primitives import ConstantVectorSource

    return builder.AddNamedSystem(
        "no_feedforward", ConstantVectorSource(np.zeros(n))
    ).get_output_port()


def simulate_tracking(
    scenario: Scenario,
    trajectory: JointTrajectory,
    controller_cls=AdaptiveRBFNNController,
    config: RBFNNConfig | None = None,
    conditions: TrackingConditions | None = None,
) -> TrackingResult:
    """Simulate ``controller_cls`` tracking ``trajectory`` on the scene, from rest on it, at
    the scenario's control period (gains derived from it where ``config`` leaves them null,
    the switching thresholds W_bar too, as in a reproduction: ``ideal_weight_bound``), under
    ``conditions`` (default: none).

    ``controller_cls``: a registered controller's name or class (:func:`controller_name`),
    built through the registry as in a reproduction; Drake's ``InverseDynamicsController``
    names the computed-torque baseline on the nominal model,
    ``tau = M (Qdd_d + kp E + kd Ed) + C v - tau_g``, with the RBFNN's feedback bandwidth
    (``kd = P2 / M_kk``, ``kp = P1 kd``: the same loop per joint) and its command held over the
    control period."""
    from dataclasses import replace

    from ..systems.rbfnn_gains import ideal_weight_bound
    from .plan import start_pose_gains, start_pose_mass_matrix

    cond = conditions or TrackingConditions()
    builder = DiagramBuilder()
    scene = add_scene(builder, scenario.cell())
    plant = scene.plant
    dt = scenario.simulation.time_step
    period = scenario.control_period_s
    n = trajectory.num_joints
    model = make_plant_model(scenario.cell(), cond.model_mass_scale)
    gains = start_pose_gains(model, trajectory.q[0], config or scenario.rbfnn_config, period)
    source = builder.AddNamedSystem(
        "desired", TrajectorySource(trajectory.as_piecewise_polynomial())
    )
    state = plant.get_state_output_port(scene.ur5)
    from ..systems.controllers import CONTROLLERS, ControllerInputs, make_controller

    name = controller_name(controller_cls)
    computed_torque = not CONTROLLERS[name].adaptive_network
    if not computed_torque and gains.w_bar is None:
        gains = replace(gains, w_bar=ideal_weight_bound(model, trajectory.samples(), gains))
    ctrl = builder.AddNamedSystem(
        name,
        make_controller(
            name,
            ControllerInputs(
                trajectory.samples(),
                gains,
                period,
                model=model,
                mass_matrix=start_pose_mass_matrix(model, trajectory.q[0]),
                with_feedforward=False,
            ),
        ),
    )
    builder.Connect(state, ctrl.state_input)
    builder.Connect(source.get_output_port(), ctrl.desired_input)
    if ctrl.feedforward_input is not None:
        builder.Connect(zero_torque(builder, n), ctrl.feedforward_input)
    torque_port = ctrl.torque_output
    builder.Connect(torque_port, plant.get_actuation_input_port(scene.ur5))
    if cond.disturbance_torque is not None:
        from pydrake.trajectories import PiecewisePolynomial

        t = np.arange(0.0, trajectory.t[-1] + 2 * dt, dt)
        full = np.zeros((len(t), plant.num_velocities()))
        joints = [plant.get_joint(j) for j in plant.GetJointIndices(scene.ur5)]
        full[:, [j.velocity_start() for j in joints if j.num_velocities()]] = cond.disturbance(
            t, n
        )
        dist = builder.AddNamedSystem(
            "disturbance", TrajectorySource(PiecewisePolynomial.FirstOrderHold(t, full.T))
        )
        builder.Connect(dist.get_output_port(), plant.get_applied_generalized_force_input_port())
    # The torque the plant applied (its net actuation), not a re-evaluation of the command.
    ports = [state, source.get_output_port(), plant.get_net_actuation_output_port(scene.ur5)]
    if not computed_torque:
        ports += [ctrl.weights_output, ctrl.leak_output]
    logs = [LogVectorOutput(port, builder, dt) for port in ports]
    diagram = builder.Build()
    sim = Simulator(diagram)
    root = sim.get_mutable_context()
    plant_ctx = plant.GetMyMutableContextFromRoot(root)
    plant.SetPositions(plant_ctx, scene.ur5, trajectory.q[0])
    plant.SetVelocities(plant_ctx, scene.ur5, trajectory.qd[0])
    if computed_torque:  # the first command from the initial state, as the RBFNN's
        hold = ctrl.hold
        hold.SetVectorState(
            hold.GetMyMutableContextFromRoot(root),
            hold.get_input_port().Eval(hold.GetMyContextFromRoot(root)),
        )
    sim.Initialize()
    start = time.perf_counter()
    if cond.payload_kg > 0 and cond.payload_time_s < trajectory.t[-1]:
        sim.AdvanceTo(cond.payload_time_s)
        _add_payload(plant, plant_ctx, scene.pen_tip, cond.payload_kg, cond.payload_offset_m)
    sim.AdvanceTo(trajectory.t[-1])
    wall = time.perf_counter() - start
    x, d, tau, *rest = (log.FindLog(root) for log in logs)
    q, desired = x.data()[:n].T, d.data().T
    ts = x.sample_times()
    result = TrackingResult(
        t=ts,
        q=q,
        v=x.data()[n:].T,
        q_desired=desired[:, :n],
        torque=tau.data().T,
        weights=np.zeros((len(ts), 0)),
        wall_time_s=wall,
        iota=np.asarray(gains.iota, float),
    )
    cycles = ts / period
    result.control_sample = np.abs(cycles - np.round(cycles)) < 0.5 * dt / period
    if computed_torque:
        return result
    w, leak = rest
    weights = w.data().T
    phi = ctrl.network.phi_batch(np.hstack([q, desired[:, n:]]))
    E = desired[:, :n] - q
    sigma = ctrl.transformed_error(E)
    p1 = np.asarray(gains.p1)
    r = desired[:, n : 2 * n] + p1 * sigma - result.v
    phi_norm = np.linalg.norm(phi, axis=1)[:, None]
    result.weights = weights
    result.network_torque = np.einsum("tkm,tm->tk", weights.reshape(len(q), n, -1), phi)
    result.w_bar = ctrl.w_bar
    result.adaptation = np.abs(r) * phi_norm
    result.barrier_adaptation = p1 * np.abs(sigma - E) * phi_norm
    result.leak_updates = leak.data()[n : 2 * n].T
    return result
