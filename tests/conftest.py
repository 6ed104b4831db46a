"""Shared test set-up: Drake without network, fixtures for the scenario and the models.

``DRAKE_ALLOW_NETWORK=none`` makes any attempt to download a remote package fail at once.  In
the Drake 1.51 wheel, however, *constructing* a ``Parser`` registers the remote
``drake_models`` package and fails fast when it is neither downloadable nor in Drake's download
cache.  The tests therefore point Drake's cache (``XDG_CACHE_HOME``) at a private temporary
directory holding an *empty* ``drake_models`` entry: a ``Parser`` can be built, and any
``package://drake_models/...`` URL fails immediately with "file not found".  The user's real
cache is never touched.  This project's own models never use ``drake_models``.
"""

from __future__ import annotations

import atexit
import hashlib
import json
import os
import shutil
import tempfile
from pathlib import Path


def _offline_drake_cache() -> str:
    """The private cache folder: made by the first process of a test run and inherited by
    its pytest-xdist workers (their environment is the controller's), so the run's processes
    share it, the identification cache in it too (each identification costs seconds); the
    process that made it removes it at exit."""
    inherited = os.environ.get("FMIL_TEST_OFFLINE_CACHE")
    if inherited and Path(inherited).is_dir():
        return inherited
    import pydrake

    spec = Path(pydrake.__file__).parent / "share/drake/multibody/parsing/drake_models.json"
    params = json.loads(spec.read_text())
    strip = hashlib.sha256(params.get("strip_prefix", "").encode()).hexdigest()
    root = tempfile.mkdtemp(prefix="fmil-drake-offline-cache-")
    atexit.register(shutil.rmtree, root, ignore_errors=True)
    (Path(root) / "drake" / "package_map" / f"{params['sha256']}-{strip}").mkdir(parents=True)
    os.environ["FMIL_TEST_OFFLINE_CACHE"] = root
    return root


# One BLAS thread per process: the suite runs two workers on two cores, and a threaded BLAS
# on small least-squares problems (the switching thresholds' fit, the identification) costs
# far more in contention than it saves.  Set before numpy is first imported (by pydrake).
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")
os.environ["DRAKE_ALLOW_NETWORK"] = "none"
os.environ["XDG_CACHE_HOME"] = _offline_drake_cache()
os.environ.setdefault("MPLBACKEND", "Agg")

import pytest  # noqa: E402

from fmil_drake.io.scenario import default_scenario  # noqa: E402


@pytest.fixture
def scenario():
    """A fresh copy of the packaged default scenario."""
    return default_scenario()


def hold_arm(builder, scene, model, q_traj, kp, damping_ratio=1.0):
    """Hold the scene's arm on ``q_traj`` (joint positions over time) with Drake's
    ``JointStiffnessController`` (C++): ``kd = 2 zeta sqrt(kp M_kk)`` at the trajectory's
    start.  Used by tests and benchmarks that need the arm moved without the paper's
    controller.  Returns the controller."""
    import numpy as np
    from pydrake.systems.controllers import JointStiffnessController
    from pydrake.systems.primitives import TrajectorySource

    kp = np.asarray(kp, float)
    ctx = model.CreateDefaultContext()
    model.SetPositions(ctx, q_traj.value(q_traj.start_time()).ravel())
    kd = 2.0 * damping_ratio * np.sqrt(kp * np.diag(model.CalcMassMatrix(ctx)))
    ctrl = builder.AddSystem(JointStiffnessController(model, kp, kd))
    src = builder.AddSystem(TrajectorySource(q_traj, output_derivative_order=1))
    state = scene.plant.get_state_output_port(scene.ur5)
    builder.Connect(state, ctrl.get_input_port_estimated_state())
    builder.Connect(src.get_output_port(), ctrl.get_input_port_desired_state())
    builder.Connect(
        ctrl.get_output_port_actuation(), scene.plant.get_actuation_input_port(scene.ur5)
    )
    return ctrl


#: The heaviest test files, by their share of the suite's time (seconds, summed test times of
#: ``pytest -n 2 --durations=0`` on 2 idle cores; only their order matters).  ``make test``
#: gives each file (or each test of :data:`UNGROUPED_FILES`) to one of two workers in
#: collection order; starting with the heaviest keeps one worker from being left with a long
#: file at the end while the other idles.  A file not listed runs after these, in the usual order.
HEAVY_FILES = {
    "test_reproduction.py": 190,
    "test_notebooks.py": 170,
    "test_cleaning.py": 100,
    "test_default_scenario.py": 81,
    "test_trials.py": 80,
    "test_run_folder.py": 72,
    "test_plugging.py": 49,
    "test_avoidance.py": 46,
    "test_obstacle_appears.py": 33,
    "test_events.py": 23,
    "test_scene_checks.py": 18,
    "test_sensing.py": 18,
    "test_demonstration_phase.py": 17,
    "test_diagrams.py": 16,
    "test_demonstrations_parallel.py": 11,
    "test_scenario.py": 11,
    "test_tasks.py": 9,
}


