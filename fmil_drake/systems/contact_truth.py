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
        self._out = np.zeros(len(TRUTH_FIELDS))
        self.contact_results_input = self.DeclareAbstractInputPort(
            "contact_results", AbstractValue.Make(ContactResults()))
        self.truth_output = self.DeclareVectorOutputPort(
            "truth", BasicVector(len(TRUTH_FIELDS)), self._calc)

    def _calc(self, context: Context, out: BasicVector) -> None:
        results = self.contact_results_input.Eval(context)
        count = results.num_point_pair_contacts()
        if count == 0:
            out.SetZero()
            return
        force = np.zeros(3)
        depth = 0.0
        touching = False
        for i in range(count):
            info = results.point_pair_contact_info(i)
            a, b = info.bodyA_index(), info.bodyB_index()
            # contact_force() is the force on body B, applied at the contact point.
            if a == self._board and b == self._pen:
                force += info.contact_force()
            elif a == self._pen and b == self._board:
                force -= info.contact_force()
            else:
                continue
            depth = max(depth, info.point_pair().depth)
            touching = True
        v = self._out
        v[:3] = force
        v[3] = force @ self._normal
        v[4] = depth
        v[5] = 1.0 if touching else 0.0
        out.SetFromVector(v)
