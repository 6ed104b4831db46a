"""Strict YAML -> dataclass conversion with error messages that name the field.

Drake's ``yaml_load_typed`` rejects unknown keys but its messages name neither the nested field
nor, for a non-numeric value, the key.  Users edit scenario files by hand, so this small loader
walks the dataclass schema itself and reports e.g. ``board.center[1]: expected a number, got
'abc'`` or ``board: unknown key 'centre' (known: center, normal, drawing_width_m)``.
Supported field types: dataclasses, float, int, bool, str, list[T], and ``T | None``.
"""
from __future__ import annotations

import dataclasses
import math
import types
import typing
from typing import Any

from .errors import InputError


def _type_name(tp: Any) -> str:
    return {float: "a number", int: "an integer", bool: "true or false", str: "a string"}.get(
        tp, getattr(tp, "__name__", str(tp)))


def convert(tp: Any, value: Any, where: str) -> Any:
    """Convert plain YAML data ``value`` to type ``tp``; ``where`` names the field."""
    origin = typing.get_origin(tp)
    if origin in (typing.Union, types.UnionType):
        args = [a for a in typing.get_args(tp) if a is not type(None)]
        if value is None:
            return None
        return convert(args[0], value, where)
    if dataclasses.is_dataclass(tp):
        return from_dict(tp, value, where)
    if origin is list:
        (item,) = typing.get_args(tp)
        if not isinstance(value, list):
            raise InputError(f"{where}: expected a list, got {value!r}")
        return [convert(item, v, f"{where}[{i}]") for i, v in enumerate(value)]
    if tp is bool:
        if not isinstance(value, bool):
            raise InputError(f"{where}: expected true or false, got {value!r}")
        return value
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise InputError(f"{where}: expected a number, got {value!r}")
        if not math.isfinite(value):
            raise InputError(f"{where}: expected a finite number, got {value!r}")
        return float(value)
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise InputError(f"{where}: expected an integer, got {value!r}")
        return value
    if tp is str:
        if not isinstance(value, str):
            raise InputError(f"{where}: expected a string, got {value!r}")
        return value
    raise TypeError(f"unsupported schema type {tp!r} at {where}")


def from_dict(cls: type, data: Any, where: str = "", base: Any = None) -> Any:
    """Build dataclass ``cls`` from a mapping; unknown keys are an error, missing ones default.

    Missing keys take their value from ``base`` (an instance of ``cls``) when given, else the
    class defaults.  A nested dataclass field whose parent declares a default factory starts
    from that factory's value, so ``skill: {n_basis: 100}`` keeps the scenario's other skill
    defaults rather than the bare class's.
    """
    label = where or "top level"
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise InputError(f"{label}: expected a mapping of {cls.__name__} fields, got {data!r}")
    hints = typing.get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls) if f.init}
    unknown = [k for k in data if k not in fields]
    if unknown:
        raise InputError(f"{label}: unknown key {unknown[0]!r} (known: {', '.join(fields)})")
    kwargs = {}
    for name, f in fields.items():
        sub = f"{where}.{name}" if where else name
        if name in data:
            tp = hints[name]
            if dataclasses.is_dataclass(tp) and data[name] is not None:
                default = (getattr(base, name) if base is not None else
                           f.default_factory() if f.default_factory is not dataclasses.MISSING
                           else None)
                kwargs[name] = from_dict(tp, data[name], sub, default)
            else:
                kwargs[name] = convert(tp, data[name], sub)
        elif base is not None:
            kwargs[name] = getattr(base, name)
        elif f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
            raise InputError(f"{sub}: required field is missing")
    return cls(**kwargs)


def to_dict(obj: Any) -> Any:
    """The inverse of :func:`from_dict`: plain data suitable for ``yaml.safe_dump``."""
    if dataclasses.is_dataclass(obj):
        return {f.name: to_dict(getattr(obj, f.name)) for f in dataclasses.fields(obj)}
    if isinstance(obj, list):
        return [to_dict(v) for v in obj]
    return obj
