"""Obstacle avoidance by BLS compensation (paper Fig. 4): the paper's two spheres across a path."""
from __future__ import annotations

import numpy as np
import pytest

from fmil_drake.learning import ForceMotionSkill, ObstacleAvoidanceError, SkillConfig, Sphere
from fmil_drake.learning.augmented import AugmentationConfig
from fmil_drake.learning.obstacles import SteeringConfig, steering_coupling

PAPER_SPHERES = [Sphere(np.array([0.45, 0.175, 0.6]), 0.05), Sphere(np.array([0.425, 0.275, 0.275]), 0.05)]
D_MIN = 0.06
NORMAL = np.array([-1.0, 0.0, 0.0])  # board plane x = 0.45


def crossing_demo(duration: float = 30.0, n: int = 3001):
    """A drawing stroke in the board plane x = 0.45 that runs through both paper obstacles."""
    t = np.linspace(0.0, duration, n)
    u = t / duration
    sm = u**3 * (10 - 15 * u + 6 * u**2)
    a, b = np.array([0.45, 0.115, 0.795]), np.array([0.45, 0.335, 0.08])
    perp = np.array([0.0, 0.325, 0.1]) / np.hypot(0.325, 0.1)
    path = a + np.outer(sm, b - a) + np.outer(0.03 * np.sin(np.pi * sm), perp)
    force = 10.0 * np.clip(t / 2.0, 0, 1) * np.clip((duration - t) / 2.0, 0, 1)
    return t, path, force


def clearance(points: np.ndarray) -> float:
    return min(float(np.min(np.linalg.norm(points - s.center, axis=1) - s.radius)) for s in PAPER_SPHERES)


@pytest.fixture(scope="module")
def skill_and_result():
    t, path, force = crossing_demo()
    skill = ForceMotionSkill.learn([(t, path, force)], SkillConfig(reproduction_nodes=0))
    result = skill.generate(t, obstacles=PAPER_SPHERES, d_min=D_MIN, plane_normal=NORMAL)
    return t, path, skill, result


def test_demo_really_crosses_the_obstacles(skill_and_result) -> None:
    t, path, skill, _ = skill_and_result
    assert clearance(path) < 0.0
    plain = skill.generate(t)
    assert clearance(plain.position) < 0.0


def test_enough_nodes_clear_d_min_everywhere(skill_and_result) -> None:
    t, path, _, res = skill_and_result
    assert res.clearance_met is True
    assert clearance(res.position) >= D_MIN
    assert res.min_obstacle_distance == pytest.approx(clearance(res.position))
    # Nodes are added one at a time from the paper's one, and the first count that clears
    # d_min is the one kept (measured: 11 nodes; the path is 0.064 m from the spheres).
    nodes = [h.nodes for h in res.avoidance_history]
    assert nodes == list(range(1, len(nodes) + 1))
    assert res.enhancement_nodes == nodes[-1] > 1
    assert all(h.metric < D_MIN for h in res.avoidance_history[:-1])
    assert res.avoidance_history[-1].metric == pytest.approx(clearance(res.position), abs=1e-12)


def test_one_node_fewer_does_not_clear_d_min(skill_and_result) -> None:
    """The node count is needed: capped one below it, the refinement keeps less than d_min, and
    what it returns is the best path it found, by the clearance computed here."""
    t, path, _, res = skill_and_result
    n = res.enhancement_nodes
    cfg = SkillConfig(reproduction_nodes=0, require_clearance=False,
                      avoidance=AugmentationConfig(n_features=5, enhancement_scale=8.0, max_nodes=n - 1))
    short = ForceMotionSkill.learn([crossing_demo()], cfg).generate(t, obstacles=PAPER_SPHERES, d_min=D_MIN,
                                                                     plane_normal=NORMAL)
    assert short.clearance_met is False
    assert clearance(short.position) < D_MIN
    assert short.min_obstacle_distance == pytest.approx(clearance(short.position), abs=1e-12)
    assert short.min_obstacle_distance == pytest.approx(max(h.metric for h in res.avoidance_history[:-1]), abs=1e-12)
    assert [h.nodes for h in short.avoidance_history] == list(range(1, n))


