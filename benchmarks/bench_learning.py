"""Learning-core benchmark: fmil-drake vs movement_primitives in the same process.

Run from the repository root (movement-primitives is a benchmark-only dependency)::

    python -m benchmarks.bench_learning            # or: python benchmarks/bench_learning.py
    python -m benchmarks.bench_learning --quick    # fewer repetitions, first LASA recording only

1. A 30 s, 1 kHz, 3-D drawing demonstration (LASA "GShape" scaled to 0.2 m on a board plane, with a
   ramp-hold-ramp pressing force), 200 basis functions, alpha = 60, beta = 15 for both libraries:
   learning time (fmil-drake: motion + force + BLS refinement to 15 enhancement nodes;
   movement_primitives: ``DMP.imitate`` of the motion and of the force), generation time of 30 s at
   1 kHz (both motion and force), and reproduction error (mean distance to the demonstration).
2. Mean reproduction error on the LASA shapes (all 30, every recording unless ``--quick``).
3. BLS: adding enhancement nodes one at a time (Greville) vs retraining at every step.

Times are the best of ``--repeat`` runs (wall clock, ``time.perf_counter``).
"""

from __future__ import annotations

import argparse
import os

# The problems here are small (200 x 200 banded systems, 2000 x 35 BLS matrices): a multi-threaded
# BLAS only adds synchronization, and on a shared 2-core machine its spinning worker threads stall
# the main thread for milliseconds.  Pin BLAS to one thread, for both libraries alike.
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import platform  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from collections.abc import Callable  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
from scipy.interpolate import CubicSpline  # noqa: E402

if __package__ in (None, ""):  # `python benchmarks/bench_learning.py`
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from fmil_drake.io.datasets import load_shape, shape_names  # noqa: E402
from fmil_drake.learning import DMP, BLSConfig, BroadLearningSystem, ForceMotionSkill, SkillConfig  # noqa: E402

N_BASIS = 200
ALPHA, BETA = 60.0, 15.0


def best_of(fn: Callable[[], object], repeat: int) -> tuple[float, object]:
    best, out = float("inf"), None
    for _ in range(repeat):
        start = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - start)
    return best, out


def board_demo(duration: float = 30.0, rate: float = 1000.0):
    """LASA GShape (recording 0) scaled to 0.2 m, on the plane x = 0.45, resampled at `rate`."""
    rec = load_shape("GShape")[0]
    scale = 0.2 / np.ptp(rec.pos[:, 0])
    u = (rec.t - rec.t[0]) / (rec.t[-1] - rec.t[0])
    t = np.linspace(0.0, duration, int(round(duration * rate)) + 1)
    yz = CubicSpline(u, rec.pos * scale)(t / duration)
    pos = np.column_stack([np.full(t.size, 0.45), 0.10 + yz[:, 0], 0.45 + yz[:, 1]])
    ramp = 1.5
    smooth = lambda a: a * a * (3 - 2 * a)  # noqa: E731
    force = 10.0 * smooth(np.clip(t / ramp, 0, 1)) * smooth(np.clip((duration - t) / ramp, 0, 1))
    return t, pos, force


def mp_dmp(n_dims: int, t: np.ndarray):
    from movement_primitives.dmp import DMP as MPDMP

    return MPDMP(
        n_dims=n_dims,
        execution_time=float(t[-1] - t[0]),
        dt=float(t[1] - t[0]),
        n_weights_per_dim=N_BASIS,
        alpha_y=ALPHA,
        beta_y=BETA,
    )


def mp_rollout(dmp, t: np.ndarray, step_function: str = "rk4-cython") -> np.ndarray:
    tt, y = dmp.open_loop(step_function=step_function)
    out = np.column_stack([np.interp(t - t[0], tt, y[:, j]) for j in range(y.shape[1])])
    return out


def mean_dist(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.linalg.norm(a - b, axis=1).mean())


