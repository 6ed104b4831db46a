"""Strict YAML -> dataclass conversion with error messages that name the field.

Drake's ``yaml_load_typed`` rejects unknown keys but its messages name neither the nested field
nor, for a non-numeric value, the key.  Users edit scenario files by hand, so this small loader
walks the dataclass schema itself and reports e.g. ``board.center[1]: expected a number, got
'abc'`` or ``board: unknown key 'centre' (known: center, normal, drawing_width_m)``.
Supported field types: dataclasses, float, int, bool, str, list[T], and ``T | None``.

:func:`load_yaml` parses the text with :class:`StrictLoader`: PyYAML's safe loader, but numbers
in exponent form without a dot (``6e-2``, ``1E3``) are floats as in YAML 1.2, and a key given
twice in one mapping is an error rather than silently the last value.
"""

from __future__ import annotations

import dataclasses
import math
import re
import types
import typing
from typing import Any

import yaml

from ..errors import InputError

_FLOAT_TAG = "tag:yaml.org,2002:float"
_MERGE_TAG = "tag:yaml.org,2002:merge"

#: Plain scalars read as floats: PyYAML's YAML 1.1 forms (``1.5``, ``1.``, ``.5``, ``1.5e+3``,
#: ``1:30.5``, ``.inf``, ``.nan``) plus YAML 1.2's optional exponent sign, exponents without
#: a dot (``6e-2``, ``1E3``) and a sign before a leading dot (``-.5``).  A plain integer
#: (``3``) is never matched, so it stays an int.
_FLOAT = re.compile(
    r"""^(?:
     [-+]?[0-9][0-9_]*\.[0-9_]*(?:[eE][-+]?[0-9]+)?
    |[-+]?\.[0-9][0-9_]*(?:[eE][-+]?[0-9]+)?
    |[-+]?[0-9][0-9_]*[eE][-+]?[0-9]+
    |[-+]?[0-9][0-9_]*(?::[0-5]?[0-9])+\.[0-9_]*
    |[-+]?\.(?:inf|Inf|INF)
    |\.(?:nan|NaN|NAN)
    )$""",
    re.X,
)


class StrictLoader(yaml.SafeLoader):
    """``yaml.SafeLoader`` with YAML 1.2-style floats (see ``_FLOAT``).

    Everything else (bools such as ``yes``, nulls, ints, timestamps) resolves as in the safe
    loader.  Use it through :func:`load_yaml`, which also rejects duplicate keys.
    """


StrictLoader.yaml_implicit_resolvers = {
    first: [(tag, regexp) for tag, regexp in resolvers if tag != _FLOAT_TAG]
    for first, resolvers in yaml.SafeLoader.yaml_implicit_resolvers.items()
}
StrictLoader.add_implicit_resolver(_FLOAT_TAG, _FLOAT, list("-+0123456789."))


def load_yaml(text: str) -> Any:
    """Parse one YAML document with :class:`StrictLoader`; ``None`` for an empty document.

    Raises :class:`InputError` (without a file name: the caller adds it) for malformed YAML,
    ``not valid YAML at line 3: <problem>``, and for a key repeated in a mapping at any depth,
    ``line 5: duplicate key 'center' in board (first at line 3)``.
    """
    loader = None
    try:
        loader = StrictLoader(text)  # checks the characters already
        node = loader.get_single_node()
        if node is None:
            return None
        _check_duplicate_keys(node, "", set())
        return loader.construct_document(node)
    except yaml.reader.ReaderError as e:
        line = text.count("\n", 0, e.position) + 1
        raise InputError(
            f"not valid YAML at line {line}: unacceptable character #x{e.character:04x}"
        ) from None
    except yaml.YAMLError as e:
        mark = getattr(e, "problem_mark", None)
        at = f" at line {mark.line + 1}" if mark is not None else ""
        problem = getattr(e, "problem", None)
        raise InputError(f"not valid YAML{at}" + (f": {problem}" if problem else "")) from None
    finally:
        if loader is not None:
            loader.dispose()


def _check_duplicate_keys(node: yaml.Node, where: str, seen: set[int]) -> None:
    """Raise :class:`InputError` for a scalar key given twice in one mapping under ``node``.

    ``where`` is the field path of ``node`` (``board``, ``obstacles[1]``; ``""`` at the top).
    Keys are compared by resolved tag and text, so ``center`` and ``"center"`` are the same
    key.  The keys a merge (``<<: *base``) brings in may be overridden, as YAML intends.
    """
    if id(node) in seen:  # an alias: already checked (and recursion stops here)
        return
    seen.add(id(node))
    if isinstance(node, yaml.MappingNode):
        first: dict[tuple[str, str], yaml.Node] = {}
        for key, value in node.value:
            sub = where
            if isinstance(key, yaml.ScalarNode) and key.tag != _MERGE_TAG:
                earlier = first.setdefault((key.tag, key.value), key)
                if earlier is not key:
                    parent = f"in {where}" if where else "at the top level"
                    raise InputError(
                        f"line {key.start_mark.line + 1}: duplicate key "
                        f"{key.value!r} {parent} (first at line "
                        f"{earlier.start_mark.line + 1})"
                    )
                sub = f"{where}.{key.value}" if where else key.value
            _check_duplicate_keys(value, sub, seen)
    elif isinstance(node, yaml.SequenceNode):
        for i, item in enumerate(node.value):
            _check_duplicate_keys(item, f"{where}[{i}]", seen)


