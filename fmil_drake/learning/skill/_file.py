"""The skill file: a versioned ``.npz`` (no pickles), written atomically.

It holds the format name and version, the :class:`SkillConfig` as JSON, and the learned
parameters: the motion and force DMPs' weights, start, goal, start velocity and extent, the
BLS refinement (``repro_*``), the style model (``style_*``) and the rhythm (``rhythm_*``)
when the skill has them.  :func:`read_skill_file` checks every field's presence, shape and
finiteness and raises :class:`SkillFileError` naming the file and the field.
"""

from __future__ import annotations

import json
import os
import tempfile
import zipfile
from dataclasses import asdict
from pathlib import Path
from typing import TypeVar

import numpy as np

from ..augmented import AugmentationConfig, AugmentedForcing, RefinementStep
from ..rhythmic import RhythmicDMP
from ..style import StyleModel
from ._config import SkillConfig

__all__ = [
    "SKILL_FILE_FORMAT",
    "SKILL_FILE_VERSION",
    "SkillFileError",
    "read_skill_file",
    "skill_arrays",
    "skill_from_arrays",
    "write_skill_file",
]

SKILL_FILE_FORMAT = "fmil_drake.ForceMotionSkill"
SKILL_FILE_VERSION = 1

S = TypeVar("S")


class SkillFileError(ValueError):
    """A skill file is missing, corrupted, of another version or holds inconsistent arrays."""


def skill_arrays(skill) -> dict[str, np.ndarray]:
    """The arrays of ``skill``'s file, by field name."""
    m, fd = skill.motion, skill.force.dmp
    arrays: dict[str, np.ndarray] = {
        "format": np.array(SKILL_FILE_FORMAT),
        "version": np.array(SKILL_FILE_VERSION),
        "config_json": np.array(skill.config.to_json()),
        "n_dims": np.array(skill.n_dims),
        "n_demos": np.array(skill.n_demos),
        "motion_weights": m.weights,
        "motion_y0": m.y0,
        "motion_goal": m.goal,
        "motion_v0": m.phase_velocity0,
        "motion_extent": m.extent,
        "duration": np.array(m.duration),
        "force_weights": fd.weights,
        "force_y0": fd.y0,
        "force_goal": fd.goal,
        "force_v0": fd.phase_velocity0,
        "force_extent": fd.extent,
        "force_reference": np.array(skill.force.reference_level),
        "reproduction_history": np.array(
            [[s.nodes, s.metric] for s in skill.reproduction_history]
        ).reshape(-1, 2),
    }
    if skill.reproduction is not None:
        arrays.update({f"repro_{k}": v for k, v in skill.reproduction.state().items()})
    if skill.style_model is not None:
        sm = skill.style_model
        arrays.update(
            style_weights=sm.component_weights,
            style_styles=sm.styles,
            style_extras=sm.extras_map,
        )
    if skill.rhythm is not None:
        arrays.update({f"rhythm_{k}": v for k, v in skill.rhythm.state_arrays().items()})
    return arrays


def write_skill_file(skill, path: str | os.PathLike[str]) -> Path:
    """Write ``skill`` to ``path`` (a versioned .npz) atomically: temp file + ``os.replace``."""
    path = Path(path)
    arrays = skill_arrays(skill)
    fd, tmp = tempfile.mkstemp(
        prefix=f".{path.name}.", suffix=".tmp", dir=path.parent if str(path.parent) else "."
    )
    try:
        _ordinary_permissions(fd)
        with os.fdopen(fd, "wb") as fh:
            np.savez(fh, **arrays)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise
    return path


def read_skill_file(path: str | os.PathLike[str], skill_type: type[S]) -> S:
    """Read a skill file into a ``skill_type`` (:class:`ForceMotionSkill`);
    :class:`SkillFileError` names the file and the problem."""
    path = Path(path)
    try:
        with np.load(path, allow_pickle=False) as npz:
            data = {k: npz[k] for k in npz.files}
    except FileNotFoundError:
        raise SkillFileError(f"{path}: no such skill file") from None
    except (zipfile.BadZipFile, OSError, ValueError, EOFError, KeyError) as exc:
        raise SkillFileError(
            f"{path}: not a readable skill file ({type(exc).__name__}: {exc})"
        ) from None
    try:
        return skill_from_arrays(data, skill_type)
    except SkillFileError as exc:
        raise SkillFileError(f"{path}: {exc}") from None
    except (KeyError, ValueError, TypeError, json.JSONDecodeError) as exc:
        raise SkillFileError(
            f"{path}: inconsistent skill file ({type(exc).__name__}: {exc})"
        ) from None


