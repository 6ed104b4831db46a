"""The demonstrating teacher: a human guiding the pen through a compliant robot.

A teleoperation stand-in for the paper's human demonstrations: the teacher's hand is a
Cartesian impedance at the pen tip that follows the teacher's path on the board and presses
with the teacher's force profile.  It knows nothing of the observer; what the demonstration
records is whatever the robot really does under it.

    F   = K (p_d - p) + D (pdot_d - pdot) - n f_d(t)                 (tip force, world)
    T   = k_r (a x a_d) - D_r omega                                  (keep the pen on -n)
    tau = -tau_g(q) + J_v^T F + J_w^T T + k_q (q_ref - q) - d_q v     (gravity-compensated)

K and D are split into the board plane and its normal.  The path's normal component is placed
at the expected equilibrium penetration ``f_d / k_contact`` so that, in steady state, the
normal spring adds nothing and the pressing force is the teacher's f_d.

A person feels how hard they press: input ``felt_force`` (the pressing force at the pen, which a
human senses through the hand, not a robot sensor; the diagram feeds the simulator's contact
force) drives an integral correction of the pushing force with rate ``force_feel_rate``, so the
pressure follows the intended profile despite the arm's inertia, friction and joint damping.
Nothing of this reaches the demonstration record except through what the robot measures.

A person also feels the arm's joint friction and holds the tool firmer against it: with
``friction_lag_m`` / ``friction_tilt_deg`` set, the stiffnesses are raised
(:func:`friction_matched`) until the joints' breakaway friction (the sensing profile's Coulomb
and offset torques) holds the tool at most that far off its path and tilted at most that much,
the damping raised with the stiffness's square root (the same damping ratio) as far as the
explicit damping's stability allows.  Without friction (``ideal``) the gains stay as given.

The hand also pushes through the friction it feels along the surface's normal: with a
``friction`` model (the plant's own joint friction, read at the arm's true joint velocity:
the resistance a hand guiding the arm feels), the joints' friction torque is mapped
to the tip (the wrench it amounts to) and ``normal_friction_feel`` of its force along the
normal is cancelled, so the friction of a moving arm neither lifts the tool off a tilted
surface nor presses it in; across the normal the friction still drags the tool as before.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import Frame, JacobianWrtVariable
from pydrake.systems.framework import Context, LeafSystem

#: rcond of the least squares that maps the joints' friction to the tip wrench (singular
#: values of the tip Jacobian below this times the largest are cut).
FRICTION_RCOND = 1e-6


@dataclass
class TeacherConfig:
    #: Cartesian stiffness (N/m) and damping (N s/m) in the board plane and along its normal.
    tangential_stiffness: float = 4000.0
    tangential_damping: float = 30.0
    normal_stiffness: float = 400.0
    normal_damping: float = 15.0
    #: Pen-axis alignment stiffness (N m/rad) and angular damping (N m s/rad) across the pen
    #: axis and about it (about it acts on the light wrist 3: keep it small, see DESIGN.md).
    orientation_stiffness: float = 40.0
    orientation_damping: float = 0.5
    axial_damping: float = 0.05
    #: Joint-space posture spring toward the start pose (N m/rad) and joint damping
    #: (N m s/rad, per joint: explicit damping at 1 ms needs d dt / M_ii well below 2, and the
    #: light wrist 3 has M_66 ~ 1.4e-4 kg m^2).
    posture_stiffness: float = 2.0
    #: Rate (1/s) of the teacher's integral correction of the pressing force by feel
    #: (0 disables it: pure impedance).
    force_feel_rate: float = 20.0
    #: Update period (s) of the simulated teacher (a stand-in for the human hand): the
    #: control period, but at most this (its explicit wrist damping needs a short period:
    #: d T / M_66 < 1 with M_66 ~ 1.4e-4 kg m^2).
    max_period_s: float = 0.002
    #: With obstacles present while teaching (``demonstration.obstacles: avoid``), the teacher
    #: steers the tool's path so that the arm and tool keep at least this from them (m).
    obstacle_clearance_m: float = 0.005
    joint_damping: list[float] = field(default_factory=lambda: [1.0, 1.0, 0.5, 0.1, 0.1, 0.01])
    #: The hand follows the friction it feels (:func:`friction_matched`): the joints'
    #: breakaway friction may hold the tool at most this far off its path, along the normal
    #: and across it (m), and tilt it at most this much (deg); the stiffnesses are raised
    #: until it does not.  Null: the gains as given, whatever the friction (a pen or a sponge
    #: drawn by feel).
    friction_lag_m: float | None = None
    friction_tilt_deg: float | None = None
    #: The raised damping keeps the explicit damping's ratio d T / M_ii at most this.
    max_damping_step_ratio: float = 0.8
    #: Share (0-1) of the joints' friction's force along the surface's normal at the tip that
    #: the hand pushes through (module docstring); 0: none, the friction may lift the tool.
    normal_friction_feel: float = 1.0


def _tip_jacobian(model, ctx, tip, q):
    model.SetPositions(ctx, q)
    J = model.CalcJacobianSpatialVelocity(
        ctx, JacobianWrtVariable.kV, tip, np.zeros(3), model.world_frame(), model.world_frame()
    )
    axis = model.CalcRelativeTransform(ctx, model.world_frame(), tip).rotation().matrix()[:, 2]
    return J, axis


def friction_lags(
    config: TeacherConfig, J: np.ndarray, axis: np.ndarray, normal, breakaway
) -> np.ndarray:
    """How far the joints' breakaway friction ``breakaway`` (N m per joint, any signs) can
    hold the tool off the teacher's reference at a pose (tip Jacobian ``J``, rows [w; v],
    tool axis ``axis``): ``[along the normal (m), across it (m), tilt (rad)]``, the worst
    case over the torques' signs (per direction the sum of each joint's share)."""
    c = config
    n = np.asarray(normal, float) / np.linalg.norm(normal)
    P_n = np.outer(n, n)
    P_a = np.eye(3) - np.outer(axis, axis)
    K = c.tangential_stiffness * (np.eye(3) - P_n) + c.normal_stiffness * P_n
    K_q = (
        J[3:].T @ K @ J[3:]
        + c.orientation_stiffness * J[:3].T @ P_a @ J[:3]
        + c.posture_stiffness * np.eye(J.shape[1])
    )
    C = J @ np.linalg.inv(K_q)  # the tip's twist per joint torque
    tau = np.abs(np.asarray(breakaway, float))
    across = np.linalg.svd(np.eye(3) - P_n)[0][:, :2].T
    tilted = np.linalg.svd(P_a)[0][:, :2].T
    return np.array(
        [
            np.abs(n @ C[3:]) @ tau,
            max(np.abs(d @ C[3:]) @ tau for d in across),
            max(np.abs(d @ C[:3]) @ tau for d in tilted),
        ]
    )


def friction_matched(
    config: TeacherConfig,
    model: MultibodyPlant,
    tip_frame: Frame,
    poses,
    normal,
    breakaway,
    time_step: float,
) -> TeacherConfig:
    """``config`` with its stiffnesses raised so that at every joint pose in ``poses`` the
    breakaway friction holds the tool within ``friction_lag_m`` along and across the normal
    and ``friction_tilt_deg`` of tilt (:func:`friction_lags`), the dampings raised with the
    stiffnesses' square root, then lowered together where the explicit damping's ratio at
    ``time_step`` would pass ``max_damping_step_ratio``.  Unchanged where the lags are null
    or there is no friction."""
    from dataclasses import replace

    c = config
    tau = np.abs(np.asarray(breakaway, float)) if breakaway is not None else None
    if (
        (c.friction_lag_m is None and c.friction_tilt_deg is None)
        or tau is None
        or not np.any(tau)
    ):
        return c
    inf = np.inf
    limits = np.array(
        [
            inf if c.friction_lag_m is None else c.friction_lag_m,
            inf if c.friction_lag_m is None else c.friction_lag_m,
            inf if c.friction_tilt_deg is None else np.radians(c.friction_tilt_deg),
        ]
    )
    ctx = model.CreateDefaultContext()
    frames = [_tip_jacobian(model, ctx, tip_frame, q) for q in poses]
    names = ("normal", "tangential", "orientation")
    out = replace(c)
    for _ in range(8):  # the stiffnesses are coupled through the joints
        lag = np.max([friction_lags(out, J, a, normal, tau) for J, a in frames], axis=0)
        scale = np.maximum(lag / limits, 1.0)
        if np.all(scale <= 1.0 + 1e-3):
            break
        for name, s in zip(names, scale):
            setattr(out, f"{name}_stiffness", getattr(out, f"{name}_stiffness") * s)
    for name in names:
        ratio = getattr(out, f"{name}_stiffness") / getattr(c, f"{name}_stiffness")
        setattr(out, f"{name}_damping", getattr(c, f"{name}_damping") * np.sqrt(ratio))
    # Lower the raised Cartesian damping (the joints' own stays) where a joint's explicit
    # damping ratio would pass the cap (or what the given gains had, if more), at least back
    # to what was given.
    given = np.max(
        [_damping_step_ratio(model, ctx, tip_frame, c, q, normal, time_step) for q in poses],
        axis=0,
    )
    raised = np.max(
        [_damping_step_ratio(model, ctx, tip_frame, out, q, normal, time_step) for q in poses],
        axis=0,
    )
    room = np.maximum(c.max_damping_step_ratio, given) - given
    rise = raised - given
    f = float(np.min(np.where(rise > 1e-12, room / np.maximum(rise, 1e-12), 1.0).clip(0, 1)))
    for name in names:
        d0, d1 = getattr(c, f"{name}_damping"), getattr(out, f"{name}_damping")
        setattr(out, f"{name}_damping", float(d0 + f * (d1 - d0)))
    for name in names:
        setattr(out, f"{name}_stiffness", float(getattr(out, f"{name}_stiffness")))
    return out


def _damping_step_ratio(model, ctx, tip, c: TeacherConfig, q, normal, dt) -> np.ndarray:
    """Per joint, d T / M_ii of the teacher's damping at pose ``q``."""
    n = np.asarray(normal, float) / np.linalg.norm(normal)
    P_n = np.outer(n, n)
    J, a = _tip_jacobian(model, ctx, tip, q)
    D = c.tangential_damping * (np.eye(3) - P_n) + c.normal_damping * P_n
    D_rot = c.orientation_damping * (np.eye(3) - np.outer(a, a)) + c.axial_damping * np.outer(a, a)
    D_q = J[3:].T @ D @ J[3:] + J[:3].T @ D_rot @ J[:3] + np.diag(c.joint_damping)
    return dt * np.diag(D_q) / np.diag(model.CalcMassMatrix(ctx))


