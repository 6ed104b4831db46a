"""Where a reproduction step's time goes at the native level: sampled by Linux ``perf``.

    .venv/bin/python benchmarks/perf_step.py --skill SKILL.npz [--seconds 4] [--json FILE]

``profile_step.py`` times the Python systems from inside; this samples the whole thread,
Drake's C++ included, with ``perf record -g`` (call chains), while the default scenario's
reproduction and the plant-alone floor (``bench_ladder.py``'s: the plant held on the same
path by Drake's C++ ``JointStiffnessController``) simulate ``--seconds`` of the drawing in
contact, one after the other.  Each sample is put in one class by its call chain below
``Simulator::AdvanceTo``:

* the plant's step (``MultibodyPlant::CalcStepUnrestricted``: contact query, contact
  solver, dynamics, the reaction forces it samples), and within it the evaluation of its
  input ports (the actuation and the friction torque: the C++ systems upstream);
* the Python systems: any frame in the interpreter, numpy, numba's compiled code or
  pydrake's bindings (the callbacks Drake makes into the stages, their port evaluations and
  state reads and writes, their arithmetic);
* Drake's C++ systems outside the plant (the sensor model's delay and quantizer, the Kalman
  filter, the loggers and their multiplexers, sources, adders);
* Drake's framework (event scheduling, time propagation, cache invalidation and dispatch);
* the allocator where its samples carry no call chain (glibc has no frame pointers).

A class's share times the thread CPU per step measured in the same window gives us per
step (perf's sampling inflates the step by a few percent; the shares are what to read).
Needs ``perf`` on the path and permission to trace this process
(``/proc/sys/kernel/perf_event_paranoid`` at most 2).
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from instrument import ROOT, use_source  # noqa: E402  (benchmarks/instrument.py)

PLANT = "plant step (contact query, contact solver, dynamics)"
PLANT_INPUTS = "plant step: its input ports (actuation, friction)"
PYTHON = "Python systems (callbacks, bindings, numpy, numba)"
CPP_SYSTEMS = "Drake C++ systems (sensor model, Kalman filter, loggers, sources, adders)"
FRAMEWORK = "Drake framework (events, time, caches, dispatch)"
ALLOCATOR = "allocator, no call chain"
OTHER = "other"
CLASSES = (PLANT, PLANT_INPUTS, PYTHON, CPP_SYSTEMS, FRAMEWORK, ALLOCATOR, OTHER)

#: Drake's C++ systems by the names their frames carry.
_CPP_SYSTEM_FRAMES = (
    "DiscreteTimeDelay",
    "VectorLogSink",
    "Multiplexer",
    "Demultiplexer",
    "LinearSystem",
    "SymbolicVectorSystem",
    "RandomSource",
    "ZeroOrderHold",
    "Adder<",
    "Gain<",
    "MatrixGain",
    "TrajectorySource",
    "PiecewisePolynomial",
    "Saturation",
    "ConstantVectorSource",
    "JointStiffnessController",
)
_PYTHON_DSOS = re.compile(r"libpython|_multiarray|numpy|numba|perf-\d+\.map|\[JIT\]")
_FRAME = re.compile(r"^\s*[0-9a-f]+ (.*) \((.*)\)$")


def classify(frames: list[tuple[str, str]]) -> str:
    """The class of one sample from its call chain ``[(symbol, dso), ...]``, leaf first."""
    cut = next(
        (i for i, (sym, _) in enumerate(frames) if "Simulator<double>::AdvanceTo" in sym),
        None,
    )
    below = frames if cut is None else frames[:cut]
    symbols = " | ".join(sym for sym, _ in below)
    if "CalcStepUnrestricted" in symbols:
        return PLANT_INPUTS if "EvalConnectedSubsystemInputPort" in symbols else PLANT
    # (The interpreter has no frame pointers: a chain through Python code ends there, before
    # it reaches AdvanceTo.  While the window simulates, Python runs only in the stages.)
    for _, dso in below:
        if _PYTHON_DSOS.search(dso) or ("/pydrake/" in dso and not dso.endswith("libdrake.so")):
            return PYTHON
    if cut is None:
        leaf = frames[0][1] if frames else ""
        return ALLOCATOR if "libc.so" in leaf or "libstdc++" in leaf else OTHER
    if any(name in symbols for name in _CPP_SYSTEM_FRAMES):
        return CPP_SYSTEMS
    return FRAMEWORK


def samples(script_output: str):
    """Call chains of ``perf script -F ip,sym,dso`` output, one list per sample."""
    frames: list[tuple[str, str]] = []
    for line in script_output.splitlines():
        if not line.strip():
            if frames:
                yield frames
            frames = []
            continue
        m = _FRAME.match(line)
        if m:
            frames.append((m.group(1), m.group(2)))
    if frames:
        yield frames


def sampled(sim, t_end: float, frequency: int, data: Path) -> float:
    """Advance ``sim`` to ``t_end`` under ``perf record``; returns the thread CPU (s)."""
    perf = subprocess.Popen(
        ["perf", "record", "-q", "-F", str(frequency), "-g", "-p", str(os.getpid()),
         "-o", str(data)],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
    )  # fmt: skip
    time.sleep(1.0)  # perf attaches
    if perf.poll() is not None:
        raise SystemExit(f"perf record failed: {perf.stderr.read().decode().strip()}")
    c = time.thread_time()
    sim.AdvanceTo(t_end)
    cpu = time.thread_time() - c
    perf.send_signal(signal.SIGINT)
    perf.wait(timeout=60)
    return cpu


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--skill", required=True)
    ap.add_argument("--seconds", type=float, default=4.0, help="simulated s per diagram")
    ap.add_argument("--frequency", type=int, default=2000, help="samples per second")
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    if shutil.which("perf") is None:
        raise SystemExit("perf_step.py needs Linux perf on the path")
    use_source(ROOT)
    from bench_ladder import _held
    from pydrake.systems.analysis import Simulator

    from fmil_drake.diagrams.plan import plan_reproduction
    from fmil_drake.diagrams.reproduction import (
        build_reproduction,
        reproduction_station,
        start_at_rest,
    )
    from fmil_drake.io.scenario import default_scenario
    from fmil_drake.learning.skill import ForceMotionSkill

    s = default_scenario()
    plan = plan_reproduction(s, ForceMotionSkill.load(args.skill))
    t0, dt = plan.timeline.drawing_start + 0.5, plan.timeline.time_step

    def floor():
        diagram, plant, ur5, q0 = _held(s, plan, station=False)
        sim = Simulator(diagram)
        plant.SetPositions(plant.GetMyMutableContextFromRoot(sim.get_mutable_context()), ur5, q0)
        return sim

    def reproduction():
        rd = build_reproduction(reproduction_station(s, plan), plan)
        sim = Simulator(rd.diagram)
        root = sim.get_mutable_context()
        start_at_rest(rd.diagram, root, rd.scene, rd.q_initial, rd.robot, rd.model, rd.seed)
        return sim

    result = {}
    with tempfile.TemporaryDirectory() as tmp:
        for name, make in (("floor", floor), ("reproduction", reproduction)):
            sim = make()
            sim.Initialize()
            sim.AdvanceTo(t0)
            data = Path(tmp) / f"{name}.data"
            cpu = sampled(sim, t0 + args.seconds, args.frequency, data)
            script = subprocess.run(
                ["perf", "script", "-i", str(data), "-F", "ip,sym,dso"],
                capture_output=True,
                text=True,
                check=True,
            ).stdout
            counts = Counter(classify(f) for f in samples(script))
            total = sum(counts.values())
            us = cpu / (args.seconds / dt) * 1e6
            result[name] = {
                "us_per_step": us,
                "samples": total,
                "share": {c: counts[c] / total for c in CLASSES},
            }
    print("| class | floor (% / us per step) | reproduction (% / us per step) |")
    print("| --- | --- | --- |")
    for c in CLASSES:
        cells = [
            f"{100 * r['share'][c]:.1f} / {r['share'][c] * r['us_per_step']:.0f}"
            for r in result.values()
        ]
        print(f"| {c} | {' | '.join(cells)} |")
    print(
        f"| whole step (thread CPU, sampled) | {result['floor']['us_per_step']:.0f} | "
        f"{result['reproduction']['us_per_step']:.0f} |"
    )
    print(json.dumps(result))
    if args.json:
        Path(args.json).write_text(json.dumps(result, indent=1))


if __name__ == "__main__":
    main()
