"""Identification from the data alone, measured against the simulated plant's friction.

    PYTHONPATH=. .venv/bin/python benchmarks/bench_identification.py [--odd]
        [--frequencies 0.22 0.46 0.82] [--duration 20] [--reproduce SKILL.npz]

Runs the free-space excitation on the default scenario (``--odd``: a plant whose friction no
catalogue holds: viscous 1.4x, Coulomb 1.3x, a 0.3 rad/s Stribeck speed with ratio 0.6) and
the fit, then prints per joint the fitted over the true viscous coefficient, Coulomb level
and Stribeck speed, and the friction curve's largest error over the speeds the excitation
covered (over the Coulomb level).  The true friction is read for this comparison only.
``--reproduce`` then identifies the whole model (press test included) and reproduces the
given skill with it (``sensing.friction_model_file``): the force and estimate errors
docs/RESULTS.md ("Identification from the data alone") compares.

    PYTHONPATH=. .venv/bin/python benchmarks/bench_identification.py --speed [--before DIR]
        [--after DIR] [--rounds 3]

times (thread CPU, ``FMIL_DRAKE_NO_CACHE=1``: the real work) one ``identify_model`` of the
default scenario, split into the excitation, the fit and the press test, and the path
checks (``sweep_path`` with the pre-flight's and two wider watches, ``contact_events``) on
the default scenario's three teacher paths and the plugging task's, each in a fresh process.
``--before``: a checkout of an older commit (``git worktree add /tmp/before HEAD~3``),
alternated with this checkout (or ``--after``), ``--rounds`` times each (the machine is
shared), checking that both give the same findings and the same model to round-off.  It
ends with the numba kernel's first compilation (an empty cache folder).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")


def _setup(root: Path):
    sys.path.insert(0, str(root))
    sys.path.insert(0, str(ROOT / "tests"))
    import conftest  # noqa: F401  (offline Drake cache, as in the tests)


def _time_identification() -> dict:
    """One identification of the default scenario, by stage (thread CPU seconds)."""
    from fmil_drake.io.scenario import default_scenario
    from fmil_drake.world import identification as ident

    s = default_scenario()
    sl = s.identification_slice()
    times = {}
    for name in ("record_excitation", "fit", "press_stiffness"):
        f = getattr(ident, name)

        def timed(*a, _f=f, _name=name, **k):
            t0 = time.thread_time()
            try:
                return _f(*a, **k)
            finally:
                times[_name] = times.get(_name, 0.0) + time.thread_time() - t0

        setattr(ident, name, timed)
    t0 = time.thread_time()
    model = ident.identify_model(sl)
    times["identify_model"] = time.thread_time() - t0
    model.pop("wall_time_s")
    return {"times": times, "model": model}


def _time_checks() -> dict:
    """The path checks on the default scenario's teacher paths and the plugging task's."""
    import numpy as np

    from fmil_drake.io.scenario import default_scenario, load_scenario
    from fmil_drake.run.preflight import teacher_plans
    from fmil_drake.world.scene import make_plant_model
    from fmil_drake.world.scene_checks import SceneProbe, contact_events, sweep_path
    from fmil_drake.world.trajectory import tip_path_to_joint_trajectory

    default = default_scenario()
    plugging = load_scenario(ROOT / "fmil_drake" / "scenarios" / "plugging.yaml")
    cases = [(f"default path {i}", default, i) for i in range(3)] + [("plugging", plugging, 0)]
    times, findings, calls = {}, {}, 0
    for name, s, i in cases:
        plan = teacher_plans(s)[i]
        model = make_plant_model(s.cell())
        traj = tip_path_to_joint_trajectory(
            model,
            model.GetFrameByName("tool_tip"),
            plan.t,
            plan.position,
            plan.velocity,
            plan.acceleration,
            s.board_normal,
            s.robot.q0,
        )
        probe = SceneProbe(s.cell())
        pairs = probe.pairs

        def counted(q, d, _pairs=pairs):
            nonlocal calls
            calls += 1
            return _pairs(q, d)

        probe.pairs = counted
        t0 = time.thread_time()
        out = []
        for watch in (
            {"surface": 1e-9, "obstacles": s.d_min_m + 1e-9},
            {"surface": -np.inf, "obstacles": s.d_min_m},
            {"surface": 0.02, "obstacles": 0.1},
        ):
            found = sweep_path(probe, traj.t, traj.q, watch, s.checks.path_stride_s)
            out.append(sorted((k, a.distance, a.t, a.index) for k, a in found.items()))
        events = contact_events(probe, traj.t, traj.q, stride_s=s.checks.path_stride_s)
        out.append([(e.robot, e.target, e.t_start, e.t_end, e.max_depth_m) for e in events])
        times[name] = time.thread_time() - t0
        findings[name] = out
    times["all"] = sum(times.values())
    return {"times": times, "findings": findings, "pair_queries": calls}


def _time_compile() -> dict:
    """The identification kernel's first compilation (run with an empty NUMBA_CACHE_DIR)."""
    import numpy as np

    t0 = time.perf_counter()
    from fmil_drake.world import _ident_kernels as k

    imported = time.perf_counter() - t0
    v = np.linspace(-1.0, 1.0, 100)
    t0 = time.perf_counter()
    k.lagged_saturations(v, 0.1, 0.1, -0.8, 0.1, 0.3, np.zeros((100, 3)))
    return {"import_s": imported, "first_call_s": time.perf_counter() - t0}