def test_distance_grows_with_nodes(skill_and_result) -> None:
    _, _, _, res = skill_and_result
    dist = np.array([h.metric for h in res.avoidance_history])
    nodes = np.array([h.nodes for h in res.avoidance_history])
    assert np.all(np.diff(nodes) == 1)
    assert dist[0] < D_MIN <= dist[-1]
    assert dist[-1] > dist[0] + 0.01
    assert np.mean(np.diff(dist) > 0) >= 0.6  # mostly increasing (paper Fig. 4d)


def test_start_goal_and_plane_kept(skill_and_result) -> None:
    _, path, _, res = skill_and_result
    assert np.allclose(res.position[0], path[0], rtol=0, atol=1e-12)
    assert np.linalg.norm(res.position[-1] - path[-1]) < 0.005
    assert np.max(np.abs(res.position[:, 0] - 0.45)) < 1e-9  # never leaves the board plane
    assert np.max(np.abs(res.velocity[:, 0])) < 1e-9


def test_too_few_nodes_is_a_clear_error() -> None:
    t, path, force = crossing_demo()
    cfg = SkillConfig(reproduction_nodes=0, avoidance=AugmentationConfig(n_features=5, enhancement_scale=8.0, max_nodes=2))
    skill = ForceMotionSkill.learn([(t, path, force)], cfg)
    with pytest.raises(ObstacleAvoidanceError, match="enhancement nodes kept only"):
        skill.generate(t, obstacles=PAPER_SPHERES, d_min=D_MIN, plane_normal=NORMAL)


def test_goal_inside_obstacle_is_a_clear_error() -> None:
    t, path, force = crossing_demo()
    skill = ForceMotionSkill.learn([(t, path, force)], SkillConfig(reproduction_nodes=0))
    with pytest.raises(ObstacleAvoidanceError, match="goal"):
        skill.generate(t, goal=PAPER_SPHERES[1].center, obstacles=PAPER_SPHERES, plane_normal=NORMAL)


def test_steering_guards() -> None:
    cfg = SteeringConfig()
    sph = [Sphere(np.array([1.0, 0.0, 0.0]), 0.1)]
    assert np.all(steering_coupling(np.zeros(3), np.zeros(3), sph, cfg) == 0.0)  # v = 0
    # Hoffmann's steering, written out: p = gamma exp(-d / d_inf) phi exp(-beta phi) (r x v)/|r|,
    # r = (o - y) x v, d the surface distance; phi floored at phi_min.
    def expected(d: float, phi: float) -> float:
        phi = max(phi, cfg.phi_min)
        return cfg.gamma * np.exp(-d / cfg.influence_m) * phi * np.exp(-cfg.beta * phi)

    p = steering_coupling(np.zeros(3), np.array([1.0, 0.0, 0.0]), sph, cfg)  # head-on
    # phi = 0 -> phi_min; no r: a fixed side, r = v x e_y = e_z, so the push is along e_z x v = +y
    np.testing.assert_allclose(p, [0.0, expected(0.9, 0.0), 0.0], rtol=1e-12, atol=0)
    # steering turns away from the obstacle: obstacle slightly left (+y) -> push to -y
    p = steering_coupling(np.zeros(3), np.array([1.0, 0.0, 0.0]), [Sphere(np.array([1.0, 0.05, 0.0]), 0.1)], cfg)
    d, phi = np.hypot(1.0, 0.05) - 0.1, np.arctan2(0.05, 1.0)
    np.testing.assert_allclose(p, [0.0, -expected(d, phi), 0.0], rtol=1e-12, atol=0)
    assert p[1] < 0.0
