"""Adaptive RBFNN joint controller (paper Sec. 3.2, Eq. 32-40) and its conventional variant.

Both are Drake ``LeafSystem``s with the same ports and run at the robot controller's period
``control.period_s`` (null: the sensing profile's, 2 ms under e-series; the plant steps at
1 ms):

- inputs ``state`` (2n: q, v; the plant's state output), ``desired`` (3n: Q_d, Qd_d, Qdd_d;
  e.g. ``TrajectorySource(JointTrajectory.as_piecewise_polynomial())``) and, when built with
  ``with_feedforward=True``, ``feedforward`` (n, a torque added before saturation, e.g.
  ``J^T F_d`` from a force layer; Drake input ports have no default value, hence the flag);
- outputs ``torque`` (n, saturated to the effort limits), ``weights`` (the network weights,
  the discrete state, joint-major: ``weights[k * m + j]`` is node j's weight of joint k) and
  ``leak`` (3n: per joint, how often the delta-modification switched on, the updates with it
  on, and whether it is on now).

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
initial state, so the arm is not dropped for one period at t = 0.  The update's arithmetic is one
compiled loop (:func:`._step_kernels.rbfnn_step`); the ports and the state stay here.

Latency compensation (built with ``measurement_age_s`` > 0 and a ``mass_matrix``, and
``latency_compensation`` on): a measured state that is ``measurement_age_s`` old is first
predicted forward to the instant the new command starts to act, from the commands sent since
(:class:`StatePredictor`, their history in the Context), and the control law above runs on
the prediction; the gains are then those of the residual delay (``compensated_delay_cycles``).

The parts, one concept per module (all re-exported here, the old import path):
:mod:`.rbfnn_config` (:class:`RBFNNConfig`), :mod:`.rbfnn_gains` (the gain design),
:mod:`.rbfnn_barrier` (the error transform), :mod:`fmil_drake.learning.rbf_network` (the
network, numpy only), :mod:`.state_predictor` (the latency compensation).
"""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import Context, DiscreteValues, LeafSystem

from ..learning.rbf_network import RBFNetwork
from ._step_kernels import rbfnn_step
from .rbfnn_barrier import barrier_knee, barrier_slope, barrier_transform
from .rbfnn_config import UR5_EFFORT_LIMITS, RBFNNConfig
from .rbfnn_gains import (
    MAX_P2_RATIO,
    ideal_weight_bound,
    inertia_scaled_p2,
    latency_gain_factor,
    resolve_gains,
)
from .state_predictor import StatePredictor

__all__ = [
    "AdaptiveRBFNNController",
    "ConventionalRBFNNController",
    "AdaptiveRBFNNWithoutBarrier",
    "AdaptiveRBFNNWithoutSwitching",
    # Re-exported from the modules above (this module's old contents).
    "MAX_P2_RATIO",
    "RBFNNConfig",
    "RBFNetwork",
    "StatePredictor",
    "UR5_EFFORT_LIMITS",
    "barrier_knee",
    "barrier_slope",
    "barrier_transform",
    "ideal_weight_bound",
    "inertia_scaled_p2",
    "latency_gain_factor",
    "resolve_gains",
]


