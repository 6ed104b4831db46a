"""A push elsewhere on the arm, told from a tip force by what the robot measures.

The momentum observer's external torque ``tau_ext`` (n) leaves a residual
``r = tau_ext - J_v(q)^T F`` with ``F`` its least-squares tip force (the part of ``tau_ext``
no tip force explains: its projection off the range of ``J_v^T``): near zero while every
external force acts at the tool tip (up to the observer's own model error), large when
something pushes the arm elsewhere (a person's hand on the forearm), because a 6-joint arm's
torques have more directions than a tip force can explain.  The fit is the detector's own,
from the same sample of ``tau_ext``: the observer's tip force (damped, a step older) would
leave the contact force's changes in the residual.

:class:`PushDetector` outputs ``max_i |r_i| / bound_i`` (over 1: a push).  :class:`EstimateGate`
gives the force layer the desired force in place of the estimate while a push lasts (and
``release_s`` after, while the filter settles), so that the layer holds its offset instead of
acting on a phantom tip force; otherwise it passes the estimate through unchanged.  The
residual of the observer's own model errors in contact bounds what can be told apart
(docs/RESULTS.md, "Events").
"""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem


class PushDetector(LeafSystem):
    """Inputs ``measured_state`` (2n), ``external_torque`` (n), ``tip_force`` (3, optional:
    not read, the fit is the detector's own); output ``ratio`` (1).  ``jacobian(q) -> (3, n)``:
    the tip's translational Jacobian (the robot's model); ``bounds_Nm`` (n): the residual
    normal operation stays within per joint."""

    def __init__(self, n: int, jacobian, bounds_Nm):
        super().__init__()
        self._n = int(n)
        self._jacobian = jacobian
        b = np.broadcast_to(np.asarray(bounds_Nm, float), (self._n,))
        if not np.all(b > 0):
            raise ValueError("PushDetector: the bounds must be positive")
        self._inv_bounds = 1.0 / b
        self.measured_state_input = self.DeclareVectorInputPort("measured_state", 2 * self._n)
        self.external_torque_input = self.DeclareVectorInputPort("external_torque", self._n)
        self.tip_force_input = self.DeclareVectorInputPort("tip_force", 3)
        self.ratio_output = self.DeclareVectorOutputPort("ratio", BasicVector(1), self._calc)

    def residual(self, q: np.ndarray, tau_ext: np.ndarray, force=None) -> np.ndarray:
        """``tau_ext - J_v(q)^T F`` (n); ``force`` None: ``F`` the least-squares fit."""
        tau = np.asarray(tau_ext, float)
        Jt = self._jacobian(q).T
        if force is None:
            force = np.linalg.lstsq(Jt, tau, rcond=None)[0]
        return tau - Jt @ np.asarray(force, float)

    def _calc(self, context, output) -> None:
        q = self.measured_state_input.Eval(context)[: self._n]
        r = self.residual(q, self.external_torque_input.Eval(context))
        output.SetAtIndex(0, float(np.max(np.abs(r) * self._inv_bounds)))


class EstimateGate(LeafSystem):
    """Inputs ``force`` (3: the filtered estimate), ``desired_force`` (1), ``push_ratio``
    (1); output ``force`` (3): the input, or, from a push (ratio over 1) until ``release_s``
    after it ends (at most ``max_hold_s`` in all), the desired force along ``direction`` (3),
    so that the force layer's loop sees no error and holds its offset instead of acting on a
    phantom tip force.  State (Context): when the push was first and last seen."""

    def __init__(self, period: float, release_s: float, max_hold_s: float, direction):
        super().__init__()
        self._release = float(release_s)
        self._max_hold = float(max_hold_s)
        d = np.asarray(direction, float)
        self._dir = d / np.linalg.norm(d)
        self.force_input = self.DeclareVectorInputPort("force", 3)
        self.desired_force_input = self.DeclareVectorInputPort("desired_force", 1)
        self.push_ratio_input = self.DeclareVectorInputPort("push_ratio", 1)
        # [first seen, last seen] of the current push (-inf: none)
        self._state = self.DeclareDiscreteState(np.array([-np.inf, -np.inf]))
        self.DeclarePeriodicDiscreteUpdateEvent(float(period), 0.0, self._update)
        self.force_output = self.DeclareVectorOutputPort("force", BasicVector(3), self._calc)
        self.held_output = self.DeclareVectorOutputPort("held", BasicVector(1), self._calc_held)

    def _holding(self, context) -> bool:
        first, last = context.get_discrete_state(self._state).value()
        t = context.get_time()
        pushed = float(self.push_ratio_input.Eval(context)[0]) > 1.0
        active = pushed or t - last <= self._release
        started = first if np.isfinite(first) else t
        return active and t - started <= self._max_hold

    def _update(self, context, xd) -> None:
        first, last = context.get_discrete_state(self._state).value()
        t = context.get_time()
        if float(self.push_ratio_input.Eval(context)[0]) > 1.0:
            first, last = (first if np.isfinite(first) else t), t
        elif t - last > self._release:
            first = last = -np.inf
        xd.get_mutable_vector(self._state).SetFromVector([first, last])

    def _calc(self, context, output) -> None:
        if self._holding(context):
            output.SetFromVector(float(self.desired_force_input.Eval(context)[0]) * self._dir)
        else:
            output.SetFromVector(self.force_input.Eval(context))

    def _calc_held(self, context, output) -> None:
        output.SetAtIndex(0, 1.0 if self._holding(context) else 0.0)
