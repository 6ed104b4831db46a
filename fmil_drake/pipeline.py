"""The end-to-end job, one function per stage: demonstrate -> learn -> reproduce -> evaluate.

``run(scenario, out_dir)`` is what ``fmil-drake run`` calls; each stage can also be called on its
own (notebooks, tests).  Stages write into ``out_dir`` and return plain data.
"""
from __future__ import annotations

import json
import logging
import math
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .demonstrations import Demonstration, load_demonstration, save_demonstration
from .errors import InputError
from .evaluation import (drawing_mask, observer_force_rmse, reproduction_metrics,
                         trajectory_similarity)
from .scenario import Scenario

log = logging.getLogger("fmil_drake")

#: The contract's metric keys (shared/CONTRACT.md), in report order.
METRIC_KEYS = ("observer_force_rmse_N", "trajectory_similarity_m", "learning_time_s",
               "generation_time_s", "enhancement_nodes", "tip_path_error_m",
               "force_tracking_rmse_N", "contact_fraction", "joint_tracking_error_max_rad",
               "min_obstacle_distance_m", "max_torque_ratio", "realtime_factor")


def _phase(progress, label: str):
    """A per-phase progress callback ``(t, total)`` from ``progress(label, t, total)``."""
    if progress is None:
        return None
    return lambda t, total: progress(label, t, total)


def demonstrate(scenario: Scenario, out_dir: Path | None = None,
                progress=None) -> list[Demonstration]:
    """Record the scenario's demonstrations (or load the given ``.npz``); write them and Fig. 3.

    ``demonstration.shape`` is a LASA shape name (the teacher draws its first ``n_demos`` human
    recordings) or the path of a recorded demonstration file.
    """
    from . import datasets
    from .diagrams.demonstration import record_demonstration
    from .plots import plot_force_estimation

    shape = scenario.demonstration.shape
    if shape.endswith(".npz"):
        demos = [load_demonstration(shape)]
    else:
        if shape not in datasets.shape_names():
            raise InputError(f"demonstration.shape: unknown LASA shape {shape!r} (known: "
                             f"{', '.join(datasets.shape_names())}; or a .npz file)")
        demos = []
        for i in range(scenario.demonstration.n_demos):
            log.info("demonstration %d/%d: the teacher draws %s recording %d (%.0f s)",
                     i + 1, scenario.demonstration.n_demos, shape, i,
                     scenario.demonstration.duration_s)
            d, logs = record_demonstration(
                scenario, i, progress=_phase(progress, f"demonstration {i + 1}"))
            log.info("  done, %.1fx real time", logs.realtime_factor)
            demos.append(d)
    if out_dir is not None:
        out_dir = Path(out_dir)
        out_dir.mkdir(parents=True, exist_ok=True)
        for d in demos:
            save_demonstration(d, out_dir / f"demo_{d.shape}_{d.recording}.npz")
        plot_force_estimation(demos, out_dir / "force_estimation.png")
    return demos


def demonstrate_job(scenario: Scenario, out_dir: Path, progress=None) -> dict:
    """``fmil-drake demonstrate``: record, save, plot, and write ``demonstration_metrics.json``."""
    demos = demonstrate(scenario, out_dir, progress)
    metrics = {"observer_force_rmse_N": observer_force_rmse(demos), "n_demos": len(demos)}
    (Path(out_dir) / "demonstration_metrics.json").write_text(json.dumps(metrics, indent=2)
                                                               + "\n")
    return metrics


def learn(scenario: Scenario, demos: list[Demonstration]):
    """Learn the force-motion skill from the demonstrations' measured tip path and estimated
    pressing force (never the ground truth).  Returns ``(skill, learning_time_s)``."""
    from .learning import ForceMotionSkill
    arrays = [(d.t, d.tip_position, d.pressing_force) for d in demos]
    start = time.perf_counter()
    skill = ForceMotionSkill.learn(arrays, scenario.skill)
    return skill, time.perf_counter() - start


@dataclass
class Reproduction:
    """A simulated reproduction and what the metrics are computed from."""
    diagram: object          # ReproductionDiagram
    logs: object             # ReproductionLogs
    tip: np.ndarray          # (T, 3) simulated pen tip (FK of q)
    reference_q: np.ndarray  # (T, n) the controller's joint reference
    drawing: np.ndarray      # (T,) drawing-phase mask
    obstacle_t: np.ndarray
    obstacle_distance: np.ndarray   # (K,) min signed distance robot/pen - obstacles over time
    metrics: dict


def _obstacle_distances(scenario: Scenario, t: np.ndarray, q: np.ndarray, every: int = 10):
    """Signed distance from the robot and pen to the nearest obstacle along the run."""
    if not scenario.obstacles:
        return np.zeros(0), np.zeros(0)
    from pydrake.systems.framework import DiagramBuilder

    from .diagrams.reproduction import real_board_scenario
    from .scene import add_scene, obstacle_distances
    builder = DiagramBuilder()
    scene = add_scene(builder, real_board_scenario(scenario))
    diagram = builder.Build()
    ctx = diagram.CreateDefaultContext()
    plant_ctx = scene.plant.GetMyMutableContextFromRoot(ctx)
    idx = np.arange(0, len(t), every)
    out = np.empty(len(idx))
    for j, i in enumerate(idx):
        scene.plant.SetPositions(plant_ctx, scene.ur5, q[i])
        out[j] = obstacle_distances(scene, ctx).min()
    return t[idx], out


