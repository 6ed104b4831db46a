"""The verdict (fmil_drake.run.verdict): each check trips on a run that breaks it and passes on one
that does not.  Synthetic, time-aligned series here; the system tests in test_reproduction.py
and test_run_folder.py check the verdict of real runs."""

import numpy as np
import pytest

from fmil_drake.io.demonstrations import Demonstration
from fmil_drake.io.settings import ChecksConfig
from fmil_drake.run.verdict import demonstration_failures, reproduction_failures
from fmil_drake.world.scene_checks import ContactEvent

T = 2001
EFFORT = np.array([150.0, 150.0, 150.0, 28.0, 28.0, 28.0])


def good_run():
    t = np.arange(T) * 1e-3
    drawing = (t >= 0.2) & (t <= 1.8)
    m = {
        "contact_fraction": 1.0,
        "force_tracking_rmse_N": 0.2,
        "joint_tracking_error_max_rad": 1e-3,
        "tip_path_error_m": 1e-3,
        "tip_path_in_plane_error_m": 1e-3,
        "min_obstacle_distance_m": 0.08,
    }
    series = {
        "t": t,
        "drawing": drawing,
        "in_contact": np.ones(T, bool),
        "force_error": np.full(T, 0.2),
        "torque": np.full((T, 6), 5.0),
        "effort": EFFORT,
        "joint_error": np.full((T, 6), 1e-3),
        "tip_error": np.full(T, 1e-3),
        "obstacle_t": t[::10],
        "obstacle_distance": np.full(len(t[::10]), 0.08),
    }
    return m, series


def verdict(m, series, events=(), goal=10.0):
    return reproduction_failures(m, series, list(events), ChecksConfig(), 0.06, goal)


def checks(failures):
    return [f["check"] for f in failures]


def test_a_good_run_passes():
    assert verdict(*good_run()) == []


def test_contact_lost_trips_below_95_percent_and_says_when():
    m, s = good_run()
    s["in_contact"][1000:1200] = False
    m["contact_fraction"] = float(s["in_contact"][s["drawing"]].mean())  # 0.875
    (f,) = verdict(m, s)
    assert f["check"] == "contact_lost" and f["limit"] == 0.95
    assert f["t_s"] == pytest.approx(1.0)
    m["contact_fraction"] = 0.96
    assert verdict(m, s) == []


@pytest.mark.parametrize("goal, limit", [(5.0, 1.0), (10.0, 1.0), (20.0, 2.0)])
def test_force_limit_is_max_of_1N_and_10_percent(goal, limit):
    m, s = good_run()
    s["force_error"][1500] = 30.0
    m["force_tracking_rmse_N"] = limit * 1.01
    (f,) = verdict(m, s, goal=goal)
    assert (f["check"], f["limit"]) == ("force_tracking", limit)
    assert f["t_s"] == pytest.approx(1.5)  # the worst moment
    m["force_tracking_rmse_N"] = limit * 0.99
    assert verdict(m, s, goal=goal) == []


def test_force_limit_says_its_rule():
    """The failure's words give the rule the limit came from: max(floor, share of the goal),
    or the floor alone where the share is off (cleaning's checks), never "0 % of"."""
    m, s = good_run()
    m["force_tracking_rmse_N"] = 2.5
    (f,) = verdict(m, s, goal=20.0)
    assert f["detail"].endswith("(limit max(1 N, 10 % of 20 N))"), f["detail"]
    floor_only = ChecksConfig(force_rmse_fraction=0.0)
    (f,) = reproduction_failures(m, s, [], floor_only, 0.06, 20.0)
    assert (f["limit"], f["detail"].endswith("(limit 1 N)")) == (1.0, True), f["detail"]


def test_torque_at_the_limit_for_more_than_1_percent_of_steps():
    m, s = good_run()
    s["torque"][500:515, 3] = 28.0  # 15 steps of 2001: 0.75 %
    assert verdict(m, s) == []
    s["torque"][500:530, 3] = -28.0  # 30 steps: 1.5 %
    (f,) = verdict(m, s)
    assert f["check"] == "torque_saturation" and f["t_s"] == pytest.approx(0.5)


