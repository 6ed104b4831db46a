"""The reproduction's plan is data: planned once, saved, loaded, wired without planning again.

``plan_reproduction`` computes everything the diagram is built from; ``build_reproduction``
only wires a station and a plan (docs/DESIGN.md, "The plan").  The run folder keeps the plan
(``plan.npz``): test_default_scenario.py checks it is there.
"""

import copy

import numpy as np
import pytest

from fmil_drake.diagrams.plan import ReproductionPlan, plan_reproduction
from fmil_drake.diagrams.reproduction import (
    build_reproduction,
    reproduction_station,
    simulate_reproduction,
)
from fmil_drake.io.scenario import default_scenario
from fmil_drake.run import pipeline


@pytest.fixture(scope="module")
def planned(tmp_path_factory):
    """A short drawing under the e-series sensing (an identified model, a sensor model,
    latency compensation: every part of the plan filled), without obstacles."""
    s = default_scenario()
    s.obstacles = []
    s.demonstration.n_demos = 1
    s.demonstration.duration_s = 2.0
    s.force_layer.standoff_m = 0.005
    s.force_layer.search_speed = 0.005
    s.reproduction.approach_s = 1.0
    s.reproduction.retreat_s = 0.2
    s = pipeline.with_identified_model(s, tmp_path_factory.mktemp("ident"))
    skill, _ = pipeline.learn(s, pipeline.demonstrate(s))
    plan = plan_reproduction(s, skill)
    path = plan.save(tmp_path_factory.mktemp("plan") / "plan.npz")
    return s, plan, path, skill


@pytest.fixture(scope="module")
def planned_run(planned):
    """The plan simulated: the reference run of the tests that rebuild or change it."""
    s, plan, _, _ = planned
    return simulate_reproduction(build_reproduction(reproduction_station(s, plan), plan))


def test_a_saved_plan_rebuilds_the_same_run(planned, planned_run):
    """Loaded back, the plan wires a diagram whose simulation is the original's to the bit
    (would catch a field the file drops or changes, e.g. the gains, the layer's derived
    settings, the mass-matrix schedule or the filter's noise model)."""
    s, plan, path, _ = planned
    loaded = ReproductionPlan.load(path)
    assert loaded.identified == plan.identified and loaded.identified is not None
    assert loaded.gains == plan.gains and loaded.layer == plan.layer
    assert loaded.mass_matrix_times is not None  # e-series: scheduled
    runs = [
        planned_run,
        simulate_reproduction(build_reproduction(reproduction_station(s, loaded), loaded)),
    ]
    np.testing.assert_array_equal(runs[0].data["state"], runs[1].data["state"])
    np.testing.assert_array_equal(runs[0].data["force_filtered"], runs[1].data["force_filtered"])


def test_building_does_not_plan(planned, monkeypatch):
    """Wiring a loaded plan generates nothing, solves no IK and identifies nothing: each of
    those raises here (would catch planning creeping back into the builder)."""
    from fmil_drake.learning import ForceMotionSkill
    from fmil_drake.world import identification, trajectory

    def forbidden(*args, **kwargs):
        raise AssertionError("planning while building")

    monkeypatch.setattr(ForceMotionSkill, "generate", forbidden)
    monkeypatch.setattr(trajectory, "tip_path_to_joint_trajectory", forbidden)
    monkeypatch.setattr(identification, "identified_model", forbidden)
    monkeypatch.setattr(identification, "identify_model", forbidden)
    s, _, path, _ = planned
    plan = ReproductionPlan.load(path)
    rd = build_reproduction(reproduction_station(s, plan), plan)
    assert rd.plan is plan and rd.generator.generated is plan.generated


def test_a_plan_file_is_checked(planned, tmp_path):
    """Another file is refused by name, not half-read."""
    other = tmp_path / "other.npz"
    np.savez(other, x=np.zeros(3))
    with pytest.raises(ValueError, match="not a reproduction plan"):
        ReproductionPlan.load(other)


def test_the_plan_is_what_the_diagram_runs(planned):
    """The wired systems hold the plan's values, not values recomputed from the scenario:
    a changed force limit in the plan is the layer's (would catch the builder reading the
    scenario)."""
    s, plan, _, _ = planned
    changed = copy.deepcopy(plan)
    changed.force_limit_N = 123.0
    changed.gains.p1 = [2.0 * v for v in plan.gains.p1]
    rd = build_reproduction(reproduction_station(s, changed), changed)
    assert rd.layer.admittance._limit == 123.0
    assert rd.controller.config.p1 == changed.gains.p1


def test_the_online_skill_runs_the_offline_drawing_when_nothing_happens(
    planned, planned_run, tmp_path
):
    """``reproduction.online``: the DMPs stepped in the loop and the joints solved online;
    with no event the arm moves as with the plan's samples (would catch an online generator
    or joint solver that changes a run where nothing happens), and the plan with its online
    part still saves and loads.  The phase coupling is off here: this short drawing's first
    contact bounces beyond the coupling's force bound, and slowing the phase there is the
    coupling's job (tests/test_events.py tests its channels)."""
    from fmil_drake.diagrams.plan import online_plan

    s, plan, _, skill = planned
    s = copy.deepcopy(s)
    s.reproduction.online = True
    s.reproduction.phase_coupling = False
    online = copy.deepcopy(plan)
    online.online = online_plan(s, skill, plan)
    online = ReproductionPlan.load(online.save(tmp_path / "online.npz"))
    runs = [
        planned_run,
        simulate_reproduction(build_reproduction(reproduction_station(s, online), online)),
    ]
    n = plan.joints.num_joints
    # Up to the drawing's end (after it the online DMP settles on, the samples hold still).
    upto = runs[0].t <= plan.timeline.drawing_end
    q0, q1 = (r.data["state"][upto, :n] for r in runs)
    assert np.abs(q1 - q0).max() < 5e-4, np.abs(q1 - q0).max()  # (IK tolerances)
    f0, f1 = (r.data["truth"][upto, 3] for r in runs)
    assert np.abs(f1 - f0).max() < 0.5
    assert runs[1].data["online_phase"][-1, 0] > 1.0  # the drawing ran through
