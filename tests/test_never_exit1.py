"""``fmil-drake run`` never exits 1 on a valid scenario file (issue 24, item 5).

Every failure a scenario can cause is refused before simulating (exit 2, one line naming the
field) or judged by the verdict (exit 3); exit 1 is a bug.  The grid writes odd but valid
scenarios a user might write (only the task, the surface, the force and the shape named, or
one unusual setting) and runs each through the command line's ``main()``.

The grid's scenarios stop after the pre-flight checks (the stages that simulate are replaced
by a stub returning an ok verdict): what they catch is an exception escaping the loading, the
posture search or the pre-flight on an odd scenario, and a refusal that names the wrong field
or suggests what cannot help.  What only a simulation reaches (the identification's press test
on a surface it cannot press) is tested on its own, shortened.
"""

from __future__ import annotations

import logging

import pytest
import yaml

from fmil_drake.app.cli import main

WALL = {"center": [0.45, 0.10, 0.45], "normal": [-1.0, 0.0, 0.0]}
#: Short demonstrations: the pre-flight's IK along the path costs with its length.
SHORT = {"n_demos": 1, "duration_s": 3.0}


def _tilted(deg: float, center) -> dict:
    """A surface tilted ``deg`` from a table top toward the robot."""
    import math

    a = math.radians(deg)
    return {"center": center, "normal": [-math.sin(a), 0.0, math.cos(a)]}


#: (id, scenario data, allowed exit codes, words the message must hold, what it catches).
CASES = [
    (
        "tilted_10",
        {
            "demonstration": {"shape": "Sshape", **SHORT},
            "board": _tilted(10.0, [0.45, 0.0, 0.1]),
            "force": {"goal_N": 10.0},
        },
        {2},
        ["board.center", "upper_arm_link", "robot.q0 cannot help"],
        "a low table tilted 10 deg: the upper arm cuts it along the path in every posture; the "
        "refusal says the surface is out of reach and that robot.q0 cannot help (it suggested "
        "robot.q0)",
    ),
    (
        "table_near_base",
        {
            "demonstration": {"shape": "Angle", **SHORT},
            "board": {"center": [0.25, 0.0, 0.05], "normal": [0, 0, 1]},
            "force": {"goal_N": 10.0},
        },
        {2},
        ["board.center", "shoulder_link", "board.normal", "robot.q0 cannot help"],
        "a table so near the base that the shoulder housing cuts it in every IK branch: the "
        "surface is unreachable, the link and the board's pose named",
    ),
    (
        "too_fast",
        {
            "task": "cleaning",
            "cleaning": {"pattern": "circular"},
            "demonstration": {"n_demos": 1, "duration_s": 2.0},
            "board": {"center": [0.55, 0.10, 0.0], "normal": [0, 0, 1]},
            "force": {"goal_N": 3.0},
        },
        {2},
        ["demonstration.duration_s"],
        "circles wiped in 2 s: the torque is the motion's, so the refusal names the duration "
        "(it named force.goal_N at 3 N)",
    ),
    (
        "obstacle_over_start",
        {
            "demonstration": {"shape": "GShape", **SHORT},
            "board": WALL,
            "force": {"goal_N": 10.0},
            "obstacles": [{"center": [0.45, 0.10, 0.45], "radius": 0.3}],
        },
        {2},
        ["obstacles"],
        "a ball over the drawing: the teacher's detour leaves the arm's reach (an "
        "UnreachableError escaped: exit 1)",
    ),
    (
        "obstacle_at_arm",
        {
            "demonstration": {"shape": "GShape", "obstacles": "absent", **SHORT},
            "board": WALL,
            "force": {"goal_N": 10.0},
            "obstacles": [{"center": [0.2, 0.0, 0.4], "radius": 0.25}],
        },
        {2},
        ["obstacles[0]", "move it"],
        "an obstacle no posture clears: the refusal names it, not robot.q0",
    ),
    (
        "plugging_moved",
        {
            "task": "plugging",
            "demonstration": {"n_demos": 1, "duration_s": 4.0},
            "plugging": {
                "socket_offset_m": [0.05, -0.05],
                "reproduction_socket_offset_m": [-0.05, 0.05],
                "reproduction_socket_rotation_deg": 30.0,
            },
            "board": WALL,
            "force": {"goal_N": 8.0},
        },
        {0},
        [],
        "plugging with the socket moved while teaching and again for the reproduction",
    ),
    (
        "plugging_table",
        {
            "task": "plugging",
            "demonstration": {"n_demos": 1, "duration_s": 4.0},
            "board": {"center": [0.5, 0.0, 0.05], "normal": [0, 0, 1]},
            "force": {"goal_N": 8.0},
        },
        {0},
        [],
        "a socket on a table",
    ),
    (
        "seed_negative",
        {"seed": -1, "demonstration": SHORT, "board": WALL},
        {2},
        ["seed"],
        "a negative seed: numpy's ValueError escaped (exit 1)",
    ),
    (
        "drawn_in_10ms",
        {"demonstration": {"n_demos": 1, "duration_s": 0.01}, "board": WALL},
        {2},
        ["demonstration.duration_s", "too fast"],
        "a 10 ms drawing: checked every 10 ms its path was one sample, and it passed",
    ),
    (
        "drawn_in_1us",
        {"demonstration": {"n_demos": 1, "duration_s": 1e-6}, "board": WALL},
        {2},
        ["demonstration.duration_s", "too short"],
        "a drawing shorter than a plant step: refused for its length, not for a NaN torque",
    ),
    (
        "reproduced_in_10ms",
        {
            "demonstration": {"shape": "GShape", **SHORT},
            "board": WALL,
            "reproduction": {"duration_s": 0.01},
        },
        {2},
        ["reproduction.duration_s", "too fast"],
        "a reproduction 300 times faster than taught: refused after the demonstrations, naming "
        "board.center",
    ),
    (
        "rhythm_on_a_drawing",
        {
            "demonstration": {"shape": "GShape", **SHORT},
            "board": WALL,
            "skill": {"rhythm": {"enabled": True}},
        },
        {2},
        ["skill.rhythm.enabled"],
        "a loop asked of a drawing that has none: the learning's ValueError escaped after the "
        "demonstrations (exit 1)",
    ),
    (
        "settings",
        {
            "demonstration": {"shape": "GShape", **SHORT},
            "board": WALL,
            "force": {"goal_N": 3.0},
            "sensing": {"profile": "e-series"},
            "control": {"period_s": 0.004},
            "reproduction": {
                "controller": "conventional",
                "force_control": False,
                "duration_s": 5.0,
            },
        },
        {0},
        [],
        "odd settings together: e-series at 4 ms, the conventional controller, position "
        "control, a reproduction longer than the demonstration",
    ),
]


