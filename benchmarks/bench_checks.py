"""What the scene checks and the contact watch cost (docs/RESULTS.md, "Checks and verdict").

    .venv/bin/python benchmarks/bench_checks.py

Times, on the packaged default scenario: the checks before simulating (3 teacher paths of
30 s), one planned 32 s joint path swept against the surface and the obstacles (the refined
sweep vs a query at every sample), and the contact watch on it.  Best of 3 each.
"""

from __future__ import annotations

import os
import time

os.environ.setdefault("MPLBACKEND", "Agg")

from fmil_drake.io.scenario import default_scenario  # noqa: E402
from fmil_drake.run.preflight import check_scenario, teacher_plans  # noqa: E402
from fmil_drake.world.scene import make_plant_model  # noqa: E402
from fmil_drake.world.scene_checks import SceneProbe, contact_events, sweep_path  # noqa: E402
from fmil_drake.world.trajectory import tip_path_to_joint_trajectory  # noqa: E402


def best(f, repeat=3) -> float:
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        f()
        times.append(time.perf_counter() - start)
    return min(times)


def main() -> None:
    s = default_scenario()
    print(f"check_scenario (3 x 30 s teacher paths): {best(lambda: check_scenario(s)):.2f} s")
    plan = teacher_plans(s)[0]
    model = make_plant_model(s.cell())
    tip = model.GetFrameByName("tool_tip")
    traj = tip_path_to_joint_trajectory(
        model,
        tip,
        plan.t,
        plan.position,
        plan.velocity,
        plan.acceleration,
        s.board_normal,
        s.robot.q0,
    )
    probe = SceneProbe(s.cell())
    watch = {"surface": 0.0, "obstacles": s.d_min_m}
    n = len(traj.t)
    refined = best(lambda: sweep_path(probe, traj.t, traj.q, watch))
    every = best(lambda: [probe.pairs(q, s.d_min_m) for q in traj.q[::10]], 1) * 10
    print(
        f"sweep of a {traj.t[-1]:.0f} s path at 1 kHz ({n} samples): refined "
        f"{refined:.3f} s; one query per sample would take {every:.2f} s "
        f"({every / refined:.0f}x)"
    )
    print(
        f"contact watch on the same path: "
        f"{best(lambda: contact_events(probe, traj.t, traj.q)):.3f} s"
    )
    per = best(lambda: [probe.pairs(q, 0.06) for q in traj.q[:2000]]) / 2000 * 1e6
    print(f"one signed-distance query: {per:.0f} us")


if __name__ == "__main__":
    main()
