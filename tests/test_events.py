"""Events while the skill runs (``events:``; fmil_drake.io.events): strict, and a push acts
through the plant.  The push's reach into the loop: test_loop_isolation.py."""

import numpy as np
import pytest

from fmil_drake.errors import InputError
from fmil_drake.io.scenario import default_scenario, scenario_from_dict


def _events(*entries):
    return {"events": list(entries)}


@pytest.mark.parametrize(
    "entry, says",
    [
        ({"at_s": 1.0, "push": {"link": "elbow", "force_N": [0, 0, 1]}}, "events[0].push.link"),
        ({"at_s": 1.0, "push": {"force_N": [0, 1]}}, "events[0].push.force_N"),
        ({"at_s": 1.0, "push": {"force_N": [0, 0, 500]}}, "events[0].push.force_N"),
        ({"at_s": 1.0, "push": {"force_N": [0, 0, 5], "duration_s": 0}}, "push.duration_s"),
        ({"at_s": -1.0, "push": {"force_N": [0, 0, 5]}}, "events[0].at_s"),
        ({"at_s": 1.0}, "expected exactly one"),
        ({"at_s": 1.0, "goal_moves": {"shift_m": [0, 0.02]}}, "events[0].goal_moves.shift_m"),
        (
            {"at_s": 1.0, "obstacle_moves": {"index": 0, "center": [0.4, 0.1, 0.5]}},
            "events[0].obstacle_moves",
        ),
        (
            {"at_s": 1.0, "push": {"force_N": [0, 0, 5]}, "surface_moves": {"offset_m": 0.01}},
            "expected exactly one",
        ),
    ],
)
def test_events_are_checked(entry, says):
    """A malformed event, or one the skill could not react to (no online re-planning), is
    refused naming the field, never run as if it were handled."""
    with pytest.raises(InputError, match=says.replace("[", r"\[").replace("]", r"\]")):
        scenario_from_dict(_events(entry))


def test_a_push_is_seen_by_the_observer_only_through_the_joints(tmp_path):
    """A 20 N push on the forearm for 0.3 s: the plant moves and the observer's external
    torque estimate steps when the push starts and steps back when it ends (would catch a
    push that never reaches the plant).  The run reports it under ``events``."""
    from fmil_drake.diagrams.plan import plan_reproduction
    from fmil_drake.diagrams.reproduction import (
        build_reproduction,
        reproduction_station,
        simulate_reproduction,
    )
    from fmil_drake.run import pipeline

    s = default_scenario()
    s.sensing.profile = "ideal"
    s.obstacles = []
    s.demonstration.n_demos = 1
    s.demonstration.duration_s = 2.0
    s.force_layer.standoff_m = 0.005
    s.force_layer.search_speed = 0.005
    s.reproduction.approach_s = 1.0
    s.reproduction.retreat_s = 0.2
    # (the observer's view alone: the phase waiting on the push is test_phase_coupling_*'s)
    s.reproduction.phase_coupling = False
    s.events = scenario_from_dict(
        _events(
            {
                "at_s": 2.0,
                "push": {"link": "forearm_link", "force_N": [0, 0, -20], "duration_s": 0.3},
            }
        )
    ).events
    skill, _ = pipeline.learn(s, pipeline.demonstrate(s))
    plan = plan_reproduction(s, skill)
    logs = simulate_reproduction(build_reproduction(reproduction_station(s, plan), plan))
    t, tau = logs.t, logs.data["tau_ext_estimate"]
    before = tau[(t > 1.6) & (t < 2.0)].mean(axis=0)
    during = tau[(t > 2.1) & (t < 2.3)].mean(axis=0)
    after = tau[(t > 2.5) & (t < 2.9)].mean(axis=0)
    # 20 N at the forearm's centre of mass, ~0.2-0.6 m from the shoulder and elbow axes: the
    # estimate steps when the push starts and steps back when it ends (the pen's own contact
    # torque drifts along the path, so after and before need not agree).
    assert np.linalg.norm(during - before) > 3.0, (before, during)
    assert np.linalg.norm(during - after) > 3.0, (during, after)


def test_the_push_detector_tells_a_push_from_a_tip_force():
    """The observer's residual ``tau - J_v^T F`` is zero for any tip force and not for a
    force on the forearm (would catch a residual of the wrong Jacobian); the gate gives the
    layer the desired force while a push lasts and the estimate otherwise."""
    from pydrake.multibody.tree import JacobianWrtVariable

    from fmil_drake.systems.push_detector import EstimateGate, PushDetector
    from fmil_drake.world.scene import make_plant_model
    from fmil_drake.world.trajectory import ChainKinematics

    s = default_scenario()
    model = make_plant_model(s.cell())
    kin = ChainKinematics.from_plant(model, model.GetFrameByName("tool_tip"))
    q = np.asarray(s.robot.q0, float)
    detector = PushDetector(6, lambda q_: kin.jacobian(q_[None])[0][3:6], 0.1)
    J_tip = kin.jacobian(q[None])[0][3:6]
    F = np.array([3.0, -2.0, 10.0])
    assert np.abs(detector.residual(q, J_tip.T @ F, F)).max() < 1e-9
    ctx = model.CreateDefaultContext()
    model.SetPositions(ctx, q)
    forearm = model.GetBodyByName("forearm_link").body_frame()
    J_arm = model.CalcJacobianTranslationalVelocity(
        ctx, JacobianWrtVariable.kV, forearm, np.zeros(3), model.world_frame(), model.world_frame()
    )
    tau = J_arm.T @ np.array([0.0, 0.0, -20.0])
    F_fit = np.linalg.lstsq(J_tip.T, tau, rcond=None)[0]  # the observer's fit
    assert np.abs(detector.residual(q, tau, F_fit)).max() > 1.0

    gate = EstimateGate(0.002, release_s=0.1, max_hold_s=1.0, direction=[-1.0, 0, 0])
    gc = gate.CreateDefaultContext()
    gate.force_input.FixValue(gc, [-7.0, 0.5, 0.0])
    gate.desired_force_input.FixValue(gc, [10.0])
    gate.push_ratio_input.FixValue(gc, [0.5])
    assert list(gate.force_output.Eval(gc)) == [-7.0, 0.5, 0.0]
    gate.push_ratio_input.FixValue(gc, [3.0])
    np.testing.assert_allclose(gate.force_output.Eval(gc), [-10.0, 0.0, 0.0])


