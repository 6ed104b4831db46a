"""Cost of recording one simulated demonstration, per 1 ms plant step, and where it goes.

    .venv/bin/python benchmarks/bench_demo_speed.py [--source DIR] [--profile e-series]
        [--profile ideal] [--seconds 6] [--breakdown] [--dump FILE.npz] [--compare FILE.npz]

Loads ``fmil_drake`` from ``--source`` (a checkout of this repository; default: this one),
builds the demonstration diagram of a packaged scenario (``--scenario``, default ``default``;
recording 0, ``--seconds`` of drawing, each ``--profile``; the observer's friction
compensation ``nominal`` unless ``--identified``, so that no identification run comes
first) and simulates it from rest to the end of the teacher's path, in the simulating
thread's CPU time (``time.thread_time``) per plant step:

1. **plain**: nothing instrumented;
2. **by system** (``--breakdown``): every method of every ``fmil_drake`` LeafSystem
   subclass and every ``InputPort.Eval`` wrapped with a timer that keeps a stack, so each
   entry is *exclusive* time (a port's ``Eval`` is the C++ upstream of it without the Python
   calcs it triggers); the rest is Drake's (the plant's step, C++ systems, loggers).  The
   wrappers cost time of their own: the instrumented total is printed beside the plain one.

``--dump`` saves the run's logs (the first profile's) and ``--compare`` prints their largest
absolute difference from a saved file's, per log: for checking that a faster version
computes the same.  To compare with an earlier commit (the machine is shared: alternate):

    git worktree add /tmp/fmil-old HEAD
    for i in 1 2 3; do for src in /tmp/fmil-old .; do
        .venv/bin/python benchmarks/bench_demo_speed.py --source $src; done; done
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from instrument import Instrument, use_source  # benchmarks/instrument.py

ROOT = Path(__file__).resolve().parents[1]


def scenario(profile: str, seconds: float, identified: bool, name: str = "default"):
    from fmil_drake.io.scenario import load_scenario

    s = load_scenario(name)
    s.demonstration.duration_s = seconds
    s.sensing.profile = profile
    if not identified and profile != "ideal":
        s.sensing.friction_compensation = "nominal"
    return s


def run(s, instrument=None):
    """Build and simulate recording 0; (CPU s of the simulation, steps, logs)."""
    from pydrake.systems.analysis import Simulator

    from fmil_drake.diagrams.demonstration import build_demonstration_diagram, start_at_rest

    dd = build_demonstration_diagram(s, 0)
    sim = Simulator(dd.diagram)
    context = sim.get_mutable_context()
    start_at_rest(dd.diagram, context, dd.scene, dd.q_start, dd.robot, dd.model, s.seed)
    sim.Initialize()
    if instrument is not None:
        instrument.clear()
    t_end = float(dd.path.t[-1])
    c = time.thread_time()
    sim.AdvanceTo(t_end)
    cpu = time.thread_time() - c
    if all(hasattr(v, "sink") for v in dd.logs.values()):  # a logger per period
        from fmil_drake.diagrams.signal_logs import read_logs

        logs = read_logs(dd.logs, context)[0]
    else:  # a tree with a logger per signal
        logs = {name: sink.FindLog(context).data().T.copy() for name, sink in dd.logs.items()}
    return cpu, t_end / s.simulation.time_step, logs


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--source", default=str(ROOT))
    ap.add_argument("--scenario", default="default", help="a packaged scenario's name")
    ap.add_argument("--profile", action="append", help="sensing profile(s); default both")
    ap.add_argument("--seconds", type=float, default=6.0, help="the demonstration's duration")
    ap.add_argument("--identified", action="store_true", help="identified friction model")
    ap.add_argument("--breakdown", action="store_true", help="also the per-system times")
    ap.add_argument("--dump", default=None, help="save the first profile's logs (.npz)")
    ap.add_argument("--compare", default=None, help="largest differences from saved logs")
    args = ap.parse_args()
    source = Path(args.source).resolve()
    fmil_drake = use_source(source)
    import numpy as np

    profiles = args.profile or ["e-series", "ideal"]
    for i, profile in enumerate(profiles):
        s = scenario(profile, args.seconds, args.identified, args.scenario)
        cpu, steps, logs = run(s)
        print(
            f"{source.name} {profile}: {cpu / steps * 1e6:.0f} us CPU per plant step "
            f"({steps:.0f} steps, {cpu:.1f} s)",
            flush=True,
        )
        if i == 0 and args.dump:
            np.savez(args.dump, **logs)
        if i == 0 and args.compare:
            old = np.load(args.compare)
            for name, a in logs.items():
                b = old[name]
                diff = np.max(np.abs(a - b)) if a.shape == b.shape else f"shape {b.shape}"
                scale = np.max(np.abs(b)) if a.shape == b.shape else 0.0
                print(f"  {name:18s} max |diff| {diff:.3g} (max |value| {scale:.3g})")
        if args.breakdown:
            from pydrake.systems.framework import InputPort, LeafSystem

            from fmil_drake.world.sensing import FrictionModel

            inst = Instrument()
            extra = [(FrictionModel, "torque", lambda f: ("helper", "FrictionModel"))]
            inst.install(fmil_drake, LeafSystem, InputPort, extra)
            try:
                total, steps, _ = run(s, inst)
            finally:
                inst.remove()
            print(f"  instrumented: {total / steps * 1e6:.0f} us per step; exclusive times:")
            rows = sorted(inst.time.items(), key=lambda kv: -kv[1])
            python = 0.0
            for (kind, name, meth), sec in rows:
                us = sec / steps * 1e6
                python += us
                if us >= 0.5:
                    calls = inst.calls[(kind, name, meth)] / steps
                    print(f"    {kind:6s} {name + '.' + meth:48s} {us:6.1f} us ({calls:.2f}/step)")
            print(
                f"    rest (Drake: plant step, C++ systems, loggers): "
                f"{total / steps * 1e6 - python:.0f} us"
            )


if __name__ == "__main__":
    main()
