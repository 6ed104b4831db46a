"""Random work surfaces within the UR5's reach: ``board: {surface: {...}}`` in a sweep's ``vary``.

A board's pose is its centre and its outward normal together; drawn field by field they would
make boards the arm cannot reach or that face away from it.  A ``surface`` entry draws both
coherently, per trial: one of the named kinds (``wall``, ``table``, ``tilted``; equal odds
among those listed in ``kinds``), then within that kind's ranges

* the centre, uniform in the box ``center_min`` .. ``center_max`` (robot base frame, m);
* the normal's tilt from straight up, uniform in ``tilt_deg`` (0: a table top, 90: a wall),
  and the direction the surface faces, ``yaw_deg`` about the vertical from -x (0: toward the
  robot from a board in front of it at +x): normal
  ``(-sin(tilt) cos(yaw), -sin(tilt) sin(yaw), cos(tilt))``.

**Within reach, not refused.**  Each draw is kept only if the trial's scenario with that board
passes every check that needs no simulation (:func:`fmil_drake.run.preflight.check_scenario`:
the start posture found by inverse kinematics, the whole arm clear of the surface, every
demonstration's path within reach and the joint limits, the torque for the trial's force) and,
with ``arm_clearance_m`` > 0, every arm link (not the tool) keeps that far from the surface at
the start posture (a margin for what the reproduction moves); otherwise it is drawn again from
the same stream, at most ``max_tries`` times.  A trial whose
draws all fail is ``infeasible`` with the last refusal (:class:`SurfaceError`).  So the trials
a sweep runs are the ones the arm can do, whatever else the trial varies (force, shape,
duration are applied first), and the same seed gives the same boards.

The board's other fields (``drawing_width_m``) stay the base's (or their own ``vary`` entry's).
Coordinates are rounded to 0.1 mm and 1e-4 of the normal: what the results table shows is what
ran.
"""

from __future__ import annotations

import copy
import logging
from dataclasses import dataclass, field

import numpy as np

from ..errors import InputError, UnreachableError

log = logging.getLogger("fmil_drake")
#: The surface kinds a ``surface`` entry knows, in their default order.
SURFACE_KINDS = ("wall", "table", "tilted")
#: Decimals the drawn centre and normal are rounded to.
DECIMALS = 4


class SurfaceError(InputError):
    """No reachable board pose was found in the allowed draws."""


@dataclass
class SurfaceRange:
    """One kind of surface: where its centre may be and which way it may face."""

    #: The centre's box in the robot base frame (m): each coordinate uniform in [min, max].
    center_min: list[float] = field(default_factory=lambda: [0.42, 0.0, 0.38])
    center_max: list[float] = field(default_factory=lambda: [0.48, 0.12, 0.48])
    #: The normal's angle from straight up (deg): 0 a table top, 90 a wall.
    tilt_deg: list[float] = field(default_factory=lambda: [90.0, 90.0])
    #: The direction it faces, about the vertical from -x (deg).
    yaw_deg: list[float] = field(default_factory=lambda: [0.0, 0.0])


def _wall() -> SurfaceRange:
    return SurfaceRange([0.42, 0.0, 0.38], [0.48, 0.12, 0.48], [90.0, 90.0], [-10.0, 10.0])


def _table() -> SurfaceRange:
    return SurfaceRange([0.42, 0.0, 0.02], [0.52, 0.12, 0.10], [0.0, 0.0], [0.0, 0.0])


def _tilted() -> SurfaceRange:
    return SurfaceRange([0.42, 0.0, 0.20], [0.50, 0.12, 0.32], [30.0, 60.0], [-10.0, 10.0])


@dataclass
class SurfaceSpec:
    """``board: {surface: ...}``: which kinds are drawn, each kind's ranges, and the draws a
    trial may take before it is given up."""

    kinds: list[str] = field(default_factory=lambda: list(SURFACE_KINDS))
    wall: SurfaceRange = field(default_factory=_wall)
    table: SurfaceRange = field(default_factory=_table)
    tilted: SurfaceRange = field(default_factory=_tilted)
    max_tries: int = 20
    #: Keep a draw only where, at the start posture, every arm link (not the tool) is at
    #: least this far from the surface (m; 0: the pre-flight's own rule only).  A margin for
    #: what the reproduction moves (a socket told elsewhere takes the arm along).
    arm_clearance_m: float = 0.0


#: Each draw is a full pre-flight check (inverse kinematics along every planned path).
MAX_SURFACE_TRIES = 200


