"""Whole-arm clearance of a tool-tip path, for the avoidance refinement (issue 11).

:class:`ArmClearance` is a :class:`~fmil_drake.learning.detour.ClearanceModel`: given the tool
tip's path on the work surface it solves the joint path (the pen perpendicular to the surface,
its rotation about its axis that of the start pose, as the reproduction does) and measures, at
every sample, the smallest distance between any robot link or tool geometry and any obstacle.

The geometry is the scene's own collision geometry, covered by sphere sets (each cylinder by
spheres along its axis, spaced at most its radius apart, each of radius ``sqrt(r^2 + (s/2)^2)``
so the set holds the cylinder), and the obstacles by spheres too (paper rule 4).
Both cover the true shapes (an obstacle by its sphere cover:
:meth:`~fmil_drake.scenario.ObstacleConfig.cover`), so the distances are lower bounds of the true ones; the planned
joint path is checked afterwards with Drake's exact signed distances
(:func:`fmil_drake.preflight.check_reproduction_plan`).  Everything is vectorized over the
samples (:meth:`~fmil_drake.trajectory.ChainKinematics.prefix_transforms`), so a 30 s path
sampled every 10 ms is measured in milliseconds, once per enhancement node.

The arm's redundancy for this task is the tool's rotation about its own axis.  For a tool
coaxial with the flange (the pen) that rotation turns only wrist 3, which moves no other link:
it cannot clear anything (docs/DESIGN.md, "Whole-arm avoidance"), so the refinement moves the
tip path itself, measured on the whole arm.
"""
from __future__ import annotations

import numpy as np
from pydrake.geometry import Box, Capsule, Cylinder, Sphere

from .learning.detour import Worst
from .trajectory import ChainKinematics, PathIKConfig, _newton, tip_path_to_joint_trajectory


def _cover(shape) -> tuple[np.ndarray, np.ndarray]:
    """Sphere centres (m, 3) in the geometry's frame and radii (m,) that hold ``shape``."""
    if isinstance(shape, Sphere):
        return np.zeros((1, 3)), np.array([shape.radius()])
    if isinstance(shape, (Cylinder, Capsule)):
        r, L = shape.radius(), shape.length()
        n = max(2, int(np.ceil(L / r)) + 1)
        z = np.linspace(-0.5 * L, 0.5 * L, n)
        gap = L / (n - 1)
        radius = np.hypot(r, 0.5 * gap) if isinstance(shape, Cylinder) else r
        return np.column_stack([np.zeros(n), np.zeros(n), z]), np.full(n, radius)
    if isinstance(shape, Box):
        size = np.array([shape.width(), shape.depth(), shape.height()])
        return np.zeros((1, 3)), np.array([0.5 * np.linalg.norm(size)])
    raise ValueError(f"no sphere cover for a {type(shape).__name__} collision geometry")


