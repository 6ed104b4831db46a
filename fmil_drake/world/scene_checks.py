"""Scene checks: is a scenario physically possible, and did a simulation touch what it must not?

One module used by every command (``run``, ``demo``, ``demonstrate``, ``press``) before any
simulation time is spent, and by the verdict after each simulation.  All geometry comes from
Drake's signed-distance queries on the scene's own collision geometry (the UR5 links, the pen,
the work surface, the obstacles), posed at the joint configurations of the planned paths:

* :class:`SceneProbe` poses the scene at joint positions ``q`` and lists the close pairs
  robot/tool - surface and robot/tool - obstacle;
* :func:`sweep_path` runs it along a sampled joint path (coarse stride, refined to every
  sample wherever a pair comes near), returning the closest approach of every pair;
* :func:`check_path` turns a sweep into :class:`Finding` s: anything but the tool tip touching
  the work surface, any robot or tool geometry inside or closer than the required clearance to
  an obstacle;
* :func:`torque_check` checks that the joint torque a path needs (inverse dynamics, gravity
  and the pressing force at the tip) stays within the effort limits;
* :func:`contact_events` finds, after a simulation, every contact other than tool tip -
  surface (time span, bodies, depth, force) from the logged joint positions and generalized
  contact forces: the contact watch.

Failures found before simulating are raised as :class:`SceneCheckError` (an
:class:`~fmil_drake.errors.InputError`: exit status 2), one line naming the scenario file, the
field at fault, the body and the amount.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from pydrake.geometry import GeometryId, Sphere
from pydrake.systems.framework import DiagramBuilder

from ..errors import InputError


@dataclass(frozen=True)
class Finding:
    """One failed check: machine-readable, and one line for people."""

    check: str  #: e.g. ``surface_contact``, ``obstacle_clearance``, ``torque``
    field: str  #: the scenario field at fault, e.g. ``board.center``
    message: str  #: what and how much, e.g. "the board cuts ur5 shoulder_link by 8.7 mm"
    value: float | None = None
    limit: float | None = None
    t: float | None = None

    def as_failure(self) -> dict:
        """The ``failures`` entry of ``metrics.json``."""
        return {
            "check": self.check,
            "value": self.value,
            "limit": self.limit,
            "detail": f"{self.field}: {self.message}",
            "t_s": self.t,
        }


class SceneCheckError(InputError):
    """A scenario that cannot work, found before simulating (exit status 2).

    ``findings`` lists every failed check; the message is the first one, prefixed by the
    scenario file: ``scenario.yaml: board.center: the board cuts ur5 shoulder_link by 8.7 mm
    at the start pose``."""

    def __init__(self, label: str, findings: list[Finding]):
        self.findings = list(findings)
        first = self.findings[0]
        more = len(self.findings) - 1
        tail = (
            f" (and {more} more: {', '.join(sorted({f.check for f in self.findings[1:]}))})"
            if more
            else ""
        )
        super().__init__(f"{label}: {first.field}: {first.message}{tail}")


# ---------------------------------------------------------------------------------------------
# geometry
# ---------------------------------------------------------------------------------------------
@dataclass
class Approach:
    """The closest approach of one robot/tool geometry to one target along a path."""

    robot: str  #: e.g. "ur5 shoulder_link", "pen holder"
    target: str  #: "surface" or "obstacles[i]"
    distance: float  #: smallest signed distance (m); negative: penetration
    t: float  #: when
    index: int  #: sample index


class SceneProbe:
    """A cell's scene (plant, scene graph: robot, tool, work surface, obstacles) posed at
    joint positions, for signed-distance queries.

    Only pairs between a robot/tool geometry and the surface or an obstacle are reported (the
    arm's own links and the tool are one rigid chain here; the surface and the obstacles are
    anchored and never collide with each other)."""

    def __init__(self, cell):
        from .scene import add_scene

        builder = DiagramBuilder()
        self.scene = add_scene(builder, cell)
        self.diagram = builder.Build()
        self.context = self.diagram.CreateDefaultContext()
        plant, sg = self.scene.plant, self.scene.scene_graph
        self._plant_context = plant.GetMyMutableContextFromRoot(self.context)
        self._sg_context = sg.GetMyContextFromRoot(self.context)
        inspector = sg.model_inspector()
        self.names: dict[GeometryId, str] = {}
        for gid in self.scene.robot_geometries():
            body = plant.GetBodyFromFrameId(inspector.GetFrameId(gid))
            model = plant.GetModelInstanceName(body.model_instance())
            geometry = inspector.GetName(gid).split("::")[-1]
            # The tool's parts by geometry name ("pen holder"), the arm's by link.
            self.names[gid] = (
                f"{model} {geometry}"
                if body.model_instance() == self.scene.pen
                else f"{model} {body.name()}"
            )
        self.tip = self._tip_geometry()
        self.surface = set(plant.GetCollisionGeometriesForBody(self.scene.board_surface.body()))
        self.obstacle_index = {gid: i for i, gid in enumerate(self.scene.obstacles)}
        #: Every target geometry's name (:meth:`target_name`), looked up once per pair.
        self._targets = {gid: "surface" for gid in self.surface}
        self._targets.update({gid: f"obstacles[{i}]" for gid, i in self.obstacle_index.items()})
        self._filter_unreported_pairs(inspector)
        self._query_port = sg.get_query_output_port()

    def _filter_unreported_pairs(self, inspector) -> None:
        """Filter, in this probe's own scene graph (never a simulated one), the pairs it never
        reports: the robot/tool against anything but the surface and the obstacles (a task's
        fixture) and the rest among themselves, so that Drake does not compute them."""
        from pydrake.geometry import CollisionFilterDeclaration, GeometrySet, Role

        robot = set(self.names)
        rest = [g for g in inspector.GetAllGeometryIds(Role.kProximity) if g not in robot]
        others = [g for g in rest if g not in self._targets]
        declaration = CollisionFilterDeclaration().ExcludeWithin(GeometrySet(rest))
        if others:
            declaration.ExcludeBetween(GeometrySet(list(robot)), GeometrySet(others))
        sg = self.scene.scene_graph
        sg.collision_filter_manager(sg.GetMyMutableContextFromRoot(self.context)).Apply(
            declaration
        )

    def _tip_geometry(self) -> GeometryId:
        """The tool's tip: the sphere collision geometry of the tip frame's body."""
        inspector = self.scene.scene_graph.model_inspector()
        tip = self.scene.pen_tip
        X_BT = tip.GetFixedPoseInBodyFrame()
        best, best_d = None, np.inf
        for gid in self.scene.plant.GetCollisionGeometriesForBody(tip.body()):
            if isinstance(inspector.GetShape(gid), Sphere):
                d = np.linalg.norm(
                    X_BT.inverse().multiply(inspector.GetPoseInFrame(gid).translation())
                )
                if d < best_d:
                    best, best_d = gid, d
        if best is None:
            raise ValueError("the tool has no sphere collision geometry at its tip")
        return best

    def target_name(self, gid: GeometryId) -> str | None:
        return self._targets.get(gid)

    def _oriented(self, q: np.ndarray, max_distance: float):
        """``(query, robot geometry, target name, SignedDistancePair, flipped)`` of the
        robot/tool - surface and robot/tool - obstacle pairs within ``max_distance`` at joint
        positions ``q``; ``flipped``: the robot geometry is the pair's B side."""
        self.scene.plant.SetPositions(self._plant_context, self.scene.ur5, q)
        query = self._query_port.Eval(self._sg_context)
        names, targets = self.names, self._targets
        for r in query.ComputeSignedDistancePairwiseClosestPoints(max_distance):
            a, b, flipped = r.id_A, r.id_B, False
            if a not in names:
                a, b, flipped = b, a, True
                if a not in names:
                    continue
            target = targets.get(b)
            if target is None:  # robot - tool: one rigid chain
                continue
            yield query, a, target, r, flipped

    def pairs(self, q: np.ndarray, max_distance: float):
        """``[(robot geometry, robot name, target name, signed distance)]`` of the pairs
        within ``max_distance`` at joint positions ``q``."""
        self.scene.plant.SetPositions(self._plant_context, self.scene.ur5, q)
        query = self._query_port.Eval(self._sg_context)
        names, targets = self.names, self._targets
        out = []
        for r in query.ComputeSignedDistancePairwiseClosestPoints(max_distance):
            a, b = r.id_A, r.id_B
            name = names.get(a)
            if name is None:
                a, b = b, a
                name = names.get(a)
                if name is None:
                    continue
            target = targets.get(b)
            if target is not None:  # else robot - tool: one rigid chain
                out.append((a, name, target, float(r.distance)))
        return out

    def penetrations(self, q: np.ndarray):
        """``[(robot geometry, target name, witness point on the robot geometry, normal)]``
        (world frame; the normal points from the target into the robot geometry: the
        direction the target pushes it) of the penetrating pairs other than tool tip -
        surface, at joint positions ``q``."""
        out = []
        for query, a, target, r, flipped in self._oriented(q, 0.0):
            if a == self.tip and target == "surface":
                continue
            p_A, nrm = (
                (r.p_BCb, -np.asarray(r.nhat_BA_W))
                if flipped
                else (r.p_ACa, np.asarray(r.nhat_BA_W))
            )
            out.append((a, target, query.GetPoseInWorld(a).multiply(p_A), nrm))
        return out


