"""The 2 ms (500 Hz) experiment's weak spot: a short drawing at a light force, 1 ms vs 2 ms.

    .venv/bin/python benchmarks/experiment_500hz.py [--goal 5] [--duration 10]

Learns one skill per period from two ``--duration`` s demonstrations (as the variant tests in
tests/test_reproduction.py do) and reproduces it at ``--goal`` N, once with the default
scenario (1 ms) and once with benchmarks/500hz_experiment.yaml (2 ms, retuned gains); prints
the metrics and, per second of the drawing, the force error and the contact fraction.  The
full default scenario at 2 ms is ``fmil-drake run benchmarks/500hz_experiment.yaml``.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))
os.environ.setdefault("DRAKE_ALLOW_NETWORK", "none")
import conftest  # noqa: E402,F401  (offline Drake cache, as in the tests)

from fmil_drake.io.scenario import load_scenario  # noqa: E402
from fmil_drake.run import pipeline  # noqa: E402


def run(path, goal: float, duration: float) -> None:
    s = load_scenario(path)
    s.demonstration.n_demos, s.demonstration.duration_s = 2, duration
    skill, _ = pipeline.learn(s, pipeline.demonstrate(s))
    s.reproduction.force_goal_N = goal
    rep = pipeline.reproduce(s, skill)
    m = rep.metrics
    print(
        f"{Path(path).stem} (time step {s.simulation.time_step * 1e3:g} ms): "
        + ", ".join(
            f"{k} {m[k]:.4g}"
            for k in (
                "force_tracking_rmse_N",
                "contact_fraction",
                "joint_tracking_error_max_rad",
                "realtime_factor",
            )
        )
    )
    t, tl = rep.logs.t, rep.diagram.timeline
    f = rep.logs.data["truth"][:, 3]
    f_d = rep.diagram.generator.sample("force", t)
    touching = rep.logs.data["truth"][:, 5]
    for a in np.arange(tl.drawing_start, tl.drawing_end, 1.0):
        w = rep.drawing & (t >= a) & (t < a + 1.0)
        print(
            f"  {a:5.1f}-{a + 1.0:5.1f} s: force error RMS "
            f"{np.sqrt(np.mean((f[w] - f_d[w]) ** 2)):.3f} N, contact {touching[w].mean():.3f}"
        )


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--goal", type=float, default=5.0)
    ap.add_argument("--duration", type=float, default=10.0)
    args = ap.parse_args()
    for path in (
        ROOT / "fmil_drake" / "scenarios" / "default.yaml",
        ROOT / "benchmarks" / "500hz_experiment.yaml",
    ):
        run(path, args.goal, args.duration)


if __name__ == "__main__":
    main()
