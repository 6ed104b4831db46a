"""Where one reproduction step's time goes: by system, by port evaluation, by logger.

    .venv/bin/python benchmarks/profile_step.py [--skill FILE] [--seconds 2] [--json FILE]

The default scenario's reproduction diagram is built (the skill from ``--skill``, else
``runs/demo/skill.npz``, else learned from the default demonstrations), simulated to the
start of the drawing plus 0.5 s, and then measured over ``--seconds`` of the drawing (in
contact), in microseconds of the simulating thread's CPU time (``time.thread_time``) per
1 ms step:

1. **plain**: the step as it runs, nothing instrumented;
2. **by system and port**: every method of every ``fmil_drake`` LeafSystem subclass and
   every ``InputPort.Eval`` wrapped with a timer that keeps a stack, so each entry is
   *exclusive* time: a method's own Python (numpy included) without the Python callbacks it
   causes; a port's ``Eval`` is the C++ work upstream of that input (Drake's systems and
   caches, pybind's crossing) without the Python calcs it triggers, which count to their own
   systems.  What is left of the step is Drake's framework share: the plant's discrete step
   (contact solver), the C++ systems no Python port pulls, the loggers, event dispatch;
3. **loggers**: the same diagram rebuilt without groups of its logged signals, measured
   in turns with a plain one (``--repeats`` rounds of ``--logger-window`` s each): the median
   of the rounds' differences per group, and their interquartile range;
4. **cProfile**: the functions with the most own time (``--top``).

The instrumentation costs time of its own (a few tenths of a microsecond per wrapped
call); the instrumented total is printed beside the plain one.  This machine is shared:
compare the rows of one run.
"""

from __future__ import annotations

import argparse
import cProfile
import json
import pstats
import sys
import time
from collections import defaultdict
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from instrument import ROOT, Instrument, use_source  # noqa: E402  (benchmarks/instrument.py)

# This checkout's package (not an installed one) with the tests' offline Drake cache.
use_source(ROOT)
import numpy as np  # noqa: E402
from pydrake.systems.analysis import Simulator  # noqa: E402
from pydrake.systems.framework import InputPort, LeafSystem  # noqa: E402

import fmil_drake  # noqa: E402
from fmil_drake.diagrams import reproduction  # noqa: E402
from fmil_drake.diagrams.demonstration import start_at_rest  # noqa: E402
from fmil_drake.io.scenario import default_scenario  # noqa: E402
from fmil_drake.learning import ForceMotionSkill  # noqa: E402

#: Logged signals left out together (names as in ReproductionDiagram.logs; one logger per
#: period, :mod:`fmil_drake.diagrams.signal_logs`).
LOGGER_GROUPS = {
    "every 1 ms (state, contact_forces)": ("state", "contact_forces"),
    "every control period (correction, tau_applied, force_filtered, tau_ext_estimate, "
    "state_measured, offset)": (
        "correction",
        "tau_applied",
        "force_filtered",
        "tau_ext_estimate",
        "state_measured",
        "offset",
    ),
    "at 10 Hz (plane, protective, tare, drag, weights, leak)": (
        "plane",
        "protective",
        "tare",
        "drag",
        "weights",
        "leak",
    ),
}


def load_skill(path: str | None, scenario) -> ForceMotionSkill:
    for p in ([path] if path else []) + [str(ROOT / "runs" / "demo" / "skill.npz")]:
        if Path(p).is_file():
            return ForceMotionSkill.load(p)
    from fmil_drake.run import pipeline

    skill, _ = pipeline.learn(scenario, pipeline.demonstrate(scenario))
    return skill


def build(scenario, skill, removed: tuple[str, ...] = ()):
    """The reproduction diagram without the logged signals named in ``removed`` (a period
    whose signals are all removed has no logger; the ports only they read are then not
    evaluated at all: part of what the logging costs)."""
    names = [n for group in LOGGER_GROUPS.values() for n in group]
    original = reproduction.log_signals
    seen = []

    def log_signals(builder, signals):
        seen.extend(signals)
        return original(builder, {k: v for k, v in signals.items() if k not in removed})

    reproduction.log_signals = log_signals
    try:
        rd = reproduction.build_reproduction_diagram(scenario, skill)
    finally:
        reproduction.log_signals = original
    if sorted(seen) != sorted(names):
        raise SystemExit(
            f"the reproduction's logged signals changed: {sorted(seen)}; update LOGGER_GROUPS"
        )
    return rd


def start(rd, warm_s: float = 0.5) -> tuple[Simulator, float]:
    sim = Simulator(rd.diagram)
    root = sim.get_mutable_context()
    start_at_rest(rd.diagram, root, rd.scene, rd.q_initial, rd.robot, rd.model, rd.seed)
    sim.Initialize()
    t = rd.timeline.drawing_start + warm_s
    sim.AdvanceTo(t)
    return sim, t


