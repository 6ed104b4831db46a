"""Pure geometry of the scenario's shapes (numpy and scipy, no Drake): rotations from
roll-pitch-yaw, the sphere covers that the refinement plans around, and the enveloping spheres.

All in the robot base frame, SI units (m), angles in degrees where the name says so.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = [
    "COVER_SPLITS",
    "onto_plane",
    "box_envelope_radius",
    "box_sphere_cover",
    "cylinder_envelope_radius",
    "cylinder_sphere_cover",
    "rotation_from_rpy_deg",
]

#: A box's or cylinder's sphere cover has at most this many spheres along each side.
COVER_SPLITS = 8

Spheres = list[tuple[np.ndarray, float]]


def rotation_from_rpy_deg(rpy_deg) -> np.ndarray:
    """The (3, 3) rotation of roll-pitch-yaw angles (deg) about the fixed x, y, z axes
    (``Rz(yaw) Ry(pitch) Rx(roll)``, as Drake's ``RollPitchYaw``)."""
    from scipy.spatial.transform import Rotation

    return Rotation.from_euler("xyz", np.radians(rpy_deg)).as_matrix()


def box_sphere_cover(center, size, rpy_deg, splits: int = COVER_SPLITS) -> Spheres:
    """Spheres (centre, radius) that together hold a box (centre, edge lengths, roll-pitch-yaw
    in deg): a grid of cells, each in its circumscribed sphere.  Cells are about the box's
    smallest edge, but at most ``splits`` per edge (a long thin box is not one huge sphere,
    nor hundreds of small ones)."""
    size = np.asarray(size, float)
    cell = max(float(size.min()), float(size.max()) / splits)
    n = np.maximum(1, np.ceil(size / cell - 1e-9)).astype(int)
    step = size / n
    R = rotation_from_rpy_deg(rpy_deg)
    grid = np.stack(
        np.meshgrid(
            *[(np.arange(k) + 0.5) * h - 0.5 * e for k, h, e in zip(n, step, size)], indexing="ij"
        ),
        -1,
    )
    centres = np.asarray(center, float) + grid.reshape(-1, 3) @ R.T
    r = 0.5 * float(np.linalg.norm(step))
    return [(c, r) for c in centres]


def cylinder_sphere_cover(
    center, radius: float, length: float, axis, splits: int = COVER_SPLITS
) -> Spheres:
    """Spheres (centre, radius) that together hold a cylinder (centre, radius, length, axis
    direction): equal spheres along the axis, about one per diameter, at most ``splits``."""
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    n = int(min(splits, max(1, np.ceil(length / max(2.0 * radius, 1e-9)))))
    step = length / n
    r = float(np.hypot(radius, 0.5 * step))
    return [
        (np.asarray(center, float) + ((k + 0.5) * step - 0.5 * length) * axis, r) for k in range(n)
    ]


def box_envelope_radius(size) -> float:
    """Radius of the smallest sphere about a box's centre that holds it (edge lengths, m)."""
    return 0.5 * math.sqrt(sum(x * x for x in size))


def cylinder_envelope_radius(radius: float, length: float) -> float:
    """Radius of the smallest sphere about a cylinder's centre that holds it."""
    return math.hypot(radius, 0.5 * length)


def onto_plane(points, centre, normal) -> np.ndarray:
    """``points`` (..., 3) projected along the unit ``normal`` onto the plane through
    ``centre``: where the planned path lies on the assumed surface."""
    return points - ((points - centre) @ normal)[..., None] * normal
