"""Random obstacle layouts under the paper's placement rules (Sec. 5.1, rules (1)-(4)).

:func:`random_layout` draws 1-3 spheres (by default) for a scenario from a seeded generator,
rejecting and redrawing each candidate until it satisfies every rule:

1. **reachable, kinematically clear**: the sphere lies within the UR5's reach, and nothing of
   the arm or the pen touches it along any of the teacher's planned paths (the demonstrations
   stay possible: :func:`fmil_drake.run.preflight.check_scenario` passes);
2. **spaced**: the gap between two spheres' surfaces is at least ``spacing_m`` (default
   ``d_min_m``), so the arm keeps room to move between them;
3. **randomized per trial**: the position, radius and count come from ``rng``;
4. **spheres** (the paper's spherical envelopes), **near enough to the motion to matter**: the
   sphere's surface comes within ``near_m`` (default ``d_min_m +
   reproduction.clearance_margin_m``: the refinement must bend the path) of the demonstrated
   tip path, and **off the start and goal**: both lie farther than ``d_min_m +
   reproduction.clearance_margin_m`` from its surface (the scene checks' start/goal rule).

Sphere centres sit on the board plane or up to one radius in front of it (the paper's and the
default scenario's obstacles are cut by the board).  The same ``rng`` state gives the same
layout; a candidate that breaks a rule is redrawn, the whole layout is redrawn when a sphere
finds no room in :data:`PER_SPHERE_TRIES` draws, and after ``max_tries`` draws in all
:class:`LayoutError` says which rules rejected them.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from ..io.scenario import ObstacleConfig, Scenario

#: The UR5's reach from its shoulder axis (m), and the shoulder's height above the base.
UR5_REACH_M = 0.85
SHOULDER_HEIGHT_M = 0.089
#: The teacher's joint paths are checked against a candidate every this much arm travel (m,
#: the scene checks' bound on how far any point of the arm moves); a sphere must clear the
#: arm at each sample by the travel to its neighbours, so nothing in between can touch it.
SAMPLE_M = 0.005
#: Layout coordinates are rounded to this many decimals (0.1 mm): what the results table shows
#: is what ran.
DECIMALS = 4


class LayoutError(InputError):
    """No layout satisfying the rules was found within the allowed draws."""


@dataclass
class _Geometry:
    kind: str  # "sphere" | "cylinder" | "box"
    dims: np.ndarray  # sphere (r,), cylinder (r, half length), box (half sizes)
    R: np.ndarray  # (S, 3, 3) world rotation at each sample
    p: np.ndarray  # (S, 3) world position at each sample


class LayoutSite:
    """What layouts for one scenario's demonstrations are drawn against, computed once: the
    teacher's paths (``plans``) and tip path on the board, and the arm's collision geometry
    posed along the teacher's joint paths.  It depends on the demonstration fields only, so
    trials that move or scale the drawing share it."""

    def __init__(self, scenario: Scenario):
        from ..run.preflight import PLAN_SAMPLE_S, teacher_plans
        from ..world.kinematics import solve_tip_ik
        from ..world.posture import start_posture
        from ..world.scene import make_plant_model
        from ..world.scene_checks import REACH_BOUND_M, SceneProbe
        from ..world.trajectory import tip_path_to_joint_trajectory

        plans = teacher_plans(scenario)
        if not plans:
            raise InputError(
                "vary.obstacles.random: needs a LASA shape's demonstrations (the "
                "teacher's paths); a recorded .npz demonstration has none"
            )
        self.scenario = scenario
        n = scenario.board_normal
        self.normal = n
        from ..world.scene import board_pose

        self.R_board = board_pose(scenario.board.center, n).rotation().matrix()
        dt = scenario.simulation.time_step
        self.tip_path = np.concatenate(
            [p.position[:: max(1, int(round(0.01 / dt)))] for p in plans]
        )
        self.plans = plans
        model = make_plant_model(scenario.cell())
        tip = model.GetFrameByName("tool_tip")
        k = max(1, int(round(PLAN_SAMPLE_S / dt)))
        qs = []
        for plan in plans:
            t = plan.t[::k]
            p = plan.position[::k] + np.outer(plan.lift[::k], n)
            q0 = solve_tip_ik(model, tip, p[0], n, start_posture(scenario.teaching_slice()))
            traj = tip_path_to_joint_trajectory(
                model, tip, t, p, plan.velocity[::k], plan.acceleration[::k], n, q0
            )
            travel = (
                np.concatenate([[0.0], np.cumsum(np.abs(np.diff(traj.q, axis=0)).sum(axis=1))])
                * REACH_BOUND_M
            )
            # A sample every SAMPLE_M of (bounded) arm travel, and the last one.
            idx = np.unique(
                np.r_[np.searchsorted(travel, np.arange(0.0, travel[-1], SAMPLE_M)), len(t) - 1]
            )
            gap = np.diff(travel[idx])
            slack = np.maximum(np.r_[0.0, gap], np.r_[gap, 0.0])
            qs.append((traj.q[idx], slack))
        self.q = np.concatenate([q for q, _ in qs])
        #: (S,) how far any point of the arm may move between a sample and its neighbours.
        self.slack = np.concatenate([s for _, s in qs])
        clear = copy.deepcopy(scenario)
        clear.obstacles = []
        self._geometries, self._probe = self._pose_geometries(SceneProbe(clear.cell()))
        ctx = model.CreateDefaultContext()
        self.shoulder = model.GetBodyByName("base_link").EvalPoseInWorld(ctx).translation() + [
            0.0,
            0.0,
            SHOULDER_HEIGHT_M,
        ]

    def _pose_geometries(self, probe):
        from pydrake.geometry import Box, Cylinder, Sphere

        plant, sg = probe.scene.plant, probe.scene.scene_graph
        pctx = plant.GetMyMutableContextFromRoot(probe.context)
        sctx = sg.GetMyContextFromRoot(probe.context)
        inspector = sg.model_inspector()
        gids = list(probe.names)
        shapes = [inspector.GetShape(g) for g in gids]
        if not all(isinstance(s, (Sphere, Cylinder, Box)) for s in shapes):
            return None, probe  # other shapes: Drake's point queries (slower)
        S = len(self.q)
        R = np.empty((len(gids), S, 3, 3))
        p = np.empty((len(gids), S, 3))
        for k in range(S):
            plant.SetPositions(pctx, probe.scene.ur5, self.q[k])
            query = sg.get_query_output_port().Eval(sctx)
            for j, g in enumerate(gids):
                X = query.GetPoseInWorld(g)
                R[j, k], p[j, k] = X.rotation().matrix(), X.translation()
        out = []
        for j, s in enumerate(shapes):
            if isinstance(s, Sphere):
                out.append(_Geometry("sphere", np.array([s.radius()]), R[j], p[j]))
            elif isinstance(s, Cylinder):
                out.append(
                    _Geometry("cylinder", np.array([s.radius(), s.length() / 2]), R[j], p[j])
                )
            else:
                out.append(
                    _Geometry("box", np.array([s.width(), s.depth(), s.height()]) / 2, R[j], p[j])
                )
        return out, probe

    def arm_distance(self, c: np.ndarray) -> np.ndarray:
        """(S,) smallest signed distance from the arm and pen to point ``c`` at each sample."""
        if self._geometries is None:
            return self._query_distance(c)
        best = np.full(len(self.q), np.inf)
        for g in self._geometries:
            x = np.einsum("sji,sj->si", g.R, c - g.p)  # c in the geometry's frame
            if g.kind == "sphere":
                d = np.linalg.norm(x, axis=1) - g.dims[0]
            elif g.kind == "cylinder":
                dr = np.hypot(x[:, 0], x[:, 1]) - g.dims[0]
                dz = np.abs(x[:, 2]) - g.dims[1]
                d = np.where(
                    (dr <= 0) & (dz <= 0),
                    np.maximum(dr, dz),
                    np.hypot(np.maximum(dr, 0), np.maximum(dz, 0)),
                )
            else:
                e = np.abs(x) - g.dims
                outside = np.linalg.norm(np.maximum(e, 0), axis=1)
                d = np.where(outside > 0, outside, e.max(axis=1))
            best = np.minimum(best, d)
        return best

    def _query_distance(self, c: np.ndarray) -> np.ndarray:
        probe = self._probe
        plant, sg = probe.scene.plant, probe.scene.scene_graph
        pctx = plant.GetMyMutableContextFromRoot(probe.context)
        sctx = sg.GetMyContextFromRoot(probe.context)
        out = np.empty(len(self.q))
        for k, q in enumerate(self.q):
            plant.SetPositions(pctx, probe.scene.ur5, q)
            query = sg.get_query_output_port().Eval(sctx)
            out[k] = min(
                (
                    r.distance
                    for r in query.ComputeSignedDistanceToPoint(c, 2.0)
                    if r.id_G in probe.names
                ),
                default=np.inf,
            )
        return out


#: Draws for one sphere before the spheres placed so far are dropped and the layout redrawn.
PER_SPHERE_TRIES = 50
#: Why candidates were rejected, in the order the rules are tried.
RULES = ("reach", "start/goal", "spacing", "near the path", "arm/pen along the teacher's path")


def random_layout(
    scenario: Scenario,
    rng: np.random.Generator,
    count=(1, 3),
    radius=(0.03, 0.06),
    *,
    near_m: float | None = None,
    spacing_m: float | None = None,
    max_tries: int = 500,
    site: LayoutSite | None = None,
) -> list[ObstacleConfig]:
    """A random sphere layout for ``scenario`` under the paper's rules (module docstring).

    ``count`` (integers) and ``radius`` (m) are [low, high] ranges drawn uniformly;
    ``near_m`` and ``spacing_m`` default to ``d_min_m + reproduction.clearance_margin_m`` and
    ``d_min_m``.  ``site`` (a :class:`LayoutSite` of the same scenario's demonstrations) saves
    recomputing the teacher's paths between calls.  Deterministic for a given ``rng`` state;
    raises :class:`LayoutError` after ``max_tries`` rejected draws.
    """
    from ..run.preflight import planned_start_goal, start_goal_findings

    site = site or LayoutSite(scenario)
    start, goal = planned_start_goal(scenario, site.plans)
    margin = scenario.reproduction.clearance_margin_m
    need = scenario.d_min_m + margin
    near = need if near_m is None else near_m
    spacing = scenario.d_min_m if spacing_m is None else spacing_m
    n = int(rng.integers(int(count[0]), int(count[1]) + 1))
    # Candidates start from path points that are not themselves within the start/goal band.
    far = np.min([np.linalg.norm(site.tip_path - e, axis=1) for e in (start, goal)], axis=0)
    anchors = site.tip_path[far > need]
    if not len(anchors):
        raise LayoutError(
            "vary.obstacles.random: the whole demonstrated path lies within "
            f"{need * 1e3:.0f} mm of its start or goal; no obstacle can be near "
            "it and off both"
        )
    placed: list[tuple[np.ndarray, float]] = []
    rejected = dict.fromkeys(RULES, 0)
    tries = since = 0
    while True:
        while len(placed) < n:
            if tries >= max_tries:
                why = ", ".join(f"{k} {v}" for k, v in rejected.items() if v)
                raise LayoutError(
                    f"vary.obstacles.random: no layout of {n} sphere(s) found in "
                    f"{max_tries} draws (rejected by: {why}); widen radius or "
                    "near_m, lower count or spacing_m, or raise max_tries"
                )
            if since >= PER_SPHERE_TRIES:  # the spheres placed so far leave no room: redraw
                placed, since = [], 0
            tries += 1
            since += 1
            c, r = _candidate(anchors, site, rng, radius, near)
            rule = _broken_rule(site, c, r, placed, (start, goal), need, near, spacing)
            if rule is None:
                placed.append((c, r))
                since = 0
            else:
                rejected[rule] += 1
        layout = [ObstacleConfig(center=[float(x) for x in c], radius=float(r)) for c, r in placed]
        check = copy.deepcopy(scenario)
        check.obstacles = layout
        # The whole arm at the start and goal poses too (no detour can move them).
        if not start_goal_findings(check, start, goal):
            return layout
        rejected["start/goal"] += 1
        placed, since = [], 0


def _candidate(anchors, site: LayoutSite, rng, radius, near: float) -> tuple[np.ndarray, float]:
    """A sphere near a random point of the demonstrated path: its centre on the board plane
    or up to one radius in front of it, its surface 0 to ``near`` from that point."""
    r = float(rng.uniform(radius[0], radius[1]))
    p = anchors[int(rng.integers(len(anchors)))]
    h = float(rng.uniform(0.0, r))
    cut = np.sqrt(max(r * r - h * h, 0.0))  # the sphere's circle on the board
    rho = cut + float(rng.uniform(0.0, near))
    phi = float(rng.uniform(0.0, 2 * np.pi))
    u = site.R_board[:, 0] * np.cos(phi) + site.R_board[:, 1] * np.sin(phi)
    c = p + rho * u + h * site.normal
    return np.array([round(float(x), DECIMALS) for x in c]), round(r, DECIMALS)


def _broken_rule(site: LayoutSite, c, r, placed, ends, need, near, spacing) -> str | None:
    if np.linalg.norm(c - site.shoulder) + r > UR5_REACH_M:
        return "reach"
    for end in ends:
        if np.linalg.norm(end - c) - r < need + 1e-6:
            return "start/goal"
    for c2, r2 in placed:
        if np.linalg.norm(c - c2) - r - r2 < spacing:
            return "spacing"
    if np.min(np.linalg.norm(site.tip_path - c, axis=1)) - r > near:
        return "near the path"
    if np.any(site.arm_distance(c) - r <= site.slack + 1e-4):
        return "arm/pen along the teacher's path"
    return None
