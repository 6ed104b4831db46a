"""The end-to-end job, one function per stage: demonstrate -> learn -> reproduce -> evaluate.

``run(scenario, out_dir)`` is what ``fmil-drake run`` calls; each stage can also be called on its
own (notebooks, tests).  Stages write into ``out_dir`` and return plain data.
"""

from __future__ import annotations

import json
import logging
import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..geometry import onto_plane
from ..io.demonstrations import Demonstration, load_demonstration, save_demonstration
from ..io.scenario import Scenario
from ..world.scene_checks import ContactEvent
from .evaluation import (
    drawing_mask,
    observer_force_rmse,
    reproduction_metrics,
    trajectory_similarity,
)

log = logging.getLogger("fmil_drake")

#: The contract's metric keys (shared/CONTRACT.md), in report order.
METRIC_KEYS = (
    "observer_force_rmse_N",
    "trajectory_similarity_m",
    "learning_time_s",
    "generation_time_s",
    "enhancement_nodes",
    "tip_path_error_m",
    "force_tracking_rmse_N",
    "contact_fraction",
    "joint_tracking_error_max_rad",
    "min_obstacle_distance_m",
    "max_torque_ratio",
    "realtime_factor",
    "reproduction_force_estimate_rmse_N",
    "shape_preservation_m",
    "clearance_by_nodes_m",
    "max_contact_force_N",
    "surface_estimate",
    "drag_estimate",
    "protective_stops",
    "events",
    "status",
    "failures",
)


def _phase(progress, label: str):
    """A per-phase progress callback ``(t, total)`` from ``progress(label, t, total)``."""
    if progress is None:
        return None
    return lambda t, total: progress(label, t, total)


def _record_one(task: tuple) -> tuple[Demonstration, list[ContactEvent]]:
    """One demonstration and its contact watch (a Dask task of :func:`record_demonstrations`:
    top level, plain data in and out)."""
    from ..diagrams.demonstration import record_demonstration
    from ..world.scene import make_plant_model
    from ..world.scene_checks import SceneProbe, contact_events
    from ..world.trajectory import ChainKinematics

    scenario, i, progress = task
    model = make_plant_model(scenario.cell())
    kin = ChainKinematics.from_plant(model, model.GetFrameByName("tool_tip"))
    d, logs = record_demonstration(scenario, i, progress=progress)
    log.info("demonstration %d: done, %.1fx real time", i + 1, logs.realtime_factor)
    from ..io.scenario import teaching_scenario

    events = contact_events(
        SceneProbe(teaching_scenario(scenario).cell()),
        d.t,
        d.q,
        logs.data["tau_ext_true"],
        kin,
        scenario.checks.path_stride_s,
    )
    return d, events


def _inside_dask_worker() -> bool:
    """Whether this runs in a Dask worker (a sweep's task): no cluster of its own there."""
    try:
        from distributed import get_worker

        get_worker()
        return True
    except (ImportError, ValueError):
        return False


def record_demonstrations(
    scenario: Scenario, progress=None, workers: int | None = None
) -> list[tuple[Demonstration, list[ContactEvent]]]:
    """Record the scenario's demonstrations (or load the given ``.npz``) and watch their
    contacts: each demonstration with the contacts other than tool tip - surface seen while it
    was recorded (:func:`~fmil_drake.world.scene_checks.contact_events`).

    With ``workers`` > 1 the demonstrations are simulated in parallel, one Dask task each
    (:func:`fmil_drake.run.executor.map_ordered`, a loopback LocalCluster of that many
    processes, at most one per demonstration); each is deterministic in the scenario and its
    recording index, so the result is the same for any number of workers
    (``tests/test_demonstrations_parallel.py``).  The default (None or 1) runs them in this
    process: worker processes re-import a calling script, which then needs the usual
    ``if __name__ == "__main__":`` guard.  The command line runs them in parallel.
    """
    from ..world.scene_checks import SceneProbe, contact_events

    shape = scenario.demonstration.shape
    if shape.endswith(".npz"):
        d = load_demonstration(shape)
        return [
            (
                d,
                contact_events(
                    SceneProbe(scenario.cell()), d.t, d.q, stride_s=scenario.checks.path_stride_s
                ),
            )
        ]
    from ..io.scenario import task_of

    n = scenario.demonstration.n_demos
    log.info(
        "%d demonstration(s) of the %s task: %s, recordings 0-%d (%.0f s each)",
        n,
        scenario.task,
        task_of(scenario).demonstration_label(scenario),
        n - 1,
        scenario.demonstration.duration_s,
    )
    if n == 1 or workers is None or workers <= 1 or _inside_dask_worker():
        out = [
            _record_one((scenario, i, _phase(progress, f"demonstration {i + 1}")))
            for i in range(n)
        ]
    else:
        import tempfile

        from .executor import map_ordered

        with tempfile.TemporaryDirectory(prefix="fmil-drake-") as tmp:
            # The identified model (if the observer needs one) once here, handed to the
            # workers as a file, not identified in every worker.
            scenario = with_identified_model(scenario, Path(tmp))
            out = map_ordered(_record_one, [(scenario, i, None) for i in range(n)], workers)
    for i, (_, events) in enumerate(out):
        for e in events:
            log.warning("demonstration %d: %s", i + 1, e.describe())
    return out


