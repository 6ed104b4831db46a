"""Perception as the loop would receive it: the obstacle set, an abstract value on a port.

A real robot learns of a new obstacle from its perception (a camera, a depth sensor), not
from the simulator.  :class:`ScriptedObstacleSource` plays that part from the scenario's
``events:``: its ``obstacles`` output is an :class:`ObstacleSet`, the obstacles known before
the run plus those the events say appeared by now, and a version that counts the reports,
so that a reader (the online skill's re-planning) can tell a new report from the last.
"""

from __future__ import annotations

from dataclasses import dataclass

from pydrake.common.value import AbstractValue
from pydrake.systems.framework import LeafSystem


@dataclass(frozen=True)
class ObstacleSet:
    """What perception reports: the obstacles (scenario ``ObstacleConfig`` entries) and the
    number of reports so far (0: only those known before the run)."""

    obstacles: tuple = ()
    version: int = 0


class ScriptedObstacleSource(LeafSystem):
    """``known`` obstacles, and ``appearing`` [(at_s, obstacle)] added from their times."""

    def __init__(self, known, appearing):
        super().__init__()
        self._known = tuple(known)
        self._appearing = sorted(((float(t), o) for t, o in appearing), key=lambda e: e[0])
        self.obstacles_output = self.DeclareAbstractOutputPort(
            "obstacles",
            lambda: AbstractValue.Make(ObstacleSet(self._known, 0)),
            self._calc,
        )

    def at(self, t: float) -> ObstacleSet:
        """The report at time ``t``."""
        seen = [o for at, o in self._appearing if at <= t + 1e-12]
        return ObstacleSet(self._known + tuple(seen), len(seen))

    def _calc(self, context, output) -> None:
        output.set_value(self.at(context.get_time()))
