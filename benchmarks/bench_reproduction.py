"""Per-step cost of each LeafSystem of the reproduction diagram, inside the simulation.

    .venv/bin/python benchmarks/bench_reproduction.py [--duration 10]

Records short demonstrations, learns the skill, builds the default scenario's reproduction
diagram, and times every Python callback (the observer's, the force layer's law and the
controller's periodic updates, once per control period) over 5 simulated seconds of drawing,
plus the whole step; "per step" divides by the plant's 1 ms steps (at the default 2 ms period
each update runs every other step).  Nested calls are counted where they happen: the
controller's update includes evaluating its inputs (the layer's C++ ``Adder`` and the joint
trajectory).  Everything else in the diagram is C++.  See docs/DESIGN.md,
"Performance", and benchmarks/bench_overhead.py for the floor under these numbers.  Last,
the same callbacks are timed in a tight loop on the paused simulation's context (warm caches).
"""

from __future__ import annotations

import argparse
import collections
import os
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
os.environ.setdefault("DRAKE_ALLOW_NETWORK", "none")
import conftest  # noqa: E402,F401  (offline Drake cache, as in the tests)

from fmil_drake.systems import force_layer, momentum_observer, rbfnn_controller  # noqa: E402

TIMED = [
    (momentum_observer.MomentumObserver, ["_update"]),
    (rbfnn_controller._RBFNNControllerBase, ["_update"]),
    (force_layer.NormalOffsetAdmittance, ["_update"]),
]
acc: dict[str, float] = collections.defaultdict(float)


def wrap(cls, name):
    f = getattr(cls, name)

    def timed(self, *args):
        t0 = time.perf_counter()
        f(self, *args)
        acc[f"{cls.__name__}.{name}"] += time.perf_counter() - t0

    setattr(cls, name, timed)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--duration", type=float, default=10.0)
    args = ap.parse_args()
    for cls, names in TIMED:
        for n in names:
            wrap(cls, n)
    from pydrake.systems.analysis import Simulator

    from fmil_drake.diagrams.reproduction import build_reproduction_diagram
    from fmil_drake.io.scenario import default_scenario
    from fmil_drake.run import pipeline

    s = default_scenario()
    s.demonstration.n_demos, s.demonstration.duration_s = 2, args.duration
    demos = pipeline.demonstrate(s)
    skill, _ = pipeline.learn(s, demos)
    rd = build_reproduction_diagram(s, skill)
    sim = Simulator(rd.diagram)
    root = sim.get_mutable_context()
    rd.scene.plant.SetPositions(
        rd.scene.plant.GetMyMutableContextFromRoot(root), rd.scene.ur5, rd.q_initial
    )
    sim.Initialize()
    t0 = rd.timeline.drawing_start + 1.0
    sim.AdvanceTo(t0)
    acc.clear()
    steps = 5000
    start = time.perf_counter()
    sim.AdvanceTo(t0 + steps * s.simulation.time_step)
    per_step = (time.perf_counter() - start) / steps * 1e6
    print(f"whole step: {per_step:.0f} us (real-time factor {1e3 / per_step:.2f})")
    for k, v in sorted(acc.items(), key=lambda kv: -kv[1]):
        print(f"  {k:40s} {v / steps * 1e6:6.1f} us per step")
    tight_loop(rd, root)


def tight_loop(rd, root, repeats: int = 3000) -> None:
    """The same callbacks again and again on the paused simulation's context (warm caches)."""
    from bench_systems import best_us  # (this folder is on the path of its scripts)

    law = rd.layer.admittance
    calls = {
        "MomentumObserver._update": (rd.observer._update, rd.observer),
        "NormalOffsetAdmittance._update": (law._update, law),
        "_RBFNNControllerBase._update": (rd.controller._update, rd.controller),
    }
    print("tight loop on the paused context:")
    for name, (fn, system) in calls.items():
        ctx = system.GetMyContextFromRoot(root)
        xd = system.AllocateDiscreteVariables()
        print(
            f"  {name:40s} {best_us(lambda fn=fn, ctx=ctx, xd=xd: fn(ctx, xd), repeats):6.1f} us "
            f"per call"
        )


if __name__ == "__main__":
    main()