def reproduce(scenario: Scenario, skill, progress=None, meshcat=None) -> Reproduction:
    """Build and simulate the reproduction diagram; compute its metrics.

    ``progress(t, total)``, if given, is called as the simulation advances; ``meshcat`` (a
    ``pydrake.geometry.Meshcat``) shows the simulation live."""
    from .diagrams.reproduction import build_reproduction_diagram, simulate_reproduction

    rd = build_reproduction_diagram(scenario, skill, meshcat)
    logs = simulate_reproduction(rd, progress)
    t = logs.t
    n = rd.joint_trajectory.num_joints
    q = logs.data["state"][:, :n]
    _, tip = rd.kinematics.fk(q)
    path = rd.path[rd.timeline.index(t)]
    drawing = drawing_mask(t, rd.timeline.drawing_start, rd.timeline.drawing_end)
    truth = logs.data["truth"]
    desired_force = rd.generator.sample("force", t)
    metrics = reproduction_metrics(
        t, drawing, q, logs.data["reference"][:, :n], tip, path, truth[:, 3], truth[:, 5] > 0.5,
        desired_force, logs.data["tau_applied"], np.asarray(scenario.rbfnn.effort_limits))
    ot, od = _obstacle_distances(scenario, t, q)
    metrics["min_obstacle_distance_m"] = float(od.min()) if od.size else None
    metrics["realtime_factor"] = logs.realtime_factor
    metrics["generation_time_s"] = rd.generation_time_s
    g = rd.generator.generated
    metrics["enhancement_nodes"] = int(g.enhancement_nodes)
    metrics["path_min_obstacle_distance_m"] = (None if g.min_obstacle_distance is None
                                               else float(g.min_obstacle_distance))
    return Reproduction(rd, logs, tip, logs.data["reference"][:, :n], drawing, ot, od, metrics)


def run(scenario: Scenario, out_dir: str | Path, progress=None) -> dict:
    """Demonstrate, learn, reproduce and evaluate one scenario; write everything to ``out_dir``.

    Writes ``metrics.json`` (every key of the contract, plus a few more), the demonstrations,
    ``skill.npz``, ``reproduction_log.npz``, the plots, ``replay.html`` (a self-contained
    Meshcat replay; skipped with a warning where Meshcat may not run) and ``report.md``.
    Returns the metrics.
    ``progress(phase, t, total)``, if given, reports the simulations' progress.
    """
    from .plots import plot_reproduction
    from .replay import ReplayError, write_replay
    from .report import write_report
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    demos = demonstrate(scenario, out_dir, progress)
    log.info("learning the skill from %d demonstration(s)", len(demos))
    skill, learning_time = learn(scenario, demos)
    skill.save(out_dir / "skill.npz")
    log.info("reproducing (%s RBFNN controller, force control %s)",
             scenario.reproduction.controller,
             "on" if scenario.reproduction.force_control else "off")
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
        "path_min_obstacle_distance_m": m["path_min_obstacle_distance_m"],
        "d_min_m": scenario.d_min_m,
        "force_goal_N": (scenario.reproduction.force_goal_N
                         if scenario.reproduction.force_goal_N is not None
                         else scenario.force.goal_N),
        "controller": scenario.reproduction.controller,
        "simulated_s": float(rep.logs.sim_time_s),
    }
    (out_dir / "metrics.json").write_text(json.dumps(_jsonable(metrics), indent=2) + "\n")
    np.savez_compressed(out_dir / "reproduction_log.npz", t=rep.logs.t, **rep.logs.data,
                        weights_t=rep.logs.weights_t, tip=rep.tip,
                        desired_force=rep.diagram.generator.sample("force", rep.logs.t),
                        path=rep.diagram.path, obstacle_t=rep.obstacle_t,
                        obstacle_distance=rep.obstacle_distance)
    plot_reproduction(scenario, demos, rep, out_dir)
    n = rep.diagram.joint_trajectory.num_joints
    try:
        # Ink only where the pen is drawing and really touches the board.
        write_replay(scenario, rep.logs.t, rep.logs.data["state"][:, :n], rep.tip,
                     rep.drawing & (rep.logs.data["truth"][:, 5] > 0.5),
                     out_dir / "replay.html")
    except ReplayError as e:        # e.g. DRAKE_ALLOW_NETWORK without "meshcat"
        log.warning("no replay.html: %s", e)
    write_report(out_dir, metrics, f"fmil-drake run: {scenario.demonstration.shape}")
    return metrics


def _jsonable(d: dict) -> dict:
    out = {}
    for k, v in d.items():
        if isinstance(v, float) and not math.isfinite(v):
            v = None
        out[k] = v
    return out