class _RBFNNControllerBase(LeafSystem):
    """Shared implementation; see the module docstring. ``barrier``/``switching`` select the
    variant."""

    _barrier = True
    _switching = True

    def __init__(
        self,
        desired_samples: np.ndarray,
        config: RBFNNConfig | None = None,
        time_step: float = 1e-3,
        with_feedforward: bool = False,
        initial_weights: np.ndarray | None = None,
        measurement_age_s: float = 0.0,
        mass_matrix=None,
        viscous_friction=None,
        mass_matrix_times=None,
    ):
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
            raise ValueError(
                "RBFNNConfig: p1/p2 are null; derive them first with "
                "resolve_gains(config, mass_matrix_diagonal, period)"
            )

        def per_joint(name):
            v = np.asarray(getattr(cfg, name), float)
            if v.shape != (n,):
                raise ValueError(f"RBFNNConfig.{name}: expected {n} values, got {v.shape}")
            return v

        self._p1 = per_joint("p1")
        self._p2 = per_joint("p2")
        self._iota = per_joint("iota")
        self._limit = per_joint("effort_limits")
        self._w_bar = (
            np.asarray(cfg.effort_limits, float) if cfg.w_bar is None else per_joint("w_bar")
        )
        if not 0.0 < cfg.adaptation_bandwidth * self._dt < 1.0:
            raise ValueError(
                "RBFNNConfig.adaptation_bandwidth: need 0 < gamma * dt < 1, got "
                f"{cfg.adaptation_bandwidth * self._dt:g}"
            )
        if not 0.0 < cfg.barrier_clip < 1.0:
            raise ValueError("RBFNNConfig.barrier_clip: must be in (0, 1)")

        # Network on A = (q, Qd_d, Qdd_d), placed from the desired trajectory (q ~ Q_d).
        floors = np.repeat(np.asarray(cfg.min_half_range, float), n)
        self.network = RBFNetwork.from_samples(
            samples,
            cfg.n_centres,
            cfg.width_factor,
            cfg.min_width,
            floors,
            cfg.bias_node,
            cfg.placement_samples,
        )
        m = self.network.num_nodes
        self._m = m
        phi_sq_max = float(
            (self.network.phi_batch(samples[:: max(1, len(samples) // 2000)]) ** 2)
            .sum(axis=1)
            .max()
        )
        #: Learning rates L_k and leak gains delta_bar_k of the paper's Eq. 40.
        self.learning_rate = cfg.adaptation_bandwidth * self._p2 / phi_sq_max
        self.delta_bar = cfg.leak_rate / self.learning_rate
        self._dtL = self._dt * self.learning_rate
        self._leak_div_on = 1.0 / (1.0 + self._dt * cfg.leak_rate)

        self.state_input = self.DeclareVectorInputPort("state", 2 * n)
        self.desired_input = self.DeclareVectorInputPort("desired", 3 * n)
        self.feedforward_input = (
            self.DeclareVectorInputPort("feedforward", n) if with_feedforward else None
        )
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
        self.predictor = (
            StatePredictor(
                measurement_age_s, self._dt, mass_matrix, viscous_friction, mass_matrix_times
            )
            if cfg.latency_compensation and measurement_age_s > 0 and mass_matrix is not None
            else None
        )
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

        # The per-step law is one compiled loop (:func:`._step_kernels.rbfnn_step`); its
        # constants packed once, its outputs in scratch buffers (nothing outlives a callback).
        capped = cfg.barrier_max_slope is not None
        self._bound = (
            barrier_knee(self._iota, per_joint("barrier_max_slope"), cfg.barrier_clip)
            if capped
            else cfg.barrier_clip * self._iota
        )
        self._knee_slope = barrier_slope(self._bound, self._iota) if capped else None
        net = self.network
        self._gains = np.ascontiguousarray(
            [
                self._p1,
                self._p2,
                self._bound,
                self._knee_slope if capped else np.zeros(n),
                0.5 * np.pi / self._iota**2,
                self._limit,
                self._dtL,
                self._w_bar**2,
                np.full(n, self._leak_div_on),
            ]
        )
        self._modes = np.array(
            [
                (2 if capped else 1) if self._barrier else 0,
                int(self._switching),
                int(self.predictor is not None),
                int(with_feedforward),
                1,
                int(net.bias),
            ],
            np.int64,
        )
        self._modes_init = self._modes.copy()
        self._modes_init[4] = 0
        self._net_args = net.expansion
        self._tau = np.zeros(n)
        self._w_new = np.zeros(n * m)
        self._leak_new = np.zeros(3 * n)
        self._no_ff = np.zeros(n)
        if self.predictor is not None:
            self._hist_new = np.zeros(self.predictor.count * 3 * n)
        else:  # (unused placeholders of the kernel's types: the history is read-only)
            self._hist_new = np.zeros(0)
            self._no_A = np.zeros((0, 0))
            self._no_hist = np.zeros(0)
            self._no_hist.flags.writeable = False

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
            return barrier_transform(
                E,
                self._iota,
                self.config.barrier_clip,
                None if self._knee_slope is None else self._bound,
            )
        return E

    def _step(self, context: Context, state, modes: np.ndarray) -> bool:
        """The law on this context's inputs and ``state`` (its discrete values), into the
        scratch buffers; True when the leak counters changed (``modes``: the kernel's)."""
        x = self.state_input.Eval(context)
        d = self.desired_input.Eval(context)
        ff = (
            self._no_ff if self.feedforward_input is None else self.feedforward_input.Eval(context)
        )
        if self.predictor is not None:
            A, B = self.predictor.composed_maps(context.get_time())
            hist = state.value(self._pred_index)
        else:
            A = B = self._no_A
            hist = self._no_hist
        C2, c0, mid, inv_half, inv_w2 = self._net_args
        return rbfnn_step(
            x, d, ff, state.value(self._w_index), self._gains, C2, c0, mid, inv_half, inv_w2,
            modes, A, B, hist, self._tau, self._w_new, self._hist_new,
            state.value(self._leak_index), self._leak_new,
        )  # fmt: skip

    def _initialize(self, context: Context, discrete_state: DiscreteValues) -> None:
        self._step(context, context.get_discrete_state(), self._modes_init)
        discrete_state.set_value(self._tau_index, self._tau)

    def leak_active(self, W: np.ndarray) -> np.ndarray:
        """Per joint: is the delta-modification on for weights W (n, m)?"""
        if not self._switching:
            return np.ones(self._n, bool)
        return (W * W).sum(axis=1) >= self._w_bar**2

    def _update(self, context: Context, discrete_state: DiscreteValues) -> None:
        changed = self._step(context, context.get_discrete_state(), self._modes)
        discrete_state.set_value(self._tau_index, self._tau)
        discrete_state.set_value(self._w_index, self._w_new)
        if self.predictor is not None:  # this command joins the history
            discrete_state.set_value(self._pred_index, self._hist_new)
        if changed:  # (else the counters and flags stay as they are)
            discrete_state.set_value(self._leak_index, self._leak_new)


class AdaptiveRBFNNController(_RBFNNControllerBase):
    """The paper's adaptive RBFNN controller: tan-type barrier error transform and switching
    (discontinuous) delta-modification, leak on only while ``|W_k| >= W_bar_k``.

    ``desired_samples`` (T, 3n): rows ``[Q_d, Qd_d, Qdd_d]`` of the trajectory to be tracked
    (e.g. :meth:`fmil_drake.world.trajectory.JointTrajectory.samples`); they set the network's
    normalization and centres.  ``time_step``: the update period (the control period).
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
