"""The teacher's plan: the reference path a demonstration draws, bent around the obstacles
present while teaching (paper Fig. 8b).  What the demonstration diagram
(:mod:`fmil_drake.diagrams.demonstration`) has its teacher follow, and what the scene checks and
the identification plan with, before anything is simulated.
"""

from __future__ import annotations

import numpy as np

from ..io.scenario import Teaching
from .teaching import TeachingPath


def teacher_path(teaching: Teaching, recording: int) -> TeachingPath:
    """The teacher's reference for recording ``recording`` of the taught task
    (:meth:`fmil_drake.tasks.Task.teaching_path`: for drawing, a LASA recording of the
    scenario's shape on the board), bent around the obstacles present while teaching (what
    the demonstration does; the scene checks plan it too)."""
    path = teaching.path(recording)
    if teaching.taught.obstacles:
        path = steer_around_obstacles(path, teaching)
    return path


#: The teacher's path is measured for obstacles every this many samples.
STEER_STRIDE = 10


def steer_around_obstacles(path: TeachingPath, teaching: Teaching) -> TeachingPath:
    """The teacher's path, bent around the obstacles present while teaching
    (``teaching.taught``'s) where the arm or tool would come closer
    than ``teacher.obstacle_clearance_m`` to one (paper Fig. 8b: the human steers around what
    is there), in the board's plane; unchanged where it is clear.

    The same local detour the avoidance refinement uses as its target
    (:func:`~fmil_drake.learning.detour.detour_target`, whole arm:
    :class:`~fmil_drake.world.arm_clearance.ArmClearance`).  Raises ``ObstacleAvoidanceError`` when
    no detour clears them."""
    from scipy.interpolate import CubicSpline

    from ..errors import UnreachableError
    from ..learning.detour import detour_target
    from .arm_clearance import arm_clearance_for
    from .posture import start_posture

    model = arm_clearance_for(teaching.taught, q_start=start_posture(teaching))
    k = np.unique(np.append(np.arange(0, len(path.t), STEER_STRIDE), len(path.t) - 1))
    rows = path.position[k]
    need = teaching.teacher.obstacle_clearance_m
    try:
        if model.clearance(rows)[0].min() >= need:
            return path
    except UnreachableError:
        return path  # out of reach: the scene checks say so (reachability)
    n = teaching.taught.board_normal
    moved = detour_target(rows, model, need, n)
    disp = CubicSpline(path.t[k], moved - rows, axis=0)
    return TeachingPath(
        t=path.t,
        position=path.position + disp(path.t),
        velocity=path.velocity + disp(path.t, 1),
        acceleration=path.acceleration + disp(path.t, 2),
        force=path.force,
        lift=path.lift,
    )
