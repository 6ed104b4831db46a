"""What each force-layer mechanism of issue 23 costs or gains, side by side in one run.

    .venv/bin/python benchmarks/bench_force_layer.py [--profile e-series] [--boards] [--goal N]

The skill of the packaged ``surface`` sweep (one 10 s demonstration on the assumed board,
no obstacles; learned here once) is reproduced on the assumed board with the defaults, then
with each mechanism switched off (or, the derived admittance, on) one at a time, then all of
them off, and, with ``--boards``, with the defaults on boards off and tilted (offset, tilt
about x, tilt about y).
Per row: the verdict, the force RMSE, the contact fraction, the largest joint error after
the first second, the tip's mean in-plane error, the largest true contact force, the
approach time and what the surface estimate found.  ``--goal`` reproduces the skill at another
force goal (``reproduction.force_goal_N``).
"""

from __future__ import annotations

import argparse
import copy
import logging
import warnings

FIXED = {
    "force_layer.standoff_m": 0.005,
    "force_layer.search_speed": 0.005,
    "reproduction.approach_s": 1.5,
}
ROWS = [
    ("defaults", {}),
    ("the former fixed touch-down (5 mm, 5 mm/s, 1.5 s)", FIXED),
    ("no surface estimate", {"force_layer.surface_estimate": False}),
    ("derived admittance", {"force_layer.derive_admittance": True}),
    ("no protective stop", {"force_layer.protective_stop": False}),
    ("no drag feed-forward", {"force_layer.drag_compensation": False}),
    (
        "all off (the defaults before)",
        {
            **FIXED,
            "force_layer.surface_estimate": False,
            "force_layer.protective_stop": False,
            "force_layer.drag_compensation": False,
        },
    ),
]
BOARDS = [
    (0.012, 0.0, 5.0),
    (-0.012, 0.0, -5.0),
    (0.010, 5.0, 0.0),
    (-0.010, 5.0, 0.0),
    (0.012, -5.0, 5.0),
    (-0.012, 5.0, -5.0),
]


def _set(s, dotted: str, value) -> None:
    obj = s
    *parts, last = dotted.split(".")
    for p in parts:
        obj = getattr(obj, p)
    setattr(obj, last, value)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--profile", default="e-series")
    parser.add_argument("--boards", action="store_true")
    parser.add_argument("--goal", type=float, default=None)
    args = parser.parse_args()
    logging.disable(logging.WARNING)
    warnings.filterwarnings("ignore")
    import numpy as np

    from fmil_drake.run import pipeline
    from fmil_drake.trials.sweep_file import load_sweep

    base = load_sweep("surface").base_scenario
    base.sensing.profile = args.profile
    base.control.period_s = None
    skill, _ = pipeline.learn(base, pipeline.demonstrate(base))
    base.reproduction.force_goal_N = args.goal

    def row(name: str, changes: dict, board=(0.0, 0.0, 0.0)) -> None:
        s = copy.deepcopy(base)
        for key, value in changes.items():
            _set(s, key, value)
        (
            s.reproduction.board_offset_m,
            s.reproduction.board_tilt_deg,
            s.reproduction.board_tilt_y_deg,
        ) = board
        rep = pipeline.reproduce(s, skill)
        m, d, t = rep.metrics, rep.logs.data, rep.logs.t
        n = len(rep.diagram.q_initial)
        err = np.abs(d["reference"][:, :n] - d["state"][:, :n]).max(axis=1)[t >= 1.0]
        se = m["surface_estimate"]
        found = f"{se['offset_m'] * 1e3:+.1f} mm, {se['tilt_deg']:.2f} deg" if se["used"] else "-"
        print(
            f"| {name} | {board[0] * 1e3:+.0f} mm, {board[1]:+.0f} / {board[2]:+.0f} deg | "
            f"{m['status']} {','.join(f['check'] for f in m['failures'])} | "
            f"{m['force_tracking_rmse_N']:.3f} | {m['contact_fraction']:.4f} | "
            f"{err.max() * 1e3:.2f} | {m['tip_path_in_plane_error_m'] * 1e3:.3f} | "
            f"{m['max_contact_force_N']:.1f} | "
            f"{rep.diagram.timeline.approach_s:.2f} | {found} |",
            flush=True,
        )

    print(f"profile {args.profile}, force goal {args.goal or base.force.goal_N} N\n")
    print(
        "| mechanisms | board (offset, tilt x / y) | verdict | force RMSE N | contact | "
        "joint max mrad | tip in plane mm | max force N | approach s | surface found |"
    )
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    for name, changes in ROWS:
        row(name, changes)
    if args.boards:
        for board in BOARDS:
            row("defaults", {}, board)


if __name__ == "__main__":
    main()
