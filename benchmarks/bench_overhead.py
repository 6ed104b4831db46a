"""The floor under the reproduction's speed: Drake's plant step, and what Python systems add.

    .venv/bin/python benchmarks/bench_overhead.py [--seconds 0.5] [--repeats 5]

The UR5 with the pen pressed 0.5 mm into the board (about 10 N) is held by Drake's
``JointStiffnessController`` (C++) and simulated at the scenario's 1 ms step; then the same
with do-nothing LeafSystems added that each declare a periodic discrete update, evaluate the
plant's state input and write a state output port (what each stateful stage of the
reproduction does at the least), and with as many Drake ``ZeroOrderHold``s (C++) for
comparison.  Without contact (the pen 1 cm off the board) as a further row, and the first
row again with Drake's deprecated TAMSI solver (``--tamsi``; for comparison only, the project
does not use it).  Best of ``--repeats`` batches of ``--seconds`` simulated seconds,
microseconds per step.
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
import conftest  # noqa: E402  (offline Drake cache and hold_arm, as in the tests)

from pydrake.systems.analysis import Simulator  # noqa: E402
from pydrake.systems.framework import DiagramBuilder, LeafSystem  # noqa: E402
from pydrake.systems.primitives import ZeroOrderHold  # noqa: E402
from pydrake.trajectories import PiecewisePolynomial  # noqa: E402

from fmil_drake.scenario import default_scenario  # noqa: E402

try:  # a tree before the package regroup (first: the editable
    from fmil_drake.kinematics import solve_tip_ik  # noqa: E402   install lends every tree
    from fmil_drake.scene import add_scene, make_plant_model  # noqa: E402   the new modules)
except ImportError:
    from fmil_drake.world.kinematics import solve_tip_ik  # noqa: E402
    from fmil_drake.world.scene import add_scene, make_plant_model  # noqa: E402


class DoNothing(LeafSystem):
    """A periodic update that copies q into its state: the least a stateful stage does."""

    def __init__(self, n: int, time_step: float):
        super().__init__()
        self._n = n
        self.state_input = self.DeclareVectorInputPort("state", 2 * n)
        group = self.DeclareDiscreteState(n)
        self.DeclarePeriodicDiscreteUpdateEvent(time_step, 0.0, self._update)
        self.DeclareStateOutputPort("y", group)

    def _update(self, context, xd):
        xd.set_value(self.state_input.Eval(context)[: self._n])


def us_per_step(
    kind: str, count: int, depth: float, seconds: float, repeats: int, approximation: str = "sap"
) -> float:
    s = default_scenario()
    s.simulation.discrete_contact_approximation = approximation
    dt = s.simulation.time_step
    builder = DiagramBuilder()
    scene = add_scene(builder, s.cell())
    model = make_plant_model(s.cell())
    tip = model.GetFrameByName("tool_tip" if model.HasFrameNamed("tool_tip") else "pen_tip")
    c, n = np.asarray(s.board.center, float), s.board_normal
    q = solve_tip_ik(model, tip, c - depth * n, n, s.robot.q0)
    conftest.hold_arm(
        builder,
        scene,
        model,
        PiecewisePolynomial.ZeroOrderHold([0.0, 1e3], np.column_stack([q, q])),
        s.baseline.kp,
        damping_ratio=0.7,
    )
    state = scene.plant.get_state_output_port(scene.ur5)
    for _ in range(count):
        extra = builder.AddSystem(DoNothing(6, dt) if kind == "python" else ZeroOrderHold(dt, 12))
        builder.Connect(state, extra.get_input_port(0))
    sim = Simulator(builder.Build())
    root = sim.get_mutable_context()
    scene.plant.SetPositions(scene.plant.GetMyMutableContextFromRoot(root), scene.ur5, q)
    sim.Initialize()
    sim.AdvanceTo(0.3)
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        sim.AdvanceTo(root.get_time() + seconds)
        best = min(best, (time.perf_counter() - t0) / (seconds / dt))
    return best * 1e6


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seconds", type=float, default=0.5)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--tamsi", action="store_true", help="also time Drake's deprecated TAMSI")
    args = ap.parse_args()
    rows = [
        ("C++ controller only, in contact", "cpp", 0, 5e-4),
        ("+ 1 ZeroOrderHold (C++)", "cpp", 1, 5e-4),
        ("+ 3 ZeroOrderHolds (C++)", "cpp", 3, 5e-4),
        ("+ 1 do-nothing Python system", "python", 1, 5e-4),
        ("+ 3 do-nothing Python systems", "python", 3, 5e-4),
        ("C++ controller only, no contact", "cpp", 0, -0.01),
    ]
    for label, kind, count, depth in rows:
        us = us_per_step(kind, count, depth, args.seconds, args.repeats)
        print(f"{label:36s} {us:6.0f} us per step ({1e3 / us:4.1f}x real time)")
    if args.tamsi:
        us = us_per_step("cpp", 0, 5e-4, args.seconds, args.repeats, "tamsi")
        print(
            f"{'same, TAMSI (deprecated)':36s} {us:6.0f} us per step ({1e3 / us:4.1f}x real time)"
        )


if __name__ == "__main__":
    main()
