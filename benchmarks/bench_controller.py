"""Per-step cost of the RBFNN controllers and the path-IK time (docs/DESIGN.md).

    .venv/bin/python benchmarks/bench_controller.py [--duration 6]

1. Path IK: a 30 s, 1 kHz pen-tip circle (30001 samples) -> joint trajectory, best of 3.
2. Free-space tracking on the scene (small circle 2 cm in front of the board): max joint
   tracking error after 1 s, adaptive vs conventional, and the controller's own cost per
   simulated step (torque output + weight update, timed inside the simulation), plus the whole
   simulation's real-time factor.  "In the simulation" includes evaluating the input ports
   (the upstream TrajectorySource); "fixed inputs" is the controller alone.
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

from fmil_drake.diagrams.tracking import free_space_circle, simulate_tracking  # noqa: E402
from fmil_drake.io.scenario import default_scenario  # noqa: E402
from fmil_drake.systems.rbfnn_controller import (  # noqa: E402
    AdaptiveRBFNNController,
    ConventionalRBFNNController,
)
from fmil_drake.world.scene import make_plant_model  # noqa: E402
from fmil_drake.world.trajectory import ChainKinematics, circle_path, tip_path_to_joint_trajectory  # noqa: E402


def timed(cls):
    """A subclass that accumulates the wall time of the torque output and the update."""

    class Timed(cls):
        def __init__(self, *a, **k):
            super().__init__(*a, **k)
            self.t_calc = self.t_update = 0.0
            self.n_calc = self.n_update = 0

        def _calc_torque(self, context, out):
            t0 = time.perf_counter()
            super()._calc_torque(context, out)
            self.t_calc += time.perf_counter() - t0
            self.n_calc += 1

        def _update(self, context, state):
            t0 = time.perf_counter()
            super()._update(context, state)
            self.t_update += time.perf_counter() - t0
            self.n_update += 1

    Timed.__name__ = cls.__name__
    return Timed


def bench_path_ik(scenario) -> float:
    model = make_plant_model(scenario.cell())
    tip = model.GetFrameByName("tool_tip")
    n = scenario.board_normal
    centre = np.asarray(scenario.board.center) + 0.02 * n
    t, p, pd, pdd = circle_path(centre, n, 0.05, 6.0, 30.0)
    kin = ChainKinematics.from_plant(model, tip)
    best = np.inf
    for _ in range(3):
        t0 = time.perf_counter()
        tip_path_to_joint_trajectory(
            model, tip, t, p, pd, pdd, n, scenario.robot.q0, kinematics=kin
        )
        best = min(best, time.perf_counter() - t0)
    t0 = time.perf_counter()
    ChainKinematics.from_plant(model, tip)
    print(
        f"path IK, 30 s at 1 kHz ({len(t)} samples): {best:.3f} s "
        f"(+ {time.perf_counter() - t0:.3f} s to build the kinematic model once)"
    )
    return best


def bench_fixed_inputs(traj, cls, n_steps: int = 20000) -> float:
    """The controller's own cost per step (torque + update), inputs fixed, no upstream."""
    from pydrake.systems.framework import BasicVector

    c = cls(traj.samples())
    ctx = c.CreateDefaultContext()
    k = len(traj.t) // 2
    c.state_input.FixValue(ctx, np.hstack([traj.q[k] + 1e-4, traj.qd[k]]))
    c.desired_input.FixValue(ctx, traj.samples()[k])
    out = BasicVector(traj.num_joints)
    state = c.AllocateDiscreteVariables()
    t0 = time.perf_counter()
    for i in range(n_steps):
        ctx.SetTime(i * 1e-3)
        c._calc_torque(ctx, out)
        c._update(ctx, state)
    per_step = (time.perf_counter() - t0) / n_steps * 1e6
    print(f"{cls.__name__}: {per_step:.1f} us per step with fixed inputs (torque + update)")
    return per_step


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--duration", type=float, default=6.0)
    args = ap.parse_args()
    scenario = default_scenario()
    bench_path_ik(scenario)
    traj = free_space_circle(scenario, duration_s=args.duration)
    for cls in (AdaptiveRBFNNController, ConventionalRBFNNController):
        bench_fixed_inputs(traj, cls)
    captured = {}
    for cls in (AdaptiveRBFNNController, ConventionalRBFNNController):
        T = timed(cls)
        orig_init = T.__init__

        def init(self, *a, _orig=orig_init, **k):
            _orig(self, *a, **k)
            captured["ctrl"] = self

        T.__init__ = init
        r = simulate_tracking(scenario, traj, T)
        c = captured["ctrl"]
        per_step = (c.t_calc + c.t_update) / max(c.n_update, 1) * 1e6
        print(
            f"{cls.__name__}: max |E| after 1 s = {r.max_error_after(1.0):.3e} rad; "
            f"controller {per_step:.1f} us per step (torque {c.t_calc / c.n_calc * 1e6:.1f} "
            f"us x {c.n_calc / c.n_update:.2f} calls, update "
            f"{c.t_update / c.n_update * 1e6:.1f} us); nodes {c.num_nodes}; "
            f"simulation {traj.t[-1] / r.wall_time_s:.2f}x real time; max |tau|/limit "
            f"{np.max(np.abs(r.torque) / c._limit):.3f}"
        )


if __name__ == "__main__":
    main()
