"""Rhythmic DMPs (continuous wiping): one learned period, then amplitude, frequency and
centre changed at run time, in numpy and inside a Drake diagram."""

from __future__ import annotations

import numpy as np
import pytest

from fmil_drake.learning.rhythmic import RhythmicDMP

PERIOD = 2.0
DT = 0.002


def _wipe(t):
    """A circular wipe with a second harmonic (not a pure sinusoid)."""
    w = 2 * np.pi / PERIOD
    return np.column_stack(
        [0.02 * np.cos(w * t) + 0.005 * np.cos(2 * w * t), 0.02 * np.sin(w * t)]
    ) + [0.5, 0.1]


@pytest.fixture(scope="module")
def dmp():
    t = np.arange(0.0, PERIOD, DT)
    return RhythmicDMP(2).fit(t, _wipe(t))


def test_one_period_learned_repeats(dmp):
    t = np.arange(0.0, 3 * PERIOD, DT)
    assert dmp.omega == pytest.approx(2 * np.pi / PERIOD)
    assert np.abs(dmp.rollout(t) - _wipe(t)).max() < 1e-3  # 1 mm on a 40 mm cycle


def test_amplitude_frequency_and_centre_modulate(dmp):
    t = np.arange(0.0, 4 * PERIOD, DT)
    last = t >= 2 * PERIOD  # after the transient
    base = dmp.rollout(t)
    big = dmp.rollout(t, amplitude=1.5)
    assert np.ptp(big[last, 1]) / np.ptp(base[last, 1]) == pytest.approx(1.5, rel=0.02)
    fast = dmp.rollout(t, omega=2 * dmp.omega)
    half = int(round(PERIOD / 2 / DT))
    k = np.flatnonzero(last)[0]
    assert np.abs(fast[k : k + 200] - fast[k + half : k + half + 200]).max() < 1e-6
    moved = dmp.rollout(t, centre=[0.55, 0.12])
    assert moved[last].mean(axis=0) == pytest.approx([0.55, 0.12], abs=1e-3)
    # Without the forcing term there is no cycle: the learned weights make it.
    dmp_off = RhythmicDMP(2)
    dmp_off.omega, dmp_off.centre, dmp_off._start = dmp.omega, dmp.centre, dmp._start
    assert np.ptp(dmp_off.rollout(t)[last, 1]) < 0.1 * np.ptp(base[last, 1])


def test_the_generator_changes_amplitude_while_it_runs(dmp):
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import ConstantVectorSource, LogVectorOutput

    from fmil_drake.systems.rhythmic_generator import RhythmicGenerator

    builder = DiagramBuilder()
    gen = builder.AddSystem(RhythmicGenerator(dmp, DT))
    amp = builder.AddSystem(ConstantVectorSource([1.0]))
    builder.Connect(amp.get_output_port(), gen.amplitude_input)
    log = LogVectorOutput(gen.desired_output, builder, DT)
    diagram = builder.Build()
    sim = Simulator(diagram)
    ctx = sim.get_mutable_context()
    sim.AdvanceTo(3 * PERIOD)
    src_ctx = amp.GetMyMutableContextFromRoot(ctx)
    amp.get_mutable_source_value(src_ctx).SetFromVector([0.5])  # halve it at run time
    sim.AdvanceTo(7 * PERIOD)
    data = log.FindLog(ctx).data().T
    t = log.FindLog(ctx).sample_times()
    before = data[(t > PERIOD) & (t < 3 * PERIOD), 1]
    after = data[t > 5 * PERIOD, 1]
    assert np.ptp(after) / np.ptp(before) == pytest.approx(0.5, rel=0.03)
    # The frequency and centre inputs, unconnected, keep the learned values.
    assert data[t > 5 * PERIOD, :2].mean(axis=0) == pytest.approx(dmp.centre, abs=1e-3)


# --- The rhythm inside a force-motion skill: a loop carried along a slow stroke ------------

LOOP_R = 0.02
LOOP_PERIOD = 1.5
DEMO_S = 12.0


def _carried_loops(seed: int = 0, dt: float = 1e-3):
    """A person's circular wipe: loops of 20 mm every ~1.5 s (the speed wobbling +-15 %)
    carried along a slow stroke, faded in and out over the first and last loop; a pressing
    force ramped in and out."""
    rng = np.random.default_rng(seed)
    t = np.arange(0.0, DEMO_S, dt)
    speed = 1.0 + 0.15 * np.sin(2 * np.pi * 1.3 * t / DEMO_S + rng.uniform(0, 2 * np.pi))
    theta = np.cumsum(speed) * dt * 2 * np.pi / LOOP_PERIOD
    carrier = np.column_stack(
        [0.5 + 0.1 * t / DEMO_S, 0.1 + 0.02 * np.sin(np.pi * t / DEMO_S), np.zeros_like(t)]
    )
    fade = np.clip(np.minimum(t, DEMO_S - t) / LOOP_PERIOD, 0, 1)[:, None]
    y = carrier + LOOP_R * fade * np.column_stack([np.cos(theta), np.sin(theta), 0 * t])
    force = 10.0 * np.clip(np.minimum(t, DEMO_S - t), 0, 1)
    return t, y, force, carrier, theta


