"""Obstacle avoidance by BLS enhancement nodes: Fig. 4d, targets side by side, timing.

For a scenario and a learned skill (a run folder's ``skill.npz``) it generates the refined
drawing with each target (the whole-arm detour, the default; the tip-only steering coupling, an
alternative beyond the paper) and with the nodes switched off, and prints for each: the
whole-arm clearance after 0, 1, 2, ... nodes (measured by the same ArmClearance model), the
nodes kept, shape_preservation_m, and the generation time (median of ``--repeat``).

    .venv/bin/python benchmarks/bench_avoidance.py default runs/demo/skill.npz

``--generation`` times the generation instead (issue 13), as the reproduction does it
(``SkillGenerator``: the scenario's timeline, a fresh clearance model built beforehand by
``generation_kwargs``, outside the timer), with and without the refinement.  ``--before
TREE`` (a checkout of an older commit, e.g. ``git worktree add /tmp/gen-before f6a7716``)
times that tree too, in the same run: every round runs one subprocess per tree, each
importing its own ``fmil_drake`` (``PYTHONPATH``), alternately, so that both see the same
load; it prints best and median and checks that the outcomes agree::

    .venv/bin/python benchmarks/bench_avoidance.py default runs/demo/skill.npz \
        --generation --before /tmp/gen-before --rounds 3 --repeat 3
"""

from __future__ import annotations

import argparse
import copy
import json
import os
import subprocess
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")  # small problems: one BLAS thread (as bench_learning)

import numpy as np  # noqa: E402

from fmil_drake.diagrams.reproduction import generation_kwargs  # noqa: E402
from fmil_drake.io.scenario import load_scenario  # noqa: E402
from fmil_drake.learning import ForceMotionSkill  # noqa: E402
from fmil_drake.run.pipeline import shape_preservation  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
PLAIN_KEYS = ("obstacles", "d_min", "plane_normal", "clearance_model")


def time_generation(scenario: str, skill_path: str, repeat: int, save: str | None) -> dict:
    """In this process (this PYTHONPATH's fmil_drake): ``repeat`` generations of the drawing
    with the refinement (each with a fresh clearance model, as a reproduction has) and
    without it; their wall times (s) and the refined outcome."""
    s = load_scenario(scenario)
    skill = ForceMotionSkill.load(skill_path)
    step = s.simulation.time_step
    duration = (
        s.demonstration.duration_s
        if s.reproduction.duration_s is None
        else s.reproduction.duration_s
    )
    t = np.arange(int(round(duration / step)) + 1) * step  # SkillGenerator's samples
    refined, plain, cpu, g, refused = [], [], [], None, None
    for _ in range(max(1, repeat)):
        kw = generation_kwargs(s, skill)  # outside the timer, as there
        start, c0 = time.perf_counter(), time.process_time()
        try:
            g = skill.generate(t, dt=step, **kw)
        except Exception as exc:  # a refusal is an outcome too
            refused = f"{type(exc).__name__}: {exc}"
        refined.append(time.perf_counter() - start)
        cpu.append(time.process_time() - c0)
        start = time.perf_counter()
        skill.generate(t, dt=step, **{k: v for k, v in kw.items() if k not in PLAIN_KEYS})
        plain.append(time.perf_counter() - start)
    out = {"refined_s": refined, "refined_cpu_s": cpu, "plain_s": plain, "refused": refused}
    if g is not None:
        out.update(
            clearance_by_nodes_m=[h.metric for h in g.avoidance_history],
            nodes=g.enhancement_nodes,
            min_obstacle_distance=g.min_obstacle_distance,
            shape_preservation_m=shape_preservation(g, s),
        )
        if save:
            np.save(save, g.position)
    return out


