"""The task interface (fmil_drake.tasks): scenario sections, the registry, and a user's own
task that plugs in without touching the shared modules."""

from __future__ import annotations

import json
from dataclasses import dataclass

import numpy as np
import pytest

from fmil_drake.errors import InputError
from fmil_drake.io.scenario import scenario_from_dict, task_of
from fmil_drake.io.typed_yaml import to_dict
from fmil_drake.tasks import Task, get_task, register_task, task_names


def test_built_in_tasks_and_their_sections():
    assert {"drawing", "cleaning"} <= set(task_names())
    s = scenario_from_dict({"task": "cleaning", "cleaning": {"pattern": "circular"}})
    assert task_of(s).name == "cleaning" and s.task_config.pattern == "circular"
    data = to_dict(s)
    assert data["cleaning"]["pattern"] == "circular" and "task_config" not in data
    again = scenario_from_dict(data)
    assert to_dict(again) == data
    assert scenario_from_dict({}).task == "drawing"


@pytest.mark.parametrize(
    "data, message",
    [
        ({"task": "painting"}, "unknown task 'painting'"),
        ({"cleaning": {"pattern": "zigzag"}}, "add `task: cleaning`"),
        ({"task": "cleaning", "cleaning": {"pattern": "spiral"}}, "cleaning.pattern"),
        ({"task": "cleaning", "cleaning": {"sponge": 1}}, "unknown key 'sponge'"),
        ({"task": "cleaning", "cleaning": {"stroke_spacing_m": 0.08}}, "stripes"),
        ({"task": "drawing", "drawing": {"pen": 1}}, "unknown key 'pen'"),
        ({"demonstration": {"shape": "Nope"}}, "unknown LASA shape"),
    ],
)
def test_task_settings_are_strict(data, message):
    with pytest.raises(InputError, match=message):
        scenario_from_dict(data)


def test_a_task_name_may_not_shadow_a_scenario_section():
    class Board(Task):
        name = "board"

    with pytest.raises(ValueError, match="scenario section"):
        register_task(Board())


# ---------------------------------------------------------------- a user's own task
@dataclass
class LineConfig:
    #: Length of the stroke (m) along the surface's in-plane x.
    length_m: float = 0.12


class LineTask(Task):
    """A straight pressed stroke across the board, with its own success measure: how far the
    tool strayed sideways from the line while pressing.  Written as a user would, against
    fmil_drake.tasks only."""

    name = "straight_line"
    Config = LineConfig

    def teaching_path(self, scenario, recording):
        from fmil_drake.world.scene import board_pose
        from fmil_drake.world.teaching import teaching_path

        cfg = self.settings(scenario)
        u = np.linspace(0.0, 1.0, 200)
        pos = np.column_stack([cfg.length_m * (u - 0.5), np.zeros_like(u)])
        X = board_pose(scenario.board.center, scenario.board_normal).GetAsMatrix4()
        return teaching_path(
            u,
            pos,
            X,
            cfg.length_m,
            scenario.demonstration.duration_s,
            scenario.simulation.time_step,
            scenario.force.goal_N,
            scenario.force_profile,
            np.random.default_rng(recording),
        )

    def measures(self, run):
        from fmil_drake.world.scene import board_pose

        y_axis = (
            board_pose(run.scenario.board.center, run.scenario.board_normal)
            .rotation()
            .matrix()[:, 1]
        )
        side = np.abs((run.tip - np.asarray(run.scenario.board.center)) @ y_axis)
        pressing = run.active & run.in_contact
        return {"line_sideways_max_m": float(side[pressing].max())}

    def failures(self, run, measures):
        if measures["line_sideways_max_m"] > 0.003:
            return [
                {
                    "check": "line",
                    "value": measures["line_sideways_max_m"],
                    "limit": 0.003,
                    "detail": "the stroke strayed from the line",
                }
            ]
        return []


def test_a_user_task_plugs_in_end_to_end(tmp_path):
    """Registered from a test, with its own section, teacher and measure: the shared
    pipeline demonstrates, learns, reproduces and judges it (short settings)."""
    from fmil_drake.run.pipeline import run

    register_task(LineTask())
    assert get_task("straight_line").name == "straight_line"
    s = scenario_from_dict(
        {
            "task": "straight_line",
            "straight_line": {"length_m": 0.10},
            "demonstration": {"n_demos": 1, "duration_s": 6.0},
            "sensing": {"profile": "ideal"},
            "control": {"period_s": 0.002},
        }
    )
    metrics = run(s, tmp_path / "run")
    assert metrics["task"] == "straight_line"
    assert metrics["line_sideways_max_m"] < 0.003
    assert metrics["status"] == "ok", metrics["failures"]
    saved = json.loads((tmp_path / "run" / "metrics.json").read_text())
    assert "line_sideways_max_m" in saved
    assert json.loads((tmp_path / "run" / "run.json").read_text())["scenario"][
        "straight_line"
    ] == {"length_m": 0.10}
