"""What each control period gives (docs/RESULTS.md, "Speed and the control period").

    .venv/bin/python benchmarks/bench_periods.py [--duration 10]

For the control periods 1 ms (``ideal`` sensing: no UR controller runs faster than its own
real-time loop, 2 ms on the e-Series) and 2, 4 and 8 ms (the default e-series): two
demonstrations of the default scenario's drawing (``--duration`` s each, the default
obstacles) recorded at that period, the skill learned from them, and reproduced at it; prints
the demonstrations' observer RMSE and the reproduction's verdict, force RMSE, contact, max
joint error and real-time factor.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
os.environ.setdefault("DRAKE_ALLOW_NETWORK", "none")
import conftest  # noqa: E402,F401  (offline Drake cache, as in the tests)

from fmil_drake.io.scenario import default_scenario  # noqa: E402
from fmil_drake.run import pipeline  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--duration", type=float, default=10.0)
    args = ap.parse_args()
    print(
        "| control period | verdict | force RMSE | contact | max joint error "
        "| observer RMSE (demos) | RTF |"
    )
    print("| --- | --- | --- | --- | --- | --- | --- |")
    for profile, period in (("ideal", 0.001), ("e-series", 0.002), ("e-series", 0.004),
                            ("e-series", 0.008)):  # fmt: skip
        s = default_scenario()
        s.sensing.profile = profile
        s.demonstration.n_demos, s.demonstration.duration_s = 2, args.duration
        s.control.period_s = period
        demos = pipeline.demonstrate(s)
        skill, _ = pipeline.learn(s, demos)
        m = pipeline.reproduce(s, skill).metrics
        print(
            f"| {period * 1e3:g} ms ({profile}) | {m['status']} | "
            f"{m['force_tracking_rmse_N']:.3f} N | "
            f"{m['contact_fraction']:.3f} | {m['joint_tracking_error_max_rad']:.1e} rad | "
            f"{pipeline.observer_force_rmse(demos):.3f} N | {m['realtime_factor']:.1f} |"
        )


if __name__ == "__main__":
    main()