@pytest.fixture
def no_simulation(monkeypatch):
    """The stages after the pre-flight replaced: an ok verdict, nothing simulated."""
    from fmil_drake.run import pipeline

    monkeypatch.setattr(pipeline, "_run_into", lambda *a, **k: {"status": "ok", "failures": []})


@pytest.mark.parametrize("case", CASES, ids=[c[0] for c in CASES])
def test_an_odd_scenario_is_run_or_refused_naming_the_field(case, tmp_path, capsys, no_simulation):
    """No exit 1; each case's refusal names what its entry lists (see CASES: each says what
    it catches)."""
    name, data, codes, words, _ = case
    file = tmp_path / f"{name}.yaml"
    file.write_text(yaml.safe_dump(data))
    rc = main(["run", str(file), "--out", str(tmp_path / "out"), "--quiet", "--workers", "1"])
    err = capsys.readouterr().err
    assert rc in codes, err
    if rc == 2:
        assert err.count("\n") == 1 and err.startswith(f"fmil-drake: error: {file}: "), err
        if "board.center" in words and "robot.q0 cannot help" in words:
            assert "robot.q0 chooses" not in err, err
    for w in words:
        assert w in err, (w, err)


def test_a_press_test_that_measures_no_contact_leaves_the_model_without_one(caplog):
    """The identification's press test on a surface it does not press (here held 30 mm off the
    board; a socket at a panel's centre does the same): the model is identified without a
    contact stiffness and the force layer keeps its prior, with a warning.  It raised a
    RuntimeError (exit 1) for the plugging task under e-series."""
    from fmil_drake.io.scenario import scenario_from_dict
    from fmil_drake.world.identification import identify_model

    s = scenario_from_dict(
        {
            "board": WALL,
            "identification": {
                "duration_s": 0.5,
                "settle_s": 0.1,
                "work_points": 4,
                "shape_grid": 4,
                "shape_starts": 1,
                "fit_rounds": 1,
                "press_standoff_m": 0.03,
                "press_depth_m": -0.03,
                "press_duration_s": 0.3,
            },
        }
    )
    with caplog.at_level(logging.WARNING, logger="fmil_drake"):
        data = identify_model(s.identification_slice())
    assert "contact" not in data and "friction" in data
    assert "press test found no contact" in caplog.text
