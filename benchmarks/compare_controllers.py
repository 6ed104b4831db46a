"""Adaptive vs conventional RBFNN, fairly (issue 12): the conventional controller's fixed leak
chosen by a sweep for its own best, under the ideal and the e-series sensing profiles.

    PYTHONPATH=. .venv/bin/python benchmarks/compare_controllers.py [--leaks 1 3 10 30 100]

One skill (the default scenario, 2 demonstrations of 10 s, learned once per profile) is
reproduced by the adaptive controller (switching delta-modification, thresholds derived from
the trajectory) and by the conventional one at each leak rate (1/s).  Prints one line per
run: the max joint tracking error after the first second (the comparison's measure), the
force-tracking RMSE, the tip-path error and, for the adaptive one, how often the leak
switched on.  Then the conventional's best leak against the adaptive, per profile.

    PYTHONPATH=. .venv/bin/python benchmarks/compare_controllers.py --conditions [--json F]

The free-space harness (``fmil_drake.diagrams.tracking``) under the conditions where the
adaptive controller's mechanisms should act (``stress_conditions``: a payload picked up
mid-run, a nominal model 30 % off, disturbance torques, fast motion), side by side: the
adaptive RBFNN; the conventional RBFNN at its best leak of a grid (per condition); Drake's
``InverseDynamicsController`` on the nominal model with the same feedback bandwidth; and the
adaptive controller with one mechanism off (no barrier; the leak always on; the leak never
on).  Per run: the max and the worst joint's RMS error after the transient, max |E| / iota
over the whole run (below 1: the barrier's bound held), the fraction of updates with the
leak on (all joints, the worst joint), the barrier's share of the adaptation and the largest
|W_k| / W_bar_k.  A markdown table, and with ``--json`` the same as JSON.
"""

from __future__ import annotations

import argparse
import copy
import os
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")  # small problems: one BLAS thread (as bench_learning)


#: The conventional controller's leak grid (1/s) in ``--conditions`` mode.
CONDITION_LEAKS = [0.3, 1.0, 3.0, 10.0, 30.0, 100.0]
#: Error after this (s) counts (the circle's ramp-up); the events come at EVENT_S.
TRANSIENT_S = 1.0
EVENT_S = 3.0
#: Verdict: the adaptive controller wins (loses) where its max error is below (above) this
#: fraction (multiple) of the better baseline's; a tie between.
MARGIN = 1.1


def _measures(r, w_bar) -> dict:
    """The run's measures; ``w_bar``: the derived switching thresholds the weights are
    compared with (those of the adaptive run, also where a run's own are infinite)."""
    m = {
        "max_error_mrad": r.max_error_after(TRANSIENT_S) * 1e3,
        "rms_error_mrad": r.rms_error_after(TRANSIENT_S) * 1e3,
        "max_error_over_iota": r.max_error_over_iota(),
    }
    m["barrier_respected"] = bool(m["max_error_over_iota"] < 1.0)
    if r.adaptation is not None:
        mean, worst = r.leak_on_fraction_after(TRANSIENT_S)
        m.update(
            leak_on_fraction=mean,
            leak_on_fraction_worst_joint=worst,
            barrier_share=r.barrier_share_after(TRANSIENT_S),
            max_weight_over_w_bar=float((r.weight_norms.max(axis=0) / w_bar).max()),
        )
    return m


def run_conditions(args) -> None:
    import json
    from dataclasses import replace

    import numpy as np
    from pydrake.systems.controllers import InverseDynamicsController

    from fmil_drake.diagrams.tracking import (
        free_space_circle,
        simulate_tracking,
        stress_conditions,
    )
    from fmil_drake.io.scenario import default_scenario
    from fmil_drake.systems.rbfnn_controller import (
        AdaptiveRBFNNController,
        AdaptiveRBFNNWithoutBarrier,
        AdaptiveRBFNNWithoutSwitching,
        ConventionalRBFNNController,
    )

    s = default_scenario()
    leaks = args.leaks or CONDITION_LEAKS
    conditions = stress_conditions(args.duration, EVENT_S)
    names = args.only or list(conditions)
    out = {
        "command": " ".join(sys.argv),
        "duration_s": args.duration,
        "transient_s": TRANSIENT_S,
        "event_s": EVENT_S,
        "leaks": leaks,
        "control_period_s": s.control_period_s,
        "conditions": {},
    }
    base = s.rbfnn_config
    for name in names:
        what, circle, cond = conditions[name]
        traj = free_space_circle(s, **circle)
        runs, ref = {}, {}

        def run(label, cls, cfg=None, *, name=name, traj=traj, cond=cond, ref=ref, runs=runs):
            r = simulate_tracking(s, traj, cls, cfg, cond)
            ref.setdefault("w_bar", r.w_bar)  # the adaptive run's, the first
            runs[label] = _measures(r, ref["w_bar"])
            print(
                f"{name:>13} {label:>22}: max {runs[label]['max_error_mrad']:9.3f} mrad",
                file=sys.stderr,
                flush=True,
            )

        run("adaptive", AdaptiveRBFNNController)
        grid = {}
        for leak in leaks:
            run(
                f"conventional@{leak:g}",
                ConventionalRBFNNController,
                replace(base, leak_rate=leak),
            )
            grid[leak] = runs.pop(f"conventional@{leak:g}")
        best = min(grid, key=lambda k: (grid[k]["max_error_mrad"], grid[k]["rms_error_mrad"]))
        runs["conventional"] = dict(grid[best], leak_rate=best)
        run("computed-torque", InverseDynamicsController)
        run("adaptive, no barrier", AdaptiveRBFNNWithoutBarrier)
        run("adaptive, leak always", AdaptiveRBFNNWithoutSwitching)
        run(
            "adaptive, leak never",
            AdaptiveRBFNNController,
            replace(base, w_bar=[float("inf")] * traj.num_joints),
        )
        a = runs["adaptive"]["max_error_mrad"]
        other = min(
            runs["conventional"]["max_error_mrad"], runs["computed-torque"]["max_error_mrad"]
        )
        verdict = "win" if a * MARGIN < other else "loss" if a > MARGIN * other else "tie"
        if not np.isfinite(a) or runs["adaptive"]["max_error_over_iota"] > 10:
            verdict = "loss (unstable)"
        out["conditions"][name] = {
            "what": what,
            "verdict": verdict,
            "runs": runs,
            "conventional_grid": {f"{k:g}": v["max_error_mrad"] for k, v in grid.items()},
            "peak_joint_speed_over_limit": float(np.abs(traj.qd).max() / np.pi),
        }
    print(_table(out))
    if args.json:
        Path(args.json).write_text(json.dumps(out, indent=2))