def demonstrate(
    scenario: Scenario, out_dir: Path | None = None, progress=None, workers: int | None = None
) -> list[Demonstration]:
    """Record the scenario's demonstrations (or load the given ``.npz``); write them and Fig. 3.

    ``demonstration.shape`` is a LASA shape name (the teacher draws its first ``n_demos`` human
    recordings) or the path of a recorded demonstration file.
    """
    demos = [d for d, _ in record_demonstrations(scenario, progress, workers)]
    if out_dir is not None:
        _write_demonstrations(demos, Path(out_dir))
    return demos


def _write_demonstrations(demos: list[Demonstration], out_dir: Path, failures=None) -> None:
    from .plots import plot_force_estimation

    out_dir.mkdir(parents=True, exist_ok=True)
    for d in demos:
        save_demonstration(d, out_dir / f"demo_{d.shape}_{d.recording}.npz")
    plot_force_estimation(demos, out_dir / "force_estimation.png", failures)


def check_demonstrations(scenario: Scenario, recorded) -> tuple[list[dict], list[dict]]:
    """The demonstrations' verdict: ``(failures, contacts)`` over all of them."""
    from ..world.scene import make_plant_model
    from .verdict import demonstration_failures

    effort = make_plant_model(scenario.cell()).GetEffortUpperLimits()
    failures, contacts = [], []
    for i, (d, events) in enumerate(recorded):
        failures += demonstration_failures(d, events, effort, scenario.checks, i)
        contacts += [{"phase": f"demonstration {i + 1}", **e.as_dict()} for e in events]
    return failures, contacts


def demonstrate_job(
    scenario: Scenario, out_dir: Path, progress=None, workers: int | None = None
) -> dict:
    """``fmil-drake demonstrate``: check, record, verdict, and write the demonstrations,
    Fig. 3 and ``demonstration_metrics.json`` into a :class:`RunFolder`."""
    from ..io.run_folder import RunFolder
    from ..io.scenario import resolve_scenario
    from ..io.typed_yaml import to_dict
    from .preflight import check_scenario

    folder = RunFolder(out_dir)
    check_scenario(scenario)
    scenario = resolve_scenario(scenario)  # once: what the run uses, run.json records
    with folder as work:
        recorded = record_demonstrations(with_identified_model(scenario, work), progress, workers)
        demos = [d for d, _ in recorded]
        failures, contacts = check_demonstrations(scenario, recorded)
        _write_demonstrations(demos, work, failures)
        metrics = {
            "observer_force_rmse_N": observer_force_rmse(demos),
            "sensing_profile": scenario.sensing.profile,
            "control_period_s": scenario.control_period_s,
            "n_demos": len(demos),
            "unintended_contacts": contacts,
            "status": "failed" if failures else "ok",
            "failures": failures,
        }
        _write_json(work / "demonstration_metrics.json", metrics)
        folder.commit(metrics["status"], to_dict(scenario))
    return metrics


def learn(scenario: Scenario, demos: list[Demonstration]):
    """Learn the force-motion skill from the demonstrations' measured tip path and estimated
    pressing force (never the ground truth).  Returns ``(skill, learning_time_s)``.

    The estimate is the Kalman filter's output at the control period, held on the plant's
    grid (a staircase of 8 samples per value at the CB3's 125 Hz); it is learned as the linear
    interpolation of its samples (:func:`~fmil_drake.learning.dmp.first_order_hold`: the
    forcing target differentiates it twice, and the held steps' spikes made the learned CB3
    force deviate from the demonstrations' mean by 3.3 N RMS, 1.2 N with the interpolation).
    Under ``ideal`` (1 kHz, the plant's own rate) it is the estimate itself."""
    from ..learning import ForceMotionSkill
    from ..learning.dmp import first_order_hold

    arrays = [(d.t, d.tip_position, first_order_hold(d.pressing_force)) for d in demos]
    start = time.perf_counter()
    skill = ForceMotionSkill.learn(arrays, scenario.skill)
    return skill, time.perf_counter() - start


@dataclass
class Reproduction:
    """A simulated reproduction and what the metrics are computed from."""

    diagram: object  # ReproductionDiagram
    logs: object  # ReproductionLogs
    tip: np.ndarray  # (T, 3) simulated pen tip (FK of q)
    reference_q: np.ndarray  # (T, n) the controller's joint reference
    drawing: np.ndarray  # (T,) drawing-phase mask
    obstacle_t: np.ndarray
    obstacle_distance: np.ndarray  # (K,) min signed distance robot/pen - obstacles over time
    metrics: dict
    #: Contacts other than tool tip - surface during the run (the contact watch).
    contacts: list = field(default_factory=list)
    #: (T,) True while such a contact lasts: the sensorless estimate is contaminated.
    contaminated: np.ndarray | None = None
    #: What the task's success measures were computed from (fmil_drake.tasks.TaskRun).
    task_run: object = None
    #: What the skill asked at the logs' times (:func:`desired_path_and_force`).
    path: np.ndarray | None = None
    desired_force: np.ndarray | None = None


