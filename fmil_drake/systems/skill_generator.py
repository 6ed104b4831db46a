"""Skill generator: a learned force-motion skill as a Drake source (paper Sec. 4, Fig. 1).

Generation (the DMP rollouts, the BLS refinement around obstacles) happens once, when the
system is built or when :meth:`SkillGenerator.regenerate` is called for a new goal, never per
step: per step Drake's ``TrajectorySource`` (C++) serves the sample of the current time.  The
timeline has three parts: an approach (the pen held over the start point, no force), the drawing
(the generated trajectory), and a retreat (the pen held at the end point, no force).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.primitives import TrajectorySource
from pydrake.trajectories import PiecewisePolynomial

from ..learning import ForceMotionSkill, GeneratedTrajectory


@dataclass
class Timeline:
    """Sample times of a reproduction: approach, drawing, retreat (s)."""

    approach_s: float
    drawing_s: float
    retreat_s: float
    time_step: float

    @property
    def total_s(self) -> float:
        return self.approach_s + self.drawing_s + self.retreat_s

    @property
    def drawing_start(self) -> float:
        return self.approach_s

    @property
    def drawing_end(self) -> float:
        return self.approach_s + self.drawing_s

    def drawing_times(self) -> np.ndarray:
        """Sample times of the drawing (working phase) itself, from 0 (s)."""
        return np.arange(int(round(self.drawing_s / self.time_step)) + 1) * self.time_step

    def times(self) -> np.ndarray:
        return np.arange(int(round(self.total_s / self.time_step)) + 1) * self.time_step

    def index(self, t: np.ndarray) -> np.ndarray:
        """Sample index of times ``t`` on this timeline (clamped to its ends)."""
        n = int(round(self.total_s / self.time_step))
        return np.clip(np.round(np.asarray(t) / self.time_step).astype(int), 0, n)


def pad_trajectory(g: GeneratedTrajectory, timeline: Timeline) -> dict[str, np.ndarray]:
    """The generated drawing placed on the full timeline (held still before and after)."""
    t = timeline.times()
    k = np.clip(
        np.round((t - timeline.drawing_start) / timeline.time_step).astype(int), 0, len(g.t) - 1
    )
    drawing = (t >= timeline.drawing_start - 1e-12) & (t <= timeline.drawing_end + 1e-12)
    still = ~drawing[:, None]
    return {
        "t": t,
        "position": g.position[k],
        "velocity": np.where(still, 0.0, g.velocity[k]),
        "acceleration": np.where(still, 0.0, g.acceleration[k]),
        "force": np.where(drawing, g.force[k], 0.0),
        "drawing": drawing,
    }


class SkillGenerator(Diagram):
    """Outputs the desired pen-tip motion and pressing force of a learned skill over time.

    Outputs: ``tip_motion`` (9: position, velocity, acceleration, world frame) and
    ``desired_force`` (1: pressing force, N).  ``generate_kwargs`` go to
    :meth:`ForceMotionSkill.generate` (start, goal, force_goal, obstacles, d_min, ...); or,
    with ``generated`` in place of a skill, it serves a drawing generated before (a plan's).

    Generation happens in Python, once; the generated samples are then served by two Drake
    ``TrajectorySource``s (first-order holds through the samples, in C++), so no Python code
    runs per step.  Between sample times the outputs interpolate linearly; at the timeline's
    sample times (every step of the simulation) they are the samples exactly.
    """

    def __init__(
        self,
        skill: ForceMotionSkill | None = None,
        timeline: Timeline | None = None,
        *,
        generated: GeneratedTrajectory | None = None,
        generation_time_s: float = 0.0,
        **generate_kwargs,
    ):
        super().__init__()
        if timeline is None or (skill is None) == (generated is None):
            raise ValueError(
                "SkillGenerator: give a timeline and either a skill to generate "
                "from or the generated trajectory to serve"
            )
        self._skill = skill
        self._timeline = timeline
        if generated is None:
            self._generate(**generate_kwargs)
        else:  # a plan's drawing (fmil_drake.diagrams.plan), generated before
            self.generated = generated
            self.generation_time_s = float(generation_time_s)
            self.samples = pad_trajectory(generated, timeline)
        builder = DiagramBuilder()
        motion, force = self._trajectories()
        self._motion_source = builder.AddNamedSystem(
            "tip_motion_samples", TrajectorySource(motion)
        )
        self._force_source = builder.AddNamedSystem("force_samples", TrajectorySource(force))
        builder.ExportOutput(self._motion_source.get_output_port(), "tip_motion")
        builder.ExportOutput(self._force_source.get_output_port(), "desired_force")
        builder.BuildInto(self)
        self.tip_motion_output = self.GetOutputPort("tip_motion")
        self.desired_force_output = self.GetOutputPort("desired_force")

    def _trajectories(self) -> tuple[PiecewisePolynomial, PiecewisePolynomial]:
        t = self.samples["t"]
        motion = np.hstack(
            [self.samples["position"], self.samples["velocity"], self.samples["acceleration"]]
        )
        return (
            PiecewisePolynomial.FirstOrderHold(t, motion.T),
            PiecewisePolynomial.FirstOrderHold(t, self.samples["force"][None, :]),
        )

    def _generate(self, **generate_kwargs) -> GeneratedTrajectory:
        tl = self._timeline
        t = tl.drawing_times()
        start = time.perf_counter()
        self.generated = self._skill.generate(t, dt=tl.time_step, **generate_kwargs)
        #: Wall time of the generation itself (rollouts and BLS refinement), without building
        #: the sources that serve it.
        self.generation_time_s = time.perf_counter() - start
        self.samples = pad_trajectory(self.generated, tl)
        return self.generated

    def regenerate(self, **generate_kwargs) -> GeneratedTrajectory:
        """Generate the drawing again (e.g. for a new goal); the sources then serve the new
        samples to contexts created afterwards (Drake keeps an existing context's cached
        outputs: regenerate before creating the simulator)."""
        if self._skill is None:
            raise ValueError(
                "SkillGenerator.regenerate: this generator serves a plan's "
                "drawing and has no skill to generate from"
            )
        self._generate(**generate_kwargs)
        motion, force = self._trajectories()
        self._motion_source.UpdateTrajectory(motion)
        self._force_source.UpdateTrajectory(force)
        return self.generated

    @property
    def timeline(self) -> Timeline:
        return self._timeline

    def sample(self, name: str, t: np.ndarray) -> np.ndarray:
        """The generated ``samples[name]`` (position, velocity, acceleration, force, drawing)
        at times ``t``, e.g. the desired force at a log's sample times."""
        return self.samples[name][self._timeline.index(t)]
