"""fmil-drake: force-motion imitation learning on Drake.

Subpackages: ``fmil_drake.learning`` (numpy/scipy math of the paper, no Drake),
``fmil_drake.systems`` (Drake LeafSystems); modules ``scenario``, ``scene``, ``diagrams``,
``pipeline`` and ``cli`` build on them.  See README.md and docs/DESIGN.md.
"""
__version__ = "0.1.0"
