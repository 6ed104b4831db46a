"""Phase coupling: how far the tool is held back, for the online skill's phase to wait on.

:class:`PhaseCouplingError` outputs the largest excess of the loop's errors over their bounds,
``max(0, e_i / bound_i - 1)``: 0 in normal operation, growing when a push holds the tool back
or pushes it.  :class:`~fmil_drake.systems.online_generator.OnlineSkillGenerator` slows its
phase by ``1 / (1 + gain e^2)`` on it (classic DMP phase stopping), so that the reference waits
for the tool instead of running away from it, and resumes when the errors are back within
their bounds.  The errors, all from what the robot measures:

* the joints: the measured joints against the force layer's joint reference (inf-norm);
* the tool: the tip's position from the measured joints against the reference's (the robot's
  kinematics model);
* the force: the filtered estimate along the regulated direction against the desired force,
  while both read contact (a touch-down or a ramp from zero is the layer's own doing, not the
  tool held back);
* a push elsewhere on the arm: :class:`~fmil_drake.systems.push_detector.PushDetector`'s ratio
  (the observer's torque no tip force explains), over 1 while a push lasts.
"""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem


class PhaseCouplingError(LeafSystem):
    """Inputs ``reference`` (3n: the joints asked), ``measured_state`` (2n) and, optional,
    ``push_ratio`` (1), ``force_estimate`` (3, world frame) and ``desired_force`` (1); output
    ``error`` (1): the largest excess.  ``joint_bound_rad``: the joint error normal tracking
    stays within; ``tip`` (``q -> (3,)``, the tip's position) and ``tip_bound_m``: the tool's;
    ``direction`` (3, the force estimate's sign along it is the pressing force),
    ``force_bound_N`` and ``contact_N`` (the force both must reach for the force error to
    count).  A channel whose bound is None is not coupled."""

    def __init__(
        self,
        n: int,
        joint_bound_rad: float,
        tip=None,
        tip_bound_m: float | None = None,
        direction=None,
        force_bound_N: float | None = None,
        contact_N: float = 0.0,
    ):
        super().__init__()
        for name, b in (
            ("joint", joint_bound_rad),
            ("tip", tip_bound_m),
            ("force", force_bound_N),
        ):
            if b is not None and not b > 0:
                raise ValueError(f"PhaseCouplingError: the {name} bound must be positive")
        if (tip is None) != (tip_bound_m is None):
            raise ValueError("PhaseCouplingError: the tip needs its kinematics and its bound")
        if (direction is None) != (force_bound_N is None):
            raise ValueError("PhaseCouplingError: the force needs its direction and its bound")
        self._n = int(n)
        self._bq = float(joint_bound_rad)
        self._tip = tip
        self._bt = None if tip_bound_m is None else float(tip_bound_m)
        self._dir = None if direction is None else np.asarray(direction, float)
        self._bf = None if force_bound_N is None else float(force_bound_N)
        self._contact = float(contact_N)
        self.reference_input = self.DeclareVectorInputPort("reference", 3 * self._n)
        self.measured_state_input = self.DeclareVectorInputPort("measured_state", 2 * self._n)
        self.push_ratio_input = self.DeclareVectorInputPort("push_ratio", 1)
        self.force_estimate_input = self.DeclareVectorInputPort("force_estimate", 3)
        self.desired_force_input = self.DeclareVectorInputPort("desired_force", 1)
        self.error_output = self.DeclareVectorOutputPort("error", BasicVector(1), self._calc)

    def excesses(self, q_ref, q, force=None, desired=None, push_ratio=None) -> dict:
        """Each coupled channel's ``e / bound - 1`` (may be negative: within its bound)."""
        q_ref, q = np.asarray(q_ref, float), np.asarray(q, float)
        out = {"joint": float(np.abs(q_ref - q).max()) / self._bq - 1.0}
        if self._tip is not None:
            e = float(np.linalg.norm(self._tip(q_ref) - self._tip(q)))
            out["tip"] = e / self._bt - 1.0
        if self._bf is not None and force is not None and desired is not None:
            f_hat = float(np.asarray(force, float) @ self._dir)
            f_d = float(desired)
            if f_hat >= self._contact and f_d >= self._contact:
                out["force"] = abs(f_hat - f_d) / self._bf - 1.0
        if push_ratio is not None:
            out["push"] = float(push_ratio) - 1.0
        return out

    def _calc(self, context, output) -> None:
        n = self._n

        def read(port):
            return port.Eval(context) if port.HasValue(context) else None

        push = read(self.push_ratio_input)
        desired = read(self.desired_force_input)
        e = self.excesses(
            self.reference_input.Eval(context)[:n],
            self.measured_state_input.Eval(context)[:n],
            read(self.force_estimate_input),
            None if desired is None else desired[0],
            None if push is None else push[0],
        )
        output.SetAtIndex(0, max(0.0, max(e.values())))


class PlanClock(LeafSystem):
    """Where along the plan the online skill is: input ``phase`` (1), output ``plan_time``
    (1) = ``min(t, drawing_start_s + s tau)``: the clock until the drawing starts, then the
    plan's time of the phase (behind the clock by what the phase waited), so that the force
    layer reads its tables where the reference is and ends the drawing when the skill does."""

    def __init__(self, drawing_start_s: float, tau: float):
        super().__init__()
        self._t0 = float(drawing_start_s)
        self._tau = float(tau)
        self.phase_input = self.DeclareVectorInputPort("phase", 1)
        self.plan_time_output = self.DeclareVectorOutputPort(
            "plan_time", BasicVector(1), self._calc
        )

    def _calc(self, context, output) -> None:
        s = float(self.phase_input.Eval(context)[0])
        output.SetAtIndex(0, min(context.get_time(), self._t0 + s * self._tau))
