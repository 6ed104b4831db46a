"""The packaged batteries (``drawing_battery``, ``cleaning_battery``, ``plugging_battery``) and
the ``board: {surface: ...}`` kind they draw their surfaces with: loaded strictly, drawn
deterministically and within reach.  No battery is simulated here (docs/RESULTS.md has their
runs); the reach check is the pre-flight's, run on one drawn trial."""

from __future__ import annotations

import numpy as np
import pytest

from fmil_drake.errors import InputError
from fmil_drake.trials import load_sweep, sweep_from_dict
from fmil_drake.trials.sampling import plan_trials, trial_rng
from fmil_drake.trials.surfaces import SURFACE_KINDS, SurfaceSpec, draw_pose, reachable_pose

BATTERIES = ("drawing_battery", "cleaning_battery", "plugging_battery")


def _entry(sweep, field):
    return next(v for v in sweep.vary if v.field == field)


@pytest.mark.parametrize("name", BATTERIES)
def test_a_battery_loads_strictly_and_draws_every_surface(name):
    """Would catch a battery that no longer loads (a renamed field, a bad range), one with too
    few trials, forces outside 3-30 N, or one that draws only some kinds of surface."""
    sweep = load_sweep(name)
    assert sweep.trials >= 10
    surface = _entry(sweep, "board")
    assert surface.kind == "surface" and sorted(surface.surface.kinds) == sorted(SURFACE_KINDS)
    force = _entry(sweep, "force.goal_N")
    assert force.kind == "uniform" and 3.0 <= force.low < force.high <= 30.0
    assert sweep.base_scenario.robot.q0 is None  # postures found, not given
    kinds = {
        draw_pose(surface.surface, trial_rng(sweep.seed, i, "board"))["surface"]
        for i in range(sweep.trials)
    }
    assert kinds == set(SURFACE_KINDS), kinds
    if name == "plugging_battery":
        err = _entry(sweep, "plugging.socket_position_error_m")
        assert np.max(np.abs([err.low, err.high])) == pytest.approx(0.002)


def test_surface_draws_are_deterministic_and_within_their_ranges():
    """Would catch draws that depend on anything but the seed, trial and field, a normal that
    is not a unit vector or faces away from the robot, or a centre outside its kind's box."""
    spec = SurfaceSpec()
    poses = [draw_pose(spec, trial_rng(3, i, "board")) for i in range(30)]
    assert poses == [draw_pose(spec, trial_rng(3, i, "board")) for i in range(30)]
    for p in poses:
        r = getattr(spec, p["surface"])
        n = np.asarray(p["normal"])
        assert abs(np.linalg.norm(n) - 1.0) < 1e-3
        assert n[0] <= 1e-9 and n[2] >= -1e-9  # faces the robot (at -x) or up
        assert np.all(np.asarray(r.center_min) - 1e-9 <= p["center"])
        assert np.all(np.asarray(p["center"]) <= np.asarray(r.center_max) + 1e-9)
        assert r.tilt_deg[0] - 0.01 <= p["tilt_deg"] <= r.tilt_deg[1] + 0.01
        if p["surface"] == "table":
            assert p["normal"] == [0.0, 0.0, 1.0]
        if p["surface"] == "wall":
            assert abs(n[2]) < 1e-9


def test_a_drawn_trial_is_reachable_and_the_same_on_every_plan():
    """The first trial of the drawing battery, planned twice without its obstacle layout:
    the same board, and a scenario the pre-flight checks pass (the plan redraws until they
    do).  Would catch a surface drawn without the reach check, or a plan that is not
    reproducible."""
    sweep = load_sweep("drawing_battery")
    sweep.vary = [v for v in sweep.vary if v.field != "obstacles"]
    sweep.trials = 1
    (plan,), _ = plan_trials(sweep)
    (again,), _ = plan_trials(sweep)
    assert plan.problem is None and plan.values == again.values
    assert plan.scenario["board"]["center"] == plan.values["board.center"]
    from fmil_drake.io.scenario import scenario_from_dict
    from fmil_drake.run.preflight import check_scenario

    check_scenario(scenario_from_dict(plan.scenario))  # raises if refused


def test_an_unreachable_surface_range_makes_the_trial_infeasible_not_an_error():
    """A kind whose whole box is out of the UR5's reach, or a wall no arm posture keeps 0.5 m
    clear of: every draw is refused and the trial is infeasible with the last refusal, naming
    the entry.  Would catch a refusal that escapes the plan (an exit 2 for the whole sweep),
    a pose kept without its check, or arm_clearance_m not applied."""
    data = {
        "base": "default",
        "trials": 1,
        "set": {"obstacles": [], "demonstration.n_demos": 1, "demonstration.duration_s": 5.0},
        "vary": {
            "board": {
                "surface": {
                    "kinds": ["wall"],
                    "max_tries": 1,
                    "wall": {"center_min": [2.0, 0.0, 0.4], "center_max": [2.1, 0.1, 0.5]},
                }
            }
        },
    }
    (plan,), _ = plan_trials(sweep_from_dict(data))
    assert plan.problem.startswith("vary.board.surface: no reachable board in 1 draws")
    spec = sweep_from_dict(data).vary[0].surface
    with pytest.raises(InputError, match="no reachable board"):
        reachable_pose(spec, plan.scenario, trial_rng(0, 0, "board"))
    # A wall within reach, but no arm link 0.5 m clear of it: refused by arm_clearance_m.
    del data["vary"]["board"]["surface"]["wall"]
    data["vary"]["board"]["surface"]["arm_clearance_m"] = 0.5
    (plan,), _ = plan_trials(sweep_from_dict(data))
    assert "from the surface at the start (arm_clearance_m 500 mm)" in plan.problem
