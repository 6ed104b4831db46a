"""An obstacle that appears while the skill runs (``obstacle_appears``): perception reports it
on the loop's input port, the online skill re-plans the remainder around it by enhancement
nodes, and the arm keeps its clearance; with the online response off the same run fails."""

import copy
from pathlib import Path

import numpy as np
import pytest

from fmil_drake.errors import InputError
from fmil_drake.io.scenario import load_scenario, scenario_from_dict

SCENARIO = Path(__file__).parent / "scenarios" / "obstacle_appears.yaml"


def test_a_malformed_appearing_obstacle_is_refused():
    """An appearing obstacle is checked as a scenario obstacle is (would catch one accepted
    without a radius, to fail later in the loop)."""
    entry = {"at_s": 1.0, "obstacle_appears": {"center": [0.4, 0.1, 0.5]}}
    with pytest.raises(InputError, match=r"events\[0\]\.obstacle_appears"):
        scenario_from_dict({"events": [entry]})


def test_the_latency_check_judges_the_planner_s_compute_not_the_machine_s_load():
    """The verdict's ``replan_latency`` holds the re-planning's CPU time to the budget the
    simulation switched after; a long wall time alone (a loaded machine) is reported, not
    failed (would catch the check reading the wall time, or passing a planner too slow)."""
    from fmil_drake.run.evaluation import replan_latency_failures

    m = {"kind": "obstacle_appears", "at_s": 13.5, "replan_switch_s": 13.6}
    loaded = dict(m, response_latency_s=0.25, replan_cpu_s=0.04)
    slow = dict(m, response_latency_s=0.25, replan_cpu_s=0.12)
    assert replan_latency_failures([loaded], 0.1) == []
    (failure,) = replan_latency_failures([loaded, slow], 0.1)
    assert failure["check"] == "replan_latency" and "CPU time" in failure["detail"]
    assert replan_latency_failures([slow], None) == []


def test_the_perception_source_reports_from_the_event_on():
    """The scripted source's report: the known obstacles, the appearing one from its time on
    and a version that counts the reports (would catch a report early, or one the re-planning
    could not tell from the last)."""
    from fmil_drake.systems.perception import ScriptedObstacleSource

    source = ScriptedObstacleSource(["known"], [(2.0, "new")])
    assert source.at(1.999).obstacles == ("known",) and source.at(1.999).version == 0
    assert source.at(2.0).obstacles == ("known", "new") and source.at(2.0).version == 1


def test_the_remainder_refined_online_is_what_the_skill_then_steps():
    """A minimum-jerk reach stepped online to 30 % of its phase, a sphere beside the rest of
    its path: the remainder's detour (enhancement nodes, the tip as a point) is written into
    the forcing table from the state's next sample on, and the skill stepped from the same
    state with it follows the refined remainder to round-off and clears the sphere (would
    catch a table on another grid or phase than the stepping's, or one that changes what was
    already run)."""
    from fmil_drake.learning.detour import DetourConfig, PointClearance
    from fmil_drake.learning.obstacles import Sphere, SteeringConfig
    from fmil_drake.learning.online import OnlineSkill, OnlineState, refine_remainder
    from fmil_drake.learning.phase import CanonicalSystem
    from fmil_drake.learning.skill._config import SkillConfig

    N, tau, h, a, b = 2001, 2.0, 1e-3, 60.0, 15.0
    s = np.linspace(0.0, 1.0, N)
    goal = np.array([0.3, 0.0, 0.0])
    y = np.outer(10 * s**3 - 15 * s**4 + 6 * s**5, goal)
    yd = np.outer(30 * s**2 - 60 * s**3 + 30 * s**4, goal) / tau
    ydd = np.outer(60 * s - 180 * s**2 + 120 * s**3, goal) / tau**2
    f = tau**2 * ydd - a * (b * (goal - y) - tau * yd)
    skill = OnlineSkill(np.c_[f, np.zeros(N)], tau, [a] * 4, [b] * 4, goal_gain=0.0)
    g = np.r_[goal, 0.0]
    state = OnlineState(0.0, g, g.copy(), np.zeros(4), np.zeros(4))
    for _ in range(600):
        state = skill.step(state, h)
    ball = Sphere(np.array([0.2, 0.02, 0.0]), 0.015)
    res = refine_remainder(
        skill,
        state,
        PointClearance([ball]),
        0.03,
        [ball],
        np.array([0.0, 0.0, 1.0]),
        CanonicalSystem(),
        DetourConfig(),
        SkillConfig().avoidance,
        SteeringConfig(),
    )
    assert res.forcing is not None and res.nodes >= 1 and res.met and res.first == 600
    assert np.array_equal(res.forcing[: res.first], skill.forcing[: res.first])
    new, stepped, path = skill.with_forcing(res.forcing), state, []
    for _ in range(N - 1 - 600):
        stepped = new.step(stepped, h)
        path.append(stepped.y[:3])
    path = np.array(path)
    assert np.abs(path - res.refined[1:]).max() < 1e-9
    assert (np.linalg.norm(path - ball.center, axis=1) - ball.radius).min() >= 0.03 - 1e-3
    unrefined = np.linalg.norm(res.unrefined - ball.center, axis=1) - ball.radius
    assert unrefined.min() < 0.01  # the sphere was in the way


