"""Time the online re-planning of the remainder (``obstacle_appears``) without a simulation.

    PYTHONPATH=. .venv/bin/python benchmarks/bench_replan.py SCENARIO RUN_DIR [--calls 5]
        [--fresh] [--profile] [--json]

``RUN_DIR`` is a run folder of ``SCENARIO`` (``fmil-drake run SCENARIO --out RUN_DIR``; its
``skill.npz`` and ``friction_model.json`` are read, so nothing is learned again).  The plan is
made as the run makes it; the online skill is stepped from the drawing's start to the first
report's time at the control period, and the replanner is called there as the generator calls
it (the remainder rolled out, the detour and its enhancement nodes measured on the whole arm,
the force layer's tables along the new path).  Prints per call the wall time, the thread's CPU
time, the nodes and the clearance reached; ``--profile`` adds a cProfile of three calls.
Only the first call is the run's (its joint path starts from the plan's joints; later calls
are later reports, from scratch): ``--fresh`` builds the replanner again before each call
(outside the timing), so that every call is a first report.  ``--json`` ends with one line:
``replan_cpu_s`` (median thread CPU time of the calls), ``replan_first_cpu_s``,
``replan_wall_s`` (the shortest wall time), ``calls``.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scenario")
    ap.add_argument("run_dir")
    ap.add_argument("--calls", type=int, default=5)
    ap.add_argument("--profile", action="store_true")
    ap.add_argument("--fresh", action="store_true", help="every call a first report")
    ap.add_argument("--json", action="store_true", help="end with one JSON line")
    args = ap.parse_args(argv)

    sys.path.insert(0, str(ROOT / "tests"))
    import conftest  # noqa: F401  (the offline Drake cache)

    from fmil_drake.diagrams.plan import plan_reproduction
    from fmil_drake.diagrams.reproduction import _remainder_replanner, reproduction_station
    from fmil_drake.io.scenario import load_scenario, resolve_scenario
    from fmil_drake.learning import ForceMotionSkill
    from fmil_drake.learning.online import OnlineSkill, OnlineState

    s = resolve_scenario(load_scenario(args.scenario))
    run = Path(args.run_dir)
    skill = ForceMotionSkill.load(run / "skill.npz")
    identified = json.loads((run / "friction_model.json").read_text())
    plan = plan_reproduction(s, skill, identified)
    o = plan.online
    if o is None or o.replan is None or not o.replan.reports:
        raise SystemExit(f"{args.scenario}: no obstacle_appears event to re-plan for")
    online = OnlineSkill(o.forcing, o.tau, o.alpha, o.beta, o.goal_gain, o.coupling_gain)
    state = OnlineState.from_vector(o.start, online.dims)
    at = o.replan.reports[0][0]
    period = plan.control_period_s
    for _ in range(int(round((at - plan.timeline.drawing_start) / period))):
        state = online.step(state, period)
    replan = _remainder_replanner(reproduction_station(s, plan), plan)
    obstacles = tuple(o.replan.known) + tuple(ob for _, ob in o.replan.reports)
    print(f"report at {at:g} s, phase {state.s:.3f}")
    walls, cpus = [], []
    for i in range(args.calls):
        if args.fresh and i:
            replan = _remainder_replanner(reproduction_station(s, plan), plan)
        wall, cpu = time.perf_counter(), time.thread_time()
        _, info = replan(online, state, obstacles)
        wall, cpu = time.perf_counter() - wall, time.thread_time() - cpu
        walls.append(wall)
        cpus.append(cpu)
        print(
            f"wall {1e3 * wall:.1f} ms  cpu {1e3 * cpu:.1f} ms  nodes {info['nodes']}  "
            f"clearance {1e3 * info['clearance_m']:.1f} mm  met {info['met']}"
        )
    if args.profile:
        import cProfile
        import pstats

        prof = cProfile.Profile()
        prof.enable()
        for _ in range(3):
            replan(online, state, obstacles)
        prof.disable()
        pstats.Stats(prof).sort_stats("cumulative").print_stats(25)
    if args.json and cpus:
        out = {
            "replan_cpu_s": statistics.median(cpus),
            "replan_first_cpu_s": cpus[0],
            "replan_wall_s": min(walls),
            "calls": len(cpus),
            "fresh": bool(args.fresh),
        }
        print(json.dumps(out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
