"""Events while the skill runs (``events:`` in a scenario; shared/CONTRACT.md, "Events").

Each event happens at ``at_s`` on the reproduction's clock (0 at the start of its approach)
and is one of:

``push``
    a person pushes a UR5 link (``link``, e.g. ``forearm_link``) with ``force_N`` (3, world
    frame) for ``duration_s``, at ``point_m`` (3, the link's frame; default its centre of
    mass).  It
    reaches the robot only through the plant (an externally applied spatial force): the loop
    learns of it as a real one would, through the observer's residual.
``goal_moves``
    perception reports the told goal (the drawing's end, a socket) moved by ``shift_m`` (3,
    world frame; in the surface's plane for a task that draws on one): the online skill
    (``reproduction.online``) reads it on an input port at its next update and its goal
    dynamics take the rest of the motion there.
``obstacle_appears``
    an obstacle (a sphere, ``box`` or ``cylinder``, as in ``obstacles``) is there from
    ``at_s`` on: a real object in the plant from the start (nothing touches it before: the
    clearance and contact checks count it from ``at_s``), unknown to the plan.  Perception
    reports it at ``at_s`` on an input port (a scripted source, not the simulator): the online
    skill re-plans the remainder around it from its state of the moment, the detour learned by
    enhancement nodes and measured on the whole arm as offline, and switches to the new plan
    ``reproduction.replan_latency_s`` later (the old plan in force until then); the measured
    re-planning time is reported (wall, CPU) and its CPU time held to that budget.  With
    ``reproduction.online: false`` nothing reacts to it (the comparison run).
``obstacle_moves``, ``surface_moves``
    what perception would report.  Re-planning around a moved obstacle or surface is not
    built: a scenario naming one is refused (exit 2, naming the event) rather than run as if
    the skill reacted.

The run's ``metrics.json`` reports each event (``events``: kind, time, the re-planning's
latency where there is one, the clearance after it and the force error during it).
"""

from __future__ import annotations

from dataclasses import dataclass

from ..errors import InputError

#: The UR5 links a push may act on (models/ur5/ur5.urdf).
PUSHABLE_LINKS = (
    "shoulder_link",
    "upper_arm_link",
    "forearm_link",
    "wrist_1_link",
    "wrist_2_link",
    "wrist_3_link",
)
#: The largest push force (N) and duration (s) accepted: a person's push, not a collision.
MAX_PUSH_N = 200.0
MAX_PUSH_S = 5.0
#: The perception events (obstacle_moves and surface_moves refused: nothing re-plans them).
PLANNED_KINDS = ("obstacle_appears", "obstacle_moves", "goal_moves", "surface_moves")


@dataclass
class PushEvent:
    """``push:``: a force on a link for a while, through the plant only."""

    link: str = "forearm_link"
    force_N: list[float] | None = None
    duration_s: float = 0.3
    point_m: list[float] | None = None


@dataclass
class ObstacleMoveEvent:
    """``obstacle_moves:``: a known obstacle (``index`` into ``obstacles``) moves to
    ``center``."""

    index: int = 0
    center: list[float] | None = None


@dataclass
class GoalMoveEvent:
    """``goal_moves:``: the told goal (the socket, the drawing's place) moves by ``shift_m``
    (3, world frame)."""

    shift_m: list[float] | None = None


@dataclass
class SurfaceMoveEvent:
    """``surface_moves:``: the real surface moves along its normal and tilts."""

    offset_m: float = 0.0
    tilt_deg: float = 0.0


def event_kind(event) -> str:
    """The kind of an ``events`` entry (:class:`~fmil_drake.io.scenario.EventConfig`)."""
    return next(k for k in ("push",) + PLANNED_KINDS if getattr(event, k) is not None)


def validate_events(events: list, run_s: float | None = None, check_obstacle=None) -> None:
    """Raise :class:`InputError` naming ``events[i].<field>`` for an event that is
    malformed, unsupported, or (``run_s``: the reproduction's length, when known) after the
    run.  ``check_obstacle(where, obstacle)``: the scenario's own check of an obstacle, for
    an appearing one (the scenario module passes it: this module sits below it)."""
    import math

    for i, e in enumerate(events):
        where = f"events[{i}]"
        kinds = [k for k in ("push",) + PLANNED_KINDS if getattr(e, k) is not None]
        if len(kinds) != 1:
            raise InputError(
                f"{where}: expected exactly one of push, "
                f"{', '.join(PLANNED_KINDS)}; got {kinds or 'none'}"
            )
        if not (isinstance(e.at_s, (int, float)) and math.isfinite(e.at_s) and e.at_s >= 0):
            raise InputError(f"{where}.at_s: expected a time >= 0 s, got {e.at_s!r}")
        if run_s is not None and e.at_s >= run_s:
            raise InputError(
                f"{where}.at_s: {e.at_s:g} s is after the reproduction's end "
                f"({run_s:.3g} s with its approach and retreat)"
            )
        kind = kinds[0]
        if kind == "goal_moves":
            shift = e.goal_moves.shift_m
            if shift is None or len(shift) != 3:
                raise InputError(
                    f"{where}.goal_moves.shift_m: expected 3 numbers (m, world frame)"
                )
            continue
        if kind == "obstacle_appears":
            if check_obstacle is not None:
                check_obstacle(f"{where}.obstacle_appears", e.obstacle_appears)
            continue
        if kind != "push":
            raise InputError(
                f"{where}.{kind}: the skill's online re-planning around moved "
                "obstacles or surfaces is not built, so nothing would react to "
                "it; push, goal_moves and obstacle_appears events run"
            )
        p = e.push
        if p.link not in PUSHABLE_LINKS:
            raise InputError(
                f"{where}.push.link: expected one of {', '.join(PUSHABLE_LINKS)}, got {p.link!r}"
            )
        if p.force_N is None or len(p.force_N) != 3:
            raise InputError(f"{where}.push.force_N: expected 3 numbers (N, world frame)")
        size = math.sqrt(sum(float(v) ** 2 for v in p.force_N))
        if not size <= MAX_PUSH_N:
            raise InputError(
                f"{where}.push.force_N: |F| = {size:.4g} N, above the "
                f"{MAX_PUSH_N:g} N a push may have"
            )
        if not 0 < p.duration_s <= MAX_PUSH_S:
            raise InputError(
                f"{where}.push.duration_s: expected (0, {MAX_PUSH_S:g}] s, got {p.duration_s!r}"
            )
        if p.point_m is not None and len(p.point_m) != 3:
            raise InputError(f"{where}.push.point_m: expected 3 numbers (m, the link's frame)")


def appearing_obstacles(events: list) -> list[tuple[float, object]]:
    """``[(at_s, ObstacleConfig)]`` of the ``obstacle_appears`` events, by time."""
    out = [(float(e.at_s), e.obstacle_appears) for e in events if e.obstacle_appears is not None]
    return sorted(out, key=lambda a: a[0])


def with_appeared(scenario):
    """A copy of ``scenario`` whose ``obstacles`` hold the appearing ones too (the real
    world's objects), or None when no obstacle appears."""
    import copy

    appearing = appearing_obstacles(scenario.events)
    if not appearing:
        return None
    out = copy.copy(scenario)
    out.obstacles = list(scenario.obstacles) + [copy.deepcopy(o) for _, o in appearing]
    return out