#: Distances beyond this (m) are not queried for the obstacle-distance plot (shown at it).
OBSTACLE_PLOT_RANGE_M = 1.0


def _obstacle_distances(probe, t: np.ndarray, q: np.ndarray, d_min: float, stride_s: float):
    """Signed distance from the robot and pen to the nearest obstacle along the run: a series
    every ``stride_s`` (for the plot), and the exact smallest value wherever it falls below
    ``d_min`` (every sample checked there, :func:`~fmil_drake.world.scene_checks.sweep_path`)."""
    from ..world.scene_checks import sweep_path

    if not probe.scene.obstacles:
        return np.zeros(0), np.zeros(0), None
    every = max(1, int(round(stride_s / max(np.median(np.diff(t)), 1e-9))))
    idx = np.arange(0, len(t), every)
    out = np.array(
        [
            min(
                (
                    d
                    for _, _, target, d in probe.pairs(q[i], OBSTACLE_PLOT_RANGE_M)
                    if target != "surface"
                ),
                default=OBSTACLE_PLOT_RANGE_M,
            )
            for i in idx
        ]
    )
    close = sweep_path(probe, t, q, {"surface": -np.inf, "obstacles": d_min}, stride_s)
    exact = min(
        [a.distance for (_, target), a in close.items() if target != "surface"], default=None
    )
    return t[idx], out, exact


