"""Dotted scenario fields (``reproduction.board_offset_m``, ``cleaning.region_m``): their
types, checked values, and a scenario's data with some set.  What a sweep's ``set`` and
``vary`` and the command line's ``--set FIELD=VALUE`` share."""

from __future__ import annotations

import copy
import dataclasses
import typing
from typing import Any

from ..errors import InputError
from .scenario import Scenario, scenario_from_dict
from .typed_yaml import convert, load_yaml, to_dict


def field_type(name: str, where: str, task: str = "drawing") -> Any:
    """The type of dotted scenario field ``name`` (``reproduction.board_offset_m``), or of
    a field of the base's ``task`` section (``cleaning.region_m``)."""
    from ..tasks import get_task, task_names

    cls: Any = Scenario
    parts = name.split(".")
    start = 0
    if parts[0] in task_names() and len(parts) > 1:
        if parts[0] != task:
            raise InputError(
                f"{where}: a field of the {parts[0]!r} task, but the scenario's task is {task!r}"
            )
        cls, start = get_task(task).Config, 1
    for k, part in enumerate(parts[start:], start):
        if not dataclasses.is_dataclass(cls):
            raise InputError(
                f"{where}: {'.'.join(parts[:k])} is not a section (it has no field {part!r})"
            )
        hints = typing.get_type_hints(cls)
        known = [f.name for f in dataclasses.fields(cls)]
        if part not in known:
            at = f" in {'.'.join(parts[:k])}" if k else ""
            raise InputError(
                f"{where}: unknown scenario field {part!r}{at} (known: {', '.join(known)})"
            )
        cls = hints[part]
    if dataclasses.is_dataclass(cls):
        raise InputError(
            f"{where}: {name} is a section; vary one of its fields "
            f"({', '.join(f.name for f in dataclasses.fields(cls))})"
        )
    return cls


def convert_value(tp: Any, value: Any, where: str) -> Any:
    """A value for a field of type ``tp`` as plain data (converted and checked)."""
    return to_dict(convert(tp, value, where))


def apply_value(data: dict, name: str, value: Any, where: str | None = None) -> dict:
    """A copy of scenario data ``data`` with dotted field ``name`` set to ``value``."""
    out = copy.deepcopy(data)
    node = out
    parts = name.split(".")
    for part in parts[:-1]:
        node = node.setdefault(part, {})
    node[parts[-1]] = copy.deepcopy(value)
    return out


def parse_overrides(pairs: list[str] | None) -> dict:
    """``["FIELD=VALUE", ...]`` (``--set``; VALUE in YAML) as ``{field: value}``."""
    out = {}
    for pair in pairs or []:
        name, eq, text = pair.partition("=")
        name = name.strip()
        if not eq or not name:
            raise InputError(
                f"--set {pair}: expected FIELD=VALUE (a dotted scenario field, "
                "a YAML value), e.g. --set force.goal_N=5"
            )
        try:
            out[name] = load_yaml(text)
        except InputError as e:
            raise InputError(f"--set {name}: {e}") from None
    return out


def override_scenario(scenario: Scenario, overrides: dict) -> Scenario:
    """``scenario`` with ``overrides`` (``{dotted field: value}``) set, checked as a scenario
    file's fields are (``InputError`` naming ``--set FIELD``); keeps its ``source_file``."""
    if not overrides:
        return scenario
    data = to_dict(scenario)
    task = data.get("task", "drawing")
    for name, value in overrides.items():
        where = f"--set {name}"
        data = apply_value(data, name, convert_value(field_type(name, where, task), value, where))
    try:
        out = scenario_from_dict(data)
    except InputError as e:
        raise InputError(f"--set: {e}") from None
    source = getattr(scenario, "source_file", None)
    if source is not None:
        out.source_file = source
    return out
