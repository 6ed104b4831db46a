"""Sweep files (``SWEEP.yaml``): many trials of one skill, loaded strictly.

The format is the contract's (``shared/CONTRACT.md``, "Sweeps"); README "Trials at scale"
documents it.  Keys:

``base``
    a scenario file (relative to the sweep file's folder) or a packaged scenario's name; its
    skill is learned once.
``trials``
    how many trials (with ``grid`` entries: a multiple of the grid's size, default the size).
``seed``
    the sweep's seed: trial ``i`` draws its values from
    ``numpy.random.default_rng([seed, i, crc32(field)])``, one stream per field
    (:mod:`fmil_drake.trials.sampling`).
``set``
    dotted scenario fields fixed for every trial (e.g. shorter drawings); applied to the base
    before anything is learned.
``vary``
    dotted scenario fields, each with one of ``{uniform: [low, high]}``, ``{choice: [...]}``,
    ``{grid: [...]}``; for ``obstacles`` only, ``{random: {count, radius, ...}}``
    (:class:`LayoutSpec`); for ``board`` only, ``{surface: {kinds, wall, table, tilted,
    max_tries}}`` (:class:`~fmil_drake.trials.surfaces.SurfaceSpec`): the board's centre and
    normal drawn together, a wall, a table or a tilted surface within the arm's reach
    (:mod:`fmil_drake.trials.surfaces`; not with ``board.center`` or ``board.normal``).
``description``, ``success_goal``
    a line for the report, and the success rate the sweep is meant to reach (reported, never
    an error).

Every problem is an :class:`~fmil_drake.errors.InputError` (exit status 2) whose message starts
with the file and names the field: ``sweep.yaml: vary.force.goal_N: choice[1]: expected a
number, got 'ten'``.
"""

from __future__ import annotations

import copy
import json
import typing
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..errors import InputError
from ..io.dotted import apply_value, field_type  # noqa: F401
from ..io.dotted import convert_value as _convert_value
from ..io.scenario import Scenario, load_scenario, scenario_from_dict
from ..io.typed_yaml import convert, from_dict, load_yaml, read_user_file, to_dict
from .surfaces import SurfaceSpec, check_spec

#: Top-level keys of a sweep file.
KEYS = ("base", "trials", "seed", "set", "vary", "description", "success_goal")
#: Bounds that keep a sweep's planning short: its trials (each a simulated reproduction),
#: and a random layout's draws per trial (each a whole-arm clearance check).
MAX_TRIALS = 10000
MAX_LAYOUT_TRIES = 100000
#: The ways a field may vary.
KINDS = ("uniform", "choice", "grid", "random", "surface")


@dataclass
class LayoutSpec:
    """``obstacles: {random: ...}``: random sphere layouts under the paper's rules (1)-(4)
    (:func:`fmil_drake.trials.layouts.random_layout`)."""

    #: Spheres per layout, drawn uniformly from [low, high] (integers).
    count: list[int] = field(default_factory=lambda: [1, 3])
    #: Sphere radius (m), uniform in [low, high].
    radius: list[float] = field(default_factory=lambda: [0.03, 0.06])
    #: How close to the demonstrated tip path a sphere's surface must come (m); null:
    #: d_min_m + reproduction.clearance_margin_m (the refinement must act on it).
    near_m: float | None = None
    #: Smallest gap between two spheres' surfaces (m); null: d_min_m.
    spacing_m: float | None = None
    #: Draws before a layout is given up (the trial is then infeasible, with the reason).
    max_tries: int = 500


@dataclass
class Vary:
    """One ``vary`` entry."""

    field: str
    kind: str  #: one of :data:`KINDS`
    values: list = field(default_factory=list)  #: choice / grid values (converted)
    low: Any = None  #: uniform bounds (a number, or a list for a vector field)
    high: Any = None
    layout: LayoutSpec | None = None
    surface: SurfaceSpec | None = None

    def as_dict(self) -> dict:
        if self.kind == "uniform":
            return {"uniform": [self.low, self.high]}
        if self.kind == "random":
            return {"random": to_dict(self.layout)}
        if self.kind == "surface":
            return {"surface": to_dict(self.surface)}
        return {self.kind: self.values}


