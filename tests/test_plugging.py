"""The power-plugging task (paper Figs. 8-9): the socket's geometry, the teacher's approach
and push, the stall measure, and the skill plugging into a moved socket (and jamming when the
socket is not where it is told)."""

from __future__ import annotations

import re

import numpy as np
import pytest

from fmil_drake.io.scenario import load_scenario, scenario_from_dict
from fmil_drake.paths import models_dir
from fmil_drake.tasks.plugging import (
    PluggingConfig,
    insertion_progress,
    longest_stall,
    socket_boxes,
    teaching_socket,
)


def _box_distance(boxes, p):
    best = np.inf
    for R, c, size in boxes:
        q = R.T @ (p - c)
        d = np.abs(q) - 0.5 * size
        best = min(best, np.linalg.norm(np.maximum(d, 0.0)) + min(d.max(), 0.0))
    return best


def test_the_socket_has_a_chamfered_hole_with_under_1_mm_clearance():
    cfg = PluggingConfig()
    sdf = (models_dir() / "plug" / "plug.sdf").read_text()
    peg = re.search(r'<collision name="peg">.*?<radius>([0-9.]+)</radius>', sdf, re.S)
    assert float(peg.group(1)) == cfg.peg_radius_m  # the config matches the model
    assert 0 < 2 * (cfg.hole_radius_m - cfg.peg_radius_m) <= 0.001
    boxes = socket_boxes(cfg)
    # Inside the hole (below the chamfer) the axis is hole_radius_m from the walls, in any
    # direction; at the mouth the chamfer widens it by chamfer_m.
    for z in (-cfg.chamfer_m - 1e-4, -0.5 * cfg.hole_depth_m):
        assert _box_distance(boxes, np.array([0.0, 0.0, z])) == pytest.approx(
            cfg.hole_radius_m, abs=1e-6
        )
    r = cfg.hole_radius_m + 0.5 * cfg.chamfer_m
    assert _box_distance(boxes, np.array([r, 0.0, -1e-4])) > 0  # the chamfer
    assert _box_distance(boxes, np.array([r, 0.0, -cfg.chamfer_m - 1e-4])) < 0  # the wall
    # The seat: the hole's bottom.
    assert _box_distance(boxes, np.array([0.0, 0.0, -cfg.hole_depth_m + 1e-4])) == pytest.approx(
        1e-4, abs=1e-9
    )
    # Beside the hole the face is solid.
    assert _box_distance(boxes, np.array([0.012, 0.0, -1e-4])) < 0


def _short(**plugging):
    """The packaged plugging scenario on short settings: one 6 s demonstration, the ideal
    sensing at 2 ms (the task is tested here, the sensing elsewhere), no obstacle."""
    from fmil_drake.io.typed_yaml import to_dict

    d = to_dict(load_scenario("plugging"))
    d["demonstration"].update(n_demos=1, duration_s=6.0)
    d["sensing"] = {"profile": "ideal"}
    d["control"] = {"period_s": 0.002}
    d["obstacles"] = []
    d["plugging"].update(plugging)
    return scenario_from_dict(d)


def test_the_teacher_approaches_without_force_and_pushes_at_the_seat():
    from fmil_drake.tasks import get_task

    s = _short()
    task = get_task("plugging")
    cfg = task.settings(s)
    p0, p1 = task.teaching_path(s, 0), task.teaching_path(s, 1)
    assert not np.allclose(p0.position[0], p1.position[0])  # a person varies
    assert np.array_equal(p0.position, task.teaching_path(s, 0).position)  # seeded
    mouth, R = teaching_socket(s)
    depth, radial = insertion_progress(cfg, mouth, R, p0.position)
    pushing = p0.force > 0.1
    assert np.all(p0.force[depth < cfg.hole_depth_m - 1e-4] < 1e-9)  # none before the seat
    assert depth[pushing].min() == pytest.approx(cfg.hole_depth_m)
    assert p0.force.max() == pytest.approx(s.force.goal_N, rel=cfg.push_jitter)
    inside = depth > -cfg.pre_insertion_m + 1e-4  # straight in
    assert radial[inside].max() < 1e-6


def test_longest_stall_counts_pushing_without_progress():
    t = np.arange(0, 3.0, 0.001)
    depth = np.where(t < 1.0, 0.01 * t, 0.01)  # advances, then stops
    pushing = t > 0.5
    # (from 0.9 s: the last millimetre of progress counts as none)
    assert longest_stall(t, depth, pushing, 0.001) == pytest.approx(2.1, abs=0.02)
    assert longest_stall(t, depth, np.zeros_like(pushing), 0.001) == 0.0


