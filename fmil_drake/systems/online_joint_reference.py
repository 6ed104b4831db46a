"""The joint reference of an online skill: its tip motion mapped to the joints each period.

:class:`OnlineJointReference` reads the generator's ``tip_motion`` (9: position, velocity,
acceleration) and solves the joints for it with a given solver (e.g.
:class:`fmil_drake.world.trajectory.OnlineTipIK`: Newton warm-started at the last solution,
which the discrete state keeps): ``[q, qd, qdd]`` (3n), the desired joint state the force
layer and the controller take, as the offline joint trajectory would give.
"""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import LeafSystem


class OnlineJointReference(LeafSystem):
    """``solver(q_guess, p, pd, pdd) -> (q, qd, qdd)`` applied to the input: output
    ``desired_state`` (3n) is the solution for the tip motion of the moment (as an offline
    joint trajectory's sample is); the last solution, kept in the discrete state once per
    ``period``, warm-starts the next (from ``q0``, the first sample's joints)."""

    def __init__(self, solver, q0: np.ndarray, period: float):
        super().__init__()
        self._solver = solver
        q0 = np.asarray(q0, float)
        self._n = len(q0)
        self.tip_motion_input = self.DeclareVectorInputPort("tip_motion", 9)
        self._state = self.DeclareDiscreteState(q0)
        self.DeclarePeriodicDiscreteUpdateEvent(float(period), 0.0, self._update)
        self.desired_state_output = self.DeclareVectorOutputPort(
            "desired_state",
            3 * self._n,
            self._calc,
            {self.all_input_ports_ticket(), self.xd_ticket()},
        )

    def _solve(self, context):
        m = self.tip_motion_input.Eval(context)
        return self._solver(context.get_discrete_state(self._state).value(), m[:3], m[3:6], m[6:9])

    def _calc(self, context, output) -> None:
        q, qd, qdd = self._solve(context)
        output.SetFromVector(np.concatenate([q, qd, qdd]))

    def _update(self, context, xd) -> None:
        # The output's solution (cached for this input and state), not a second solve.
        q = self.desired_state_output.Eval(context)[: self._n]
        xd.get_mutable_vector(self._state).SetFromVector(q)