def reproduce(
    scenario: Scenario, skill, progress=None, meshcat=None, check: bool = True
) -> Reproduction:
    """Build and simulate the reproduction diagram; compute its metrics and verdict.

    With ``check`` (the default) the planned joint path is checked before simulating
    (:func:`~fmil_drake.run.preflight.check_reproduction_plan`: raises ``SceneCheckError``).
    ``progress(t, total)``, if given, is called as the simulation advances; ``meshcat`` (a
    ``pydrake.geometry.Meshcat``) shows the simulation live.  ``metrics`` holds ``status``
    and ``failures`` (:func:`~fmil_drake.run.verdict.reproduction_failures`)."""
    from ..diagrams.plan import plan_reproduction
    from ..diagrams.reproduction import (
        build_reproduction,
        real_board_scenario,
        reproduction_station,
        simulate_reproduction,
    )
    from ..errors import UnreachableError
    from ..io.scenario import scenario_label, task_of
    from ..learning import ObstacleAvoidanceError
    from ..tasks import TaskRun
    from ..world.scene_checks import Finding, SceneCheckError, SceneProbe, contact_events
    from .preflight import check_reproduction_plan
    from .verdict import reproduction_failures

    try:
        plan = plan_reproduction(scenario, skill)
        rd = build_reproduction(reproduction_station(scenario, plan), plan, meshcat)
    except ObstacleAvoidanceError as e:
        raise SceneCheckError(
            scenario_label(scenario), [_avoidance_finding(scenario, e)]
        ) from None
    except UnreachableError as e:  # the generalized path leaves the workspace
        raise SceneCheckError(
            scenario_label(scenario),
            [
                Finding(
                    "reachability",
                    task_of(scenario).reproduction_field(scenario),
                    f"the reproduced skill's path is out of the UR5's reach: {e}",
                )
            ],
        ) from None
    real = real_board_scenario(scenario)
    probe = SceneProbe(real.cell())
    # Obstacles that appear while the skill runs: in the plant from the start, not in the
    # plan (nor its checks); the clearance counts them from their time on.
    from ..io.events import appearing_obstacles, with_appeared

    seen = with_appeared(real)
    world_probe = probe if seen is None else SceneProbe(seen.cell())
    g = rd.generator.generated
    shape = shape_preservation(g, scenario)
    if check and shape is not None and shape > scenario.checks.max_shape_deviation_m:
        raise SceneCheckError(scenario_label(scenario), [_detour_finding(scenario, g, shape)])
    if check:
        check_reproduction_plan(scenario, rd, probe)
    logs = simulate_reproduction(rd, progress)
    t = logs.t
    n = rd.joint_trajectory.num_joints
    q = logs.data["state"][:, :n]
    _, tip = rd.kinematics.fk(q)
    path, desired_force = desired_path_and_force(rd, logs)
    drawing = drawing_mask(t, rd.timeline.drawing_start, rd.timeline.drawing_end)
    truth = logs.data["truth"]
    in_contact = truth[:, 5] > 0.5
    effort = np.asarray(scenario.rbfnn.effort_limits)
    q_ref = logs.data["reference"][:, :n]
    metrics = reproduction_metrics(
        t,
        drawing,
        q,
        q_ref,
        tip,
        path,
        truth[:, 3],
        in_contact,
        desired_force,
        logs.data["tau_applied"],
        effort,
    )
    # In the board's plane: what was drawn (the offset along the normal is the force layer's
    # doing on an uncertain surface; tip_path_error_m includes it).
    P = np.eye(3) - np.outer(scenario.board_normal, scenario.board_normal)
    in_plane = np.linalg.norm((tip - path) @ P, axis=1)
    metrics["tip_path_in_plane_error_m"] = float(in_plane[drawing].mean())
    cfg = scenario.checks
    ot, od, exact = _obstacle_distances(probe, t, q, scenario.d_min_m, cfg.path_stride_s)
    if seen is not None:  # from the first appearance on, against the world's obstacles
        after = t >= appearing_obstacles(scenario.events)[0][0] - 1e-9
        ot2, od2, exact2 = _obstacle_distances(
            world_probe, t[after], q[after], scenario.d_min_m, cfg.path_stride_s
        )
        keep = ot < t[after][0] if after.any() else np.ones(len(ot), bool)
        ot, od = np.concatenate([ot[keep], ot2]), np.concatenate([od[keep], od2])
        exact = min((v for v in (exact, exact2) if v is not None), default=None)
    metrics["min_obstacle_distance_m"] = (
        None if not od.size else float(min(od.min(), exact if exact is not None else np.inf))
    )
    metrics["realtime_factor"] = logs.realtime_factor
    # The switching delta-modification: how often each joint's leak switched on, and for
    # what fraction of the controller's updates it was on.
    if "leak" in logs.data:  # (an RBFNN controller)
        leak = logs.data["leak"][-1]
        # Updates counted by the last sample of the leak log (10 Hz, taken before that
        # instant's own update): one per period.
        updates = max(1, int(round(logs.weights_t[-1] / rd.controller.period_s)))
        metrics["rbfnn_leak_switches"] = [int(x) for x in leak[:n]]
        metrics["rbfnn_leak_on_fraction"] = [float(x) / updates for x in leak[n : 2 * n]]
    else:
        metrics["rbfnn_leak_switches"] = metrics["rbfnn_leak_on_fraction"] = None
    metrics["generation_time_s"] = rd.generation_time_s
    g = rd.generator.generated
    metrics["enhancement_nodes"] = int(skill.enhancement_nodes)
    metrics["avoidance_enhancement_nodes"] = int(g.enhancement_nodes)
    metrics["path_min_obstacle_distance_m"] = (
        None if g.min_obstacle_distance is None else float(g.min_obstacle_distance)
    )
    metrics["clearance_by_nodes_m"] = (
        [float(h.metric) for h in g.avoidance_history] if g.avoidance_history else None
    )
    metrics["shape_preservation_m"] = shape_preservation(g, scenario)
    metrics.update(rhythm_measures(skill, g))
    # The stricter measures: over the whole drawing, the obstacles' neighbourhood included
    # (shape_preservation_m leaves out what lies near them: a detour that deletes a loop
    # there reads small on it).
    dev = (
        None
        if g.unrefined_position is None
        else np.linalg.norm(g.position - g.unrefined_position, axis=1)
    )
    metrics["detour_deviation_mean_m"] = None if dev is None else float(dev.mean())
    metrics["detour_deviation_max_m"] = None if dev is None else float(dev.max())
    # The sensorless estimate where it closes the loop (the assumed normal, as the layer uses).
    estimate = (
        logs.data["force_filtered"] @ task_of(scenario).contact_direction(scenario)
        - logs.data["tare"][:, 1]
    )  # less the layer's re-tare (0 without one)
    on = drawing & in_contact
    err = (estimate - truth[:, 3])[on]
    metrics["reproduction_force_estimate_rmse_N"] = (
        float(np.sqrt(np.mean(err**2))) if err.size else None
    )
    metrics["reproduction_force_estimate_max_error_N"] = (
        float(np.abs(err).max()) if err.size else None
    )
    events = contact_events(
        world_probe, t, q, logs.data["contact_forces"], rd.kinematics, cfg.path_stride_s
    )
    contaminated = np.zeros(len(t), bool)
    for e in events:
        log.warning("reproduction: %s", e.describe())
        contaminated[(t >= e.t_start) & (t <= e.t_end)] = True
    after = t >= t[0] + 1.0
    series = {
        "t": t,
        "drawing": drawing,
        "in_contact": in_contact,
        "force_error": truth[:, 3] - desired_force,
        "torque": logs.data["tau_applied"],
        "effort": effort,
        "joint_error": np.where(after[:, None], q_ref - q, np.nan),
        "tip_error": np.where(drawing, in_plane, np.nan),
        "obstacle_t": ot,
        "obstacle_distance": od,
    }
    failures = reproduction_failures(
        metrics, series, events, cfg, scenario.d_min_m, scenario.reproduction_force_goal_N
    )
    from .evaluation import event_measures

    metrics["events"] = event_measures(
        scenario.events,
        t,
        drawing,
        series["force_error"],
        ot,
        od,
        cfg.event_recovery_s,
        rd.plan.control_period_s,
        replans=getattr(rd.online, "replans", None),
    )
    from .evaluation import replan_latency_failures

    replan = getattr(rd.plan.online, "replan", None)
    failures += replan_latency_failures(
        metrics["events"], None if replan is None else replan.latency_s
    )
    failures += force_layer_measures(metrics, rd, logs, scenario, real, truth, t)
    # The task's own success measures and checks (fmil_drake.tasks); the shared checks they
    # replace are left out.
    task = task_of(scenario)
    failures = [f for f in failures if f["check"] not in task.replaced_checks]
    surface_center, surface_normal = task.contact_surface(real)
    run = TaskRun(
        scenario=scenario,
        t=t,
        active=drawing,
        tip=tip,
        path=path,
        normal_force=truth[:, 3],
        in_contact=in_contact,
        desired_force=desired_force,
        surface_center=np.asarray(surface_center, float),
        surface_normal=np.asarray(surface_normal, float),
        contact=logs.contact,
    )
    task_measures = task.measures(run)
    metrics.update(task_measures)
    metrics["task_measures"] = sorted(task_measures)
    failures += task.failures(run, task_measures)
    metrics["status"] = "failed" if failures else "ok"
    metrics["failures"] = failures
    metrics["unintended_contacts"] = [{"phase": "reproduction", **e.as_dict()} for e in events]
    return Reproduction(
        rd,
        logs,
        tip,
        q_ref,
        drawing,
        ot,
        od,
        metrics,
        events,
        contaminated,
        run,
        path=path,
        desired_force=desired_force,
    )


