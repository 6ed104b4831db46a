"""Cartesian pen-tip path -> joint trajectory (paper Sec. 3.2: the desired Q_d, Qd_d, Qdd_d).

:func:`tip_path_to_joint_trajectory` turns a densely sampled pen-tip path p(t), its velocity and
acceleration (e.g. a DMP rollout at 1 kHz) into joint positions, velocities and accelerations
that are *consistent with each other* (Qd_d is the time derivative of Q_d along the path) and
that keep the pen perpendicular to the board.

How (docs/DESIGN.md, "Path IK"):

1. **Drake's InverseKinematics once, at the start**
   (:func:`~fmil_drake.world.kinematics.solve_tip_ik`, regularized toward the caller's start
   guess): it picks the arm's posture (elbow/wrist branch) and the pen's rotation about its own
   axis, the one free rotation of the 5-D task.
2. **The pen's rotation about its axis is then held constant** along the path (the pen does not
   spin; projected so its axis is exactly ``-n``).  The task becomes a full 6-D pose per sample,
   so q(t) is a *function of p(t)*: a closed drawing gives a closed joint path (a damped
   least-squares integration with a null-space term drifts instead), and the derivatives are
   exact: ``Qd = J^-1 [0; pd]``, ``Qdd = J^-1 ([0; pdd] - Jdot Qd)``.
3. **Vectorized Newton, coarse to fine**: the kinematics is Drake's own model written as a
   product of exponentials (:class:`ChainKinematics`, joint screws read from the plant at q = 0
   and checked against the plant's forward kinematics), so every sample is solved at once with
   numpy.  Knots about every ``knot_spacing_m`` of tip travel are solved in sequence (warm
   starts), the dense samples then from the knots' interpolation in a few vectorized Newton
   steps.  A 30 s path at 1 kHz takes well under a second.
4. **Checks**: joint position and velocity limits (the plant's), distance to singularities, and
   the result's forward kinematics against the Drake plant on a few samples.  Failures raise
   :class:`~fmil_drake.errors.UnreachableError` naming the time, the tip position and the cause.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import Frame, RevoluteJoint
from pydrake.trajectories import PiecewisePolynomial

from ..errors import UnreachableError
from .kinematics import solve_tip_ik


@dataclass
class PathIKConfig:
    """Settings of :func:`tip_path_to_joint_trajectory` (SI units)."""

    #: Tip travel between two knots solved in sequence (the dense samples start from their
    #: interpolation).
    knot_spacing_m: float = 0.01
    #: ... and at least this often (s).
    knot_max_interval_s: float = 0.25
    #: Newton iterations allowed per solve.
    max_newton_iterations: int = 12
    #: Convergence: tip position (m) and pen orientation (rad) residuals.
    position_tolerance_m: float = 1e-10
    angle_tolerance_rad: float = 1e-10
    #: Largest joint step of one Newton iteration (rad); longer steps are scaled down.
    max_newton_step_rad: float = 0.3
    #: Smallest singular value of the 6x6 tip Jacobian accepted on the path (m or rad per rad).
    min_singular_value: float = 1e-3
    #: Check the singular values on every k-th sample (joint velocity limits catch the rest).
    singularity_check_stride: int = 10
    #: Fraction of the joint velocity limits (the plant's) the path may use.
    velocity_limit_fraction: float = 1.0
    #: Samples checked against the Drake plant's own forward kinematics.
    verify_samples: int = 16
    verify_tolerance_m: float = 1e-8


@dataclass
class JointTrajectory:
    """Desired joint motion sampled at times ``t``: ``q``, ``qd``, ``qdd`` of shape (T, n)."""

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray

    @property
    def num_joints(self) -> int:
        return self.q.shape[1]

    def samples(self) -> np.ndarray:
        """(T, 3n) rows ``[q, qd, qdd]``: the layout of the controllers' ``desired`` port."""
        return np.hstack([self.q, self.qd, self.qdd])

    def as_piecewise_polynomial(self) -> PiecewisePolynomial:
        """First-order hold through the 3n-vector ``[q; qd; qdd]`` at the sample times.

        Feed it to ``TrajectorySource(pp)`` (``output_derivative_order=0``) for the
        controllers' ``desired`` input; at the sample times it is exact.
        """
        return PiecewisePolynomial.FirstOrderHold(self.t, self.samples().T)


