"""The end-to-end job, one function per stage: demonstrate -> learn -> reproduce -> evaluate.

``run(scenario, out_dir)`` is what ``fmil-drake run`` calls; each stage can also be called on its
own (notebooks, tests).  Stages write into ``out_dir`` and return plain data.
"""
from __future__ import annotations

import json
import logging
from pathlib import Path

from .demonstrations import Demonstration, load_demonstration, save_demonstration
from .errors import InputError
from .evaluation import observer_force_rmse
from .plots import plot_force_estimation
from .scenario import Scenario

log = logging.getLogger("fmil_drake")


def demonstrate(scenario: Scenario, out_dir: Path) -> list[Demonstration]:
    """Record the scenario's demonstrations (or load the given ``.npz``), write them and Fig. 3.

    ``demonstration.shape`` is a LASA shape name (the teacher draws its first ``n_demos`` human
    recordings) or the path of a recorded demonstration file.
    """
    from . import datasets
    from .diagrams.demonstration import record_demonstration

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    shape = scenario.demonstration.shape
    if shape.endswith(".npz"):
        demos = [load_demonstration(shape)]
    else:
        if shape not in datasets.shape_names():
            raise InputError(f"demonstration.shape: unknown LASA shape {shape!r} (known: "
                             f"{', '.join(datasets.shape_names())}; or a .npz file)")
        demos = []
        for i in range(scenario.demonstration.n_demos):
            log.info("demonstration %d/%d: teacher draws %s recording %d",
                     i + 1, scenario.demonstration.n_demos, shape, i)
            d, logs = record_demonstration(scenario, i)
            log.info("  simulated %.1f s at %.1fx real time", d.duration, logs.realtime_factor)
            demos.append(d)
    for d in demos:
        save_demonstration(d, out_dir / f"demo_{d.shape}_{d.recording}.npz")
    plot_force_estimation(demos, out_dir / "force_estimation.png")
    return demos


def demonstrate_job(scenario: Scenario, out_dir: Path) -> dict:
    """``fmil-drake demonstrate``: record, save, plot, and write ``demonstration_metrics.json``."""
    demos = demonstrate(scenario, out_dir)
    metrics = {"observer_force_rmse_N": observer_force_rmse(demos), "n_demos": len(demos)}
    (Path(out_dir) / "demonstration_metrics.json").write_text(json.dumps(metrics, indent=2)
                                                               + "\n")
    return metrics