def _turns(g) -> float:
    """Turns of the generated loop around its carrier."""
    d = g.position - g.carrier
    return float(np.ptp(np.unwrap(np.arctan2(d[:, 1], d[:, 0]))) / (2 * np.pi))


@pytest.fixture(scope="module")
def rhythm_skill():
    from fmil_drake.learning import ForceMotionSkill, SkillConfig
    from fmil_drake.learning.rhythmic import RhythmicConfig

    demos = [_carried_loops(k)[:3] for k in range(2)]
    return ForceMotionSkill.learn(
        demos, SkillConfig(rhythm=RhythmicConfig(enabled=True), spatial_scaling="uniform")
    )


def test_a_demonstration_splits_into_carrier_and_loop():
    from fmil_drake.learning.rhythmic import periodic_part

    t, y, _, carrier, theta = _carried_loops()
    part = periodic_part(t, y)
    # The person's mean pace where the loop is in full swing.
    true_period = 2 * np.pi / np.polyfit(t[part.steady], theta[part.steady], 1)[0]
    assert part.period_s == pytest.approx(true_period, rel=0.01)
    assert np.abs(part.carrier - carrier)[part.steady].max() < 0.004
    r = np.linalg.norm(part.loop[part.steady], axis=1)
    assert np.median(r) == pytest.approx(LOOP_R, abs=0.001)
    with pytest.raises(ValueError, match="turns|period"):
        periodic_part(t, carrier)  # no loop in it


def test_the_skill_learns_the_loop_and_wipes_on(rhythm_skill):
    sk = rhythm_skill
    assert sk.rhythm.loop_radius == pytest.approx(LOOP_R, abs=0.0015)
    paces = []
    for k in range(2):  # the demonstrations' own mean pace
        t, _, _, _, theta = _carried_loops(k)
        mid = (t > 2 * LOOP_PERIOD) & (t < DEMO_S - 2 * LOOP_PERIOD)
        paces.append(2 * np.pi / np.polyfit(t[mid], theta[mid], 1)[0])
    assert 2 * np.pi / sk.rhythm.omega == pytest.approx(np.mean(paces), rel=0.05)
    g = sk.generate(DEMO_S, dt=1e-3)
    demo_turns = DEMO_S / LOOP_PERIOD
    assert _turns(g) == pytest.approx(demo_turns, abs=1.0)
    # Faded in and out: the tool starts and ends where the stroke does.
    assert np.linalg.norm(g.position[0] - g.carrier[0]) < 1e-9
    assert np.linalg.norm(g.position[-1] - g.carrier[-1]) < 0.003
    steady = (g.t > 3 * LOOP_PERIOD) & (g.t < DEMO_S - 3 * LOOP_PERIOD)
    r = np.linalg.norm((g.position - g.carrier)[steady] - sk.rhythm.centre, axis=1)
    assert np.median(r) == pytest.approx(LOOP_R, abs=0.0015)
    # The velocity and acceleration are the motion's own.
    assert np.abs(np.gradient(g.position, 1e-3, axis=0) - g.velocity)[5:-5].max() < 1e-3
    # Wiping twice as long keeps the loop's pace: twice the turns.  Without the rhythm the
    # same demonstrations give a discrete skill that stretches its loops instead.
    long = sk.generate(2 * DEMO_S, dt=1e-3)
    assert _turns(long) == pytest.approx(2 * demo_turns, abs=1.5)
    from dataclasses import replace

    from fmil_drake.learning import ForceMotionSkill
    from fmil_drake.learning.rhythmic import RhythmicConfig

    off = ForceMotionSkill.learn(
        [_carried_loops(k)[:3] for k in range(2)],
        replace(sk.config, rhythm=RhythmicConfig(enabled=False)),
    )
    assert off.rhythm is None
    g_off = off.generate(2 * DEMO_S, dt=1e-3)
    carrier = _carried_loops()[3]
    d = (
        g_off.position[:, :2]
        - np.array(
            [
                np.interp(g_off.t / 2, np.arange(len(carrier)) * 1e-3, carrier[:, j])
                for j in range(2)
            ]
        ).T
    )
    turns_off = np.ptp(np.unwrap(np.arctan2(d[:, 1], d[:, 0]))) / (2 * np.pi)
    assert turns_off == pytest.approx(demo_turns, abs=1.0)


