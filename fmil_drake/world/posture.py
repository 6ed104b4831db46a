"""The arm's start posture, found by Drake's ``InverseKinematics`` (issue 24).

The drawing's start fixes the tool tip's position and its axis (into the surface); the UR5
keeps a discrete choice of posture (shoulder, elbow and wrist: up to 8 branches) and, where
the task allows it (:attr:`~fmil_drake.tasks.base.Task.tool_roll_free`), the tool's roll
about its own axis.  :func:`start_posture` returns the joint positions every pose of the
scenario is then solved from (the demonstrations' and the reproduction's starts, the press
test, the identification): the IK seed.

``robot.q0`` is a hint.  When the pose it leads to at the drawing's start clears everything
(the whole arm and tool keep ``d_min_m + reproduction.clearance_margin_m`` from every
obstacle, measured on the sphere covers as the start/goal rule does, and nothing but the tool
tip comes within ``checks.surface_clearance_m`` of the work surface, at the start and along the
first demonstration's path), it is kept as given, so a scenario whose ``robot.q0`` works runs
as before.  Otherwise (or with ``robot.q0: null``)
the posture is searched: the IK branches at the start (Drake's IK from a fixed set of seeds),
each then solved again by ``InverseKinematics`` with per-pair ``AddDistanceConstraint`` s
between every robot/tool collision geometry and every obstacle and the surface (the scene's
own collision geometry), the tip's position, the tool's axis and the joint limits.  Among
the postures that clear the start, the one whose first demonstration's path clears best
(measured the same way along it; the arm links' clearance from the surface counted up to
:data:`WELL_CLEAR_M`, so an arm well clear beats one grazing it) is taken, the nearest to the
hint among equals, unless the joints' inertial coupling leaves a mode of the arm far lighter
than the controller's per-joint gains assume (:data:`MIN_MODE_SHARE`).  Obstacles that
appear only for the reproduction count at the start, not along the taught path (the
reproduction steers around them), and where the posture the demonstrations were taught from
(the scene without them) clears them at the start, it is kept: the skill was taught from it.
When none clears, the hint stays and :func:`posture_note` says so in the pre-flight's refusal
(:func:`fmil_drake.run.preflight.check_scenario`).
"""

from __future__ import annotations

import logging
from collections import OrderedDict
from dataclasses import dataclass

import numpy as np

from ..errors import UnreachableError

log = logging.getLogger("fmil_drake")

#: Random seeds (besides the hint) Drake's IK starts from to find the posture branches at the
#: drawing's start (fixed: the search is deterministic).
BRANCH_SEEDS = 24
#: Two postures are the same branch when joints 1-5 agree within this (rad, modulo 2 pi).
BRANCH_TOLERANCE_RAD = 1e-2
#: The distance constraints are asked for this much more than the checks need (m): the
#: solver's constraint tolerance.
CONSTRAINT_SLACK_M = 1e-4
#: Rounds of raising the exact-geometry bound until the sphere covers clear too.
COVER_ROUNDS = 4
#: The first demonstration's path is measured every this many seconds.
PATH_SAMPLE_S = 0.05
#: Start postures kept (scenario key -> result).
CACHE_SIZE = 32
#: Along the path, an arm link's clearance from the surface counts toward a posture's rank up
#: to this much (m) above ``checks.surface_clearance_m``: an arm well clear of the surface
#: beats one grazing it; beyond it the posture nearest the hint wins.
WELL_CLEAR_M = 0.05
#: Among postures equally clear, one whose joints' inertial coupling leaves a mode of the arm
#: below this share of the inertia the controller's per-joint gains are sized on (the smallest
#: eigenvalue of the mass matrix normalized by its diagonal) loses to one that does not: that
#: mode's loop gain is the inverse share times the design's, and under the sensing's latency
#: the wrist rang at the torque limits (plugging on a 54 deg panel: 0.31).
MIN_MODE_SHARE = 0.35