#: Bound (m) on the distance of any point of the arm and tool from any joint axis: a joint
#: motion dq moves no point more than ``REACH_BOUND_M * |dq|`` (UR5: 0.85 m reach + tool).
REACH_BOUND_M = 1.2


#: Safety (m) taken off every margin bound :func:`_scan` rules samples out with (the
#: travel sums' round-off).
_BOUND_SAFETY_M = 1e-9


def _scan(t: np.ndarray, q: np.ndarray, stride_s: float, look, record) -> None:
    """Measure the samples of ``(t, q)`` every ``stride_s`` and, around any measured sample
    found near, every sample in between that could come within a watch distance.

    ``look(k, reach)`` queries sample ``k`` for the pairs within ``reach`` beyond their watch
    distance and returns (the smallest margin of any returned pair to its watch distance,
    negative: inside it; what ``record`` needs); a pair it does not return is more than
    ``reach`` outside.  ``record(k, found)`` keeps sample ``k``'s findings.  No point of the
    arm moves more than ``REACH_BOUND_M`` times the joint travel, so a pair's margin changes
    no faster: a coarse sample's ``reach`` (its slack) covers the travel to its neighbours,
    and a sample farther than that leaves the samples between them out (nothing missed).
    Around a near one each sample in between is a candidate, measured (by bisection) unless
    a measured sample's margin bound rules it out.  ``record`` runs in the order of a sweep
    that measures every candidate (each coarse sample, then the samples around it), over the
    samples measured: the ruled-out ones hold nothing inside a watch distance, so the
    findings, their ties and their order are that sweep's.
    """
    T = len(t)
    dt = float(np.median(np.diff(t))) if T > 1 else 1.0
    stride = max(1, int(round(stride_s / max(dt, 1e-9))))
    coarse = list(range(0, T, stride))
    if coarse[-1] != T - 1:
        coarse.append(T - 1)
    travel = np.concatenate([[0.0], np.cumsum(np.abs(np.diff(q, axis=0)).sum(axis=1))])
    travel *= REACH_BOUND_M
    found: dict[int, object] = {}
    bound: dict[int, float] = {}

    def measure(k: int, reach: float) -> float:
        margin, found[k] = look(k, reach)
        bound[k] = min(margin, reach) - _BOUND_SAFETY_M
        return margin

    near = []
    for j, k in enumerate(coarse):
        lo = coarse[j - 1] if j > 0 else k
        hi = coarse[j + 1] if j + 1 < len(coarse) else k
        slack = float(max(travel[k] - travel[lo], travel[hi] - travel[k]))
        near.append(measure(k, slack) < slack)
    for j in range(len(coarse) - 1):
        if near[j] or near[j + 1]:  # the samples between coarse j and j + 1 are candidates
            todo = [(coarse[j], coarse[j + 1])]
            while todo:
                a, b = todo.pop()
                first = max(a + 1, int(np.searchsorted(travel, travel[a] + bound[a], "right")))
                last = min(b - 1, int(np.searchsorted(travel, travel[b] - bound[b], "left")) - 1)
                if first > last:
                    continue
                m = (first + last) // 2
                measure(m, float(max(travel[m] - travel[a], travel[b] - travel[m])))
                todo += [(a, m), (m, b)]
    recorded = set()
    for j, k in enumerate(coarse):
        record(k, found[k])
        if near[j]:
            lo = coarse[j - 1] if j > 0 else k
            hi = coarse[j + 1] if j + 1 < len(coarse) else k
            for i in range(lo + 1 if j > 0 else k, hi):
                if i != k and i in found and i not in recorded:
                    recorded.add(i)
                    record(i, found[i])


