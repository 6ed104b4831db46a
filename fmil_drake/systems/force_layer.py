"""Hybrid force-motion layer in front of the joint controller (paper Sec. 3.2, Fig. 10b).

The adaptive RBFNN controller tracks joint positions very stiffly, so the pen's pressing force
is set by *where* the joint reference puts the tip relative to the board.  This layer moves the
joint reference along the board normal, by an offset delta (m, positive into the board), so
that the **estimated** pressing force (momentum observer + Kalman filter: no force sensor, no
ground truth in the loop) follows the skill's force profile; motion in the board plane and the
pen orientation are untouched:

    Q_ref = Q_d + g delta,      Qd_ref = Qd_d + g deltadot,      g = J^-1 [0; -n]

with J the 6x6 pen-tip Jacobian along the desired trajectory (precomputed at build time: a
pure translation of the tip along -n, no rotation).  The offset has a feed-forward and an
admittance part,

    delta = f_t / k + delta_i,
    deltadot_i = clip(K_f (f_t - f_hat), -v_max, v_max),   raised to v_search while no contact,

with f_t = max(f_d, f_touch) while drawing (a light touch keeps contact at the profile's ends),
k the contact stiffness the layer assumes (``nominal_stiffness_N_per_m``, a prior guess:
never the simulator's material), and f_hat the estimate's normal component.
While the estimate shows no contact the offset advances at ``search_speed``: the pen finds a
board that is nearer or further than assumed (paper Fig. 10, uncertain surface); before the
drawing starts it then holds the light touch f_touch.  Where the target asks for no contact
(f_t below ``contact_threshold_N``, possible with ``touch_force_N`` 0: a plug moving to its
socket) and the estimate shows none, the offset holds.  After the
drawing the pen retreats at the same speed.  The layer also outputs the feed-forward torque
J_v^T (-n f_d) of the pressing force, so the network does not have to learn the contact load.

``force_feedback = False`` gives plain position control of the skill's path (the Fig. 10a
baseline): the same scripted approach from the standoff to the assumed surface at
``search_speed``, then the path at the assumed surface plus the feed-forward compression, no
reaction to the force.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.systems.framework import (Context, Diagram, DiagramBuilder, DiscreteValues,
                                       LeafSystem)
from pydrake.systems.primitives import Adder


@dataclass
class ForceLayerConfig:
    #: React to the force estimate (false: plain position control of the path).
    force_feedback: bool = True
    #: Admittance gain K_f (m / (N s)): contact loop bandwidth K_f k_contact (48 rad/s for the
    #: pen with 1e-3).  Null in a scenario: the sensing profile's
    #: (:data:`~fmil_drake.io.settings.PROFILE_CONTROLLER`: 1e-3, e-series 5e-4); a layer
    #: built with null refuses (resolve it with ``Scenario.force_layer_config``).
    admittance_gain: float | None = None
    #: Fastest offset change (m/s).
    max_speed: float = 0.01
    #: Offset speed while searching for the board (no contact estimated), and while retreating:
    #: the observer needs a few ms to see the contact, so this sets the touch-down overshoot
    #: (about k_contact * speed * 7 ms: 1.7 N at 5 mm/s).
    search_speed: float = 0.005
    #: Light touch kept while drawing where the profile is below it (N): a pen must touch the
    #: board to draw, and below about 1 N stick-slip makes the contact chatter.
    touch_force_N: float = 1.0
    #: The estimate counts as contact above this (N).  Null: derived from the estimate's noise
    #: (:func:`contact_threshold`): ``contact_noise_sigmas`` standard deviations of the filtered
    #: estimate in free space, at least ``min_contact_threshold_N`` and at most
    #: ``touch_force_N`` (where that is above the minimum).
    contact_threshold_N: float | None = None
    #: The derived threshold's floor (N): the fixed threshold it replaces, kept where the
    #: estimate is quiet (``ideal``: no noise; the e-series' 0.10 N gives 0.30 N).
    min_contact_threshold_N: float = 0.3
    #: The derived threshold in standard deviations of the free-space estimate: a noise sample
    #: reads as contact with probability 0.13 % (one-sided Gaussian tail at 3 sigma), so the
    #: search is not held back by noise (at 0.3 N, 0.6 sigma of the CB3's 0.5 N, 27 % of the
    #: samples read as contact and the search touched the board 0.75 s later).
    contact_noise_sigmas: float = 3.0
    #: Search only after the estimate has shown no contact for this long (s): a brief dip
    #: (a bounce, the estimate's noise) must not start a search at full speed, which would
    #: make a touch-and-bounce limit cycle at light forces.
    search_delay_s: float = 0.05
    #: Start (and end) this far above the assumed board surface (m).
    standoff_m: float = 0.005
    #: After the drawing the tool lifts off over this time (s): the retreat's speed ramps up
    #: to ``search_speed`` and the force target's feed-forward depth fades out (as steps,
    #: the reference's velocity jumped by search_speed: a torque spike at the shoulder of
    #: 0.93-1.0 of its limit when a sponge at 20 mm/s lifted off).
    lift_time_s: float = 0.1
    #: Bound of the admittance offset (m): how far the real board may be from the assumed one.
    max_offset_m: float = 0.02
    #: Contact stiffness (N/m) of the feed-forward offset f_t / k: a prior guess, the order
    #: of a pen on a whiteboard, never read from the simulator's material (the contact there
    #: is 4.8e4 N/m).  The layer works without knowing it: a wrong k only scales the
    #: feed-forward, and the admittance's integral removes the rest (docs/RESULTS.md,
    #: "Sensing profiles": an online least-squares estimate from the loop's own data was
    #: tried and made tracking worse).
    nominal_stiffness_N_per_m: float = 2.0e4
    #: Use the contact stiffness measured by the press test of ``fmil-drake identify``
    #: (the identified model's ``contact.stiffness_N_per_m``) instead of the prior, where the
    #: sensing profile identifies its model (``sensing.friction_compensation: identified``).
    identified_stiffness: bool = True


def contact_threshold(config: ForceLayerConfig, estimate_noise_std_N: float = 0.0) -> float:
    """The force (N) above which the layer takes the estimate for contact:
    ``config.contact_threshold_N`` where given, else ``contact_noise_sigmas`` times the
    estimate's free-space standard deviation ``estimate_noise_std_N``, at most the light touch
    ``touch_force_N`` (a contact held at the touch force must read as contact, or the layer
    searches on into the board) where that is above ``min_contact_threshold_N``, and at least
    ``min_contact_threshold_N``."""
    if config.contact_threshold_N is not None:
        return float(config.contact_threshold_N)
    floor = float(config.min_contact_threshold_N)
    derived = config.contact_noise_sigmas * float(estimate_noise_std_N)
    if config.touch_force_N > floor:
        derived = min(derived, float(config.touch_force_N))
    return max(floor, derived)


class NormalOffsetAdmittance(LeafSystem):
    """The layer's law: the normal offset, and what it adds to the joint reference.

    Inputs: ``desired_force`` (1), ``force_estimate`` (3, the filtered tip force on the pen,
    world frame).  Outputs, all state output ports (served by Drake, no Python call per
    evaluation): ``correction`` (3n: ``[g delta; g deltadot_i; 0]``, to be added to the desired
    joint state), ``feedforward`` (n: ``h f_d``, a torque) and ``offset`` (3: delta_i (m), its
    rate (m/s), time without contact (s)).

    Timing: the update at t_k computes delta_i for t_{k+1} and, with it, the correction and the
    feed-forward *for t_{k+1}* (the maps ``g``, ``h`` are tables over the trajectory's sample
    times), so that at t_{k+1} the outputs are ready without a calculation.  The feed-forward
    parts use the desired force read at t_k: one step (1 ms) behind the profile, which moves
    the feed-forward offset by at most f_d_rate dt / k_nominal (2e-7 m at 10 N/s).  The
    admittance itself compares f_t(t_k) with the estimate at t_k, as before.  An
    initialization event sets the outputs for the first step.
    """

    def __init__(self, times: np.ndarray, g: np.ndarray, h: np.ndarray, board_normal,
                 k_nominal: float, drawing: tuple[float, float], config: ForceLayerConfig,
                 time_step: float, estimate_noise_std_N: float = 0.0):
        super().__init__()
        n = g.shape[1]
        #: The contact threshold in use (N, :func:`contact_threshold`).
        self.contact_threshold_N = contact_threshold(config, estimate_noise_std_N)
        if g.shape != h.shape or len(times) != len(g):
            raise ValueError("NormalOffsetAdmittance: times (T,), g (T, n) and h (T, n) must "
                             "have matching lengths")
        if config.admittance_gain is None or not config.admittance_gain > 0:
            raise ValueError("NormalOffsetAdmittance: config.admittance_gain must be a positive "
                             f"number, got {config.admittance_gain!r} (a scenario's null is the "
                             "sensing profile's: Scenario.force_layer_config resolves it)")
        self._n = n
        self._g = np.ascontiguousarray(g, float)
        self._h = np.ascontiguousarray(h, float)
        self._t0 = float(times[0])
        self._last = len(times) - 1
        #: Update period (the controller's) and the tables' sample spacing (the plant's).
        self._dt = float(time_step)
        self._grid = float(times[1] - times[0]) if len(times) > 1 else self._dt
        normal = np.asarray(board_normal, float)
        self._normal = normal / np.linalg.norm(normal)
        #: The stiffness the feed-forward assumes (N/m): ``k_nominal`` if given, else the
        #: config's ``nominal_stiffness_N_per_m``.
        self._k = float(config.nominal_stiffness_N_per_m if k_nominal is None else k_nominal)
        self._draw0, self._draw1 = drawing
        self._cfg = config
        self._correction = np.zeros(3 * n)
        self.desired_force_input = self.DeclareVectorInputPort("desired_force", 1)
        self.force_estimate_input = self.DeclareVectorInputPort("force_estimate", 3)
        # Discrete state: [delta_i, deltadot_i, time since the estimate last showed contact],
        # and the correction and feed-forward for the current step.
        x0 = np.array([-config.standoff_m, 0.0, np.inf])
        self._offset_group = self.DeclareDiscreteState(x0)
        self._correction_group = self.DeclareDiscreteState(
            self._outputs_for(0, self._t0, x0[0], 0.0, 0.0)[0])
        self._feedforward_group = self.DeclareDiscreteState(n)
        self.DeclareInitializationDiscreteUpdateEvent(self._initialize)
        self.DeclarePeriodicDiscreteUpdateEvent(self._dt, 0.0, self._update)
        self.correction_output = self.DeclareStateOutputPort("correction",
                                                             self._correction_group)
        self.feedforward_output = self.DeclareStateOutputPort("feedforward",
                                                              self._feedforward_group)
        self.offset_output = self.DeclareStateOutputPort("offset", self._offset_group)

    def _index(self, t: float) -> int:
        return min(max(int(round((t - self._t0) / self._grid)), 0), self._last)

    def _feedforward(self, t: float, f_d: float, k: float) -> tuple[float, float]:
        """(the pressing force fed forward at ``t``: f_d while drawing else 0, the offset
        f_t / k of the force target at ``t`` with stiffness ``k``)."""
        if self._draw0 <= t <= self._draw1:
            return f_d, max(f_d, self._cfg.touch_force_N) / k
        if t < self._draw0:
            return 0.0, self._cfg.touch_force_N / k      # the approach's light touch
        lift = self._cfg.lift_time_s                      # lifting off: the depth fades
        fade = max(0.0, 1.0 - (t - self._draw1) / lift) if lift > 0 else 0.0
        return 0.0, fade * self._cfg.touch_force_N / k

    def _outputs_for(self, k: int, t: float, delta_i: float, rate: float,
                     f_d: float, stiffness: float | None = None
                     ) -> tuple[np.ndarray, np.ndarray]:
        """(correction, feed-forward torque) for sample ``k`` at time ``t``."""
        n = self._n
        c = self._correction
        g = self._g[k]
        pressing, delta_ff = self._feedforward(t, f_d, self._k if stiffness is None
                                               else stiffness)
        np.multiply(g, delta_ff + delta_i, out=c[:n])
        np.multiply(g, rate, out=c[n:2 * n])
        return c, self._h[k] * pressing

    def _write(self, xd: DiscreteValues, t: float, offset, f_d: float,
               stiffness: float | None = None) -> None:
        correction, feedforward = self._outputs_for(self._index(t), t, offset[0], offset[1],
                                                    f_d, stiffness)
        xd.set_value(self._offset_group, offset)      # (one binding call per group)
        xd.set_value(self._correction_group, correction)
        xd.set_value(self._feedforward_group, feedforward)

    def _initialize(self, context: Context, xd: DiscreteValues) -> None:
        x = context.get_discrete_state(self._offset_group).value()
        self._write(xd, context.get_time(), x.copy(),
                    float(self.desired_force_input.Eval(context)[0]))

    def _update(self, context: Context, xd: DiscreteValues) -> None:
        c = self._cfg
        t = context.get_time()
        x = context.get_discrete_state(self._offset_group).value()
        delta_i = x[0]
        f_d = float(self.desired_force_input.Eval(context)[0])
        f_hat = float(self.force_estimate_input.Eval(context) @ self._normal)
        threshold = self.contact_threshold_N
        no_contact_s = 0.0 if f_hat >= threshold else x[2] + self._dt
        if self._draw0 <= t <= self._draw1:
            f_t = max(f_d, c.touch_force_N)
        elif t < self._draw0:
            f_t = c.touch_force_N   # approach: find the board, then hold a light touch
        else:
            f_t = None              # after the drawing: lift off and retreat
        if f_t is None:         # lift off: the retreat's speed ramps up over lift_time_s
            rate = (-c.search_speed if c.lift_time_s <= 0 else
                    max(-c.search_speed, min(x[1], 0.0) - c.search_speed * self._dt
                        / c.lift_time_s))
        elif not c.force_feedback:
            rate = c.search_speed if delta_i < 0.0 else 0.0     # scripted approach, then hold
            if delta_i + self._dt * rate > 0.0:
                rate = -delta_i / self._dt
        elif f_t < threshold and f_hat < threshold:
            rate = 0.0      # no force wanted and none felt (motion in free space): hold
        else:
            rate = min(max(c.admittance_gain * (f_t - f_hat), -c.max_speed), c.max_speed)
            if no_contact_s >= c.search_delay_s:
                rate = max(rate, c.search_speed)          # no contact: search
        new = min(max(delta_i + self._dt * rate, -c.standoff_m - c.max_offset_m),
                  c.max_offset_m)
        if t > self._draw1:
            new = max(new, -c.standoff_m)
        self._write(xd, t + self._dt, (new, (new - delta_i) / self._dt, no_contact_s), f_d)


class ForceTrackingLayer(Diagram):
    """Moves the joint reference along the board normal to track the desired pressing force.

    Inputs: ``desired_state`` (3n: Q_d, Qd_d, Qdd_d), ``desired_force`` (1), ``force_estimate``
    (3, the filtered tip force on the pen, world frame).
    Outputs: ``reference`` (3n, to the controller's ``desired``), ``feedforward`` (n, torque),
    ``offset`` (3: delta_i (m), its rate (m/s), time without contact (s)).
    ``times`` (T,) and per-sample ``g`` (T, n) = J^-1 [0; -n], ``h`` (T, n) = J_v^T (-n) are
    precomputed along the desired trajectory; ``drawing`` = (start, end) times.

    A small Drake diagram: the law is :class:`NormalOffsetAdmittance` (Python, one update per
    step, outputs served from its state) and ``reference = desired_state + correction`` is a
    Drake ``Adder`` (C++), so per step no Python output calculation runs.  ``reference`` is
    direct feedthrough of ``desired_state`` only; nothing depends directly on
    ``force_estimate``, so the estimate -> layer -> controller -> plant loop is not algebraic.
    """

    def __init__(self, times: np.ndarray, g: np.ndarray, h: np.ndarray, board_normal,
                 k_nominal: float, drawing: tuple[float, float], config: ForceLayerConfig,
                 time_step: float, estimate_noise_std_N: float = 0.0):
        super().__init__()
        n = g.shape[1]
        builder = DiagramBuilder()
        self.admittance = builder.AddNamedSystem("admittance", NormalOffsetAdmittance(
            times, g, h, board_normal, k_nominal, drawing, config, time_step,
            estimate_noise_std_N))
        total = builder.AddNamedSystem("reference_sum", Adder(2, 3 * n))
        builder.Connect(self.admittance.correction_output, total.get_input_port(1))
        builder.ExportInput(total.get_input_port(0), "desired_state")
        builder.ExportInput(self.admittance.desired_force_input, "desired_force")
        builder.ExportInput(self.admittance.force_estimate_input, "force_estimate")
        builder.ExportOutput(total.get_output_port(), "reference")
        builder.ExportOutput(self.admittance.feedforward_output, "feedforward")
        builder.ExportOutput(self.admittance.offset_output, "offset")
        builder.ExportOutput(self.admittance.correction_output, "correction")
        builder.BuildInto(self)
        self.desired_state_input = self.GetInputPort("desired_state")
        self.desired_force_input = self.GetInputPort("desired_force")
        self.force_estimate_input = self.GetInputPort("force_estimate")
        self.reference_output = self.GetOutputPort("reference")
        self.feedforward_output = self.GetOutputPort("feedforward")
        self.offset_output = self.GetOutputPort("offset")
        #: ``[g delta; g deltadot; 0]`` (3n), held over the period: reference - desired state.
        self.correction_output = self.GetOutputPort("correction")


def normal_offset_maps(kinematics, q: np.ndarray, board_normal) -> tuple[np.ndarray, np.ndarray]:
    """Per-sample g = J^-1 [0; -n] and h = J_v^T (-n) along joint samples ``q`` (T, n).

    ``kinematics`` is a :class:`fmil_drake.world.trajectory.ChainKinematics` (vectorized Jacobian,
    rows [w; v]).
    """
    n = np.asarray(board_normal, float)
    n = n / np.linalg.norm(n)
    J = kinematics.jacobian(q)                        # (T, 6, nq)
    rhs = np.concatenate([np.zeros(3), -n])
    g = np.linalg.solve(J, np.broadcast_to(rhs, (len(q), 6))[..., None])[..., 0]
    h = J[:, 3:, :].transpose(0, 2, 1) @ (-n)
    return g, h
