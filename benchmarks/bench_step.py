"""Whole-step cost of the reproduction while drawing, for comparing two versions side by side.

    .venv/bin/python benchmarks/bench_step.py [--source DIR] [--skill FILE] [--seconds 3]

Loads ``fmil_drake`` from ``--source`` (a checkout of this repository; default: this one), the
skill ``--skill`` (default: the one of ``make demo``, ``runs/demo/skill.npz``), builds the
default scenario's reproduction diagram and simulates from the start to ``--seconds`` into
the drawing (at rest at the start, as a run); prints the microseconds per 1 ms step over
those drawing seconds (wall, and the thread's CPU).  To compare with an earlier commit:

    git worktree add /tmp/fmil-old 6fab6f7
    for i in 1 2 3; do for src in /tmp/fmil-old .; do
        .venv/bin/python benchmarks/bench_step.py --source $src; done; done
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from instrument import use_source  # benchmarks/instrument.py

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--source", default=str(ROOT))
    ap.add_argument("--skill", default=str(ROOT / "runs" / "demo" / "skill.npz"))
    ap.add_argument("--seconds", type=float, default=3.0)
    args = ap.parse_args()
    source = Path(args.source).resolve()
    use_source(source)
    from pydrake.systems.analysis import Simulator

    from fmil_drake.diagrams.reproduction import build_reproduction_diagram
    from fmil_drake.io.scenario import default_scenario
    from fmil_drake.learning.skill import ForceMotionSkill

    s = default_scenario()
    rd = build_reproduction_diagram(s, ForceMotionSkill.load(args.skill))
    sim = Simulator(rd.diagram)
    root = sim.get_mutable_context()
    if rd.robot is not None:  # at rest at the start, its measurements seeded (as a run)
        from fmil_drake.diagrams.demonstration import start_at_rest

        start_at_rest(rd.diagram, root, rd.scene, rd.q_initial, rd.robot, rd.model, rd.seed)
    else:  # the ideal sensing
        rd.scene.plant.SetPositions(
            rd.scene.plant.GetMyMutableContextFromRoot(root), rd.scene.ur5, rd.q_initial
        )
    sim.Initialize()
    sim.AdvanceTo(rd.timeline.drawing_start)
    start, cpu = time.perf_counter(), time.thread_time()
    sim.AdvanceTo(rd.timeline.drawing_start + args.seconds)
    steps = args.seconds / s.simulation.time_step
    us = (time.perf_counter() - start) / steps * 1e6
    cpu_us = (time.thread_time() - cpu) / steps * 1e6
    print(
        f"{source.name}: {us:.0f} us per step while drawing ({1e3 / us:.2f}x real time), "
        f"{cpu_us:.0f} us of thread CPU"
    )


if __name__ == "__main__":
    main()
