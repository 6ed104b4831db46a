"""The skill generator as a system in the loop (paper Sec. 4): DMPs stepped at the control rate.

:class:`OnlineSkillGenerator` steps an :class:`~fmil_drake.learning.online.OnlineSkill` (the
motion and force DMPs on one phase, the BLS refinement in their forcing term) once per
control period, its whole state (phase, goal, position, scaled velocity) in the Context's
discrete state.  What it reads while it runs:

* ``goal`` (optional, 3): the told goal (a socket that moved, the drawing's new place); the
  goal dynamics take the motion there smoothly;
* ``coupling_error`` (optional, 1): how far the tool is held back (a tracking or force
  error); the phase slows and stops with it and resumes after (phase stopping);
* ``obstacles`` (with a ``replanner``; abstract, a
  :class:`~fmil_drake.systems.perception.ObstacleSet`): what perception reports.  On a new
  report the remainder is re-planned from the state of the moment (``replanner``: the
  enhancement nodes' detour, :func:`~fmil_drake.learning.online.refine_remainder`), its wall
  time measured; the new forcing table takes over ``replan_latency_s`` of simulated time
  later (the old plan is in force until then, as it would be on a robot while the re-planning
  computes), the same for every run whatever the machine's load.  :attr:`replans` records
  each (its measured wall time, the switch's time, the nodes).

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
        self,
        skill: OnlineSkill,
        start: OnlineState,
        period: float,
        drawing_start_s: float = 0.0,
        replanner=None,
        replan_latency_s: float = 0.0,
    ):
        super().__init__()
        self._skill = skill
        #: the skills in force one after the other (the re-planned ones appended); which is
        #: in force, which is pending, its switch time and the last report seen are state
        self._skills = [skill]
        self._replanner = replanner
        self._latency = float(replan_latency_s)
        #: per re-planning: {at_s, wall_s, cpu_s, switch_s, ...} (the replanner's own entries)
        self.replans: list[dict] = []
        #: called with a re-planning's entry when its plan takes over (the force layer's
        #: tables follow the new path then), or None
        self.on_switch = None
        self._entry_of: dict[int, dict] = {}
        self._d = skill.dims
        self._period = float(period)
        self._t0 = float(drawing_start_s)
        x0 = start.as_vector()
        self._state = self.DeclareDiscreteState(x0)
        self.goal_input = self.DeclareVectorInputPort("goal", self._d - 1)
        self.coupling_error_input = self.DeclareVectorInputPort("coupling_error", 1)
        self.obstacles_input = None
        if replanner is not None:
            from pydrake.common.value import AbstractValue

            from .perception import ObstacleSet

            self.obstacles_input = self.DeclareAbstractInputPort(
                "obstacles", AbstractValue.Make(ObstacleSet())
            )
        # [skill in force, pending skill (-1: none), its switch time, last report's version]
        self._plan_state = self.DeclareDiscreteState(np.array([0.0, -1.0, 0.0, 0.0]))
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

    def _skill_of(self, context) -> OnlineSkill:
        return self._skills[int(context.get_discrete_state(self._plan_state).value()[0])]

    def _replan(self, context, state: OnlineState) -> np.ndarray:
        """The plan state after this update: a pending skill whose time has come takes over;
        a new perception report starts a re-planning (timed)."""
        import time

        active, pending, switch_at, seen = context.get_discrete_state(self._plan_state).value()
        t = context.get_time()
        if pending >= 0 and t + 1e-12 >= switch_at:
            active, pending = pending, -1.0
            if self.on_switch is not None and int(active) in self._entry_of:
                self.on_switch(self._entry_of[int(active)])
        if self.obstacles_input is not None and self.obstacles_input.HasValue(context):
            report = self.obstacles_input.Eval(context)
            if report.version > seen:
                seen = float(report.version)
                clock, cpu = time.perf_counter(), time.thread_time()
                latest = int(pending if pending >= 0 else active)  # the newest plan's
                skill, info = self._replanner(self._skills[latest], state, report.obstacles)
                wall, cpu = time.perf_counter() - clock, time.thread_time() - cpu
                entry = {
                    "at_s": float(t),
                    "wall_s": float(wall),
                    "cpu_s": float(cpu),
                    "switch_s": None,
                    **info,
                }
                if skill is not None:
                    self._skills.append(skill)
                    pending, switch_at = float(len(self._skills) - 1), t + self._latency
                    entry["switch_s"] = float(switch_at)
                    self._entry_of[len(self._skills) - 1] = entry
                self.replans.append(entry)
        return np.array([active, pending, switch_at, seen])

    def _update(self, context, xd) -> None:
        state = self._read(context)
        plan_state = self._replan(context, state)
        xd.get_mutable_vector(self._plan_state).SetFromVector(plan_state)
        skill = self._skills[int(plan_state[0])]
        if self.goal_input.HasValue(context):
            target = np.asarray(self.goal_input.Eval(context), float)
            state.target[:-1] = target
        if context.get_time() + 1e-12 >= self._t0:
            error = (
                float(self.coupling_error_input.Eval(context)[0])
                if self.coupling_error_input.HasValue(context)
                else 0.0
            )
            state = skill.step(state, self._period, error)
        xd.get_mutable_vector(self._state).SetFromVector(state.as_vector())

    def _calc_motion(self, context, output) -> None:
        state = self._read(context)
        y, v, a = self._skill_of(context).outputs(state)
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