@dataclass
class Sweep:
    """A loaded sweep file: the base scenario (with ``set`` applied) and what varies."""

    base: str
    base_scenario: Scenario
    trials: int
    seed: int = 0
    set: dict = field(default_factory=dict)
    vary: list[Vary] = field(default_factory=list)
    description: str = ""
    success_goal: float | None = None
    #: The file read (None when built from data), and the sweep's name (the file's stem).
    source: Path | None = None
    name: str = "sweep"

    @property
    def grid(self) -> list[Vary]:
        return [v for v in self.vary if v.kind == "grid"]

    @property
    def grid_size(self) -> int:
        n = 1
        for v in self.grid:
            n *= len(v.values)
        return n

    def resolved(self) -> dict:
        """Plain data that fixes every trial (``sweep.json``): the base scenario itself, not
        its file name, so an edited base is a different sweep."""
        return {
            "base": self.base,
            "trials": self.trials,
            "seed": self.seed,
            "set": self.set,
            "vary": {v.field: v.as_dict() for v in self.vary},
            "description": self.description,
            "success_goal": self.success_goal,
            "base_scenario": to_dict(self.base_scenario),
        }


def sweeps_dir() -> Path:
    """The packaged sweep files (``fig7.yaml``, ``surface.yaml``, ``forces.yaml``, the
    ``*_battery.yaml`` random scenarios of each task)."""
    return Path(__file__).resolve().parents[1] / "sweeps"


def packaged_sweeps() -> list[str]:
    return sorted(p.stem for p in sweeps_dir().glob("*.yaml"))


def load_sweep(path: str | Path, overrides: dict | None = None) -> Sweep:
    """Load and check a sweep file, or a packaged sweep by name (``fig7``); ``overrides``
    (``{dotted field: value}``, the command line's ``--set``) go over its ``set``."""
    path, raw = read_user_file(path, sweeps_dir(), "sweep")
    try:
        try:
            text = raw.decode("utf-8")
        except UnicodeDecodeError as e:
            raise InputError(f"not a UTF-8 text file (byte {e.start})") from None
        data = load_yaml(text)
        if overrides and isinstance(data, dict):
            data = {**data, "set": {**(data.get("set") or {}), **overrides}}
        sweep = sweep_from_dict(data, path.parent)
    except InputError as e:
        raise InputError(f"{path}: {e}") from None
    sweep.source = path
    sweep.name = path.stem
    return sweep