def check_spec(spec: SurfaceSpec, where: str) -> None:
    """Raise :class:`InputError` naming the field for a spec no draw could satisfy."""
    if not spec.kinds:
        raise InputError(f"{where}.kinds: give at least one of {', '.join(SURFACE_KINDS)}")
    for k, kind in enumerate(spec.kinds):
        if kind not in SURFACE_KINDS:
            raise InputError(
                f"{where}.kinds[{k}]: expected one of {', '.join(SURFACE_KINDS)}, got {kind!r}"
            )
    if len(set(spec.kinds)) != len(spec.kinds):
        raise InputError(f"{where}.kinds: a kind is listed twice")
    for kind in SURFACE_KINDS:
        r: SurfaceRange = getattr(spec, kind)
        at = f"{where}.{kind}"
        for name in ("center_min", "center_max"):
            v = getattr(r, name)
            if len(v) != 3 or not all(np.isfinite(v)):
                raise InputError(f"{at}.{name}: expected [x, y, z] (m), got {v!r}")
        if any(lo > hi for lo, hi in zip(r.center_min, r.center_max)):
            raise InputError(
                f"{at}.center_min: {r.center_min!r} is above center_max "
                f"{r.center_max!r} in some coordinate"
            )
        for name, lo_ok, hi_ok in (("tilt_deg", 0.0, 90.0), ("yaw_deg", -90.0, 90.0)):
            v = getattr(r, name)
            if len(v) != 2 or not lo_ok <= v[0] <= v[1] <= hi_ok:
                raise InputError(
                    f"{at}.{name}: expected [low, high] with {lo_ok:g} <= low "
                    f"<= high <= {hi_ok:g} (deg), got {v!r}"
                )
    if not 0.0 <= spec.arm_clearance_m <= 0.5:
        raise InputError(
            f"{where}.arm_clearance_m: expected 0 to 0.5 (m), got {spec.arm_clearance_m!r}"
        )
    if not 1 <= spec.max_tries <= MAX_SURFACE_TRIES:
        raise InputError(
            f"{where}.max_tries: expected 1 to {MAX_SURFACE_TRIES} (each draw "
            f"is a pre-flight check), got {spec.max_tries}"
        )


def surface_normal(tilt_deg: float, yaw_deg: float) -> list[float]:
    """The outward unit normal of a surface tilted ``tilt_deg`` from straight up, facing
    ``yaw_deg`` about the vertical from -x."""
    t, y = np.radians(tilt_deg), np.radians(yaw_deg)
    n = np.array([-np.sin(t) * np.cos(y), -np.sin(t) * np.sin(y), np.cos(t)])
    return [float(v) + 0.0 for v in np.round(n / np.linalg.norm(n), DECIMALS)]  # no -0.0


def draw_pose(spec: SurfaceSpec, rng: np.random.Generator) -> dict:
    """One candidate pose: ``{"surface", "center", "normal", "tilt_deg", "yaw_deg"}``."""
    kind = spec.kinds[int(rng.integers(len(spec.kinds)))]
    r: SurfaceRange = getattr(spec, kind)
    center = rng.uniform(np.asarray(r.center_min, float), np.asarray(r.center_max, float))
    tilt = float(rng.uniform(*r.tilt_deg))
    yaw = float(rng.uniform(*r.yaw_deg))
    return {
        "surface": kind,
        "center": [float(v) for v in np.round(center, DECIMALS)],
        "normal": surface_normal(tilt, yaw),
        "tilt_deg": round(tilt, 2),
        "yaw_deg": round(yaw, 2),
    }


def with_pose(data: dict, pose: dict) -> dict:
    """Scenario data ``data`` with the board's centre and normal from ``pose``."""
    out = copy.deepcopy(data)
    board = dict(out.get("board") or {})
    board["center"], board["normal"] = list(pose["center"]), list(pose["normal"])
    out["board"] = board
    return out


def _check_arm_clearance(scenario, clearance: float) -> None:
    """Raise :class:`InputError` where an arm link comes within ``clearance`` (m) of the
    surface at the scenario's start posture."""
    if clearance <= 0.0:
        return
    from ..world.posture import find_start_posture
    from ..world.scene_checks import SceneProbe

    q = find_start_posture(scenario.teaching_slice()).q
    near = [
        (d, name)
        for _, name, target, d in SceneProbe(scenario.cell()).pairs(q, clearance)
        if target == "surface" and name.startswith("ur5 ")
    ]
    if near:
        d, name = min(near)
        raise InputError(
            f"board: the {name} is {d * 1e3:.1f} mm from the surface at the "
            f"start (arm_clearance_m {clearance * 1e3:.0f} mm)"
        )


def reachable_pose(
    spec: SurfaceSpec, data: dict, rng: np.random.Generator, where: str = "vary.board.surface"
) -> tuple[dict, dict]:
    """A pose the trial's scenario (``data``, plain) passes the pre-flight checks with, and
    that scenario's data; raises :class:`SurfaceError` after ``max_tries`` draws."""
    from ..io.scenario import scenario_from_dict
    from ..run.preflight import check_scenario

    last = ""
    # The checks' own lines (each start posture found) are the trial's, not the plan's: kept
    # for --verbose.
    quiet = log.level if not log.isEnabledFor(logging.DEBUG) else None
    try:
        if quiet is not None:
            log.setLevel(logging.WARNING)
        for k in range(spec.max_tries):
            pose = draw_pose(spec, rng)
            out = with_pose(data, pose)
            try:
                scenario = scenario_from_dict(out)
                scenario.source_file = f"{pose['surface']} {pose['center']}"
                check_scenario(scenario)
                _check_arm_clearance(scenario, spec.arm_clearance_m)
            except (InputError, UnreachableError) as e:
                text = str(e).strip().splitlines()
                last = text[0] if text else type(e).__name__
                log.debug("surface draw %d refused: %s", k + 1, last)
                continue
            log.debug("surface draw %d kept: %s", k + 1, pose)
            return pose, out
    finally:
        if quiet is not None:
            log.setLevel(quiet)
    raise SurfaceError(f"{where}: no reachable board in {spec.max_tries} draws; the last: {last}")
