"""Generalized-momentum observer: external joint torque and Cartesian tip force, no sensor.

Paper Sec. 2.1, Eq. (1)-(9).  With Drake's sign conventions the robot obeys

    M(q) vdot + C(q, v) v = tau_g(q) + tau + tau_ext,       tau_g = -g(q)

so the generalized momentum p = M(q) v evolves as pdot = tau + tau_g + C^T v + tau_ext
(using Mdot = C + C^T).  The observer keeps

    r = K (p - p(0) - integral(tau + tau_g + C^T v + r) dt)    =>   rdot = K (tau_ext - r),

a first-order filter of the true external torque with time constant 1/k_i per joint
(the paper's Eq. 9: r -> tau_ext as K grows).

Computation choices (docs/DESIGN.md, "Momentum observer"):

* **C^T v without a Coriolis matrix.**  Drake has no C(q, v) API.  Over one step the
  observer needs only the *integral* of C^T v = Mdot v - C v, and the Mdot part integrates to
  a difference of the mass matrices at the step's two ends:

      integral(Mdot v) dt  ~=  (M_k - M_{k-1}) (v_k + v_{k-1}) / 2        (error O(dt^3))

  so each update costs one ``CalcMassMatrix`` (kept for the next step; it also gives
  p_k = M_k v_k) plus ``CalcBiasTerm`` (C v) and ``CalcGravityGeneralizedForces``, all at
  one set of positions.  (A central difference of M along v gives C^T v itself, at twice the
  mass-matrix calls; :func:`coriolis_transpose_v` keeps it for checks.)
* **Discretization at the plant period.**  The applied torque is zero-order held by the
  discrete plant, so its integral is exact: dt * tau_{k-1}.  The rest is integrated with the
  trapezoidal rule: the mass-matrix difference above with the mean velocity, (tau_g - C v)
  and the feedback r at both ends.  r_k appears on both sides and is solved for exactly,
  r_k = (I + K dt/2)^-1 K (...), which is unconditionally stable (pole
  (1 - k dt/2)/(1 + k dt/2)) where explicit Euler needs k dt < 2.
  ``integration="euler"`` follows Drake's own discrete step instead: (tau_g - C v) and r at
  the step's start and the mass-matrix difference with the *end* velocity, which is the
  semi-implicit Euler step of the simulated plant exactly (more faithful to this simulator,
  less to a continuous robot).
* **Inputs and timing.**  The plant state and the torque the plant *really* applied
  (``get_net_actuation_output_port``: the discrete plant clamps to effort limits).  With
  Drake's sampled output ports (``use_sampled_output_ports``, on in ``scene.add_scene``),
  evaluated inside a discrete update at t_k these ports report the plant's step k -> k+1: the
  state *after* it, x_{k+1}, and the torque applied *during* it, tau_k (measured in Drake 1.51;
  at the initialization event the state is x_0).  So the initialization records p(0) from x_0
  and every update, starting at t_0, integrates exactly the step whose end state it sees; the
  observer runs at the plant's own period and offset (a shifted offset drifts apart in floating
  point and breaks the lock-step).
* **Model.**  Any robot-only plant with the same joints: pass a model with mass errors
  (``scene.make_plant_model(cell, mass_scale)``) for robustness studies.
* **Tip force.**  F = (J J^T + mu^2 I)^-1 J tau_ext with J the pen-tip translational Jacobian
  (the force the environment applies at the tip, world frame), damped least squares with
  mu^2 = mu_max^2 (1 - (s_min / s_thr)^2) only where the smallest singular value s_min of J
  falls below s_thr.

Per update the arithmetic (the integration, the friction compensation, the tip-force solve)
is one compiled loop (:mod:`._step_kernels`, numba): as numpy calls on 6-vectors it costs
more than the multibody calls.

Outputs are discrete state (no direct feedthrough): an observer -> controller -> plant loop
has no algebraic loop.  The output at t_k is the estimate for the plant state at t_k.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import Frame, JacobianWrtVariable
from pydrake.systems.framework import Context, DiscreteValues, LeafSystem


@dataclass
class ObserverConfig:
    #: Observer gains k_i (1/s), one per joint: time constant 1/k_i (6.7 ms; chosen by the
    #: sweep in docs/RESULTS.md: faster follows the pressing force better, slower rejects
    #: velocity noise better).
    gains: list[float] = field(default_factory=lambda: [150.0] * 6)
    #: "trapezoidal" or "euler" (see the module docstring).
    integration: str = "trapezoidal"
    #: Damped least squares of the tip force: damping mu_max (m) below singular value s_thr (m).
    max_damping: float = 0.02
    singular_threshold: float = 0.05


def coriolis_transpose_v(
    model: MultibodyPlant, context: Context, q: np.ndarray, v: np.ndarray, step: float = 1e-6
) -> np.ndarray:
    """C(q, v)^T v of ``model`` at (q, v): Mdot v - C v, with Mdot a central difference of
    ``CalcMassMatrix`` along v (``step`` rad).  ``context`` is scratch, left at (q, v).

    Not on the observer's hot path (it integrates Mdot v as a mass-matrix difference); kept
    to check that discretization and for analysis."""
    speed = math.sqrt(float(v @ v))
    model.SetPositionsAndVelocities(context, np.concatenate([q, v]))
    if speed == 0.0:
        return np.zeros_like(v)
    Cv = model.CalcBiasTerm(context)
    d = v * (step / speed)
    model.SetPositions(context, q + d)
    M_plus = model.CalcMassMatrix(context)
    model.SetPositions(context, q - d)
    M_minus = model.CalcMassMatrix(context)
    model.SetPositionsAndVelocities(context, np.concatenate([q, v]))
    return (M_plus - M_minus) @ v * (speed / (2.0 * step)) - Cv


def smallest_eigenvalue_sym3(A: np.ndarray) -> float:
    """Smallest eigenvalue of a symmetric 3x3 matrix (closed form, no LAPACK call; compiled:
    :func:`._step_kernels.smallest_eigenvalue_sym3`)."""
    from ._step_kernels import smallest_eigenvalue_sym3 as kernel

    A = np.asarray(A, float)
    return float(kernel(A[0, 0], A[1, 1], A[2, 2], A[0, 1], A[1, 2], A[0, 2]))


def damped_tip_force(
    J: np.ndarray, tau: np.ndarray, max_damping: float, singular_threshold: float
) -> np.ndarray:
    """F with J^T F ~= tau: (J J^T + mu^2 I)^-1 J tau, mu > 0 only near singularities.

    ``J`` is the 3 x n translational Jacobian; mu^2 = mu_max^2 (1 - (s_min / s_thr)^2) when the
    smallest singular value s_min of J is below s_thr, else 0.  The eigenvalue is computed only
    when a cheap bound (lambda_min >= det / (trace / 2)^2) cannot rule the damping out, and the
    3x3 solve uses the adjugate (compiled: :func:`._step_kernels.tip_force`, which the
    observer's step calls).
    """
    from ._step_kernels import tip_force

    out = np.empty(3)
    tip_force(
        np.asarray(J, float),
        np.asarray(tau, float),
        float(max_damping),
        float(singular_threshold),
        out,
    )
    return out


class MomentumObserver(LeafSystem):
    """External joint torque and pen-tip force from q, v and the applied torque.

    Inputs: ``state`` ([q; v], 2n), ``applied_torque`` (n).
    Outputs: ``external_torque`` (n, the estimate r), ``tip_force`` (3, world frame, force the
    environment applies at ``tip_frame``).
    ``model`` is a finalized robot-only plant (same joints as the simulated robot).
    """

    def __init__(
        self,
        model: MultibodyPlant,
        tip_frame: Frame,
        config: ObserverConfig,
        time_step: float,
        friction=None,
    ):
        super().__init__()
        #: Joint friction compensation (a :class:`~fmil_drake.world.sensing.FrictionModel` or
        #: None): its torque at the step's mean measured velocity is added to the measured motor
        #: torque, so friction does not show up as external torque.
        self.friction = friction
        if config.integration not in ("trapezoidal", "euler"):
            raise ValueError(
                f"ObserverConfig.integration: expected 'trapezoidal' or 'euler', "
                f"got {config.integration!r}"
            )
        n = model.num_velocities()
        if len(config.gains) != n:
            raise ValueError(f"ObserverConfig.gains: expected {n} gains, got {len(config.gains)}")
        self._model = model
        self._ctx = model.CreateDefaultContext()
        self._tip = tip_frame
        self._world = model.world_frame()
        self._n = n
        self._dt = float(time_step)
        self._K = np.asarray(config.gains, float)
        self._cfg = config
        self._max_damping = float(config.max_damping)
        self._singular_threshold = float(config.singular_threshold)
        self._trapezoid = config.integration == "trapezoidal"
        # Trapezoid: r_k = gain (p_k - rest), gain = K / (1 + K dt / 2) (the implicit r_k).
        self._gain = self._K / (1.0 + self._K * self._dt / 2.0)
        self._internal = np.zeros(3 * n + n * n)  # update buffers (no allocation per step)
        self._force = np.zeros(3)
        self._kV = JacobianWrtVariable.kV
        from ._step_kernels import observer_step

        self._step = observer_step
        self._friction_seen = self.friction
        self._friction_args = self._friction_terms()
        self._r = np.zeros(n)
        self._zero3 = np.zeros(3)
        self.state_input = self.DeclareVectorInputPort("state", 2 * n)
        self.applied_torque_input = self.DeclareVectorInputPort("applied_torque", n)
        # Three discrete state groups: r (the estimate); the integrator's memory
        # [I, u_prev, v_prev, M_prev] (I: the integral, starting at p(0); u = tau_g - C v, the
        # velocity and the row-major mass matrix of the last step's end state); the tip force.
        # The outputs are state output ports: served by Drake in C++, no Python call per
        # evaluation.
        self._r_group = self.DeclareDiscreteState(n)
        self._internal_group = self.DeclareDiscreteState(3 * n + n * n)
        self._force_group = self.DeclareDiscreteState(3)
        self.DeclareInitializationDiscreteUpdateEvent(self._initialize)
        self.DeclarePeriodicDiscreteUpdateEvent(self._dt, 0.0, self._update)
        self.external_torque_output = self.DeclareStateOutputPort("external_torque", self._r_group)
        self.tip_force_output = self.DeclareStateOutputPort("tip_force", self._force_group)

    # --- events -------------------------------------------------------------------------
    def _dynamics(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """M(q) and u = tau_g(q) - C(q, v) v at x = [q; v] (the scratch context is left at x)."""
        model, ctx = self._model, self._ctx
        model.SetPositionsAndVelocities(ctx, x)
        M = model.CalcMassMatrix(ctx)
        u = model.CalcGravityGeneralizedForces(ctx)
        u -= model.CalcBiasTerm(ctx)
        return M, u

    def _initialize(self, context: Context, xd: DiscreteValues) -> None:
        n = self._n
        x = self.state_input.Eval(context)
        M, u = self._dynamics(x)
        v = x[n:]
        xd.get_mutable_vector(self._r_group).SetZero()
        xd.get_mutable_vector(self._internal_group).SetFromVector(
            np.concatenate([M @ v, u, v, M.ravel()])
        )
        xd.get_mutable_vector(self._force_group).SetZero()

    def _friction_terms(self) -> tuple:
        """The friction model's arrays for the compiled step (:mod:`._step_kernels`)."""
        if self.friction is None:
            z = np.ones((2, self._n))
            return (False, np.zeros(self._n), z, z, np.zeros(self._n))
        return (True, *self.friction.terms())

    def _update(self, context: Context, xd: DiscreteValues) -> None:
        if self.friction is not self._friction_seen:  # (an attribute: set after building)
            self._friction_seen = self.friction
            self._friction_args = self._friction_terms()
        state = context.get_discrete_state()
        r_prev = state.value(self._r_group)
        old = state.value(self._internal_group)
        # The state at the end of the step, and the torque applied over it (sampled ports).
        x = self.state_input.Eval(context)
        tau = self.applied_torque_input.Eval(context)
        model, ctx = self._model, self._ctx
        model.SetPositionsAndVelocities(ctx, x)
        M = model.CalcMassMatrix(ctx)
        u = model.CalcGravityGeneralizedForces(ctx)
        u -= model.CalcBiasTerm(ctx)  # u = tau_g - C v (as _dynamics)
        J = model.CalcJacobianTranslationalVelocity(
            ctx, self._kV, self._tip, self._zero3, self._world, self._world
        )
        # The integration (module docstring), the friction compensation at the step's mean
        # velocity and the damped tip-force solve, in one compiled loop.
        internal, r, force = self._internal, self._r, self._force
        self._step(
            M,
            u,
            x,
            tau,
            r_prev,
            old,
            self._gain if self._trapezoid else self._K,
            self._dt,
            self._trapezoid,
            *self._friction_args,
            J,
            self._max_damping,
            self._singular_threshold,
            internal,
            r,
            force,
        )
        # (set_value(group, vector): one binding call per group, the cheapest write.)
        xd.set_value(self._r_group, r)
        xd.set_value(self._internal_group, internal)
        xd.set_value(self._force_group, force)


def tip_force_error_bound(
    J: np.ndarray,
    M: np.ndarray,
    tau_applied: np.ndarray,
    tau_ext: np.ndarray,
    tau_ext_rate: np.ndarray,
    mass_error: float,
    gain: float,
    v_std: float,
    n_sigma: float = 5.0,
) -> float:
    """Bound (N) on the raw tip-force error of an observer whose model masses are off.

    Derivation (docs/DESIGN.md, "Observer error bound"): if every mass and inertia of the
    model is (1 + e) times the true one, the model's M, C and g are (1 + e) times the true ones
    and the observer obeys rdot = K ((e) tau + (1 + e) tau_ext - r), so r - tau_ext tends to
    e (tau + tau_ext), a first-order low-pass of it.  Adding the lag of the first-order filter
    to a changing tau_ext (at most |tau_ext_rate| / k) and the velocity noise that enters r
    directly through p = M v (r ~ k M n_v, n_v ~ N(0, v_std^2), kept to ``n_sigma`` standard
    deviations), then mapping through the tip-force pseudo-inverse J^+ = (J J^T)^-1 J:

        |F_err| <= |J^+ e (tau + tau_ext)| + |J^+|_2 |tau_ext_rate| / k
                   + n_sigma k v_std |J^+ M|_2 sqrt(3).

    ``J`` (3 x n) and ``M`` (n x n) at the current configuration; the torques at the current
    sample.  (Noise on q enters through the gradient of gravity and is orders of magnitude
    smaller at encoder-level noise; it is not included.)
    """
    Jp = np.linalg.solve(J @ J.T, J)
    return float(
        np.linalg.norm(Jp @ (mass_error * (tau_applied + tau_ext)))
        + np.linalg.norm(Jp, 2) * np.linalg.norm(tau_ext_rate) / gain
        + n_sigma * gain * v_std * np.linalg.norm(Jp @ M, 2) * np.sqrt(3.0)
    )