def sweep_path(
    probe: SceneProbe,
    t: np.ndarray,
    q: np.ndarray,
    watch: dict[str, float],
    stride_s: float = 0.01,
) -> dict[tuple[str, str], Approach]:
    """Closest approach of every robot/tool geometry to the surface and each obstacle along
    the sampled joint path ``(t, q)``, for the pairs that come within their watch distance:
    ``watch["surface"]`` and ``watch["obstacles"]`` (m).  The tool tip - surface pair is left
    out (the tip is meant to touch the surface).  Every sample is covered (:func:`_scan`)."""
    t = np.asarray(t, float)
    q = np.atleast_2d(np.asarray(q, float))
    best: dict[tuple[str, str], Approach] = {}
    widest = max(watch.values())
    w_surface, w_obstacles = watch["surface"], watch["obstacles"]

    def look(k: int, reach: float):
        gap, inside = np.inf, []
        for gid, robot, target, d in probe.pairs(q[k], widest + reach):
            if target == "surface":
                if gid == probe.tip:
                    continue
                w = w_surface
            else:
                w = w_obstacles
            gap = min(gap, d - w)
            if d < w:
                inside.append((robot, target, d))
        return gap, inside

    def record(k: int, inside) -> None:
        for robot, target, d in inside:
            key = (robot, target)
            if key not in best or d < best[key].distance:
                best[key] = Approach(robot, target, d, float(t[k]), int(k))

    _scan(t, q, stride_s, look, record)
    return best


