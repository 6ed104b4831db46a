"""Rhythmic generator: a periodic DMP as a Drake source whose amplitude, frequency and centre
can change while it runs (continuous wiping, issue 15; :mod:`fmil_drake.learning.rhythmic`).

Inputs (all optional: unconnected, the learned value is used), read at each update:

* ``frequency_scale`` (1): the frequency relative to the learned one;
* ``amplitude`` (1): the cycle's size relative to the learned one;
* ``centre`` (n): where the cycle is centred (world frame).

Output ``desired`` (3n): position, velocity and acceleration, a state output (held between
updates).  All state (phase, position, scaled velocity and the output) is in the Context.
"""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import LeafSystem

from ..learning.rhythmic import RhythmicDMP, RhythmicState


class RhythmicGenerator(LeafSystem):
    def __init__(self, dmp: RhythmicDMP, period_s: float):
        super().__init__()
        self._dmp = dmp
        self._dt = float(period_s)
        n = dmp.n_dims
        self._n = n
        s = dmp.start_state()
        self.frequency_input = self.DeclareVectorInputPort("frequency_scale", 1)
        self.amplitude_input = self.DeclareVectorInputPort("amplitude", 1)
        self.centre_input = self.DeclareVectorInputPort("centre", n)
        # [phase, y (n), z (n)] and the output [y, y', y''] (3n).
        self._state = self.DeclareDiscreteState(np.concatenate([[s.phase], s.y, s.z]))
        y0_dot = dmp.omega * s.z
        self._out = self.DeclareDiscreteState(np.concatenate([s.y, y0_dot, np.zeros(n)]))
        self.desired_output = self.DeclareStateOutputPort("desired", self._out)
        self.DeclarePeriodicDiscreteUpdateEvent(self._dt, 0.0, self._update)

    def _input(self, port, context, default):
        return port.Eval(context) if port.HasValue(context) else default

    def _update(self, context, discrete_state) -> None:
        n = self._n
        x = context.get_discrete_state(self._state).get_value()
        scale = float(self._input(self.frequency_input, context, [1.0])[0])
        amp = float(self._input(self.amplitude_input, context, [1.0])[0])
        centre = self._input(self.centre_input, context, self._dmp.centre)
        s = RhythmicState(float(x[0]), x[1 : 1 + n], x[1 + n :])
        s, yd, ydd = self._dmp.step(s, self._dt, self._dmp.omega * scale, amp, centre)
        discrete_state.set_value(self._state, np.concatenate([[s.phase], s.y, s.z]))
        discrete_state.set_value(self._out, np.concatenate([s.y, yd, ydd]))