class ChainKinematics:
    """Forward kinematics and tip Jacobian of a revolute chain, vectorized over samples.

    Product of exponentials: ``X_W_tip(q) = exp(xi_1 q_1) ... exp(xi_n q_n) X_W_tip(0)``, with
    each joint's axis direction and a point on it read from the Drake plant at q = 0.
    :meth:`from_plant` checks the model against ``plant``'s own kinematics.
    """

    def __init__(
        self, axes: np.ndarray, points: np.ndarray, R_tip0: np.ndarray, p_tip0: np.ndarray
    ):
        self.axes = np.asarray(axes, float)  # (n, 3) unit axes at q = 0
        self.points = np.asarray(points, float)  # (n, 3) a point on each axis at q = 0
        self.R_tip0 = np.asarray(R_tip0, float)
        self.p_tip0 = np.asarray(p_tip0, float)
        n = len(self.axes)
        K = np.zeros((n, 3, 3))
        for i, w in enumerate(self.axes):
            K[i] = [[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]]
        self._K = K
        self._K2 = K @ K

    @property
    def num_joints(self) -> int:
        return len(self.axes)

    @classmethod
    def from_plant(
        cls, plant: MultibodyPlant, tip_frame: Frame, check_tolerance: float = 1e-9
    ) -> ChainKinematics:
        """Screws of ``plant``'s joints (all its positions must be revolute joints)."""
        n = plant.num_positions()
        ctx = plant.CreateDefaultContext()
        plant.SetPositions(ctx, np.zeros(n))
        axes = np.zeros((n, 3))
        points = np.zeros((n, 3))
        found = np.zeros(n, bool)
        for index in plant.GetJointIndices():
            joint = plant.get_joint(index)
            if joint.num_positions() == 0:
                continue
            if not isinstance(joint, RevoluteJoint):
                raise ValueError(f"ChainKinematics: joint {joint.name()!r} is not revolute")
            i = joint.position_start()
            X_WF = joint.frame_on_parent().CalcPoseInWorld(ctx)
            axes[i] = X_WF.rotation().multiply(joint.revolute_axis())
            points[i] = X_WF.translation()
            found[i] = True
        if not found.all():
            raise ValueError("ChainKinematics: every position must belong to a revolute joint")
        X = tip_frame.CalcPoseInWorld(ctx)
        kin = cls(axes, points, X.rotation().matrix(), X.translation())
        rng = np.random.default_rng(0)
        Q = rng.uniform(-np.pi, np.pi, (4, n))
        R, p = kin.fk(Q)
        for k, q in enumerate(Q):
            plant.SetPositions(ctx, q)
            Xq = tip_frame.CalcPoseInWorld(ctx)
            if (
                np.abs(Xq.translation() - p[k]).max() > check_tolerance
                or np.abs(Xq.rotation().matrix() - R[k]).max() > check_tolerance
            ):
                raise ValueError(
                    "ChainKinematics: the product-of-exponentials model does not "
                    "reproduce the plant's forward kinematics (not a serial chain "
                    "ending at the tip frame?)"
                )
        return kin

    def geometry(self, q: np.ndarray, prefixes: bool = False):
        """Tip rotation (N, 3, 3) and position (N, 3), joint axes and axis points (N, n, 3).

        ``q`` is (N, n).  Written with (N*3, 3) x (3, 3) products against the constant screw
        matrices (BLAS) rather than batched 3x3 products.  ``prefixes``: also return
        :meth:`prefix_transforms`' rotations and translations, computed on the way.
        """
        q = np.atleast_2d(np.asarray(q, float))
        N, n = q.shape
        s, c1 = np.sin(q), 1.0 - np.cos(q)
        R = np.broadcast_to(np.eye(3), (N, 3, 3)).copy()
        p = np.zeros((N, 3))
        z = np.empty((N, n, 3))
        o = np.empty((N, n, 3))
        if prefixes:
            Rs = np.empty((N, n + 1, 3, 3))
            ps = np.empty((N, n + 1, 3))
            Rs[:, 0], ps[:, 0] = R, p
        for i in range(n):
            # exp(xi_i q_i) = (R_i, (I - R_i) a_i) with R_i = I + sin K + (1 - cos) K^2; the
            # axis of joint i moves with the product (R, p) of the transforms of joints < i.
            R2 = R.reshape(-1, 3)
            z[:, i] = R2.dot(self.axes[i]).reshape(N, 3)
            Ra = R2.dot(self.points[i]).reshape(N, 3)
            o[:, i] = Ra + p
            R = (
                R
                + s[:, i, None, None] * (R2 @ self._K[i]).reshape(N, 3, 3)
                + c1[:, i, None, None] * (R2 @ self._K2[i]).reshape(N, 3, 3)
            )
            p = o[:, i] - R.reshape(-1, 3).dot(self.points[i]).reshape(N, 3)
            if prefixes:
                Rs[:, i + 1], ps[:, i + 1] = R, p
        p_tip = R.reshape(-1, 3).dot(self.p_tip0).reshape(N, 3) + p
        R_tip = (R.reshape(-1, 3) @ self.R_tip0).reshape(N, 3, 3)
        if prefixes:
            return R_tip, p_tip, z, o, Rs, ps
        return R_tip, p_tip, z, o

    def prefix_transforms(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``exp(xi_1 q_1) ... exp(xi_k q_k)`` for k = 0..n: rotations (N, n+1, 3, 3) and
        translations (N, n+1, 3).  A point fixed to the body that joints 1..k move, at world
        position x0 when q = 0, is at ``R[:, k] x0 + p[:, k]``."""
        q = np.atleast_2d(np.asarray(q, float))
        N, n = q.shape
        s, c1 = np.sin(q), 1.0 - np.cos(q)
        Rs = np.empty((N, n + 1, 3, 3))
        ps = np.empty((N, n + 1, 3))
        R = np.broadcast_to(np.eye(3), (N, 3, 3)).copy()
        p = np.zeros((N, 3))
        Rs[:, 0], ps[:, 0] = R, p
        for i in range(n):
            R2 = R.reshape(-1, 3)
            o = R2.dot(self.points[i]).reshape(N, 3) + p
            R = (
                R
                + s[:, i, None, None] * (R2 @ self._K[i]).reshape(N, 3, 3)
                + c1[:, i, None, None] * (R2 @ self._K2[i]).reshape(N, 3, 3)
            )
            p = o - R.reshape(-1, 3).dot(self.points[i]).reshape(N, 3)
            Rs[:, i + 1], ps[:, i + 1] = R, p
        return Rs, ps

    @staticmethod
    def _jacobian_from(p_tip, z, o) -> np.ndarray:
        N, n, _ = z.shape
        J = np.empty((N, 6, n))
        w = np.swapaxes(z, 1, 2)  # (N, 3, n)
        d = np.swapaxes(p_tip[:, None, :] - o, 1, 2)
        J[:, :3] = w
        J[:, 3] = w[:, 1] * d[:, 2] - w[:, 2] * d[:, 1]
        J[:, 4] = w[:, 2] * d[:, 0] - w[:, 0] * d[:, 2]
        J[:, 5] = w[:, 0] * d[:, 1] - w[:, 1] * d[:, 0]
        return J

    def fk_and_jacobian(self, q: np.ndarray):
        """Tip rotation (N, 3, 3), position (N, 3) and Jacobian (N, 6, n), rows [w; v].

        The Jacobian maps joint velocities to the tip frame's angular velocity and its
        origin's translational velocity, both in the world frame.
        """
        R_tip, p_tip, z, o = self.geometry(q)
        return R_tip, p_tip, self._jacobian_from(p_tip, z, o)

    def fk(self, q: np.ndarray):
        R_tip, p_tip, _, _ = self.geometry(q)
        return R_tip, p_tip

    def jacobian(self, q: np.ndarray) -> np.ndarray:
        return self.fk_and_jacobian(q)[2]

    def jacobian_dot_times_v(self, q: np.ndarray, v: np.ndarray, geometry=None) -> np.ndarray:
        """``Jdot(q, v) v`` (N, 6), rows [angular; translational], analytic.

        Axis i is carried by the body moving with the twist of joints < i (angular velocity
        W_i, velocity v0_i of the point at the world origin), so ``zdot_i = W_i x z_i`` and
        ``odot_i = v0_i + W_i x o_i``; then ``Jdot_w v = sum zdot_i v_i`` and
        ``Jdot_v v = sum (zdot_i x (p - o_i) + z_i x (pdot - odot_i)) v_i``.
        ``geometry`` may pass :meth:`geometry`'s result at ``q``.
        """
        v = np.atleast_2d(v)
        _, p, z, o = geometry if geometry is not None else self.geometry(q)
        zv = z * v[:, :, None]
        W = np.cumsum(zv, axis=1) - zv  # exclusive sums: joints < i
        ozv = np.cross(o, zv)
        v0 = np.cumsum(ozv, axis=1) - ozv
        zdot = np.cross(W, z)
        odot = v0 + np.cross(W, o)
        pdot = ozv.sum(axis=1) + np.cross(zv.sum(axis=1), p)
        ang = (zdot * v[:, :, None]).sum(axis=1)
        lin = np.cross(zdot, p[:, None, :] - o) + np.cross(z, pdot[:, None, :] - odot)
        lin = (lin * v[:, :, None]).sum(axis=1)
        return np.hstack([ang, lin])


def _rotation_error(R_d: np.ndarray, R: np.ndarray) -> np.ndarray:
    """World-frame rotation vector taking R to R_d (N, 3) (exact log map, angles < pi)."""
    E = R_d @ np.swapaxes(R, 1, 2)
    vee = 0.5 * np.stack(
        [E[:, 2, 1] - E[:, 1, 2], E[:, 0, 2] - E[:, 2, 0], E[:, 1, 0] - E[:, 0, 1]], axis=1
    )
    s = np.linalg.norm(vee, axis=1)
    c = 0.5 * (np.trace(E, axis1=1, axis2=2) - 1.0)
    angle = np.arctan2(s, c)
    scale = np.where(s > 1e-12, angle / np.where(s > 1e-12, s, 1.0), 1.0)
    return vee * scale[:, None]


def _newton(
    kin: ChainKinematics, q: np.ndarray, R_d: np.ndarray, p_d: np.ndarray, cfg: PathIKConfig
):
    """Vectorized Newton on the 6-D tip pose.

    Returns q, a per-sample converged flag, and the geometry and Jacobian at the returned q.
    """
    q = np.array(q, float)
    for _ in range(cfg.max_newton_iterations + 1):
        geometry = kin.geometry(q)
        R, p, z, o = geometry
        J = kin._jacobian_from(p, z, o)
        e = np.hstack([_rotation_error(R_d, R), p_d - p])
        converged = (np.abs(e[:, 3:]).max(axis=1) < cfg.position_tolerance_m) & (
            np.abs(e[:, :3]).max(axis=1) < cfg.angle_tolerance_rad
        )
        if converged.all():
            break
        active = ~converged
        dq = np.linalg.solve(J[active], e[active][..., None])[..., 0]
        big = np.abs(dq).max(axis=1, initial=0.0)
        dq *= np.minimum(1.0, cfg.max_newton_step_rad / np.maximum(big, 1e-300))[:, None]
        q[active] += dq
    return q, converged, geometry, J


def _hermite(t: np.ndarray, tk: np.ndarray, qk: np.ndarray, vk: np.ndarray) -> np.ndarray:
    """Cubic Hermite interpolation of knots (tk, qk, vk) at times t (vectorized)."""
    j = np.clip(np.searchsorted(tk, t, side="right") - 1, 0, len(tk) - 2)
    h = (tk[j + 1] - tk[j])[:, None]
    x = (t - tk[j])[:, None] / h
    h00 = (1 + 2 * x) * (1 - x) ** 2
    h10 = x * (1 - x) ** 2
    h01 = x**2 * (3 - 2 * x)
    h11 = x**2 * (x - 1)
    return h00 * qk[j] + h10 * h * vk[j] + h01 * qk[j + 1] + h11 * h * vk[j + 1]


def pen_rotation(R_tip: np.ndarray, normal: np.ndarray) -> np.ndarray:
    """The rotation closest to ``R_tip`` whose +z is exactly ``-normal`` (pen perpendicular)."""
    z = -np.asarray(normal, float) / np.linalg.norm(normal)
    x = R_tip[:, 0] - (R_tip[:, 0] @ z) * z
    if np.linalg.norm(x) < 1e-6:
        x = R_tip[:, 1] - (R_tip[:, 1] @ z) * z
        x = np.cross(x, z)
    x /= np.linalg.norm(x)
    return np.column_stack([x, np.cross(z, x), z])


def _where(t: np.ndarray, p: np.ndarray, k: int) -> str:
    return f"t = {t[k]:.3f} s, tip position {np.round(p[k], 4).tolist()} m"


def _knot_indices(t: np.ndarray, p: np.ndarray, spacing: float, max_interval: float) -> np.ndarray:
    """Sample indices about every ``spacing`` of tip travel and at least every
    ``max_interval`` seconds (first and last included)."""
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(p, axis=0), axis=1))])
    by_travel = np.searchsorted(s, np.arange(0.0, s[-1], spacing))
    by_time = np.searchsorted(t, np.arange(t[0], t[-1], max_interval))
    return np.unique(np.concatenate([by_travel, by_time, [len(p) - 1]]))


def tip_path_to_joint_trajectory(
    plant: MultibodyPlant,
    tip_frame: Frame,
    t,
    p,
    pd,
    pdd,
    normal,
    q_start,
    config: PathIKConfig | None = None,
    kinematics: ChainKinematics | None = None,
) -> JointTrajectory:
    """Joint trajectory that moves ``tip_frame`` along ``p(t)`` with its +z along ``-normal``.

    ``t`` (T,), ``p``, ``pd``, ``pdd`` (T, 3): the tip path and its first two time derivatives
    in the world frame (``pd``/``pdd`` must be the derivatives of ``p``; the joint derivatives
    are computed from them exactly).  ``plant`` is a finalized plant whose positions are the
    arm's joints (:func:`~fmil_drake.world.scene.make_plant_model` or the scene's plant);
    ``q_start`` is the posture guess for the first sample (Drake IK regularized toward it
    chooses the branch and the pen's rotation about its axis, which is then kept).
    ``kinematics`` may pass a prebuilt :class:`ChainKinematics` of the same plant/frame.

    Raises :class:`UnreachableError` naming the time and tip position where the path leaves
    the workspace, crosses a joint position or velocity limit or nears a singularity.
    """
    cfg = config or PathIKConfig()
    t = np.asarray(t, float)
    p, pd, pdd = (np.asarray(x, float).reshape(len(t), 3) for x in (p, pd, pdd))
    normal = np.asarray(normal, float) / np.linalg.norm(normal)
    kin = kinematics or ChainKinematics.from_plant(plant, tip_frame)
    n = kin.num_joints
    if n != 6:
        raise ValueError(f"tip_path_to_joint_trajectory needs a 6-joint arm, got {n}")
    lower, upper = plant.GetPositionLowerLimits(), plant.GetPositionUpperLimits()
    v_max = cfg.velocity_limit_fraction * plant.GetVelocityUpperLimits()
    names = [
        plant.get_joint(j).name()
        for j in plant.GetJointIndices()
        if plant.get_joint(j).num_positions() == 1
    ]

    # 1. Drake IK at the first sample: posture branch and the pen's rotation about its axis.
    try:
        q0 = solve_tip_ik(plant, tip_frame, p[0], normal, q_start)
    except UnreachableError as e:
        raise UnreachableError(
            f"tip path unreachable at its start ({_where(t, p, 0)}): {e}"
        ) from None
    R_d = pen_rotation(kin.fk(q0[None])[0][0], normal)[None]

    # 2. Knots in sequence, warm-started from the previous knot (with its velocity).
    knots = _knot_indices(t, p, cfg.knot_spacing_m, cfg.knot_max_interval_s)
    q_knots = np.empty((len(knots), n))
    v_knots = np.empty((len(knots), n))
    zeros = np.zeros((len(t), 3))
    twist = np.hstack([zeros, pd])
    q_prev, v_prev, t_prev = q0, np.zeros(n), t[0]
    for j, k in enumerate(knots):
        guess = q_prev + (t[k] - t_prev) * v_prev
        q_k, ok, _, J_k = _newton(kin, guess[None], R_d, p[k][None], cfg)
        if not ok[0]:
            _raise_knot_failure(plant, tip_frame, t, p, k, normal, q_prev)
        q_knots[j] = q_prev = q_k[0]
        v_knots[j] = v_prev = np.linalg.lstsq(J_k[0], twist[k], rcond=None)[0]
        t_prev = t[k]

    # 3. Dense samples from the knots' cubic Hermite interpolation, vectorized Newton.
    if len(knots) > 1:
        guess = _hermite(t, t[knots], q_knots, v_knots)
    else:
        guess = np.repeat(q_knots, len(t), axis=0)
    q, ok, geometry, J = _newton(kin, guess, R_d, p, cfg)
    if not ok.all():
        k = int(np.argmin(ok))
        raise UnreachableError(f"tip path: no converged joint solution at {_where(t, p, k)}")

    # 4. Exact derivatives and the checks.
    stride = max(1, cfg.singularity_check_stride)
    sigma_min = np.linalg.svd(J[::stride], compute_uv=False)[:, -1]
    if sigma_min.min() < cfg.min_singular_value:
        k = int(np.argmin(sigma_min)) * stride
        raise UnreachableError(
            f"tip path passes too close to a kinematic singularity at "
            f"{_where(t, p, k)} (smallest Jacobian singular value "
            f"{sigma_min[k // stride]:.2e})"
        )
    qd = np.linalg.solve(J, twist[..., None])[..., 0]
    bias = kin.jacobian_dot_times_v(q, qd, geometry)
    qdd = np.linalg.solve(J, (np.hstack([zeros, pdd]) - bias)[..., None])[..., 0]
    _check_limits(t, p, q, qd, lower, upper, v_max, names)
    _verify_with_plant(plant, tip_frame, kin, t, p, q, R_d[0], cfg)
    return JointTrajectory(t=t, q=q, qd=qd, qdd=qdd)


def _raise_knot_failure(plant, tip_frame, t, p, k, normal, q_guess) -> None:
    """Why a knot failed: out of reach, or reachable only with another pen rotation."""
    try:
        solve_tip_ik(plant, tip_frame, p[k], normal, q_guess)
    except UnreachableError:
        raise UnreachableError(
            f"tip path unreachable at {_where(t, p, k)} with the pen "
            f"perpendicular to the board (normal "
            f"{np.round(normal, 3).tolist()})"
        ) from None
    raise UnreachableError(
        f"tip path unreachable at {_where(t, p, k)} without changing the "
        "posture branch or the pen's rotation about its axis (only "
        "continuous paths from the start posture are supported)"
    )


def _check_limits(t, p, q, qd, lower, upper, v_max, names) -> None:
    for what, bad, value in (
        ("position below its lower limit", q < lower, q),
        ("position above its upper limit", q > upper, q),
        ("velocity beyond its limit", np.abs(qd) > v_max, qd),
    ):
        if bad.any():
            k = int(np.argmax(bad.any(axis=1)))
            i = int(np.argmax(bad[k]))
            raise UnreachableError(
                f"tip path needs joint {names[i]} {what} at {_where(t, p, k)}: "
                f"{value[k, i]:.4f} (limits [{lower[i]:.4f}, {upper[i]:.4f}] rad, "
                f"+-{v_max[i]:.4f} rad/s)"
            )


def _verify_with_plant(plant, tip_frame, kin, t, p, q, R_d, cfg) -> None:
    """The dense solution's tip, by the Drake plant's own kinematics, on a few samples."""
    ctx = plant.CreateDefaultContext()
    for k in np.unique(np.linspace(0, len(t) - 1, cfg.verify_samples).astype(int)):
        plant.SetPositions(ctx, q[k])
        X = tip_frame.CalcPoseInWorld(ctx)
        err = max(np.abs(X.translation() - p[k]).max(), np.abs(X.rotation().matrix() - R_d).max())
        if err > cfg.verify_tolerance_m:
            raise RuntimeError(
                f"path IK: the plant's forward kinematics differs from the "
                f"vectorized model by {err:.2e} at t = {t[k]:.3f} s"
            )


def circle_path(
    center,
    normal,
    radius: float,
    period: float,
    duration: float,
    dt: float = 1e-3,
    ramp_s: float = 1.0,
):
    """A circle in the plane through ``center`` perpendicular to ``normal``, drawn from rest.

    The angular speed ramps up smoothly (quintic smoothstep, C2) from 0 to ``2 pi / period``
    over ``ramp_s``.  Returns ``t`` (T,) and ``p, pd, pdd`` (T, 3), analytic.  Useful for
    tests, benchmarks and free-space tracking checks.
    """
    center = np.asarray(center, float)
    z = np.asarray(normal, float) / np.linalg.norm(normal)
    e1 = np.cross(z, [0.0, 0.0, 1.0])
    if np.linalg.norm(e1) < 1e-6:
        e1 = np.cross(z, [1.0, 0.0, 0.0])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(z, e1)
    t = np.arange(int(round(duration / dt)) + 1) * dt
    w = 2.0 * np.pi / period
    x = np.clip(t / ramp_s, 0.0, 1.0)
    g = x**3 * (10 - 15 * x + 6 * x**2)  # speed profile 0 -> 1
    gd = 30 * x**2 * (1 - x) ** 2 / ramp_s
    ramp_area = ramp_s * (x**4 * (2.5 - 3 * x + x**2))  # integral of g over [0, t]
    theta = w * np.where(t < ramp_s, ramp_area, 0.5 * ramp_s + (t - ramp_s))
    thd = w * g
    thdd = w * gd
    c, s = np.cos(theta)[:, None], np.sin(theta)[:, None]
    u = c * e1 + s * e2  # radial
    up = -s * e1 + c * e2  # tangential
    p = center + radius * u
    pd = radius * thd[:, None] * up
    pdd = radius * (thdd[:, None] * up - (thd**2)[:, None] * u)
    return t, p, pd, pdd


class OnlineTipIK:
    """The tip path's joint solution one sample at a time (the online skill's joint
    reference): the same Newton on the 6-D tip pose as :func:`tip_path_to_joint_trajectory`,
    warm-started at the previous solution, the pen's rotation ``R_d`` kept; joint velocity and
    acceleration from the tip's exactly (``J qd = [0; pd]``, ``J qdd = [0; pdd] - Jd qd``).
    Raises :class:`UnreachableError` where Newton does not converge (out of reach)."""

    def __init__(
        self, kinematics: ChainKinematics, R_d: np.ndarray, config: PathIKConfig | None = None
    ):
        self.kin = kinematics
        self.R_d = np.asarray(R_d, float)[None]
        self.cfg = config or PathIKConfig()

    def __call__(
        self, q_guess: np.ndarray, p: np.ndarray, pd: np.ndarray, pdd: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        q, ok, geometry, J = _newton(
            self.kin,
            np.asarray(q_guess, float)[None],
            self.R_d,
            np.asarray(p, float)[None],
            self.cfg,
        )
        if not ok[0]:
            raise UnreachableError(
                f"tip position {np.round(p, 4).tolist()}: no converged joint "
                "solution (out of reach)"
            )
        zeros = np.zeros(3)
        qd = np.linalg.solve(J[0], np.concatenate([zeros, pd]))
        bias = self.kin.jacobian_dot_times_v(q, qd[None], geometry)[0]
        qdd = np.linalg.solve(J[0], np.concatenate([zeros, pdd]) - bias)
        return q[0], qd, qdd