#: The postures the search starts from when ``robot.q0`` is null (and after the hint):
#: the wall board's ready posture and an elbow-up, tool-down posture over a table.
DEFAULT_HINTS = ([1.254, -0.964, -2.391, 0.213, 0.317, 0.0], [0.2, -1.0, 1.5, -2.07, -1.57, 0.0])


@dataclass(frozen=True)
class Closest:
    """The robot/tool geometry that comes closest to what it must clear, at one posture."""

    body: str  #: e.g. "ur5 forearm_link", "pen holder"
    target: str  #: "obstacles[i]" or "the work surface"
    field: str  #: the scenario field at fault: "obstacles[i]" or "board.center"
    distance: float  #: m (signed; the obstacles' on their sphere covers)
    need: float  #: m, what the checks require

    @property
    def margin(self) -> float:
        return self.distance - self.need

    def describe(self) -> str:
        if self.distance < 0:
            return f"the {self.body} {-self.distance * 1e3:.1f} mm into {self.target}"
        return f"the {self.body} {self.distance * 1e3:.1f} mm from {self.target}"


@dataclass
class StartPosture:
    """What :func:`find_start_posture` found."""

    q: np.ndarray  #: the IK seed (6,)
    start: np.ndarray | None  #: the drawing's start (tool tip, m); None: not planned
    clear: bool  #: the start pose from ``q`` clears everything
    closest: Closest | None  #: the closest geometry there (the best posture's if none clears)
    found: bool  #: ``q`` is a posture found by the search, not the hint
    tried: int  #: distinct postures (branches) measured at the start
    #: The closest geometry at the hint's own start pose (None: not measured).
    hint_closest: Closest | None = None
    #: The found posture's smallest margin (m, capped at 0) along the first demonstration's
    #: path (:meth:`_Search.path_margin`; None: the path was not measured).
    path_margin: float | None = None


_CACHE: OrderedDict[str, StartPosture] = OrderedDict()


def _key(teaching) -> str:
    """What the start posture depends on: the taught task's content
    (:meth:`~fmil_drake.io.scenario.Teaching.key`: its cell, its paths and the clearances it
    needs; never the sensing, nor the reproduction's real world, which the robot does not
    know)."""
    return teaching.key()


def start_posture(teaching) -> np.ndarray:
    """The joint positions (6,) the scenario's poses are solved from (module docstring);
    ``teaching``: the scenario's :class:`~fmil_drake.io.scenario.Teaching`."""
    return find_start_posture(teaching).q.copy()


def find_start_posture(teaching) -> StartPosture:
    """The taught task's :class:`StartPosture` (kept per content: :func:`_key`)."""
    key = _key(teaching)
    if key in _CACHE:
        _CACHE.move_to_end(key)
        return _CACHE[key]
    search = _Search(teaching)
    out = _taught_posture(search) or search.run()
    if out.found:
        why = (
            f"robot.q0's start pose puts {out.hint_closest.describe()}"
            if out.hint_closest is not None
            else "robot.q0 is null"
        )
        log.info(
            "start posture %s, found by inverse kinematics among %d postures at the "
            "drawing's start (%s); its closest: %s",
            np.round(out.q, 3).tolist(),
            out.tried,
            why,
            out.closest.describe() if out.closest else "-",
        )
    _CACHE[key] = out
    while len(_CACHE) > CACHE_SIZE:
        _CACHE.popitem(last=False)
    return out


def _taught_posture(search: _Search) -> StartPosture | None:
    """Where obstacles appear only for the reproduction: the posture the demonstrations were
    taught from, if it clears them at the start too (the skill was taught from it; a search
    with them could pick another branch whose arm meets the surface along the path).  None:
    no such obstacles, or the taught posture does not clear them."""
    from .kinematics import solve_tip_ik

    taught_s = search.s.as_taught()
    if taught_s is search.s:
        return None
    taught = find_start_posture(taught_s)
    if taught.start is None or not taught.clear:
        return None
    try:
        q = solve_tip_ik(search.model, search.tip, taught.start, search.n, taught.q)
    except UnreachableError:
        return None
    near = search.closest(q)
    if any(c.margin < 0.0 for c in near):
        return None
    worst = min(near, key=lambda c: c.margin) if near else None
    return StartPosture(
        taught.q,
        taught.start,
        True,
        worst,
        taught.found,
        taught.tried,
        taught.hint_closest,
        taught.path_margin,
    )


