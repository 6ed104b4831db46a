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
import functools
import inspect
import os
import pkgutil
import sys
import time
from collections import defaultdict
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


class Instrument:
    """Exclusive thread-CPU time of wrapped methods and port evaluations (a timing stack)."""

    def __init__(self):
        self.time = defaultdict(float)
        self.calls = defaultdict(int)
        self._stack: list[float] = []
        self._undo: list[tuple[type, str, object]] = []

    def _timed(self, fn, label):
        stack, clock = self._stack, time.thread_time

        @functools.wraps(fn)
        def wrapper(obj, *args, **kwargs):
            t0 = clock()
            stack.append(0.0)
            try:
                return fn(obj, *args, **kwargs)
            finally:
                elapsed = clock() - t0
                key = (*label(obj), fn.__name__)
                self.time[key] += elapsed - stack.pop()
                self.calls[key] += 1
                if stack:
                    stack[-1] += elapsed

        return wrapper

    def patch(self, cls, name, label):
        fn = cls.__dict__[name]
        self._undo.append((cls, name, fn))
        setattr(cls, name, self._timed(fn, label))

    def install(self, package, LeafSystem, InputPort, FrictionModel):
        for m in pkgutil.walk_packages(package.__path__, package.__name__ + "."):
            if ".notebooks" not in m.name:
                __import__(m.name)
        todo, seen = [LeafSystem], set()
        while todo:
            for sub in todo.pop().__subclasses__():
                if sub in seen:
                    continue
                seen.add(sub)
                todo.append(sub)
                if not sub.__module__.startswith(package.__name__):
                    continue
                for name, fn in list(sub.__dict__.items()):
                    if inspect.isfunction(fn) and not name.startswith("__"):
                        self.patch(sub, name, lambda s: ("system", s.get_name()))
        self.patch(FrictionModel, "torque", lambda f: ("helper", "FrictionModel"))
        self.patch(
            InputPort, "Eval", lambda p: ("port", f"{p.get_system().get_name()}.{p.get_name()}")
        )

    def remove(self):
        for cls, name, fn in reversed(self._undo):
            setattr(cls, name, fn)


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
        instrument.time.clear()
        instrument.calls.clear()
    t_end = float(dd.path.t[-1])
    c = time.thread_time()
    sim.AdvanceTo(t_end)
    cpu = time.thread_time() - c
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
    sys.path.insert(0, str(source))
    sys.path.insert(0, str(ROOT / "tests"))
    os.environ.setdefault("DRAKE_ALLOW_NETWORK", "none")
    import conftest  # noqa: F401  (offline Drake cache, as in the tests)

    import fmil_drake

    if not Path(fmil_drake.__file__).resolve().is_relative_to(source):
        raise SystemExit(f"fmil_drake came from {fmil_drake.__file__}, not {source}")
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
            inst.install(fmil_drake, LeafSystem, InputPort, FrictionModel)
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