def sweep_from_dict(data: Any, folder: Path | None = None) -> Sweep:
    """Build and check a sweep from plain data; ``folder`` resolves a relative ``base`` file.
    Messages name the field, not the file (:func:`load_sweep` adds it)."""
    if data is None or data == {}:
        raise InputError("the sweep file is empty (give at least base and vary)")
    if not isinstance(data, dict):
        raise InputError(
            "top level: expected a mapping of sweep fields (base, trials, seed, set, vary)"
        )
    unknown = [k for k in data if k not in KEYS]
    if unknown:
        raise InputError(f"top level: unknown key {unknown[0]!r} (known: {', '.join(KEYS)})")
    base = data.get("base", "default")
    if not isinstance(base, str) or not base:
        raise InputError(
            f"base: expected a scenario file or a packaged scenario's name, got {base!r}"
        )
    base_scenario = _load_base(base, folder)
    seed = _integer("seed", data.get("seed", 0))
    if seed < 0:  # numpy's generators take non-negative seeds only
        raise InputError(f"seed: expected a whole number >= 0, got {seed}")
    description = data.get("description") or ""
    if not isinstance(description, str):
        raise InputError("description: expected a string")
    goal = data.get("success_goal")
    if goal is not None:
        goal = convert(float, goal, "success_goal")
        if not 0.0 <= goal <= 1.0:
            raise InputError(f"success_goal: expected a rate in [0, 1], got {goal!r}")

    fixed = data.get("set") or {}
    if not isinstance(fixed, dict):
        raise InputError("set: expected a mapping of dotted scenario fields to values")
    base_data = to_dict(base_scenario)
    task = base_data.get("task", "drawing")
    for name, value in fixed.items():
        where = f"set.{name}"
        tp = field_type(name, where, task)
        value = _convert_value(tp, value, where)
        base_data = apply_value(base_data, name, value, where)
    base_scenario = _rebuild(base_data, "set")

    vary_data = data.get("vary") or {}
    if not isinstance(vary_data, dict):
        raise InputError(
            "vary: expected a mapping of dotted scenario fields to {uniform: "
            "[low, high]}, {choice: [...]}, {grid: [...]}, {random: {...}} or "
            "{surface: {...}}"
        )
    vary = [_vary_entry(name, spec, base_data) for name, spec in vary_data.items()]
    if not vary:
        raise InputError("vary: give at least one field to vary")
    if any(v.kind == "surface" for v in vary):
        for v in vary:
            if v.field in ("board.center", "board.normal"):
                raise InputError(
                    f"vary.{v.field}: the board's pose is drawn by vary.board."
                    "surface (centre and normal together); vary one or the "
                    "other"
                )
    sweep = Sweep(
        base=base,
        base_scenario=base_scenario,
        trials=0,
        seed=seed,
        set=copy.deepcopy(to_dict(fixed)),
        vary=vary,
        description=description,
        success_goal=goal,
    )
    sweep.trials = _trials(data.get("trials"), sweep)
    return sweep


def _load_base(base: str, folder: Path | None) -> Scenario:
    path = Path(base)
    if folder is not None and not path.is_absolute() and (folder / path).exists():
        path = folder / path
    try:
        return load_scenario(path)
    except InputError as e:
        raise InputError(f"base: {e}") from None


def _integer(where: str, value: Any) -> int:
    return convert(int, value, where)


def _trials(value: Any, sweep: Sweep) -> int:
    g = sweep.grid_size
    if g > MAX_TRIALS:
        names = " x ".join(f"vary.{v.field} ({len(v.values)})" for v in sweep.grid)
        raise InputError(
            f"vary: the grid has {g} points ({names}), more than the {MAX_TRIALS} "
            "trials one sweep may run; split it into sweeps"
        )
    if value is None:
        if not sweep.grid:
            raise InputError(
                "trials: required (how many trials; with grid entries it "
                "defaults to the grid's size)"
            )
        return g
    n = _integer("trials", value)
    if n < 1:
        raise InputError(f"trials: expected at least 1, got {n}")
    if n > MAX_TRIALS:
        raise InputError(
            f"trials: at most {MAX_TRIALS} in one sweep (each is a simulated "
            f"reproduction), got {n}; split it into sweeps"
        )
    if sweep.grid and n % g:
        names = " x ".join(f"vary.{v.field} ({len(v.values)})" for v in sweep.grid)
        raise InputError(
            f"trials: {n} is not a multiple of the grid's {g} points ({names}); "
            "each grid point gets the same number of trials"
        )
    return n


def _rebuild(data: dict, where: str) -> Scenario:
    try:
        return scenario_from_dict(data)
    except InputError as e:
        raise InputError(f"{where}: {e}") from None


def _optional(tp: Any) -> Any:
    args = [a for a in typing.get_args(tp) if a is not type(None)]
    return (
        args[0] if typing.get_origin(tp) is not None and type(None) in typing.get_args(tp) else tp
    )