def _table(out) -> str:
    def pct(m, key):
        return f"{100 * m[key]:.1f}" if key in m else "-"

    lines = [
        "| condition | controller | max error (mrad) | RMS error (mrad) | max abs(E)/iota "
        "| leak on % (all / worst joint) | barrier share % | max abs(W)/W_bar | verdict |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for name, c in out["conditions"].items():
        first = True
        for label, m in c["runs"].items():
            ctrl = (
                f"conventional (best leak {m['leak_rate']:g}/s)"
                if label == "conventional"
                else label
            )
            leak = (
                f"{pct(m, 'leak_on_fraction')} / {pct(m, 'leak_on_fraction_worst_joint')}"
                if "leak_on_fraction" in m
                else "-"
            )
            w = f"{m['max_weight_over_w_bar']:.2f}" if "max_weight_over_w_bar" in m else "-"
            ratio = f"{m['max_error_over_iota']:.2f}" + ("" if m["barrier_respected"] else " (!)")
            lines.append(
                f"| {name if first else ''} | {ctrl} | {m['max_error_mrad']:.3g} | "
                f"{m['rms_error_mrad']:.3g} | {ratio} | {leak} | "
                f"{pct(m, 'barrier_share')} | {w} | {c['verdict'] if first else ''} |"
            )
            first = False
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument(
        "--leaks",
        type=float,
        nargs="+",
        default=None,
        help="conventional leak grid (1/s); default 1 3 10 30 100, in "
        "--conditions mode 0.3 1 3 10 30 100",
    )
    ap.add_argument("--profiles", nargs="+", default=["ideal", "e-series"])
    ap.add_argument("--duration", type=float, default=10.0)
    ap.add_argument(
        "--conditions",
        action="store_true",
        help="the free-space conditions where the mechanisms act",
    )
    ap.add_argument("--only", nargs="+", default=None, help="--conditions: these only")
    ap.add_argument("--json", default=None, help="--conditions: write the results here")
    args = ap.parse_args()
    sys.path.insert(0, str(ROOT))
    sys.path.insert(0, str(ROOT / "tests"))
    os.environ.setdefault("DRAKE_ALLOW_NETWORK", "none")
    import conftest  # noqa: F401  (offline Drake cache, as in the tests)

    if args.conditions:
        run_conditions(args)
        return
    args.leaks = args.leaks or [1.0, 3.0, 10.0, 30.0, 100.0]
    from fmil_drake.io.scenario import default_scenario
    from fmil_drake.run import pipeline

    for profile in args.profiles:
        s = default_scenario()
        s.sensing.profile = profile
        s.demonstration.n_demos = 2
        s.demonstration.duration_s = args.duration
        skill, _ = pipeline.learn(s, pipeline.demonstrate(s))
        rows = []
        for controller, leak in [("adaptive", s.rbfnn.leak_rate)] + [
            ("conventional", x) for x in args.leaks
        ]:
            v = copy.deepcopy(s)
            v.reproduction.controller = controller
            v.rbfnn.leak_rate = leak
            m = pipeline.reproduce(v, skill).metrics
            rows.append((controller, leak, m))
            print(
                f"{profile:>8} {controller:>12} leak {leak:6.1f}/s: joint "
                f"{m['joint_tracking_error_max_rad'] * 1e3:6.2f} mrad, force "
                f"{m['force_tracking_rmse_N']:5.2f} N, tip {m['tip_path_error_m'] * 1e3:5.2f}"
                f" mm, leak switches {sum(m['rbfnn_leak_switches'])}, status {m['status']}",
                flush=True,
            )
        best = min(
            (r for r in rows if r[0] == "conventional"),
            key=lambda r: r[2]["joint_tracking_error_max_rad"],
        )
        adaptive = rows[0][2]
        print(
            f"{profile:>8}: adaptive {adaptive['joint_tracking_error_max_rad'] * 1e3:.2f} "
            f"mrad vs the conventional's best (leak {best[1]:g}/s) "
            f"{best[2]['joint_tracking_error_max_rad'] * 1e3:.2f} mrad",
            flush=True,
        )


if __name__ == "__main__":
    main()