def test_plugging_into_a_socket_moved_and_rotated(tmp_path):
    """The socket 5 cm along the panel and 3 cm down, rotated -10 deg, told: the plug goes
    home (>= 95 % of the depth) with a peak axial force within twice the learned push and no
    jam."""
    from fmil_drake.run.pipeline import run

    m = run(
        _short(
            reproduction_socket_offset_m=[-0.05, -0.03], reproduction_socket_rotation_deg=-10.0
        ),
        tmp_path / "run",
    )
    assert m["status"] == "ok", m["failures"]
    assert m["insertion_depth_fraction"] >= 0.95
    assert m["axial_force_ratio"] <= 2.0
    assert m["longest_stall_s"] <= 1.0
    assert (tmp_path / "run" / "insertion.png").is_file()


def test_a_socket_not_where_the_skill_is_told_jams(tmp_path):
    """The same skill, the socket really 6 mm off where it is told (beyond the chamfer and
    the layer's search, ``plugging.camera_error_bound_m`` 3 mm): the plug meets the socket's
    face, and the insertion measures fail."""
    from fmil_drake.run.pipeline import run

    m = run(_short(socket_position_error_m=[0.006, 0.0]), tmp_path / "run")
    assert m["status"] == "failed"
    checks = {f["check"] for f in m["failures"]}
    assert "insertion_depth" in checks
    assert m["insertion_depth_fraction"] < 0.95


def test_position_control_seats_the_plug_but_pushes_too_hard(tmp_path):
    """The same skill under plain position control (``reproduction.force_control`` false, the
    switch of the cleaning task's Fig. 10a): the learned path ends at the seat, so the plug goes
    home, but nothing regulates the push: the peak axial force is over twice the learned push
    (3.2 x on these settings, docs/RESULTS.md) and the verdict fails ``axial_force``."""
    from fmil_drake.pipeline import run

    s = _short()
    s.reproduction.force_control = False
    m = run(s, tmp_path / "run")
    assert m["status"] == "failed"
    checks = {f["check"] for f in m["failures"]}
    assert "axial_force" in checks
    assert m["axial_force_ratio"] > 2.0
    assert m["insertion_depth_fraction"] >= 0.95


def test_the_refinement_bends_the_approach_around_the_obstacle():
    """The packaged obstacle (absent while teaching), on short settings: unrefined, the plug
    body passes within d_min of it in the approach (the scene checks refuse the plan, naming
    the plug body; simulated anyway, the verdict fails ``d_min``); the BLS enhancement nodes
    bend the approach around it, d_min is kept and the plug still goes home.  One skill, three
    reproductions (the refusal plans only): 17 s on this shared 2-core machine when quiet, 45 s
    under a load of 5 -- about one other plugging test and a half, so not marked slow."""
    import copy

    from fmil_drake import pipeline
    from fmil_drake.world.scene_checks import SceneCheckError

    s = _short()
    s.obstacles = load_scenario("plugging").obstacles
    skill, _ = pipeline.learn(s, pipeline.demonstrate(s))
    m = pipeline.reproduce(s, skill).metrics
    assert m["status"] == "ok", m["failures"]
    assert m["avoidance_enhancement_nodes"] > 0
    assert m["clearance_by_nodes_m"][0] < s.d_min_m  # what the nodes started from
    assert m["min_obstacle_distance_m"] >= s.d_min_m
    assert m["insertion_depth_fraction"] >= 0.95
    off = copy.deepcopy(s)
    off.reproduction.obstacle_refinement = False
    with pytest.raises(
        SceneCheckError,
        match=r"obstacles\[0\]: plug body comes within "
        r"\d+\.\d mm of obstacles\[0\] along the planned "
        r"reproduction at t = \d+\.\d\d s \(required 20 mm",
    ):
        pipeline.reproduce(off, skill)
    plain = pipeline.reproduce(off, skill, check=False).metrics
    assert plain["min_obstacle_distance_m"] < s.d_min_m
    assert "d_min" in {f["check"] for f in plain["failures"]}


