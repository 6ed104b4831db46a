"""Each trial's values, seeded, and the scenario they make.

Trial ``i`` of a sweep with seed ``s`` draws field ``f`` from
``numpy.random.default_rng([s, i, crc32(f)])``: its own stream per field, so a trial's values
do not depend on the number of workers, on the order trials run in, or on which other fields
vary.  ``uniform: [low, high]`` draws uniformly (element-wise for a list field), ``choice``
picks one value with equal probability, ``grid`` entries form a product: trial ``i`` takes
grid point ``i mod G`` (``G`` the product's size, ``trials`` a multiple of it), and
``board: {surface: ...}`` draws the board's centre and normal together, redrawn until the
trial's scenario passes the pre-flight checks (:mod:`fmil_drake.trials.surfaces`), once the
plain fields are set, and ``obstacles: {random: ...}`` draws a layout
(:func:`fmil_drake.trials.layouts.random_layout`) for the trial's scenario once its other values
(the board among them) are set.  A surface drawn records ``board`` (the kind: wall, table,
tilted), ``board.center`` and ``board.normal`` in the trial's values.

**What is learned once.**  Trials reproduce a skill learned from demonstrations.  Fields under
``reproduction``, ``obstacles``, ``d_min_m``, ``force_layer`` and ``rbfnn`` change only the
reproduction (:data:`REPRODUCTION_ONLY`): trials varying only those share the base's skill.
Every other field (``demonstration``, ``board``, ``force``, ``force_profile``, ``teacher``,
``skill``, ``seed``, ``robot``, ``simulation``, ``observer``, ``kalman``, ``sensor_noise``,
``checks``) changes the demonstrations or how they are recorded, judged or learned from: the
skill is relearned once per distinct combination of their values (:func:`learn_key`).
``force.goal_N`` is the teacher's force, so it relearns; vary ``reproduction.force_goal_N``
to press differently with one skill.
"""

from __future__ import annotations

import copy
import hashlib
import itertools
import json
from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from ..io.scenario import scenario_from_dict
from ..io.typed_yaml import to_dict
from .sweep_file import Sweep, apply_value, field_seed

#: Top-level scenario fields that change the reproduction only (no relearning).
REPRODUCTION_ONLY = ("reproduction", "obstacles", "d_min_m", "force_layer", "rbfnn")


def changes_demonstrations(field: str) -> bool:
    """Whether varying dotted field ``field`` needs its own demonstrations and skill."""
    return field.split(".")[0] not in REPRODUCTION_ONLY


def learn_key(data: dict) -> str:
    """The skill a trial's scenario (plain data) reproduces: a short digest of every field that
    is not reproduction-only."""
    part = {k: data[k] for k in sorted(data) if k not in REPRODUCTION_ONLY}
    return hashlib.sha256(json.dumps(part, sort_keys=True).encode()).hexdigest()[:12]


def learn_scenario(data: dict, base_data: dict) -> dict:
    """The scenario a skill is learned from: the trial's demonstration fields, the base's
    reproduction fields (the demonstrations are recorded in the base's scene)."""
    out = copy.deepcopy(data)
    for k in REPRODUCTION_ONLY:
        out[k] = copy.deepcopy(base_data[k])
    return out


@dataclass
class TrialPlan:
    """One trial, fixed before anything runs."""

    trial: int
    #: Each varied field's value, as applied (plain data: numbers, lists, obstacle dicts).
    values: dict
    #: The trial's scenario as plain data (:func:`fmil_drake.io.scenario.scenario_from_dict`).
    scenario: dict
    #: Which skill it reproduces (:func:`learn_key`).
    key: str
    #: Why the trial cannot run (no layout satisfies the rules); None when it can.
    problem: str | None = None


def trial_rng(seed: int, trial: int, field: str) -> np.random.Generator:
    return np.random.default_rng([int(seed), int(trial), field_seed(field)])


def plan_trials(sweep: Sweep, progress=None) -> tuple[list[TrialPlan], dict[str, dict]]:
    """Every trial's values and scenario, and the scenario each distinct skill is learned
    from (``{key: scenario data}``, the base's first when a trial uses it).
    ``progress(planned, total)``, if given, is called after each trial's plan."""
    from .layouts import LayoutError, LayoutSite, random_layout
    from .surfaces import SurfaceError, reachable_pose

    base_data = to_dict(sweep.base_scenario)
    grid = sweep.grid
    points = list(itertools.product(*[v.values for v in grid]))
    sites: dict[str, LayoutSite] = {}
    plans, learn = [], {}
    for i in range(sweep.trials):
        point = dict(zip([v.field for v in grid], points[i % len(points)])) if grid else {}
        values, data = {}, base_data
        for v in sweep.vary:
            if v.kind in ("random", "surface"):
                continue
            rng = trial_rng(sweep.seed, i, v.field)
            if v.kind == "grid":
                value = point[v.field]
            elif v.kind == "choice":
                value = v.values[int(rng.integers(len(v.values)))]
            else:
                value = _uniform(rng, v.low, v.high)
            values[v.field] = copy.deepcopy(value)
            data = apply_value(data, v.field, value)
        problem = None
        for v in sweep.vary:
            if v.kind != "surface":
                continue
            _scenario(data, i)
            try:
                pose, data = reachable_pose(v.surface, data, trial_rng(sweep.seed, i, v.field))
            except SurfaceError as e:
                problem = str(e)
                break
            values[v.field] = pose["surface"]
            values["board.center"], values["board.normal"] = pose["center"], pose["normal"]
        for v in sweep.vary:
            if v.kind != "random" or problem is not None:
                continue
            scenario = _scenario(data, i)
            key = learn_key(data)
            if key not in sites:
                sites[key] = LayoutSite(scenario_from_dict(learn_scenario(data, base_data)))
            spec = v.layout
            try:
                layout = random_layout(
                    scenario,
                    trial_rng(sweep.seed, i, v.field),
                    spec.count,
                    spec.radius,
                    near_m=spec.near_m,
                    spacing_m=spec.spacing_m,
                    max_tries=spec.max_tries,
                    site=sites[key],
                )
            except LayoutError as e:
                layout, problem = [], str(e)
            values[v.field] = to_dict(layout)
            data = apply_value(data, v.field, values[v.field])
        _scenario(data, i)
        key = learn_key(data)
        learn.setdefault(key, learn_scenario(data, base_data))
        plans.append(TrialPlan(i, values, data, key, problem))
        if progress is not None:
            progress(i + 1, sweep.trials)
    base_key = learn_key(base_data)
    if base_key in learn:
        learn = {base_key: learn[base_key]} | learn
    return plans, learn


def _uniform(rng: np.random.Generator, low, high):
    if isinstance(low, list):
        return [float(x) for x in rng.uniform(np.asarray(low, float), np.asarray(high, float))]
    return float(rng.uniform(low, high))


def _scenario(data: dict, trial: int):
    try:
        return scenario_from_dict(data)
    except InputError as e:  # the bounds were checked; a mix may still fail
        raise InputError(f"vary: trial {trial}'s values make an invalid scenario: {e}") from None