def desired_path_and_force(rd, logs) -> tuple[np.ndarray, np.ndarray]:
    """What the skill asked at the logs' times: the tip path (T, 3; on the assumed surface
    where the task draws on one) and the pressing force (T,): the plan's samples, or what the
    online skill generated in the loop."""
    t = logs.t
    if "online_tip_motion" not in logs.data:
        return rd.path[rd.timeline.index(t)], rd.generator.sample("force", t)
    p = logs.data["online_tip_motion"][:, :3]
    surface = rd.plan.online.surface
    if surface is not None:
        c, n = (np.asarray(v, float) for v in surface)
        p = onto_plane(p, c, n)
    return p, logs.data["online_desired_force"][:, 0]


def force_layer_measures(
    metrics: dict, rd, logs, scenario: Scenario, real: Scenario, truth: np.ndarray, t: np.ndarray
) -> list[dict]:
    """The force layer's own measures into ``metrics`` (``max_contact_force_N``,
    ``surface_estimate``, ``drag_estimate``, ``protective_stops``), and its failures: a protective
    stop, and a tare taken while the tool touched the surface (the truth, evaluation only)."""
    from ..world.scene import board_pose
    from .verdict import failure

    force = truth[:, 3]
    metrics["max_contact_force_N"] = float(force.max()) if len(force) else 0.0
    out = []
    stop = logs.data["protective"][-1]
    stops = []
    if stop[0] > 0.5:
        stops.append({"t_s": float(stop[1]), "force_N": float(stop[2])})
        out.append(
            failure(
                "protective_stop",
                float(stop[2]),
                rd.layer_force_limit_N,
                f"the force estimate reached {stop[2]:.1f} N, past the layer's "
                f"limit of {rd.layer_force_limit_N:.1f} N: it retracted",
                stop[1],
            )
        )
    metrics["protective_stops"] = stops
    metrics["protective_stop_s"] = stops[0]["t_s"] if stops else None
    # The surface the layer estimated, against the assumed and the real one (depth along the
    # assumed normal n: the plane's offset is the depth at the assumed centre, positive
    # nearer, as reproduction.board_offset_m; its tilt from its slopes).
    c, n = np.asarray(scenario.board.center, float), scenario.board_normal
    R = board_pose(c, n).rotation().matrix()
    plane = logs.data["plane"][-1]
    theta = plane[:3]
    n_real = np.asarray(real.board.normal, float)
    n_real = n_real / np.linalg.norm(n_real)
    off_real = float((np.asarray(real.board.center, float) - c) @ n_real / (n @ n_real))
    true = np.array(
        [-off_real, (R[:, 0] @ n_real) / (n @ n_real), (R[:, 1] @ n_real) / (n @ n_real)]
    )
    used = rd.layer.admittance.estimates_surface
    err = None
    if used:
        uv = (rd.path - c) @ R[:, :2]
        err = float(np.abs(np.c_[np.ones(len(uv)), uv] @ (theta - true)).max())
    metrics["surface_estimate"] = {
        "used": bool(used),
        "samples": int(plane[12]),
        "offset_m": float(-theta[0]) if used else None,
        "tilt_deg": float(np.degrees(np.arctan(np.hypot(theta[1], theta[2])))) if used else None,
        "slope_u": float(theta[1]) if used else None,
        "slope_v": float(theta[2]) if used else None,
        "assumed_offset_m": 0.0,
        "assumed_tilt_deg": 0.0,
        "true_offset_m": off_real,
        "true_tilt_deg": float(np.degrees(np.arccos(min(1.0, abs(n @ n_real))))),
        "max_depth_error_m": err,
        # The re-tare near the surface: how much the first tare's bias was off (N; a first
        # tare taken in contact shows here), None where none was taken.
        "retare_shift_N": (
            float(logs.data["tare"][-1, 6]) if logs.data["tare"][-1, 0] >= 3 else None
        ),
    }
    # The drag's friction coefficient the layer estimated (against the materials', for
    # evaluation only: the loop never reads it).
    drag = logs.data["drag"][-1]
    metrics["drag_estimate"] = {
        "used": rd.layer.admittance.estimates_drag,
        "friction_coefficient": float(drag[0]) if drag[1] > 0 else None,
        "updates": int(drag[1]),
        "true_friction_coefficient": rd.tool_friction,
    }
    metrics["surface_offset_m"] = metrics["surface_estimate"]["offset_m"]
    metrics["surface_tilt_deg"] = metrics["surface_estimate"]["tilt_deg"]
    metrics["surface_estimate_error_m"] = err
    tare = scenario.sensing_parameters.tare_s
    if tare > 0:
        before = (t <= tare) & (force > rd.layer.admittance.contact_threshold_N)
        if before.any():
            k = int(np.argmax(before))
            out.append(
                failure(
                    "tare_in_contact",
                    float(force[before].max()),
                    0.0,
                    f"the tool touched the surface at {t[k]:.2f} s, before the "
                    f"force estimate was tared at {tare:.2f} s: the tare took "
                    "part of the contact force for its bias",
                    t[k],
                )
            )
    return out


