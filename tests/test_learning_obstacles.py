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
    assert res.enhancement_nodes == res.avoidance_history[-1].nodes > 1


def test_distance_grows_with_nodes(skill_and_result) -> None:
    _, _, _, res = skill_and_result
    dist = np.array([h.metric for h in res.avoidance_history])
    nodes = np.array([h.nodes for h in res.avoidance_history])
    assert np.all(np.diff(nodes) > 0)
    assert dist[0] < D_MIN <= dist[-1]
    assert dist[-1] > dist[0] + 0.01
    assert np.mean(np.diff(dist) > 0) >= 0.6  # mostly increasing (paper Fig. 4d)


def test_start_goal_and_plane_kept(skill_and_result) -> None:
    _, path, _, res = skill_and_result
    assert np.allclose(res.position[0], path[0], atol=1e-12)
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
    p = steering_coupling(np.zeros(3), np.array([1.0, 0.0, 0.0]), sph, cfg)  # head-on
    assert np.all(np.isfinite(p)) and np.linalg.norm(p) > 0 and abs(p[0]) < 1e-12
    # steering turns away from the obstacle: obstacle slightly left (+y) -> push to -y
    p = steering_coupling(np.zeros(3), np.array([1.0, 0.0, 0.0]), [Sphere(np.array([1.0, 0.05, 0.0]), 0.1)], cfg)
    assert p[1] < 0.0
