"""Before any simulation: is the scenario physically possible?

:func:`check_scenario` runs the scene checks (:mod:`fmil_drake.world.scene_checks`) on what the
scenario plans before the demonstrations are simulated; :func:`check_reproduction_plan` on the
reproduction's planned joint path once the skill is generated, before it is simulated.  Both
raise :class:`~fmil_drake.world.scene_checks.SceneCheckError` (exit status 2) naming the scenario
file, the field at fault, the body and the amount:

* the start pose and every demonstration's planned path: nothing but the tool tip touches the
  work surface, nothing of the robot or tool touches an obstacle (the teacher's path is the
  human's: it must not hit anything; the robot's own motion, the reproduction, must keep
  ``d_min_m``), the path is reachable within the joint position and velocity limits, and the
  torque it needs (motion, gravity, the pressing force) is within the effort limits;
* the drawing's start and goal lie outside every obstacle's clearance band (no path can start
  or end clear of an obstacle that covers its ends);
* a demonstration long enough to sample, and, with ``skill.rhythm.enabled``, a planned path
  that holds the loop the rhythm learns;
* the reproduction's planned joint path: the whole arm and the tool keep ``d_min_m`` from
  every obstacle, only the tip touches the surface, the torque is feasible.

Every pose is solved from the start posture that Drake's IK finds clear of the surface and
the obstacles (:mod:`fmil_drake.world.posture`; ``robot.q0`` a hint); where none clears the
drawing's start, the start's refusal says so, names the best posture's closest geometry and
what to change instead (the board's pose, the obstacle: never ``robot.q0``).
"""

from __future__ import annotations

import numpy as np

from ..errors import UnreachableError
from ..io.scenario import Scenario, scenario_label
from ..world.posture import find_start_posture, path_note, posture_note, start_posture
from ..world.scene_checks import (
    POSTURE_HINT,
    Finding,
    SceneCheckError,
    SceneProbe,
    check_path,
    torque_check,
)

#: Sample interval (s) of the planned demonstration paths checked before simulating.
PLAN_SAMPLE_S = 0.01
#: ... but at least this many samples along a path (a path of a few hundredths of a second
#: is checked at the plant's period: its joint velocities are then seen).
MIN_PLAN_SAMPLES = 20
#: A demonstration shorter than this many plant periods has no path to check or learn.
MIN_DEMONSTRATION_STEPS = 10


