"""Scene builder: models resolve through the package map, the board and obstacles are placed."""

import numpy as np
import pytest
from pydrake.systems.framework import DiagramBuilder

from fmil_drake.io.scenario import ObstacleConfig
from fmil_drake.world.scene import (
    add_scene,
    board_pose,
    obstacle_distances,
    true_contact_stiffness,
)


def test_scene_has_robot_pen_board(scenario):
    h = add_scene(DiagramBuilder(), scenario.cell())
    assert h.plant.num_positions() == 6 and h.plant.num_actuators() == 6
    assert h.plant.time_step() == scenario.simulation.time_step
    assert h.plant.get_discrete_contact_approximation().name == "kLagged"
    ctx = h.plant.CreateDefaultContext()
    X = h.plant.CalcRelativeTransform(ctx, h.plant.world_frame(), h.board_surface)
    np.testing.assert_allclose(X.translation(), scenario.board.center, atol=1e-12)
    np.testing.assert_allclose(X.rotation().col(2), scenario.board.normal, atol=1e-12)
    assert true_contact_stiffness(h) == pytest.approx(5e4 * 1e6 / (5e4 + 1e6))


def test_board_pose_in_plane_axes_point_up():
    X = board_pose([0.5, 0, 0.4], [-1, 0, 0])
    R = X.rotation().matrix()
    np.testing.assert_allclose(R[:, 1], [0, 0, 1], atol=1e-12)  # surface y is world up
    np.testing.assert_allclose(R[:, 2], [-1, 0, 0], atol=1e-12)
    assert np.linalg.det(R) == pytest.approx(1.0)
    # A horizontal board still gets a proper frame.
    R = board_pose([0.5, 0, 0.1], [0, 0, 1]).rotation().matrix()
    assert np.linalg.det(R) == pytest.approx(1.0)


def test_obstacle_distance_to_robot_is_queryable(scenario):
    """A sphere placed at a known offset from the pen tip gives the expected distance."""
    builder = DiagramBuilder()
    h0 = add_scene(DiagramBuilder(), scenario.cell())
    ctx0 = h0.plant.CreateDefaultContext()
    h0.plant.SetPositions(ctx0, scenario.robot.q0)
    tip = h0.plant.CalcRelativeTransform(ctx0, h0.plant.world_frame(), h0.pen_tip)
    # 0.10 m beyond the tip along the pen axis: nearest robot geometry is the tip sphere, whose
    # centre is 2 mm behind the tip apex.
    center = tip.translation() + 0.10 * tip.rotation().col(2)
    scenario.obstacles = [ObstacleConfig(center=list(center), radius=0.05)]
    h = add_scene(builder, scenario.cell())
    diagram = builder.Build()
    ctx = diagram.CreateDefaultContext()
    h.plant.SetPositions(h.plant.GetMyMutableContextFromRoot(ctx), scenario.robot.q0)
    d = obstacle_distances(h, ctx)
    assert d.shape == (1,)
    assert d[0] == pytest.approx(0.10 - 0.05, abs=1e-6)


def test_parser_blocked_by_drake_network_setting_gives_clear_error(tmp_path):
    """DRAKE_ALLOW_NETWORK=none and no cached drake_models: one clear line, exit 1."""
    import os
    import subprocess
    import sys

    env = dict(os.environ, DRAKE_ALLOW_NETWORK="none", XDG_CACHE_HOME=str(tmp_path / "cache"))
    r = subprocess.run(
        [sys.executable, "-m", "fmil_drake", "export-diagrams", "--out", str(tmp_path / "out")],
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert r.returncode == 1, r.stderr
    assert "Traceback" not in r.stderr
    lines = [ln for ln in r.stderr.splitlines() if ln.startswith("fmil-drake: error:")]
    assert len(lines) == 1 and "DRAKE_ALLOW_NETWORK" in lines[0], r.stderr
