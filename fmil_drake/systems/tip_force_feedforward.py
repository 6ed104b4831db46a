"""Baseline force feed-forward: tau = J_v(q)^T F at the pen tip.

Part of the *baseline* press (foundation demo), built around Drake's
``JointStiffnessController``; the paper's controllers replace it in the reproduction diagram.
"""

from __future__ import annotations

import numpy as np
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import Frame, JacobianWrtVariable
from pydrake.systems.framework import BasicVector, Context, LeafSystem


class TipForceFeedforward(LeafSystem):
    """Joint torque that makes the pen tip push with force ``-n * f(t)`` (into the board).

    Inputs: ``state`` (robot [q; v]), ``pressing_force`` (scalar f >= 0, N).
    Output: ``torque`` (n joints).  ``model`` is a robot-only plant (the controller's model).
    """

    def __init__(self, model: MultibodyPlant, tip_frame: Frame, board_normal: np.ndarray):
        super().__init__()
        self._model = model
        self._context = model.CreateDefaultContext()
        self._tip = tip_frame
        self._world = model.world_frame()
        self._push = -np.asarray(board_normal, float) / np.linalg.norm(board_normal)
        n = model.num_positions()
        self._nq = n
        self.state_input = self.DeclareVectorInputPort("state", 2 * n)
        self.force_input = self.DeclareVectorInputPort("pressing_force", 1)
        self.torque_output = self.DeclareVectorOutputPort("torque", n, self._calc)

    def _calc(self, context: Context, out: BasicVector) -> None:
        x = self.state_input.Eval(context)
        self._model.SetPositions(self._context, x[: self._nq])
        J = self._model.CalcJacobianTranslationalVelocity(
            self._context, JacobianWrtVariable.kV, self._tip, np.zeros(3), self._world, self._world
        )
        out.SetFromVector(J.T @ (self._push * self.force_input.Eval(context)[0]))
