"""System level: the baseline static press against the simulator's contact ground truth."""

import numpy as np
import pytest

from fmil_drake.diagrams.press import press_metrics, simulate_press


@pytest.fixture(scope="module")
def press():
    from fmil_drake.io.scenario import default_scenario

    return simulate_press(default_scenario())


def test_contact_force_equals_commanded(press):
    """The set-point is placed with the press test's stiffness (what the robot measured),
    not the simulator's material: the force is right because the measurement is."""
    m = press_metrics(press)
    assert m["contact_force_error_pct"] < 2.0, m


def test_the_set_point_uses_what_the_robot_knows():
    """With the layer's prior (2e4 N/m, 2.4x softer than the pen on the board) instead of the
    press test's stiffness, the set-point goes too deep and the force is off by more than
    10 % (measured: 13 %).  It would catch a baseline that reads the simulator's stiffness:
    that one is right whatever the robot knows."""
    from fmil_drake.diagrams.press import assumed_stiffness
    from fmil_drake.io.scenario import default_scenario

    s = default_scenario()
    s.force_layer.identified_stiffness = False
    assert assumed_stiffness(s) == s.force_layer_config.nominal_stiffness_N_per_m == 2.0e4
    m = press_metrics(simulate_press(s))
    assert m["contact_force_error_pct"] > 10.0, m


def test_press_is_stable_for_five_seconds(press):
    """Over the 5 s hold: never loses contact, no chatter, force ripple tiny."""
    hold = press.t >= press.t[-1] - 5.0
    assert press.truth[hold, 5].min() == 1.0  # in contact at every step
    f = press.truth[hold, 3]
    assert f.std() < 0.01 * press.commanded_force
    # No chatter: step-to-step force changes stay small once the ramp is over.
    assert np.abs(np.diff(f)).max() < 0.01


def test_pen_does_not_penetrate_board(press):
    assert press.truth[:, 4].max() < 2e-3


def test_touches_after_the_approach(press):
    m = press_metrics(press)
    assert 0.0 < m["time_to_contact_s"] <= press.touch_time + 0.01


def test_press_verdict(press):
    """Ok as simulated; a press that did not reach the commanded force fails force_tracking."""
    import dataclasses

    from fmil_drake.io.scenario import default_scenario
    from fmil_drake.run.baseline import press_failures

    s = default_scenario()
    m = press_metrics(press)
    assert press_failures(s, press, m) == [] and m["unintended_contacts"] == []
    weak = dataclasses.replace(press, commanded_force=2 * press.commanded_force)
    (f,) = press_failures(s, weak, press_metrics(weak))
    assert f["check"] == "force_tracking" and f["limit"] == pytest.approx(2.0)


def test_a_press_beyond_any_force_names_the_force(tmp_path, capsys):
    """Issue 27: a 1e6 N press was refused as "board.center: ... out of reach"."""
    from fmil_drake.app.cli import main

    file = tmp_path / "s.yaml"
    file.write_text("force:\n  goal_N: 1000000.0\n")
    assert main(["press", str(file), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "force.goal_N: pressing 1e+06 N puts the press's" in err