def cpu_us_per_step(sim, t0: float, seconds: float, dt: float) -> float:
    c = time.thread_time()
    sim.AdvanceTo(t0 + seconds)
    return (time.thread_time() - c) / (seconds / dt) * 1e6


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--skill", default=None)
    ap.add_argument("--seconds", type=float, default=2.0)
    ap.add_argument("--repeats", type=int, default=12, help="rounds of the logger comparison")
    ap.add_argument(
        "--logger-window",
        type=float,
        default=0.25,
        help="simulated seconds per diagram and round of the logger comparison",
    )
    ap.add_argument("--top", type=int, default=15)
    ap.add_argument("--json", default=None, help="write the figures to this file")
    args = ap.parse_args()
    s = default_scenario()
    dt = s.simulation.time_step
    skill = load_skill(args.skill, s)
    steps = args.seconds / dt
    out: dict = {"seconds": args.seconds, "time_step_s": dt}

    # 1: plain.  2: instrumented, on a diagram built with the wrappers in place (the
    # systems' callbacks are bound when they are declared).
    rd_plain = build(s, skill)
    sim_plain, tp = start(rd_plain)
    out["plain_us_per_step"] = cpu_us_per_step(sim_plain, tp, args.seconds, dt)
    inst = Instrument()
    inst.install(fmil_drake, LeafSystem, InputPort)
    try:
        rd = build(s, skill)
        sim, t = start(rd)
        inst.clear()  # named now (the first calls came before set_name)
        c = time.thread_time()
        sim.AdvanceTo(t + args.seconds)
    finally:
        inst.remove()
    total = (time.thread_time() - c) / steps * 1e6
    out["instrumented_us_per_step"] = total
    rows = sorted(
        ((k, v / steps * 1e6, inst.calls[k] / steps) for k, v in inst.time.items()),
        key=lambda r: -r[1],
    )
    by_system = defaultdict(float)
    for (kind, name, _), us, _ in rows:
        if kind == "system":
            by_system[name] += us
    ports = sum(us for (kind, _, _), us, _ in rows if kind == "port")
    out["systems_us_per_step"] = dict(sorted(by_system.items(), key=lambda kv: -kv[1]))
    out["ports_us_per_step"] = {f"{name}": us for (kind, name, _), us, _ in rows if kind == "port"}
    out["methods"] = [
        {"system": name, "method": meth, "us_per_step": us, "calls_per_step": n}
        for (kind, name, meth), us, n in rows
        if kind == "system"
    ]
    out["framework_us_per_step"] = total - sum(by_system.values()) - ports

    # 3: loggers: a plain diagram and one without each group, measured in turns (windows of
    # --seconds, --repeats rounds, the median), so the machine's drift falls on all alike.
    groups = {**LOGGER_GROUPS, "all of them": tuple(n for g in LOGGER_GROUPS.values() for n in g)}
    sims = {"plain": start(build(s, skill))}
    for label, group in groups.items():
        sims[label] = start(build(s, skill, removed=group))
    runs = defaultdict(list)
    w = args.logger_window
    for r in range(args.repeats):
        for label, (sm, t0) in sims.items():
            runs[label].append(cpu_us_per_step(sm, t0 + r * w, w, dt))
    plain_runs = np.array(runs["plain"])
    out["loggers_us_per_step"] = {
        k: float(np.median(plain_runs - np.array(runs[k]))) for k in groups
    }
    out["loggers_spread_us_per_step"] = {
        k: float(np.subtract(*np.percentile(plain_runs - np.array(runs[k]), [75, 25])))
        for k in groups
    }
    out["plain_rounds_us_per_step"] = runs["plain"]

    # The plant alone on the same path (bench_speed.py's floor).
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from bench_speed import drawing_floor

    out["floor_us_per_step"] = drawing_floor(s, rd_plain, args.seconds)[1]

    # 4: cProfile over a plain diagram
    rd_p = build(s, skill)
    sim_p, tq = start(rd_p)
    prof = cProfile.Profile(time.thread_time)
    prof.enable()
    sim_p.AdvanceTo(tq + args.seconds)
    prof.disable()
    st = pstats.Stats(prof)
    top = sorted(st.stats.items(), key=lambda kv: -kv[1][2])[: args.top]
    out["cprofile_top"] = [
        {
            "function": f"{Path(f).name}:{line}({fn})" if line else fn,
            "own_us_per_step": v[2] / steps * 1e6,
            "calls_per_step": v[1] / steps,
        }
        for (f, line, fn), v in top
    ]

    print(
        f"## Where a reproduction step's time goes ({args.seconds:g} s of the drawing, "
        "thread CPU, us per 1 ms step)\n"
    )
    rounds = out["plain_rounds_us_per_step"]
    print(
        f"plain step: {out['plain_us_per_step']:.0f} us (in the logger rounds "
        f"{min(rounds):.0f} to {max(rounds):.0f}); instrumented: {total:.0f} us; "
        "the plant alone on the same path (floor): "
        f"{out['floor_us_per_step']:.0f} us\n"
    )
    print("| system | us/step | share |\n| --- | --- | --- |")
    for name, us in out["systems_us_per_step"].items():
        print(f"| {name} | {us:.1f} | {us / total:.0%} |")
    print(f"| port evaluations (C++ upstream) | {ports:.1f} | {ports / total:.0%} |")
    print(
        f"| Drake framework (plant step, C++ systems, loggers, dispatch) | "
        f"{out['framework_us_per_step']:.1f} | {out['framework_us_per_step'] / total:.0%} |"
    )
    print("\n| system.method | us/step | calls/step |\n| --- | --- | --- |")
    for r in out["methods"]:
        if r["us_per_step"] >= 0.5:
            print(
                f"| {r['system']}.{r['method']} | {r['us_per_step']:.1f} | "
                f"{r['calls_per_step']:.2f} |"
            )
    print("\n| input port evaluated (C++ upstream of it) | us/step |\n| --- | --- |")
    for name, us in out["ports_us_per_step"].items():
        if us >= 0.5:
            print(f"| {name} | {us:.1f} |")
    print("\n| loggers left out | saves us/step | interquartile range |\n| --- | --- | --- |")
    for label, us in out["loggers_us_per_step"].items():
        print(f"| {label} | {us:.1f} | {out['loggers_spread_us_per_step'][label]:.1f} |")
    print("\n| cProfile: own time | us/step | calls/step |\n| --- | --- | --- |")
    for r in out["cprofile_top"]:
        print(f"| `{r['function']}` | {r['own_us_per_step']:.1f} | {r['calls_per_step']:.2f} |")
    if args.json:
        Path(args.json).write_text(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
