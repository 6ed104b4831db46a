"""The task interface: what one task defines, and what its success measures see.

A task is an instance of a :class:`Task` subclass, registered by name
(:func:`~fmil_drake.tasks.registry.register_task`).  The shared pipeline asks it for:

* ``Config``: the dataclass of its scenario section (a section named after the task, loaded as
  strictly as the rest of the scenario), and :meth:`Task.validate` for what types cannot check;
* ``tool_url`` and :meth:`Task.add_fixture`: the tool welded to the flange (a model whose link
  is ``tool`` and whose contact point is the frame ``tool_tip``) and anything the task adds to
  the world besides the surface (``board``) and the obstacles;
* :meth:`Task.teaching_path`: what the simulated human teaches in recording ``i``, motion and
  pressing force (:class:`~fmil_drake.world.teaching.TeachingPath`);
* :meth:`Task.contact_direction`: the direction the force layer regulates;
* how the shared reproduction treats the task (defaults: a tool on a surface):
  :attr:`Task.path_on_surface` (the generated path is projected on the assumed surface and
  the obstacle detours stay in its plane), :meth:`Task.contact_surface` (the plane the
  contact truth measures the tip against), :meth:`Task.reproduction_world` (what differs in
  the reproduction's world besides the board), :meth:`Task.generation_targets` (where the
  skill is told to go) and :attr:`Task.replaced_checks` (shared checks the task's own
  measures replace);
* :meth:`Task.measures`, :meth:`Task.failures`, :meth:`Task.plots`: its own success
  measures (into ``metrics.json``), its verdict checks and its figures, from a
  :class:`TaskRun`.

Nothing else in the package asks which task runs.  ``docs/TASKS.md`` walks through a task.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..paths import model_url


@dataclass
class NoSettings:
    """A task without settings of its own (its section, if given, must be empty)."""


@dataclass
class TaskRun:
    """A finished reproduction, as a task's success measures see it (ground truth allowed:
    these are evaluations, never in the control loop)."""

    scenario: object
    t: np.ndarray  # (T,) s
    #: (T,) the skill's working phase (between the approach and the retreat).
    active: np.ndarray
    tip: np.ndarray  # (T, 3) simulated tool tip (FK of the joint positions)
    path: np.ndarray  # (T, 3) the generated path the tip was to follow
    normal_force: np.ndarray  # (T,) true contact force along the real surface's normal (N)
    in_contact: np.ndarray  # (T,) the tool touches the surface
    desired_force: np.ndarray  # (T,) the generated force profile (N)
    #: The real surface (after reproduction.board_offset_m / board_tilt_deg): centre, normal.
    surface_center: np.ndarray
    surface_normal: np.ndarray
    #: What the task's :meth:`Task.contact_probe` recorded during the reproduction (None
    #: without one).
    contact: object = None


class Task:
    """Base class of a task; subclasses override what differs (see the module docstring)."""

    #: The name scenarios give (``task: NAME``) and the name of its settings section.
    name: str = ""
    #: The task section's dataclass.
    Config: type = NoSettings
    #: The packaged scenario that shows the task (``fmil_drake/scenarios/NAME.yaml``).
    default_scenario: str = ""
    #: The tool model (its link ``tool``, its contact point the frame ``tool_tip``).
    tool_url: str = model_url("pen/pen.sdf")
    #: The field that sizes the task's path on the surface: what an unreachable path is
    #: refused naming when ``board.center`` itself is within reach.
    extent_field: str = "board.drawing_width_m"
    #: The report's lines for the task's measures: ``{key: (unit, meaning)}``.
    measure_docs: dict = {}
    #: The report's sections for the task's figures: ``[(file name, question), ...]``.
    figures: list = []
    #: The generated path lies on the assumed surface: it is projected onto it (the force
    #: layer sets the depth) and the obstacle detours stay in its plane.  False: a path in
    #: space (an approach, an insertion), used as generated.
    path_on_surface: bool = True
    #: The tool may take any roll about its own axis (a round pen, sponge or plug): the start
    #: posture's search leaves it free (:mod:`fmil_drake.world.posture`).  False: the roll
    #: of ``robot.q0``'s pose is kept.
    tool_roll_free: bool = True
    #: Names of shared reproduction checks (``contact_lost``, ``force_tracking``, ...) that
    #: the task's own measures replace (e.g. a plug touches only once it is in).
    replaced_checks: tuple = ()

    def reproduction_goals(self, scenario) -> list:
        """Where the reproduction is told to go that the demonstrations did not, checked for
        reach before any demonstration: ``[(field, tip position, surface normal), ...]``
        (a moved socket); the shared ``reproduction.shift_m`` / ``scale`` are checked for
        every task."""
        return []

    def reproduction_field(self, scenario) -> str:
        """The field a reproduction path out of reach is refused naming: what moved it from
        where it was taught (``reproduction.shift_m``, ``scale``), else ``board.center``."""
        rep = scenario.reproduction
        if any(rep.shift_m):
            return "reproduction.shift_m"
        if rep.scale != 1.0:
            return "reproduction.scale"
        return "board.center"

    def stiffness_prior(self, scenario, force_N: float) -> float:
        """The contact stiffness (N/m) the force layer assumes for this task's tool pressing
        ``force_N`` where none was measured (``force_layer.nominal_stiffness_N_per_m`` null):
        a pen's order by default."""
        from ..systems.force_layer import DEFAULT_STIFFNESS_PRIOR_N_PER_M

        return DEFAULT_STIFFNESS_PRIOR_N_PER_M

    def contact_loop_prior(self, scenario, force_N: float) -> tuple[float | None, float]:
        """The contact as the force layer's loop sees it pressing ``force_N``: its tangent
        stiffness (N/m; None: the stiffness the layer assumes) and its damping (N s/m), a
        prior of the tool's, never the simulator's material.  A pen: a linear spring whose
        damping does not limit the loop."""
        return None, 0.0

    def dissipation_prior(self, scenario) -> float:
        """The tool's contact loss (Hunt and Crossley's d, s/m; the force layer's
        ``contact_dissipation_s_per_m``), a prior of the tool's: 0 (a pen's does not matter)."""
        return 0.0

    def compression_prior(self, scenario) -> list[list[float]] | None:
        """The tool's compression curve ``[forces (N), depths (m)]`` where it is not a linear
        spring (the force layer's ``compression_curve``), a prior of the tool's; None: f / k."""
        return None

    def scenario_defaults(self, data: dict) -> dict:
        """The task's own values for the shared sections (the force layer's for its tool,
        its checks' limits, the contact model, the identification's press test, ...), as
        plain data ``{section: {field: value}}``.  :func:`~fmil_drake.io.scenario.load_scenario`
        puts them under what the scenario file gives (``data``, plain data: the file wins
        field by field), so a scenario that names only the task, the surface, the force and
        the shape gets working values, and the resolved scenario (``scenario.yaml`` in a run
        folder) shows them.  None by default."""
        return {}

    def settings(self, scenario):
        """The scenario's settings for this task (its section, defaults filled in)."""
        cfg = getattr(scenario, "task_config", None)
        return self.Config() if cfg is None else cfg

    def validate(self, scenario) -> None:
        """Check the task's settings against the scenario; raise ``InputError``."""

    def demonstration_label(self, scenario) -> str:
        """What the demonstrations are called (``Demonstration.shape``, file names)."""
        return self.name

    def teaching_path(self, scenario, recording: int):
        """The teacher's reference for recording ``recording`` at the plant period, on the
        scenario's surface: a :class:`~fmil_drake.world.teaching.TeachingPath`."""
        raise NotImplementedError(f"task {self.name!r} defines no teaching_path")

    def add_fixture(self, plant, parser, scenario) -> None:
        """Add what the task needs in the world besides the surface and the obstacles (before
        the plant is finalized).  Nothing by default."""

    def contact_surface(self, scenario) -> tuple[np.ndarray, np.ndarray]:
        """Centre and outward unit normal of the plane that the contact truth measures the
        tool tip against (penetration, in contact, the force along the normal): the board's
        surface by default.  ``scenario`` is the world's (the teaching or the reproduction
        one)."""
        return np.asarray(scenario.board.center, float), scenario.board_normal

    def reproduction_world(self, scenario):
        """The scenario whose world the reproduction runs in, as far as the task differs
        there (e.g. a fixture moved); called after the board's own offsets.  Unchanged by
        default."""
        return scenario

    def generation_targets(self, scenario, skill) -> dict:
        """Start and/or goal to generate the reproduction with (keys ``start``, ``goal``;
        world frame), overriding the shared ``reproduction.shift_m``/``scale`` ones.  Empty by
        default."""
        return {}

    def contact_direction(self, scenario) -> np.ndarray:
        """Unit vector along which the force layer regulates the contact force: the assumed
        surface's outward normal (the tool presses against it)."""
        return scenario.board_normal

    def contact_probe(self, scenario, scene):
        """An evaluation system that reads the plant's contact results during the
        reproduction (its input port ``contact_results_input``; its ``result()`` after the
        run becomes :attr:`TaskRun.contact`), or None (default).  ``scenario`` is the real
        world's.  Nothing in the control loop reads it."""
        return None

    def measures(self, run: TaskRun) -> dict:
        """The task's own success measures (added to ``metrics.json``)."""
        return {}

    def failures(self, run: TaskRun, measures: dict) -> list[dict]:
        """Verdict checks of the task's measures: ``{check, value, limit, detail}`` each."""
        return []

    def replay_trace(self, run: TaskRun) -> tuple[np.ndarray, float]:
        """Where the replay leaves a trace on the surface ((T,) mask) and how wide it is (m):
        the ink, where the tool works and touches."""
        return run.active & run.in_contact, 0.004

    def plots(self, run: TaskRun, measures: dict, out_dir: Path) -> list[str]:
        """Write the task's figures into ``out_dir``; return their file names."""
        return []
