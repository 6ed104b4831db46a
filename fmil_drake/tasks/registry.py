"""The task registry: name -> :class:`~fmil_drake.tasks.base.Task`.

The built-in tasks register when first asked for; a user task registers with
:func:`register_task` (``docs/TASKS.md``).  Scenario files name the task (``task: cleaning``)
and give its settings in a section of that name.

The registry is the plug-in point shared code asks for the task: it sits low (below
:mod:`fmil_drake.io`, which asks it for a task's settings type) and imports nothing above it.
It loads the built-in task modules by name (``importlib``), as an entry point would: the one
way up the layers (docs/DESIGN.md, "Layout").  The scenario's own section names, which a task
may not take, are given to it by the scenario module (:func:`reserve_names`).
"""

from __future__ import annotations

from ..errors import InputError

_TASKS: dict = {}
#: Names a task may not take: the scenario's own sections (:func:`reserve_names`).
_RESERVED: set = set()
#: The built-in tasks' modules, imported on the first lookup.
_BUILT_IN = ("drawing", "cleaning", "plugging")


def _load_built_in() -> None:
    import importlib

    for name in _BUILT_IN:
        if name not in _TASKS:
            importlib.import_module(f"{__package__}.{name}")


def reserve_names(names) -> None:
    """Names no task may take (:mod:`fmil_drake.io.scenario` reserves its sections' when it is
    imported); a task already registered under one is refused here."""
    names = set(names)
    taken = sorted(names & set(_TASKS))
    if taken:
        raise ValueError(f"register_task: {taken[0]!r} is a scenario section; choose another name")
    _RESERVED.update(names)


def register_task(task) -> object:
    """Register ``task`` (a :class:`~fmil_drake.tasks.base.Task` instance) under
    ``task.name``; returns it.  A name may not be one of the scenario's own sections."""
    import dataclasses

    name = getattr(task, "name", "")
    if not name or not name.replace("_", "").isalnum():
        raise ValueError(
            f"register_task: a task needs a name of letters, digits and _, got {name!r}"
        )
    if name in _RESERVED:
        raise ValueError(f"register_task: {name!r} is a scenario section; choose another name")
    if not dataclasses.is_dataclass(task.Config):
        raise ValueError(f"register_task: {name}.Config must be a dataclass")
    _TASKS[name] = task
    return task


def get_task(name: str):
    """The registered task ``name`` (an ``InputError`` naming the known ones otherwise)."""
    if name not in _TASKS:
        _load_built_in()
    try:
        return _TASKS[name]
    except KeyError:
        raise InputError(
            f"task: unknown task {name!r} (known: {', '.join(task_names())})"
        ) from None


def task_names() -> list[str]:
    _load_built_in()
    return sorted(_TASKS)


def task_config_type(name: str) -> type:
    """The dataclass of task ``name``'s scenario section (for the scenario loader)."""
    return get_task(name).Config
