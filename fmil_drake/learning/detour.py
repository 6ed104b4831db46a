"""Obstacle avoidance learned by BLS enhancement nodes (paper Sec. 3.1, Eq. 18-25, Fig. 4).

The paper refines a skill by a compensation of its forcing term, ``f_new = f + Delta C`` (Eq. 23),
fitted to the compensation a desired new trajectory ``x_new`` needs (Eq. 25)::

    Delta C_D = tau^2 (x_new'' - x'') + alpha tau (x_new' - x') + alpha beta (x_new - x)

and adds enhancement nodes one at a time until the reproduced motion clears the obstacles
(Fig. 4d).  Here the fit is of the motion that the compensation produces, ``x_new - x``
(the DMP is linear, so ``Delta C_D`` and ``x_new - x`` are one linear map apart; fitting the
motion leaves no tail after a detour: docs/DESIGN.md).  This module supplies the three parts:

1. **The desired new trajectory** (:func:`detour_target`): the unrefined path, pushed where it
   is too close, away from the obstacle (in the work plane for a drawing), by the clearance
   deficit, the pushes smoothed along the path, repeated until the path clears
   ``required + target_margin_m``.  Far from the obstacles the path is unchanged: the detour
   is local.  What "too close" means is a :class:`ClearanceModel`: :class:`PointClearance`
   (the tool tip as a point, spheres) here; the whole arm's (link sphere sets along the
   joint path) in :mod:`fmil_drake.world.arm_clearance`.
2. **Local features** (:class:`LocalFeatures`): the "retained subset of the Gaussian basis"
   the enhancement nodes are computed from, here Gaussians in normalized time over the
   detour's windows only ("the additional compensation targets mid-segment of the
   trajectory").
3. **Nodes only**: the compensation is ``s(x) H(x) Omega`` with *no* direct feature term
   (``Omega_new = [Omega, Omega_U]`` keeps the original weights; only the enhancement
   weights are new), and every node is anchored (``H_j = 0`` where all features are 0), so
   with 0 nodes the skill is the unrefined one and each node added (Greville, Eq. 17)
   changes the motion only near the obstacles.  :func:`refine_with_nodes` records the
   clearance after 0, 1, 2, ... nodes (the product's Fig. 4d).

:func:`avoid_obstacles` puts them together for a skill's generated motion
(:meth:`~fmil_drake.learning.skill.ForceMotionSkill.generate` with obstacles).

numpy and scipy only.
"""

from __future__ import annotations

import functools
import inspect
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from typing import Protocol

import numpy as np
from scipy import fft as sp_fft
from scipy.ndimage import maximum_filter1d

from .augmented import AugmentationConfig, AugmentedForcing, RefinementStep
from .dmp import linear_rollout, rest_position_rollout, rest_response_coefficients
from .obstacles import (
    ObstacleAvoidanceError,
    Sphere,
    SteeringConfig,
    avoidance_target,
    surface_distances,
)
from .phase import CanonicalSystem

__all__ = [
    "DetourConfig",
    "ClearanceModel",
    "PointClearance",
    "Worst",
    "detour_target",
    "LocalFeatures",
    "detour_windows",
    "refine_with_nodes",
    "NodeRefinement",
    "Rollout",
    "Detour",
    "avoid_obstacles",
]