def _type_name(tp: Any) -> str:
    return {float: "a number", int: "an integer", bool: "true or false", str: "a string"}.get(
        tp, getattr(tp, "__name__", str(tp))
    )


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
    defaults rather than the bare class's.  An empty section (``skill:``, i.e. null) is the
    same as ``{}``.
    """
    label = where or "top level"
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise InputError(f"{label}: expected a mapping of {cls.__name__} fields, got {data!r}")
    hints = typing.get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls) if f.init}
    sections = _named_sections(cls, data, fields, base, where)
    unknown = [k for k in data if k not in fields and k not in sections]
    if unknown:
        known = ", ".join([*fields, *sections])
        raise InputError(f"{label}: unknown key {unknown[0]!r} (known: {known})")
    kwargs = {}
    for name, f in fields.items():
        sub = f"{where}.{name}" if where else name
        if name in data:
            tp = hints[name]
            if dataclasses.is_dataclass(tp):
                default = (
                    getattr(base, name)
                    if base is not None
                    else f.default_factory()
                    if f.default_factory is not dataclasses.MISSING
                    else None
                )
                kwargs[name] = from_dict(tp, data[name], sub, default)
            else:
                kwargs[name] = convert(tp, data[name], sub)
        elif base is not None:
            kwargs[name] = getattr(base, name)
        elif f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
            raise InputError(f"{sub}: required field is missing")
    obj = cls(**kwargs)
    for key, (f, tp, section_base) in sections.items():
        sub = f"{where}.{key}" if where else key
        setattr(obj, f.name, from_dict(tp, data.get(key), sub, section_base))
    return obj


#: Metadata of a dataclass field (``init=False``) that holds a *named section*: its YAML key
#: is the value of another field (``metadata={NAMED_BY: "task", SECTION_TYPE: fn}``, where
#: ``fn(name)`` returns the section's dataclass or raises ``InputError``).  So a scenario's
#: ``task: cleaning`` reads its settings from a section named ``cleaning``.
NAMED_BY = "named_by"
SECTION_TYPE = "section_type"


def _named_sections(cls, data: dict, fields: dict, base, where: str) -> dict:
    """``{yaml key: (field, section dataclass, base instance or None)}`` for ``cls``'s named
    sections, as ``data`` names them."""
    out = {}
    for f in dataclasses.fields(cls):
        by = f.metadata.get(NAMED_BY)
        if by is None:
            continue
        if by in data:
            key = convert(str, data[by], f"{where}.{by}" if where else by)
        elif base is not None:
            key = getattr(base, by)
        else:
            key = fields[by].default
        tp = f.metadata[SECTION_TYPE](key)
        section_base = (
            getattr(base, f.name, None) if base is not None and getattr(base, by) == key else None
        )
        out[key] = (f, tp, section_base)
    return out


def to_dict(obj: Any) -> Any:
    """The inverse of :func:`from_dict`: plain data suitable for ``yaml.safe_dump`` (a named
    section under the name its field gives)."""
    if dataclasses.is_dataclass(obj):
        out = {}
        for f in dataclasses.fields(obj):
            by = f.metadata.get(NAMED_BY)
            if by is None:
                out[f.name] = to_dict(getattr(obj, f.name))
            elif getattr(obj, f.name) is not None:
                out[getattr(obj, by)] = to_dict(getattr(obj, f.name))
        return out
    if isinstance(obj, list):
        return [to_dict(v) for v in obj]
    return obj


def read_user_file(path, packaged_dir, kind: str):
    """``(path, bytes)`` of a user's YAML file, or of the packaged ``packaged_dir/NAME.yaml``
    when ``path`` is a bare name with no such file here (``default``, ``fig7``).

    ``kind`` names the file in messages ("scenario", "sweep"): a missing file lists the
    packaged names; an unreadable one says why; both as :class:`InputError` naming the file.
    """
    from pathlib import Path

    path, packaged_dir = Path(path), Path(packaged_dir)
    packaged = packaged_dir / f"{path.name}.yaml"
    if not path.exists() and path.parent == Path(".") and not path.suffix and packaged.is_file():
        path = packaged
    try:
        return path, path.read_bytes()
    except FileNotFoundError:
        names = ", ".join(sorted(p.stem for p in packaged_dir.glob("*.yaml")))
        raise InputError(f"{path}: {kind} file not found (packaged {kind}s: {names})") from None
    except OSError as e:
        raise InputError(f"{path}: cannot read {kind} file ({e.strerror})") from None
