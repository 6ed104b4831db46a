"""System level: recorded demonstrations against the simulator's ground truth (paper Fig. 3)."""

import numpy as np
import pytest
from pydrake.multibody.tree import JacobianWrtVariable

from fmil_drake.diagrams.demonstration import build_demonstration_diagram, record_demonstration
from fmil_drake.io.scenario import default_scenario
from fmil_drake.run.evaluation import contact_phase, observer_force_rmse
from fmil_drake.systems.momentum_observer import tip_force_error_bound
from fmil_drake.world.scene import make_plant_model

DURATION = 6.0


@pytest.fixture(scope="module")
def short_scenario():
    s = default_scenario()
    s.demonstration.duration_s = DURATION
    return s


@pytest.fixture(scope="module")
def recorded(short_scenario):
    return [record_demonstration(short_scenario, i) for i in (0, 1)]


def test_filtered_force_tracks_true_contact_force(recorded):
    demos = [d for d, _ in recorded]
    rmse = observer_force_rmse(demos)
    # The default sensing (e-series: friction identified and compensated, current-based
    # torque, a model a few % off; issue 12's target 0.5 N): 0.46 N measured on these 6 s.
    assert rmse < 0.5, rmse
    for d in demos:
        assert contact_phase(d).mean() > 0.9  # the pen really draws on the board
        assert d.true_pressing_force.max() > 5.0  # ... and presses


def test_demonstrations_differ_and_follow_the_teacher(recorded, short_scenario):
    (a, _), (b, _) = recorded
    assert a.duration == pytest.approx(DURATION)
    # Different human recordings, different force profiles; both near force.goal_N.
    assert np.abs(a.force_command - b.force_command).max() > 0.5
    goal = short_scenario.force.goal_N
    for d in (a, b):
        mid = (d.t > 0.3 * DURATION) & (d.t < 0.7 * DURATION)
        assert abs(np.median(d.true_pressing_force[mid]) - goal) < 0.3 * goal
        # (The command is held over the control period: at the end, the last period's value.)
        assert d.force_command[0] == 0.0 and d.force_command[-1] == pytest.approx(0.0, abs=1e-3)
        # The tip stays on the board plane (within the contact compression).
        off = (d.tip_position - d.board_center) @ d.board_normal
        assert np.abs(off[contact_phase(d)]).max() < 2e-3


def test_robust_to_mass_error_and_measurement_noise(short_scenario):
    """5 % mass error in the observer's model, noise on q and v: the raw tip-force error stays
    within the derived bound (tip_force_error_bound) on every contact sample, and so does the
    Kalman-filtered estimate."""
    s = short_scenario
    s.sensor_noise.q_std, s.sensor_noise.v_std = 1e-5, 1e-3
    e = 0.05
    try:
        d, logs = record_demonstration(s, 2, observer_model=make_plant_model(s.cell(), 1.0 + e))
    finally:
        s.sensor_noise.q_std = s.sensor_noise.v_std = 0.0
    model = make_plant_model(s.cell())
    ctx = model.CreateDefaultContext()
    tip = model.GetFrameByName("tool_tip")
    tau_ext = logs.data["tau_ext_true"]
    rate = np.gradient(tau_ext, d.t, axis=0)
    idx = np.nonzero(contact_phase(d))[0]
    raw = np.linalg.norm(d.force_estimate - d.true_force, axis=1)
    filt = np.linalg.norm(d.force_filtered - d.true_force, axis=1)
    bounds = []
    for i in idx:
        model.SetPositions(ctx, d.q[i])
        J = model.CalcJacobianTranslationalVelocity(
            ctx, JacobianWrtVariable.kV, tip, np.zeros(3), model.world_frame(), model.world_frame()
        )
        bounds.append(
            tip_force_error_bound(
                J,
                model.CalcMassMatrix(ctx),
                d.tau_applied[i],
                tau_ext[i],
                rate[i],
                e,
                s.observer.gains[0],
                1e-3,
            )
        )
    bounds = np.asarray(bounds)
    assert np.all(raw[idx] <= bounds), (raw[idx] - bounds).max()
    assert np.all(filt[idx] <= bounds)
    # The mass error really shows (the bound is not vacuous, the test not trivially passed).
    assert raw[idx].max() > 0.5


def test_diagram_exports_to_graphviz(short_scenario):
    dd = build_demonstration_diagram(short_scenario, 0)
    dot = dd.diagram.GetGraphvizString(max_depth=1)
    for name in ("teacher", "station", "contact_truth"):
        assert name in dot
    dot = dd.diagram.GetGraphvizString(max_depth=2)  # the station opened
    for name in ("momentum_observer", "force_kalman_filter"):
        assert name in dot