def rhythm_measures(skill, g) -> dict:
    """A skill with a rhythm (``skill.rhythm.enabled``): the learned loop's period and
    radius, and the turns the generated motion makes around its carrier (None without)."""
    r = getattr(skill, "rhythm", None)
    if r is None or g.carrier is None:
        return {k: None for k in RHYTHM_KEYS}
    from ..learning.rhythmic import loop_turns

    period = 2.0 * np.pi / r.omega
    return {
        "rhythm_period_s": float(period),
        "rhythm_loop_radius_m": float(r.loop_radius),
        "rhythm_turns": loop_turns(g.position - g.carrier, period, float(g.t[1] - g.t[0])),
    }


#: The rhythm's measures in metrics.json (:func:`rhythm_measures`).
RHYTHM_KEYS = ("rhythm_period_s", "rhythm_loop_radius_m", "rhythm_turns")


def shape_preservation(g, scenario: Scenario) -> float | None:
    """Mean distance (m) between the refined and the unrefined tip path over the samples
    farther than d_min_m + 0.02 m from every obstacle's (envelope's) surface, on both paths
    (None without obstacles or refinement)."""
    if g.unrefined_position is None or not scenario.obstacles:
        return None
    from ..io.scenario import obstacle_covers
    from ..learning.obstacles import Sphere, surface_distances

    spheres = [Sphere(np.asarray(c, float), r) for c, r in obstacle_covers(scenario.obstacles)[0]]
    limit = scenario.d_min_m + SHAPE_BAND_M
    far = (surface_distances(g.unrefined_position, spheres) > limit).all(axis=1) & (
        surface_distances(g.position, spheres) > limit
    ).all(axis=1)
    if not far.any():
        return None
    return float(np.linalg.norm(g.position - g.unrefined_position, axis=1)[far].mean())


#: shape_preservation_m counts the samples farther than d_min_m + this from every obstacle.
SHAPE_BAND_M = 0.02


def _detour_finding(scenario: Scenario, g, shape: float):
    """The detour that keeps d_min redraws the shape: which body needs it, and how much."""
    from ..world.scene_checks import Finding

    w = g.unrefined_worst
    return Finding(
        "obstacle_clearance",
        f"obstacles[{w.obstacle}]",
        f"keeping the {w.body} d_min_m {scenario.d_min_m * 1e3:.0f} mm + "
        f"reproduction.clearance_margin_m {scenario.reproduction.clearance_margin_m * 1e3:.0f} mm "
        f"from obstacles[{w.obstacle}] (the learned path brings it to {w.distance * 1e3:.1f} mm "
        f"at t = {g.unrefined_worst_t:.2f} s of the drawing) needs the drawing moved by "
        f"{shape * 1e3:.1f} mm on average away from the obstacles (shape_preservation_m; "
        f"checks.max_shape_deviation_m {scenario.checks.max_shape_deviation_m * 1e3:.0f} mm): "
        "the shape would not be kept",
        shape,
        scenario.checks.max_shape_deviation_m,
        g.unrefined_worst_t,
    )


