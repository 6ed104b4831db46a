"""Whole-arm clearance of a tool-tip path, for the avoidance refinement (issue 11).

:class:`ArmClearance` is a :class:`~fmil_drake.learning.detour.ClearanceModel`: given the tool
tip's path on the work surface it solves the joint path (the pen perpendicular to the surface,
its rotation about its axis that of the start pose, as the reproduction does) and measures, at
every sample, the smallest distance between any robot link or tool geometry and any obstacle.

The geometry is the scene's own collision geometry, covered by sphere sets (each cylinder by
spheres along its axis, spaced at most its radius apart, each of radius ``sqrt(r^2 + (s/2)^2)``
so the set holds the cylinder), and the obstacles by spheres too (paper rule 4).
Both cover the true shapes (an obstacle by its sphere cover:
:meth:`~fmil_drake.io.scenario.ObstacleConfig.cover`), so the distances are lower bounds of the
true ones; the planned joint path is checked afterwards with Drake's exact signed distances
(:func:`fmil_drake.run.preflight.check_reproduction_plan`).  The per-sample Newton solves and
sphere distances run as compiled loops (:mod:`._arm_kernels`, numba), only where the path
moved since the last measurement (it is measured once per enhancement node).

The arm's redundancy for this task is the tool's rotation about its own axis.  For a tool
coaxial with the flange (the pen) that rotation turns only wrist 3, which moves no other link:
it cannot clear anything (docs/DESIGN.md, "Whole-arm avoidance"), so the refinement moves the
tip path itself, measured on the whole arm.
"""

from __future__ import annotations

import numpy as np
from pydrake.geometry import Box, Capsule, Cylinder, Sphere

