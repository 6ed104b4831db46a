"""The speed figures of issue 28 in one run, for one or more versions side by side.

    .venv/bin/python benchmarks/bench_speed.py [--source DIR ...] [--skip-demo] [--json]

For each ``--source`` (a checkout of this repository; default: this one), in a fresh process
that imports ``fmil_drake`` from it, on the packaged default scenario:

* the floor: the plant alone, the arm moved by Drake's C++ ``JointStiffnessController`` (no
  Python in the loop) along the reproduction's own joint path pressed 0.5 mm into the board
  (the same contact work as the reproduction), over 8 s of the drawing;
* the reproduction: the default skill (learned from the default demonstrations, or
  ``runs/demo/skill.npz`` when it exists) reproduced end to end;
* their ratio (goal: at most 1.5);
* generation: the skill's drawing with and without the whole-arm obstacle refinement (best
  wall time of 7, and the median of their thread CPU times, ``*_cpu_s``: the steadier figure
  on a shared machine; goal: at most 36 ms refined, the paper's Table 1);
* the demo: ``fmil-drake demo`` wall time in a subprocess (unless ``--skip-demo``).

``--generation-only`` measures the generation alone (seconds instead of minutes: for
comparing versions of it, with ``--repeats N`` generations each and ``--skill FILE``).

The per-step figures are microseconds per 1 ms step of the simulating thread's CPU time
(``time.thread_time``), which other processes on a loaded machine disturb less than wall
time; the wall-time figures are given too (``*_wall_*``, ``realtime_factor``), and
``floor_static_wall_us_per_step`` is the plant held pressing the board still.

The table goes to stdout; with ``--json`` its last line is one JSON object with the figures
of the last ``--source`` (``floor_us_per_step``, ``reproduction_us_per_step``,
``ratio_to_floor``, ``generation_refined_s``, ...; the earlier sources' objects on the lines
before it).  To compare with an earlier commit: ``git worktree add /tmp/fmil-before REV``
and pass ``--source /tmp/fmil-before --source .``.  This machine is shared and noisy: compare
the columns of one run, not numbers from different runs.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def drawing_floor(scenario, rd, seconds: float = 8.0) -> float:
    """Microseconds per step of the plant alone drawing ``rd``'s joint path (pushed 0.5 mm
    into the board along the normal), held by Drake's ``JointStiffnessController``."""
    import conftest

    from pydrake.systems.analysis import Simulator
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.trajectories import PiecewisePolynomial

    try:  # a tree before the package regroup (the editable
        from fmil_drake.scene import add_scene, make_plant_model  # install would lend
    except ImportError:  # it the new modules)
        from fmil_drake.world.scene import add_scene, make_plant_model
    from fmil_drake.systems.force_layer import normal_offset_maps

    traj = rd.joint_trajectory
    g, _ = normal_offset_maps(rd.kinematics, traj.q, scenario.board_normal)
    q = traj.q + 0.0005 * g
    builder = DiagramBuilder()
    scene = add_scene(builder, scenario.cell())
    model = make_plant_model(scenario.cell())
    conftest.hold_arm(
        builder,
        scene,
        model,
        PiecewisePolynomial.FirstOrderHold(traj.t, q.T),
        scenario.baseline.kp,
        damping_ratio=0.7,
    )
    sim = Simulator(builder.Build())
    root = sim.get_mutable_context()
    scene.plant.SetPositions(scene.plant.GetMyMutableContextFromRoot(root), scene.ur5, q[0])
    sim.Initialize()
    t0 = rd.timeline.drawing_start
    sim.AdvanceTo(t0)
    start, cpu = time.perf_counter(), time.thread_time()
    sim.AdvanceTo(t0 + seconds)
    steps = seconds / scenario.simulation.time_step
    return ((time.perf_counter() - start) / steps * 1e6, (time.thread_time() - cpu) / steps * 1e6)


def measure(
    skip_demo: bool, generation_only: bool = False, skill_path: str | None = None, repeats: int = 7
) -> dict:
    sys.path.insert(0, str(ROOT / "tests"))
    os.environ.setdefault("DRAKE_ALLOW_NETWORK", "none")
    import conftest  # noqa: F401  (offline Drake cache, as in the tests)

    import numpy as np

    from fmil_drake import pipeline  # the contract's names: every tree has them
    from fmil_drake.diagrams.reproduction import generation_kwargs
    from fmil_drake.learning import ForceMotionSkill
    from fmil_drake.scenario import default_scenario

    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from bench_overhead import us_per_step

    out: dict = {}
    if not generation_only:
        out["floor_static_wall_us_per_step"] = us_per_step("python", 0, 0.0005, 1.0, 3)
    s = default_scenario()
    skill_file = Path(skill_path or "runs/demo/skill.npz")
    if skill_file.is_file():
        skill = ForceMotionSkill.load(skill_file)
    else:
        skill, _ = pipeline.learn(s, pipeline.demonstrate(s))
    if not generation_only:
        out.update(_reproduction_figures(s, skill, pipeline))
    t = (
        np.arange(int(round(s.demonstration.duration_s / s.simulation.time_step)) + 1)
        * s.simulation.time_step
    )
    kwargs = generation_kwargs(s, skill)
    plain = {k: v for k, v in kwargs.items() if k not in ("obstacles", "d_min", "plane_normal")}
    for name, kw in (("generation_refined", kwargs), ("generation_plain", plain)):
        best, cpu = np.inf, []
        for _ in range(repeats):
            t0, c0 = time.perf_counter(), time.thread_time()
            skill.generate(t, dt=s.simulation.time_step, **kw)
            cpu.append(time.thread_time() - c0)
            best = min(best, time.perf_counter() - t0)
        out[f"{name}_s"] = best
        out[f"{name}_cpu_s"] = float(np.median(cpu))
    if not skip_demo and not generation_only:
        with tempfile.TemporaryDirectory() as tmp:
            t0 = time.perf_counter()
            subprocess.run(
                [
                    sys.executable,
                    "-m",
                    "fmil_drake",
                    "demo",
                    "--out",
                    str(Path(tmp) / "demo"),
                    "--quiet",
                ],
                check=False,
            )
            out["demo_wall_s"] = time.perf_counter() - t0
    return out