def reference_posture(robot) -> np.ndarray:
    """``robot.q0``, or where it is null the first default hint: the one posture a model
    quantity is sized at (the friction zones' mass diagonal), the same in every world the
    scenario builds (identification, demonstrations, reproduction) whatever posture each
    starts from."""
    q0 = robot.q0  # a RobotConfig
    return np.asarray(DEFAULT_HINTS[0] if q0 is None else q0, float)


def posture_note(teaching) -> str:
    """What a refusal of the start pose adds: that no posture clears it, and the best one's
    closest geometry; empty when the start posture clears everything."""
    p = find_start_posture(teaching)
    if p.clear or p.closest is None:
        return ""
    c = p.closest
    free = (
        "shoulder, elbow, wrist and the tool's roll about its axis"
        if _roll_free(teaching.cell)
        else "shoulder, elbow and wrist"
    )
    need = f" (it must keep {c.need * 1e3:.0f} mm)" if c.need > 0 else ""
    return (
        f"; no posture of the arm clears it: the best of the {p.tried} postures the "
        f"inverse kinematics finds at the drawing's start ({free}) puts {c.describe()}"
        f"{need}" + _what_to_change(c.field)
    )


def _what_to_change(field: str) -> str:
    """The end of a refusal no posture can clear: the surface out of the arm's reach there
    (move or turn the board), or the obstacle in the way (move it)."""
    if field.startswith("obstacles"):
        return (
            f"; {field} is in the arm's way there: move it (or lower d_min_m); "
            "robot.q0 cannot help"
        )
    return (
        "; the surface is out of the arm's reach there: change the board's pose "
        "(board.center, board.normal); robot.q0 cannot help"
    )


def path_note(teaching) -> str:
    """What a refusal of the arm on the work surface along the first demonstration's path
    adds where the start pose itself clears: another start posture that keeps the whole arm
    off the surface along it (the search as if ``robot.q0`` were null), or that none does
    (the surface out of the arm's reach there: the board's pose, or the task's extent, is
    what to change)."""
    p = searched = find_start_posture(teaching)
    if not p.found and teaching.cell.robot.q0 is not None:  # the hint kept as given
        searched = find_start_posture(teaching.with_hint(None))
    if (
        searched.found
        and searched.path_margin is not None
        and searched.path_margin >= 0.0
        and not np.allclose(searched.q, p.q, atol=BRANCH_TOLERANCE_RAD)
    ):
        return (
            f"; another start posture keeps the arm off it: set robot.q0 to "
            f"{np.round(searched.q, 3).tolist()} (or null: the inverse kinematics finds "
            "it)"
        )
    free = (
        "shoulder, elbow, wrist and the tool's roll about its axis"
        if _roll_free(teaching.cell)
        else "shoulder, elbow and wrist"
    )
    return (
        f"; no start posture keeps the arm off it (none of the {searched.tried} postures "
        f"the inverse kinematics finds at the drawing's start: {free}): the surface is "
        "out of the arm's reach along this path; change the board's pose (board.center, "
        f"board.normal) or the path's size ({teaching.extent_field}); robot.q0 "
        "cannot help"
    )


def _roll_free(cell) -> bool:
    return cell.tool_roll_free


def _rank(surface: float, obstacles: float) -> float:
    """A posture's rank from its path's margins (:meth:`_Search._path_margins`): the surface's
    (up to :data:`WELL_CLEAR_M`), or the obstacles' where they are not kept."""
    return surface if obstacles >= 0.0 else min(surface, obstacles)


