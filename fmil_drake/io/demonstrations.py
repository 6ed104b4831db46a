"""Recorded demonstrations: the data, and its versioned ``.npz`` file format.

A demonstration is what the simulated robot really measured while the teacher drew: no force
sensor, so the force is the momentum observer's estimate (raw and Kalman-filtered).  The
simulator's true contact force is kept apart, for evaluation only.

File format (``FORMAT_VERSION`` 1), one ``.npz`` holding, for T samples at the plant period:

| field | shape | meaning |
| --- | --- | --- |
| ``format_version`` | () | 1 |
| ``shape`` | () str | LASA shape name (or a free label) |
| ``recording`` | () int | index of the human recording |
| ``t`` | (T,) | time (s), strictly increasing |
| ``q``, ``v`` | (T, 6) | joint positions (rad), velocities (rad/s) |
| ``tau_applied`` | (T, 6) | torque the plant applied (N m) |
| ``tip_position`` | (T, 3) | pen tip position from forward kinematics (m, world) |
| ``tip_axis`` | (T, 3) | pen axis (unit, world) |
| ``tau_ext_estimate`` | (T, 6) | observer's external joint torque (N m) |
| ``force_estimate`` | (T, 3) | observer tip force, before the Kalman filter (N, on the pen) |
| ``force_filtered`` | (T, 3) | Kalman-filtered tip force (N, on the pen) |
| ``pressing_force`` | (T,) | filtered force along the board normal (N, > 0 pressing) |
| ``force_command`` | (T,) | the teacher's intended pressing force (N) |
| ``true_force`` | (T, 3) | ground truth: contact force on the pen (N) |
| ``true_pressing_force`` | (T,) | ground truth along the board normal (N) |
| ``in_contact`` | (T,) bool | ground truth: pen touching the board |
| ``board_center``, ``board_normal`` | (3,) | the board of the recording |
"""

from __future__ import annotations

import os
import tempfile
from dataclasses import dataclass, fields
from pathlib import Path

import numpy as np

from ..errors import InputError

FORMAT_VERSION = 1
MIN_SAMPLES = 50

_PER_SAMPLE = {
    "q": 6,
    "v": 6,
    "tau_applied": 6,
    "tip_position": 3,
    "tip_axis": 3,
    "tau_ext_estimate": 6,
    "force_estimate": 3,
    "force_filtered": 3,
    "pressing_force": None,
    "force_command": None,
    "true_force": 3,
    "true_pressing_force": None,
    "in_contact": None,
}


@dataclass
class Demonstration:
    """One recorded demonstration: the fields of the module docstring's table, checked on
    construction.  A skill learns from its tip path and estimated pressing force
    (:class:`~fmil_drake.learning.ForceMotionDemonstration`), never its ground truth."""

    shape: str
    recording: int
    t: np.ndarray
    q: np.ndarray
    v: np.ndarray
    tau_applied: np.ndarray
    tip_position: np.ndarray
    tip_axis: np.ndarray
    tau_ext_estimate: np.ndarray
    force_estimate: np.ndarray
    force_filtered: np.ndarray
    pressing_force: np.ndarray
    force_command: np.ndarray
    true_force: np.ndarray
    true_pressing_force: np.ndarray
    in_contact: np.ndarray
    board_center: np.ndarray
    board_normal: np.ndarray

    def __post_init__(self) -> None:
        validate(self)

    @property
    def duration(self) -> float:
        return float(self.t[-1] - self.t[0])


def validate(d: Demonstration, source: str = "demonstration") -> None:
    """Raise :class:`InputError` naming the field for non-numeric data, NaN, wrong shapes, bad
    time, too short."""
    for name in ("t", "board_center", "board_normal", *_PER_SAMPLE):
        a = np.asarray(getattr(d, name))
        if a.dtype.kind not in "biuf":
            raise InputError(f"{source}: field {name!r} must hold numbers, got {a.dtype} data")
    t = np.asarray(d.t)
    if t.ndim != 1:
        raise InputError(f"{source}: field 't' must be 1-D, got shape {t.shape}")
    if len(t) < MIN_SAMPLES:
        raise InputError(f"{source}: too few samples ({len(t)}; at least {MIN_SAMPLES})")
    if not np.all(np.isfinite(t)):
        raise InputError(f"{source}: field 't' contains NaN or infinity")
    if not np.all(np.diff(t) > 0):
        i = int(np.argmax(~(np.diff(t) > 0)))
        raise InputError(f"{source}: field 't' is not strictly increasing (at sample {i + 1})")
    T = len(t)
    for name, width in _PER_SAMPLE.items():
        a = np.asarray(getattr(d, name))
        expected = (T,) if width is None else (T, width)
        if a.shape != expected:
            raise InputError(f"{source}: field {name!r} has shape {a.shape}, expected {expected}")
        if a.dtype != bool and not np.all(np.isfinite(a)):
            raise InputError(f"{source}: field {name!r} contains NaN or infinity")
    for name in ("board_center", "board_normal"):
        a = np.asarray(getattr(d, name))
        if a.shape != (3,) or not np.all(np.isfinite(a)):
            raise InputError(f"{source}: field {name!r} must be 3 finite numbers")


