"""Two versions' reproduction step in ONE process, alternated: a steadier A/B on a loaded machine.

    PYTHONPATH=. .venv/bin/python benchmarks/bench_ab.py --before /tmp/fmil-before [--reps 12]

``--before`` is another checkout of this repository (``git worktree add /tmp/fmil-before
REV``); its package is imported as ``fmil_before`` beside this one's ``fmil_drake`` (the
package's imports are relative).  Both build the default scenario's reproduction of the same
skill (``runs/demo/skill.npz`` of this checkout), start at rest and advance 0.5 s into the
drawing; then ``--reps`` times each advances 0.25 s in turn.  Printed: the simulating
thread's CPU time per 1 ms step (min, lower quartile, median), which other processes on a
shared machine disturb far less than the wall time, and both see the same disturbance.
"""

from __future__ import annotations

import argparse
import importlib
import importlib.util
import os
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def load_as(name: str, checkout: Path):
    spec = importlib.util.spec_from_file_location(
        name,
        checkout / "fmil_drake" / "__init__.py",
        submodule_search_locations=[str(checkout / "fmil_drake")],
    )
    mod = importlib.util.module_from_spec(spec)
    sys.modules[name] = mod
    spec.loader.exec_module(mod)
    return mod


def setup(pkg: str, skill_file: Path):
    from pydrake.systems.analysis import Simulator

    rep = importlib.import_module(pkg + ".diagrams.reproduction")
    dem = importlib.import_module(pkg + ".diagrams.demonstration")
    skill = importlib.import_module(pkg + ".learning").ForceMotionSkill.load(skill_file)
    s = importlib.import_module(pkg + ".scenario").default_scenario()
    rd = rep.build_reproduction_diagram(s, skill)
    sim = Simulator(rd.diagram)
    root = sim.get_mutable_context()
    dem.start_at_rest(rd.diagram, root, rd.scene, rd.q_initial, rd.robot, rd.model, rd.seed)
    sim.Initialize()
    sim.AdvanceTo(rd.timeline.drawing_start + 0.5)
    return sim, root, s.simulation.time_step


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--before", required=True)
    ap.add_argument("--reps", type=int, default=12)
    ap.add_argument("--skill", default=str(ROOT / "runs" / "demo" / "skill.npz"))
    args = ap.parse_args()
    sys.path.insert(0, str(ROOT / "tests"))
    os.environ.setdefault("DRAKE_ALLOW_NETWORK", "none")
    import conftest  # noqa: F401  (offline Drake cache, as in the tests)

    load_as("fmil_before", Path(args.before).resolve())
    sims = {
        "before": setup("fmil_before", Path(args.skill)),
        "after": setup("fmil_drake", Path(args.skill)),
    }
    res: dict[str, list[float]] = {k: [] for k in sims}
    for _ in range(args.reps):
        for k, (sim, root, dt) in sims.items():
            cpu = time.thread_time()
            sim.AdvanceTo(root.get_time() + 0.25)
            res[k].append((time.thread_time() - cpu) / (0.25 / dt) * 1e6)
    for k, v in res.items():
        v = sorted(v)
        print(
            f"{k:7s} thread CPU per step: min {v[0]:6.1f}  q25 {v[len(v) // 4]:6.1f}  "
            f"median {v[len(v) // 2]:6.1f} us"
        )


if __name__ == "__main__":
    main()
