"""Adaptive vs conventional RBFNN, fairly (issue 12): the conventional controller's fixed leak
chosen by a sweep for its own best, under the ideal and the e-series sensing profiles.

    PYTHONPATH=. .venv/bin/python benchmarks/compare_controllers.py [--leaks 1 3 10 30 100]

One skill (the default scenario, 2 demonstrations of 10 s, learned once per profile) is
reproduced by the adaptive controller (switching delta-modification, thresholds derived from
the trajectory) and by the conventional one at each leak rate (1/s).  Prints one line per
run: the max joint tracking error after the first second (the comparison's measure), the
force-tracking RMSE, the tip-path error and, for the adaptive one, how often the leak
switched on.  Then the conventional's best leak against the adaptive, per profile.
"""
from __future__ import annotations

import argparse
import copy
import os
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--leaks", type=float, nargs="+", default=[1.0, 3.0, 10.0, 30.0, 100.0])
    ap.add_argument("--profiles", nargs="+", default=["ideal", "e-series"])
    ap.add_argument("--duration", type=float, default=10.0)
    args = ap.parse_args()
    sys.path.insert(0, str(ROOT))
    sys.path.insert(0, str(ROOT / "tests"))
    os.environ.setdefault("DRAKE_ALLOW_NETWORK", "none")
    import conftest  # noqa: F401  (offline Drake cache, as in the tests)
    from fmil_drake.run import pipeline
    from fmil_drake.io.scenario import default_scenario

    for profile in args.profiles:
        s = default_scenario()
        s.sensing.profile = profile
        s.demonstration.n_demos = 2
        s.demonstration.duration_s = args.duration
        skill, _ = pipeline.learn(s, pipeline.demonstrate(s))
        rows = []
        for controller, leak in [("adaptive", s.rbfnn.leak_rate)] + [
                ("conventional", x) for x in args.leaks]:
            v = copy.deepcopy(s)
            v.reproduction.controller = controller
            v.rbfnn.leak_rate = leak
            m = pipeline.reproduce(v, skill).metrics
            rows.append((controller, leak, m))
            print(f"{profile:>8} {controller:>12} leak {leak:6.1f}/s: joint "
                  f"{m['joint_tracking_error_max_rad'] * 1e3:6.2f} mrad, force "
                  f"{m['force_tracking_rmse_N']:5.2f} N, tip {m['tip_path_error_m'] * 1e3:5.2f}"
                  f" mm, leak switches {sum(m['rbfnn_leak_switches'])}, status {m['status']}",
                  flush=True)
        best = min((r for r in rows if r[0] == "conventional"),
                   key=lambda r: r[2]["joint_tracking_error_max_rad"])
        adaptive = rows[0][2]
        print(f"{profile:>8}: adaptive {adaptive['joint_tracking_error_max_rad'] * 1e3:.2f} "
              f"mrad vs the conventional's best (leak {best[1]:g}/s) "
              f"{best[2]['joint_tracking_error_max_rad'] * 1e3:.2f} mrad", flush=True)


if __name__ == "__main__":
    main()