def save_demonstration(d: Demonstration, path: str | Path) -> Path:
    """Write ``d`` to ``path`` (.npz) atomically (temporary file, then rename)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    arrays = {f.name: np.asarray(getattr(d, f.name)) for f in fields(d)}
    fd, tmp = tempfile.mkstemp(dir=path.parent, suffix=".npz.tmp")
    try:
        _ordinary_permissions(fd)
        with os.fdopen(fd, "wb") as fh:
            np.savez_compressed(fh, format_version=np.int64(FORMAT_VERSION), **arrays)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


#: How a zip archive (an ``.npz``) starts: a local file header, or the end record of an empty one.
_ZIP_MAGIC = (b"PK\x03\x04", b"PK\x05\x06")


def load_demonstration(path: str | Path) -> Demonstration:
    """Read and validate a demonstration file written by :func:`save_demonstration`.

    Accepted: an ``.npz`` archive of NumPy arrays (no pickled objects) with every field of the
    format above and ``format_version`` 1.  Any problem is an :class:`InputError` whose message
    starts with ``path``: a missing or unreadable file, a file that is not an ``.npz`` (zip)
    archive, a damaged archive, a missing or malformed field, or contents that fail
    :func:`validate`.
    """
    path = Path(path)
    try:
        with open(path, "rb") as fh:
            magic = fh.read(4)
    except FileNotFoundError:
        raise InputError(f"{path}: demonstration file not found") from None
    except IsADirectoryError:
        raise InputError(f"{path}: is a folder, not a demonstration file") from None
    except OSError as e:
        raise InputError(f"{path}: cannot read demonstration file ({e.strerror})") from None
    if magic not in _ZIP_MAGIC:
        raise InputError(
            f"{path}: not an .npz file (a demonstration is written by `fmil-drake demonstrate`)"
        )
    try:
        with np.load(path, allow_pickle=False) as z:
            data = {k: z[k] for k in z.files}
    except Exception as e:  # zipfile / zlib / .npy format errors, pickled object arrays
        raise InputError(f"{path}: not a readable .npz demonstration file ({e})") from None
    for name, value in data.items():
        if not isinstance(value, np.ndarray):  # a zip member that is not a .npy array
            raise InputError(f"{path}: field {name!r} is not a NumPy array")
    version = data.pop("format_version", None)
    if version is None:
        raise InputError(f"{path}: not a demonstration file (no format_version field)")
    if version.shape != () or version.dtype.kind not in "iu" or int(version) != FORMAT_VERSION:
        raise InputError(
            f"{path}: unsupported demonstration format version {version.tolist()!r} "
            f"(this fmil-drake reads version {FORMAT_VERSION})"
        )
    names = [f.name for f in fields(Demonstration)]
    missing = [n for n in names if n not in data]
    if missing:
        raise InputError(f"{path}: missing field {missing[0]!r}")
    if data["shape"].shape != () or data["shape"].dtype.kind != "U":
        raise InputError(f"{path}: field 'shape' must be one string")
    if data["recording"].shape != () or data["recording"].dtype.kind not in "iu":
        raise InputError(f"{path}: field 'recording' must be one integer")
    data["shape"] = str(data["shape"])
    data["recording"] = int(data["recording"])
    try:
        return Demonstration(**{n: data[n] for n in names})
    except InputError as e:
        raise InputError(str(e).replace("demonstration:", f"{path}:", 1)) from None


def _ordinary_permissions(fd: int) -> None:
    """mkstemp creates 0600 files; give the written file the permissions of an ordinary one
    (0666 less the umask)."""
    umask = os.umask(0)
    os.umask(umask)
    os.fchmod(fd, 0o666 & ~umask)
