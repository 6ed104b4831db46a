"""The force-motion skill (paper Sec. 2.2 and 3.1): learn motion and pressing force from
demonstrations, generate them (around obstacles, in a style, with a loop), save and load.

One concept per private module:

- ``_config``: :class:`SkillConfig`, the learning and generation settings;
- ``_demonstration``: :class:`ForceMotionDemonstration`, what a skill learns from;
- ``_trajectory``: :class:`GeneratedTrajectory`, what it generates;
- ``_skill``: :class:`ForceMotionSkill`, learning and generation;
- ``_file``: the skill file (:data:`SKILL_FILE_FORMAT`, :class:`SkillFileError`).

The obstacle detour is :mod:`fmil_drake.learning.detour`.
"""

from __future__ import annotations

from ._config import DEFAULT_DT, SkillConfig, check_skill_config
from ._demonstration import ForceMotionDemonstration
from ._file import SKILL_FILE_FORMAT, SKILL_FILE_VERSION, SkillFileError
from ._skill import ForceMotionSkill
from ._trajectory import GeneratedTrajectory

__all__ = [
    "DEFAULT_DT",
    "ForceMotionDemonstration",
    "ForceMotionSkill",
    "GeneratedTrajectory",
    "SKILL_FILE_FORMAT",
    "SKILL_FILE_VERSION",
    "SkillConfig",
    "SkillFileError",
    "check_skill_config",
]