#: What a refusal of the arm on the surface suggests (the pre-flight replaces it where no
#: posture clears the start: :func:`fmil_drake.world.posture.posture_note`).
POSTURE_HINT = (
    "; robot.q0 chooses the arm's posture: one that keeps the arm away from the "
    "surface, e.g. elbow up, may clear it"
)


def check_path(
    probe: SceneProbe,
    t: np.ndarray,
    q: np.ndarray,
    *,
    what: str,
    d_min: float,
    surface_clearance: float,
    stride_s: float,
    obstacle_field=lambda i: f"obstacles[{i}]",
    surface_field: str = "board.center",
    margin_note: str = "",
    contact_rule: str = "nothing may touch an obstacle",
) -> list[Finding]:
    """The planned joint path ``(t, q)`` against the surface and the obstacles.

    ``what`` names the path in messages ("at the start pose", "along demonstration 1's
    path", ...); ``d_min`` is the clearance every robot/tool geometry must keep from the
    obstacles (``margin_note`` explains any margin included in it; with ``d_min`` 0 the
    message gives ``contact_rule`` instead)."""
    found = sweep_path(
        probe, t, q, {"surface": surface_clearance + 1e-9, "obstacles": d_min + 1e-9}, stride_s
    )
    out = []
    for (robot, target), a in sorted(found.items(), key=lambda kv: kv[1].distance):
        when = "" if len(t) == 1 else f" at t = {a.t:.2f} s"
        if target == "surface" and a.distance < surface_clearance:
            verb = (
                f"cuts {robot} by {-a.distance * 1e3:.1f} mm"
                if a.distance < 0
                else f"comes {a.distance * 1e3:.1f} mm from {robot} (surface_clearance_m "
                f"{surface_clearance * 1e3:.0f} mm)"
            )
            hint = "" if not robot.startswith("ur5 ") else POSTURE_HINT
            out.append(
                Finding(
                    "surface_contact",
                    surface_field,
                    f"the work surface {verb} {what}{when} (only the tool tip may touch it{hint})",
                    a.distance,
                    surface_clearance,
                    a.t,
                )
            )
        elif target != "surface" and a.distance < d_min:
            i = int(target[len("obstacles[") : -1])
            amount = (
                f"goes {-a.distance * 1e3:.1f} mm into"
                if a.distance < 0
                else f"comes within {a.distance * 1e3:.1f} mm of"
            )
            rule = f"required {d_min * 1e3:.0f} mm{margin_note}" if d_min > 0 else contact_rule
            out.append(
                Finding(
                    "obstacle_clearance",
                    obstacle_field(i),
                    f"{robot} {amount} {target} {what}{when} ({rule})",
                    a.distance,
                    d_min,
                    a.t,
                )
            )
    return out


