"""Whiteboard drawing (paper Sec. 5.1): a pen draws a LASA handwriting shape on a board.

The teacher draws the first ``demonstration.n_demos`` human recordings of
``demonstration.shape`` (a LASA shape name, or a recorded ``.npz`` demonstration), scaled to
``board.drawing_width_m`` on the board, pressing a human-like force about ``force.goal_N``
(:mod:`fmil_drake.world.teaching`).  Its success measures are the shared ones (tip path, force,
contact, clearance); it has no settings section of its own.
"""

from __future__ import annotations

import numpy as np

from ..errors import InputError
from ..paths import model_url
from .base import NoSettings, Task
from .registry import register_task


class DrawingTask(Task):
    name = "drawing"
    Config = NoSettings
    default_scenario = "default"
    tool_url = model_url("pen/pen.sdf")

    def validate(self, scenario) -> None:
        from ..io import datasets

        shape = scenario.demonstration.shape
        if shape.endswith(".npz"):
            return
        if not 1 <= scenario.demonstration.n_demos <= 7:
            raise InputError(
                "demonstration.n_demos: LASA has 7 recordings per shape; "
                f"expected 1..7, got {scenario.demonstration.n_demos}"
            )
        if shape not in datasets.shape_names():
            raise InputError(
                f"demonstration.shape: unknown LASA shape {shape!r} (known: "
                f"{', '.join(datasets.shape_names())}; or a .npz file)"
            )

    def demonstration_label(self, scenario) -> str:
        return scenario.demonstration.shape

    def teaching_path(self, scenario, recording: int):
        """LASA recording ``recording`` of the scenario's shape laid out on the board, with a
        human-like pressing force (seeded by the scenario's seed and the recording)."""
        from ..io import datasets
        from ..world.scene import board_pose
        from ..world.teaching import teaching_path

        rec = datasets.load_shape(scenario.demonstration.shape)[recording]
        rng = np.random.default_rng([scenario.seed, recording])
        X_W_board = board_pose(scenario.board.center, scenario.board_normal)
        return teaching_path(
            rec.t,
            rec.pos,
            X_W_board.GetAsMatrix4(),
            scenario.board.drawing_width_m,
            scenario.demonstration.duration_s,
            scenario.simulation.time_step,
            scenario.force.goal_N,
            scenario.force_profile,
            rng,
        )


DRAWING = register_task(DrawingTask())