#: Files whose tests are marked ``slow`` (``make test-fast`` leaves them out): each builds
#: simulated demonstrations, reproductions, sweeps or notebook kernels (at least 8 s of the
#: suite per file above); their few fast checks go with them, the edit-test loop keeps the
#: unit tests of the systems, the learning and the files (the scenario files' tests among
#: them: their time is a few refusing command-line runs, no simulation).
SLOW_FILES = {name for name, seconds in HEAVY_FILES.items() if seconds >= 8} - {"test_scenario.py"}


#: Files whose tests share nothing costly (no module fixture worth building twice): under
#: ``make test`` (``--dist loadgroup``) their tests go to whichever worker is free, one by
#: one; every other file's tests stay together on one worker (an ``xdist_group`` per file),
#: its module fixtures built once.
UNGROUPED_FILES = {"test_notebooks.py", "test_cleaning.py"}

#: The heaviest tests of :data:`UNGROUPED_FILES` (seconds, as :data:`HEAVY_FILES`): they run
#: after the grouped files, heaviest first, the light ones last, so that the two workers'
#: last tests are short and the two end together (each worker is sent its next test while
#: it runs the current one).
HEAVY_TESTS = {
    "test_continuous_wiping_in_circles_with_a_rhythm": 49,
    "test_cleaning_wipes_an_uncertain_surface": 41,
    "test_notebook_runs_in_short_mode[04_generalization.ipynb]": 39,
    "test_notebook_runs_in_short_mode[05_trials.ipynb]": 38,
    "test_notebook_runs_in_short_mode[06_cleaning.ipynb]": 29,
    "test_notebook_runs_in_short_mode[03_reproduction_and_force_tracking.ipynb]": 20,
    "test_notebook_runs_in_short_mode[08_events.ipynb]": 17,
    "test_notebook_runs_in_short_mode[07_plugging.ipynb]": 13,
    "test_position_control_alone_fails_on_the_lower_surface": 10,
}


@pytest.hookimpl(tryfirst=True)
def pytest_collection_modifyitems(config, items):
    """Heaviest files first, the ungrouped files' tests after every grouped file, heaviest
    first (:data:`HEAVY_TESTS`; a stable sort: the tests of a file keep their order;
    ``make test`` keeps this order, ``--no-loadscope-reorder``): the large indivisible
    groups start early and the one-by-one tests fill both workers' ends; the heavy files'
    tests marked ``slow``; each file's tests one ``xdist_group`` but
    :data:`UNGROUPED_FILES`'."""

    def weight(item):
        if item.path.name in UNGROUPED_FILES:
            return (True, -HEAVY_TESTS.get(item.name, 0))
        return (False, -HEAVY_FILES.get(item.path.name, 0))

    items.sort(key=weight)
    for item in items:
        if item.path.name in SLOW_FILES:
            item.add_marker(pytest.mark.slow)
        if item.path.name not in UNGROUPED_FILES:
            item.add_marker(pytest.mark.xdist_group(item.path.name))


def pytest_configure(config):
    """Compile the numba loops once, in the controlling process, before the workers start:
    they (and the subprocesses some tests start) then load them from the cache
    (``__pycache__``) instead of each compiling them (~35 s of CPU on a fresh checkout), and
    a test that interrupts a run never lands in a compilation, which defers the interrupt.
    The per-step and identification kernels compile in a second process meanwhile (the
    machine's second core)."""
    if hasattr(config, "workerinput"):  # an xdist worker: the controller did it
        return
    import subprocess
    import sys

    side = subprocess.Popen(
        [sys.executable, "-c", f"import sys; sys.path.insert(0, {str(Path(__file__).parent)!r}); "
         "import conftest; conftest.warm_step_kernels()"]
    )  # fmt: skip
    try:
        warm_generation_kernels()
    finally:
        if side.wait() != 0:
            raise RuntimeError("compiling the per-step kernels failed")


def warm_step_kernels() -> None:
    """The systems' per-step kernels (:func:`fmil_drake.systems._step_kernels.warm`, the
    force layer's) and the identification's, compiled and cached."""
    import numpy as np

    from fmil_drake.systems import _layer_kernels, _step_kernels
    from fmil_drake.world._ident_kernels import lagged_saturations

    _step_kernels.warm()
    _layer_kernels.warm()
    lagged_saturations(np.zeros(2), 0.1, 0.1, -0.8, 0.1, 0.3, np.zeros((2, 3)))


def warm_generation_kernels() -> None:
    """A refined generation around the default scenario's obstacles (whole-arm clearance,
    enhancement nodes, rollouts): every compiled loop it uses is compiled and cached."""
    from fmil_drake.diagrams.plan import generation_kwargs
    from fmil_drake.learning import ForceMotionSkill
    from fmil_drake.run.preflight import teacher_plans
    from fmil_drake.systems.skill_generator import Timeline

    s = default_scenario()
    s.demonstration.duration_s = 4.0
    plans = teacher_plans(s)[:1]
    skill = ForceMotionSkill.learn([(p.t, p.position, p.force) for p in plans], s.skill)
    timeline = Timeline(1.0, 4.0, 0.5, s.simulation.time_step)
    skill.generate(
        timeline.drawing_times(), dt=timeline.time_step, **generation_kwargs(s, skill, timeline)
    )
