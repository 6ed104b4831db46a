"""Per-step cost of the sensing model (issue 12): the plant at 1 ms with and without joint
friction, and with the sensor model, in one process (same machine, same load).

    PYTHONPATH=. .venv/bin/python benchmarks/bench_sensing.py [--seconds 5] [--repeats 3]

The arm is held on a slow joint sinusoid by Drake's ``JointStiffnessController`` (C++, so
what is measured is the plant plus the sensing systems, not Python controllers), in free
space.  Variants: ``plain`` (no friction, no sensor model: the ideal profile's plant),
``friction`` (the e-series joint friction: joint damping + the Coulomb/Stribeck primitives),
``friction + sensors`` (and the e-series sensor model: noise, quantization, latency).
Prints microseconds per 1 ms step (the median of the repeats) and the real-time factor.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def build(variant: str):
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.controllers import JointStiffnessController
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import TrajectorySource
    from pydrake.trajectories import PiecewisePolynomial

    from fmil_drake.io.scenario import default_scenario
    from fmil_drake.world.scene import add_scene, make_plant_model
    from fmil_drake.world.sensing import add_robot_sensing, joint_damping

    s = default_scenario()
    s.sensing.profile = "ideal" if variant == "plain" else "e-series"
    if variant == "friction":  # friction only: no sensor model
        for name in (
            "current_noise_A",
            "current_resolution_A",
            "encoder_resolution_rad",
            "velocity_noise_rad_s",
        ):
            setattr(s.sensing, name, 0.0)
        s.sensing.latency_cycles = 0
    s.board.center = [1.5, 0.1, 0.45]  # out of reach: free space
    s.obstacles = []
    builder = DiagramBuilder()
    scene = add_scene(builder, s.cell(), joint_damping=joint_damping(s.sensing_parameters))
    model = make_plant_model(s.cell())
    robot = add_robot_sensing(builder, scene, s.sensing_slice(), model)
    t = np.linspace(0.0, 20.0, 401)
    q = np.asarray(s.robot.q0)[:, None] + 0.1 * np.sin(2 * np.pi * 0.3 * t)[None, :]
    traj = PiecewisePolynomial.CubicShapePreserving(t, q, True)
    kp = np.array([800.0, 800.0, 600.0, 120.0, 60.0, 10.0])
    ctx = model.CreateDefaultContext()
    model.SetPositions(ctx, s.robot.q0)
    kd = 2.0 * np.sqrt(kp * np.diag(model.CalcMassMatrix(ctx)))
    servo = builder.AddSystem(JointStiffnessController(model, kp, kd))
    src = builder.AddSystem(TrajectorySource(traj, 1))
    builder.Connect(
        scene.plant.get_state_output_port(scene.ur5), servo.get_input_port_estimated_state()
    )
    builder.Connect(src.get_output_port(), servo.get_input_port_desired_state())
    builder.Connect(
        servo.get_output_port_actuation(), scene.plant.get_actuation_input_port(scene.ur5)
    )
    # The measured signals are evaluated as the loop would (a logger at the control period).
    from pydrake.systems.primitives import LogVectorOutput

    LogVectorOutput(robot.measured_state, builder, s.control_period_s)
    LogVectorOutput(robot.measured_torque, builder, s.control_period_s)
    diagram = builder.Build()
    sim = Simulator(diagram)
    scene.plant.SetPositions(
        scene.plant.GetMyMutableContextFromRoot(sim.get_mutable_context()), scene.ur5, s.robot.q0
    )
    sim.Initialize()
    return sim, s.simulation.time_step


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seconds", type=float, default=5.0)
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    sys.path.insert(0, str(ROOT))
    sys.path.insert(0, str(ROOT / "tests"))
    os.environ.setdefault("DRAKE_ALLOW_NETWORK", "none")
    import conftest  # noqa: F401  (offline Drake cache, as in the tests)

    results = {}
    for _ in range(args.repeats):
        for variant in ("plain", "friction", "friction + sensors"):
            sim, dt = build(variant)
            sim.AdvanceTo(0.2)
            start = time.perf_counter()
            sim.AdvanceTo(0.2 + args.seconds)
            us = (time.perf_counter() - start) / (args.seconds / dt) * 1e6
            results.setdefault(variant, []).append(us)
    base = float(np.median(results["plain"]))
    for variant, values in results.items():
        us = float(np.median(values))
        print(
            f"{variant:>20}: {us:6.1f} us per 1 ms step ({1e3 / us:5.1f}x real time, "
            f"{us - base:+5.1f} us vs plain)"
        )


if __name__ == "__main__":
    main()
