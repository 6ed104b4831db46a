"""Per-step cost of the demonstration-phase LeafSystems, and the simulation's speed.

    .venv/bin/python benchmarks/bench_systems.py [--repeats 5000]

Each system's per-step work (its periodic update plus its output calc, i.e. what the Simulator
pays once per 1 ms step) is timed with fixed, realistic inputs taken from a short recorded
demonstration; best of 5 batches.  Then a 6 s demonstration is simulated end to end for the
real-time factor.  Numbers go to docs/RESULTS.md.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
os.environ.setdefault("DRAKE_ALLOW_NETWORK", "none")
import conftest  # noqa: E402,F401  (offline Drake cache, as in the tests)

from fmil_drake.diagrams.demonstration import (  # noqa: E402
    build_demonstration_diagram,
    simulate,
    to_demonstration,
)
from fmil_drake.io.scenario import default_scenario  # noqa: E402
from fmil_drake.systems.force_kalman_filter import ForceKalmanFilter  # noqa: E402


def best_us(fn, repeats: int, batches: int = 5) -> float:
    best = float("inf")
    for _ in range(batches):
        t0 = time.perf_counter()
        for _ in range(repeats):
            fn()
        best = min(best, (time.perf_counter() - t0) / repeats)
    return best * 1e6


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=5000)
    args = ap.parse_args()
    s = default_scenario()
    s.demonstration.duration_s = 6.0
    dd = build_demonstration_diagram(s, 0)
    logs = simulate(dd, s)
    demo = to_demonstration(dd, logs)
    print(
        f"demonstration, 6 s simulated: real-time factor {logs.realtime_factor:.2f} "
        f"({logs.wall_time_s / 6.0 * 1e3:.0f} us per 1 ms step, whole diagram)"
    )
    k = len(demo.t) // 2
    x = np.concatenate([demo.q[k], demo.v[k]])

    obs = dd.observer
    ctx = obs.CreateDefaultContext()
    obs.state_input.FixValue(ctx, x)
    obs.applied_torque_input.FixValue(ctx, demo.tau_applied[k])
    xd = obs.AllocateDiscreteVariables()

    def observer_step():  # its outputs are state output ports (C++)
        obs._update(ctx, xd)

    kf = ForceKalmanFilter(s.kalman, s.simulation.time_step)  # Drake LinearSystem (C++)
    kctx = kf.CreateDefaultContext()
    kf.measurement_input.FixValue(kctx, demo.force_estimate[k])
    ksub = kf.GetMutableSubsystemContext(kf.linear_system, kctx)
    kxd = kf.linear_system.AllocateDiscreteVariables()

    def kalman_step():
        kf.linear_system.CalcForcedDiscreteVariableUpdate(ksub, kxd)
        kf.force_output.Eval(kctx)

    te = dd.teacher
    tctx = te.CreateDefaultContext()
    tctx.SetTime(float(demo.t[k]))
    te.state_input.FixValue(tctx, x)
    te.felt_force_input.FixValue(tctx, [demo.true_pressing_force[k]])
    txd = te.AllocateDiscreteVariables()

    def teacher_step():
        te._update_feel(tctx, txd)
        te._calc(tctx, _BV6)
        te._calc_force_command(tctx, _BV1)

    for name, fn in (
        ("MomentumObserver", observer_step),
        ("ForceKalmanFilter", kalman_step),
        ("CartesianImpedanceTeacher", teacher_step),
    ):
        print(f"{name:28s} {best_us(fn, args.repeats):7.1f} us per step")


if __name__ == "__main__":
    from pydrake.systems.framework import BasicVector

    _BV1, _BV3, _BV6 = BasicVector(1), BasicVector(3), BasicVector(6)
    main()