def _wrap_near(q: np.ndarray, ref: np.ndarray, lower, upper) -> np.ndarray:
    """``q`` with each joint moved by whole turns to lie nearest ``ref`` within the limits."""
    w = ref + (q - ref + np.pi) % (2.0 * np.pi) - np.pi
    return np.where((w >= lower) & (w <= upper), w, q)


class _Search:
    """One scenario's posture search (module docstring)."""

    def __init__(self, teaching) -> None:
        from .scene import make_plant_model

        self.s = teaching
        self.cell = cell = teaching.cell
        self.model = make_plant_model(cell)
        self.tip = self.model.GetFrameByName("tool_tip")
        self.n = np.asarray(cell.board_normal, float)
        self.lower = self.model.GetPositionLowerLimits()
        self.upper = self.model.GetPositionUpperLimits()
        q0 = cell.robot.q0
        self.hints = (
            [np.asarray(q0, float)]
            if q0 is not None
            else [np.asarray(h, float) for h in DEFAULT_HINTS]
        )
        self.hint = self.hints[0]
        self.need_ob = teaching.obstacle_need_m
        self.need_surface = teaching.surface_clearance_m
        self._probe = self._arm = None

    # -- what is measured ------------------------------------------------------------------------
    @property
    def probe(self):
        if self._probe is None:
            from .scene_checks import SceneProbe

            self._probe = SceneProbe(self.cell)
        return self._probe

    @property
    def arm(self):
        if self._arm is None and self.cell.obstacles:
            from .arm_clearance import arm_clearance_for

            self._arm = arm_clearance_for(self.cell, self.probe, q_start=self.hint)
        return self._arm

    def _path(self):
        """The first demonstration's tip path and its times (as taught, before any
        steering around the obstacles), or None."""
        if self.s.demonstration.shape.endswith(".npz"):
            from ..io.demonstrations import load_demonstration

            d = load_demonstration(self.s.demonstration.shape)
            return np.asarray(d.tip_position, float), np.asarray(d.t, float)
        try:
            plan = self.s.path(0)
        except Exception:  # noqa: BLE001 (the pre-flight names what is wrong)
            return None
        return plan.position + np.outer(plan.lift, self.n), plan.t

    def closest(self, q: np.ndarray) -> list[Closest]:
        """The closest geometry to the surface and to the obstacles at posture ``q``."""
        out = []
        probe = self.probe
        best = None
        for gid, name, target, d in probe.pairs(q, self.need_surface + 0.05):
            if target != "surface" or gid == probe.tip:
                continue
            if best is None or d < best.distance:
                best = Closest(name, "the work surface", "board.center", d, self.need_surface)
        if best is not None:
            out.append(best)
        if self.arm is not None:
            d, s, o = self.arm.posture_clearance(q[None])
            i = int(self.arm.owner[o[0]])
            out.append(
                Closest(
                    self.arm.names[s[0]],
                    f"obstacles[{i}]",
                    f"obstacles[{i}]",
                    float(d[0]),
                    self.need_ob,
                )
            )
        return out

    def path_margin(self, q: np.ndarray, path, t) -> float:
        """The smallest margin (m, capped at 0) along the path solved from ``q``: obstacles on
        the sphere covers, the surface on the exact geometry; -inf where it is unreachable."""
        return min(0.0, *self._path_margins(q, path, t))

    def _path_margins(self, q: np.ndarray, path, t) -> tuple[float, float]:
        """Along the path solved from ``q``: the surface's margin (m; the tool's counted where
        below 0, the arm links' capped at :data:`WELL_CLEAR_M`: the rank) and the obstacles'
        (capped at 0; 0 where they appear only for the reproduction: its path steers around
        them, the taught one does not); both -inf where the path is unreachable."""
        from .scene_checks import sweep_path
        from .trajectory import tip_path_to_joint_trajectory

        k = max(1, int(round(PATH_SAMPLE_S / max(float(np.median(np.diff(t))), 1e-9))))
        p = path[::k]
        try:
            z = np.zeros_like(p)
            traj = tip_path_to_joint_trajectory(self.model, self.tip, t[::k], p, z, z, self.n, q)
        except UnreachableError:
            return -np.inf, -np.inf
        obstacles = 0.0
        if self.arm is not None and self.s.demonstration.obstacles != "absent":
            d = self.arm.posture_clearance(traj.q)[0]
            obstacles = min(obstacles, float(d.min()) - self.need_ob)
        found = sweep_path(
            self.probe,
            t[::k],
            traj.q,
            {"surface": self.need_surface + WELL_CLEAR_M, "obstacles": 0.0},
            PATH_SAMPLE_S,
        )
        surface = WELL_CLEAR_M
        for (name, target), a in found.items():
            if target == "surface":
                m = a.distance - self.need_surface
                surface = min(surface, m if name.startswith("ur5 ") or m < 0.0 else WELL_CLEAR_M)
        return surface, obstacles

    def _mode_share(self, q: np.ndarray) -> float:
        """The smallest eigenvalue of the mass matrix at ``q`` normalized by its diagonal
        (:data:`MIN_MODE_SHARE`)."""
        ctx = self.model.CreateDefaultContext()
        self.model.SetPositions(ctx, q)
        M = self.model.CalcMassMatrix(ctx)
        d = np.sqrt(np.diag(M))
        return float(np.linalg.eigvalsh(M / np.outer(d, d)).min())

    # -- the search ------------------------------------------------------------------------------
    def run(self) -> StartPosture:
        from .kinematics import solve_tip_ik

        got = self._path()
        if got is None:
            return StartPosture(self.hint, None, True, None, False, 0)
        path, t = got
        start = path[0]
        try:
            q_h = solve_tip_ik(self.model, self.tip, start, self.n, self.hint)
        except UnreachableError:
            q_h = None
        hint_worst = None
        if q_h is not None and self.cell.robot.q0 is not None:
            near = self.closest(q_h)
            hint_worst = min(near, key=lambda c: c.margin) if near else None
            if (hint_worst is None or hint_worst.margin >= 0.0) and self._path_margins(
                q_h, path, t
            )[0] >= 0.0:
                return StartPosture(self.hint, start, True, hint_worst, False, 1)
        branches = self._branches(start, q_h)
        if not branches:
            return StartPosture(self.hint, start, False, None, False, 0, hint_worst)
        results = []
        for b in branches:
            q = self._constrained(start, b)
            near = self.closest(q)
            worst = min(near, key=lambda c: c.margin) if near else None
            results.append((q, worst))
        clear = [(q, w) for q, w in results if w is None or w.margin >= 0.0]
        if not clear:
            best = max(
                (w for _, w in results if w is not None), key=lambda w: w.margin, default=None
            )
            return StartPosture(self.hint, start, False, best, False, len(branches), hint_worst)
        scored = [
            (
                _rank(*self._path_margins(q, path, t)),
                min(self._mode_share(q), MIN_MODE_SHARE),
                -float(np.linalg.norm(q - self.hint)),
                i,
            )
            for i, (q, _) in enumerate(clear)
        ]
        margin, _, _, i = max(scored)
        q, w = clear[i]
        return StartPosture(q, start, True, w, True, len(branches), hint_worst, min(margin, 0.0))

    def _branches(self, start, q_h) -> list[np.ndarray]:
        """The distinct IK solutions at the start (the hint's first), each moved by whole
        turns to lie nearest the hint."""
        from .kinematics import solve_tip_ik

        rng = np.random.default_rng(0)
        seeds = list(self.hints) + list(
            rng.uniform(self.lower, self.upper, (BRANCH_SEEDS, len(self.hint)))
        )
        found = [] if q_h is None else [q_h]
        for g in seeds:
            try:
                found.append(solve_tip_ik(self.model, self.tip, start, self.n, g))
            except UnreachableError:
                continue
        out: list[np.ndarray] = []
        for q in found:
            q = _wrap_near(q, self.hint, self.lower, self.upper)
            if not any(
                np.abs((q[:5] - o[:5] + np.pi) % (2.0 * np.pi) - np.pi).max()
                < BRANCH_TOLERANCE_RAD
                for o in out
            ):
                out.append(q)
        return out

    def _constrained(self, start, seed) -> np.ndarray:
        """Drake's ``InverseKinematics`` on the scene's plant from ``seed``: the tip at the
        start, the tool's axis into the surface (its roll free where the task allows it, else
        that of ``seed``), the joint limits, and a distance constraint per robot/tool
        geometry and obstacle or surface geometry; the obstacles' bound raised until their
        sphere covers clear too.  The solution nearest the hint (or ``seed`` where the solver
        fails)."""
        from pydrake.math import RotationMatrix
        from pydrake.multibody.inverse_kinematics import InverseKinematics
        from pydrake.solvers import Solve

        from .kinematics import ANGLE_TOLERANCE_RAD, POSITION_TOLERANCE_M

        probe = self.probe
        plant = probe.scene.plant
        ctx = plant.GetMyMutableContextFromRoot(probe.context)
        tip = probe.scene.pen_tip
        world = plant.world_frame()
        anchored = {plant.world_body().index()} | {
            b.index() for b in plant.GetBodiesWeldedTo(plant.world_body())
        }
        inspector = probe.scene.scene_graph.model_inspector()
        robot = [
            g
            for g in probe.names
            if plant.GetBodyFromFrameId(inspector.GetFrameId(g)).index() not in anchored
        ]
        R_seed = None
        if not _roll_free(self.cell):
            m_ctx = self.model.CreateDefaultContext()
            self.model.SetPositions(m_ctx, seed)
            R_seed = self.tip.CalcPoseInWorld(m_ctx).rotation()
        q = np.asarray(seed, float)
        extra = 0.0
        for _ in range(COVER_ROUNDS):
            ik = InverseKinematics(plant, ctx)
            ik.AddPositionConstraint(
                tip, np.zeros(3), world, start - POSITION_TOLERANCE_M, start + POSITION_TOLERANCE_M
            )
            if R_seed is None:
                ik.AddAngleBetweenVectorsConstraint(
                    tip, [0.0, 0.0, 1.0], world, -self.n, 0.0, ANGLE_TOLERANCE_RAD
                )
            else:
                ik.AddOrientationConstraint(
                    world, R_seed, tip, RotationMatrix(), ANGLE_TOLERANCE_RAD
                )
            for g in robot:
                for o in probe.scene.obstacles:
                    ik.AddDistanceConstraint(
                        (g, o), self.need_ob + extra + CONSTRAINT_SLACK_M, np.inf
                    )
                if g != probe.tip:
                    for sgid in probe.surface:
                        ik.AddDistanceConstraint(
                            (g, sgid), self.need_surface + CONSTRAINT_SLACK_M, np.inf
                        )
            prog = ik.get_mutable_prog()
            prog.AddQuadraticErrorCost(np.eye(len(q)), self.hint, ik.q())
            prog.SetInitialGuess(ik.q(), q)
            result = Solve(prog)
            if not result.is_success():
                break
            q = result.GetSolution(ik.q())
            if self.arm is None:
                break
            d = float(self.arm.posture_clearance(q[None])[0][0])
            if d >= self.need_ob:
                break
            extra += self.need_ob - d + 1e-3
        return q


def clear_cache() -> None:
    """Forget the postures found (tests)."""
    _CACHE.clear()


__all__ = [
    "Closest",
    "StartPosture",
    "find_start_posture",
    "path_note",
    "posture_note",
    "reference_posture",
    "start_posture",
]