def _vary_entry(name: str, spec: Any, base_data: dict) -> Vary:
    where = f"vary.{name}"
    if isinstance(spec, dict) and list(spec) == ["surface"]:
        if name != "board":
            raise InputError(
                f"{where}: surface draws the board's pose (vary board: "
                "{surface: ...}); use uniform, choice or grid"
            )
        surface = from_dict(SurfaceSpec, spec["surface"], f"{where}.surface")
        check_spec(surface, f"{where}.surface")
        return Vary(name, "surface", surface=surface)
    tp = field_type(name, where, base_data.get("task", "drawing"))
    if not isinstance(spec, dict) or len(spec) != 1 or next(iter(spec)) not in KINDS:
        got = list(spec) if isinstance(spec, dict) else spec
        raise InputError(
            f"{where}: expected one of {{uniform: [low, high]}}, {{choice: "
            f"[...]}}, {{grid: [...]}}, {{random: {{...}}}} (obstacles only), "
            f"{{surface: {{...}}}} (board only), got {got!r}"
        )
    kind, body = next(iter(spec.items()))
    if kind == "random":
        if name != "obstacles":
            raise InputError(
                f"{where}: random layouts are for obstacles only; use uniform, choice or grid"
            )
        layout = from_dict(LayoutSpec, body, f"{where}.random")
        _check_layout(layout, f"{where}.random")
        return Vary(name, kind, layout=layout)
    if kind == "uniform":
        inner = _optional(tp)
        if not (
            inner is float
            or (typing.get_origin(inner) is list and typing.get_args(inner) == (float,))
        ):
            raise InputError(
                f"{where}: uniform needs a number field (or a list of numbers); "
                f"{name} is not one (use choice or grid)"
            )
        if not isinstance(body, list) or len(body) != 2:
            raise InputError(f"{where}.uniform: expected [low, high], got {body!r}")
        low = _convert_value(inner, body[0], f"{where}.uniform[0]")
        high = _convert_value(inner, body[1], f"{where}.uniform[1]")
        lows, highs = (low, high) if isinstance(low, list) else ([low], [high])
        if len(lows) != len(highs):
            raise InputError(f"{where}.uniform: low and high differ in length")
        if any(lo > hi for lo, hi in zip(lows, highs)):
            raise InputError(f"{where}.uniform: low {low!r} is above high {high!r}")
        for k, value in ((0, low), (1, high)):
            _check_applied(base_data, name, value, f"{where}.uniform[{k}]")
        return Vary(name, kind, low=low, high=high)
    if not isinstance(body, list) or not body:
        raise InputError(f"{where}.{kind}: expected a non-empty list of values, got {body!r}")
    values = []
    for k, item in enumerate(body):
        at = f"{where}.{kind}[{k}]"
        value = _convert_value(tp, item, at)
        _check_applied(base_data, name, value, at)
        values.append(value)
    if len({json.dumps(v, sort_keys=True) for v in values}) != len(values):
        raise InputError(f"{where}.{kind}: a value is listed twice")
    return Vary(name, kind, values=values)


def _check_applied(base_data: dict, name: str, value: Any, where: str) -> None:
    """The base scenario with this value must be a valid scenario."""
    try:
        scenario_from_dict(apply_value(base_data, name, value))
    except InputError as e:
        raise InputError(f"{where}: {value!r}: {e}") from None


def _check_layout(layout: LayoutSpec, where: str) -> None:
    if len(layout.count) != 2 or not 1 <= layout.count[0] <= layout.count[1]:
        raise InputError(
            f"{where}.count: expected [low, high] with 1 <= low <= high, got {layout.count!r}"
        )
    if len(layout.radius) != 2 or not 0 < layout.radius[0] <= layout.radius[1]:
        raise InputError(
            f"{where}.radius: expected [low, high] with 0 < low <= high (m), got {layout.radius!r}"
        )
    for name in ("near_m", "spacing_m"):
        v = getattr(layout, name)
        if v is not None and v < 0:
            raise InputError(f"{where}.{name}: must be >= 0, got {v!r}")
    if not 1 <= layout.max_tries <= MAX_LAYOUT_TRIES:
        raise InputError(
            f"{where}.max_tries: expected 1 to {MAX_LAYOUT_TRIES} (each draw is "
            f"a whole-arm clearance check), got {layout.max_tries}"
        )


def field_seed(name: str) -> int:
    """The stream of field ``name`` in a trial's generator: its CRC-32, stable across runs and
    Python versions (``hash`` is salted per process)."""
    return zlib.crc32(name.encode())
