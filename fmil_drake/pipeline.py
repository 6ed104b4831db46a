"""The contract's name for the pipeline module (``shared/CONTRACT.md``: ``fmil_drake.pipeline.
run(scenario, out_dir)``): a re-export of :mod:`fmil_drake.run.pipeline`, where it lives.
Nothing in the package imports this shim."""

from .run.pipeline import *  # noqa: F401,F403
from .run.pipeline import run  # noqa: F401
