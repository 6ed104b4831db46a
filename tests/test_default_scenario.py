"""System level: the whole default scenario (``pipeline.run``: 3 x 30 s demonstrations, the
paper's obstacles), its verdict and its figures (paper Figs. 4d, 5, 6, 7).  A file of its own
so that the suite's two workers can share the reproduction tests (tests/conftest.py)."""

import copy
import json

import numpy as np
import pytest

from fmil_drake.io.scenario import default_scenario
from fmil_drake.run import pipeline


@pytest.fixture(scope="module")
def default_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("default_run")
    with pytest.MonkeyPatch.context() as mp:
        # Meshcat (the replay) is a network component; the package map stays offline.
        mp.setenv("DRAKE_ALLOW_NETWORK", "meshcat")
        metrics = pipeline.run(default_scenario(), out, workers=2)
    return metrics, out


def test_default_scenario_tracks_force_and_path(default_run):
    """The default scenario (e-series sensing: friction, current-based torque, encoders,
    noise, latency, an inexact observer model with identified friction) has verdict ok, and
    its figures stay near what was measured (docs/RESULTS.md, "Sensing profiles"): force RMSE
    0.38 N, contact 0.996, tip 0.20 mm, joints 0.86 mrad, torque 0.14, observer 0.27 N,
    estimate in the loop 0.45 N, similarity 18 mm.  Issue 12's e-series targets are held
    (observer and force <= 0.5 N, contact >= 0.99, tip <= 2 mm, joints <= 1e-3 rad)."""
    m, out = default_run
    assert set(pipeline.METRIC_KEYS) <= set(m)
    assert json.loads((out / "metrics.json").read_text()) == pipeline.jsonable(m)
    assert (m["status"], m["failures"], m["unintended_contacts"]) == ("ok", [], []), m
    assert (m["sensing_profile"], m["control_period_s"]) == ("e-series", 0.002)
    assert (out / "friction_model.json").is_file()
    assert m["force_tracking_rmse_N"] <= 0.5, m
    assert m["contact_fraction"] >= 0.99, m
    assert m["tip_path_error_m"] < 5e-4, m
    assert m["joint_tracking_error_max_rad"] <= 1e-3, m
    assert m["min_obstacle_distance_m"] >= 0.06, m
    assert m["max_torque_ratio"] < 0.2, m
    assert m["observer_force_rmse_N"] <= 0.4, m
    assert m["reproduction_force_estimate_rmse_N"] < 0.6, m
    assert 0.015 < m["trajectory_similarity_m"] < 0.046, m
    assert sum(m["rbfnn_leak_switches"]) > 0, m
    for name in (
        "skill.npz",
        "plan.npz",
        "reproduction_log.npz",
        "force.png",
        "tip_path.png",
        "joint_tracking.png",
        "obstacle_distance.png",
        "force_estimation.png",
        "replay.html",
        "report.md",
        "run.json",
    ):
        assert (out / name).is_file(), name
    report = (out / "report.md").read_text()
    assert "force_tracking_rmse_N" in report and "replay.html" in report
    assert report.splitlines()[2].startswith("**Verdict: ok.**")
    record = json.loads((out / "run.json").read_text())
    assert record["status"] == "ok" and "metrics.json" in record["files"]


def test_default_obstacles_are_cleared_by_the_enhancement_nodes(default_run):
    """Paper Fig. 4d from the default run: with 0 nodes the learned path brings the pen within
    d_min of the paper's first sphere; nodes added one at a time raise the whole-arm
    clearance (on the whole) until it holds d_min + the margin; away from the obstacles the
    drawing keeps its shape; switched off (no nodes) the violation is back, and the planned
    reproduction is refused."""
    from fmil_drake.learning import ForceMotionSkill
    from fmil_drake.world.scene_checks import SceneCheckError

    m, out = default_run
    s = default_scenario()
    hist = m["clearance_by_nodes_m"]
    need = s.d_min_m + s.reproduction.clearance_margin_m
    assert hist[0] < s.d_min_m and hist[-1] >= need, hist
    assert all(h < need for h in hist[:-1]) or m["avoidance_enhancement_nodes"] < len(hist) - 1
    # Rising: no node lowers the clearance by more than a tenth of the whole rise (measured:
    # 0.2 mm of 55 mm), and the last is the best within 5 mm.
    hist_a = np.asarray(hist)
    assert np.diff(hist_a).min() > -0.1 * (hist_a.max() - hist_a[0]), hist
    assert max(hist) == pytest.approx(hist[-1], abs=0.005)
    assert m["avoidance_enhancement_nodes"] == len(hist) - 1 >= 1
    assert m["shape_preservation_m"] < 0.002, m
    skill = ForceMotionSkill.load(out / "skill.npz")
    off = copy.deepcopy(s)
    skill.config = _no_nodes(skill.config)
    from fmil_drake.diagrams.reproduction import generation_kwargs

    g = skill.generate(skill.duration, **generation_kwargs(off, skill))
    assert g.clearance_met is False and g.min_obstacle_distance < s.d_min_m
    assert g.enhancement_nodes == 0
    skill.config = _no_nodes(skill.config, require=True)
    with pytest.raises(
        SceneCheckError, match=r"obstacles\[0\]: the skill's path cannot be refined"
    ):
        pipeline.reproduce(off, skill)


def _no_nodes(config, require=False):
    from dataclasses import replace

    return replace(
        config, require_clearance=require, avoidance=replace(config.avoidance, max_nodes=0)
    )
