"""What each layer of the reproduction adds to the plant's own step, in one process.

    .venv/bin/python benchmarks/bench_ladder.py --skill SKILL.npz [--window 0.5] [--rounds 12]

The default scenario's plan (its joint path pressed 0.5 mm into the board), simulated from
0.5 s into the drawing by these diagrams in turns, ``--window`` seconds each, ``--rounds``
rounds (each diagram's median, and the interquartile range):

* ``floor``: the plant alone, held on the path by Drake's C++ ``JointStiffnessController``
  (``bench_speed.py``'s floor);
* ``station``: the whole station (friction, sensor model, observer, Kalman filter), the same
  C++ controller reading the plant's state: what the sensing chain costs;
* ``reproduction, no loggers``: the reproduction diagram with its loggers left out;
* ``reproduction, a logger per signal``: its signals logged by a logger each;
* ``reproduction``: the reproduction diagram as built (a logger per period).

Thread CPU, microseconds per 1 ms plant step; with ``--json FILE`` the figures as JSON too.
The differences between neighbouring rows are the layers' costs.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from instrument import ROOT, use_source  # benchmarks/instrument.py


def _held(scenario, plan, station: bool):
    """A diagram holding the arm on the plan's path (0.5 mm into the board): the bare plant's
    scene, or the reproduction's station; returns (diagram, plant, ur5, q0)."""
    import conftest

    from pydrake.systems.controllers import JointStiffnessController
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import TrajectorySource
    from pydrake.trajectories import PiecewisePolynomial

    from fmil_drake.diagrams.reproduction import reproduction_station
    from fmil_drake.world.scene import add_scene, make_plant_model

    traj = plan.joints
    q = traj.q + 0.0005 * plan.normal_map  # 0.5 mm along -normal: into the board
    path = PiecewisePolynomial.FirstOrderHold(traj.t, q.T)
    builder = DiagramBuilder()
    model = make_plant_model(scenario.cell())
    if not station:
        scene = add_scene(builder, scenario.cell())
        conftest.hold_arm(builder, scene, model, path, scenario.baseline.kp, damping_ratio=0.7)
        return builder.Build(), scene.plant, scene.ur5, q[0]
    st = builder.AddSystem(reproduction_station(scenario, plan))
    ctx = model.CreateDefaultContext()
    model.SetPositions(ctx, q[0])
    kp = scenario.baseline.kp
    kd = 2.0 * 0.7 * (kp * model.CalcMassMatrix(ctx).diagonal()) ** 0.5
    ctrl = builder.AddSystem(JointStiffnessController(model, kp, kd))
    src = builder.AddSystem(TrajectorySource(path, output_derivative_order=1))
    builder.Connect(st.port("truth.state"), ctrl.get_input_port_estimated_state())
    builder.Connect(src.get_output_port(), ctrl.get_input_port_desired_state())
    builder.Connect(ctrl.get_output_port_actuation(), st.GetInputPort("ur5.actuation"))
    return builder.Build(), st.plant, st.scene.ur5, q[0]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--skill", required=True)
    ap.add_argument("--source", default=str(ROOT))
    ap.add_argument("--window", type=float, default=0.5, help="seconds per turn")
    ap.add_argument("--rounds", type=int, default=12)
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    use_source(args.source)
    import numpy as np
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.primitives import LogVectorOutput

    from fmil_drake.diagrams import reproduction
    from fmil_drake.diagrams.plan import plan_reproduction
    from fmil_drake.diagrams.reproduction import build_reproduction, start_at_rest
    from fmil_drake.diagrams.signal_logs import LoggedSignal
    from fmil_drake.io.scenario import default_scenario
    from fmil_drake.learning.skill import ForceMotionSkill

    s = default_scenario()
    plan = plan_reproduction(s, ForceMotionSkill.load(args.skill))
    t0, dt = plan.timeline.drawing_start + 0.5, plan.timeline.time_step

    def reproduction_sim(logging: str):
        original = reproduction.log_signals

        def one_per_signal(builder, signals):  # each signal its own logger
            out = {}
            for name, (port, period) in signals.items():
                sink = LogVectorOutput(port, builder, period)
                sink.set_name(f"log_{name}")
                out[name] = LoggedSignal(sink, 0, port.size())
            return out

        reproduction.log_signals = {
            "none": lambda builder, signals: {},
            "per signal": one_per_signal,
            "per period": original,
        }[logging]
        try:
            rd = build_reproduction(reproduction.reproduction_station(s, plan), plan)
        finally:
            reproduction.log_signals = original
        sim = Simulator(rd.diagram)
        root = sim.get_mutable_context()
        start_at_rest(rd.diagram, root, rd.scene, rd.q_initial, rd.robot, rd.model, rd.seed)
        return sim

    def held_sim(station: bool):
        diagram, plant, ur5, q0 = _held(s, plan, station)
        sim = Simulator(diagram)
        ctx = plant.GetMyMutableContextFromRoot(sim.get_mutable_context())
        plant.SetPositions(ctx, ur5, q0)
        return sim

    rows = {
        "floor": lambda: held_sim(False),
        "station": lambda: held_sim(True),
        "reproduction, no loggers": lambda: reproduction_sim("none"),
        "reproduction, a logger per signal": lambda: reproduction_sim("per signal"),
        "reproduction": lambda: reproduction_sim("per period"),
    }
    sims, clock = {}, {}
    for name, make in rows.items():
        sims[name] = make()
        sims[name].Initialize()
        sims[name].AdvanceTo(t0)
        clock[name] = t0
    times = {name: [] for name in rows}
    for _ in range(args.rounds):  # the diagrams in turns, one window each
        for name, sim in sims.items():
            c = time.thread_time()
            clock[name] += args.window
            sim.AdvanceTo(clock[name])
            times[name].append((time.thread_time() - c) / (args.window / dt) * 1e6)
    out = {name: statistics.median(v) for name, v in times.items()}
    floor = out["floor"]
    print("| diagram | us/step | x floor | interquartile range |\n| --- | --- | --- | --- |")
    for name, us in out.items():
        q1, q3 = np.percentile(times[name], [25, 75])
        print(f"| {name} | {us:.1f} | {us / floor:.2f} | {q3 - q1:.1f} |")
    result = {"us_per_step": out, "rounds": {k: np.round(v, 1).tolist() for k, v in times.items()}}
    print(json.dumps(result))
    if args.json:
        Path(args.json).write_text(json.dumps(result, indent=1))


if __name__ == "__main__":
    main()