def _reproduction_figures(s, skill, pipeline) -> dict:
    """The floor, the reproduction and their ratio (module docstring)."""
    from fmil_drake.diagrams import reproduction as _reproduction

    out: dict = {}
    spans: list[float] = []
    _advance = _reproduction.advance

    def timed_advance(*args, **kwargs):  # the simulating thread's CPU time
        cpu = time.thread_time()
        _advance(*args, **kwargs)
        spans.append(time.thread_time() - cpu)

    _reproduction.advance = timed_advance
    rep = pipeline.reproduce(s, skill)
    _reproduction.advance = _advance
    if not spans:
        raise SystemExit(
            "the reproduction no longer runs through "
            "fmil_drake.diagrams.reproduction.advance: update timed_advance"
        )
    rtf = rep.metrics["realtime_factor"]
    out["realtime_factor"] = rtf
    out["reproduction_wall_us_per_step"] = 1e3 / rtf
    out["floor_wall_us_per_step"], out["floor_us_per_step"] = drawing_floor(s, rep.diagram)
    out["wall_ratio_to_floor"] = (
        out["reproduction_wall_us_per_step"] / out["floor_wall_us_per_step"]
    )
    steps = rep.logs.sim_time_s / s.simulation.time_step
    out["reproduction_us_per_step"] = sum(spans) / steps * 1e6
    out["ratio_to_floor"] = out["reproduction_us_per_step"] / out["floor_us_per_step"]
    out["status"] = rep.metrics.get("status")
    return out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--source", action="append", default=None)
    ap.add_argument("--skip-demo", action="store_true")
    ap.add_argument(
        "--json",
        action="store_true",
        help="end with one JSON line per source, the last source's last",
    )
    ap.add_argument(
        "--generation-only",
        action="store_true",
        help="only the generation figures (no floor, no reproduction)",
    )
    ap.add_argument(
        "--skill",
        default=None,
        help="the skill file to generate with (default: runs/demo/skill.npz of "
        "the source, else learned from the default demonstrations)",
    )
    ap.add_argument("--repeats", type=int, default=7, help="generations timed (best of)")
    ap.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.worker:
        print(json.dumps(measure(args.skip_demo, args.generation_only, args.skill, args.repeats)))
        return
    sources = [Path(p).resolve() for p in (args.source or [str(ROOT)])]
    results = {}
    for src in sources:
        env = {**os.environ, "PYTHONPATH": str(src)}
        cmd = (
            [sys.executable, __file__, "--worker", "--repeats", str(args.repeats)]
            + (["--skip-demo"] if args.skip_demo else [])
            + (["--generation-only"] if args.generation_only else [])
            + (["--skill", str(Path(args.skill).resolve())] if args.skill else [])
        )
        proc = subprocess.run(cmd, env=env, cwd=src, capture_output=True, text=True)
        lines = [ln for ln in proc.stdout.splitlines() if ln.startswith("{")]
        if proc.returncode or not lines:
            print(f"{src}: failed\n{proc.stderr[-2000:]}")
            continue
        results[str(src)] = json.loads(lines[-1])
    keys = [
        "floor_us_per_step",
        "reproduction_us_per_step",
        "ratio_to_floor",
        "floor_wall_us_per_step",
        "reproduction_wall_us_per_step",
        "wall_ratio_to_floor",
        "floor_static_wall_us_per_step",
        "realtime_factor",
        "status",
        "generation_refined_s",
        "generation_refined_cpu_s",
        "generation_plain_s",
        "generation_plain_cpu_s",
        "demo_wall_s",
    ]
    print("| measure | " + " | ".join(results) + " |")
    print("| --- |" + " --- |" * len(results))
    for k in keys:
        if all(k not in r for r in results.values()):
            continue
        cells = []
        for r in results.values():
            v = r.get(k)
            cells.append(f"{v:.4g}" if isinstance(v, float) else str(v))
        print(f"| {k} | " + " | ".join(cells) + " |")
    if args.json:
        for src, r in results.items():
            print(json.dumps({"source": src, **r}))
    if not results:
        raise SystemExit(1)


if __name__ == "__main__":
    main()
