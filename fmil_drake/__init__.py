"""fmil-drake: force-motion imitation learning on Drake.

Subpackages, bottom to top (each imports only those below it; docs/DESIGN.md, "Layout and
data flow"): ``learning`` (numpy/scipy math of the paper, no Drake), ``systems`` (Drake
LeafSystems), ``tasks`` (its ``base`` and ``registry``: the task interface), ``io`` (scenario,
YAML, files), ``world`` (scene, kinematics, sensing, checks), ``diagrams``, the built-in
``tasks``, ``run`` (pipeline, verdict, report), ``trials`` (sweeps) and ``app`` (command line,
notebook helpers).  ``fmil_drake.scenario`` and ``fmil_drake.pipeline`` are the contract's
names for ``io.scenario`` and ``run.pipeline``.  See README.md and docs/DESIGN.md.
"""

__version__ = "0.1.0"