def _stride(scenario: Scenario, samples: int) -> int:
    """Every how many plant samples a planned path of ``samples`` is checked."""
    k = max(1, int(round(PLAN_SAMPLE_S / scenario.simulation.time_step)))
    return max(1, min(k, samples // MIN_PLAN_SAMPLES))


def _joint_names(model) -> list[str]:
    return [
        model.get_joint(j).name()
        for j in model.GetJointIndices()
        if model.get_joint(j).num_positions() == 1
    ]


def _unreachable_field(message: str, scenario: Scenario, model, tip) -> str:
    """The field an unreachable demonstration names: its duration (too fast), the board's
    centre (out of reach itself), or the task's extent (the centre within reach, the path
    around it not: a 2 x 2 m cleaning region)."""
    from ..io.scenario import task_of
    from ..world.kinematics import tip_reachable

    if "velocity" in message:
        return "demonstration.duration_s"
    if not tip_reachable(
        model,
        tip,
        scenario.board.center,
        scenario.board_normal,
        start_posture(scenario.teaching_slice()),
    ):
        return "board.center"
    return task_of(scenario).extent_field


def teacher_plans(scenario: Scenario):
    """The teacher's reference path of each demonstration (``TeachingPath``), as the
    demonstration diagram will draw it; an empty list for a recorded (.npz) demonstration."""
    from ..world.teacher_plan import teacher_path

    if scenario.demonstration.shape.endswith(".npz"):
        return []
    return [
        teacher_path(scenario.teaching_slice(), i) for i in range(scenario.demonstration.n_demos)
    ]


def planned_start_goal(scenario: Scenario, plans) -> tuple[np.ndarray, np.ndarray] | None:
    """Where the reproduced drawing will start and end: the demonstrations' mean start and
    goal (the skill's y0 and goal), moved and scaled as ``reproduction`` asks."""
    if plans:
        y0 = np.mean([p.position[0] for p in plans], axis=0)
        g = np.mean([p.position[-1] for p in plans], axis=0)
    else:
        from ..io.demonstrations import load_demonstration

        d = load_demonstration(scenario.demonstration.shape)
        y0, g = d.tip_position[0], d.tip_position[-1]
    return tuple(_moved(scenario, np.array([y0, g])))


def _moved(scenario: Scenario, points: np.ndarray) -> np.ndarray:
    """Points (N, 3) on the board moved and scaled as ``reproduction`` asks (shift in the
    board's plane, scale about its centre)."""
    from ..world.scene import board_pose

    rep = scenario.reproduction
    c = np.asarray(scenario.board.center, float)
    R = board_pose(c, scenario.board_normal).rotation().matrix()
    shift = R[:, 0] * rep.shift_m[0] + R[:, 1] * rep.shift_m[1]
    return c + shift + rep.scale * (np.asarray(points, float) - c)


def _path_joints(scenario: Scenario, model, tip, t, p, v, a):
    """The joint trajectory along tip path ``p`` (velocity ``v``, acceleration ``a``) with
    the tool perpendicular to the board, from the IK pose nearest the start posture
    (:func:`~fmil_drake.world.posture.start_posture`) at its start; raises
    ``UnreachableError`` where it fails."""
    from ..world.kinematics import solve_tip_ik
    from ..world.trajectory import tip_path_to_joint_trajectory

    n = scenario.board_normal
    q_start = solve_tip_ik(model, tip, p[0], n, start_posture(scenario.teaching_slice()))
    return tip_path_to_joint_trajectory(model, tip, t, p, v, a, n, q_start)


def start_goal_findings(scenario: Scenario, start: np.ndarray, goal: np.ndarray) -> list[Finding]:
    """The start/goal rule: the drawing's start and goal poses keep ``d_min_m +
    reproduction.clearance_margin_m`` from every obstacle, with the tool tip and with the
    whole arm (no detour can move the ends of the path).  Measured against the obstacles'
    sphere covers, as the refinement plans (:mod:`fmil_drake.world.arm_clearance`)."""
    from ..world.arm_clearance import arm_clearance_for

    margin = scenario.reproduction.clearance_margin_m
    need = scenario.d_min_m + margin
    rule = (
        f"d_min_m {scenario.d_min_m * 1e3:.0f} mm + reproduction.clearance_margin_m "
        f"{margin * 1e3:.0f} mm = {need * 1e3:.0f} mm"
    )
    out = []
    for i, ob in enumerate(scenario.obstacles):
        cover = ob.cover()
        what = (
            "the obstacle's surface"
            if ob.kind == "sphere"
            else f"the {ob.kind}'s sphere cover (what the refinement plans around)"
        )
        for name, p in (("start", start), ("goal", goal)):
            d = min(float(np.linalg.norm(p - c) - r) for c, r in cover)
            if d < need:
                where = "inside" if d < 0 else f"{d * 1e3:.0f} mm from"
                out.append(
                    Finding(
                        "start_goal_clearance",
                        f"obstacles[{i}]",
                        f"the drawing's {name} {np.round(p, 3).tolist()} m is {where} {what}; the "
                        f"tool tip must keep {rule} there, and the skill starts and ends on these "
                        "points",
                        d,
                        need,
                    )
                )
    if out:
        return out
    arm = arm_clearance_for(scenario.cell(), q_start=start_posture(scenario.teaching_slice()))
    for name, p in (("start", start), ("goal", goal)):
        try:
            w = arm.worst(np.asarray(p, float)[None])
        except UnreachableError:
            continue  # reachability is the path checks' finding
        if w.distance < need:
            out.append(
                Finding(
                    "start_goal_clearance",
                    f"obstacles[{w.obstacle}]",
                    f"at the drawing's {name} {np.round(p, 3).tolist()} m the {w.body} is "
                    f"{w.distance * 1e3:.1f} mm from obstacles[{w.obstacle}] (its sphere "
                    f"cover); the whole arm and tool must keep {rule} there, and the skill "
                    "starts and ends on this pose",
                    w.distance,
                    need,
                )
            )
    return out


def check_scenario(scenario: Scenario, probe: SceneProbe | None = None) -> None:
    """Every check that needs no simulation; raises :class:`SceneCheckError` listing all."""
    from ..io.scenario import teaching_scenario
    from ..learning import ObstacleAvoidanceError
    from ..world.scene import make_plant_model

    label = scenario_label(scenario)
    cfg = scenario.checks
    taught = teaching_scenario(scenario)
    probe = probe if probe is not None and taught is scenario else SceneProbe(taught.cell())
    model = make_plant_model(scenario.cell())
    tip = model.GetFrameByName("tool_tip")
    n = scenario.board_normal
    findings: list[Finding] = []
    steps = MIN_DEMONSTRATION_STEPS
    if scenario.demonstration.duration_s < steps * scenario.simulation.time_step:
        raise SceneCheckError(
            label,
            [
                Finding(
                    "reachability",
                    "demonstration.duration_s",
                    f"{scenario.demonstration.duration_s:g} s is too short to demonstrate: at "
                    f"least {steps} steps of simulation.time_step "
                    f"({steps * scenario.simulation.time_step:g} s)",
                )
            ],
        )
    try:
        plans = teacher_plans(scenario)
    except (ObstacleAvoidanceError, UnreachableError) as e:
        # The teacher's detour around the obstacles fails, or leaves the arm's reach (an
        # obstacle over the drawing's start pushes it off the board).
        if isinstance(e, UnreachableError) and not taught.obstacles:
            raise SceneCheckError(
                label,
                [
                    Finding(
                        "reachability",
                        _unreachable_field(str(e), scenario, model, tip),
                        f"the teacher's path is out of the UR5's reach: {e}",
                    )
                ],
            ) from None
        ob = getattr(e, "obstacle", None)
        raise SceneCheckError(
            label,
            [
                Finding(
                    "obstacle_clearance",
                    f"obstacles[{ob}]" if ob is not None else "obstacles",
                    f"the teacher cannot steer the drawing around the obstacles "
                    f"(demonstration.obstacles: avoid; teacher.obstacle_clearance_m "
                    f"{scenario.teacher.obstacle_clearance_m * 1e3:.0f} mm): {e}; move the "
                    "obstacles, or set demonstration.obstacles: absent to teach without them",
                )
            ],
        ) from None
    names = _joint_names(model)
    effort = model.GetEffortUpperLimits()
    for i, plan in enumerate(plans):
        k = _stride(scenario, len(plan.t))
        t = plan.t[::k]
        p = plan.position[::k] + np.outer(plan.lift[::k], n)
        which = f"demonstration {i + 1}" if len(plans) > 1 else "the demonstration"
        try:
            traj = _path_joints(
                scenario, model, tip, t, p, plan.velocity[::k], plan.acceleration[::k]
            )
        except UnreachableError as e:
            fld = _unreachable_field(str(e), scenario, model, tip)
            what = (
                f"is too fast for the UR5's joints in {scenario.demonstration.duration_s:g} s"
                if fld == "demonstration.duration_s"
                else "is out of the UR5's reach"
            )
            findings.append(Finding("reachability", fld, f"{which}'s drawing {what}: {e}"))
            continue
        if i == 0:
            findings += check_path(
                probe,
                t[:1],
                traj.q[:1],
                what="at the start pose",
                d_min=0.0,
                surface_clearance=cfg.surface_clearance_m,
                stride_s=cfg.path_stride_s,
            )
            if findings:
                break
        findings += check_path(
            probe,
            t,
            traj.q,
            what=f"along {which}'s path",
            d_min=0.0,
            surface_clearance=cfg.surface_clearance_m,
            stride_s=cfg.path_stride_s,
            contact_rule="the teacher's path may not touch an obstacle",
        )
        goals = [("force.goal_N", scenario.force.goal_N, plan.force[::k])]
        rep_goal = scenario.reproduction.force_goal_N
        if rep_goal is not None and rep_goal > scenario.force.goal_N:
            scale = rep_goal / max(scenario.force.goal_N, 1e-9)
            goals.append(
                (
                    "reproduction.force_goal_N",
                    rep_goal,
                    plan.force[::k] * scale
                    if scenario.force.goal_N > 0
                    else np.full(len(t), rep_goal),
                )
            )
        for fld, goal, force in goals:
            found = torque_check(
                model,
                tip,
                t,
                traj.q,
                traj.qd,
                traj.qdd,
                np.outer(force, n),
                effort,
                cfg.torque_fraction,
                what=f"pressing {goal:g} N along {which}'s path",
                field=fld,
                joint_names=names,
            )
            if found:  # the motion alone, without pressing: too fast, not too hard
                found = (
                    torque_check(
                        model,
                        tip,
                        t,
                        traj.q,
                        traj.qd,
                        traj.qdd,
                        np.zeros((len(t), 3)),
                        effort,
                        cfg.torque_fraction,
                        what=f"moving along {which}'s path in "
                        f"{scenario.demonstration.duration_s:g} s, before any pressing,",
                        field="demonstration.duration_s",
                        joint_names=names,
                    )
                    or found
                )
                findings += found
                break
        if findings:
            break
    if not findings and plans:
        findings += _moved_drawing_findings(scenario, model, tip, plans[0])
    if not findings and plans and scenario.skill.rhythm.enabled:
        findings += _rhythm_findings(scenario, plans)
    if not findings:
        findings += _goal_findings(scenario, model, tip)
    if not findings and scenario.obstacles and scenario.reproduction.obstacle_refinement:
        ends = planned_start_goal(scenario, plans)
        findings += start_goal_findings(scenario, *ends)
    findings = _posture_findings(scenario, findings)
    if findings:
        raise SceneCheckError(label, _unique(findings))


def _posture_findings(scenario: Scenario, findings: list[Finding]) -> list[Finding]:
    """Where no posture clears the drawing's start (:mod:`fmil_drake.world.posture`), the
    start's finding says so, naming the best posture's closest geometry and what to change
    (the board's pose, or the obstacle); a finding of its own if no other check caught it.
    Where the start clears but the arm cuts the surface along the path, its finding says
    whether another start posture keeps it off (:func:`~fmil_drake.world.posture.path_note`):
    ``robot.q0`` is suggested only then."""
    from dataclasses import replace

    posture = find_start_posture(scenario.teaching_slice())
    blocked = not posture.clear and posture.closest is not None
    out, noted = [], False
    for f in findings:
        if f.check == "surface_contact" and POSTURE_HINT in f.message:
            # The arm on the surface: robot.q0's suggestion only where another posture helps.
            note = (
                posture_note(scenario.teaching_slice())
                if blocked
                else path_note(scenario.teaching_slice())
            )
            f = replace(f, message=f.message.replace(POSTURE_HINT, "") + note)
            noted = noted or blocked
        out.append(f)
    findings = out
    if not blocked or noted:
        return findings
    note = posture_note(scenario.teaching_slice())
    c = posture.closest
    for i, f in enumerate(findings):
        if f.field == c.field and f.check in (
            "surface_contact",
            "obstacle_clearance",
            "start_goal_clearance",
        ):
            out = list(findings)
            out[i] = replace(f, message=f.message.replace(POSTURE_HINT, "") + note)
            return out
    if findings:
        return findings
    return [
        Finding(
            "start_posture",
            c.field,
            f"at the drawing's start {np.round(posture.start, 3).tolist()} m the arm "
            f"must keep {c.need * 1e3:.0f} mm from {c.target}" + note,
            c.distance,
            c.need,
        )
    ]


def _rhythm_findings(scenario: Scenario, plans) -> list[Finding]:
    """``skill.rhythm.enabled``: each planned demonstration holds the loop the rhythm learns
    (:func:`~fmil_drake.learning.rhythmic.periodic_part`, as the learning splits it), before
    any demonstration runs."""
    from ..learning.rhythmic import periodic_part

    for i, plan in enumerate(plans):
        try:
            periodic_part(plan.t, plan.position, scenario.skill.rhythm)
        except ValueError as e:
            which = f"demonstration {i + 1}" if len(plans) > 1 else "the demonstration"
            return [
                Finding(
                    "rhythm",
                    "skill.rhythm.enabled",
                    f"{which}'s path has no loop to learn ({e}): teach a looping "
                    "path (cleaning.pattern: circular) or set skill.rhythm.enabled: "
                    "false",
                )
            ]
    return []


def _moved_drawing_findings(scenario: Scenario, model, tip, plan) -> list[Finding]:
    """The reproduction moved (``reproduction.shift_m``), scaled (``reproduction.scale``) or
    faster (``reproduction.duration_s`` shorter than the demonstrations'): the first
    demonstration's path moved, scaled and retimed so must be within reach and the joints'
    speed, before any demonstration runs (the skill generalizes to that path; the exact plan
    is checked again when it is built)."""
    rep = scenario.reproduction
    f = 1.0 if rep.duration_s is None else rep.duration_s / scenario.demonstration.duration_s
    if not any(rep.shift_m) and rep.scale == 1.0 and f >= 1.0:
        return []
    steps = MIN_DEMONSTRATION_STEPS
    if rep.duration_s is not None and rep.duration_s < steps * scenario.simulation.time_step:
        return [
            Finding(
                "reachability",
                "reproduction.duration_s",
                f"{rep.duration_s:g} s is too short to reproduce: at least {steps} "
                f"steps of simulation.time_step "
                f"({steps * scenario.simulation.time_step:g} s)",
            )
        ]
    f = min(f, 1.0)
    k = _stride(scenario, len(plan.t))
    p = _moved(scenario, plan.position[::k]) + np.outer(plan.lift[::k], scenario.board_normal)
    t = plan.t[0] + (plan.t[::k] - plan.t[0]) * f
    try:
        _path_joints(
            scenario,
            model,
            tip,
            t,
            p,
            rep.scale * plan.velocity[::k] / f,
            rep.scale * plan.acceleration[::k] / f**2,
        )
    except UnreachableError as e:
        moved = any(rep.shift_m) or rep.scale != 1.0
        if f < 1.0 and ("velocity" in str(e) or not moved):
            return [
                Finding(
                    "reachability",
                    "reproduction.duration_s",
                    f"the reproduction in {rep.duration_s:g} s is too fast for the "
                    f"UR5's joints: {e}",
                )
            ]
        fld = "reproduction.shift_m" if any(rep.shift_m) else "reproduction.scale"
        return [
            Finding(
                "reachability",
                fld,
                f"the reproduced drawing (moved {list(rep.shift_m)} m on the board, "
                f"scaled {rep.scale:g}) is out of the UR5's reach: {e}",
            )
        ]
    return []


def _goal_findings(scenario: Scenario, model, tip) -> list[Finding]:
    """The task's reproduction goals (:meth:`~fmil_drake.tasks.base.Task.reproduction_goals`,
    a moved socket) within reach, before any demonstration."""
    from ..io.scenario import task_of
    from ..world.kinematics import solve_tip_ik

    out = []
    for fld, p, n in task_of(scenario).reproduction_goals(scenario):
        try:
            solve_tip_ik(
                model,
                tip,
                np.asarray(p, float),
                np.asarray(n, float),
                start_posture(scenario.teaching_slice()),
            )
        except UnreachableError as e:
            out.append(
                Finding(
                    "reachability", fld, f"the reproduction's goal is out of the UR5's reach: {e}"
                )
            )
    return out


def _unique(findings: list[Finding]) -> list[Finding]:
    """One finding per (check, field): the first (the worst, within each path)."""
    seen, out = set(), []
    for f in findings:
        key = (f.check, f.field)
        if key not in seen:
            seen.add(key)
            out.append(f)
    return out


def check_reproduction_plan(scenario: Scenario, rd, probe: SceneProbe | None = None) -> None:
    """The reproduction's planned joint path (``rd``: a built ``ReproductionDiagram``):
    whole-arm clearance ``d_min_m`` from every obstacle, only the tip on the surface, torque
    within the limits.  Raises :class:`SceneCheckError`."""
    cfg = scenario.checks
    from ..diagrams.reproduction import real_board_scenario

    real = real_board_scenario(scenario)
    probe = probe or SceneProbe(real.cell())
    traj = rd.joint_trajectory
    q = traj.q
    from ..io.scenario import task_of

    if task_of(scenario).path_on_surface and rd.path is not None:
        # The force layer puts the tool on the real surface, wherever that is: the plan is
        # checked there (the assumed surface's path moved along its normal onto the real one).
        from ..systems.force_layer import normal_offset_maps

        n = scenario.board_normal
        n_real = np.asarray(real.board.normal, float)
        n_real = n_real / np.linalg.norm(n_real)
        depth = (rd.path - np.asarray(real.board.center, float)) @ n_real / (n @ n_real)
        g, _ = normal_offset_maps(rd.kinematics, q, n)
        q = q + g * depth[:, None]
    findings = check_path(
        probe,
        traj.t,
        q,
        what="along the planned reproduction",
        d_min=scenario.d_min_m,
        surface_clearance=cfg.surface_clearance_m,
        stride_s=cfg.path_stride_s,
    )
    from ..world.scene import make_plant_model

    model = make_plant_model(scenario.cell())
    tip = model.GetFrameByName("tool_tip")
    force = rd.generator.samples["force"]
    goal = float(np.max(force)) if len(force) else 0.0
    findings += torque_check(
        model,
        tip,
        traj.t[::10],
        traj.q[::10],
        traj.qd[::10],
        traj.qdd[::10],
        np.outer(force[::10], scenario.board_normal),
        model.GetEffortUpperLimits(),
        cfg.torque_fraction,
        what=f"pressing up to {goal:.1f} N along the planned reproduction",
        field="reproduction.force_goal_N"
        if scenario.reproduction.force_goal_N is not None
        else "force.goal_N",
        joint_names=_joint_names(model),
    )
    if findings:
        raise SceneCheckError(scenario_label(scenario), _unique(findings))