# ---------------------------------------------------------------------------------------------
# torque feasibility
# ---------------------------------------------------------------------------------------------
def required_torque(
    model, tip_frame, q: np.ndarray, v: np.ndarray, vdot: np.ndarray, force_on_tip: np.ndarray
) -> np.ndarray:
    """Joint torque (T, n) that moves ``model`` along ``(q, v, vdot)`` while the surface
    pushes the tool tip with ``force_on_tip`` (T, 3, world frame): inverse dynamics with
    gravity, minus ``J_tip^T F``."""
    from pydrake.multibody.tree import JacobianWrtVariable, MultibodyForces

    ctx = model.CreateDefaultContext()
    forces = MultibodyForces(model)
    world = model.world_frame()
    out = np.empty_like(np.asarray(q, float))
    for k in range(len(q)):
        model.SetPositions(ctx, q[k])
        model.SetVelocities(ctx, v[k])
        forces.SetZero()
        model.CalcForceElementsContribution(ctx, forces)  # gravity (and any elements)
        tau = model.CalcInverseDynamics(ctx, vdot[k], forces)
        J = model.CalcJacobianTranslationalVelocity(
            ctx, JacobianWrtVariable.kV, tip_frame, np.zeros(3), world, world
        )
        out[k] = tau - J.T @ force_on_tip[k]
    return out


def torque_check(
    model,
    tip_frame,
    t,
    q,
    v,
    vdot,
    force_on_tip,
    effort_limits,
    fraction: float,
    *,
    what: str,
    field: str,
    joint_names: list[str],
) -> list[Finding]:
    """Finding when the torque a path needs exceeds ``fraction`` of a joint's effort limit."""
    tau = required_torque(model, tip_frame, q, v, vdot, force_on_tip)
    ratio = np.abs(tau) / np.asarray(effort_limits, float)
    k, j = np.unravel_index(int(np.argmax(ratio)), ratio.shape)
    if ratio[k, j] <= fraction:
        return []
    limit = effort_limits[j]
    return [
        Finding(
            "torque",
            field,
            f"{what} needs {abs(tau[k, j]):.0f} N m at {joint_names[j]} at t = "
            f"{t[k]:.2f} s ({ratio[k, j] * 100:.0f} % of its {limit:.0f} N m effort "
            f"limit; at most {fraction * 100:.0f} % is allowed, the rest is the "
            "controller's headroom)",
            float(ratio[k, j]),
            fraction,
            float(t[k]),
        )
    ]


# ---------------------------------------------------------------------------------------------
# the contact watch (after a simulation)
# ---------------------------------------------------------------------------------------------
@dataclass
class ContactEvent:
    """A contact other than tool tip - surface, seen during a simulation."""

    robot: str
    target: str
    t_start: float
    t_end: float
    max_depth_m: float
    #: Largest contact force (N), recovered from the plant's generalized contact forces
    #: (least squares with the tool tip's contact), None without them.
    peak_force_N: float | None = None
    samples: list[int] = field(default_factory=list, repr=False)

    def as_dict(self) -> dict:
        return {
            "robot": self.robot,
            "target": self.target,
            "t_start_s": self.t_start,
            "t_end_s": self.t_end,
            "max_depth_m": self.max_depth_m,
            "peak_force_N": self.peak_force_N,
        }

    def describe(self) -> str:
        force = "" if self.peak_force_N is None else f", peak force {self.peak_force_N:.1f} N"
        return (
            f"{self.robot} touched {self.target} from t = {self.t_start:.3f} s to "
            f"{self.t_end:.3f} s ({self.max_depth_m * 1e3:.1f} mm deep{force})"
        )