def bench_drawing(repeat: int) -> dict[str, float]:
    t, pos, force = board_demo()
    res: dict[str, float] = {}
    cfg = SkillConfig(reproduction_nodes=15)
    res["fmil_learn_s"], skill = best_of(
        lambda: ForceMotionSkill.learn([(t, pos, force)], cfg), repeat
    )
    res["fmil_generate_s"], gen = best_of(lambda: skill.generate(t), repeat)
    res["fmil_motion_err_m"] = mean_dist(gen.position, pos)
    res["fmil_force_err_N"] = float(np.abs(gen.force - force).mean())
    res["fmil_nodes"] = float(skill.enhancement_nodes)

    def mp_learn():
        m = mp_dmp(3, t)
        m.imitate(t, pos)
        f = mp_dmp(1, t)
        f.imitate(t, force[:, None])
        return m, f

    res["mp_learn_s"], (m, f) = best_of(mp_learn, max(1, repeat // 2))

    def mp_generate(step: str):
        return lambda: (mp_rollout(m, t, step), mp_rollout(f, t, step))

    res["mp_generate_rk4_s"], (mp_pos, mp_force) = best_of(
        mp_generate("rk4-cython"), max(1, min(repeat, 3))
    )
    res["mp_generate_euler_s"], (e_pos, _) = best_of(
        mp_generate("euler-cython"), max(1, min(repeat, 3))
    )
    res["mp_generate_s"] = min(res["mp_generate_rk4_s"], res["mp_generate_euler_s"])
    res["mp_motion_err_euler_m"] = mean_dist(e_pos, pos)
    res["mp_motion_err_m"] = mean_dist(mp_pos, pos)
    res["mp_force_err_N"] = float(np.abs(mp_force[:, 0] - force).mean())
    return res


def bench_lasa(all_recordings: bool) -> dict[str, float]:
    ours, theirs, sizes = [], [], []
    for name in shape_names():
        recs = load_shape(name)
        for rec in recs if all_recordings else recs[:1]:
            y, _, _ = DMP(2, N_BASIS, ALPHA, BETA).fit(rec.t, rec.pos).rollout(rec.t)
            m = mp_dmp(2, rec.t)
            m.imitate(rec.t, rec.pos)
            ours.append(mean_dist(y, rec.pos) / rec.size)
            theirs.append(mean_dist(mp_rollout(m, rec.t), rec.pos) / rec.size)
            sizes.append(rec.size)
    return {
        "lasa_n": float(len(ours)),
        "lasa_fmil_mean_pct": 100 * float(np.mean(ours)),
        "lasa_fmil_max_pct": 100 * float(np.max(ours)),
        "lasa_mp_mean_pct": 100 * float(np.mean(theirs)),
        "lasa_mp_max_pct": 100 * float(np.max(theirs)),
    }


def bench_bls(repeat: int, n_samples: int = 2000, nodes: int = 15) -> dict[str, float]:
    rng = np.random.default_rng(0)
    X = rng.uniform(-1, 1, (n_samples, 3))
    Y = np.column_stack([np.sin(3 * X[:, 0]) * X[:, 1], np.cos(2 * X[:, 2])])
    cfg = BLSConfig(
        n_feature_groups=10, nodes_per_group=10, n_enhancement_nodes=1, regularization=1e-8
    )

    def incremental():
        b = BroadLearningSystem(cfg, seed=1).fit(X, Y)
        for _ in range(nodes - 1):
            b.add_enhancement_nodes(1)
        return b

    def retrain_each_step():
        b = None
        for k in range(1, nodes + 1):
            b = BroadLearningSystem(
                BLSConfig(**{**cfg.__dict__, "n_enhancement_nodes": k}), seed=1
            ).fit(X, Y)
        return b

    t_inc, b_inc = best_of(incremental, repeat)
    t_re, b_re = best_of(retrain_each_step, repeat)
    p_inc, p_re = b_inc.predict(X), b_re.predict(X)
    return {
        "bls_incremental_s": t_inc,
        "bls_retrain_s": t_re,
        "bls_rel_diff": float(np.linalg.norm(p_inc - p_re) / np.linalg.norm(p_re)),
    }


def markdown(r: dict[str, float], command: str) -> str:
    bls = f" + BLS to {int(r['fmil_nodes'])} nodes" if r["fmil_nodes"] else ""
    lines = [
        "## Learning core benchmark",
        "",
        f"Command: `{command}` (Python {platform.python_version()}, numpy {np.__version__}, "
        f"{platform.machine()}, {os.cpu_count()} CPUs, BLAS pinned to 1 thread, same process for "
        f"both libraries; "
        "best-of-N wall times).",
        "",
        "30 s, 1 kHz, 3-D drawing demonstration (LASA GShape scaled to 0.2 m on a board plane, "
        "ramp-hold-ramp",
        "force of 10 N), 200 basis functions, alpha = 60, beta = 15 in both libraries:",
        "",
        "| | fmil-drake | movement_primitives 0.9.1 | speed-up |",
        "| --- | --- | --- | --- |",
        f"| learning (motion + force{bls}) | "
        f"{1e3 * r['fmil_learn_s']:.1f} ms | {1e3 * r['mp_learn_s']:.1f} ms | "
        f"{r['mp_learn_s'] / r['fmil_learn_s']:.0f}x |",
        f"| generation (30 s at 1 kHz, motion + force) | {1e3 * r['fmil_generate_s']:.2f} ms | "
        f"{1e3 * r['mp_generate_rk4_s']:.0f} ms (rk4-cython), "
        f"{1e3 * r['mp_generate_euler_s']:.0f} ms (euler-cython) | "
        f"{r['mp_generate_s'] / r['fmil_generate_s']:.0f}x (vs the faster) |",
        f"| motion reproduction error (mean distance) | {1e3 * r['fmil_motion_err_m']:.2g} mm | "
        f"{1e3 * r['mp_motion_err_m']:.2g} mm (rk4), {1e3 * r['mp_motion_err_euler_m']:.2g} mm "
        f"(euler) | |",
        f"| force reproduction error (mean abs) | {r['fmil_force_err_N']:.2g} N | "
        f"{r['mp_force_err_N']:.2g} N | |",
        "",
        f"LASA handwriting, {int(r['lasa_n'])} recordings of all 30 shapes, 200 basis functions, "
        f"mean distance to the",
        "recording as a percentage of the shape's bounding-box diagonal:",
        "",
        "| | fmil-drake | movement_primitives |",
        "| --- | --- | --- |",
        f"| mean | {r['lasa_fmil_mean_pct']:.4f} % | {r['lasa_mp_mean_pct']:.4f} % |",
        f"| worst recording | {r['lasa_fmil_max_pct']:.4f} % | {r['lasa_mp_max_pct']:.4f} % |",
        "",
        f"BLS, 2000 samples, 100 feature nodes, 1 -> 15 enhancement nodes: incremental (Greville) "
        f"{1e3 * r['bls_incremental_s']:.1f} ms vs retraining at every step "
        f"{1e3 * r['bls_retrain_s']:.1f} ms; "
        f"predictions differ by {r['bls_rel_diff']:.1e} (relative).",
        "",
        "Paper (Table 1, their MATLAB setup): learning 5.56 s, generation 0.036 s.",
    ]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--repeat", type=int, default=15, help="repetitions per timing (best is kept)"
    )
    parser.add_argument(
        "--quick", action="store_true", help="3 repetitions, first LASA recording of each shape"
    )
    args = parser.parse_args(argv)
    repeat = 3 if args.quick else args.repeat
    try:
        import movement_primitives  # noqa: F401
    except ImportError:
        print(
            "movement-primitives is not installed: pip install movement-primitives",
            file=sys.stderr,
        )
        return 1
    results: dict[str, float] = {}
    results.update(bench_drawing(repeat))
    results.update(bench_bls(repeat))
    results.update(bench_lasa(all_recordings=not args.quick))
    command = "python -m benchmarks.bench_learning" + (" --quick" if args.quick else "")
    print(markdown(results, command))
    targets = {
        "learning < 0.05 s": results["fmil_learn_s"] < 0.05,
        "generation < 0.005 s": results["fmil_generate_s"] < 0.005,
        "learning >= 10x faster": results["mp_learn_s"] >= 10 * results["fmil_learn_s"],
        "generation >= 10x faster": results["mp_generate_s"] >= 10 * results["fmil_generate_s"],
        "error <= movement_primitives": results["fmil_motion_err_m"]
        <= min(results["mp_motion_err_m"], results["mp_motion_err_euler_m"])
        and results["lasa_fmil_mean_pct"] <= results["lasa_mp_mean_pct"],
    }
    print(
        "\nTargets: " + ", ".join(f"{k}: {'met' if v else 'MISSED'}" for k, v in targets.items())
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
