"""Trials at scale: sweeps of one skill over many conditions, on Dask (issue 14).

* :mod:`~fmil_drake.trials.sweep_file`: ``SWEEP.yaml`` loaded strictly (:func:`load_sweep`);
* :mod:`~fmil_drake.trials.sampling`: each trial's seeded values and scenario, and which
  skill it reproduces;
* :mod:`~fmil_drake.trials.layouts`: random obstacle layouts under the paper's rules
  (:func:`random_layout`);
* :mod:`~fmil_drake.trials.surfaces`: random work surfaces (a wall, a table, a tilted board)
  within the arm's reach (``board: {surface: ...}``);
* :mod:`~fmil_drake.trials.runner`: :func:`run_sweep` on a LocalCluster or an existing
  Dask cluster, resumable;
* :mod:`~fmil_drake.trials.results`: ``results.csv``, ``summary.json``, plots, report.

>>> from fmil_drake.trials import load_sweep, run_sweep
>>> summary = run_sweep(load_sweep("fig7"), "runs/fig7")      # doctest: +SKIP
"""

from .layouts import LayoutError, LayoutSite, random_layout
from .runner import run_sweep
from .sweep_file import Sweep, load_sweep, packaged_sweeps, sweep_from_dict

__all__ = [
    "LayoutError",
    "LayoutSite",
    "Sweep",
    "load_sweep",
    "packaged_sweeps",
    "random_layout",
    "run_sweep",
    "sweep_from_dict",
]
