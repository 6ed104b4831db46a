"""Obstacle avoidance by BLS enhancement nodes: Fig. 4d, targets side by side, timing.

For a scenario and a learned skill (a run folder's ``skill.npz``) it generates the refined
drawing with each target (the whole-arm detour, the default; the tip-only steering coupling, an
alternative beyond the paper) and with the nodes switched off, and prints for each: the
whole-arm clearance after 0, 1, 2, ... nodes (measured by the same ArmClearance model), the
nodes kept, shape_preservation_m, and the generation time (median of ``--repeat``).

    .venv/bin/python benchmarks/bench_avoidance.py default runs/demo/skill.npz
"""
from __future__ import annotations

import argparse
import copy
import time
from dataclasses import replace

import numpy as np

from fmil_drake.diagrams.reproduction import generation_kwargs
from fmil_drake.learning import ForceMotionSkill
from fmil_drake.pipeline import shape_preservation
from fmil_drake.scenario import load_scenario


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scenario")
    ap.add_argument("skill")
    ap.add_argument("--repeat", type=int, default=3)
    a = ap.parse_args()
    s = load_scenario(a.scenario)
    base = ForceMotionSkill.load(a.skill)
    need = s.d_min_m + s.reproduction.clearance_margin_m
    print(f"scenario {a.scenario}: d_min_m {s.d_min_m} + margin {s.reproduction.clearance_margin_m}"
          f" = {need:.3f} m required; {len(s.obstacles)} obstacle(s)")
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
        print(f"\n{name}:\n  clearance by nodes (mm, the target's own measure) {hist}\n"
              f"  nodes kept {g.enhancement_nodes}; whole-arm clearance {arm * 1e3:.1f} mm "
              f"({'meets' if arm >= need else 'misses'} {need * 1e3:.0f} mm); "
              f"shape_preservation_m {sp if sp is None else round(sp * 1e3, 2)} mm; "
              f"generation {np.median(times):.3f} s (median of {len(times)})")


if __name__ == "__main__":
    main()