def test_amplitude_and_frequency_change_while_it_wipes(rhythm_skill):
    sk = rhythm_skill
    t = np.arange(0.0, 2 * DEMO_S, 1e-3)
    late = t >= DEMO_S
    amp = np.where(late, 1.5, 1.0)
    g = sk.generate(t, rhythm_amplitude=amp, rhythm_frequency_scale=np.where(late, 2.0, 1.0))
    loop = g.position - g.carrier - sk.rhythm.centre
    r = np.linalg.norm(loop, axis=1)
    before = (t > 3 * LOOP_PERIOD) & (t < DEMO_S)
    after = (t > DEMO_S + 2 * LOOP_PERIOD) & (t < 2 * DEMO_S - 2 * LOOP_PERIOD)
    assert np.median(r[after]) / np.median(r[before]) == pytest.approx(1.5, rel=0.05)
    phase = np.unwrap(np.arctan2(loop[:, 1], loop[:, 0]))
    rate = [np.polyfit(t[m], phase[m], 1)[0] for m in (before, after)]
    assert abs(rate[1] / rate[0]) == pytest.approx(2.0, rel=0.03)
    with pytest.raises(ValueError, match="non-negative"):
        sk.generate(t, rhythm_amplitude=-1.0)


def test_a_skill_file_keeps_the_rhythm(rhythm_skill, tmp_path):
    from fmil_drake.learning import ForceMotionSkill, SkillFileError

    path = rhythm_skill.save(tmp_path / "skill.npz")
    back = ForceMotionSkill.load(path)
    a, b = rhythm_skill.generate(6.0), back.generate(6.0)
    assert np.array_equal(a.position, b.position)
    with np.load(path) as z:
        data = {k: z[k] for k in z.files if k != "rhythm_weights"}
    np.savez(tmp_path / "broken.npz", **data)
    with pytest.raises(SkillFileError, match="rhythm_weights"):
        ForceMotionSkill.load(tmp_path / "broken.npz")


def test_the_generator_system_runs_the_skills_loop(rhythm_skill):
    """The pipeline's loop (an offline rollout) is what the Drake system produces when it
    runs with the same inputs: the same exact steps."""
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import LogVectorOutput

    from fmil_drake.systems.rhythmic_generator import RhythmicGenerator

    dmp = rhythm_skill.rhythm
    dt = 0.002
    builder = DiagramBuilder()
    gen = builder.AddSystem(RhythmicGenerator(dmp, dt))
    log = LogVectorOutput(gen.desired_output, builder, dt)
    sim = Simulator(builder.Build())
    sim.AdvanceTo(3.0)
    lg = log.FindLog(sim.get_context())
    t = lg.sample_times()
    y = lg.data().T[:, :3]
    ref = dmp.rollout(t)
    assert np.abs(y - ref).max() < 1e-9


def test_a_modulation_needs_a_skill_with_a_rhythm():
    from fmil_drake.errors import InputError
    from fmil_drake.io.scenario import load_scenario, scenario_from_dict
    from fmil_drake.io.typed_yaml import to_dict

    d = to_dict(load_scenario("cleaning"))
    d["reproduction"]["rhythm"] = {"amplitude": 1.2}
    with pytest.raises(InputError, match="skill.rhythm.enabled"):
        scenario_from_dict(d)
    d["skill"]["rhythm"] = {"enabled": True}
    d["reproduction"]["rhythm"] = {"changes": [{"at_s": 3.0}]}
    with pytest.raises(InputError, match="changes nothing"):
        scenario_from_dict(d)


def test_the_refinement_clears_the_loop_not_just_its_carrier(rhythm_skill):
    """An obstacle beside the stroke: the carrier is refined clear by d_min plus the loop's
    swing, so that the tool, looping around it, keeps d_min."""
    from fmil_drake.learning import Sphere
    from fmil_drake.learning.obstacles import surface_distances

    sk = rhythm_skill
    plain = sk.generate(DEMO_S)
    ball = [Sphere(plain.carrier[len(plain.t) // 2] + [0.0, 0.04, 0.0], 0.01)]
    d_min = 0.02
    assert surface_distances(plain.position, ball).min() < d_min
    g = sk.generate(DEMO_S, obstacles=ball, d_min=d_min, plane_normal=np.array([0, 0, 1.0]))
    assert g.enhancement_nodes > 0
    assert surface_distances(g.position, ball).min() >= d_min - 1e-4
    assert surface_distances(g.carrier, ball).min() >= d_min + 0.9 * sk.rhythm.loop_radius


def test_a_change_is_blended_in_so_the_tool_does_not_jerk(rhythm_skill):
    """A scenario's change of amplitude and pace is blended in over change_s: the tool's
    acceleration stays that of the loop (a step would be a step in the forcing: metres per
    second squared)."""
    from fmil_drake.io.scenario import RhythmChange, RhythmModulationConfig

    t = np.arange(0.0, DEMO_S, 1e-3)
    change = [RhythmChange(at_s=6.0, amplitude=1.25, frequency_scale=0.8)]
    peaks = {}
    for change_s in (0.0, 1.0):
        amp, freq = RhythmModulationConfig(changes=change, change_s=change_s).values(t)
        assert (amp[0], amp[-1], freq[-1]) == (1.0, 1.25, 0.8)
        g = rhythm_skill.generate(t, rhythm_amplitude=amp, rhythm_frequency_scale=freq)
        peaks[change_s] = np.abs(g.acceleration).max()
    assert peaks[1.0] < 0.6  # the loop's own: r w^2 about 0.35 m/s^2
    assert peaks[0.0] > 3 * peaks[1.0]
