"""Ground truth of the pen-on-board contact, read from the simulator's contact results.

Used for evaluation and tests only: nothing in a controller or observer reads it.
"""
from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.multibody.plant import ContactResults, MultibodyPlant
from pydrake.multibody.tree import BodyIndex
from pydrake.systems.framework import BasicVector, Context, LeafSystem

#: Layout of the output vector.
TRUTH_FIELDS = ("fx", "fy", "fz", "normal_force", "penetration", "in_contact")


class PenContactTruth(LeafSystem):
    """The force the board exerts on the pen, and how deep the pen tip penetrates.

    Input ``contact_results`` (the plant's ``get_contact_results_output_port()``).
    Output ``truth`` = [F_W (3, on the pen, from the board), pressing force
    F_W . n (N, >= 0 when the pen presses: the board pushes the pen out along n), penetration depth (m), in-contact flag].
    Contacts between other bodies are ignored.
    """

    def __init__(self, plant: MultibodyPlant, pen_body: BodyIndex, board_body: BodyIndex,
                 board_normal: np.ndarray):
        super().__init__()
        self._pen = pen_body
        self._board = board_body
        self._normal = np.asarray(board_normal, float).copy()
        self.contact_results_input = self.DeclareAbstractInputPort(
            "contact_results", AbstractValue.Make(ContactResults()))
        self.truth_output = self.DeclareVectorOutputPort(
            "truth", BasicVector(len(TRUTH_FIELDS)), self._calc)

    def _calc(self, context: Context, out: BasicVector) -> None:
        results = self.contact_results_input.Eval(context)
        force = np.zeros(3)
        depth = 0.0
        n = 0
        for i in range(results.num_point_pair_contacts()):
            info = results.point_pair_contact_info(i)
            a, b = info.bodyA_index(), info.bodyB_index()
            # contact_force() is the force on body B, applied at the contact point.
            if (a, b) == (self._board, self._pen):
                force += info.contact_force()
            elif (a, b) == (self._pen, self._board):
                force -= info.contact_force()
            else:
                continue
            depth = max(depth, info.point_pair().depth)
            n += 1
        out.SetFromVector(np.concatenate(
            [force, [force @ self._normal, depth, 1.0 if n else 0.0]]))
