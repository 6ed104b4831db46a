"""Dynamic movement primitives for motion and force (paper Eq. 11-15).

Transformation system (paper Eq. 11, written in the critically damped Ijspeert form that the
published ``alpha = 60, beta = 15 = alpha / 4`` implies)::

    tau * v' = alpha * (beta * (g - y) - v) + f(x),      tau * y' = v

with the forcing term ``f(x) = k * s(x) * sum_j w_j psi_j(s(x))`` (Eq. 13; ``s`` the phase of
Eq. 12, ``k`` an optional spatial scaling).  The forcing term is learned in absolute units (no
division by ``g - y0``, which is zero or tiny for force profiles and for coordinates that barely
move, see docs/DESIGN.md), from the target of Eq. 14 written with the correct powers of
``tau``::

    f*(x) = tau^2 y'' + alpha * tau * y' - alpha * beta * (g - y)

The force DMP (Eq. 15) is the same system on the scalar force ``F`` sharing ``s`` and ``tau``.

Rollout is exact for the linear system: with the forcing known at every sample, the 2-state system
(per dimension) is discretized exactly assuming the input is piecewise linear between samples
(first-order hold), turned into a second-order difference equation and run with
``scipy.signal.lfilter`` (a C loop).  The forcing term is a fixed function of normalized time, so
it is tabulated finely once after learning and linearly interpolated at rollout.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import Literal

import numpy as np
from scipy.linalg import expm, solveh_banded
from scipy.signal import lfilter

from .phase import CanonicalSystem, GaussianBasis, normalized_time

__all__ = [
    "DMP",
    "ForceDMP",
    "DMPConfig",
    "linear_rollout",
    "forcing_target",
    "bin_average",
    "derivative",
    "hold_stride",
    "first_order_hold",
    "fit_forcing_weights",
    "ForcingTable",
    "contact_level",
]

SpatialScaling = Literal["none", "diagonal", "uniform"]

#: tolerance (relative to dt) under which a time grid counts as uniform.
UNIFORM_GRID_RTOL: float = 1e-6
#: a coordinate whose start-goal displacement is below this fraction of the trajectory extent is
#: not spatially scaled (diagonal scaling would divide by almost zero).
SCALING_GUARD: float = 1e-3


@dataclass(frozen=True)
class DMPConfig:
    """Parameters of a DMP (defaults: the paper's ``alpha = 60``, ``beta = 15``, 200 basis)."""

    n_basis: int = 200
    alpha: float = 60.0
    beta: float = 15.0
    s_end: float = 0.01  #: phase at the end of the movement (sets phi of Eq. 12)
    basis_width: float = 1.0  #: Gaussian width in units of the centre spacing
    regularization: float = 1e-9  #: ridge, relative to the mean diagonal of the normal matrix
    samples_per_basis: int = 10  #: regression bins per basis function (long demos are binned)
    table_per_basis: int = 32  #: forcing-table knots per basis spacing (rollout interpolation)


# ----------------------------------------------------------------------------------------------
# Exact rollout of the linear transformation system
# ----------------------------------------------------------------------------------------------


def _validate_time(t: np.ndarray, name: str = "t") -> np.ndarray:
    t = np.asarray(t, dtype=float)
    if t.ndim != 1 or t.shape[0] < 2:
        raise ValueError(
            f"{name} must be a 1-D array with at least 2 samples, got shape {t.shape}"
        )
    dt = t[1:] - t[:-1]
    if not (np.isfinite(t[0]) and np.isfinite(t[-1])) or np.isnan(dt).any():
        raise ValueError(f"{name} contains non-finite values")
    if not dt.min() > 0.0:
        raise ValueError(f"{name} must be strictly increasing")
    return t


def _foh_matrices(tau: float, alpha: float, beta: float, h: float) -> tuple[np.ndarray, ...]:
    """:func:`_foh_matrices_uncached`, memoized (read-only arrays: a refinement calls the rollout
    once per enhancement node with the same step)."""
    return _foh_cached(float(tau), float(alpha), float(beta), float(h))


@functools.lru_cache(maxsize=256)
def _foh_cached(tau: float, alpha: float, beta: float, h: float) -> tuple[np.ndarray, ...]:
    out = _foh_matrices_uncached(tau, alpha, beta, h)
    for a in out:
        a.setflags(write=False)
    return out


def _foh_matrices_uncached(
    tau: float, alpha: float, beta: float, h: float
) -> tuple[np.ndarray, ...]:
    """Exact FOH discretization of ``[y, v]' = A [y, v] + B u`` over a step ``h``.

    ``A = [[0, 1/tau], [-alpha beta / tau, -alpha / tau]]``, ``B = [0, 1/tau]``, ``u = alpha beta g
    + f``. Returns ``Phi, G0, G1`` with ``x[k+1] = Phi x[k] + G0 u[k] + G1 u[k+1]``.
    """
    a = np.array([[0.0, 1.0 / tau], [-alpha * beta / tau, -alpha / tau]])
    b = np.array([0.0, 1.0 / tau])
    m = np.zeros((4, 4))
    m[:2, :2] = a * h
    m[:2, 2] = b * h
    m[2, 3] = 1.0
    e = expm(m)
    phi_m, gam1, gam2 = e[:2, :2], e[:2, 2], e[:2, 3]
    return phi_m, gam1 - gam2, gam2


def linear_rollout(
    t: np.ndarray,
    forcing: np.ndarray,
    y0: np.ndarray,
    yd0: np.ndarray,
    goal: np.ndarray,
    tau: float,
    alpha: float,
    beta: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Roll out ``tau v' = alpha (beta (g - y) - v) + f``, ``tau y' = v`` exactly (Eq. 11 / 15).

    ``forcing`` (T, D) holds ``f`` at the samples ``t``; it is taken as piecewise linear in between
    (first-order hold).  On a uniform grid the recursion runs in ``scipy.signal.lfilter``; on a
    non-uniform grid a per-step loop with the same exact step is used.  Returns ``(y, yd, ydd)``.
    """
    t = _validate_time(t)
    forcing = np.asarray(forcing, dtype=float)
    n, d = forcing.shape
    if n != t.shape[0]:
        raise ValueError(f"forcing has {n} samples but t has {t.shape[0]}")
    y0 = np.broadcast_to(np.asarray(y0, dtype=float), (d,))
    goal = np.broadcast_to(np.asarray(goal, dtype=float), (d,))
    v0 = tau * np.broadcast_to(np.asarray(yd0, dtype=float), (d,))
    dts = np.diff(t)
    h = (t[-1] - t[0]) / (n - 1)
    uniform = bool(np.max(np.abs(dts - h)) <= UNIFORM_GRID_RTOL * h)
    if uniform and n > 2:
        # the recursion below in one compiled loop (:mod:`._kernels`): the same arithmetic
        from ._kernels import rollout_uniform

        p, g0, g1 = _foh_matrices(tau, alpha, beta, h)
        a1, a2 = -(p[0, 0] + p[1, 1]), p[0, 0] * p[1, 1] - p[0, 1] * p[1, 0]
        b = (g1[0], g0[0] - p[1, 1] * g1[0] + p[0, 1] * g1[1], -p[1, 1] * g0[0] + p[0, 1] * g0[1])
        return rollout_uniform(
            np.ascontiguousarray(forcing),
            np.ascontiguousarray(y0),
            np.ascontiguousarray(v0),
            np.ascontiguousarray(goal),
            float(alpha),
            float(beta),
            float(tau),
            *map(float, p.ravel()),
            float(g0[0]),
            float(g0[1]),
            float(g1[0]),
            float(g1[1]),
            *map(float, b),
            float(a1),
            float(a2),
        )
    u = forcing + alpha * beta * goal[None, :]
    y = np.empty((n, d))
    v = np.empty((n, d))
    y[0], v[0] = y0, v0
    if uniform:
        p, g0, g1 = _foh_matrices(tau, alpha, beta, h)
        y[1] = p[0, 0] * y0 + p[0, 1] * v0 + g0[0] * u[0] + g1[0] * u[1]
        v[1] = p[1, 0] * y0 + p[1, 1] * v0 + g0[1] * u[0] + g1[1] * u[1]
        if n > 2:
            a1, a2 = -(p[0, 0] + p[1, 1]), p[0, 0] * p[1, 1] - p[0, 1] * p[1, 0]
            den = np.array([1.0, a1, a2])
            # numerators of the transfer functions u -> y and u -> v (from adj(zI - Phi))
            num_y = np.array(
                [
                    g1[0],
                    g0[0] - p[1, 1] * g1[0] + p[0, 1] * g1[1],
                    -p[1, 1] * g0[0] + p[0, 1] * g0[1],
                ]
            )
            zi = np.stack(
                [
                    num_y[1] * u[1] - a1 * y[1] + num_y[2] * u[0] - a2 * y[0],
                    num_y[2] * u[1] - a2 * y[1],
                ]
            )
            y[2:] = lfilter(num_y, den, u[2:], axis=0, zi=zi)[0]
            # v from the position recursion y[k+1] = p00 y[k] + p01 v[k] + g0 u[k] + g1 u[k+1]
            # (one filter pass instead of two; round-off ~ eps |y| / p01, far below the FOH error)
            # (in place: the same operations in the same order, fewer temporaries)
            mid = np.multiply(y[1:-1], p[0, 0], out=v[1:-1])
            np.subtract(y[2:], mid, out=mid)
            tmp = np.multiply(u[1:-1], g0[0])
            mid -= tmp
            mid -= np.multiply(u[2:], g1[0], out=tmp)
            mid /= p[0, 1]
            v[-1] = p[1, 0] * y[-2] + p[1, 1] * v[-2] + g0[1] * u[-2] + g1[1] * u[-1]
    else:
        for k in range(n - 1):
            p, g0, g1 = _foh_matrices(tau, alpha, beta, dts[k])
            yk, vk = y[k], v[k]
            y[k + 1] = p[0, 0] * yk + p[0, 1] * vk + g0[0] * u[k] + g1[0] * u[k + 1]
            v[k + 1] = p[1, 0] * yk + p[1, 1] * vk + g0[1] * u[k] + g1[1] * u[k + 1]
    yd = v / tau
    ydd = np.subtract(goal[None, :], y)  # (alpha (beta (g - y) - v) + f) / tau^2, in place
    ydd *= beta
    ydd -= v
    ydd *= alpha
    ydd += forcing
    ydd /= tau**2
    return y, yd, ydd


def rest_response_coefficients(
    t: np.ndarray, tau: float, alpha: float, beta: float
) -> tuple[float, ...] | None:
    """The recursion of :func:`rest_position_rollout` on ``t`` (the filter's numerator, its
    denominator's last two coefficients and the first step's two gains), or None where
    that function takes the general path (a non-uniform grid, 2 samples or fewer)."""
    n = t.shape[0]
    h = (t[-1] - t[0]) / (n - 1)
    if n <= 2 or np.max(np.abs(np.diff(t) - h)) > UNIFORM_GRID_RTOL * h:
        return None
    p, g0, g1 = _foh_matrices(tau, alpha, beta, h)
    a1, a2 = -(p[0, 0] + p[1, 1]), p[0, 0] * p[1, 1] - p[0, 1] * p[1, 0]
    b = (g1[0], g0[0] - p[1, 1] * g1[0] + p[0, 1] * g1[1], -p[1, 1] * g0[0] + p[0, 1] * g0[1])
    return (*map(float, b), float(a1), float(a2), float(g0[0]), float(g1[0]))


def rest_position_rollout(
    t: np.ndarray, forcing: np.ndarray, tau: float, alpha: float, beta: float
) -> np.ndarray:
    """``linear_rollout(t, forcing, 0, 0, 0, tau, alpha, beta)[0]``: the position alone, from
    rest with the goal at 0 (a forcing term's response), the same arithmetic without the
    velocity and acceleration.  ``t`` is taken as valid (increasing, finite)."""
    forcing = np.asarray(forcing, dtype=float)
    n, d = forcing.shape
    h = (t[-1] - t[0]) / (n - 1)
    if n <= 2 or np.max(np.abs(np.diff(t) - h)) > UNIFORM_GRID_RTOL * h:
        z = np.zeros(d)
        return linear_rollout(t, forcing, z, z, z, tau, alpha, beta)[0]
    p, g0, g1 = _foh_matrices(tau, alpha, beta, h)
    u = forcing
    y = np.empty((n, d))
    y[0] = 0.0
    y[1] = g0[0] * u[0] + g1[0] * u[1]
    a1, a2 = -(p[0, 0] + p[1, 1]), p[0, 0] * p[1, 1] - p[0, 1] * p[1, 0]
    num_y = np.array(
        [g1[0], g0[0] - p[1, 1] * g1[0] + p[0, 1] * g1[1], -p[1, 1] * g0[0] + p[0, 1] * g0[1]]
    )
    zi = np.stack(
        [num_y[1] * u[1] - a1 * y[1] + num_y[2] * u[0] - a2 * y[0], num_y[2] * u[1] - a2 * y[1]]
    )
    y[2:] = lfilter(num_y, np.array([1.0, a1, a2]), u[2:], axis=0, zi=zi)[0]
    return y


# ----------------------------------------------------------------------------------------------
# Learning the forcing term
# ----------------------------------------------------------------------------------------------


def hold_stride(y: np.ndarray) -> int:
    """How many samples a held signal keeps each value: the greatest common divisor of the
    spacings between the samples where ``y`` (T,) or (T, D) changes.  1 for a signal that
    changes at every sample, or that changes fewer than three times (nothing to tell)."""
    y = np.asarray(y, dtype=float)
    steps = np.diff(y, axis=0)
    changed = steps != 0 if steps.ndim == 1 else (steps != 0).any(axis=1)
    where = np.flatnonzero(changed)
    if where.size < 3:
        return 1
    return int(np.gcd.reduce(np.diff(where)))


def first_order_hold(y: np.ndarray) -> np.ndarray:
    """A signal sampled every P samples and held in between (a staircase: a controller's
    estimate updated at the control period and logged on the plant's finer grid) as the linear
    interpolation of its held values, each at the middle of its hold.

    P is :func:`hold_stride`.  The centred mean over P samples is exactly that interpolation (a
    box of the hold's width on a zero-order hold is the triangle of a first-order hold); the
    ends are extended by the first and last values, so the signal starts and ends as flat as
    it was held (the DMP takes its initial velocity from the first samples' slope).
    Differentiated twice by finite differences on the fine grid (:func:`forcing_target`), the
    staircase itself would be a pair of spikes of size jump / h^2 at every step, which the
    regression's bins alias into the forcing weights.  P = 1: ``y`` unchanged (a copy)."""
    y = np.asarray(y, dtype=float)
    P = hold_stride(y)
    if P <= 1 or y.shape[0] < 2:
        return y.copy()
    flat = y.reshape(y.shape[0], -1)
    before, after = P // 2, P - 1 - P // 2
    padded = np.concatenate(
        [np.repeat(flat[:1], before, axis=0), flat, np.repeat(flat[-1:], after, axis=0)]
    )
    c = np.concatenate([np.zeros((1, flat.shape[1])), np.cumsum(padded, axis=0)])
    return ((c[P:] - c[:-P]) / P).reshape(y.shape)


def derivative(t: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Second-order accurate finite-difference derivative of ``y`` (T, D) along ``t`` (T,)."""
    n = t.shape[0]
    h = (t[-1] - t[0]) / (n - 1)
    if n < 3 or np.max(np.abs(np.diff(t) - h)) > UNIFORM_GRID_RTOL * h:
        return np.gradient(y, t, axis=0, edge_order=2)
    out = np.empty_like(y, dtype=float)
    out[1:-1] = (y[2:] - y[:-2]) * (0.5 / h)
    out[0] = (-3.0 * y[0] + 4.0 * y[1] - y[2]) * (0.5 / h)
    out[-1] = (3.0 * y[-1] - 4.0 * y[-2] + y[-3]) * (0.5 / h)
    return out


def forcing_target(
    t: np.ndarray,
    y: np.ndarray,
    alpha: float,
    beta: float,
    yd: np.ndarray | None = None,
    ydd: np.ndarray | None = None,
    goal: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Forcing-term target of paper Eq. 14 (without the ``(g - y0)`` division, correct ``tau``
    powers).

    ``f* = tau^2 y'' + alpha tau y' - alpha beta (g - y)``.  Derivatives default to second-order
    finite differences.  Returns ``(f_target (T, D), yd (T, D))``.
    """
    t = _validate_time(t)
    if t.shape[0] < 3:
        raise ValueError("a demonstration needs at least 3 samples")
    tau = float(t[-1] - t[0])
    if yd is None:
        yd = derivative(t, y)
    if ydd is None:
        ydd = derivative(t, yd)
    g = y[-1] if goal is None else goal
    return tau**2 * ydd + alpha * tau * yd - alpha * beta * (g[None, :] - y), yd


def bin_average(
    x: np.ndarray, values: np.ndarray, n_bins: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Average ``values`` (T, D) over ``n_bins`` equal bins of normalized time ``x`` in [0, 1].

    Returns ``(x_bin, mean (n_bins, D), count (n_bins,))``: the mean normalized time, mean value
    and sample count of each non-empty bin.  Used to shrink long demonstrations before the least
    squares fit (a midpoint quadrature of the normal equations; the basis varies slowly in a bin).
    """
    x = np.asarray(x, dtype=float)
    values = np.asarray(values, dtype=float)
    b = np.minimum((x * n_bins).astype(np.intp), n_bins - 1)
    b = np.maximum(b, 0)
    count = np.bincount(b, minlength=n_bins).astype(float)
    xs = np.bincount(b, weights=x, minlength=n_bins)
    sums = np.stack(
        [np.bincount(b, weights=values[:, j], minlength=n_bins) for j in range(values.shape[1])],
        axis=1,
    )
    keep = count > 0
    return xs[keep] / count[keep], sums[keep] / count[keep, None], count[keep]


def regression_bins(x: np.ndarray, targets: np.ndarray, n_basis: int, samples_per_basis: int):
    """Bins for the forcing regression: raw samples if the demo is short, else bin averages."""
    n_bins = int(samples_per_basis) * int(n_basis)
    if x.shape[0] <= n_bins:
        return x, targets, np.ones(x.shape[0])
    return bin_average(x, targets, n_bins)


def fit_forcing_weights(
    basis: GaussianBasis,
    x: np.ndarray,
    targets: np.ndarray,
    sample_weight: np.ndarray | None = None,
    regularization: float = 1e-9,
) -> np.ndarray:
    """Least squares weights ``W`` (N, D) with ``s(x) Psi(x) W ~ targets`` (Eq. 13-14).

    One design matrix serves every column of ``targets``, so motion and force targets that share
    the phase (Eq. 14) are fitted in one solve.  A small ridge (relative to the mean diagonal of
    the normal matrix) keeps the late, phase-attenuated columns well conditioned.
    """
    x = np.asarray(x, dtype=float).reshape(-1)
    targets = np.asarray(targets, dtype=float)
    n_basis = basis.n_basis
    idx, values = basis.band(x)
    rows = values * basis.canonical.phase(x)[:, None]  # s(x) psi(x) on the band
    w = np.ones(x.shape[0]) if sample_weight is None else np.asarray(sample_weight, dtype=float)
    rows_w = rows * w[:, None]
    width = idx.shape[1]
    bands = min(width, n_basis)
    # banded normal matrix, upper form for solveh_banded: ab[bands-1-d, j+d] = G[j, j+d]
    ab = np.zeros((bands, n_basis))
    for d in range(bands):
        prod = rows_w[:, : width - d] * rows[:, d:]
        diag = np.bincount(
            idx[:, : width - d].reshape(-1), weights=prod.reshape(-1), minlength=n_basis
        )
        ab[bands - 1 - d, d:] = diag[: n_basis - d]
    lam = regularization * float(np.mean(ab[bands - 1]))
    ab[bands - 1] += lam
    flat_idx = idx.reshape(-1)
    rhs = np.stack(
        [
            np.bincount(
                flat_idx, weights=(rows_w * targets[:, j : j + 1]).reshape(-1), minlength=n_basis
            )
            for j in range(targets.shape[1])
        ],
        axis=1,
    )
    return solveh_banded(ab, rhs)


class ForcingTable:
    """A forcing term tabulated on a fine grid of normalized time, linearly interpolated.

    ``values`` (n_knots, D) at ``x = linspace(0, 1, n_knots)``; outside [0, 1] ``exact`` is used.
    """

    def __init__(self, n_knots: int, values: np.ndarray, exact) -> None:
        self.x = np.linspace(0.0, 1.0, int(n_knots))
        self.values = np.asarray(values, dtype=float)
        self.exact = exact

    def __call__(self, x: np.ndarray) -> np.ndarray:
        x = np.asarray(x, dtype=float)
        out = np.empty((x.shape[0], self.values.shape[1]))
        inside = (x >= 0.0) & (x <= 1.0)
        if inside.all():
            for j in range(self.values.shape[1]):
                out[:, j] = np.interp(x, self.x, self.values[:, j])
            return out
        for j in range(self.values.shape[1]):
            out[inside, j] = np.interp(x[inside], self.x, self.values[:, j])
        if (~inside).any():
            out[~inside] = self.exact(x[~inside])
        return out


def contact_level(force: np.ndarray) -> float:
    """Reference level of a force profile: median of the samples above half the peak magnitude.

    For a ramp-hold-ramp profile this is the hold force; it is robust to isolated spikes.
    """
    force = np.asarray(force, dtype=float)
    peak = float(np.max(np.abs(force)))
    if peak == 0.0:
        return 0.0
    return float(np.median(force[np.abs(force) >= 0.5 * peak]))


# ----------------------------------------------------------------------------------------------
# DMP
# ----------------------------------------------------------------------------------------------


class DMP:
    """Multi-dimensional DMP (paper Eq. 11-14): fit from one demonstration, roll out anywhere.

    Parameters
    ----------
    n_dims: number of coordinates.
    n_basis, alpha, beta: basis size and gains of Eq. 11 (paper: 200, 60, 15).
    spatial_scaling: how a new start/goal reshapes the forcing term: ``"none"`` (default; the
        learned shape is kept and only translated, robust when a coordinate barely moves),
        ``"diagonal"`` (paper Eq. 11: per coordinate ``(g' - y0') / (g - y0)``, guarded) or
        ``"uniform"`` (one factor ``|g' - y0'| / |g - y0|``).
    config: remaining numerical parameters (:class:`DMPConfig`).
    """

    def __init__(
        self,
        n_dims: int,
        n_basis: int = 200,
        alpha: float = 60.0,
        beta: float = 15.0,
        *,
        spatial_scaling: SpatialScaling = "none",
        config: DMPConfig | None = None,
    ) -> None:
        if int(n_dims) != n_dims or n_dims < 1:
            raise ValueError(f"n_dims must be a positive integer, got {n_dims}")
        if not (alpha > 0.0 and beta > 0.0):
            raise ValueError(f"alpha and beta must be positive, got {alpha}, {beta}")
        if spatial_scaling not in ("none", "diagonal", "uniform"):
            raise ValueError(f"unknown spatial_scaling {spatial_scaling!r}")
        base = config or DMPConfig()
        self.config = DMPConfig(
            n_basis=int(n_basis),
            alpha=float(alpha),
            beta=float(beta),
            s_end=base.s_end,
            basis_width=base.basis_width,
            regularization=base.regularization,
            samples_per_basis=base.samples_per_basis,
            table_per_basis=base.table_per_basis,
        )
        self.n_dims = int(n_dims)
        self.spatial_scaling: SpatialScaling = spatial_scaling
        self.canonical = CanonicalSystem(self.config.s_end)
        self.basis = GaussianBasis(self.config.n_basis, self.canonical, self.config.basis_width)
        self.weights: np.ndarray | None = None
        self.y0: np.ndarray | None = None
        self.goal: np.ndarray | None = None
        self.phase_velocity0: np.ndarray | None = None  # tau * y'(0): duration-independent
        self.duration: float | None = None
        self.extent: np.ndarray | None = None
        self._table: ForcingTable | None = None

    @property
    def alpha(self) -> float:
        return self.config.alpha

    @property
    def beta(self) -> float:
        return self.config.beta

    @property
    def n_basis(self) -> int:
        return self.config.n_basis

    @property
    def is_fitted(self) -> bool:
        return self.weights is not None

    def _check_fitted(self) -> None:
        if self.weights is None:
            raise RuntimeError("DMP is not fitted: call fit(t, y) first")

    def fit(
        self,
        t: np.ndarray,
        y: np.ndarray,
        yd: np.ndarray | None = None,
        ydd: np.ndarray | None = None,
    ) -> DMP:
        """Learn the forcing weights from one demonstration ``y`` (T, n_dims) sampled at ``t``
        (T,).

        The demonstration's start velocity is kept (``rollout`` starts with it by default); a
        non-zero end velocity is reproduced by the forcing term.  Returns ``self``.
        """
        t = _validate_time(t)
        y = np.asarray(y, dtype=float)
        if y.ndim == 1 and self.n_dims == 1:
            y = y[:, None]
        if y.shape != (t.shape[0], self.n_dims):
            raise ValueError(f"y must have shape ({t.shape[0]}, {self.n_dims}), got {y.shape}")
        if not np.all(np.isfinite(y)):
            raise ValueError("y contains non-finite values")
        target, yd = forcing_target(t, y, self.alpha, self.beta, yd=yd, ydd=ydd)
        tau = float(t[-1] - t[0])
        x = normalized_time(t)
        xb, fb, wb = regression_bins(x, target, self.n_basis, self.config.samples_per_basis)
        weights = fit_forcing_weights(self.basis, xb, fb, wb, self.config.regularization)
        self.set_parameters(weights, y[0], y[-1], tau * yd[0], tau, np.ptp(y, axis=0))
        return self

    def set_parameters(
        self,
        weights: np.ndarray,
        y0: np.ndarray,
        goal: np.ndarray,
        phase_velocity0: np.ndarray,
        duration: float,
        extent: np.ndarray,
    ) -> None:
        """Install learned parameters (used by ``fit``, by shared fits and by skill loading)."""
        weights = np.asarray(weights, dtype=float)
        if weights.shape != (self.n_basis, self.n_dims):
            raise ValueError(
                f"weights must have shape ({self.n_basis}, {self.n_dims}), got {weights.shape}"
            )
        self.weights = weights
        self.y0 = np.asarray(y0, dtype=float).reshape(self.n_dims)
        self.goal = np.asarray(goal, dtype=float).reshape(self.n_dims)
        self.phase_velocity0 = np.asarray(phase_velocity0, dtype=float).reshape(self.n_dims)
        self.duration = float(duration)
        self.extent = np.asarray(extent, dtype=float).reshape(self.n_dims)
        self._table = None  # built on first use

    def forcing_exact(self, x: np.ndarray) -> np.ndarray:
        """Learned forcing term ``s(x) sum_j w_j psi_j(s(x))`` (Eq. 13), evaluated directly."""
        self._check_fitted()
        x = np.asarray(x, dtype=float).reshape(-1)
        return self.canonical.phase(x)[:, None] * self.basis.combine(x, self.weights)

    def forcing(self, x: np.ndarray) -> np.ndarray:
        """Learned forcing term at normalized times ``x`` (tabulated; see
        :class:`ForcingTable`)."""
        self._check_fitted()
        if self._table is None:
            n_knots = self.config.table_per_basis * (self.n_basis - 1) + 1
            knots = np.linspace(0.0, 1.0, n_knots)
            self._table = ForcingTable(n_knots, self.forcing_exact(knots), self.forcing_exact)
        return self._table(np.asarray(x, dtype=float).reshape(-1))

    def scaling(
        self,
        y0: np.ndarray,
        goal: np.ndarray,
        ref_y0: np.ndarray | None = None,
        ref_goal: np.ndarray | None = None,
    ) -> np.ndarray:
        """Per-coordinate factor applied to the forcing term for a new start/goal (see
        ``spatial_scaling``).

        The reference start/goal default to the demonstration's.
        """
        self._check_fitted()
        old = (self.goal if ref_goal is None else ref_goal) - (
            self.y0 if ref_y0 is None else ref_y0
        )
        new = goal - y0
        if self.spatial_scaling == "none":
            return np.ones(self.n_dims)
        if self.spatial_scaling == "uniform":
            n_old = float(np.linalg.norm(old))
            if n_old <= SCALING_GUARD * float(np.linalg.norm(self.extent)):
                return np.ones(self.n_dims)
            return np.full(self.n_dims, float(np.linalg.norm(new)) / n_old)
        k = np.ones(self.n_dims)
        ok = np.abs(old) > SCALING_GUARD * np.maximum(self.extent, 1e-12)
        k[ok] = new[ok] / old[ok]
        return k

    def rollout(
        self,
        t: np.ndarray,
        y0: np.ndarray | None = None,
        goal: np.ndarray | None = None,
        yd0: np.ndarray | None = None,
        duration: float | None = None,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Generate ``(y, yd, ydd)``, each (T, n_dims), at times ``t``.

        ``tau`` is ``t[-1] - t[0]`` unless ``duration`` is given (then ``t`` may run past the end
        of the movement): rolling out over a longer ``t`` slows the movement down (temporal
        scaling).  ``y0``/``goal`` default to the demonstration's; ``yd0`` defaults to the
        demonstration's start velocity rescaled to the new duration (and spatially scaled like the
        forcing term).
        """
        self._check_fitted()
        t = _validate_time(t)
        tau = float(t[-1] - t[0]) if duration is None else float(duration)
        start = self.y0 if y0 is None else np.asarray(y0, dtype=float).reshape(self.n_dims)
        end = self.goal if goal is None else np.asarray(goal, dtype=float).reshape(self.n_dims)
        k = self.scaling(start, end)
        v0 = (
            k * self.phase_velocity0 / tau
            if yd0 is None
            else np.asarray(yd0, dtype=float).reshape(self.n_dims)
        )
        x = normalized_time(t, t[0], tau)
        f = self.forcing(x) * k[None, :]
        return linear_rollout(t, f, start, v0, end, tau, self.alpha, self.beta)


class ForceDMP:
    """Force DMP (paper Eq. 15): the transformation system on the scalar force, sharing phase and
    tau.

    ``F`` is attracted to the demonstration's end force and shaped by a forcing term learned in
    absolute units (no ``(F_g - F_0)`` division: pressing profiles start and end near zero).  A new
    ``force_goal`` scales the whole profile by ``force_goal / reference_level`` (start, end and
    forcing term together), which the linear system turns into an exact scaling of the profile.
    ``reference_level`` is the demonstration's :func:`contact_level` (the hold force).
    """

    def __init__(
        self,
        n_basis: int = 200,
        alpha: float = 60.0,
        beta: float = 15.0,
        *,
        config: DMPConfig | None = None,
    ) -> None:
        self.dmp = DMP(1, n_basis, alpha, beta, spatial_scaling="none", config=config)
        self.reference_level: float | None = None

    @property
    def is_fitted(self) -> bool:
        return self.dmp.is_fitted

    def fit(self, t: np.ndarray, force: np.ndarray) -> ForceDMP:
        """Learn from a force profile ``force`` (T,) at ``t`` (T,).  Returns ``self``."""
        force = np.asarray(force, dtype=float).reshape(-1)
        self.dmp.fit(t, force[:, None])
        self.reference_level = contact_level(force)
        return self

    def scale_for(self, force_goal: float | None) -> float:
        """Amplitude factor for a requested force goal (1 when ``force_goal`` is None)."""
        if force_goal is None:
            return 1.0
        if self.reference_level is None:
            raise RuntimeError("ForceDMP is not fitted")
        if abs(self.reference_level) < 1e-9:
            raise ValueError(
                "the demonstrated force profile is zero; it cannot be scaled to a force goal"
            )
        return float(force_goal) / self.reference_level

    def rollout(
        self, t: np.ndarray, force_goal: float | None = None, duration: float | None = None
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Generate ``(F, F_rate, F_acc)``, each (T,), at times ``t`` (same tau rule as
        :meth:`DMP.rollout`)."""
        if not self.dmp.is_fitted:
            raise RuntimeError("ForceDMP is not fitted: call fit(t, force) first")
        k = self.scale_for(force_goal)
        d = self.dmp
        t = _validate_time(t)
        tau = float(t[-1] - t[0]) if duration is None else float(duration)
        x = normalized_time(t, t[0], tau)
        f = d.forcing(x) * k
        y, yd, ydd = linear_rollout(
            t, f, k * d.y0, k * d.phase_velocity0 / tau, k * d.goal, tau, d.alpha, d.beta
        )
        return y[:, 0], yd[:, 0], ydd[:, 0]