@dataclass(frozen=True)
class DetourConfig:
    """How the avoiding target is made and learned (defaults in brackets)."""

    #: the target clears ``required`` by this much more, so that the nodes' approximation of
    #: it still clears ``required`` [0.003 m]
    target_margin_m: float = 0.003
    #: the pushes are smoothed along the path over about this arc length [0.02 m]
    smoothing_m: float = 0.02
    #: pushes are capped at this many times the deficit (a clearance that barely changes with
    #: the tip's position falls back to the escape direction) [3]
    max_push_gain: float = 3.0
    #: when the nodes cannot reach the clearance, the target margin is doubled and the nodes
    #: learn again, at most this many times [3]
    margin_doublings: int = 3
    #: each push makes up this fraction of the (spread) deficit: below 1 the pushes approach
    #: the clearance from inside instead of overshooting where the spread lifts neighbours [0.7]
    step_fraction: float = 0.7
    #: finite-difference step of the clearance's gradient with respect to the tip [1e-4 m]
    gradient_step_m: float = 1e-4
    #: target iterations (push, smooth, measure) at most [60]
    max_iterations: int = 60
    #: the path is measured every this many samples of the generated trajectory [20]
    check_stride: int = 20
    #: feature Gaussians per unit of normalized time [40]; their width in spacings [1.5]
    feature_density: float = 40.0
    feature_width: float = 1.5
    #: ... and at least this many in each window (short or fast drawings: short windows) [24]
    min_features_per_window: int = 24
    #: the windows extend this far (normalized time) beyond where the target moves the path
    window_padding: float = 0.01
    #: the target moves the path "here" where it moves it by more than this [1e-4 m]
    window_threshold_m: float = 1e-4
    #: nodes are added until the path clears *and* moves by at most this on average where the
    #: target leaves it in place (the detour stays local) [0.001 m]
    shape_tolerance_m: float = 0.001
    #: stop adding nodes when this many in a row have not raised the best clearance by
    #: ``patience_gain_m`` (the fit has stalled: more nodes of the same target will not clear)
    patience_nodes: int = 15
    patience_gain_m: float = 5e-4
    #: target of the nodes: "detour" (Eq. 25 from the pushed path, whole arm) or "steering"
    #: (the tip's steering-angle coupling of obstacles.py; an alternative, tip only)
    target: str = "detour"

    def __post_init__(self) -> None:
        if self.target not in ("detour", "steering"):
            raise ValueError(
                f"DetourConfig.target must be 'detour' or 'steering', got {self.target!r}"
            )


@dataclass(frozen=True)
class Worst:
    """Where a path comes closest: distance (m), sample index, what and which obstacle."""

    distance: float
    index: int
    body: str
    obstacle: int


