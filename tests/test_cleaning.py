"""The cleaning task (paper Fig. 10): stroke patterns, coverage, and the skill wiping an
uncertain surface where position control alone fails."""
from __future__ import annotations

import numpy as np
import pytest

from fmil_drake.io.scenario import load_scenario, scenario_from_dict
from fmil_drake.tasks.cleaning import CleaningConfig, coverage, stroke_recording


@pytest.mark.parametrize("pattern", ["zigzag", "circular"])
def test_the_strokes_cover_the_region_and_vary_like_a_person(pattern):
    cfg = CleaningConfig(pattern=pattern)
    t0, p0 = stroke_recording(cfg, np.random.default_rng([0, 0]))
    t0b, p0b = stroke_recording(cfg, np.random.default_rng([0, 0]))
    t1, p1 = stroke_recording(cfg, np.random.default_rng([0, 1]))
    assert np.array_equal(p0, p0b) and np.array_equal(t0, t0b)       # seeded
    assert not np.allclose(np.diff(t0), np.diff(np.interp(np.linspace(0, 1, len(t0)),
                                                          np.linspace(0, 1, len(t1)), t1)))
    w, h = cfg.region_m
    assert np.all(np.abs(p0[:, 0]) <= 0.5 * w + 1e-9) and np.all(np.abs(p0[:, 1]) <= 0.5 * h)
    pressing = np.ones(len(p0), bool)
    frac, _, _ = coverage(cfg, np.zeros(3), np.eye(3)[:, :2],
                          np.column_stack([p0, np.zeros(len(p0))]), pressing)
    assert frac >= 0.97
    # Slower in the turns than on the straight parts.
    speed = np.linalg.norm(np.diff(p0, axis=0), axis=1) / np.diff(t0)
    assert np.percentile(speed, 10) < 0.8 * np.percentile(speed, 90)
    if pattern == "zigzag":      # the rows' spacing differs between recordings
        assert not np.allclose(np.sort(np.unique(p0[:, 1].round(4)))[:3],
                               np.sort(np.unique(p1[:, 1].round(4)))[:3])


def test_coverage_counts_the_pads_face_while_pressing():
    cfg = CleaningConfig(region_m=[0.1, 0.1], pad_diameter_m=0.05, coverage_cell_m=0.001)
    tip = np.array([[0.0, 0.0, 0.0], [0.03, 0.03, 0.0]])
    frac, _, _ = coverage(cfg, np.zeros(3), np.eye(3)[:, :2], tip, np.array([True, False]))
    assert frac == pytest.approx(np.pi * 0.025 ** 2 / 0.01, rel=0.02)


def test_the_coverage_force_follows_the_goal_unless_given():
    """A wiped cell needs half the force goal, at most 3 N, unless the scenario says: at a
    4 N goal the taught profile is under 3 N for a fifth of the wiping (a person's pressure
    varies about the goal), and a fixed 3 N failed that wipe (coverage 0.941 against 0.992
    at 2 N; docs/RESULTS.md)."""
    from fmil_drake.errors import InputError
    from fmil_drake.tasks.cleaning import CleaningTask
    task = CleaningTask()
    for goal, expected in ((4.0, 2.0), (10.0, 3.0), (25.0, 3.0)):
        s = scenario_from_dict({"task": "cleaning", "force": {"goal_N": goal}})
        assert task.coverage_force(s) == pytest.approx(expected)
    s = scenario_from_dict({"task": "cleaning", "force": {"goal_N": 4.0},
                            "cleaning": {"coverage_force_N": 3.5}})
    assert task.coverage_force(s) == 3.5
    with pytest.raises(InputError, match="cleaning.coverage_force_fraction"):
        scenario_from_dict({"task": "cleaning", "cleaning": {"coverage_force_fraction": 0.0}})


def _short(region_m=(0.16, 0.10), duration_s=24.0, **reproduction):
    """The packaged cleaning scenario on short settings: one demonstration, the ideal sensing
    at 2 ms (the task is tested here, the sensing elsewhere)."""
    s = load_scenario("cleaning")
    from fmil_drake.io.typed_yaml import to_dict
    d = to_dict(s)
    d["cleaning"]["region_m"] = list(region_m)
    d["demonstration"].update(n_demos=1, duration_s=duration_s)
    d["sensing"] = {"profile": "ideal"}
    d["control"] = {"period_s": 0.002}
    d["reproduction"].update(reproduction)
    return scenario_from_dict(d)


def test_cleaning_wipes_an_uncertain_surface(tmp_path):
    """The packaged region, one 24 s demonstration (the smaller region in 16 s tracks the
    force to 1.3 N RMS: the touch-down weighs more in a short run).  10 mm lower than assumed
    and tilted 5 deg, unknown to the skill: the region is wiped
    (coverage >= 0.95), the force within 1 N RMS and the pad in contact >= 98 %."""
    from fmil_drake.run.pipeline import run
    m = run(_short(board_offset_m=-0.01, board_tilt_deg=5.0), tmp_path / "run")
    assert m["status"] == "ok", m["failures"]
    assert m["coverage_fraction"] >= 0.95
    assert m["force_tracking_rmse_N"] <= 1.0
    assert m["contact_fraction"] >= 0.98
    assert (tmp_path / "run" / "coverage.png").is_file()


def test_position_control_alone_fails_on_the_lower_surface(tmp_path):
    """Fig. 10a: the same skill without force control wipes air over most of the region."""
    from fmil_drake.run.pipeline import run
    m = run(_short((0.10, 0.06), 10.0, board_offset_m=-0.01, force_control=False),
            tmp_path / "run")
    assert m["status"] == "failed"
    checks = {f["check"] for f in m["failures"]}
    assert "coverage" in checks
    assert m["coverage_fraction"] < 0.5


def test_continuous_wiping_in_circles_with_a_rhythm(tmp_path):
    """The circular pattern with the rhythm (skill.rhythm): the loop is learned once (the
    teacher's 20 mm circles), and the reproduction wipes 1.25 times as long as the teacher at
    the learned pace (more turns, not slower ones), in loops a quarter larger at 0.8 of the
    pace from half-way (a change while it wipes), on the packaged uncertain surface (8 mm
    lower, tilted 4 deg).  (A 12 s demonstration is too short for the force goal: the
    touch-down weighs more; at 10 mm and 5 deg the force layer's 0.004 lags the tilt under
    the loops, 1.08 N RMS: docs/RESULTS.md.)"""
    from fmil_drake.io.typed_yaml import to_dict
    from fmil_drake.run.pipeline import run
    d = to_dict(_short(board_offset_m=-0.008, board_tilt_deg=4.0))
    d["cleaning"]["pattern"] = "circular"
    d["skill"]["rhythm"] = {"enabled": True}
    d["reproduction"].update(duration_s=30.0, rhythm={"changes": [
        {"at_s": 15.0, "amplitude": 1.25, "frequency_scale": 0.8}]})
    m = run(scenario_from_dict(d), tmp_path / "run")
    assert m["status"] == "ok", m["failures"]
    assert m["coverage_fraction"] >= 0.95
    assert m["rhythm_loop_radius_m"] == pytest.approx(0.02, abs=0.002)
    period = m["rhythm_period_s"]
    assert m["rhythm_turns"] == pytest.approx(15.0 / period + 0.8 * 15.0 / period, abs=1.5)