def _avoidance_finding(scenario: Scenario, e: Exception):
    """The refinement could not clear the obstacles: which d_min, which margin."""
    from ..world.scene_checks import Finding

    margin = scenario.reproduction.clearance_margin_m
    dist = getattr(e, "distance", None)
    body, ob, t = (getattr(e, k, None) for k in ("body", "obstacle", "t"))
    end = getattr(e, "end", None)
    if dist is not None and body is not None and end is not None:
        kept = (
            f"at the drawing's {end} (where every path starts or ends) the {body} is "
            f"{dist * 1e3:.1f} mm from obstacles[{ob}]"
        )
    elif dist is not None and body is not None:
        when = "" if t is None else f" at t = {t:.2f} s of the drawing"
        how = (
            "the best detour of the path"
            if getattr(e, "required", None) is not None
            else "the BLS refinement"
        )
        kept = f"{how} leaves the {body} {dist * 1e3:.1f} mm from obstacles[{ob}]{when}"
    else:
        kept = str(e)
    fld = f"obstacles[{ob}]" if ob is not None else "obstacles"
    need = scenario.d_min_m + margin
    target = getattr(e, "required", None)
    # (the detour's target keeps skill.detour.target_margin_m more, for the nodes' fit)
    aim = (
        f" (the detour aims at {target * 1e3:.1f} mm, skill.detour.target_margin_m more)"
        if target is not None and target > need + 1e-9
        else ""
    )
    return Finding(
        "obstacle_clearance",
        fld,
        f"the skill's path cannot be refined clear of the obstacles: {kept}; the "
        f"whole arm and tool must keep d_min_m {scenario.d_min_m * 1e3:.0f} mm + "
        f"reproduction.clearance_margin_m {margin * 1e3:.0f} mm (measured on "
        f"the obstacles' sphere covers){aim}",
        dist,
        need,
    )


def _write_json(path: Path, data: dict) -> None:
    path.write_text(json.dumps(jsonable(data), indent=2) + "\n")


def run(
    scenario: Scenario, out_dir: str | Path, progress=None, workers: int | None = None
) -> dict:
    """Check, demonstrate, learn, reproduce and evaluate one scenario; write it to ``out_dir``.

    Order of work: ``out_dir`` is validated and the scenario checked before any simulation
    (:func:`~fmil_drake.run.preflight.check_scenario`: ``SceneCheckError``, an ``InputError``);
    the run is written into a temporary sibling folder that replaces ``out_dir`` only when
    complete (:class:`~fmil_drake.io.run_folder.RunFolder`; ``run.json`` last).  Demonstrations
    that fail their own checks stop the run before learning: ``metrics.json`` then holds the
    demonstrations' measures with ``status: failed``.

    Writes ``metrics.json`` (every key of the contract, plus a few more), the demonstrations,
    ``skill.npz``, ``reproduction_log.npz``, the plots, ``replay.html`` (a self-contained
    Meshcat replay; skipped with a warning where Meshcat may not run), ``report.md`` and
    ``run.json``.  Returns the metrics; ``metrics["status"]`` is the verdict.
    ``progress(phase, t, total)``, if given, reports the simulations' progress; ``workers``:
    processes for the demonstrations (:func:`record_demonstrations`).
    """
    from ..io.run_folder import RunFolder
    from ..io.scenario import resolve_scenario
    from ..io.typed_yaml import to_dict
    from .preflight import check_scenario

    folder = RunFolder(out_dir)
    check_scenario(scenario)
    scenario = resolve_scenario(scenario)  # once: what the run uses, run.json records
    with folder as work:
        metrics = _run_into(scenario, work, progress, workers)
        folder.commit(metrics["status"], to_dict(scenario))
    return metrics


def with_identified_model(scenario: Scenario, out_dir: Path) -> Scenario:
    """Where the observer's friction compensation is to be identified and no model file is
    given: identify it first (``fmil-drake identify``'s excitation and fit), write it to
    ``out_dir/friction_model.json`` and return a copy of the scenario that reads it (so that
    parallel demonstrations need not identify again).  Otherwise ``scenario`` itself."""
    import copy

    from ..world.identification import identified_model

    p = scenario.sensing_parameters
    if p.friction_compensation != "identified" or not p.has_friction or p.friction_model_file:
        return scenario
    log.info(
        "identifying the friction and payload model (free-space excitation, %.0f s)",
        scenario.identification.duration_s,
    )
    data = identified_model(scenario.identification_slice())
    path = Path(out_dir) / "friction_model.json"
    _write_json(path, data)
    s = copy.deepcopy(scenario)
    s.sensing.friction_model_file = str(path)
    return s