def test_a_socket_moved_out_of_reach_is_refused_naming_the_field(tmp_path, capsys):
    """Issue 27: the told socket 0.8 m along the panel: the generalized approach leaves the
    workspace.  The seat's reach is checked before any demonstration; the skill's path, known
    only once learned, is refused with exit 2 naming the field (it exited 1 naming none)."""
    import yaml

    from fmil_drake.app.cli import main
    from fmil_drake.io.typed_yaml import to_dict
    from fmil_drake.run.preflight import check_scenario
    from fmil_drake.world.scene_checks import SceneCheckError

    far = _short(reproduction_socket_offset_m=[1.5, 0.0])
    with pytest.raises(
        SceneCheckError,
        match=r"plugging\.reproduction_socket_offset_m: the "
        r"reproduction's goal is out of the UR5's reach",
    ):
        check_scenario(far)
    file = tmp_path / "p.yaml"
    file.write_text(yaml.safe_dump(to_dict(_short(reproduction_socket_offset_m=[0.8, 0.0]))))
    assert main(["run", str(file), "--out", str(tmp_path / "run"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert (
        err.count("\n") == 1
        and "plugging.reproduction_socket_offset_m: the reproduced "
        "skill's path is out of the UR5's reach"
        in err
    ), err


def _insertion_layer(**config):
    """A force layer on made-up tables (6 joints, the axis +x, the seat 20 mm ahead all the
    time), its estimate held at ``force`` by the test."""
    from fmil_drake.systems.force_layer import (
        ForceLayerConfig,
        InsertionTables,
        NormalOffsetAdmittance,
    )

    t = np.arange(0.0, 2.0, 0.001)
    g = np.full((len(t), 6), 0.1)
    axes = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]])
    tables = InsertionTables(
        lateral=np.full((len(t), 6, 2), 0.1), axes=axes, to_seat=np.full(len(t), 0.02)
    )
    cfg = ForceLayerConfig(
        admittance_gain=5e-4,
        search_speed=0.008,
        standoff_m=0.001,
        max_offset_m=0.02,
        touch_force_N=0.0,
        contact_threshold_N=3.0,
        surface_estimate=False,
        drag_compensation=False,
        protective_stop=False,
        spiral_pitch_m=0.0015,
        jam_force_N=12.0,
    )
    for k, v in config.items():
        setattr(cfg, k, v)
    return NormalOffsetAdmittance(
        t, g, np.ones_like(g), [1.0, 0.0, 0.0], 2e4, (0.0, 2.0), cfg, 0.002, insertion=tables
    )


def _hold(layer, force, t_end):
    from pydrake.systems.analysis import Simulator

    sim = Simulator(layer)
    ctx = sim.get_mutable_context()
    layer.desired_force_input.FixValue(ctx, [0.0])
    layer.force_estimate_input.FixValue(ctx, np.asarray(force, float))
    layer.measured_state_input.FixValue(ctx, np.zeros(12))
    sim.Initialize()
    sim.AdvanceTo(t_end)
    return layer.insertion_output.Eval(ctx), layer.offset_output.Eval(ctx)


def test_the_layer_searches_on_the_socket_face_and_backs_out_of_a_jam():
    """The insertion logic of the force layer, on its own (no plant): held in contact short
    of the seat (5 N estimated along the axis, the seat 20 mm on), the reference spirals
    across the axis (searches counted, a lateral offset within the bound); without the
    search (``spiral_pitch_m`` 0) it stays on the axis.  At 20 N (over ``jam_force_N``) it
    backs out ``jam_backoff_m`` and counts a jam; without the jam detection it counts none.
    Fails if the search or the jam's back-out is switched off or broken."""
    state, _ = _hold(_insertion_layer(), [5.0, 0.0, 0.0], 0.8)
    lateral = np.linalg.norm(state[0:2])
    assert state[10] >= 1 and 2e-4 < lateral <= 0.003 + 1e-9
    state, _ = _hold(_insertion_layer(spiral_pitch_m=0.0), [5.0, 0.0, 0.0], 0.8)
    assert state[10] == 0 and np.linalg.norm(state[0:2]) == 0.0
    state, offset = _hold(_insertion_layer(), [20.0, 0.0, 0.0], 0.5)
    assert state[11] >= 1 and offset[0] <= -0.001 - 0.002 + 1e-6
    state, _ = _hold(_insertion_layer(jam_force_N=None, spiral_pitch_m=0.0), [20.0, 0.0, 0.0], 0.5)
    assert state[11] == 0


@pytest.mark.slow(reason="a demonstration and a reproduction under e-series: 50-70 s")
def test_plugging_under_e_series_with_a_2_mm_camera_error_seats_the_plug(tmp_path):
    """The default e-series sensing (the teacher stiffened against the joints' friction, the
    task's layer defaults), one 8 s demonstration, the socket really 2 mm off where the skill
    is told (beyond the 1.5 mm chamfer): the guarded entry, the lateral compliance and the
    search seat the plug and the verdict is ok.  Fails without the teacher's friction match
    (the demonstration's contact check) or without the layer's insertion logic (the nose
    held on the face: insertion_depth)."""
    from fmil_drake.io.typed_yaml import to_dict
    from fmil_drake.run.pipeline import run

    d = to_dict(load_scenario("plugging"))
    assert d["sensing"]["profile"] == "e-series"
    d["demonstration"]["n_demos"] = 1  # (the packaged 8 s: the late push is judged)
    d["obstacles"] = []
    d["plugging"]["socket_position_error_m"] = [0.002, 0.0]
    m = run(scenario_from_dict(d), tmp_path / "run")
    assert m["status"] == "ok", m["failures"]
    assert m["insertion_depth_fraction"] >= 0.95
