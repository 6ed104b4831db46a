"""Adaptive RBFNN joint controller (paper Sec. 3.2, Eq. 32-40) and its conventional variant.

Both are Drake ``LeafSystem``s with the same ports and run at the robot controller's period
``control.period_s`` (2 ms by default, 500 Hz as a UR e-Series; the plant steps at 1 ms):

- inputs ``state`` (2n: q, v; the plant's state output), ``desired`` (3n: Q_d, Qd_d, Qdd_d;
  e.g. ``TrajectorySource(JointTrajectory.as_piecewise_polynomial())``) and, when built with
  ``with_feedforward=True``, ``feedforward`` (n, a torque added before saturation, e.g.
  ``J^T F_d`` from a force layer; Drake input ports have no default value, hence the flag);
- outputs ``torque`` (n, saturated to the effort limits) and ``weights`` (the network weights,
  the discrete state, joint-major: ``weights[k * m + j]`` is node j's weight of joint k).

The control law, as implemented (the paper's typeset equations are partly garbled; every
reading below is documented in docs/DESIGN.md):

- errors ``E = Q_d - q``, ``Ed = Qd_d - v`` (Eq. 32);
- error transform, **tan-type barrier** (not the paper's Eq. 34 sin form, which is no barrier:
  ``(iota^2 / 2 pi) E sin(pi E^2 / iota^2)`` returns to zero at ``|E| = iota`` and changes sign
  beyond).  We use the gradient of the barrier Lyapunov function
  ``V_b = (iota^2 / pi) tan(pi E^2 / (2 iota^2))``:
  ``sigma = dV_b/dE = E / cos^2(pi E^2 / (2 iota^2))``, equal to E to first order (the
  L'Hospital limit the paper alludes to) and unbounded as ``|E| -> iota``; in discrete time
  its slope is capped where the joint loop's natural frequency per period reaches
  ``barrier_max_loop_gain`` (beyond that error sigma goes on linearly), else ``|E|`` is
  clipped to ``barrier_clip * iota``;
- virtual control ``V = Qd_d + P1 sigma`` (Eq. 33), filtered error ``r = V - v``;
- torque ``tau = P2 r + W^T Phi(A) (+ feedforward)``, saturated (Eq. 35: the printed
  ``tau = P2 V + W^T Phi`` has no velocity feedback and cannot be meant; ``P2 r`` is the
  standard adaptive-NN form this paper builds on);
- network: Gaussian nodes ``phi_j = exp(-|A_n - h_j|^2 / w^2)`` on the normalized input
  ``A_n = (A - mid) / half``, ``A = (q, Qd_d, Qdd_d)`` (Eq. 38-39), centres placed by
  farthest-point sampling of the *desired trajectory's* normalized input, one shared width
  from the centres' spacing, plus an optional constant node (the paper's "global bias"
  network); each joint k has its own weight vector ``W_k`` over the shared nodes;
- weight law (Eq. 40) ``Wdot_k = L_k (phi r_k - delta_k W_k)`` with the **switching
  delta-modification** ``delta_k = 0`` if ``|W_k| < W_bar_k`` else ``delta_bar_k`` (adaptive),
  or ``delta_k = delta_bar_k`` always (conventional); discretized semi-implicitly in the leak,
  ``W+ = (W + dt L phi r) / (1 + dt L delta)``, which is stable for any leak.

No robot model is used: the network learns gravity, inertia and Coriolis terms online.

Timing, as a real controller: at each period t_k the update reads the measured state and the
desired inputs, computes the torque from the current weights, and stores it as discrete state
(zero-order held over the period: the ``torque`` output is that state, no Python runs per
plant step); the weights then take their step with the same signals (phi, r) the torque was
computed from.  All of it lives in the Context: two contexts of one controller, or an
off-loop evaluation, never mix.  An initialization event computes the first torque from the
initial state, so the arm is not dropped for one period at t = 0.

Latency compensation (built with ``measurement_age_s`` > 0 and a ``mass_matrix``, and
``latency_compensation`` on): a measured state that is ``measurement_age_s`` old is first
predicted forward to the instant the new command starts to act, from the commands sent since
(:class:`StatePredictor`, their history in the Context), and the control law above runs on
the prediction; the gains are then those of the residual delay (``compensated_delay_cycles``).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from pydrake.systems.framework import Context, DiscreteValues, LeafSystem

#: UR5 (CB3) joint effort limits (N m), from Universal Robots' published joint limits.
UR5_EFFORT_LIMITS = [150.0, 150.0, 150.0, 28.0, 28.0, 28.0]


@dataclass
class RBFNNConfig:
    """Gains and network settings of the RBFNN controllers (SI units, one entry per joint).

    The gains derive from the control period T and the model (docs/DESIGN.md, "Gains"),
    :func:`resolve_gains`: ``p2_k = p2_ratio M_kk / T`` with the mass-matrix diagonal at the
    start pose, keeping the explicit discrete velocity loop ``p2 T / M_kk`` far below its
    stability limit 2 (the light wrist_3 link: M_66 ~ 1.3e-4 kg m^2), and ``p1 = p1_ratio / T``
    for a critically damped error loop.  Given explicitly, ``p2`` must keep ``p2 T / M_kk`` at
    most :data:`MAX_P2_RATIO` (a rule, checked before simulating).
    """
    #: Virtual-control gain P1 (1/s): V = Qd_d + P1 sigma(E); null: ``p1_ratio / T``.
    p1: list[float] | None = None
    #: Filtered-error gain P2 (N m s/rad): tau = P2 r + W^T Phi; null: ``p2_ratio M_kk / T``.
    p2: list[float] | None = None
    #: ``P1 T`` and ``P2 T / M_kk`` of the derived gains (T: the control period).
    p1_ratio: float = 0.15
    p2_ratio: float = 0.6
    #: Barrier half-width iota (rad): the transformed error diverges as |E| -> iota.
    iota: list[float] = field(default_factory=lambda: [0.02] * 6)
    #: In discrete time |E| is clipped to this fraction of iota.
    barrier_clip: float = 0.99
    #: The barrier's steepest, as the joint loop's natural frequency times the period,
    #: ``omega_n T = T sqrt(P2 P1 sigma' / M_kk)``: beyond the error where the slope sigma'
    #: reaches it, sigma goes on linearly (a discrete loop whose gain grows without bound
    #: near iota diverges once the error cannot be held inside it).  None: the plain clip.
    barrier_max_loop_gain: float | None = 1.4
    #: That slope per joint; null: derived by :func:`resolve_gains` from the above.
    barrier_max_slope: list[float] | None = None
    #: Gaussian nodes (the constant node, if any, comes on top).
    n_centres: int = 48
    #: Node width = width_factor * median distance between neighbouring centres (normalized).
    width_factor: float = 2.0
    #: Smallest node width (normalized units), for trajectories that barely move.
    min_width: float = 0.5
    #: Add a constant node (the paper's "global bias" network).
    bias_node: bool = True
    #: Floors of the normalization half-ranges of q (rad), Qd_d (rad/s), Qdd_d (rad/s^2).
    min_half_range: list[float] = field(default_factory=lambda: [0.05, 0.05, 0.2])
    #: Trajectory samples used to place the centres (subsampled evenly).
    placement_samples: int = 4000
    #: Adaptation bandwidth gamma (1/s): L_k = gamma * P2_k / max|Phi|^2, so that one step
    #: changes the network torque by at most gamma dt times the proportional torque P2 r
    #: (the P2-normalized form of "L dt |Phi|^2 < 1"; requires gamma dt < 1).
    adaptation_bandwidth: float = 100.0
    #: ... but at most this fraction of the velocity loop's bandwidth ``min_k P2_k / M_kk``
    #: (:func:`resolve_gains` applies it): the adaptation acts as an integral on r, and an
    #: integral near the loop's crossover takes its phase margin (docs/DESIGN.md, "Gains").
    adaptation_loop_ratio: float = 0.25
    #: ... and at most this over the control period T (``gamma T``, with the latency's gain
    #: factor): a cap for given gains; the derived ones stay below it.
    max_adaptation_per_period: float = 0.4
    #: Leak rate L_k delta_bar_k (1/s) of the delta-modification when it is on.
    leak_rate: float = 10.0
    #: Switching thresholds W_bar_k on |W_k| (adaptive controller only), N m.  Null: derived
    #: for the trajectory (:func:`ideal_weight_bound`: ``w_bar_ratio`` times the norm of the
    #: weights that reproduce the nominal model's inverse dynamics along it, the bound on
    #: the ideal weights the switching delta-modification assumes); a controller built
    #: with null thresholds falls back to the effort limits (which the weights never reach).
    w_bar: list[float] | None = None
    w_bar_ratio: float = 1.25
    #: Output torque saturation (N m).
    effort_limits: list[float] = field(default_factory=lambda: list(UR5_EFFORT_LIMITS))
    #: Latency compensation (a Smith-predictor-like state prediction): with measurements
    #: ``measurement_age_s`` old (the sensing profile's latency), the controller predicts the
    #: measured state forward to now from the torques it has itself commanded since
    #: (:class:`StatePredictor`), and the gains are those of the loop's *residual* delay
    #: (:func:`latency_gain_factor` of ``compensated_delay_cycles``) instead of the full one.
    #: Null in a scenario: the sensing profile's
    #: (:data:`~fmil_drake.io.settings.PROFILE_CONTROLLER`: on under e-series and cb3,
    #: nothing to compensate under ideal); a controller built with null does not predict.
    #: The prediction's model is the mass matrix scheduled along the plan
    #: (``predictor_knot_spacing_s``): the start pose's alone is not enough over a drawing.
    latency_compensation: bool | None = None
    #: The delay (control periods) the gains must still tolerate with the prediction on: what
    #: the prediction's model leaves uncompensated (the coupling of the joints' inertia, the
    #: network's error); 0 keeps the zero-latency gains.
    compensated_delay_cycles: float = 0.0
    #: With the compensation on: spacing (s) of the knots at which the prediction's mass
    #: matrix is scheduled along the planned joint trajectory (the loop's model at the planned
    #: configuration, :class:`StatePredictor`); null: the start pose's mass matrix throughout.
    #: On the default 30 s drawing it removes the shoulder's torque bursts of the start pose's
    #: model (e-series; CB3 no longer goes unstable; docs/RESULTS.md).
    predictor_knot_spacing_s: float | None = 0.1


#: Largest ``P2_k T / M_kk`` accepted (the explicit velocity loop is unstable at 2): 0.4 is the
#: default, 0.6 was tested at 2 ms, 0.8 made the light wrist oscillate there.
MAX_P2_RATIO = 0.65


def inertia_scaled_p2(mass_matrix_diagonal, time_step: float, ratio: float = 0.4) -> np.ndarray:
    """``P2_k = ratio * M_kk / T``: velocity-loop gains a fixed fraction of the discrete
    stability limit ``P2 T / M_kk < 2`` of an explicit velocity feedback."""
    return ratio * np.asarray(mass_matrix_diagonal, float) / time_step


def latency_gain_factor(latency_cycles: float) -> float:
    """How much of the zero-latency gains a loop with ``d`` periods of measurement latency
    keeps: ``1 / (2 d + 1)``.  The velocity loop crosses over near ``P2 / M = p2_ratio / T``;
    its delay is d periods of measurement plus half a period of command hold, so its phase lag
    there is ``p2_ratio (d + 1/2)``.  Keeping that at the zero-latency value (``p2_ratio / 2``,
    tested stable at 1, 2 and 8 ms) divides the gains by ``2 d + 1``: 1/3 at the profiles'
    one period (0.5, the scalar bound of x+ = x - a x_{k-1}, went unstable: the arm's inertia
    coupling makes a wrist's effective inertia 1 / (M^-1)_kk up to 1.5x smaller than M_kk)."""
    return 1.0 / (2 * float(latency_cycles) + 1)


def resolve_gains(config: RBFNNConfig, mass_matrix_diagonal, period: float,
                  latency_cycles: int = 0) -> RBFNNConfig:
    """A copy of ``config`` with ``p1``/``p2`` derived where null, for the control ``period``,
    the measurement latency (``latency_cycles`` periods: the derived ``p2`` and the limit on a
    given one shrink by :func:`latency_gain_factor`, and so does the adaptation bandwidth) and
    the model's mass-matrix diagonal at the start pose, and the adaptation bandwidth
    capped at ``adaptation_loop_ratio`` times the velocity loop's bandwidth
    ``min_k P2_k / M_kk`` (and ``max_adaptation_per_period / period``).  Raises
    :class:`~fmil_drake.errors.InputError` naming ``rbfnn.p2`` when given gains break
    ``P2_k T / M_kk <= MAX_P2_RATIO`` (or ``rbfnn.p1`` when ``P1 T >= 1``)."""
    from dataclasses import replace

    from ..errors import InputError
    M = np.asarray(mass_matrix_diagonal, float)
    n = len(M)
    if latency_cycles and config.latency_compensation:
        latency_cycles = min(float(config.compensated_delay_cycles), float(latency_cycles))
    delay = latency_gain_factor(latency_cycles)
    p1 = ([config.p1_ratio * delay / period] * n if config.p1 is None else list(config.p1))
    p2 = (list(inertia_scaled_p2(M, period, config.p2_ratio * delay)) if config.p2 is None
          else list(config.p2))
    if len(p1) != n or len(p2) != n:
        raise InputError(f"rbfnn.p1/p2: expected {n} values each")
    ratio = np.asarray(p2) * period / M / delay
    if ratio.max() > MAX_P2_RATIO:
        k = int(ratio.argmax())
        raise InputError(f"rbfnn.p2[{k}]: P2 x control period / M_kk = {ratio[k]:.2f} at the "
                         f"start pose, above {MAX_P2_RATIO} (the discrete velocity loop is "
                         "unstable at 2): lower it, or leave rbfnn.p2 null to derive it from "
                         f"the period ({period:g} s) and the model")
    if max(p1) * period >= 1.0:
        raise InputError(f"rbfnn.p1: P1 x control period = {max(p1) * period:.2f}, must be "
                         "below 1 (leave it null to derive it)")
    gamma = min(config.adaptation_bandwidth,
                config.max_adaptation_per_period * delay / period,
                config.adaptation_loop_ratio * float(np.min(np.asarray(p2) / M)))
    max_slope = config.barrier_max_slope
    if max_slope is None and config.barrier_max_loop_gain is not None:
        max_slope = list(config.barrier_max_loop_gain ** 2 * M
                         / (np.asarray(p2) * np.asarray(p1) * period ** 2))
    return replace(config, p1=p1, p2=p2, adaptation_bandwidth=gamma,
                   barrier_max_slope=max_slope)


def ideal_weight_bound(model, desired_samples: np.ndarray, config: RBFNNConfig,
                       max_samples: int = 1000) -> list[float]:
    """Switching thresholds W_bar_k: ``config.w_bar_ratio`` times the norm of the least-squares
    weights with which this controller's network reproduces the nominal ``model``'s
    free-space inverse dynamics tau = M Qdd_d + C Qd_d - tau_g along the desired trajectory
    (rows [Q_d, Qd_d, Qdd_d]), a floor of ``w_bar_ratio`` N m x 1 % of the effort limit per
    joint for joints that need almost nothing.  The switching delta-modification assumes
    such a bound on the ideal weights: the leak stays off while the weights stay within it."""
    X = np.asarray(desired_samples, float)
    n = X.shape[1] // 3
    if len(X) > max_samples:
        X = X[np.linspace(0, len(X) - 1, max_samples).astype(int)]
    floors = np.repeat(np.asarray(config.min_half_range, float), n)
    full = np.asarray(desired_samples, float)
    net = RBFNetwork.from_samples(full, config.n_centres, config.width_factor, config.min_width,
                                  floors, config.bias_node, config.placement_samples)
    ctx = model.CreateDefaultContext()
    tau = np.empty((len(X), n))
    from pydrake.multibody.tree import MultibodyForces
    forces = MultibodyForces(model)
    for i, row in enumerate(X):
        model.SetPositionsAndVelocities(ctx, np.concatenate([row[:n], row[n:2 * n]]))
        model.CalcForceElementsContribution(ctx, forces)
        tau[i] = model.CalcInverseDynamics(ctx, row[2 * n:], forces)
    Phi = net.phi_batch(X)              # the network's input (q, Qd_d, Qdd_d), q ~ Q_d
    W, *_ = np.linalg.lstsq(Phi, tau, rcond=1e-6)
    floor = 0.01 * np.asarray(config.effort_limits, float)
    return list(config.w_bar_ratio * np.maximum(np.linalg.norm(W, axis=0), floor))


def barrier_transform(E: np.ndarray, iota: np.ndarray, clip: float = 0.99,
                      knee: np.ndarray | None = None) -> np.ndarray:
    """sigma = E / cos^2(pi E^2 / (2 iota^2)), |E| clipped to ``clip * iota``; with ``knee``
    (per joint, :func:`barrier_knee`), linear beyond it at its slope there."""
    bound = clip * np.asarray(iota, float) if knee is None else np.asarray(knee, float)
    Ec = np.clip(E, -bound, bound)
    c = np.cos(0.5 * np.pi * (Ec / iota) ** 2)
    sigma = Ec / (c * c)
    if knee is not None:
        sigma = sigma + barrier_slope(bound, iota) * (E - Ec)
    return sigma


def barrier_slope(E: np.ndarray, iota: np.ndarray) -> np.ndarray:
    """dsigma/dE = sec^2(theta) (1 + 4 theta tan(theta)), theta = pi E^2 / (2 iota^2)."""
    theta = 0.5 * np.pi * (np.asarray(E, float) / iota) ** 2
    return (1.0 + 4.0 * theta * np.tan(theta)) / np.cos(theta) ** 2


def barrier_knee(iota: np.ndarray, max_slope: np.ndarray, clip: float) -> np.ndarray:
    """Per joint, the |E| where the barrier's slope reaches ``max_slope`` (at most
    ``clip * iota``; at least 0: a slope cap below 1 leaves no barrier)."""
    iota = np.asarray(iota, float)
    max_slope = np.broadcast_to(np.asarray(max_slope, float), iota.shape)
    lo, hi = np.zeros_like(iota), clip * iota
    for _ in range(60):                       # bisection: the slope grows monotonically
        mid = 0.5 * (lo + hi)
        steep = barrier_slope(mid, iota) > max_slope
        hi = np.where(steep, mid, hi)
        lo = np.where(steep, lo, mid)
    return np.where(barrier_slope(clip * iota, iota) <= max_slope, clip * iota, lo)


class RBFNetwork:
    """Gaussian RBF nodes on a normalized input, placed from samples of that input.

    ``phi(a) = [exp(-|(a - mid) / half - h_j|^2 / width^2)]_j`` (+ a constant 1 last when
    ``bias``).  :meth:`from_samples` sets ``mid``/``half`` from the samples' range (half-ranges
    floored by ``min_half``), centres ``h_j`` by farthest-point sampling of the normalized
    samples (deterministic; stops early when the samples are exhausted), and the width from
    the median nearest-neighbour distance of the centres.
    """

    def __init__(self, centres: np.ndarray, width: float, mid: np.ndarray, half: np.ndarray,
                 bias: bool):
        self.centres = np.ascontiguousarray(centres, float)   # (m, d), normalized units
        self.width = float(width)
        self.mid = np.asarray(mid, float)
        self.inv_half = 1.0 / np.asarray(half, float)
        self.bias = bool(bias)
        self._inv_w2 = 1.0 / self.width ** 2
        # |an - h|^2 / w^2 = |an|^2 / w^2 - (2 / w^2) h.an + |h|^2 / w^2: one mat-vec.
        self._C2 = 2.0 * self._inv_w2 * self.centres
        self._c0 = -self._inv_w2 * (self.centres ** 2).sum(axis=1)
        self._out = np.ones(self.num_nodes)
        self._an = np.empty(self.centres.shape[1])
        self._ex = np.empty(len(self.centres))

    @property
    def num_nodes(self) -> int:
        return len(self.centres) + int(self.bias)

    @classmethod
    def from_samples(cls, samples: np.ndarray, n_centres: int, width_factor: float,
                     min_width: float, min_half: np.ndarray, bias: bool,
                     max_samples: int = 4000) -> RBFNetwork:
        X = np.asarray(samples, float)
        if len(X) > max_samples:
            X = X[np.linspace(0, len(X) - 1, max_samples).astype(int)]
        lo, hi = X.min(axis=0), X.max(axis=0)
        mid = 0.5 * (lo + hi)
        half = np.maximum(0.5 * (hi - lo), min_half)
        Xn = (X - mid) / half
        chosen = [0]
        dist = np.linalg.norm(Xn - Xn[0], axis=1)
        while len(chosen) < n_centres:
            j = int(np.argmax(dist))
            if dist[j] < 1e-9:
                break
            chosen.append(j)
            dist = np.minimum(dist, np.linalg.norm(Xn - Xn[j], axis=1))
        C = Xn[chosen]
        if len(C) > 1:
            D = np.linalg.norm(C[:, None] - C[None], axis=2)
            np.fill_diagonal(D, np.inf)
            width = max(width_factor * float(np.median(D.min(axis=1))), min_width)
        else:
            width = min_width
        return cls(C, width, mid, half, bias)

    def phi(self, a: np.ndarray) -> np.ndarray:
        """Node activations at input ``a`` (d,). Returns an internal buffer: copy to keep."""
        an = self._an
        np.subtract(a, self.mid, out=an)
        an *= self.inv_half
        ex = self._ex
        np.dot(self._C2, an, out=ex)
        ex += self._c0
        ex -= self._inv_w2 * an.dot(an)
        np.minimum(ex, 0.0, out=ex)        # round-off of the expansion at a centre
        np.exp(ex, out=self._out[: len(ex)])
        return self._out

    def phi_batch(self, A: np.ndarray) -> np.ndarray:
        """Activations (N, num_nodes) for inputs A (N, d)."""
        An = (np.asarray(A, float) - self.mid) * self.inv_half
        d2 = ((An[:, None, :] - self.centres[None]) ** 2).sum(axis=2)
        out = np.exp(-d2 * self._inv_w2)
        if self.bias:
            out = np.hstack([out, np.ones((len(out), 1))])
        return out


class StatePredictor:
    """Latency compensation: the measured state predicted forward to now (a Smith predictor
    on the arm's linear model about the desired motion).

    A measurement ``age`` seconds old was taken before the last ``ceil(age / T)`` commands
    (control period T) acted; the oldest of them only for what remains of ``age`` past the
    others' whole periods.  Each command was meant to follow the desired acceleration; what it
    added to that (its feedback part ``f``) moves the velocity deviation ``u = v - Qd_d`` as

        M udot = f - Fv u          (M: the model's mass matrix, Fv: the joints' known
                                     viscous friction, which the arm's damping adds)

    which over a segment of length s with ``f`` held is exact: ``u+ = Phi u + Gamma f``,
    ``integral u = Psi u + Lambda f`` (one matrix exponential per segment length, at build
    time); the desired part moves as ``Qd_d s + Qdd_d s^2 / 2`` from the command's own desired
    velocity and acceleration.  The history of (f, Qd_d, Qdd_d) per command, oldest first, is
    the controller's discrete state.

    ``mass_matrix`` is one (n, n) matrix (e.g. the start pose's), or, with ``knot_times``
    (K,), one per knot (K, n, n): the mass matrix *scheduled* along a planned motion (the
    model's at the desired configuration of each knot time).  The maps of every knot are
    computed here; a prediction at time t uses those of the knot nearest to the middle of the
    predicted interval, ``t - age / 2`` (:meth:`knot`: a search on the knot times, nothing
    kept between calls).  What the model still misses (the mass matrix between knots and off
    the plan, friction beyond the viscous part, the network's error) is the residual the gains
    still see (``RBFNNConfig.compensated_delay_cycles``)."""

    def __init__(self, age_s: float, period_s: float, mass_matrix, viscous_friction=None,
                 knot_times=None):
        from scipy.linalg import expm
        if not age_s > 0:
            raise ValueError("StatePredictor: the measurement age must be positive")
        M = np.asarray(mass_matrix, float)
        if knot_times is None:
            M = np.atleast_2d(M)[None]
            times = np.zeros(1)
        else:
            times = np.asarray(knot_times, float).reshape(-1)
            if M.ndim != 3 or len(M) != len(times) or len(times) == 0:
                raise ValueError("StatePredictor: knot_times (K,) needs mass matrices (K, n, n)")
            if np.any(np.diff(times) <= 0):
                raise ValueError("StatePredictor: knot_times must increase")
        K, n = M.shape[0], M.shape[1]
        Fv = (np.zeros(n) if viscous_friction is None
              else np.maximum(np.asarray(viscous_friction, float), 0.0))
        count = int(np.ceil(age_s / period_s - 1e-9))
        oldest = age_s - (count - 1) * period_s
        #: Segment lengths (s), oldest first; their sum is ``age_s``.
        self.segments = [oldest] + [period_s] * (count - 1)
        self.age_s = float(age_s)
        self.n = n
        #: The knots' times (s) and mass matrices (K = 1 without a schedule).
        self.knot_times = times
        self.mass_matrices = M.copy()
        # A prediction at t uses the knot nearest to t - age / 2: the boundaries between
        # neighbouring knots, shifted by the half age (searchsorted on them).
        self._bounds = 0.5 * (times[1:] + times[:-1]) + 0.5 * self.age_s
        Minv = np.linalg.inv(M)                                    # (K, n, n)
        Z = np.zeros((K, 3 * n, 3 * n))
        Z[:, :n, :n] = -Minv * Fv[None, None, :]
        Z[:, :n, n:2 * n] = np.eye(n)
        Z[:, n:2 * n, 2 * n:] = np.eye(n)
        per_length = {}
        for seg in sorted(set(self.segments)):
            E = expm(Z * seg)                                      # all knots at once
            Phi, Psi, Psi2 = E[:, :n, :n], E[:, :n, n:2 * n], E[:, :n, 2 * n:]
            per_length[seg] = tuple(np.ascontiguousarray(a) for a in
                                    (Phi, Psi @ Minv, Psi, Psi2 @ Minv))
        #: Per segment (oldest first): (Phi, Gamma, Psi, Lambda), each (K, n, n).
        self.maps = [per_length[seg] for seg in self.segments]

    @property
    def count(self) -> int:
        return len(self.segments)

    @property
    def scheduled(self) -> bool:
        return len(self.knot_times) > 1

    def knot(self, t: float) -> int:
        """The knot whose maps a prediction at time ``t`` uses (0 without a schedule)."""
        return int(np.searchsorted(self._bounds, t, side="right")) if self.scheduled else 0

    def predict(self, q: np.ndarray, v: np.ndarray, history: np.ndarray, t: float = 0.0
                ) -> tuple[np.ndarray, np.ndarray]:
        """(q, v) at time ``t``, from the measured ``q``, ``v`` (taken ``age_s`` before) and
        the (count, 3n) history rows [f, Qd_d, Qdd_d] of the commands since, oldest first."""
        n = self.n
        k = self.knot(t)
        q = np.array(q, float)
        v = np.asarray(v, float)
        for seg, (Phi, Gamma, Psi, Lam), row in zip(self.segments, self.maps, history):
            f, vd, ad = row[:n], row[n:2 * n], row[2 * n:]
            u = v - vd
            q += vd * seg + ad * (0.5 * seg * seg) + Psi[k] @ u + Lam[k] @ f
            v = vd + ad * seg + Phi[k] @ u + Gamma[k] @ f
        return q, v


class _RBFNNControllerBase(LeafSystem):
    """Shared implementation; see the module docstring. ``barrier``/``switching`` select the
    variant."""

    _barrier = True
    _switching = True

    def __init__(self, desired_samples: np.ndarray, config: RBFNNConfig | None = None,
                 time_step: float = 1e-3, with_feedforward: bool = False,
                 initial_weights: np.ndarray | None = None, measurement_age_s: float = 0.0,
                 mass_matrix=None, viscous_friction=None, mass_matrix_times=None):
        super().__init__()
        cfg = config or RBFNNConfig()
        samples = np.asarray(desired_samples, float)
        if samples.ndim != 2 or samples.shape[1] % 3:
            raise ValueError("desired_samples: expected shape (T, 3n) rows [Q_d, Qd_d, Qdd_d]")
        n = samples.shape[1] // 3
        self._n = n
        self._dt = float(time_step)
        self.config = cfg

        if cfg.p1 is None or cfg.p2 is None:
            raise ValueError("RBFNNConfig: p1/p2 are null; derive them first with "
                             "resolve_gains(config, mass_matrix_diagonal, period)")

        def per_joint(name):
            v = np.asarray(getattr(cfg, name), float)
            if v.shape != (n,):
                raise ValueError(f"RBFNNConfig.{name}: expected {n} values, got {v.shape}")
            return v

        self._p1 = per_joint("p1")
        self._p2 = per_joint("p2")
        self._iota = per_joint("iota")
        self._limit = per_joint("effort_limits")
        self._w_bar = (np.asarray(cfg.effort_limits, float) if cfg.w_bar is None
                       else per_joint("w_bar"))
        if not 0.0 < cfg.adaptation_bandwidth * self._dt < 1.0:
            raise ValueError("RBFNNConfig.adaptation_bandwidth: need 0 < gamma * dt < 1, got "
                             f"{cfg.adaptation_bandwidth * self._dt:g}")
        if not 0.0 < cfg.barrier_clip < 1.0:
            raise ValueError("RBFNNConfig.barrier_clip: must be in (0, 1)")

        # Network on A = (q, Qd_d, Qdd_d), placed from the desired trajectory (q ~ Q_d).
        floors = np.repeat(np.asarray(cfg.min_half_range, float), n)
        self.network = RBFNetwork.from_samples(
            samples, cfg.n_centres, cfg.width_factor, cfg.min_width, floors, cfg.bias_node,
            cfg.placement_samples)
        m = self.network.num_nodes
        self._m = m
        phi_sq_max = float((self.network.phi_batch(samples[:: max(1, len(samples) // 2000)])
                            ** 2).sum(axis=1).max())
        #: Learning rates L_k and leak gains delta_bar_k of the paper's Eq. 40.
        self.learning_rate = cfg.adaptation_bandwidth * self._p2 / phi_sq_max
        self.delta_bar = cfg.leak_rate / self.learning_rate
        self._dtL = self._dt * self.learning_rate
        self._leak_div_on = 1.0 / (1.0 + self._dt * cfg.leak_rate)

        self.state_input = self.DeclareVectorInputPort("state", 2 * n)
        self.desired_input = self.DeclareVectorInputPort("desired", 3 * n)
        self.feedforward_input = (self.DeclareVectorInputPort("feedforward", n)
                                  if with_feedforward else None)
        w0 = np.zeros(n * m) if initial_weights is None else np.asarray(initial_weights, float)
        if w0.shape != (n * m,):
            raise ValueError(f"initial_weights: expected {n * m} values")
        self._w_index = self.DeclareDiscreteState(w0)
        self._tau_index = self.DeclareDiscreteState(n)
        # Per joint: how often the leak switched on, updates with it on, and whether it is on.
        self._leak_index = self.DeclareDiscreteState(3 * n)
        #: Latency compensation (``measurement_age_s`` > 0, ``mass_matrix`` given and the
        #: config's ``latency_compensation``); its history of commands is discrete state.
        #: ``mass_matrix``: one (n, n), or with ``mass_matrix_times`` (K,) a schedule (K, n, n)
        #: along the planned motion (:class:`StatePredictor`).
        self.predictor = (StatePredictor(measurement_age_s, self._dt, mass_matrix,
                                         viscous_friction, mass_matrix_times)
                          if cfg.latency_compensation and measurement_age_s > 0
                          and mass_matrix is not None else None)
        if self.predictor is not None:
            self._pred_index = self.DeclareDiscreteState(self.predictor.count * 3 * n)
        self.DeclareInitializationDiscreteUpdateEvent(self._initialize)
        self.DeclarePeriodicDiscreteUpdateEvent(self._dt, 0.0, self._update)
        # The same step on demand (CalcForcedDiscreteVariableUpdate: tests, manual stepping).
        self.DeclareForcedDiscreteUpdateEvent(self._update)
        self.torque_output = self.DeclareStateOutputPort("torque", self._tau_index)
        self.weights_output = self.DeclareStateOutputPort("weights", self._w_index)
        #: [switches on (n), updates with the leak on (n), leak on now (n)].
        self.leak_output = self.DeclareStateOutputPort("leak", self._leak_index)

        # Hot-path buffers (scratch only: nothing here outlives one callback).
        self._a = np.empty(3 * n)
        self._r = np.zeros(n)
        self._e = np.zeros(n)
        self._c = np.zeros(n)
        capped = cfg.barrier_max_slope is not None
        self._bound = (barrier_knee(self._iota, per_joint("barrier_max_slope"),
                                    cfg.barrier_clip) if capped
                       else cfg.barrier_clip * self._iota)
        self._knee_slope = barrier_slope(self._bound, self._iota) if capped else None
        self._e_raw = np.zeros(n)
        self._barrier_k = 0.5 * np.pi / self._iota ** 2
        self._w_bar_sq = self._w_bar ** 2
        self._w_new = np.zeros((n, m))
        self._w_new_flat = self._w_new.reshape(-1)      # a view

    # ------------------------------------------------------------------ law
    @property
    def w_bar(self) -> np.ndarray:
        """The switching thresholds W_bar_k in use (N m)."""
        return self._w_bar.copy()

    @property
    def period_s(self) -> float:
        """The update period (s)."""
        return self._dt

    @property
    def num_nodes(self) -> int:
        """Nodes per joint network (shared centres; the constant node included)."""
        return self._m

    def transformed_error(self, E: np.ndarray) -> np.ndarray:
        if self._barrier:
            return barrier_transform(E, self._iota, self.config.barrier_clip,
                                     None if self._knee_slope is None else self._bound)
        return E

    def _signals(self, context: Context) -> tuple[np.ndarray, np.ndarray]:
        """phi(A) and r for this context's inputs (internal buffers: copy to keep)."""
        x = self.state_input.Eval(context)
        d = self.desired_input.Eval(context)
        n = self._n
        if self.predictor is not None:                         # the state now, predicted
            hist = context.get_discrete_state(self._pred_index).get_value()
            qp, vp = self.predictor.predict(x[:n], x[n:], hist.reshape(-1, 3 * n),
                                            context.get_time())
            x = np.concatenate([qp, vp])
        e = self._e
        np.subtract(d[:n], x[:n], out=e)                       # E = Q_d - q
        if self._barrier:                                      # sigma(E), in place
            if self._knee_slope is not None:
                self._e_raw[:] = e
            np.minimum(e, self._bound, out=e)
            np.maximum(e, -self._bound, out=e)
            c = self._c
            np.multiply(e, e, out=c)
            c *= self._barrier_k                               # pi / (2 iota^2)
            np.cos(c, out=c)
            c *= c
            if self._knee_slope is not None:                   # + slope (E - E_knee)
                c2 = self._e_raw
                c2 -= e
                e /= c
                c2 *= self._knee_slope
                e += c2
            else:
                e /= c
        r = self._r
        np.multiply(self._p1, e, out=r)
        r += d[n:2 * n]
        r -= x[n:]                                             # r = Qd_d + P1 sigma - v
        a = self._a
        a[:n] = x[:n]
        a[n:] = d[n:]
        return self.network.phi(a), r

    def _weights(self, context: Context) -> np.ndarray:
        """(n, m) view: row k is W_k."""
        return context.get_discrete_state(self._w_index).get_value().reshape(self._n, self._m)

    def torque(self, context: Context, phi: np.ndarray, r: np.ndarray) -> np.ndarray:
        """``P2 r + W^T phi (+ feedforward)`` with this context's weights, saturated."""
        return self._torque(context, self._weights(context), phi, r)

    def _torque(self, context: Context, W: np.ndarray, phi: np.ndarray,
                r: np.ndarray) -> np.ndarray:
        tau = W @ phi
        tau += self._p2 * r
        if self.feedforward_input is not None:
            tau += self.feedforward_input.Eval(context)
        if self.predictor is not None:      # the feedback part, as the saturation leaves it
            self._fb = self._p2 * r + (np.clip(tau, -self._limit, self._limit) - tau)
        np.minimum(tau, self._limit, out=tau)
        np.maximum(tau, -self._limit, out=tau)
        return tau

    def _initialize(self, context: Context, discrete_state: DiscreteValues) -> None:
        phi, r = self._signals(context)
        discrete_state.set_value(self._tau_index, self.torque(context, phi, r))

    def leak_active(self, W: np.ndarray) -> np.ndarray:
        """Per joint: is the delta-modification on for weights W (n, m)?"""
        if not self._switching:
            return np.ones(self._n, bool)
        return (W * W).sum(axis=1) >= self._w_bar_sq     # (einsum costs 10 us more here)

    def _update(self, context: Context, discrete_state: DiscreteValues) -> None:
        phi, r = self._signals(context)
        state = context.get_discrete_state()            # (one read of each group)
        W = state.value(self._w_index).reshape(self._n, self._m)
        discrete_state.set_value(self._tau_index, self._torque(context, W, phi, r))
        on = self.leak_active(W)
        W_new = self._w_new
        np.multiply((self._dtL * r)[:, None], phi[None, :], out=W_new)     # outer product
        W_new += W                     # W + dt L phi r, then the semi-implicit leak:
        if on.any():
            W_new[on] *= self._leak_div_on
        discrete_state.set_value(self._w_index, self._w_new_flat)
        if self.predictor is not None:      # this command joins the history
            hist = context.get_discrete_state(self._pred_index).get_value()
            d = self.desired_input.Eval(context)
            n = self._n
            new_hist = np.empty_like(hist)
            new_hist[:-3 * n] = hist[3 * n:]
            new_hist[-3 * n:-2 * n] = self._fb
            new_hist[-2 * n:] = d[n:]
            discrete_state.set_value(self._pred_index, new_hist)
        leak = state.value(self._leak_index)
        n = self._n
        was = leak[2 * n:] > 0.5
        if on.any() or was.any():       # (else the counters and flags stay as they are)
            new = leak.copy()
            new[:n] += on & ~was
            new[n:2 * n] += on
            new[2 * n:] = on
            discrete_state.set_value(self._leak_index, new)


class AdaptiveRBFNNController(_RBFNNControllerBase):
    """The paper's adaptive RBFNN controller: tan-type barrier error transform and switching
    (discontinuous) delta-modification, leak on only while ``|W_k| >= W_bar_k``.

    ``desired_samples`` (T, 3n): rows ``[Q_d, Qd_d, Qdd_d]`` of the trajectory to be tracked
    (e.g. :meth:`fmil_drake.world.trajectory.JointTrajectory.samples`); they set the network's
    normalization and centres.  ``time_step``: the update period (the plant's).
    """
    _barrier = True
    _switching = True


class ConventionalRBFNNController(_RBFNNControllerBase):
    """Conventional RBFNN controller (paper Fig. 6d): linear error (``sigma = E``) and a fixed
    delta-modification (leak always on).  Same ports, gains and network as the adaptive one."""
    _barrier = False
    _switching = False


class AdaptiveRBFNNWithoutBarrier(AdaptiveRBFNNController):
    """Ablation (benchmarks, tests): the adaptive controller with the linear error
    (``sigma = E``), the switching delta-modification kept."""
    _barrier = False


class AdaptiveRBFNNWithoutSwitching(AdaptiveRBFNNController):
    """Ablation (benchmarks, tests): the adaptive controller with its leak always on (a fixed
    delta-modification), the barrier kept.  (The other way off, a leak never on, is the
    adaptive controller with infinite thresholds ``w_bar``.)"""
    _switching = False
