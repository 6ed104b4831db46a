"""The skill generator as a system in the loop (paper Sec. 4): DMPs stepped at the control rate.

:class:`OnlineSkillGenerator` steps an :class:`~fmil_drake.learning.online.OnlineSkill` (the
motion and force DMPs on one phase, the BLS refinement in their forcing term) once per
control period, its whole state (phase, goal, position, scaled velocity) in the Context's
discrete state.  What it reads while it runs:

* ``goal`` (optional, 3): the told goal (a socket that moved, the drawing's new place); the
  goal dynamics take the motion there smoothly;
* ``coupling_error`` (optional, 1): how far the tool is held back (a tracking or force
  error); the phase slows and stops with it and resumes after (phase stopping).

Outputs as :class:`~fmil_drake.systems.skill_generator.SkillGenerator`'s: ``tip_motion`` (9:
position, velocity, acceleration) and ``desired_force`` (1), plus ``phase`` (1).  Before the
drawing starts the tool is held at the start, without force; after the phase passes 1 the
motion settles at the goal, without force, as the offline timeline pads it.
"""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem

from ..learning.online import OnlineSkill, OnlineState


class OnlineSkillGenerator(LeafSystem):
    """``skill`` stepped every ``period`` seconds from ``start`` (an
    :class:`~fmil_drake.learning.online.OnlineState`), its drawing starting at
    ``drawing_start_s``."""

    def __init__(
        self, skill: OnlineSkill, start: OnlineState, period: float, drawing_start_s: float = 0.0
    ):
        super().__init__()
        self._skill = skill
        self._d = skill.dims
        self._period = float(period)
        self._t0 = float(drawing_start_s)
        x0 = start.as_vector()
        self._state = self.DeclareDiscreteState(x0)
        self.goal_input = self.DeclareVectorInputPort("goal", self._d - 1)
        self.coupling_error_input = self.DeclareVectorInputPort("coupling_error", 1)
        # The update at t_k takes the state to t_k + period; what the other systems' updates
        # and the loggers read at t_k is the state of t_k, as the offline samples are.
        self.DeclarePeriodicDiscreteUpdateEvent(self._period, 0.0, self._update)
        self.tip_motion_output = self.DeclareVectorOutputPort(
            "tip_motion", BasicVector(3 * (self._d - 1)), self._calc_motion, {self.xd_ticket()}
        )
        self.desired_force_output = self.DeclareVectorOutputPort(
            "desired_force", BasicVector(1), self._calc_force, {self.xd_ticket()}
        )
        self.phase_output = self.DeclareVectorOutputPort(
            "phase", BasicVector(1), self._calc_phase, {self.xd_ticket()}
        )

    def _read(self, context) -> OnlineState:
        return OnlineState.from_vector(context.get_discrete_state(self._state).value(), self._d)

    def _update(self, context, xd) -> None:
        state = self._read(context)
        if self.goal_input.HasValue(context):
            target = np.asarray(self.goal_input.Eval(context), float)
            state.target[:-1] = target
        if context.get_time() + 1e-12 >= self._t0:
            error = (
                float(self.coupling_error_input.Eval(context)[0])
                if self.coupling_error_input.HasValue(context)
                else 0.0
            )
            state = self._skill.step(state, self._period, error)
        xd.get_mutable_vector(self._state).SetFromVector(state.as_vector())

    def _calc_motion(self, context, output) -> None:
        state = self._read(context)
        y, v, a = self._skill.outputs(state)
        n = self._d - 1
        if context.get_time() + 1e-12 < self._t0:  # held at the start
            v, a = np.zeros_like(v), np.zeros_like(a)
        output.SetFromVector(np.concatenate([y[:n], v[:n], a[:n]]))

    def _calc_force(self, context, output) -> None:
        state = self._read(context)
        drawing = context.get_time() + 1e-12 >= self._t0 and state.s <= 1.0 + 1e-12
        output.SetAtIndex(0, float(state.y[-1]) if drawing else 0.0)

    def _calc_phase(self, context, output) -> None:
        output.SetAtIndex(0, float(context.get_discrete_state(self._state).value()[0]))
