"""Pen-tip kinematics with Drake's ``InverseKinematics``.

The pen is kept perpendicular to the board: its axis (``pen_tip`` +z) points *into* the board,
i.e. along minus the board's outward normal.  Rotation about the pen axis is free.
"""

from __future__ import annotations

import numpy as np
from pydrake.multibody.inverse_kinematics import InverseKinematics
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import Frame
from pydrake.solvers import Solve

from ..errors import UnreachableError

#: Default tolerances of a tip IK solve.
POSITION_TOLERANCE_M = 1e-6
ANGLE_TOLERANCE_RAD = 1e-4


def solve_tip_ik(
    plant: MultibodyPlant,
    tip_frame: Frame,
    position,
    normal,
    q_guess,
    position_tolerance: float = POSITION_TOLERANCE_M,
    angle_tolerance: float = ANGLE_TOLERANCE_RAD,
) -> np.ndarray:
    """Joint positions placing ``tip_frame`` at ``position`` with its +z along ``-normal``.

    ``plant`` is a finalized plant whose only positions are the robot's joints (e.g.
    :func:`fmil_drake.world.scene.make_plant_model`, or the scene's plant: the board is welded).
    The solution stays within the joint limits and as close as possible to ``q_guess``.
    Raises :class:`UnreachableError` naming the pose when no solution is found.
    """
    position = np.asarray(position, float)
    normal = np.asarray(normal, float) / np.linalg.norm(normal)
    q_guess = np.asarray(q_guess, float)
    ik = InverseKinematics(plant)
    world = plant.world_frame()
    ik.AddPositionConstraint(
        tip_frame, np.zeros(3), world, position - position_tolerance, position + position_tolerance
    )
    ik.AddAngleBetweenVectorsConstraint(
        tip_frame, [0.0, 0.0, 1.0], world, -normal, 0.0, angle_tolerance
    )
    prog = ik.get_mutable_prog()
    q = ik.q()
    prog.AddQuadraticErrorCost(np.eye(len(q_guess)), q_guess, q)
    prog.SetInitialGuess(q, q_guess)
    result = Solve(prog)
    if not result.is_success():
        raise UnreachableError(
            f"no joint configuration puts the pen tip at {np.round(position, 4).tolist()} m "
            f"perpendicular to a board with normal {np.round(normal, 3).tolist()} "
            f"({result.get_solver_id().name()}: {result.get_solution_result()})"
        )
    return result.GetSolution(q)


def tip_reachable(plant: MultibodyPlant, tip_frame: Frame, position, normal, q_guess) -> bool:
    """Whether :func:`solve_tip_ik` finds a pose there: how a refusal tells the surface's
    centre itself out of reach from only what was asked around it."""
    try:
        solve_tip_ik(plant, tip_frame, position, normal, q_guess)
    except UnreachableError:
        return False
    return True