@pytest.mark.slow(reason="a plugging demonstration and reproduction: 25 s of CPU")
def test_the_plug_goes_into_a_socket_moved_during_the_approach(tmp_path):
    """The socket moves 2 cm along the panel 1.5 s into the approach (perception tells the
    online skill at the event; the real socket stands there): the plug goes home in the
    moved socket.  Would catch a told goal the skill does not follow (the plug meets the
    panel 2 cm off: insertion_depth) or a real socket that does not move with the event (the
    measures read at the moved socket); a shift off the panel's plane is refused."""
    from fmil_drake.io.scenario import load_scenario
    from fmil_drake.io.typed_yaml import to_dict
    from fmil_drake.run.pipeline import run
    from fmil_drake.tasks.plugging import told_socket

    d = to_dict(load_scenario("plugging"))
    d["demonstration"].update(n_demos=1, duration_s=6.0)
    d["sensing"] = {"profile": "ideal"}
    d["control"] = {"period_s": 0.002}
    d["obstacles"] = []
    with pytest.raises(InputError, match=r"events\[0\]\.goal_moves\.shift_m"):
        scenario_from_dict(
            {**d, **_events({"at_s": 1.5, "goal_moves": {"shift_m": [0.02, 0, 0]}})}
        )
    s = scenario_from_dict(
        {**d, **_events({"at_s": 1.5, "goal_moves": {"shift_m": [0, 0.02, 0]}})}
    )
    m = run(s, tmp_path / "run")
    assert m["status"] == "ok", m["failures"]
    assert m["insertion_depth_fraction"] >= 0.95
    assert m["events"][0]["kind"] == "goal_moves"
    # The plug sits in the moved socket, 2 cm from the one first told.
    tip = np.load(tmp_path / "run" / "reproduction_log.npz")["tip"][-1]
    mouth = told_socket(s)[0]
    assert np.linalg.norm((tip - mouth)[1:] - [0.02, 0.0]) < 0.002


def test_phase_coupling_waits_on_the_tool_held_back_the_force_and_a_push():
    """Each channel counts only past its bound: the joints, the tip (from the measured
    joints), the force estimate (only while both it and the desired force read contact) and
    a detected push; within all bounds the phase runs at full rate (would catch a channel
    compared without its bound, or a touch-down from zero taken for the tool held back)."""
    from fmil_drake.systems.phase_coupling import PhaseCouplingError, PlanClock

    n = 6
    c = PhaseCouplingError(
        n,
        0.01,
        tip=lambda q: np.array([q[0], q[1], 0.0]),  # a stand-in kinematics
        tip_bound_m=0.005,
        direction=[-1.0, 0.0, 0.0],
        force_bound_N=3.0,
        contact_N=0.5,
    )
    ctx = c.CreateDefaultContext()
    q = np.zeros(n)
    c.reference_input.FixValue(ctx, np.zeros(3 * n))

    def error(q_meas, force=(-10.0, 0, 0), desired=10.0, push=None):
        c.measured_state_input.FixValue(ctx, np.concatenate([q_meas, np.zeros(n)]))
        c.force_estimate_input.FixValue(ctx, np.asarray(force, float))
        c.desired_force_input.FixValue(ctx, [desired])
        if push is not None:
            c.push_ratio_input.FixValue(ctx, [push])
        return float(c.error_output.Eval(ctx)[0])

    assert error(q) == 0.0
    assert error(q, force=(-12.9, 0, 0)) == 0.0  # within 3 N
    assert error(q, force=(-16.0, 0, 0)) == pytest.approx(1.0)  # 6 N: twice the bound
    assert error(q, force=(-0.1, 0, 0), desired=8.0) == 0.0  # not touching yet
    dq = np.zeros(n)
    dq[2] = 0.02  # a joint 2x its bound, the tip unmoved
    assert error(dq) == pytest.approx(1.0)
    dq = np.zeros(n)
    dq[0] = 0.0075  # the tip 1.5x its bound (the joint 0.75x)
    assert error(dq) == pytest.approx(0.5)
    assert error(q, push=3.0) == pytest.approx(2.0)
    # The layer's tables are read at the plan's time of the phase: the clock until the
    # drawing starts, then behind it by what the phase waited.
    clock = PlanClock(drawing_start_s=2.0, tau=10.0)
    cc = clock.CreateDefaultContext()
    for t, s, want in [(1.0, 0.0, 1.0), (3.0, 0.1, 3.0), (5.0, 0.2, 4.0)]:
        cc.SetTime(t)
        clock.phase_input.FixValue(cc, [s])
        assert float(clock.plan_time_output.Eval(cc)[0]) == pytest.approx(want)