def compare_generation(a) -> None:
    trees = {"after (this tree)": str(ROOT)}
    if a.before:
        trees = {"before (" + a.before + ")": str(Path(a.before).resolve()), **trees}
    runs: dict = {name: [] for name in trees}
    tmp = Path(tempfile.mkdtemp(prefix="bench_generation_"))
    for _ in range(max(1, a.rounds)):
        for i, (name, tree) in enumerate(trees.items()):
            env = {**os.environ, "PYTHONPATH": tree}
            cmd = [
                sys.executable,
                str(Path(__file__).resolve()),
                a.scenario,
                a.skill,
                "--child",
                "--repeat",
                str(a.repeat),
                "--save",
                str(tmp / f"{i}.npy"),
            ]
            res = subprocess.run(cmd, env=env, capture_output=True, text=True, cwd=tree)
            if res.returncode != 0:
                raise SystemExit(f"{name}: {res.stderr[-2000:]}")
            runs[name].append(json.loads(res.stdout.strip().splitlines()[-1]))
    print(
        f"scenario {a.scenario}, skill {a.skill}: {a.rounds} round(s) x {a.repeat} generations "
        f"per tree, trees alternating; wall times in ms (best / median; the process's CPU "
        f"time beside, less sensitive to a shared machine's load)"
    )
    print(
        "| tree | with refinement | (its CPU time) | without | nodes | clearance by nodes (mm) | "
        "shape_preservation_m (mm) |"
    )
    print("| --- | --- | --- | --- | --- | --- | --- |")
    for name, rs in runs.items():
        ref = np.concatenate([r["refined_s"] for r in rs]) * 1e3
        cpu = np.concatenate([r["refined_cpu_s"] for r in rs]) * 1e3
        pl = np.concatenate([r["plain_s"] for r in rs]) * 1e3
        last = rs[-1]
        hist = [round(h * 1e3, 1) for h in last.get("clearance_by_nodes_m", [])]
        sp = last.get("shape_preservation_m")
        print(
            f"| {name} | {ref.min():.1f} / {np.median(ref):.1f} | {cpu.min():.1f} / "
            f"{np.median(cpu):.1f} | {pl.min():.2f} / "
            f"{np.median(pl):.2f} | {last.get('nodes')} | {hist} | "
            f"{'-' if sp is None else round(sp * 1e3, 3)} |"
            + (f" refused: {last['refused']}" if last["refused"] else "")
        )
    if len(trees) == 2:
        (b, after) = list(runs.values())
        same = all(
            len(x["clearance_by_nodes_m"]) == len(y["clearance_by_nodes_m"])
            for x, y in zip(b, after)
            if "clearance_by_nodes_m" in x and "clearance_by_nodes_m" in y
        )
        hb = np.array(b[-1].get("clearance_by_nodes_m", []))
        ha = np.array(after[-1].get("clearance_by_nodes_m", []))
        pos = (
            [np.load(tmp / f"{i}.npy") for i in range(2)]
            if all((tmp / f"{i}.npy").is_file() for i in range(2))
            else None
        )
        print(
            f"\nsame node counts: {same and hb.shape == ha.shape}; largest difference of the "
            f"clearance history "
            f"{np.abs(hb - ha).max() if hb.shape == ha.shape and hb.size else '-'} m; "
            f"of the refined path {np.abs(pos[0] - pos[1]).max() if pos else '-'} m"
        )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scenario")
    ap.add_argument("skill")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument(
        "--generation",
        action="store_true",
        help="time the generation with and without the refinement (issue 13)",
    )
    ap.add_argument("--before", help="with --generation: an older checkout timed alongside")
    ap.add_argument("--rounds", type=int, default=3, help="with --generation: subprocess rounds")
    ap.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--save", help=argparse.SUPPRESS)
    a = ap.parse_args()
    if a.child:
        print(json.dumps(time_generation(a.scenario, a.skill, a.repeat, a.save)))
        return
    if a.generation:
        compare_generation(a)
        return
    s = load_scenario(a.scenario)
    base = ForceMotionSkill.load(a.skill)
    need = s.d_min_m + s.reproduction.clearance_margin_m
    print(
        f"scenario {a.scenario}: d_min_m {s.d_min_m} + margin {s.reproduction.clearance_margin_m}"
        f" = {need:.3f} m required; {len(s.obstacles)} obstacle(s)"
    )
    variants = {
        "detour (nodes, whole arm)": {},
        "steering coupling (nodes, tip only)": {"target": "steering"},
        "no nodes (max_nodes 0)": None,
    }
    for name, detour in variants.items():
        skill = copy.deepcopy(base)
        cfg = replace(skill.config, require_clearance=False)
        if detour is None:
            cfg = replace(cfg, avoidance=replace(cfg.avoidance, max_nodes=0))
        else:
            cfg = replace(cfg, detour=replace(cfg.detour, **detour))
        skill.config = cfg
        kw = generation_kwargs(s, skill)
        model = kw["clearance_model"]
        times, g = [], None
        for _ in range(max(1, a.repeat)):
            t0 = time.perf_counter()
            g = skill.generate(skill.duration, **kw)
            times.append(time.perf_counter() - t0)
        arm = float(model.clearance(g.position[::20])[0].min())
        hist = [round(h.metric * 1e3, 1) for h in g.avoidance_history]
        sp = shape_preservation(g, s)
        print(
            f"\n{name}:\n  clearance by nodes (mm, the target's own measure) {hist}\n"
            f"  nodes kept {g.enhancement_nodes}; whole-arm clearance {arm * 1e3:.1f} mm "
            f"({'meets' if arm >= need else 'misses'} {need * 1e3:.0f} mm); "
            f"shape_preservation_m {sp if sp is None else round(sp * 1e3, 2)} mm; "
            f"generation {np.median(times):.3f} s (median of {len(times)})"
        )


if __name__ == "__main__":
    main()
