"""Scripted pushes on the robot's links: what a person's hand does to the plant.

:class:`PushSource` outputs the ``ExternallyAppliedSpatialForce`` list that a
``MultibodyPlant`` takes on its ``applied_spatial_force`` input: each push a constant force
(world frame) at a point of a body, from its start for its duration.  It feeds the plant only;
the robot learns of a push as a real one does, through its joints (the observer's residual).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.multibody.math import SpatialForce
from pydrake.multibody.plant import ExternallyAppliedSpatialForce
from pydrake.systems.framework import LeafSystem


@dataclass(frozen=True)
class Push:
    """A force ``force_N`` (3, world frame) on ``body`` (a plant BodyIndex) at ``point_m`` (3,
    the body's frame) from ``start_s`` for ``duration_s``."""

    body: object
    force_N: tuple
    start_s: float
    duration_s: float
    point_m: tuple = (0.0, 0.0, 0.0)


class PushSource(LeafSystem):
    """Output ``spatial_forces``: the pushes acting at the context's time (an empty list
    between them).  The forces are built once; per step only the active ones are picked."""

    def __init__(self, pushes: list[Push]):
        super().__init__()
        self._pushes = list(pushes)
        self._forces = []
        for p in self._pushes:
            f = ExternallyAppliedSpatialForce()
            f.body_index = p.body
            f.p_BoBq_B = np.asarray(p.point_m, float)
            f.F_Bq_W = SpatialForce(np.zeros(3), np.asarray(p.force_N, float))
            self._forces.append(f)
        self._windows = np.array(
            [[p.start_s, p.start_s + p.duration_s] for p in self._pushes], float
        ).reshape(-1, 2)
        self.spatial_force_output = self.DeclareAbstractOutputPort(
            "spatial_forces",
            lambda: AbstractValue.Make([ExternallyAppliedSpatialForce()]),
            self._calc,
        )

    def _calc(self, context, output):
        t = context.get_time()
        on = (self._windows[:, 0] <= t) & (t < self._windows[:, 1])
        output.set_value([f for f, a in zip(self._forces, on) if a])

    def active(self, t: np.ndarray) -> np.ndarray:
        """Whether any push acts at times ``t``."""
        t = np.asarray(t, float)[:, None]
        return ((self._windows[:, 0] <= t) & (t < self._windows[:, 1])).any(axis=1)
