"""The skill stepped online (fmil_drake.learning.online, fmil_drake.systems.online_generator):
the offline drawing to round-off when nothing happens; a moved goal taken smoothly; the phase
held while the tool is held back."""

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource, LogVectorOutput

from fmil_drake.learning import ForceMotionSkill
from fmil_drake.learning.online import OnlineSkill
from fmil_drake.learning.phase import normalized_time
from fmil_drake.systems.online_generator import OnlineSkillGenerator

DT = 0.002
DURATION = 3.0
START = 0.5


@pytest.fixture(scope="module")
def skill_and_drawing():
    from fmil_drake.io.scenario import default_scenario
    from fmil_drake.run.preflight import teacher_plans

    s = default_scenario()
    s.demonstration.duration_s = DURATION
    s.obstacles = []
    plans = teacher_plans(s)[:2]
    skill = ForceMotionSkill.learn([(p.t, p.position, p.force) for p in plans], s.skill)
    t = np.arange(0.0, DURATION + 1e-9, DT)
    return skill, skill.generate(t, dt=DT, force_goal=10.0)


def _online(skill, g, coupling_gain=0.0):
    m, fd = skill.motion, skill.force.dmp
    kf = skill.force.scale_for(10.0)
    return OnlineSkill.from_generated(
        g,
        m.goal,
        kf * fd.forcing(normalized_time(g.t)),
        kf * fd.goal,
        (m.alpha, fd.alpha),
        (m.beta, fd.beta),
        goal_gain=m.alpha / 4,
        coupling_gain=coupling_gain,
    )


def _simulate(skill, g, goal=None, error=None, coupling_gain=0.0, t_end=START + DURATION):
    online, start = _online(skill, g, coupling_gain)
    b = DiagramBuilder()
    gen = b.AddSystem(OnlineSkillGenerator(online, start, DT, drawing_start_s=START))
    if goal is not None:
        b.Connect(b.AddSystem(goal).get_output_port(), gen.goal_input)
    if error is not None:
        b.Connect(b.AddSystem(error).get_output_port(), gen.coupling_error_input)
    logs = [
        LogVectorOutput(p, b, DT)
        for p in (gen.tip_motion_output, gen.desired_force_output, gen.phase_output)
    ]
    d = b.Build()
    sim = Simulator(d)
    sim.AdvanceTo(t_end)
    ctx = sim.get_context()
    return [lg.FindLog(ctx) for lg in logs]


def test_stepped_online_it_is_the_offline_drawing(skill_and_drawing):
    """No goal change, no coupling: the online motion and force are the offline rollout's at
    every control instant (would catch an off-by-one step, a wrong FOH or a forcing term
    recovered wrongly from the refined motion)."""
    skill, g = skill_and_drawing
    motion, force, phase = _simulate(skill, g)
    t = motion.sample_times()
    k = np.round((t - START) / DT).astype(int)
    on = (k >= 0) & (k < len(g.t))
    np.testing.assert_allclose(motion.data()[:3, on].T, g.position[k[on]], atol=1e-9)
    np.testing.assert_allclose(motion.data()[3:6, on].T, g.velocity[k[on]], atol=1e-7)
    np.testing.assert_allclose(
        force.data()[0, on & (k < len(g.t) - 1)], g.force[k[on & (k < len(g.t) - 1)]], atol=1e-9
    )
    before = t < START - 1e-9
    np.testing.assert_allclose(
        motion.data()[:3, before].T, g.position[0][None, :].repeat(before.sum(), 0), atol=1e-12
    )
    assert np.all(force.data()[0, before] == 0.0)


def test_a_moved_goal_is_reached_smoothly(skill_and_drawing):
    """The told goal moved 2 cm: the drawing ends there, without a jump in the motion
    (would catch a goal that teleports or is ignored)."""
    skill, g = skill_and_drawing
    shift = np.array([0.0, 0.02, 0.0])
    motion, _, _ = _simulate(
        skill, g, goal=ConstantVectorSource(skill.motion.goal + shift), t_end=START + 2 * DURATION
    )
    still, _, _ = _simulate(skill, g, t_end=START + 2 * DURATION)
    y = motion.data()[:3].T
    np.testing.assert_allclose(y[-1], still.data()[:3, -1] + shift, atol=1e-3)
    step = np.linalg.norm(np.diff(y, axis=0), axis=1)
    assert step.max() < 5 * np.linalg.norm(np.diff(g.position, axis=0), axis=1).max()


def test_the_phase_stops_while_the_tool_is_held_and_resumes(skill_and_drawing):
    """A large coupling error holds the phase (it advances under 1 % of its nominal rate);
    without coupling gain the same error changes nothing (would catch coupling that is not
    what slows the phase)."""
    skill, g = skill_and_drawing
    held = _simulate(
        skill, g, error=ConstantVectorSource([0.05]), coupling_gain=4e6, t_end=START + 1.0
    )[2]
    free = _simulate(
        skill, g, error=ConstantVectorSource([0.05]), coupling_gain=0.0, t_end=START + 1.0
    )[2]
    assert free.data()[0, -1] == pytest.approx(1.0 / DURATION, rel=1e-6)
    assert held.data()[0, -1] < 0.01 * free.data()[0, -1]
    assert np.all(np.diff(held.data()[0]) >= 0.0)  # held, never run backwards
    # Released at START + 0.5 s: the phase then runs at its nominal rate again.
    from pydrake.systems.primitives import TrajectorySource
    from pydrake.trajectories import PiecewisePolynomial

    release = START + 0.5
    step = TrajectorySource(
        PiecewisePolynomial.ZeroOrderHold([0.0, release, 10.0], np.array([[0.05, 0.0, 0.0]]))
    )
    resumed = _simulate(skill, g, error=step, coupling_gain=4e6, t_end=START + 1.0)[2]
    t, s_ = resumed.sample_times(), resumed.data()[0]
    late = t > release + 0.1
    rates = np.diff(s_[late]) / np.diff(t[late])
    np.testing.assert_allclose(rates, 1.0 / DURATION, rtol=1e-6)
    assert s_[-1] < 0.5 / DURATION + 0.01  # the half second held is not made up