from ..errors import UnreachableError
from ..learning.detour import Worst
from .kinematics import solve_tip_ik
from .trajectory import (
    ChainKinematics,
    PathIKConfig,
    pen_rotation,
    tip_path_to_joint_trajectory,
)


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
    docstring).  ``probe`` is a :class:`~fmil_drake.world.scene_checks.SceneProbe` of the scenario
    (its plant's collision geometry), ``model`` the robot model the joint path is solved on
    (:func:`~fmil_drake.world.scene.make_plant_model`), ``envelopes`` [(centre, radius)] of the
    obstacles, ``board`` the work surface's (centre, unit normal), ``q_start`` the posture
    guess of the start pose (:func:`~fmil_drake.world.posture.start_posture`)."""

    def __init__(
        self,
        probe,
        model,
        envelopes,
        board,
        q_start,
        kinematics=None,
        ik: PathIKConfig | None = None,
        owner=None,
        on_surface: bool = True,
    ) -> None:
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
        self.obstacle_centres = np.array([np.asarray(c, float) for c, _ in envelopes]).reshape(
            -1, 3
        )
        self.obstacle_radii = np.array([float(r) for _, r in envelopes])
        #: the obstacle (scenario index) each sphere of ``envelopes`` belongs to
        self.owner = np.arange(len(envelopes)) if owner is None else np.asarray(owner, dtype=int)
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
        k = self.kin
        self._kin_arrays = tuple(
            np.ascontiguousarray(a, dtype=float)
            for a in (k.axes, k.points, k._K, k._K2, k.R_tip0, k.p_tip0)
        )
        self.centres0 = np.ascontiguousarray(self.centres0)
        self.prefix = np.ascontiguousarray(self.prefix, dtype=np.int64)
        self.obstacle_centres = np.ascontiguousarray(self.obstacle_centres, dtype=float)
        # runs of spheres moved by the same joints and a sphere bounding each (the kernels
        # skip a run bound to be farther than the closest pair found)
        cuts = np.flatnonzero(np.diff(self.prefix)) + 1
        self._runs = np.concatenate([[0], cuts, [len(self.prefix)]]).astype(np.int64)
        run_c, run_r = [], []
        for a, b in zip(self._runs[:-1], self._runs[1:]):
            c = self.centres0[a:b]
            mid = 0.5 * (c.min(axis=0) + c.max(axis=0))
            run_c.append(mid)
            run_r.append(float(np.max(np.linalg.norm(c - mid, axis=1) + self.radii[a:b])))
        self._run_c = np.ascontiguousarray(run_c, dtype=float).reshape(-1, 3)
        self._run_r = np.asarray(run_r, dtype=float) * (1.0 + 1e-12) + 1e-12
        self._R_d: np.ndarray | None = None
        self._cache: _Rows | None = None
        #: the last path measured in full (:meth:`_evaluate`) and its rows, unchanged
        self._memo: _Rows | None = None
        #: per stored row, a lower bound of the clearance at a tip position that
        #: :meth:`min_clearance` met (its clearance where it solved it), and that position;
        #: forgotten whenever the stored rows change
        self._known: tuple[np.ndarray, np.ndarray] | None = None
        self._gain: float | None = None

    def set_obstacles(self, envelopes, owner=None) -> None:
        """Measure against other obstacles from now on (``envelopes`` and ``owner`` as the
        constructor's): a re-planning's, when perception reports a new one.  The stored
        joint paths are dropped (their clearances were the old obstacles')."""
        self.obstacle_centres = np.ascontiguousarray(
            np.array([np.asarray(c, float) for c, _ in envelopes]).reshape(-1, 3), dtype=float
        )
        self.obstacle_radii = np.array([float(r) for _, r in envelopes])
        self.owner = np.arange(len(envelopes)) if owner is None else np.asarray(owner, dtype=int)
        self._cache = self._memo = self._known = None
        self._gain = None

    def prime(self, path: np.ndarray, q: np.ndarray, R_d: np.ndarray) -> bool:
        """Keep ``q`` (T, 6: a known solution, e.g. the plan's joints) as the joint path of
        ``path`` (T, 3) at the pen rotation ``R_d`` (3, 3), so that the next measurement of a
        path of that length starts by Newton from it instead of from scratch (Drake's IK at
        its start).  False, nothing kept, where Newton does not converge from ``q``."""
        R = np.asarray(R_d, float).reshape(1, 3, 3)
        rows = self._rows(self._project(path), np.asarray(q, float), R)
        if rows is None:
            return False
        self._R_d, self._cache, self._memo, self._gain = R, rows, None, None
        self._known = None
        return True

    @property
    def n_spheres(self) -> int:
        return len(self.radii)

    def _project(self, path: np.ndarray) -> np.ndarray:
        """The tip path onto the surface (or as given for a path in space: the task's
        ``path_on_surface``)."""
        n = self.normal
        if not self.on_surface:  # a copy: the stored results never alias a caller's path
            return np.array(path, dtype=float).reshape(-1, 3)
        return _kernels().project(
            np.ascontiguousarray(path, dtype=float).reshape(-1, 3),
            np.ascontiguousarray(self.board_centre, dtype=float),
            np.ascontiguousarray(n, dtype=float),
        )

    def joint_path(self, path: np.ndarray, warm_rows: np.ndarray | None = None) -> np.ndarray:
        """Joint positions (T, 6) putting the tip on ``path`` (T, 3) projected onto the
        surface, warm-started from the previous call's solution (``warm_rows``: ``path`` is
        those rows of it, moved a little; the stored solution is kept)."""
        return self._evaluate(path, warm_rows).q.copy()

    # -- the cached per-sample kinematics --------------------------------------------------------
    def _evaluate(
        self, path: np.ndarray, warm_rows: np.ndarray | None = None, below: float | None = None
    ) -> _Rows:
        """Joint path, closest sphere and clearance of every sample of ``path``.

        The last full path's results are kept (:class:`_Rows`): a path of the same length
        (or ``warm_rows`` of it) is solved only where its samples moved, by Newton from the
        stored joint positions (an unmoved sample would converge there in 0 iterations:
        the results are the same); a new path is solved from scratch.

        ``below`` (a path of the stored length): a moved sample whose clearance is bound to
        stay at or above ``below`` (:meth:`min_clearance`'s bound) is not solved; its
        clearance is reported as that bound (the stored results stay those of where it was
        solved)."""
        p = self._project(path)
        c = self._cache
        self._known = None
        if below is not None and c is not None and len(c.p) == len(p):
            if self._gain is None:
                self._gain = self._speed_gain(c)
            bound = c.d - self._gain * np.linalg.norm(p - c.p, axis=1)
            skip = np.flatnonzero((bound >= below) & (p != c.p).any(axis=1))
            if skip.size:
                q = p.copy()
                q[skip] = c.p[skip]
                rows = self._update(c, q, in_place=True)
                if rows is not None:
                    self._cache = rows
                    d = rows.d.copy()
                    d[skip] = bound[skip]
                    # the stored results but p and d (read only: callers copy what they return)
                    return _Rows(
                        p, rows.q, d, rows.u, rows.s, rows.o, rows.Cs, rows.p_tip, rows.z, rows.oa
                    )
        if warm_rows is not None and c is not None:
            rows = self._update(c.take(np.asarray(warm_rows)), p, in_place=True)
            if rows is not None:
                return rows
        if c is not None and c.p.shape == p.shape and np.array_equal(c.p, p):
            return c  # nothing moved
        m = self._memo
        if m is not None and m.p.shape == p.shape and np.array_equal(m.p, p):
            # the path measured last in full again (a skill's unrefined path, generated
            # again): its rows as they were, not solved again from the refined ones
            self._cache = m.copy()
            return self._cache
        if c is not None and len(c.p) == len(p):
            rows = self._update(c, p, in_place=True)
            if rows is not None:
                self._cache, self._memo = rows, rows.copy()
                return rows
        rows = self._from_scratch(p)
        self._cache, self._memo = rows, rows.copy()
        return rows

    def _update(self, ref: _Rows, p: np.ndarray, in_place: bool = False) -> _Rows | None:
        """``ref`` solved again where ``p`` moved it; ``in_place``: into ``ref`` itself (a
        temporary, or the stored results being replaced; untouched when this fails)."""
        moved = np.flatnonzero((p != ref.p).any(axis=1))
        if not moved.size:
            return ref
        # Newton's start: the stored joints moved by the tip Jacobian's first-order step
        # (converges to the same solution in fewer iterations)
        dq, ok = _kernels().first_order_step(
            ref.p_tip[moved],
            ref.z[moved],
            ref.oa[moved],
            p[moved] - ref.p[moved],
            float(self.ik.max_newton_step_rad),
        )
        if not ok:
            return None
        new = self._rows(p[moved], ref.q[moved] + dq, self._R_d)
        if new is None:
            return None
        out = ref if in_place else ref.copy()
        out.put(moved, new)
        return out

    def _kernel_args(self) -> tuple:
        """The chain, Newton settings and spheres, as :mod:`._arm_kernels` takes them."""
        cfg = self.ik
        return (
            *self._kin_arrays,
            float(cfg.position_tolerance_m),
            float(cfg.angle_tolerance_rad),
            int(cfg.max_newton_iterations),
            float(cfg.max_newton_step_rad),
            self.centres0,
            self.radii,
            self.prefix,
            self.obstacle_centres,
            self.obstacle_radii,
            self._runs,
            self._run_c,
            self._run_r,
        )

    def _rows(self, p: np.ndarray, q_guess: np.ndarray, R_d) -> _Rows | None:
        """Newton from ``q_guess`` (N, 6) to the tip positions ``p`` (N, 3) at the pen
        rotation ``R_d``, sample by sample: the tip pose's error (rotation vector, position),
        a step ``J^-1 e`` with its largest joint step limited to ``max_newton_step_rad``,
        until within ``position_tolerance_m`` and ``angle_tolerance_rad`` (at most
        ``max_newton_iterations``: None when a sample does not converge); then the closest
        robot sphere - obstacle sphere pair from the last forward kinematics (a compiled
        loop: :mod:`._arm_kernels`)."""
        p = np.ascontiguousarray(p, dtype=float)
        ok, q, d, u, s, ob, Cs, p_tip, z, o = _kernels().solve_rows(
            p,
            np.ascontiguousarray(q_guess, dtype=float),
            np.ascontiguousarray(np.reshape(R_d, (-1, 3, 3)), dtype=float),
            *self._kernel_args(),
        )
        if not ok:
            return None
        return _Rows(p, q, d, u, s, ob, Cs, p_tip, z, o)

    def _from_scratch(self, p: np.ndarray) -> _Rows:
        """A new path: the start by Drake's IK (posture branch and the pen's rotation about
        its axis, as :func:`~fmil_drake.world.trajectory.tip_path_to_joint_trajectory` chooses
        them), then every 16th sample at once by Newton from the start posture, then every
        sample from their interpolation.  Accepted when all
        converge on a continuous joint path within the joint limits and away from
        singularities (the samples at most ``knot_spacing_m`` apart); otherwise, or on any
        failure, the sequential path IK of trajectory.py decides (and names the problem)."""
        rows = None
        cfg = self.ik
        step = np.linalg.norm(np.diff(p, axis=0), axis=1)
        if not step.size or step.max() <= cfg.knot_spacing_m:
            try:
                q0 = solve_tip_ik(self.model, self.tip, p[0], self.normal, self.q_start)
            except UnreachableError:
                q0 = None
            if q0 is not None:
                R_d = pen_rotation(self.kin.fk(q0[None])[0][0], self.normal)[None]
                # every 16th sample from the start posture, then all from their interpolation
                k = np.unique(np.append(np.arange(0, len(p), 16), len(p) - 1))
                coarse = self._rows(p[k], np.repeat(q0[None], len(k), axis=0), R_d)
                if coarse is not None:
                    guess = np.column_stack(
                        [
                            np.interp(np.arange(len(p)), k, coarse.q[:, j])
                            for j in range(coarse.q.shape[1])
                        ]
                    )
                    rows = self._rows(p, guess, R_d)
            if rows is not None:
                lower = self.model.GetPositionLowerLimits()
                upper = self.model.GetPositionUpperLimits()
                stride = max(1, cfg.singularity_check_stride)
                J = self.kin._jacobian_from(
                    rows.p_tip[::stride], rows.z[::stride], rows.oa[::stride]
                )
                if (
                    np.abs(np.diff(rows.q, axis=0)).max(initial=0.0) > self.MAX_JOINT_STEP_RAD
                    or np.any(rows.q < lower)
                    or np.any(rows.q > upper)
                    or np.linalg.svd(J, compute_uv=False)[:, -1].min() < cfg.min_singular_value
                ):
                    rows = None
        if rows is None:
            zeros = np.zeros_like(p)
            # Knots by tip travel only (the times are nominal: no velocities are needed here).
            times = np.arange(len(p), dtype=float) * 1e-9
            traj = tip_path_to_joint_trajectory(
                self.model,
                self.tip,
                times,
                p,
                zeros,
                zeros,
                self.normal,
                self.q_start,
                kinematics=self.kin,
            )
            R_d = self.kin.fk(traj.q[:1])[0]
            rows = self._rows(p, traj.q, R_d)
            if rows is None:  # converged there already; for safety
                raise UnreachableError("tip path: no converged joint solution")
        if self._R_d is None:
            self._R_d = self.kin.fk(rows.q[:1])[0]
        self._gain = None
        return rows

    #: the from-scratch joint path is accepted when no joint moves more than this between
    #: two samples (a change of posture branch jumps by far more)
    MAX_JOINT_STEP_RAD = 0.3

    def _sphere_distances(self, R: np.ndarray, p: np.ndarray):
        """Sphere centres (N, S, 3) and signed distances (N, S, O) sphere - obstacle from the
        prefix transforms (N, n+1, 3, 3), (N, n+1, 3)."""
        N = len(R)
        C = np.empty((N, self.n_spheres, 3))
        for k, rows in self._groups:  # spheres moved by the same joints: one GEMM
            rotated = (R[:, k].reshape(N * 3, 3) @ self.centres0[rows].T).reshape(N, 3, len(rows))
            C[:, rows] = np.swapaxes(rotated, 1, 2) + p[:, k, None]
        B = self.obstacle_centres
        S = self.n_spheres
        sq = (
            np.einsum("nsi,nsi->ns", C, C)[:, :, None]
            - 2.0 * (C.reshape(N * S, 3) @ B.T).reshape(N, S, len(B))
            + np.einsum("oi,oi->o", B, B)[None, None, :]
        )
        d = (
            np.sqrt(np.maximum(sq, 0.0))
            - self.radii[None, :, None]
            - self.obstacle_radii[None, None, :]
        )
        return C, d

    def _distances(self, path: np.ndarray, warm_rows=None):
        """Sphere centres (N, S, 3) and signed distances (N, S, O) sphere - obstacle."""
        q = self.joint_path(path, warm_rows)
        return self._sphere_distances(*self.kin.prefix_transforms(q))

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
        r = self._evaluate(path, warm_rows)
        return r.d.copy(), r.u.copy()

    def clearance_gradient(
        self, path: np.ndarray, below: float | None = None
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``clearance`` and, per sample, the gradient (T, 3) of the clearance with respect to
        the tip's position (the pen's orientation held), analytic: the closest sphere's
        centre moves with ``J_s J^-1 [0; dp]`` (its point Jacobian through the joints that move
        it, the tip Jacobian inverted for a pure translation of the tip).  ``below``: the
        gradient only where the clearance is below it (0 elsewhere), and a clearance at or
        above it may be a lower bound (not solved: :meth:`_evaluate`)."""
        c = self._cache
        self._known = None
        if below is not None and c is not None and len(c.p) == len(path):
            # the whole step in one compiled loop: the same as the lines below
            if self._gain is None:
                self._gain = self._speed_gain(c)
            ok, d, u, grad = _kernels().refresh_below(
                self._project(path),
                c.p,
                c.q,
                c.d,
                c.u,
                c.s,
                c.o,
                c.Cs,
                c.p_tip,
                c.z,
                c.oa,
                float(self._gain),
                float(below),
                np.ascontiguousarray(np.reshape(self._R_d, (-1, 3, 3)), dtype=float),
                *self._kernel_args(),
            )
            if ok:
                if np.isnan(grad).any():
                    raise np.linalg.LinAlgError("Singular matrix")
                return d, u, grad
        r = self._evaluate(path, below=below)
        grad = np.zeros((len(r.d), 3))
        rows = np.arange(len(r.d)) if below is None else np.flatnonzero(r.d < below)
        if rows.size:
            g = _kernels().clearance_gradient(
                r.p_tip[rows], r.z[rows], r.oa[rows], r.Cs[rows], r.u[rows], self.prefix[r.s[rows]]
            )
            if np.isnan(g).any():
                raise np.linalg.LinAlgError("Singular matrix")
            grad[rows] = g
        return r.d.copy(), r.u.copy(), grad

    #: the bound on how fast a clearance changes with the tip (:meth:`min_clearance`) is this
    #: many times the fastest sphere's speed per tip speed on the reference path
    GAIN_SAFETY = 1.5
    #: ... measured on every this many samples of it
    GAIN_STRIDE = 20

    def min_clearance(
        self, path: np.ndarray, warm_rows: np.ndarray, above: float = np.inf
    ) -> float:
        """``min(clearance(path, warm_rows)[0])``, or ``above`` when that is smaller, without
        solving the samples that cannot be the closest: a sample of the stored path with
        clearance ``d`` moved by ``dp`` has a clearance of at least ``d - L |dp|``, ``L`` the
        fastest sphere's speed per tip speed on the stored path (Frobenius norm of
        ``J_s J^-1 [0; I]``, every :attr:`GAIN_STRIDE`-th sample) times :attr:`GAIN_SAFETY`.
        The samples with the lowest bounds are solved first, then every sample whose bound
        is below the smallest clearance found."""
        c = self._cache
        rows = np.ascontiguousarray(warm_rows, dtype=np.int64)
        if c is None or not rows.size:
            d = self.clearance(path, warm_rows)[0]
            return float(min(above, d.min(initial=np.inf)))
        p = self._project(path)
        if self._gain is None:
            self._gain = self._speed_gain(c)
        if self._known is None or len(self._known[0]) != len(c.p):
            self._known = (np.full(len(c.p), -np.inf), np.zeros((len(c.p), 3)))
        # the bounds and both passes in one compiled loop (Newton from the stored rows: one
        # that did not move converges there at once, its stored clearance again); a row
        # whose clearance at a position met before bounds it higher is bound by that
        # (the nodes' candidate paths: each near the one before)
        ok, best = _kernels().bounded_min_of(
            p,
            rows,
            c.d,
            float(self._gain),
            max(16, len(rows) // 20),
            float(above),
            *self._known,
            c.p,
            c.q,
            c.p_tip,
            c.z,
            c.oa,
            np.ascontiguousarray(np.reshape(self._R_d, (-1, 3, 3)), dtype=float),
            *self._kernel_args(),
        )
        if not ok:  # Newton failed there: the plain evaluation
            self._known = None
            d = self.clearance(path, warm_rows)[0]
            return float(min(above, d.min()))
        return float(best)

    def _speed_gain(self, r: _Rows) -> float:
        k = slice(None, None, self.GAIN_STRIDE)
        z, o, q = r.z[k], r.oa[k], r.q[k]
        N, n = q.shape
        J = self.kin._jacobian_from(r.p_tip[k], z, o)
        E = np.zeros((6, 3))
        E[3:] = np.eye(3)
        X = np.linalg.solve(J, np.broadcast_to(E, (N, 6, 3)))  # (N, n, 3)
        C = self._sphere_distances(*self.kin.prefix_transforms(q))[0]  # (N, S, 3)
        Jp = np.cross(z[:, None], C[:, :, None, :] - o[:, None])  # (N, S, n, 3)
        Jp *= (np.arange(n)[None, :] < self.prefix[:, None])[None, :, :, None]
        M = np.einsum("nsia,nib->nsab", Jp, X)
        return self.GAIN_SAFETY * max(1.0, float(np.sqrt((M**2).sum(axis=(2, 3))).max()))

    def posture_clearance(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """At each of the joint positions ``q`` (N, 6): the smallest sphere-cover distance (m)
        of the arm and tool to any obstacle, the robot sphere (index into :attr:`names`) and
        the obstacle sphere (index into :attr:`owner`) that make it."""
        q = np.atleast_2d(np.asarray(q, float))
        d = self._sphere_distances(*self.kin.prefix_transforms(q))[1]
        flat = d.reshape(len(q), -1)
        j = np.argmin(flat, axis=1)
        s, o = np.unravel_index(j, d.shape[1:])
        return flat[np.arange(len(q)), j], s, o

    def worst(self, path: np.ndarray) -> Worst:
        r = self._evaluate(path)
        k = int(np.argmin(r.d))
        return Worst(float(r.d[k]), k, self.names[r.s[k]], int(self.owner[r.o[k]]))


def _kernels():
    """The compiled loops (imported on first use: numba's import and cache load cost a few
    tenths of a second, which a run without obstacles need not pay)."""
    from . import _arm_kernels

    return _arm_kernels


class _Rows:
    """Per-sample results of :class:`ArmClearance` for one path: projected tip positions,
    joint positions, clearance, escape direction, closest sphere and obstacle, that sphere's
    centre, and the forward kinematics (tip position, joint axes and axis points)."""

    FIELDS = ("p", "q", "d", "u", "s", "o", "Cs", "p_tip", "z", "oa")

    def __init__(self, p, q, d, u, s, o, Cs, p_tip, z, oa) -> None:
        self.p, self.q, self.d, self.u, self.s, self.o = p, q, d, u, s, o
        self.Cs, self.p_tip, self.z, self.oa = Cs, p_tip, z, oa

    def take(self, rows: np.ndarray) -> _Rows:
        return _Rows(*(getattr(self, f)[rows] for f in self.FIELDS))

    def copy(self) -> _Rows:
        return _Rows(*(getattr(self, f).copy() for f in self.FIELDS))

    def put(self, rows: np.ndarray, other: _Rows) -> None:
        for f in self.FIELDS:
            getattr(self, f)[rows] = getattr(other, f)


def arm_clearance_for(cell, probe=None, q_start=None) -> ArmClearance:
    """The :class:`ArmClearance` of a cell's robot, tool and obstacles (on the board the
    skill assumes; ``cell``: a :class:`~fmil_drake.io.scenario.Cell`), its paths solved from
    ``q_start``: the scenario's start posture
    (:func:`~fmil_drake.world.posture.start_posture`, which the callers pass), else
    ``robot.q0`` (or the ready posture where it is null)."""
    from ..io.scenario import READY_Q0, obstacle_covers
    from .scene import make_plant_model
    from .scene_checks import SceneProbe

    probe = probe or SceneProbe(cell)
    spheres, owner = obstacle_covers(cell.obstacles)
    return ArmClearance(
        probe,
        make_plant_model(cell),
        spheres,
        (
            np.asarray(cell.board.center, float),
            np.asarray(cell.contact_direction, float),
        ),
        q_start
        if q_start is not None
        else cell.robot.q0
        if cell.robot.q0 is not None
        else READY_Q0,
        owner=owner,
        on_surface=cell.path_on_surface,
    )


__all__ = ["ArmClearance", "arm_clearance_for"]