def skill_from_arrays(data: dict[str, np.ndarray], skill_type: type[S]) -> S:
    """A ``skill_type`` from a skill file's arrays, every field's presence and shape checked."""
    fmt = str(data.get("format", ""))
    if fmt != SKILL_FILE_FORMAT:
        raise SkillFileError(f"not a skill file (format {fmt!r}, expected {SKILL_FILE_FORMAT!r})")
    for key in ("version", "config_json", "n_dims"):
        if key not in data:
            raise SkillFileError(f"missing field {key!r}")
    version = int(data["version"])
    if version != SKILL_FILE_VERSION:
        raise SkillFileError(
            f"skill file version {version} is not supported (this build reads version "
            f"{SKILL_FILE_VERSION})"
        )
    config = SkillConfig.from_json(str(data["config_json"]))
    n = int(data["n_dims"])
    nb = config.n_basis

    def get(key: str, shape: tuple[int, ...]) -> np.ndarray:
        if key not in data:
            raise SkillFileError(f"missing field {key!r}")
        arr = np.asarray(data[key], dtype=float)
        if arr.shape != shape:
            raise SkillFileError(f"field {key!r} has shape {arr.shape}, expected {shape}")
        if not np.all(np.isfinite(arr)):
            raise SkillFileError(f"field {key!r} contains non-finite values")
        return arr

    skill = skill_type(config, n)
    skill.motion.set_parameters(
        get("motion_weights", (nb, n)),
        get("motion_y0", (n,)),
        get("motion_goal", (n,)),
        get("motion_v0", (n,)),
        float(get("duration", ())),
        get("motion_extent", (n,)),
    )
    if not skill.motion.duration > 0.0:  # type: ignore[operator]
        raise SkillFileError("field 'duration' must be positive")
    skill.force.dmp.set_parameters(
        get("force_weights", (nb, 1)),
        get("force_y0", (1,)),
        get("force_goal", (1,)),
        get("force_v0", (1,)),
        skill.motion.duration,
        get("force_extent", (1,)),
    )
    skill.force.reference_level = float(get("force_reference", ()))
    skill.n_demos = int(data.get("n_demos", 1))
    hist = np.asarray(data.get("reproduction_history", np.zeros((0, 2))), dtype=float).reshape(
        -1, 2
    )
    skill.reproduction_history = [RefinementStep(int(a), float(b)) for a, b in hist]
    repro = {
        k[len("repro_") :]: np.asarray(v, dtype=float)
        for k, v in data.items()
        if k.startswith("repro_")
    }
    if repro:
        rcfg = AugmentationConfig(
            **{
                **asdict(config.reproduction),
                "seed": config.seed,
                "max_nodes": config.reproduction_nodes,
            }
        )
        nz = rcfg.n_features
        nodes = repro.get("bls_enhancement_bias", np.zeros(0)).shape[0]
        expected = {
            "bls_z_center": (nz,),
            "bls_z_scale": (nz,),
            "bls_enhancement_weights": (nz, nodes),
            "bls_enhancement_bias": (nodes,),
            "bls_weights": (nz + nodes, n),
        }
        for key, shape in expected.items():
            get("repro_" + key, shape)
        skill.reproduction = AugmentedForcing.from_state(repro, skill.motion.canonical, n, rcfg)
    if "style_weights" in data:
        w = np.asarray(data["style_weights"], dtype=float)
        if w.ndim != 3 or w.shape[1:] != (nb, n):
            raise SkillFileError(
                f"field 'style_weights' has shape {w.shape}, expected (r, {nb}, {n})"
            )
        r = w.shape[0]
        sm = StyleModel(skill.motion.basis, config.style)
        sm.component_weights = get("style_weights", (r, nb, n))
        sm.styles = get("style_styles", (skill.n_demos, r))
        sm.extras_map = get("style_extras", (r, 3 * n))
        skill.style_model = sm
    if config.rhythm.enabled:
        rb = config.rhythm.n_basis
        rhythm = {
            "weights": get("rhythm_weights", (rb, n)),
            "omega": get("rhythm_omega", ()),
            "centre": get("rhythm_centre", (n,)),
            "start_phase": get("rhythm_start_phase", ()),
            "start_y": get("rhythm_start_y", (n,)),
            "start_z": get("rhythm_start_z", (n,)),
        }
        if not float(rhythm["omega"]) > 0.0:
            raise SkillFileError("field 'rhythm_omega' must be positive")
        skill.rhythm = RhythmicDMP.from_state_arrays(rhythm, config.rhythm)
    skill._build_tables()
    return skill


def _ordinary_permissions(fd: int) -> None:
    """mkstemp creates 0600 files; give the written file the permissions of an ordinary one
    (0666 less the umask)."""
    umask = os.umask(0)
    os.umask(umask)
    os.fchmod(fd, 0o666 & ~umask)