@pytest.fixture(scope="module")
def runs():
    """The scenario with a short approach (1 s over a known surface, ideal sensing at the
    e-series' 2 ms, no identification), the obstacle appearing 2.5 s into the drawing, 5 s
    before the pen passes it: one skill, reproduced online and with the online response off."""
    from fmil_drake.run import pipeline

    s = load_scenario(SCENARIO)
    s.sensing.profile = "ideal"
    s.control.period_s = 0.002
    s.force_layer.standoff_m = 0.005
    s.force_layer.search_speed = 0.005
    s.reproduction.approach_s = 1.0
    s.reproduction.retreat_s = 0.2
    s.events[0].at_s = 3.5
    # The test checks the response, not this machine's speed: the switch waits 0.3 s
    # (deterministic), and the measured re-planning is held to that.
    s.reproduction.replan_latency_s = 0.3
    skill, _ = pipeline.learn(s, pipeline.demonstrate(s))
    online = pipeline.reproduce(s, skill)
    off = copy.deepcopy(s)
    off.reproduction.online = False
    return s, online, pipeline.reproduce(off, skill)


@pytest.mark.slow(reason="a 10 s demonstration and two 11 s reproductions: 1-3 min")
def test_the_whole_arm_avoids_an_obstacle_that_appears(runs):
    """Online the run is ok: the remainder was re-planned (nodes, a switch after the
    budget), the tip path bends away from the unrefined one only after the report, and the
    whole arm keeps d_min from the report on.  Off, the same run fails its verdict on the
    clearance or a contact (would catch a re-planning that never reaches the joints, or a
    scene where the obstacle does not matter)."""
    s, online, off = runs
    m = online.metrics
    assert m["status"] == "ok", m["failures"]
    (event,) = m["events"]
    assert event["kind"] == "obstacle_appears"
    assert event["response_latency_s"] is not None and event["replan_nodes"] >= 1
    assert event["replan_switch_s"] == pytest.approx(
        s.events[0].at_s + s.reproduction.replan_latency_s,
        abs=2 * online.diagram.plan.control_period_s,
    )
    assert event["min_obstacle_distance_after_m"] >= s.d_min_m
    # Before the switch the online path is the offline one; after it, it bends away.
    k = min(len(online.path), len(off.path))
    before = online.logs.t[:k] < event["replan_switch_s"]
    bend = np.linalg.norm(online.path[:k] - off.path[:k], axis=1)
    assert bend[before].max() < 1e-3 and bend.max() > 0.01
    checks = {f["check"] for f in off.metrics["failures"]}
    assert off.metrics["status"] == "failed" and checks & {"d_min", "unintended_contact"}
    assert off.metrics["events"][0]["response_latency_s"] is None
