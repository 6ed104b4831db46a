"""Obstacle avoidance learned by BLS enhancement nodes (paper Fig. 4): the paper's two spheres
across a path, the tool tip as a point (the whole arm: tests/test_avoidance.py)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from fmil_drake.learning import ForceMotionSkill, ObstacleAvoidanceError, SkillConfig, Sphere
from fmil_drake.learning.detour import DetourConfig
from fmil_drake.learning.obstacles import SteeringConfig, steering_coupling

PAPER_SPHERES = [
    Sphere(np.array([0.45, 0.175, 0.6]), 0.05),
    Sphere(np.array([0.425, 0.275, 0.275]), 0.05),
]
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
    return min(
        float(np.min(np.linalg.norm(points - s.center, axis=1) - s.radius)) for s in PAPER_SPHERES
    )


def cfg(**detour) -> SkillConfig:
    return SkillConfig(reproduction_nodes=0, detour=DetourConfig(**detour))


#: One target, no retries (a 24 mm target margin suits this wide detour: 105 mm off the line).
ONE_TARGET = dict(margin_doublings=0, target_margin_m=0.024)


@pytest.fixture(scope="module")
def skill_and_result():
    t, path, force = crossing_demo()
    skill = ForceMotionSkill.learn([(t, path, force)], cfg(**ONE_TARGET))
    result = skill.generate(t, obstacles=PAPER_SPHERES, d_min=D_MIN, plane_normal=NORMAL)
    return t, path, skill, result


def test_demo_really_crosses_the_obstacles(skill_and_result) -> None:
    t, path, skill, _ = skill_and_result
    assert clearance(path) < 0.0
    plain = skill.generate(t)
    assert clearance(plain.position) < 0.0


def test_enough_nodes_clear_d_min_everywhere(skill_and_result) -> None:
    """The history starts at 0 nodes (the unrefined path, through the spheres), nodes are
    added one at a time, and the result clears d_min on every sample."""
    t, path, skill, res = skill_and_result
    assert res.clearance_met is True
    assert clearance(res.position) >= D_MIN
    # The refinement measures every 10th sample: within a fraction of a mm of all of them.
    assert res.min_obstacle_distance == pytest.approx(clearance(res.position), abs=5e-4)
    nodes = [h.nodes for h in res.avoidance_history]
    assert nodes == list(range(len(nodes)))
    assert res.avoidance_history[0].metric == pytest.approx(
        clearance(skill.generate(t).position), abs=5e-4
    )
    assert res.avoidance_history[0].metric < 0.0
    assert 1 <= res.enhancement_nodes <= nodes[-1]


def test_the_nodes_do_the_avoidance(skill_and_result) -> None:
    """Capped below the first node count that clears, the path does not clear d_min; with no
    nodes at all it is the unrefined path, through the obstacles."""
    t, path, skill, res = skill_and_result
    first = next(h.nodes for h in res.avoidance_history if h.metric >= D_MIN)
    for cap in (0, first - 1):
        c = replace(
            cfg(**ONE_TARGET),
            require_clearance=False,
            avoidance=replace(SkillConfig().avoidance, max_nodes=cap),
        )
        short = ForceMotionSkill.learn([crossing_demo()], c).generate(
            t, obstacles=PAPER_SPHERES, d_min=D_MIN, plane_normal=NORMAL
        )
        assert short.clearance_met is False
        assert clearance(short.position) < D_MIN
        assert [h.nodes for h in short.avoidance_history] == list(range(cap + 1))
    none = replace(
        cfg(), require_clearance=False, avoidance=replace(SkillConfig().avoidance, max_nodes=0)
    )
    plain = ForceMotionSkill.learn([crossing_demo()], none).generate(
        t, obstacles=PAPER_SPHERES, d_min=D_MIN, plane_normal=NORMAL
    )
    np.testing.assert_array_equal(plain.position, skill.generate(t).position)


def test_distance_grows_with_nodes(skill_and_result) -> None:
    _, _, _, res = skill_and_result
    dist = np.array([h.metric for h in res.avoidance_history])
    assert dist[0] < D_MIN <= dist[-1]
    assert dist[-1] > dist[0] + 0.05
    # Rising (paper Fig. 4d): no node lowers the clearance by more than a tenth of the whole
    # rise (the largest dip here: 6.0 mm of 105 mm), and the last is the best within 1 mm.
    rise = dist.max() - dist[0]
    assert np.diff(dist).min() > -0.1 * rise
    assert dist[-1] >= dist.max() - 1e-3


def test_detour_is_local(skill_and_result) -> None:
    """Away from the spheres (farther than d_min + 20 mm from both, before and after) the
    refined path stays on the unrefined one: within 5 mm on average for this 105 mm detour
    through both spheres (the 2 mm goal holds on the default scenario and the table ball,
    test_reproduction.py and test_avoidance.py)."""
    t, _, skill, res = skill_and_result
    plain = skill.generate(t).position
    far = np.ones(len(t), bool)
    for sph in PAPER_SPHERES:
        for p in (plain, res.position):
            far &= np.linalg.norm(p - sph.center, axis=1) - sph.radius > D_MIN + 0.02
    assert far.mean() > 0.3
    assert np.linalg.norm(res.position - plain, axis=1)[far].mean() < 0.005


def test_start_goal_and_plane_kept(skill_and_result) -> None:
    _, path, _, res = skill_and_result
    assert np.allclose(res.position[0], path[0], rtol=0, atol=1e-12)
    assert np.linalg.norm(res.position[-1] - path[-1]) < 0.005
    assert np.max(np.abs(res.position[:, 0] - 0.45)) < 1e-9  # never leaves the board plane
    assert np.max(np.abs(res.velocity[:, 0])) < 1e-9


def test_steering_target_is_an_alternative_learned_by_nodes_too() -> None:
    """The steering-angle coupling (beyond the paper) as the nodes' target: it clears too,
    still from 0 nodes (unrefined) upward."""
    t, path, force = crossing_demo()
    skill = ForceMotionSkill.learn([(t, path, force)], cfg(target="steering"))
    res = skill.generate(t, obstacles=PAPER_SPHERES, d_min=D_MIN, plane_normal=NORMAL)
    assert res.clearance_met and clearance(res.position) >= D_MIN
    assert res.avoidance_history[0].nodes == 0 and res.avoidance_history[0].metric < 0.0


def test_too_few_nodes_is_a_clear_error() -> None:
    t, path, force = crossing_demo()
    c = replace(cfg(), avoidance=replace(SkillConfig().avoidance, max_nodes=2))
    skill = ForceMotionSkill.learn([(t, path, force)], c)
    with pytest.raises(
        ObstacleAvoidanceError,
        match=r"2 enhancement nodes kept the tool tip only .* from obstacles\[\d\] at t = ",
    ):
        skill.generate(t, obstacles=PAPER_SPHERES, d_min=D_MIN, plane_normal=NORMAL)


def test_goal_inside_obstacle_is_a_clear_error() -> None:
    t, path, force = crossing_demo()
    skill = ForceMotionSkill.learn([(t, path, force)], SkillConfig(reproduction_nodes=0))
    with pytest.raises(ObstacleAvoidanceError, match="at the goal .* no refinement can clear it"):
        skill.generate(
            t, goal=PAPER_SPHERES[1].center, obstacles=PAPER_SPHERES, plane_normal=NORMAL
        )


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
    p = steering_coupling(
        np.zeros(3), np.array([1.0, 0.0, 0.0]), [Sphere(np.array([1.0, 0.05, 0.0]), 0.1)], cfg
    )
    d, phi = np.hypot(1.0, 0.05) - 0.1, np.arctan2(0.05, 1.0)
    np.testing.assert_allclose(p, [0.0, -expected(d, phi), 0.0], rtol=1e-12, atol=0)
    assert p[1] < 0.0