def contact_events(
    probe: SceneProbe,
    t: np.ndarray,
    q: np.ndarray,
    tau_contact: np.ndarray | None = None,
    kinematics=None,
    stride_s: float = 0.01,
) -> list[ContactEvent]:
    """Every contact other than tool tip - surface along a simulated run.

    ``t`` (T,), ``q`` (T, n): the logged joint positions; ``tau_contact`` (T, n): the plant's
    generalized contact forces at the same samples (for the force; optional) and
    ``kinematics`` the arm's :class:`~fmil_drake.world.trajectory.ChainKinematics` to the tip.
    Contact is penetration of the two collision geometries (signed distance < 0), found at
    every sample by :func:`sweep_path`'s refined search.  A gap of one sample splits events.
    """
    t = np.asarray(t, float)
    q = np.atleast_2d(np.asarray(q, float))
    hits: dict[tuple[str, str], dict[int, float]] = {}

    def look(k: int, reach: float):
        gap, inside = np.inf, []
        for gid, robot, target, d in probe.pairs(q[k], reach + 1e-9):
            if gid == probe.tip and target == "surface":
                continue
            gap = min(gap, d)
            if d < 0.0:
                inside.append((robot, target, d))
        return gap, inside

    def record(k: int, inside) -> None:
        for robot, target, d in inside:
            hits.setdefault((robot, target), {})[k] = d

    _scan(t, q, stride_s, look, record)
    events = []
    for (robot, target), by_k in hits.items():
        ks = np.array(sorted(by_k))
        splits = np.flatnonzero(np.diff(ks) > 1) + 1
        for run in np.split(ks, splits):
            events.append(
                ContactEvent(
                    robot,
                    target,
                    float(t[run[0]]),
                    float(t[run[-1]]),
                    float(-min(by_k[k] for k in run)),
                    samples=run.tolist(),
                )
            )
    if tau_contact is not None and kinematics is not None:
        for e in events:
            e.peak_force_N = _peak_contact_force(probe, kinematics, q, tau_contact, e)
    events.sort(key=lambda e: e.t_start)
    return events


def _peak_contact_force(probe: SceneProbe, kinematics, q, tau_contact, event) -> float:
    """The event's largest contact force: at each of its samples, the generalized contact
    force ``tau_c = J_tip^T F_tip + J_c^T n_c f_c`` solved in least squares for the tip's
    force (3) and the normal force ``f_c`` at the contact point (``J_c``: the translational
    Jacobian of the contact point on the robot body, ``n_c`` the contact normal).  Only the
    normal part is observable in general (a contact on the forearm moves three joints), so
    friction at the contact is left out: the result is the normal force."""
    from pydrake.multibody.tree import JacobianWrtVariable

    plant = probe.scene.plant
    ctx = probe._plant_context
    world = plant.world_frame()
    inspector = probe.scene.scene_graph.model_inspector()
    gids = {g for g, name in probe.names.items() if name == event.robot}
    body = plant.GetBodyFromFrameId(inspector.GetFrameId(next(iter(gids))))
    n = q.shape[1]
    peak = 0.0
    for k in event.samples:
        kk = max(k - 1, 0)  # the contact sample at t_k was posed at q_{k-1}
        closest = [
            (p, nrm)
            for g, target, p, nrm in probe.penetrations(q[kk])
            if g in gids and target == event.target
        ]
        if not closest:
            continue
        p_W, n_W = closest[0]
        plant.SetPositions(ctx, probe.scene.ur5, q[kk])
        X_WB = body.EvalPoseInWorld(ctx)
        Jc = plant.CalcJacobianTranslationalVelocity(
            ctx,
            JacobianWrtVariable.kV,
            body.body_frame(),
            X_WB.inverse().multiply(p_W),
            world,
            world,
        )[:, :n]
        Jtip = kinematics.jacobian(q[kk][None])[0][3:]
        A = np.column_stack([Jtip.T, Jc.T @ n_W])
        F = np.linalg.lstsq(A, tau_contact[k], rcond=None)[0]
        peak = max(peak, abs(float(F[3])))
    return peak
