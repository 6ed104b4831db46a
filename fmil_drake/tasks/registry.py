"""The task registry: name -> :class:`~fmil_drake.tasks.base.Task`.

The built-in tasks register when first asked for; a user task registers with
:func:`register_task` (``docs/TASKS.md``).  Scenario files name the task (``task: cleaning``)
and give its settings in a section of that name.
"""
from __future__ import annotations

from ..errors import InputError

_TASKS: dict = {}
#: The built-in tasks' modules, imported on the first lookup.
_BUILT_IN = ("drawing", "cleaning", "plugging")


def _load_built_in() -> None:
    import importlib
    for name in _BUILT_IN:
        if name not in _TASKS:
            importlib.import_module(f"{__package__}.{name}")


def register_task(task) -> object:
    """Register ``task`` (a :class:`~fmil_drake.tasks.base.Task` instance) under
    ``task.name``; returns it.  A name may not be one of the scenario's own sections."""
    from ..io.scenario import Scenario
    import dataclasses
    name = getattr(task, "name", "")
    if not name or not name.replace("_", "").isalnum():
        raise ValueError(f"register_task: a task needs a name of letters, digits and _, got "
                         f"{name!r}")
    if name in {f.name for f in dataclasses.fields(Scenario)}:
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
        raise InputError(f"task: unknown task {name!r} (known: {', '.join(task_names())})") \
            from None


def task_names() -> list[str]:
    _load_built_in()
    return sorted(_TASKS)


def task_config_type(name: str) -> type:
    """The dataclass of task ``name``'s scenario section (for the scenario loader)."""
    return get_task(name).Config