def test_joint_and_tip_tracking_limits():
    m, s = good_run()
    m["joint_tracking_error_max_rad"] = 0.02
    s["joint_error"][1700, 2] = 0.02
    m["tip_path_error_m"] = m["tip_path_in_plane_error_m"] = 0.006
    s["tip_error"][900] = 0.05
    fs = verdict(m, s)
    assert checks(fs) == ["joint_tracking", "tip_path"]
    assert fs[0]["t_s"] == pytest.approx(1.7) and fs[1]["t_s"] == pytest.approx(0.9)


def test_d_min_violation_spans_its_time():
    m, s = good_run()
    s["obstacle_distance"][50:80] = 0.03
    m["min_obstacle_distance_m"] = 0.03
    (f,) = verdict(m, s)
    assert f["check"] == "d_min" and f["value"] == 0.03 and f["limit"] == 0.06
    assert (f["t_s"], f["t_end_s"]) == pytest.approx((0.5, 0.79))


def test_unintended_contact_is_a_failure_with_bodies_and_span():
    m, s = good_run()
    e = ContactEvent("ur5 forearm_link", "obstacles[0]", 0.4, 0.6, 0.01, 250.0)
    (f,) = verdict(m, s, [e])
    assert f["check"] == "unintended_contact" and f["value"] == 250.0
    assert "ur5 forearm_link touched obstacles[0]" in f["detail"]
    assert (f["t_s"], f["t_end_s"]) == (0.4, 0.6)


def demo(**changes):
    t = np.arange(T) * 1e-3
    force = np.where((t > 0.2) & (t < 1.8), 10.0, 0.0)
    fields = dict(
        shape="GShape",
        recording=0,
        t=t,
        q=np.zeros((T, 6)),
        v=np.zeros((T, 6)),
        tau_applied=np.full((T, 6), 3.0),
        tip_position=np.zeros((T, 3)),
        tip_axis=np.tile([0.0, 0.0, 1.0], (T, 1)),
        tau_ext_estimate=np.zeros((T, 6)),
        force_estimate=np.zeros((T, 3)),
        force_filtered=np.zeros((T, 3)),
        pressing_force=force + 0.05,
        force_command=force,
        true_force=np.zeros((T, 3)),
        true_pressing_force=force,
        in_contact=force > 0,
        board_center=np.zeros(3),
        board_normal=np.array([-1.0, 0.0, 0.0]),
    )
    fields.update(changes)
    return Demonstration(**fields)


def test_a_good_demonstration_passes():
    assert demonstration_failures(demo(), [], EFFORT, ChecksConfig(), 0) == []


def test_demonstration_checks_trip():
    d = demo()
    bad_estimate = demo(pressing_force=d.true_pressing_force + 1.5 * d.in_contact)
    (f,) = demonstration_failures(bad_estimate, [], EFFORT, ChecksConfig(), 1)
    assert f["check"] == "estimate_error" and f["value"] == pytest.approx(1.5)
    assert f["demonstration"] == 2 and f["detail"].startswith("demonstration 2")
    lost = d.in_contact.copy()
    lost[900:1100] = False
    (f,) = demonstration_failures(demo(in_contact=lost), [], EFFORT, ChecksConfig(), 0)
    assert f["check"] == "contact_lost" and f["t_s"] == pytest.approx(0.9)
    tau = d.tau_applied.copy()
    tau[:100, 0] = 150.0
    (f,) = demonstration_failures(demo(tau_applied=tau), [], EFFORT, ChecksConfig(), 0)
    assert f["check"] == "torque_saturation"
    e = ContactEvent("pen holder", "obstacles[0]", 1.0, 1.2, 0.02, 2633.0)
    (f,) = demonstration_failures(d, [e], EFFORT, ChecksConfig(), 0)
    assert f["check"] == "unintended_contact" and "contaminated" in f["detail"]
