"""The contract's name for the scenario module (``shared/CONTRACT.md``: ``fmil_drake.scenario.
load_scenario(path)``): a re-export of :mod:`fmil_drake.io.scenario`, where it lives.  Nothing
in the package imports this shim."""

from .io.scenario import *  # noqa: F401,F403
from .io.scenario import Scenario, default_scenario, load_scenario, scenario_from_dict  # noqa: F401
