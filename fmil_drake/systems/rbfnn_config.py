"""Settings of the RBFNN controllers (:mod:`.rbfnn_controller`): gains, barrier, network,
adaptation, saturation and latency compensation, one entry per joint where per joint."""

from __future__ import annotations

from dataclasses import dataclass, field

__all__ = ["RBFNNConfig", "UR5_EFFORT_LIMITS"]

#: UR5 (CB3) joint effort limits (N m), from Universal Robots' published joint limits.
UR5_EFFORT_LIMITS = [150.0, 150.0, 150.0, 28.0, 28.0, 28.0]


@dataclass
class RBFNNConfig:
    """Gains and network settings of the RBFNN controllers (SI units, one entry per joint).

    The gains derive from the control period T and the model (docs/DESIGN.md, "Gains";
    :func:`resolve_gains` in :mod:`.rbfnn_gains`): ``p2_k = p2_ratio M_kk / T`` with the
    mass-matrix diagonal at the start pose, keeping the explicit discrete velocity loop
    ``p2 T / M_kk`` far below its stability limit 2 even at the light wrist links, and
    ``p1 = p1_ratio / T``; under measurement latency both times :func:`latency_gain_factor`.
    Given explicitly, ``p2`` must keep ``p2 T / M_kk`` at most :data:`MAX_P2_RATIO` (a rule,
    checked before simulating).  The predictor: :class:`StatePredictor` in
    :mod:`.state_predictor`.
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
    #: configuration, :class:`StatePredictor`); null: the start pose's mass matrix throughout
    #: (docs/RESULTS.md: what the schedule changes).
    predictor_knot_spacing_s: float | None = 0.1
