"""Phase coupling: how far the tool is held back, for the online skill's phase to wait on.

:class:`PhaseCouplingError` compares the measured joints with the force layer's joint
reference and outputs the excess of the largest joint error over a bound,
``max(0, |q_ref - q|_inf / bound - 1)``: 0 in normal tracking, growing when a push holds the
arm back.  :class:`~fmil_drake.systems.online_generator.OnlineSkillGenerator` slows its phase
by ``1 / (1 + gain e^2)`` on it (classic DMP phase stopping), so that the reference waits for
the arm instead of running away from it; a detected push (the observer's residual) holds it
too.  The force error is not coupled: the layer's own
touch-down and ramps make it large in normal operation.
"""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem


class PhaseCouplingError(LeafSystem):
    """Inputs ``reference`` (3n: the joints asked), ``measured_state`` (2n) and, optional,
    ``push_ratio`` (1: :class:`~fmil_drake.systems.push_detector.PushDetector`'s, a push
    over 1); output ``error`` (1): the larger excess.  ``joint_bound_rad``: the error normal
    tracking stays within."""

    def __init__(self, n: int, joint_bound_rad: float):
        super().__init__()
        if not joint_bound_rad > 0:
            raise ValueError("PhaseCouplingError: the bound must be positive")
        self._n = int(n)
        self._bq = float(joint_bound_rad)
        self.reference_input = self.DeclareVectorInputPort("reference", 3 * self._n)
        self.measured_state_input = self.DeclareVectorInputPort("measured_state", 2 * self._n)
        self.push_ratio_input = self.DeclareVectorInputPort("push_ratio", 1)
        self.error_output = self.DeclareVectorOutputPort("error", BasicVector(1), self._calc)

    def _calc(self, context, output) -> None:
        n = self._n
        e = np.abs(
            self.reference_input.Eval(context)[:n] - self.measured_state_input.Eval(context)[:n]
        ).max()
        excess = float(e) / self._bq - 1.0
        if self.push_ratio_input.HasValue(context):
            excess = max(excess, float(self.push_ratio_input.Eval(context)[0]) - 1.0)
        output.SetAtIndex(0, max(0.0, excess))