def _run_into(scenario: Scenario, out_dir: Path, progress, workers=None) -> dict:
    from ..io.scenario import task_of
    from .plots import plot_reproduction
    from .replay import ReplayError, write_replay
    from .report import write_report

    title = f"fmil-drake run: {scenario.task}, {task_of(scenario).demonstration_label(scenario)}"
    scenario = with_identified_model(scenario, out_dir)
    recorded = record_demonstrations(scenario, progress, workers)
    demos = [d for d, _ in recorded]
    demo_failures, demo_contacts = check_demonstrations(scenario, recorded)
    _write_demonstrations(demos, out_dir, demo_failures)
    settings = {
        "sensing_profile": scenario.sensing.profile,
        "control_period_s": scenario.control_period_s,
        "d_min_m": scenario.d_min_m,
        "force_goal_N": scenario.reproduction_force_goal_N,
        "controller": scenario.reproduction.controller,
    }

    def failed(failures, stage):
        for f in failures:
            log.error("%s check failed: %s", stage, f["detail"])
        metrics = (
            {k: None for k in METRIC_KEYS}
            | {
                "observer_force_rmse_N": observer_force_rmse(demos),
                "events": [],
                "status": "failed",
                "failures": failures,
                "stage": stage,
                "unintended_contacts": demo_contacts,
            }
            | settings
        )
        _write_json(out_dir / "metrics.json", metrics)
        write_report(out_dir, metrics, title)
        return metrics

    if demo_failures:
        return failed(demo_failures, "demonstration")
    log.info("learning the skill from %d demonstration(s)", len(demos))
    try:
        skill, learning_time = learn(scenario, demos)
    except ValueError as e:  # what was demonstrated cannot be learned (e.g. no loop)
        return failed(
            [
                {
                    "check": "learning",
                    "value": None,
                    "limit": None,
                    "detail": f"the skill could not be learned from the demonstrations: {e}",
                }
            ],
            "learning",
        )
    skill.save(out_dir / "skill.npz")
    log.info(
        "reproducing (%s RBFNN controller, force control %s)",
        scenario.reproduction.controller,
        "on" if scenario.reproduction.force_control else "off",
    )
    rep = reproduce(scenario, skill, _phase(progress, "reproduction"))
    m = rep.metrics
    g = rep.diagram.generator.generated
    metrics = {
        "observer_force_rmse_N": observer_force_rmse(demos),
        "trajectory_similarity_m": trajectory_similarity(g.position, demos),
        "learning_time_s": learning_time,
        **{k: m[k] for k in METRIC_KEYS if k in m},
    }
    metrics = {k: metrics[k] for k in METRIC_KEYS} | {
        "reproduction_force_estimate_max_error_N": m["reproduction_force_estimate_max_error_N"],
        "tip_path_in_plane_error_m": m["tip_path_in_plane_error_m"],
        "avoidance_enhancement_nodes": m["avoidance_enhancement_nodes"],
        "rbfnn_leak_switches": m["rbfnn_leak_switches"],
        "rbfnn_leak_on_fraction": m["rbfnn_leak_on_fraction"],
        "path_min_obstacle_distance_m": m["path_min_obstacle_distance_m"],
        "detour_deviation_mean_m": m["detour_deviation_mean_m"],
        "detour_deviation_max_m": m["detour_deviation_max_m"],
        **{k: m[k] for k in RHYTHM_KEYS},
        **settings,
        "simulated_s": float(rep.logs.sim_time_s),
        "task": scenario.task,
        **{k: m[k] for k in m["task_measures"]},
        "stage": "reproduction",
        "unintended_contacts": demo_contacts + m["unintended_contacts"],
    }
    for f in metrics["failures"]:
        log.error("check failed: %s: %s", f["check"], f["detail"])
    # The plan and the logs first: metrics.json never sits beside a missing or partial log.
    rep.diagram.plan.save(out_dir / "plan.npz")
    np.savez_compressed(
        out_dir / "reproduction_log.npz",
        t=rep.logs.t,
        **rep.logs.data,
        weights_t=rep.logs.weights_t,
        tip=rep.tip,
        desired_force=rep.desired_force,
        path=rep.path,
        plan_path=rep.diagram.path,
        obstacle_t=rep.obstacle_t,
        obstacle_distance=rep.obstacle_distance,
        estimate_contaminated=rep.contaminated,
    )
    _write_json(out_dir / "metrics.json", metrics)
    plot_reproduction(scenario, demos, rep, out_dir)
    task_of(scenario).plots(rep.task_run, {k: m[k] for k in m["task_measures"]}, out_dir)
    n = rep.diagram.joint_trajectory.num_joints
    try:
        # The task's trace: ink where the pen draws and really touches the board; the
        # wiped area for cleaning.
        mask, width = task_of(scenario).replay_trace(rep.task_run)
        write_replay(
            scenario,
            rep.logs.t,
            rep.logs.data["state"][:, :n],
            rep.tip,
            mask,
            out_dir / "replay.html",
            ink_width_m=width,
        )
    except ReplayError as e:  # e.g. DRAKE_ALLOW_NETWORK without "meshcat"
        log.warning("no replay.html: %s", e)
    write_report(out_dir, metrics, title)
    return metrics


def jsonable(d):
    """``d`` with numpy scalars as Python numbers and non-finite floats as None (JSON)."""
    if isinstance(d, dict):
        return {k: jsonable(v) for k, v in d.items()}
    if isinstance(d, (list, tuple)):
        return [jsonable(v) for v in d]
    if isinstance(d, (np.floating, float)):
        return float(d) if math.isfinite(d) else None
    if isinstance(d, np.integer):
        return int(d)
    if isinstance(d, np.bool_):
        return bool(d)
    return d