def _one(what: str, root: Path) -> None:
    """Child process: time ``what`` with the package of ``root``; JSON on the last line."""
    os.environ["FMIL_DRAKE_NO_CACHE"] = "1"
    _setup(root)
    import fmil_drake

    assert Path(fmil_drake.__file__).resolve().is_relative_to(root.resolve())
    out = {"identify": _time_identification, "checks": _time_checks, "compile": _time_compile}
    print(json.dumps(out[what](), default=str))


def _child(what: str, root: Path, env=None) -> dict:
    import subprocess

    cmd = [sys.executable, str(Path(__file__).resolve()), "--one", what, "--root", str(root)]
    proc = subprocess.run(cmd, capture_output=True, text=True, env=env, check=False)
    if proc.returncode:
        raise RuntimeError(f"{' '.join(cmd)} failed:\n{proc.stderr[-3000:]}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


def _largest_relative_difference(a, b) -> float:
    if isinstance(a, dict):
        return max((_largest_relative_difference(a[k], b[k]) for k in a), default=0.0)
    if isinstance(a, list):
        return max((_largest_relative_difference(x, y) for x, y in zip(a, b)), default=0.0)
    if isinstance(a, float):
        return 0.0 if a == b else abs(a - b) / max(abs(a), abs(b))
    return 0.0 if a == b else float("inf")


def speed(before: Path | None, after: Path, rounds: int) -> None:
    """Old and new trees alternately, ``rounds`` times; the median and spread per stage."""
    import numpy as np

    trees = ([("before", before)] if before else []) + [("this tree", after)]
    runs = {name: {"identify": [], "checks": []} for name, _ in trees}
    for r in range(rounds):
        for what in ("identify", "checks"):
            for name, root in trees:
                runs[name][what].append(_child(what, root))
                print(f"round {r + 1} {what:8s} {name:10s} done", flush=True)
    summary = {}
    for name, _ in trees:
        summary[name] = {}
        for what, results in runs[name].items():
            for stage in results[0]["times"]:
                x = np.array([res["times"][stage] for res in results])
                summary[name][f"{what}: {stage}"] = (
                    float(np.median(x)),
                    float(x.min()),
                    float(x.max()),
                )
        summary[name]["pair queries"] = runs[name]["checks"][0]["pair_queries"]
    for key in summary[trees[-1][0]]:
        cells = []
        for name, _ in trees:
            v = summary[name][key]
            cells.append(
                f"{v[0]:7.2f} s ({v[1]:.2f}-{v[2]:.2f})" if isinstance(v, tuple) else f"{v:>20}"
            )
        print(f"{key:34s} " + "   ".join(f"{n}: {c}" for (n, _), c in zip(trees, cells)))
    if before:
        old, new = runs["before"], runs["this tree"]
        same = all(o["findings"] == n["findings"] for o, n in zip(old["checks"], new["checks"]))
        print("path checks: the same findings (pairs, distances, times):", same)
        diff = _largest_relative_difference(
            old["identify"][0]["model"], new["identify"][0]["model"]
        )
        print(f"identified model: largest relative difference {diff:.3g}")
    with tempfile.TemporaryDirectory() as cache:
        comp = _child("compile", after, env={**os.environ, "NUMBA_CACHE_DIR": cache})
    print(
        f"numba: import {comp['import_s']:.2f} s, first compilation {comp['first_call_s']:.2f} s"
    )
    print(json.dumps({"summary": summary, "compile": comp}))


def main() -> None:
    if "--one" in sys.argv:
        i = sys.argv.index("--one")
        _one(sys.argv[i + 1], Path(sys.argv[sys.argv.index("--root") + 1]))
        return
    if "--speed" in sys.argv:
        sp = argparse.ArgumentParser()
        sp.add_argument("--speed", action="store_true")
        sp.add_argument("--before", type=Path, default=None)
        sp.add_argument("--after", type=Path, default=ROOT, help="default: this checkout")
        sp.add_argument("--rounds", type=int, default=3)
        a = sp.parse_args()
        speed(a.before, a.after, a.rounds)
        return
    ap = argparse.ArgumentParser()
    ap.add_argument("--odd", action="store_true", help="a friction no catalogue holds")
    ap.add_argument(
        "--frequencies",
        type=float,
        nargs="+",
        default=None,
        help="the excitation's frequencies (Hz; default: the scenario's)",
    )
    ap.add_argument("--duration", type=float, default=None, help="excitation time (s)")
    ap.add_argument(
        "--reproduce",
        default=None,
        metavar="SKILL.npz",
        help="reproduce this skill with the identified model",
    )
    args = ap.parse_args()
    sys.path.insert(0, str(ROOT))
    sys.path.insert(0, str(ROOT / "tests"))
    import conftest  # noqa: F401  (offline Drake cache, as in the tests)

    import numpy as np

    from fmil_drake.io.scenario import default_scenario
    from fmil_drake.world import identification as ident
    from fmil_drake.world.scene import make_plant_model
    from fmil_drake.world.sensing import simulated_friction, start_mass_diagonal

    s = default_scenario()
    if args.odd:
        base = s.sensing_parameters
        s.sensing.viscous_friction = [1.4 * x for x in base.viscous_friction]
        s.sensing.coulomb_friction = [1.3 * x for x in base.coulomb_friction]
        s.sensing.stribeck_velocity_rad_s = 0.3
        s.sensing.stribeck_ratio = 0.6
    if args.frequencies:
        s.identification.frequencies_hz = list(args.frequencies)
    if args.duration:
        s.identification.duration_s = args.duration
    t0 = time.perf_counter()
    t, data, obs = ident.record_excitation(s.identification_slice(), s.identification)
    t1 = time.perf_counter()
    result = ident.fit(s.identification_slice(), s.identification, t, data, obs)
    t2 = time.perf_counter()
    f = result.friction
    true = simulated_friction(
        s.sensing_parameters,
        start_mass_diagonal(make_plant_model(s.cell()), s.robot.q0),
        s.simulation.time_step,
    )
    v = np.linspace(-1.0, 1.0, 401)[:, None] * result.covered_speed
    out = {
        "excitation_s": t1 - t0,
        "fit_s": t2 - t1,
        "viscous_ratio": (f.viscous / true.viscous).tolist(),
        "coulomb_ratio": ((f.a + f.b) / (true.a + true.b)).tolist(),
        "stribeck_speed_ratio": (f.vb / true.vb).tolist(),
        "curve_error_over_coulomb": (
            np.abs(f.torque(v) - true.torque(v)).max(axis=0) / (true.a + true.b)
        ).tolist(),
        "covered_speed_rad_s": result.covered_speed.tolist(),
        "rms_residual_Nm": result.rms_residual.tolist(),
    }
    for key, values in out.items():
        text = (
            f"{values:.2f}" if isinstance(values, float) else " ".join(f"{x:7.3f}" for x in values)
        )
        print(f"{key:26s} {text}")
    if args.reproduce:
        from fmil_drake.learning import ForceMotionSkill
        from fmil_drake.run import pipeline

        with tempfile.TemporaryDirectory() as tmp:
            model = Path(tmp) / "friction_model.json"
            model.write_text(json.dumps(ident.identify_model(s.identification_slice())))
            s.sensing.friction_model_file = str(model)
            m = pipeline.reproduce(s, ForceMotionSkill.load(args.reproduce)).metrics
        out["reproduction"] = {
            k: m[k]
            for k in (
                "status",
                "force_tracking_rmse_N",
                "reproduction_force_estimate_rmse_N",
                "joint_tracking_error_max_rad",
                "contact_fraction",
            )
        }
        print("reproduction", out["reproduction"])
    print(json.dumps(out))


if __name__ == "__main__":
    main()