class CartesianImpedanceTeacher(LeafSystem):
    """Tracks a sampled tip path with a pressing-force profile through a Cartesian impedance.

    ``times`` (T,) uniform with step ``time_step``; ``position``/``velocity`` (T, 3) the tip
    reference on the board (world frame); ``force`` (T,) the pressing force f_d >= 0 (N).  After
    the last sample the reference holds.  Input ``state`` ([q; v]); output ``torque``.
    ``breakaway`` (N m per joint): the joints' friction the hand feels, to which it matches
    its stiffness (:func:`friction_matched`, at ``q_ref`` and ``poses``); None: none.
    ``friction`` (:class:`~fmil_drake.world.sensing.FrictionModel`): the joints' friction the
    hand pushes through along the normal (``normal_friction_feel``); None: none.
    """

    def __init__(
        self,
        model: MultibodyPlant,
        tip_frame: Frame,
        board_normal,
        times,
        position,
        velocity,
        force,
        q_ref,
        config: TeacherConfig,
        contact_stiffness: float,
        time_step: float,
        breakaway=None,
        poses=(),
        friction=None,
    ):
        super().__init__()
        config = friction_matched(
            config, model, tip_frame, [q_ref, *poses], board_normal, breakaway, time_step
        )
        #: The gains in use (raised against the friction: :func:`friction_matched`).
        self.config = config
        n = np.asarray(board_normal, float)
        self._n = n / np.linalg.norm(n)
        self._neg_n = -self._n
        P_n = np.outer(self._n, self._n)
        P_t = np.eye(3) - P_n
        c = config
        self._K = c.tangential_stiffness * P_t + c.normal_stiffness * P_n
        self._D = c.tangential_damping * P_t + c.normal_damping * P_n
        self._force = np.asarray(force, float)
        # Reference moved into the board by the expected penetration f_d / k_contact.
        self._pos = np.asarray(position, float) - np.outer(
            self._force / contact_stiffness, self._n
        )
        self._vel = np.asarray(velocity, float)
        self._t0 = float(times[0])
        #: Update period (the controller's) and the reference's sample spacing.
        self._dt = float(time_step)
        self._grid = float(times[1] - times[0]) if len(times) > 1 else self._dt
        self._last = len(times) - 1
        self._model = model
        self._ctx = model.CreateDefaultContext()
        self._tip = tip_frame
        self._world = model.world_frame()
        self._nq = model.num_positions()
        self._q_ref = np.asarray(q_ref, float)
        self._cfg = c
        self._zero3 = np.zeros(3)
        self._joint_damping = np.asarray(c.joint_damping, float)
        self._friction = friction if c.normal_friction_feel > 0.0 else None
        self._check_damping(q_ref, time_step)
        # Per step (compiled: _step_kernels.teacher_torque) the tip wrench [T; F] is
        # L [axis; p; omega; pdot] + reference + the axial and normal terms, with the reference
        # part K p_d + D pdot_d - n f_d per sample; the joint part kp q_ref - [kp I, diag(d_q)]
        # [q; v].
        nq = self._nq
        m_ = self._neg_n
        cross = np.array([[0.0, m_[2], -m_[1]], [-m_[2], 0.0, m_[0]], [m_[1], -m_[0], 0.0]])
        self._wrench_gain = np.zeros((6, 12))
        self._wrench_gain[:3, :3] = c.orientation_stiffness * cross  # axis x (-n)
        self._wrench_gain[:3, 6:9] = -c.orientation_damping * np.eye(3)
        self._wrench_gain[3:, 3:6] = -self._K
        self._wrench_gain[3:, 9:] = -self._D
        self._wrench_ref = np.zeros((len(self._force), 6))
        self._wrench_ref[:, 3:] = (
            self._pos @ self._K.T + self._vel @ self._D.T - np.outer(self._force, self._n)
        )
        self._joint_gain = -np.hstack(
            [c.posture_stiffness * np.eye(nq), np.diag(self._joint_damping)]
        )
        self._joint_ref = c.posture_stiffness * self._q_ref
        self._axial_gain = c.orientation_damping - c.axial_damping
        self._command = self._force[:, None].copy()  # the held force command, per sample
        self._feel = np.zeros(1)
        # The friction's wrench (J^T W = tau_f) by LU, the SVD (lstsq, its rcond) where the
        # condition number could pass 1 / rcond.
        self._max_cond2 = 1.0 / FRICTION_RCOND**2
        self._friction_terms = None if self._friction is None else self._friction.terms()
        self._kV = JacobianWrtVariable.kV
        from . import _step_kernels

        self._kernels = _step_kernels
        self.state_input = self.DeclareVectorInputPort("state", 2 * self._nq)
        self.felt_force_input = self.DeclareVectorInputPort("felt_force", 1)
        # Discrete state: the integral correction of the pushing force (N), the torque and the
        # force command, both held over the period (state output ports: no Python per step).
        self._feel_group = self.DeclareDiscreteState(1)
        self._torque_group = self.DeclareDiscreteState(self._nq)
        self._command_group = self.DeclareDiscreteState(1)
        self.DeclareInitializationDiscreteUpdateEvent(self._initialize)
        self.DeclarePeriodicDiscreteUpdateEvent(self._dt, 0.0, self._update)
        self.torque_output = self.DeclareStateOutputPort("torque", self._torque_group)
        self.force_command_output = self.DeclareStateOutputPort(
            "force_command", self._command_group
        )

    def _check_damping(self, q: np.ndarray, dt: float) -> None:
        """Refuse gains whose explicit discrete damping would be unstable at ``dt``."""
        m, ctx, c = self._model, self._ctx, self._cfg
        m.SetPositions(ctx, q)
        J = m.CalcJacobianSpatialVelocity(
            ctx, JacobianWrtVariable.kV, self._tip, self._zero3, self._world, self._world
        )
        a = m.CalcRelativeTransform(ctx, self._world, self._tip).rotation().matrix()[:, 2]
        D_rot = c.orientation_damping * (np.eye(3) - np.outer(a, a)) + c.axial_damping * np.outer(
            a, a
        )
        D = J[3:].T @ self._D @ J[3:] + J[:3].T @ D_rot @ J[:3] + np.diag(self._joint_damping)
        ratio = dt * np.diag(D) / np.diag(m.CalcMassMatrix(ctx))
        if ratio.max() >= 1.0:
            raise ValueError(
                f"TeacherConfig: damping too high for a {dt} s step on joint "
                f"{int(ratio.argmax()) + 1} (d dt / M_ii = {ratio.max():.2f} >= 1)"
            )

    def _index(self, t: float) -> int:
        return min(max(int(round((t - self._t0) / self._grid)), 0), self._last)

    def _initialize(self, context: Context, xd) -> None:
        k = self._index(context.get_time())
        xd.set_value(self._torque_group, self._torque(context, k, 0.0))
        xd.set_value(self._command_group, self._command[k])

    def _update(self, context: Context, xd) -> None:
        """At each period: the torque from the measured state (held until the next), then
        the feel's integral correction of the pushing force."""
        k = min(max(int(round((context.get_time() - self._t0) / self._grid)), 0), self._last)
        integral = context.get_discrete_state(self._feel_group)[0]
        xd.set_value(self._torque_group, self._torque(context, k, integral))
        xd.set_value(self._command_group, self._command[k])
        f = self._force[k]
        if f > 0.0:
            error = f - self.felt_force_input.Eval(context)[0]
            self._feel[0] = integral + self._dt * self._cfg.force_feel_rate * error
        else:
            self._feel[0] = integral  # not pressing: nothing to correct (and no wind-up)
        xd.set_value(self._feel_group, self._feel)

    def _torque(self, context: Context, k: int, integral: float) -> np.ndarray:
        x = self.state_input.Eval(context)
        m, ctx = self._model, self._ctx
        m.SetPositions(ctx, x[: self._nq])
        X = m.CalcRelativeTransform(ctx, self._world, self._tip).GetAsMatrix4()
        J = m.CalcJacobianSpatialVelocity(
            ctx, self._kV, self._tip, self._zero3, self._world, self._world
        )
        push = integral
        if self._friction is not None:
            # The tip force the joints' friction amounts to (tau_f = J^T W_f), its normal part
            # pushed through.
            push += self._cfg.normal_friction_feel * self._friction_push(J, x[self._nq :])
        tau = np.empty(self._nq)
        self._kernels.teacher_torque(
            X,
            J,
            x,
            m.CalcGravityGeneralizedForces(ctx),
            self._wrench_gain,
            self._wrench_ref[k],
            self._axial_gain,
            self._n,
            push,
            self._joint_ref,
            self._joint_gain,
            tau,
        )
        return tau

    def _friction_push(self, J: np.ndarray, v: np.ndarray) -> float:
        """n . F_f of the tip wrench W_f = [m; F_f] with J^T W_f = tau_f(v):
        ``lstsq(J.T, tau_f, rcond=FRICTION_RCOND)``, by LU where the condition number of J is
        surely below 1 / rcond (||J||_F ||J^-1||_F bounds it), so that no singular value is
        cut and both give the same W_f to round-off."""
        s, ok = self._kernels.friction_normal_push(
            J, v, *self._friction_terms, self._n, self._max_cond2
        )
        if ok:
            return s
        W = np.linalg.lstsq(J.T, self._friction.torque(v), rcond=FRICTION_RCOND)[0]
        return float(W[3:] @ self._n)