class ArmClearance:
    """The robot's and tool's clearance from the obstacles along a tool-tip path (module
    docstring).  ``probe`` is a :class:`~fmil_drake.scene_checks.SceneProbe` of the scenario
    (its plant's collision geometry), ``model`` the robot model the joint path is solved on
    (:func:`~fmil_drake.scene.make_plant_model`), ``envelopes`` [(centre, radius)] of the
    obstacles, ``board`` the work surface's (centre, unit normal), ``q_start`` the posture
    guess of the start pose (``robot.q0``)."""

    def __init__(self, probe, model, envelopes, board, q_start, kinematics=None,
                 ik: PathIKConfig | None = None, owner=None, on_surface: bool = True) -> None:
        plant = probe.scene.plant
        inspector = probe.scene.scene_graph.model_inspector()
        ctx = plant.CreateDefaultContext()
        ur5 = probe.scene.ur5
        plant.SetPositions(ctx, ur5, np.zeros(plant.num_positions(ur5)))
        # Which joints move each body: prefix length k (joints 1..k).
        prefix: dict = {}
        for j in plant.GetJointIndices(ur5):
            joint = plant.get_joint(j)
            if joint.num_positions() != 1:
                continue
            k = joint.position_start() + 1
            for b in plant.GetBodiesKinematicallyAffectedBy([j]):
                prefix[b] = max(prefix.get(b, 0), k)
        centres, radii, links, names = [], [], [], []
        for gid, name in probe.names.items():
            body = plant.GetBodyFromFrameId(inspector.GetFrameId(gid))
            X_WG = plant.EvalBodyPoseInWorld(ctx, body).multiply(inspector.GetPoseInFrame(gid))
            c, r = _cover(inspector.GetShape(gid))
            centres.append(X_WG.multiply(c.T).T)
            radii.append(r)
            links += [prefix.get(body.index(), 0)] * len(r)
            names += [name] * len(r)
        self.centres0 = np.vstack(centres)
        self.radii = np.concatenate(radii)
        self.prefix = np.array(links, dtype=int)
        self.names = names
        self._groups = [(int(k), np.flatnonzero(self.prefix == k)) for k in np.unique(self.prefix)]
        self.obstacle_centres = np.array([np.asarray(c, float) for c, _ in envelopes]).reshape(-1, 3)
        self.obstacle_radii = np.array([float(r) for _, r in envelopes])
        #: the obstacle (scenario index) each sphere of ``envelopes`` belongs to
        self.owner = (np.arange(len(envelopes)) if owner is None
                      else np.asarray(owner, dtype=int))
        self.model = model
        self.tip = model.GetFrameByName("tool_tip")
        self.kin = kinematics or ChainKinematics.from_plant(model, self.tip)
        self.board_centre = np.asarray(board[0], float)
        self.normal = np.asarray(board[1], float) / np.linalg.norm(board[1])
        self.q_start = np.asarray(q_start, float)
        #: The tip path lies on the surface (projected onto it; the tool along -normal);
        #: False: a path in space, used as given (the task's ``path_on_surface``).
        self.on_surface = bool(on_surface)
        self.ik = ik or PathIKConfig()
        self._R_d: np.ndarray | None = None
        self._q: np.ndarray | None = None

    @property
    def n_spheres(self) -> int:
        return len(self.radii)

    def joint_path(self, path: np.ndarray, warm_rows: np.ndarray | None = None) -> np.ndarray:
        """Joint positions (T, 6) putting the tip on ``path`` (T, 3) projected onto the
        surface, warm-started from the previous call's solution (``warm_rows``: ``path`` is
        those rows of it, moved a little; the stored solution is kept)."""
        n = self.normal
        p = (path - ((path - self.board_centre) @ n)[:, None] * n if self.on_surface
             else np.asarray(path, float))
        if warm_rows is not None and self._q is not None:
            q, ok, _, _ = _newton(self.kin, self._q[warm_rows], self._R_d, p, self.ik)
            if ok.all():
                return q
        if self._q is not None and len(self._q) == len(p):
            q, ok, _, _ = _newton(self.kin, self._q, self._R_d, p, self.ik)
            if ok.all():
                self._q = q
                return q
        zeros = np.zeros_like(p)
        # Knots by tip travel only (the times are nominal: no velocities are needed here).
        times = np.arange(len(p), dtype=float) * 1e-9
        traj = tip_path_to_joint_trajectory(self.model, self.tip, times, p, zeros, zeros, n,
                                            self.q_start, kinematics=self.kin)
        if self._R_d is None:
            self._R_d = self.kin.fk(traj.q[:1])[0]
        self._q = traj.q
        return traj.q

    def _distances(self, path: np.ndarray, warm_rows=None):
        """Sphere centres (N, S, 3) and signed distances (N, S, O) sphere - obstacle."""
        q = self.joint_path(np.asarray(path, float).reshape(-1, 3), warm_rows)
        R, p = self.kin.prefix_transforms(q)
        N = len(q)
        C = np.empty((N, self.n_spheres, 3))
        for k, rows in self._groups:          # spheres moved by the same joints: one GEMM
            rotated = (R[:, k].reshape(N * 3, 3) @ self.centres0[rows].T).reshape(N, 3, len(rows))
            C[:, rows] = np.swapaxes(rotated, 1, 2) + p[:, k, None]
        O = self.obstacle_centres
        S = self.n_spheres
        sq = (np.einsum("nsi,nsi->ns", C, C)[:, :, None]
              - 2.0 * (C.reshape(N * S, 3) @ O.T).reshape(N, S, len(O))
              + np.einsum("oi,oi->o", O, O)[None, None, :])
        d = np.sqrt(np.maximum(sq, 0.0)) - self.radii[None, :, None] - self.obstacle_radii[None, None, :]
        return C, d

    def _escape(self, C, d):
        N = d.shape[0]
        flat = d.reshape(N, -1)
        j = np.argmin(flat, axis=1)
        s, o = np.unravel_index(j, d.shape[1:])
        rows = np.arange(N)
        u = C[rows, s] - self.obstacle_centres[o]
        u /= np.maximum(np.linalg.norm(u, axis=1, keepdims=True), 1e-12)
        return flat[rows, j], u, s, o

    def clearance(self, path: np.ndarray, warm_rows=None) -> tuple[np.ndarray, np.ndarray]:
        C, d = self._distances(path, warm_rows)
        dist, u, _, _ = self._escape(C, d)
        return dist, u

    def clearance_gradient(self, path: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``clearance`` and, per sample, the gradient (T, 3) of the clearance with respect to
        the tip's position (the pen's orientation held), analytic: the closest sphere's
        centre moves with ``J_s J^-1 [0; dp]`` (its point Jacobian through the joints that move
        it, the tip Jacobian inverted for a pure translation of the tip)."""
        path = np.asarray(path, float).reshape(-1, 3)
        C, d = self._distances(path)
        dist, u, s, _ = self._escape(C, d)
        q = self._q if self._q is not None and len(self._q) == len(path) else self.joint_path(path)
        _, p_tip, z, o = self.kin.geometry(q)
        J = self.kin._jacobian_from(p_tip, z, o)                    # (N, 6, n), rows [w; v]
        N, n = q.shape
        E = np.zeros((6, 3))
        E[3:] = np.eye(3)
        X = np.linalg.solve(J, np.broadcast_to(E, (N, 6, 3)))       # joint motion per tip motion
        Cs = C[np.arange(N), s]
        Jp = np.cross(z, Cs[:, None, :] - o)                        # (N, n, 3) point Jacobian
        Jp *= (np.arange(n)[None, :] < self.prefix[s][:, None])[:, :, None]
        grad = np.einsum("na,nia,nib->nb", u, Jp, X)
        return dist, u, grad

    def worst(self, path: np.ndarray) -> Worst:
        _, d = self._distances(path)
        k, s, o = np.unravel_index(int(np.argmin(d)), d.shape)
        return Worst(float(d[k, s, o]), int(k), self.names[s], int(self.owner[o]))


def arm_clearance_for(scenario, probe=None) -> ArmClearance:
    """The :class:`ArmClearance` of a scenario's robot, tool and obstacles (on the board the
    skill assumes)."""
    from .scenario import obstacle_covers
    from .scene import make_plant_model
    from .scene_checks import SceneProbe
    probe = probe or SceneProbe(scenario)
    spheres, owner = obstacle_covers(scenario.obstacles)
    from .scenario import task_of
    task = task_of(scenario)
    return ArmClearance(probe, make_plant_model(scenario), spheres,
                        (np.asarray(scenario.board.center, float),
                         np.asarray(task.contact_direction(scenario), float)),
                        scenario.robot.q0, owner=owner, on_surface=task.path_on_surface)


__all__ = ["ArmClearance", "arm_clearance_for"]