class ClearanceModel(Protocol):
    """The clearance of a tool-tip path from the obstacles, sample by sample."""

    def clearance(
        self, path: np.ndarray, warm_rows: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """``d`` (T,): smallest distance (m) of anything the model covers to any obstacle at
        each sample of the tip path (T, 3); ``u`` (T, 3): the unit direction in which moving
        the tip increases it most (away from that obstacle).  ``warm_rows``: ``path`` is
        these rows of the last full path, moved slightly (a model may reuse its work)."""
        ...

    def worst(self, path: np.ndarray) -> Worst:
        """The closest approach along the path, named."""
        ...


class PointClearance:
    """The tool tip as a point against spherical obstacles (envelopes)."""

    def __init__(self, spheres: Sequence[Sphere]) -> None:
        self.spheres = list(spheres)
        self._c = np.stack([s.center for s in self.spheres]) if self.spheres else np.zeros((0, 3))

    def _all(self, path: np.ndarray) -> np.ndarray:
        return surface_distances(path, self.spheres)

    def clearance(self, path: np.ndarray, warm_rows=None) -> tuple[np.ndarray, np.ndarray]:
        path = np.asarray(path, float).reshape(-1, 3)
        d = self._all(path)
        if d.shape[1] == 0:
            return np.full(len(path), np.inf), np.zeros((len(path), 3))
        j = np.argmin(d, axis=1)
        u = path - self._c[j]
        u /= np.maximum(np.linalg.norm(u, axis=1, keepdims=True), 1e-12)
        return d[np.arange(len(path)), j], u

    def clearance_gradient(self, path: np.ndarray, below: float | None = None):
        """``clearance`` and its gradient with respect to the point: the escape direction
        (everywhere: it costs nothing more; ``below`` as in the whole arm's model)."""
        d, u = self.clearance(path)
        return d, u, u.copy()

    def worst(self, path: np.ndarray) -> Worst:
        d = self._all(np.asarray(path, float).reshape(-1, 3))
        k, j = np.unravel_index(int(np.argmin(d)), d.shape)
        return Worst(float(d[k, j]), int(k), "tool tip", int(j))


def _kernels():
    """The compiled loops (imported on first use: numba's import costs a few tenths of a
    second, which a generation without obstacles need not pay)."""
    from . import _kernels

    return _kernels


def _plane_axes(plane_normal: np.ndarray | None) -> np.ndarray:
    """Two unit axes spanning the plane of ``plane_normal`` (all three without one)."""
    if plane_normal is None:
        return np.eye(3)
    n = np.asarray(plane_normal, float) / np.linalg.norm(plane_normal)
    a = np.eye(3)[int(np.argmin(np.abs(n)))]
    e1 = np.cross(n, a)
    e1 /= np.linalg.norm(e1)
    return np.stack([e1, np.cross(n, e1)])


def _smooth(a: np.ndarray, sigma: float) -> np.ndarray:
    """``gaussian_filter1d(a, sigma, axis=0, mode="nearest")`` (the same kernel, truncated at
    4 sigma) by FFT: the wide kernels of the pushes' spread cost O(n log n), not O(n r);
    the sums differ from the direct ones by round-off (1e-16 relative).  The arithmetic of
    ``fftconvolve(padded, kernel, mode="valid")``, the kernel's spectrum kept between calls."""
    r = int(4.0 * sigma + 0.5)
    a2 = a.reshape(len(a), -1)
    padded = np.concatenate([np.repeat(a2[:1], r, axis=0), a2, np.repeat(a2[-1:], r, axis=0)])
    n1, n2 = len(padded), 2 * r + 1
    # circular convolution: the outputs kept (n2 - 1 .. n1) do not wrap once nfft >= n1
    nfft = sp_fft.next_fast_len(n1, True)
    spectrum = sp_fft.rfftn(padded, [nfft], axes=[0]) * _kernel_spectrum(float(sigma), nfft)
    out = sp_fft.irfftn(spectrum, [nfft], axes=[0])[n2 - 1 : n1]
    return out.reshape(a.shape)


@functools.lru_cache(maxsize=16)
def _kernel_spectrum(sigma: float, nfft: int) -> np.ndarray:
    """The spectrum of :func:`_smooth`'s Gaussian kernel, ``nfft`` points (read-only)."""
    r = int(4.0 * sigma + 0.5)
    k = np.exp(-0.5 * (np.arange(-r, r + 1) / sigma) ** 2)
    k /= k.sum()
    out = sp_fft.rfftn(k[:, None], [nfft], axes=[0])
    out.setflags(write=False)
    return out


def detour_target(
    path: np.ndarray,
    model: ClearanceModel,
    required: float,
    plane_normal: np.ndarray | None = None,
    config: DetourConfig | None = None,
) -> np.ndarray:
    """The desired new path ``x_new`` (T, 3): ``path`` pushed clear of the obstacles.

    Each iteration measures the clearance of every sample, pushes the samples closer than
    ``required + target_margin_m`` along the clearance's gradient with respect to the tip (in
    the plane of ``plane_normal``) by the step that makes up the deficit (Gauss-Newton),
    spreads the pushes along the path over ``smoothing_m`` (the largest push within the
    spread is kept, so short violations are not averaged away) and repeats.  A path that
    ends clear of ``required`` but short of the target's margin is returned as it is; one
    that is not clear of ``required`` after ``max_iterations`` raises
    :class:`ObstacleAvoidanceError` (e.g. an obstacle on each side of a gap narrower than the
    clearance), with the worst sample's ``index``.
    """
    cfg = config or DetourConfig()
    y = np.array(path, dtype=float).reshape(-1, 3)
    need = required + cfg.target_margin_m
    seg = np.linalg.norm(np.diff(y, axis=0), axis=1)
    per_sample = max(float(seg.mean()) if seg.size else 0.0, 1e-9)
    sigma = max(cfg.smoothing_m / per_sample, 1.0)
    if plane_normal is not None:
        plane_normal = np.asarray(plane_normal, float) / np.linalg.norm(plane_normal)
    axes = _plane_axes(plane_normal)
    normal_or_zero = np.zeros(3) if plane_normal is None else np.ascontiguousarray(plane_normal)
    if cfg.max_iterations < 1:
        return y
    # how far (samples) the spread of a push reaches: the filters' radii (truncate 4)
    reach = max(int(2 * sigma) // 2 + int(4.0 * sigma + 0.5), int(4.0 * 2.0 * sigma + 0.5)) + 1
    analytic = getattr(model, "clearance_gradient", None)
    # Only the samples short of ``need`` are pushed: a model that can skip the gradient
    # elsewhere is told so (``below``; the pushes are the same).
    partial = analytic is not None and "below" in inspect.signature(analytic).parameters
    for _ in range(cfg.max_iterations):
        if analytic is not None:
            d, u, grad = analytic(y, below=need) if partial else analytic(y)
        else:
            d, u = model.clearance(y)
        deficit = np.clip(need - d, 0.0, None)
        if not np.any(deficit > 1e-6):
            return y
        # Gauss-Newton on each sample's clearance: its gradient with respect to the tip's
        # position, in the plane (for the arm's links the tip's motion that clears them is not
        # their own escape direction): the model's own (analytic) or finite differences.
        if analytic is None:
            rows = np.flatnonzero(
                maximum_filter1d(
                    (deficit > 0).astype(np.int8), size=int(8 * sigma) + 1, mode="nearest"
                )
                > 0
            )
            grad = np.zeros_like(y)
            for e in axes:
                moved = model.clearance(y[rows] + cfg.gradient_step_m * e, warm_rows=rows)[0]
                grad[rows] += np.outer((moved - d[rows]) / cfg.gradient_step_m, e)
        # the pushes (0 where the clearance is met), one loop (:mod:`._kernels`)
        step, _, size, first, last = _kernels().push_steps(
            np.ascontiguousarray(d, dtype=float),
            np.ascontiguousarray(u, dtype=float),
            np.ascontiguousarray(grad, dtype=float),
            float(need),
            normal_or_zero,
            plane_normal is not None,
            float(cfg.max_push_gain),
        )
        # The pushes are 0 farther than the filters reach from the samples short of the need:
        # filtered over that span only (with the zeros around it: the same sums).
        lo, hi = max(0, first - reach), min(len(y), last + reach + 1)
        mag = maximum_filter1d(size[lo:hi], size=int(2 * sigma) + 1, mode="nearest")
        mag = cfg.step_fraction * _smooth(mag, sigma)
        direction = _smooth(step[lo:hi], 2.0 * sigma)
        _kernels().apply_pushes(y, lo, np.ascontiguousarray(direction), mag)
    w = model.worst(y)
    if w.distance >= required:  # clear of what is required, short only of the target's margin
        return y
    err = ObstacleAvoidanceError(
        f"no detour of the path keeps {need:.3f} m from the obstacles: after "
        f"{cfg.max_iterations} pushes the {w.body} still comes {w.distance:.4f} m from "
        f"obstacles[{w.obstacle}] (sample {w.index})"
    )
    err.distance, err.body, err.obstacle = w.distance, w.body, w.obstacle  # type: ignore[attr-defined]
    err.index = w.index  # type: ignore[attr-defined]  (the caller names its time)
    err.required = need  # type: ignore[attr-defined]  (with the target's margin)
    raise err


def detour_windows(x: np.ndarray, moved: np.ndarray, padding: float) -> list[tuple[float, float]]:
    """Intervals of normalized time where ``moved`` (bool, per sample of ``x``) holds, padded
    and merged."""
    out: list[tuple[float, float]] = []
    idx = np.flatnonzero(moved)
    if not idx.size:
        return out
    breaks = np.flatnonzero(np.diff(idx) > 1)
    starts = np.concatenate([[idx[0]], idx[breaks + 1]])
    ends = np.concatenate([idx[breaks], [idx[-1]]])
    for a, b in zip(starts, ends):
        lo, hi = max(0.0, x[a] - padding), min(1.0, x[b] + padding)
        if out and lo <= out[-1][1]:
            out[-1] = (out[-1][0], hi)
        else:
            out.append((lo, hi))
    return out


class LocalFeatures:
    """Gaussians in normalized time over ``windows`` only (not normalized: 0 far from them).

    ``density`` centres per unit of normalized time, each of standard deviation ``width``
    spacings."""

    def __init__(
        self,
        windows: Sequence[tuple[float, float]],
        density: float,
        width: float,
        min_per_window: int = 2,
    ) -> None:
        if not windows:
            raise ValueError("LocalFeatures needs at least one window")
        # The shortest window sets the spacing (at least min_per_window centres in each).
        shortest = min(hi - lo for lo, hi in windows)
        density = max(float(density), (min_per_window - 1) / max(shortest, 1e-9))
        centres = [
            np.linspace(lo, hi, max(2, int(np.ceil((hi - lo) * density)) + 1))
            for lo, hi in windows
        ]
        self.centres = np.concatenate(centres)
        self.sigma = width / float(density)
        self.windows = [tuple(map(float, w)) for w in windows]

    @property
    def n_features(self) -> int:
        return int(self.centres.shape[0])

    #: beyond this many standard deviations from every centre a feature counts as 0
    CUTOFF = 6.0

    #: :meth:`dense` on a uniform grid: one exponential per this many samples and feature
    BLOCK = 32

    def dense(self, x: np.ndarray) -> np.ndarray:
        """The features (M, K) at ``x`` (M,).  On a uniform grid (the rollout's samples)
        most exponentials are products of a few (:func:`._kernels.gaussians`: relative
        differences ~1e-14 from ``exp`` itself)."""
        x = np.ascontiguousarray(x, dtype=float).reshape(-1)
        return _kernels().gaussians(
            x,
            np.ascontiguousarray(self.centres),
            float(self.sigma),
            _spacing(x),
            self.BLOCK,
            1e-15,
        )

    def support(self, x: np.ndarray) -> np.ndarray:
        """Where any feature is above exp(-CUTOFF^2 / 2) (bool per sample of ``x``)."""
        x = np.asarray(x, dtype=float).reshape(-1)
        near = np.zeros(x.shape[0], bool)
        for lo, hi in self.windows:
            near |= (x >= lo - self.CUTOFF * self.sigma) & (x <= hi + self.CUTOFF * self.sigma)
        return near


def _spacing(x: np.ndarray) -> float:
    """The spacing of the longest uniform run of ``x`` (increasing; 0 when there is none):
    :meth:`LocalFeatures.dense`'s grid (the support's rows, in one run or a few)."""
    if x.shape[0] < 3:
        return 0.0
    d = np.diff(x)
    low = float(d.min())
    if not low > 0.0:
        return 0.0
    ends = np.concatenate([[-1], np.flatnonzero(d > 1.5 * low), [len(d)]])
    k = int(np.argmax(np.diff(ends)))
    a, b = int(ends[k]) + 1, int(ends[k + 1])  # samples a..b: one run
    return float((x[b] - x[a]) / (b - a)) if b > a else 0.0


@dataclass
class NodeRefinement:
    """Result of :func:`refine_with_nodes`."""

    history: list[RefinementStep]  #: clearance (m) after 0, 1, 2, ... nodes (Fig. 4d)
    met: bool
    nodes: int  #: nodes of the returned compensation (best or first clear)
    compensation: Callable[[np.ndarray], np.ndarray] | None
    features: LocalFeatures | None


def refine_with_nodes(
    canonical: CanonicalSystem,
    x: np.ndarray,
    response: Callable[[np.ndarray], np.ndarray],
    base_rows: np.ndarray,
    target_rows: np.ndarray,
    windows: Sequence[tuple[float, float]],
    clearance_of: Callable[[np.ndarray], float],
    required: float,
    augmentation: AugmentationConfig,
    config: DetourConfig,
    plane_normal: np.ndarray | None = None,
) -> NodeRefinement:
    """Learn the detour with enhancement nodes on :class:`LocalFeatures` over ``windows``.

    The compensation ``s(x) H(x) Omega`` is fitted so that the motion it produces
    (``response``: forcing columns over the whole rollout's normalized times ``x`` -> motion
    at the check rows) moves ``base_rows`` (M, D) to ``target_rows``; one node is added at a
    time (Greville, Eq. 17) until ``clearance_of(path rows) >= required`` or
    ``augmentation.max_nodes``.  The history starts at 0 nodes (the unrefined path).
    Returns the history and the first compensation that clears (or the best one)."""
    history = [RefinementStep(0, float(clearance_of(base_rows)))]
    if history[0].metric >= required or augmentation.max_nodes < 1 or not windows:
        return NodeRefinement(history, history[0].metric >= required, 0, None, None)
    feats = LocalFeatures(
        windows, config.feature_density, config.feature_width, config.min_features_per_window
    )
    acfg = AugmentationConfig(
        **{
            **augmentation.__dict__,
            "initial_nodes": 1,
            "nodes_per_step": 1,
            "include_features": False,
            "anchored": True,
        }
    )
    aug = AugmentedForcing(
        canonical, base_rows.shape[1], acfg, plane_normal=plane_normal, features=feats
    )
    aug.fit_response(x, response, target_rows - base_rows)
    unmoved = np.linalg.norm(target_rows - base_rows, axis=1) <= config.window_threshold_m
    best_clear = None  # (shape deviation, nodes, compensation)
    best = (history[0].metric, 0, None)  # (clearance, nodes, compensation)
    last_gain = 0  # nodes at the last real gain of the best clearance
    while True:
        change = aug.fitted_response()
        value = float(clearance_of(base_rows + change))
        history.append(RefinementStep(aug.n_nodes, value))
        if value >= required:
            shape = float(np.linalg.norm(change[unmoved], axis=1).mean()) if unmoved.any() else 0.0
            if best_clear is None or shape < best_clear[0]:
                best_clear = (shape, aug.n_nodes, aug.frozen())
            if shape <= config.shape_tolerance_m:
                return NodeRefinement(history, True, aug.n_nodes, best_clear[2], feats)
        elif value > best[0]:
            if value > best[0] + config.patience_gain_m:
                last_gain = aug.n_nodes
            best = (value, aug.n_nodes, aug.frozen())
        stalled = best_clear is None and aug.n_nodes - last_gain >= config.patience_nodes
        if aug.n_nodes >= augmentation.max_nodes or stalled:
            if best_clear is not None:
                return NodeRefinement(history, True, best_clear[1], best_clear[2], feats)
            return NodeRefinement(history, False, best[1], best[2], feats)
        aug.add_nodes(1)


@dataclass(frozen=True)
class Rollout:
    """The unrefined motion that a detour refines: its linear transformation system over ``t``
    (:func:`~fmil_drake.learning.dmp.linear_rollout`'s arguments), its forcing term along
    ``t``, and that forcing at any normalized time (the steering target rolls it out)."""

    t: np.ndarray  #: (T,) s
    x: np.ndarray  #: (T,) normalized time of ``t``
    forcing: np.ndarray  #: (T, 3) the forcing term along ``t``
    y0: np.ndarray  #: (3,) start (m)
    yd0: np.ndarray  #: (3,) start velocity (m/s)
    goal: np.ndarray  #: (3,) goal (m)
    tau: float  #: duration (s)
    alpha: float
    beta: float
    canonical: CanonicalSystem
    forcing_at: Callable[[np.ndarray], np.ndarray]  #: normalized times (M,) -> (M, 3)

    def __call__(
        self, compensation: Callable[[np.ndarray], np.ndarray] | None = None
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Position, velocity, acceleration (T, 3) with ``compensation(x)`` added to the
        forcing."""
        if compensation is None:
            f = self.forcing
        elif getattr(compensation, "add_into", None) is not None:  # a local one: its rows
            f = self.forcing.copy()
            compensation.add_into(self.x, f)  # type: ignore[attr-defined]
        else:
            f = self.forcing + compensation(self.x)
        return linear_rollout(
            self.t, f, self.y0, self.yd0, self.goal, self.tau, self.alpha, self.beta
        )


@dataclass
class Detour:
    """Result of :func:`avoid_obstacles`."""

    #: (position, velocity, acceleration) (T, 3) of the refined motion; None when no node
    #: was kept (the unrefined motion stands)
    motion: tuple[np.ndarray, np.ndarray, np.ndarray] | None
    target: np.ndarray  #: (M, 3) the avoiding target at the checked samples
    unrefined_worst: Worst  #: where the unrefined path came closest ...
    unrefined_worst_t: float  #: ... and when (s)
    clearance: float  #: the returned motion's clearance (m)
    met: bool  #: it clears the required distance
    history: list[RefinementStep]  #: clearance (m) after 0, 1, 2, ... nodes (Fig. 4d)
    nodes: int  #: nodes of the returned motion


def avoid_obstacles(
    rollout: Rollout,
    path: np.ndarray,
    model: ClearanceModel,
    required: float,
    spheres: Sequence[Sphere],
    plane_normal: np.ndarray | None,
    config: DetourConfig,
    nodes: AugmentationConfig,
    steering: SteeringConfig,
    require_clearance: bool = True,
) -> Detour:
    """Refine the motion ``rollout()`` (its path ``path`` (T, 3)) clear of the obstacles by
    ``required`` (m), with enhancement nodes learning a detour (module docstring).

    The path is measured every ``config.check_stride`` samples (and at the end).  When the
    nodes' fit falls short of the target, the target's margin is doubled and the nodes learn
    again, up to ``config.margin_doublings`` times.  Raises :class:`ObstacleAvoidanceError`
    (with ``distance``, ``body``, ``obstacle``, ``t``) when the start or the goal is too close
    (no refinement moves them), or, with ``require_clearance``, when the nodes fall short."""
    t, x = rollout.t, rollout.x
    base = np.asarray(path, float)
    dcfg = config
    idx = np.unique(np.append(np.arange(0, len(t), max(1, dcfg.check_stride)), len(t) - 1))
    base_rows = base[idx]

    # The unrefined path's clearance, once (a model may keep its work for the moves).
    d_base = model.clearance(base[idx])[0]
    unrefined_worst = model.worst(base[idx])
    for name, row in (("start", 0), ("goal", -1)):  # fixed ends: no detour can move them
        d_end = float(d_base[row])
        if d_end < required - 1e-6:
            w = model.worst(base[idx][[row]])
            err = ObstacleAvoidanceError(
                f"at the {name} {np.round(base[idx][row], 4).tolist()} the {w.body} is only "
                f"{d_end:.4f} m from obstacles[{w.obstacle}] (required {required} m): the path "
                f"starts and ends there, no refinement can clear it"
            )
            err.distance, err.body, err.obstacle = d_end, w.body, w.obstacle  # type: ignore[attr-defined]
            err.t, err.end = float(t[idx][row]), name  # type: ignore[attr-defined]
            raise err

    recursions: dict[int, tuple[float, ...] | None] = {}

    def response(F: np.ndarray) -> np.ndarray:  # forcing columns -> motion from rest, at idx
        # At rest until the forcing starts (the columns are local): rolled out from the
        # sample before (the first-order hold reaches into the step before a sample).
        nz = np.flatnonzero(np.any(F != 0.0, axis=1))
        first = max(0, min(int(nz[0]) - 1 if nz.size else len(t), len(t) - 3))
        if first not in recursions:
            recursions[first] = rest_response_coefficients(
                t[first:], rollout.tau, rollout.alpha, rollout.beta
            )
        if recursions[first] is not None:  # the same recursion, compiled
            return _kernels().rest_response(
                np.ascontiguousarray(F, dtype=float), idx, first, *recursions[first]
            )
        y = rest_position_rollout(t[first:], F[first:], rollout.tau, rollout.alpha, rollout.beta)
        out = np.zeros((len(idx), F.shape[1]))
        after = idx >= first
        out[after] = y[idx[after] - first]
        return out

    def response_at_rows(rows: np.ndarray, V: np.ndarray) -> np.ndarray:
        """``response(F)`` of the ``F`` that is ``V`` at the sorted samples ``rows`` and 0
        elsewhere (a local column), without making ``F``."""
        V = np.ascontiguousarray(V, dtype=float)
        j = int(_kernels().first_nonzero_row(V))
        first = max(0, min(int(rows[j]) - 1 if j < len(V) else len(t), len(t) - 3))
        if first not in recursions:
            recursions[first] = rest_response_coefficients(
                t[first:], rollout.tau, rollout.alpha, rollout.beta
            )
        if recursions[first] is None:
            F = np.zeros((len(t), V.shape[1]))
            F[rows] = V
            return response(F)
        return _kernels().rest_response_rows(
            V,
            np.ascontiguousarray(rows, dtype=np.int64),
            len(t),
            idx,
            first,
            *recursions[first],
        )

    response.at_rows = response_at_rows  # type: ignore[attr-defined]

    fast_min = getattr(model, "min_clearance", None)

    def clearance_of(rows: np.ndarray) -> float:
        """The clearance of a candidate path: measured where it differs from the
        unrefined one by more than 1 um (the nodes are local), the unrefined clearance
        elsewhere (a clearance moves by at most what the path moves)."""
        changed = np.flatnonzero(np.abs(rows - base_rows).max(axis=1) > 1e-6)
        if not changed.size:
            return float(d_base.min())
        if fast_min is not None:  # the model skips samples that cannot be the closest
            rest = np.ones(len(d_base), bool)
            rest[changed] = False
            return float(
                fast_min(
                    rows[changed], warm_rows=changed, above=float(d_base[rest].min(initial=np.inf))
                )
            )
        d = d_base.copy()
        d[changed] = model.clearance(rows[changed], warm_rows=changed)[0]
        return float(d.min())

    if nodes.max_nodes < 1:  # the nodes switched off: the unrefined path, no target
        dcfg = replace(dcfg, target="detour", max_iterations=0)
    for attempt in range(max(1, dcfg.margin_doublings + 1)):
        # A target farther out when the nodes' fit of the last one fell short of it.
        tcfg = replace(dcfg, target_margin_m=dcfg.target_margin_m * 2.0**attempt)
        if dcfg.target == "detour":
            try:
                new = detour_target(base[idx], model, required, plane_normal, tcfg)
            except ObstacleAvoidanceError as e:
                e.t = float(t[idx][e.index])  # type: ignore[attr-defined]
                raise
            moved = np.linalg.norm(new - base[idx], axis=1) > dcfg.window_threshold_m
            windows = detour_windows(x[idx], moved, dcfg.window_padding)
        else:  # the steering-angle coupling of obstacles.py (the tip's alone), as the target
            st = avoidance_target(
                rollout.forcing_at,
                rollout.y0,
                rollout.yd0,
                rollout.goal,
                rollout.tau,
                rollout.alpha,
                rollout.beta,
                spheres,
                required,
                replace(steering, margin_m=tcfg.target_margin_m),
                plane_normal,
            )
            new = np.column_stack([np.interp(x[idx], st.x, st.y[:, j]) for j in range(3)])
            windows = detour_windows(
                st.x, np.linalg.norm(st.coupling, axis=1) > 1e-9, dcfg.window_padding
            )
        result = refine_with_nodes(
            rollout.canonical,
            x,
            response,
            base[idx],
            new,
            windows,
            clearance_of,
            required,
            nodes,
            tcfg,
            plane_normal,
        )
        if result.met or nodes.max_nodes < 1:
            break
    motion = rollout(result.compensation) if result.compensation is not None else None
    out = Detour(
        motion=motion,
        target=new,
        unrefined_worst=unrefined_worst,
        unrefined_worst_t=float(t[idx][unrefined_worst.index]),
        clearance=float(next(s.metric for s in result.history if s.nodes == result.nodes)),
        met=result.met,
        history=result.history,
        nodes=int(result.nodes),
    )
    if not result.met and require_clearance:
        w = model.worst((base if motion is None else motion[0])[idx])
        err = ObstacleAvoidanceError(
            f"{result.history[-1].nodes} enhancement nodes kept the {w.body} only "
            f"{w.distance:.4f} m from obstacles[{w.obstacle}] at t = {t[idx][w.index]:.2f} s; "
            f"required {required} m"
        )
        err.distance = float(w.distance)  # type: ignore[attr-defined]
        err.body, err.obstacle = w.body, w.obstacle  # type: ignore[attr-defined]
        err.t = float(t[idx][w.index])  # type: ignore[attr-defined]
        raise err
    return out
