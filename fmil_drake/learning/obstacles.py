"""Spherical obstacles: distances, and the avoidance *target* trajectory (computed once).

The paper learns obstacle avoidance as a BLS compensation of the forcing term (Sec. 3.1, Fig. 4);
the compensation needs a target.  The target is the DMP rolled out once with a steering-angle
coupling term (Hoffmann et al. 2009) added to the transformation system::

    tau v' = alpha (beta (g - y) - v) + f(x) + p(y, v)
    p = gamma * sum_o w_o * (r_o x v) * phi_o * exp(-beta_s * phi_o)

with ``phi_o`` the angle between the velocity and the direction to obstacle ``o``, ``r_o`` the unit
axis ``(o - y) x v`` (so ``r_o x v`` is ``v`` turned by 90 degrees away from the obstacle; this
cross-product form avoids the wrong rotation of a popular tutorial), and ``w_o = exp(-d_o / l)`` a
decay with the distance ``d_o`` to the sphere surface.  Guards: ``v = 0`` gives no steering; a
head-on approach (``o - y`` parallel to ``v``) steers to a fixed side, with ``phi`` floored at
``phi_min`` so head-on is not an equilibrium.

For a pen on a board a ``plane_normal`` keeps the target in the board plane: obstacle centres are
projected into the plane through the current point, and the coupling acceleration is projected into
the plane.  Distances that matter are always the 3-D distances from the path to the sphere
surfaces. The coupling gain is doubled until the target clears ``d_min + margin`` (or a clear
error).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from .dmp import _foh_matrices

__all__ = [
    "Sphere",
    "as_spheres",
    "surface_distances",
    "min_surface_distance",
    "SteeringConfig",
    "steering_coupling",
    "AvoidanceTarget",
    "avoidance_target",
    "ObstacleAvoidanceError",
]


class ObstacleAvoidanceError(RuntimeError):
    """No avoiding trajectory could be produced (target or learned path misses the clearance)."""


@dataclass(frozen=True)
class Sphere:
    """A spherical obstacle: ``center`` (3,) in m and ``radius`` in m."""

    center: np.ndarray
    radius: float

    def __post_init__(self) -> None:
        c = np.asarray(self.center, dtype=float).reshape(-1)
        if c.shape != (3,) or not np.all(np.isfinite(c)):
            raise ValueError(f"sphere center must be 3 finite numbers, got {self.center!r}")
        if not (np.isfinite(self.radius) and self.radius > 0.0):
            raise ValueError(f"sphere radius must be positive, got {self.radius!r}")
        object.__setattr__(self, "center", c)
        object.__setattr__(self, "radius", float(self.radius))


def as_spheres(obstacles: Iterable[object] | None) -> list[Sphere]:
    """Accept :class:`Sphere`, mappings ``{"center": ..., "radius": ...}`` or ``(center, radius)``
    pairs."""
    out: list[Sphere] = []
    for ob in obstacles or []:
        if isinstance(ob, Sphere):
            out.append(ob)
        elif isinstance(ob, Mapping):
            out.append(Sphere(np.asarray(ob["center"], dtype=float), float(ob["radius"])))
        elif hasattr(ob, "center") and hasattr(ob, "radius"):
            out.append(Sphere(np.asarray(ob.center, dtype=float), float(ob.radius)))  # type: ignore[attr-defined]
        elif isinstance(ob, Sequence) and len(ob) == 2:
            out.append(Sphere(np.asarray(ob[0], dtype=float), float(ob[1])))
        else:
            raise ValueError(
                f"cannot read an obstacle from {ob!r}: give a center (3,) and a radius"
            )
    return out


def surface_distances(points: np.ndarray, spheres: Sequence[Sphere]) -> np.ndarray:
    """Signed distances (n, n_spheres) from points (n, 3) to each sphere surface (negative
    inside)."""
    points = np.asarray(points, dtype=float).reshape(-1, 3)
    if not spheres:
        return np.zeros((points.shape[0], 0))
    centers = np.stack([s.center for s in spheres])
    radii = np.array([s.radius for s in spheres])
    return np.linalg.norm(points[:, None, :] - centers[None, :, :], axis=2) - radii[None, :]


def min_surface_distance(points: np.ndarray, spheres: Sequence[Sphere]) -> float:
    """Smallest signed distance from any point to any sphere surface (+inf without spheres)."""
    d = surface_distances(points, spheres)
    return float(d.min()) if d.size else math.inf


@dataclass(frozen=True)
class SteeringConfig:
    """Coupling term used once to make the avoidance target (Hoffmann 2009 defaults)."""

    gamma: float = 1000.0  #: steering gain [1000]
    beta: float = 20.0 / math.pi  #: angular decay [20/pi]
    influence_m: float = 0.05  #: distance decay length of the coupling [0.05 m]
    phi_min: float = 1e-3  #: floor on the steering angle (head-on guard) [1e-3 rad]
    margin_m: float = 0.01  #: the target must clear d_min by this much [0.01 m]
    repulsion: float = 1.0  #: gain eta of the barrier repulsion (m^2) [1]; 0 disables it
    #: the barrier acts within this distance of d_min + margin/2 [0.05 m]
    repulsion_range_m: float = 0.05
    max_gain_doublings: int = 8  #: gamma is doubled at most this many times [8]
    n_steps: int = 3000  #: steps of the target rollout [3000]


def steering_coupling(
    y: np.ndarray,
    v: np.ndarray,
    spheres: Sequence[Sphere],
    config: SteeringConfig,
    gamma: float | None = None,
    plane_normal: np.ndarray | None = None,
    barrier_m: float | None = None,
) -> np.ndarray:
    """Coupling ``p(y, v)`` (3,): Hoffmann's steering angle, plus (with ``barrier_m``) a barrier.

    The barrier pushes along the outward sphere normal with magnitude
    ``eta * (1 / (d - d_b) - 1 / d_r)`` for surface distances ``d_b < d < d_b + d_r`` (``d_b`` =
    ``barrier_m``, ``d_r`` = ``repulsion_range_m``); it is what holds the target off an obstacle
    that the learned forcing term drives straight into, where the steering angle alone gives up
    (the obstacle comes alongside, ``phi -> 90 deg``, and the steering decays as ``exp(-beta
    phi)``). Both terms scale with ``gamma / config.gamma``.
    """
    gain = config.gamma if gamma is None else gamma
    scale = gain / config.gamma
    p = np.zeros(3)
    speed = float(np.linalg.norm(v))
    if speed < 1e-12:
        return p
    for sph in spheres:
        o = sph.center
        if plane_normal is not None:
            o = o - plane_normal * float(np.dot(o - y, plane_normal))
        a = o - y
        na = float(np.linalg.norm(a))
        if na < 1e-12:
            continue
        cos_phi = float(np.dot(a, v)) / (na * speed)
        phi = math.acos(max(-1.0, min(1.0, cos_phi)))
        r = np.cross(a, v)
        nr = float(np.linalg.norm(r))
        if nr < 1e-9 * na * speed:  # head-on: steer to a fixed side
            if plane_normal is not None:
                r = plane_normal.copy()
            else:
                r = np.cross(v, np.eye(3)[int(np.argmin(np.abs(v)))])
            nr = float(np.linalg.norm(r))
        direction = np.cross(r / nr, v)
        dist = float(np.linalg.norm(y - sph.center)) - sph.radius
        weight = math.exp(-max(dist, 0.0) / config.influence_m)
        phi_e = max(phi, config.phi_min)
        p += gain * weight * phi_e * math.exp(-config.beta * phi_e) * direction
        if (
            barrier_m is not None
            and config.repulsion > 0.0
            and dist < barrier_m + config.repulsion_range_m
        ):
            outward = y - sph.center
            if plane_normal is not None:
                outward = outward - plane_normal * float(np.dot(outward, plane_normal))
            no = float(np.linalg.norm(outward))
            if no > 1e-12:
                gap = max(dist - barrier_m, 1e-3 * config.repulsion_range_m)
                push = config.repulsion * (1.0 / gap - 1.0 / config.repulsion_range_m)
                p += scale * push * outward / no
    if plane_normal is not None:
        p -= plane_normal * float(np.dot(p, plane_normal))
    return p


@dataclass(frozen=True)
class AvoidanceTarget:
    """The avoiding target: normalized times ``x`` (n,), path ``y`` (n, 3), coupling ``p`` (n,
    3)."""

    x: np.ndarray
    y: np.ndarray
    coupling: np.ndarray
    gamma: float
    min_distance: float


def _coupled_rollout(
    x: np.ndarray,
    forcing: np.ndarray,
    y0: np.ndarray,
    yd0: np.ndarray,
    goal: np.ndarray,
    tau: float,
    alpha: float,
    beta: float,
    spheres: Sequence[Sphere],
    config: SteeringConfig,
    gamma: float,
    plane_normal: np.ndarray | None,
    barrier_m: float,
) -> tuple[np.ndarray, np.ndarray]:
    n = x.shape[0]
    h = tau * (x[1] - x[0])
    ph, g0, g1 = _foh_matrices(tau, alpha, beta, h)
    u = forcing + alpha * beta * goal[None, :]
    y = np.empty((n, 3))
    p = np.zeros((n, 3))
    y[0] = y0
    yk, vk = np.array(y0, dtype=float), tau * np.asarray(yd0, dtype=float)
    for k in range(n - 1):
        p[k] = steering_coupling(yk, vk, spheres, config, gamma, plane_normal, barrier_m)
        uk, uk1 = u[k] + p[k], u[k + 1] + p[k]  # coupling held over the step
        yk, vk = (
            ph[0, 0] * yk + ph[0, 1] * vk + g0[0] * uk + g1[0] * uk1,
            ph[1, 0] * yk + ph[1, 1] * vk + g0[1] * uk + g1[1] * uk1,
        )
        y[k + 1] = yk
    p[-1] = steering_coupling(yk, vk, spheres, config, gamma, plane_normal, barrier_m)
    return y, p


def avoidance_target(
    forcing_fn,
    y0: np.ndarray,
    yd0: np.ndarray,
    goal: np.ndarray,
    tau: float,
    alpha: float,
    beta: float,
    spheres: Sequence[Sphere],
    d_min: float,
    config: SteeringConfig | None = None,
    plane_normal: np.ndarray | None = None,
) -> AvoidanceTarget:
    """Roll the DMP out once with the steering coupling; double ``gamma`` until the path clears
    ``d_min + margin`` from every sphere surface.  ``forcing_fn(x)`` gives the forcing (n, 3).

    Raises :class:`ObstacleAvoidanceError` when no gain does it (e.g. the goal is inside an
    obstacle).
    """
    cfg = config or SteeringConfig()
    x = np.linspace(0.0, 1.0, cfg.n_steps + 1)
    forcing = np.asarray(forcing_fn(x), dtype=float)
    y0, yd0, goal = (np.asarray(a, dtype=float).reshape(3) for a in (y0, yd0, goal))
    required = d_min + cfg.margin_m
    for sph in spheres:
        for point, name in ((y0, "start"), (goal, "goal")):
            if np.linalg.norm(point - sph.center) - sph.radius < d_min:
                raise ObstacleAvoidanceError(
                    f"the {name} {point.tolist()} is closer than d_min={d_min} m to the obstacle "
                    f"at "
                    f"{sph.center.tolist()} (radius {sph.radius} m)"
                )
    gamma = cfg.gamma
    best: AvoidanceTarget | None = None
    for _ in range(cfg.max_gain_doublings + 1):
        y, p = _coupled_rollout(
            x,
            forcing,
            y0,
            yd0,
            goal,
            tau,
            alpha,
            beta,
            spheres,
            cfg,
            gamma,
            plane_normal,
            d_min + 0.5 * cfg.margin_m,
        )
        dist = min_surface_distance(y, spheres)
        candidate = AvoidanceTarget(x, y, p, gamma, dist)
        if best is None or dist > best.min_distance:
            best = candidate
        if dist >= required and np.all(np.isfinite(y)):
            return candidate
        gamma *= 2.0
    assert best is not None
    raise ObstacleAvoidanceError(
        f"the steering coupling could not keep {required:.3f} m from the obstacles "
        f"(best {best.min_distance:.4f} m with gamma={best.gamma:g})"
    )
