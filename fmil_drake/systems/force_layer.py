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

On a surface nobody measured, the layer estimates the surface online (a plane under the
tool, :class:`SurfaceTables`; README, "Force control on an unknown surface") and feeds its
depth forward along the path, so the admittance only trims; its gain, search speed, standoff
and bound are derived from the contact loop (:mod:`fmil_drake.systems.force_loop`,
:func:`resolve_layer_config`); past a force limit it retracts (a protective stop).

For an insertion (a plug into a socket, :class:`InsertionTables`; opt-in, the plugging task's
defaults) the layer also moves the reference across the axis: near the socket's mouth it
slows the reference to the search speed (a guarded entry); short of the seat in contact it
follows the estimate's lateral force (the chamfer's push: lateral compliance); held on the
socket's face it searches along a spiral; an estimated axial force past ``jam_force_N`` short
of the seat is a jam, backed out of and searched again.  Held back from the plan, it catches
up once free.

``force_feedback = False`` gives plain position control of the skill's path (the Fig. 10a
baseline): the same scripted approach from the standoff to the assumed surface at
``search_speed``, then the path at the assumed surface plus the feed-forward compression, no
reaction to the force.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.systems.framework import Context, Diagram, DiagramBuilder, DiscreteValues, LeafSystem
from pydrake.systems.primitives import Adder

from . import _layer_kernels

#: The contact stiffness prior of a pen on a whiteboard (N/m): the order, not a measurement
#: (the pen's on the packaged board is 4.8e4; ``fmil-drake identify``'s press test measures it).
DEFAULT_STIFFNESS_PRIOR_N_PER_M = 2.0e4


@dataclass
class ForceLayerConfig:
    #: React to the force estimate (false: plain position control of the path).
    force_feedback: bool = True
    #: Admittance gain K_f (m / (N s)).  Null (the default): derived from the contact loop
    #: (:func:`~fmil_drake.systems.force_loop.admittance_gain`: the identified contact
    #: stiffness, the measurement's age, the control period, the observer and the Kalman
    #: filter) for ``phase_margin_deg`` of phase margin.  A layer built with null refuses
    #: (resolve it with :func:`resolve_layer_config`).
    admittance_gain: float | None = None
    #: Derive the admittance from the contact loop where ``admittance_gain`` is null, instead
    #: of the sensing profile's value (``PROFILE_CONTROLLER``).  Off by default: the loop
    #: model leaves out the arm's own compliance, so under ``cb3`` it derives 1.7e-4 where
    #: 1e-3 works (the short skill: contact 0.25 and 9 N RMS with the derived touch-down,
    #: against contact 1.0 and 0.97 N; docs/RESULTS.md).  Under e-series the rule gives the
    #: profile's value (4.9e-4 against 5e-4).
    derive_admittance: bool = False
    #: The derived admittance gain's phase margin (deg), and its least gain margin (a ratio):
    #: with a lossy tool the loop's gain stays near K_f c over a wide band
    #: (:mod:`~fmil_drake.systems.force_loop`), where the phase margin alone does not keep it
    #: from ringing.
    phase_margin_deg: float = 60.0
    min_gain_margin: float = 2.0
    #: Fastest offset change of the admittance (m/s).
    max_speed: float = 0.01
    #: Offset speed while searching for the surface (no contact estimated), and while
    #: retreating (m/s).  Null: derived (:func:`~fmil_drake.systems.force_loop.search_speed`):
    #: the fastest whose touch-down overshoots the contact threshold by at most
    #: ``touchdown_overshoot_N``, from the contact stiffness and how long the estimate takes to
    #: show a contact; at most ``max_search_speed``.
    search_speed: float | None = None
    #: After the re-tare (``retare_near_surface``) the tool lands again at this speed (m/s)
    #: over the last of its gap to the surface it found.  Null: derived as the search speed
    #: is, with the light touch as the allowed overshoot.
    landing_speed: float | None = None
    #: The touch-down's allowed overshoot (N).  Null: the force goal, at least
    #: ``min_touchdown_overshoot_N``.
    touchdown_overshoot_N: float | None = None
    min_touchdown_overshoot_N: float = 5.0
    #: The derived search speed's bound (m/s): measured, not derived.  Under ``ideal`` (no
    #: press test: the stiffness is the prior 2e4 N/m, the pen's is 4.8e4) the derived 32 mm/s
    #: touched down at 34 N and the adaptive network's error stayed at 1.8 mrad for the rest
    #: of the run (force 1.5 N RMS, against 0.86 N at 5 mm/s); e-series derives 13 mm/s.
    #: The search's stop at the first touch is a step in the joints' reference velocity: on
    #: the default drawing 10 mm/s moved wrist 2 by 1.02 mrad there, 8 mm/s by 0.83 mrad
    #: (issue 12's target 1 mrad; docs/RESULTS.md).
    max_search_speed: float = 0.008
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
    #: How far the real surface may be from the assumed one: along its normal (m), and
    #: tilted (deg, about any in-plane axis through its centre).  The standoff, the offset's
    #: bound and the surface estimate's prior follow from them.
    surface_offset_uncertainty_m: float = 0.015
    surface_tilt_uncertainty_deg: float = 5.0
    #: Start (and end) this far above the assumed surface (m).  Null: derived
    #: (:func:`~fmil_drake.systems.force_loop.standoff`): the uncertainty at the start point,
    #: plus ``standoff_margin_m``, so that the estimate is tared in free space.
    standoff_m: float | None = None
    standoff_margin_m: float = 0.002
    #: After the drawing the tool lifts off over this time (s): the retreat's speed ramps up
    #: to ``search_speed`` and the force target's feed-forward depth fades out (as steps,
    #: the reference's velocity jumped by search_speed: a torque spike at the shoulder of
    #: 0.93-1.0 of its limit when a sponge at 20 mm/s lifted off).  A search's speed ramps up
    #: at the same rate (the fastest search's speed over this time; docs/RESULTS.md, "The
    #: touch-down").
    lift_time_s: float = 0.3
    #: Bound of the admittance offset (m) from the assumed surface.  Null: derived from the
    #: uncertainty over the whole path (the standoff's rule at the path's farthest point).
    max_offset_m: float | None = None
    #: Contact stiffness (N/m) of the feed-forward offset f_t / k where none was identified:
    #: a prior guess, never read from the simulator's material.  Null: the task's tool's
    #: (:meth:`~fmil_drake.tasks.base.Task.stiffness_prior`, filled in by
    #: ``Scenario.force_layer_config``; :data:`DEFAULT_STIFFNESS_PRIOR_N_PER_M` for a pen).
    nominal_stiffness_N_per_m: float | None = None
    #: The tool's compression where it is not a linear spring: ``[forces (N), depths (m)]``,
    #: increasing, interpolated (extrapolated along the last segment).  The feed-forward depth
    #: and the surface estimate's compression read it instead of f / k.  Null: the task's
    #: tool's where it has one (:meth:`~fmil_drake.tasks.base.Task.compression_prior`, filled
    #: in by the plan), else f / k.
    compression_curve: list[list[float]] | None = None
    #: The tool's loss (Hunt and Crossley's d, s/m): pressed at a speed v it pushes
    #: F (1 + d v), so the surface estimate takes the compression of F / (1 + d v) (a sponge
    #: landing at 40 mm/s pushes 60 % above its static law).  Null: the task's tool's
    #: (:meth:`~fmil_drake.tasks.base.Task.dissipation_prior`, filled in by the plan).
    contact_dissipation_s_per_m: float | None = None
    #: The feed-forward depth of a lossy tool (``contact_dissipation_s_per_m`` > 0) moves at
    #: the rate that presses the target: pressed at a rate v the tool pushes F_s(d) (1 + D v)
    #: (F_s its static law, D the loss), so the depth follows F_s(d) (1 + D d') = f_t, a lag
    #: of D F / k (k the law's tangent stiffness: 60 ms at 20 N on the sponge).  Off: the
    #: depth of f_t itself, which a profile rising fast overshoots by the loss's share.
    lossy_feedforward: bool = True
    #: Use the contact stiffness measured by the press test of ``fmil-drake identify``
    #: (the identified model's ``contact.stiffness_N_per_m``) instead of the prior, where the
    #: sensing profile identifies its model (``sensing.friction_compensation: identified``).
    identified_stiffness: bool = True
    #: The online surface estimate (:class:`SurfaceEstimate`): a plane fitted to where the
    #: tool found the surface (its measured depth less the estimated force over the
    #: stiffness), fed forward along the path so the admittance only trims.  Off: the
    #: admittance alone follows the surface.
    surface_estimate: bool = True
    #: The plane's model: per-sample depth noise (m), and how fast the surface may drift
    #: from a plane (random walk of the offset, m/sqrt(s), and of the slopes, 1/sqrt(s)).
    surface_noise_m: float = 2.0e-4
    surface_offset_drift: float = 2.0e-5
    surface_slope_drift: float = 5.0e-4
    #: With a derived approach (``reproduction.approach_s`` null): once the tool has found the
    #: surface it lifts ``standoff_margin_m`` off it, zeroes the estimate again there for the
    #: tare's time and lands again.  The first tare, a standoff away, reads the estimate's
    #: pose-dependent bias where the tool is not drawing (e-series: -0.41 N at 28 mm against
    #: -0.29 N at 5 mm on the sweep's skill); and a first tare taken in contact shows here as a
    #: bias shift (reported: ``surface_estimate.retare_shift_N``) and is undone.
    retare_near_surface: bool = True
    #: Protective stop: past ``protective_force_factor`` x the profile's largest force plus
    #: ``protective_force_margin_N`` (estimated, any direction) the layer halts the plan
    #: where it is (given the plan: ``plan``), retracts to the standoff and holds there for
    #: the rest of the run, as a UR's force limit stops it.
    protective_stop: bool = True
    protective_force_factor: float = 2.0
    protective_force_margin_N: float = 5.0
    #: The tool's drag along the surface, fed forward (:class:`DragTables`): while drawing
    #: the joints get the torque of ``mu f_d`` along the planned tip velocity, the friction
    #: coefficient ``mu`` estimated online from the force estimate's component against the
    #: motion over its normal component (nothing assumed of the materials).  Off: the joint
    #: controller meets the drag as a disturbance (its network learns it, late).
    drag_compensation: bool = True
    #: Bandwidth (1/s) of mu's estimate (a first-order filter of the per-update ratio).  Its
    #: first updates average the ratios seen so far (the filter's gain at least 1 / updates):
    #: from 0 at the filter's rate the drag's feed-forward took 2 s to come in, and the drag
    #: (mu f_d, 7 N at 27 N) met wrist 2 unfed at each touch-down.
    drag_estimate_rate: float = 0.5
    #: Bounds of mu's estimate.
    max_friction_coefficient: float = 1.0
    #: Planned tip speed (m/s) from which the motion's direction is trusted: below it the
    #: drag's feed-forward fades out with the speed and mu is not updated.
    drag_min_speed_m_s: float = 2.0e-3
    #: Insertion (a plug into a socket, :class:`InsertionTables`; all off by default).  In
    #: contact short of the seat, or pressed across the axis by at least the contact
    #: threshold (seated too), the reference moves across the axis along the estimate's
    #: lateral force (a chamfer's or a wall's push) with this gain (m / (N s); 0: off), at most
    #: ``max_lateral_offset_m`` from the plan.  Short of the seat: the reference more than
    #: ``seat_tolerance_m`` from where the plan ends along the axis.
    lateral_admittance_gain: float = 0.0
    max_lateral_offset_m: float = 0.003
    seat_tolerance_m: float = 0.002
    #: Held short of the seat in contact for ``search_after_s`` (the nose on the socket's
    #: face), the reference searches across the axis along an Archimedean spiral of this
    #: pitch (m; 0: no search) at ``spiral_speed`` (m/s), pressing lightly (the contact
    #: threshold), until the contact gives (the nose drops into the hole) or the reference
    #: advances by ``seat_tolerance_m``.
    spiral_pitch_m: float = 0.0
    spiral_speed: float = 0.004
    search_after_s: float = 0.3
    #: A jam: the estimate's axial force at least this (N) short of the seat.  The reference
    #: backs out ``jam_backoff_m`` at the search speed and searches again (never pushes
    #: through).  Null: no jam detection.
    jam_force_N: float | None = None
    jam_backoff_m: float = 0.002
    #: A guarded entry: where the reference is between ``guard_m`` (near, far) from the seat
    #: along the axis (the socket's mouth) it moves toward the seat at most at the search
    #: speed, and in contact there not at all (the admittance only backs off): the nose meets
    #: a misplaced socket's chamfer or face gently.  Null: the plan's speed.
    guard_m: list[float] | None = None
    #: Toward the guard the reference slows at most this fast (m/s^2) down to the search
    #: speed; held back from the plan (by the guard, a contact that gave, a jam backed out)
    #: it catches up at most at ``catch_up_speed`` (m/s), slowing at this rate to its end.
    guard_deceleration: float = 0.1
    catch_up_speed: float = 0.03
    #: An insertion's last approach to the seat (within the standoff of the plan's end, the
    #: push asked): at most this speed (m/s).  Null: derived as the search speed is, for a
    #: touch-down overshoot of ``seat_overshoot_N`` (the push is judged within 1 N).
    seat_landing_speed: float | None = None
    seat_overshoot_N: float = 1.0


def compression_curve_arrays(curve) -> tuple[np.ndarray, np.ndarray]:
    """``ForceLayerConfig.compression_curve`` as (forces (N), depths (m)) arrays, checked:
    two rows of equal length, at least two finite points, both rows strictly
    increasing (a tool that presses deeper the harder it is pushed; the interpolation divides
    by the steps).  Raises ValueError saying which rule fails."""
    try:
        forces, depths = (np.asarray(row, float) for row in curve)
    except (TypeError, ValueError):
        raise ValueError("expected two rows, [forces (N), depths (m)], of numbers") from None
    if forces.ndim != 1 or forces.shape != depths.shape or forces.size < 2:
        raise ValueError(
            f"expected two rows of equal length, at least 2 points, got {forces.size} "
            f"forces and {depths.size} depths"
        )
    if not (np.isfinite(forces).all() and np.isfinite(depths).all()):
        raise ValueError("the forces and depths must be finite numbers")
    for name, row in (("forces", forces), ("depths", depths)):
        steps = np.diff(row)
        if not (steps > 0).all():
            i = int(np.argmax(steps <= 0))
            a, b = float(row[i]), float(row[i + 1])
            raise ValueError(f"the {name} must increase strictly, got {a:g} then {b:g}")
    return forces, depths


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


@dataclass
class SurfaceTables:
    """What the surface estimate needs along the planned trajectory (all known before the
    run: the plan, the robot's kinematics), per sample of the layer's time grid.

    ``q`` (T, n): the desired joints (at the assumed surface); ``depth_row`` (T, n): the tip's
    depth along -n per joint change, (-n)^T J_v, so that ``depth_row . g = 1`` (a change
    ``g delta`` of the reference reads as ``delta``); ``uv`` (T, 2) and ``uv_rate`` (T, 2):
    the tip's in-plane position (m, from the assumed surface's centre) and velocity.
    ``measurement_age_s``: how old the measured state is when the layer reads it."""

    q: np.ndarray
    depth_row: np.ndarray
    uv: np.ndarray
    uv_rate: np.ndarray
    measurement_age_s: float = 0.0


@dataclass
class DragTables:
    """What the drag's feed-forward needs along the planned trajectory, per sample of the
    layer's time grid: ``direction`` (T, 3) the planned tip velocity's unit direction scaled
    by ``min(1, speed / min_speed)`` (0 where the plan stands still), ``torque_map`` (T, n)
    the joint torque per newton pushed along it, ``J_v^T direction``.
    ``measurement_age_s``: how old the force estimate's measurements are (the direction is
    taken then when mu is updated)."""

    direction: np.ndarray
    torque_map: np.ndarray
    measurement_age_s: float = 0.0


def drag_tables(
    jacobian: np.ndarray,
    velocity: np.ndarray,
    min_speed_m_s: float,
    measurement_age_s: float = 0.0,
) -> DragTables:
    """:class:`DragTables` from the tip's Jacobians ``jacobian`` (T, 6, n; rows [w; v], as
    :meth:`fmil_drake.world.trajectory.ChainKinematics.jacobian` gives them along the plan,
    the ones :func:`normal_offset_maps` takes too) and tip velocities ``velocity`` (T, 3)."""
    v = np.asarray(velocity, float)
    speed = np.linalg.norm(v, axis=1)
    scale = np.minimum(speed / float(min_speed_m_s), 1.0) / np.maximum(speed, 1e-12)
    direction = v * scale[:, None]
    J = np.asarray(jacobian, float)
    torque_map = np.einsum("tji,tj->ti", J[:, 3:, :], direction)
    return DragTables(
        direction=direction, torque_map=torque_map, measurement_age_s=float(measurement_age_s)
    )


@dataclass
class InsertionTables:
    """What the insertion's lateral compliance and search need along the plan, per sample
    of the layer's time grid: ``lateral`` (T, n, 2) the joint change per metre across the
    axis along ``axes`` (3, 2) (J^-1 [0; axis_i]); ``to_seat`` (T,) how far the planned tip
    is from where the plan ends along the axis (m, positive: short of it)."""

    lateral: np.ndarray
    axes: np.ndarray
    to_seat: np.ndarray


def insertion_tables(jacobian: np.ndarray, path: np.ndarray, normal) -> InsertionTables:
    """:class:`InsertionTables` from the tip's Jacobians (T, 6, n; rows [w; v]) and planned
    tip path (T, 3) along the plan, for the axis ``normal`` (outward)."""
    n = np.asarray(normal, float) / np.linalg.norm(normal)
    axes = np.linalg.svd(np.eye(3) - np.outer(n, n))[0][:, :2]
    J = np.asarray(jacobian, float)
    rhs = np.zeros((6, 2))
    rhs[3:] = axes
    lateral = np.linalg.solve(J, np.broadcast_to(rhs, (len(J), 6, 2)))
    path = np.asarray(path, float)
    return InsertionTables(lateral=lateral, axes=axes, to_seat=(path - path[-1]) @ n)


def spiral_step(phase: float, pitch: float, speed: float, dt: float) -> tuple[float, float]:
    """One step of an Archimedean spiral r = pitch phase / 2 pi at path speed ``speed``:
    the new phase (rad) and radius (m)."""
    r = pitch * phase / (2.0 * np.pi)
    phase += speed * dt / max(r, 0.25 * pitch)
    return phase, pitch * phase / (2.0 * np.pi)


def surface_prior_std(config: ForceLayerConfig) -> np.ndarray:
    """The plane's prior standard deviations: offset (m), slopes along u and v."""
    slope = np.tan(np.radians(config.surface_tilt_uncertainty_deg))
    return np.array([config.surface_offset_uncertainty_m, slope, slope])


def search_stop(config: ForceLayerConfig, threshold_N: float) -> float:
    """The estimate (N) that ends a search for the surface: the light touch the approach
    holds, at least the contact threshold ``threshold_N``."""
    return max(float(threshold_N), float(config.touch_force_N))


class NormalOffsetAdmittance(LeafSystem):
    """The layer's law: the normal offset, and what it adds to the joint reference.

    Inputs: ``desired_force`` (1), ``force_estimate`` (3, the filtered tip force on the pen,
    world frame), ``measured_state`` (2n, the robot's measured joints; read only with the
    surface estimate).  Outputs, all state output ports (served by Drake, no Python call per
    evaluation): ``correction`` (3n: ``[g delta; g deltadot; 0]``, to be added to the desired
    joint state), ``feedforward`` (n: ``h f_d``, a torque, plus the drag's
    ``J_v^T (mu f_d direction)``), ``drag`` (2: mu, its updates), ``offset`` (3: delta_i (m), its
    rate (m/s), time without contact (s)), ``surface`` (4: the plane's offset (m, along -n,
    positive: nearer than assumed), its slopes along u and v, the samples fitted) and
    ``protective`` (3: stopped (0/1), the stop's time (s), the estimate then (N)).

    The reference's depth is ``delta = plane(uv) + f_t / k + delta_i``: the surface estimate's
    depth under the tool (:class:`SurfaceTables`), the force target's compression, and the
    admittance's trim.  Each time the estimate changes, delta_i takes the change at the
    current point back, so the reference never jumps: the estimate feeds forward how the
    depth changes along the path, the admittance keeps the force.

    Timing: the update at t_k computes delta_i for t_{k+1} and, with it, the correction and the
    feed-forward *for t_{k+1}* (the maps ``g``, ``h`` are tables over the trajectory's sample
    times), so that at t_{k+1} the outputs are ready without a calculation.  An
    initialization event sets the outputs for the first step.  Before ``hold_until_s`` (the
    estimate's tare) the tool holds its standoff, in free space.
    """

    def __init__(
        self,
        times: np.ndarray,
        g: np.ndarray,
        h: np.ndarray,
        board_normal,
        k_nominal: float,
        drawing: tuple[float, float],
        config: ForceLayerConfig,
        time_step: float,
        estimate_noise_std_N: float = 0.0,
        surface: SurfaceTables | None = None,
        hold_until_s: float = 0.0,
        force_limit_N: float | None = None,
        retare_s: float = 0.0,
        plan: np.ndarray | None = None,
        drag: DragTables | None = None,
        insertion: InsertionTables | None = None,
    ):
        super().__init__()
        n = g.shape[1]
        #: The contact threshold in use (N, :func:`contact_threshold`).
        self.contact_threshold_N = contact_threshold(config, estimate_noise_std_N)
        #: The estimate that ends a search (N): the light touch, at least the threshold.
        self.search_stop_N = search_stop(config, self.contact_threshold_N)
        if g.shape != h.shape or len(times) != len(g):
            raise ValueError(
                "NormalOffsetAdmittance: times (T,), g (T, n) and h (T, n) must "
                "have matching lengths"
            )
        for name in ("admittance_gain", "search_speed", "standoff_m", "max_offset_m"):
            value = getattr(config, name)
            if value is None or not value >= 0 or (name == "admittance_gain" and not value > 0):
                raise ValueError(
                    f"NormalOffsetAdmittance: config.{name} must be a positive "
                    f"number, got {value!r} (a scenario's null is derived: "
                    "resolve_layer_config resolves it)"
                )
        self._n = n
        self._g = np.ascontiguousarray(g, float)
        if plan is not None and np.shape(plan) != (len(times), 3 * n):
            raise ValueError("NormalOffsetAdmittance: plan must be (T, 3n) rows [q, qd, qdd]")
        #: The desired joint state on the layer's grid: with it a protective stop halts the
        #: plan too (the reference holds where the stop came), as a robot's protective stop
        #: halts the motion; without it only the tool retracts.
        self._plan = None if plan is None else np.ascontiguousarray(plan, float)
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
        k = config.nominal_stiffness_N_per_m if k_nominal is None else k_nominal
        self._k = float(DEFAULT_STIFFNESS_PRIOR_N_PER_M if k is None else k)
        curve = config.compression_curve
        if curve is not None:
            try:
                curve = compression_curve_arrays(curve)
            except ValueError as e:
                raise ValueError(f"ForceLayerConfig.compression_curve: {e}") from None
        self._curve = curve
        self._loss = float(config.contact_dissipation_s_per_m or 0.0)
        #: The static force whose compression the feed-forward depth applies (N): the force
        #: target through the lossy law (``lossy_feedforward``), else None (the target's own).
        self._lossy = self._loss > 0 and config.lossy_feedforward and config.force_feedback
        self._fs = float(config.touch_force_N)
        self._draw0, self._draw1 = drawing
        self._draw1_plan = self._draw1  # (the end moves with the plan_time input's lag)
        self._cfg = config
        self._hold_until = float(hold_until_s)
        self._retare_s = float(retare_s) if config.force_feedback else 0.0
        self._limit = (
            None if force_limit_N is None or not config.protective_stop else float(force_limit_N)
        )
        self._surface = surface if (surface is not None and config.surface_estimate) else None
        #: Whether the layer fits and feeds forward the surface estimate.
        self.estimates_surface = self._surface is not None and config.force_feedback
        if self._surface is not None:
            su = self._surface
            self._sq = np.ascontiguousarray(su.q, float)
            self._srow = np.ascontiguousarray(su.depth_row, float)
            self._uv = np.ascontiguousarray(np.c_[np.ones(len(su.uv)), su.uv], float)
            self._uv_rate = np.ascontiguousarray(np.c_[np.zeros(len(su.uv)), su.uv_rate], float)
            self._age = float(su.measurement_age_s)
            # The plane stays within the stated uncertainty (twice the tilt's), and is fitted
            # only where the contact is held (half the light touch at least).
            self._theta_bound = np.array(
                [config.max_offset_m, *(2.0 * surface_prior_std(config)[1:])]
            )
            self._fit_force = max(self.contact_threshold_N, 0.5 * config.touch_force_N)
            self._R = config.surface_noise_m**2
            self._Q = np.diag(
                self._dt
                * np.array(
                    [
                        config.surface_offset_drift**2,
                        config.surface_slope_drift**2,
                        config.surface_slope_drift**2,
                    ]
                )
            )
        self._drag = (
            drag
            if drag is not None and config.drag_compensation and config.force_feedback
            else None
        )
        #: Whether the layer estimates the tool's drag and feeds it forward.
        self.estimates_drag = self._drag is not None
        if self._drag is not None:
            if np.shape(self._drag.torque_map) != (len(times), n):
                raise ValueError("NormalOffsetAdmittance: drag.torque_map must be (T, n)")
            self._drag_map = np.ascontiguousarray(self._drag.torque_map, float)
            self._drag_dir = np.ascontiguousarray(self._drag.direction, float)
            # mu is updated only where the plan moves at full speed, while the contact holds.
            self._drag_full = np.linalg.norm(self._drag_dir, axis=1) >= 1.0 - 1e-9
            self._drag_age = float(self._drag.measurement_age_s)
            self._drag_force = max(self.contact_threshold_N, 0.5 * config.touch_force_N)
            self._drag_gain = float(time_step) * config.drag_estimate_rate
        self._mu = np.zeros(2)
        self._correction = np.zeros(3 * n)
        self._offset = np.zeros(3)
        self._search_accel = (
            max(config.search_speed, config.max_search_speed) / config.lift_time_s
            if config.lift_time_s > 0
            else np.inf
        )
        self._landing_speed = (
            config.search_speed
            if config.landing_speed is None
            else min(config.landing_speed, config.search_speed)
        )
        self._contact = np.zeros(1)
        #: The insertion's lateral compliance and search (:class:`InsertionTables`).
        self._ins = (
            insertion
            if insertion is not None
            and config.force_feedback
            and (
                config.lateral_admittance_gain > 0
                or config.spiral_pitch_m > 0
                or config.jam_force_N is not None
            )
            else None
        )
        self._lat = np.zeros(2)
        self._lat_rate = np.zeros(2)
        if self._ins is not None:
            self._lat_maps = np.ascontiguousarray(self._ins.lateral, float)
            self._lat_axes = np.ascontiguousarray(self._ins.axes, float)
            self._to_seat = np.ascontiguousarray(self._ins.to_seat, float)
        self.desired_force_input = self.DeclareVectorInputPort("desired_force", 1)
        self.force_estimate_input = self.DeclareVectorInputPort("force_estimate", 3)
        self.measured_state_input = self.DeclareVectorInputPort("measured_state", 2 * n)
        #: Optional: where along the plan the reference is (s, the plan's clock; an online
        #: skill whose phase waited is behind the clock): the tables are read there, and the
        #: drawing ends that much later (the timeline's retreat is the slack).
        self.plan_time_input = self.DeclareVectorInputPort("plan_time", 1)
        self._lag = 0.0
        self._kernel_arrays()
        # Discrete state: [delta_i, deltadot_i, time since the estimate last showed contact],
        # the correction and feed-forward for the current step, the plane [theta (3),
        # covariance (9), samples], the time in contact, and the protective stop.
        # The reference starts at the standoff, where the plan starts the arm: delta_i takes
        # the light touch's compression back (a step of it at t = 0, 1.8 mm on the sponge,
        # spiked the untared estimate past the protective stop's limit).
        x0 = np.array([-config.standoff_m - self._feedforward(self._t0, 0.0)[1], 0.0, np.inf])
        plane0 = np.concatenate(
            [np.zeros(3), np.diag(surface_prior_std(config) ** 2).ravel(), [0.0]]
        )
        self._offset_group = self.DeclareDiscreteState(x0)
        self._correction_group = self.DeclareDiscreteState(
            self._outputs_for(0, self._t0, x0[0], 0.0, 0.0, plane0[:3])[0]
        )
        self._feedforward_group = self.DeclareDiscreteState(n)
        self._plane_group = self.DeclareDiscreteState(plane0)
        self._contact_group = self.DeclareDiscreteState(1)
        self._stop_group = self.DeclareDiscreteState(3)
        # The re-tare: [phase (0 before the first contact, 1 lifting, 2 taring, 3 done), the
        # bias taken off the estimate's normal component (N), its sum and count while taring,
        # the phase's start (s), the depth where the surface was found (m), the shift (N)].
        self._tare_group = self.DeclareDiscreteState(7)
        self._tare = np.zeros(7)
        # The drag's friction coefficient: [mu, updates].
        self._drag_group = self.DeclareDiscreteState(2)
        # The insertion: [lateral offset (2, m), its rate (2), mode (0 comply, 1 search,
        # 2 back out), spiral phase (rad), spiral centre (2, m), the depth the mode started
        # at (m), time held short in contact (s), searches, jams].
        self._insert_group = self.DeclareDiscreteState(12)
        self._insert = np.zeros(12)
        #: The lossy feed-forward's static force (N, ``lossy_feedforward``).
        self._fs_group = self.DeclareDiscreteState(np.array([float(config.touch_force_N)]))
        self.DeclareInitializationDiscreteUpdateEvent(self._initialize)
        self.DeclarePeriodicDiscreteUpdateEvent(self._dt, 0.0, self._update)
        self.correction_output = self.DeclareStateOutputPort("correction", self._correction_group)
        self.feedforward_output = self.DeclareStateOutputPort(
            "feedforward", self._feedforward_group
        )
        self.offset_output = self.DeclareStateOutputPort("offset", self._offset_group)
        self.plane_output = self.DeclareStateOutputPort("plane", self._plane_group)
        self.protective_output = self.DeclareStateOutputPort("protective", self._stop_group)
        self.tare_output = self.DeclareStateOutputPort("tare", self._tare_group)
        #: [mu (the drag's estimated friction coefficient), its updates].
        self.drag_output = self.DeclareStateOutputPort("drag", self._drag_group)
        #: The insertion's state (see ``_insert_group``).
        self.insertion_output = self.DeclareStateOutputPort("insertion", self._insert_group)

    def _kernel_arrays(self) -> None:
        """The compiled update's constants (:mod:`._layer_kernels`' ``p``), its scratch
        arrays, and its tables: the ones :meth:`follow_path` writes into (the same arrays),
        a one-row stand-in where the layer keeps none."""
        c, K = self._cfg, _layer_kernels
        n = self._n
        surface = self._surface is not None
        drag = self._drag is not None
        ins = self._ins is not None
        values = {
            K.DT: self._dt, K.T0: self._t0, K.GRID: self._grid, K.LAST: self._last,
            K.DRAW0: self._draw0, K.TOUCH: c.touch_force_N, K.LIFT: c.lift_time_s, K.K: self._k,
            K.LOSS: self._loss, K.LOSSY: self._lossy, K.FEEDBACK: c.force_feedback,
            K.HOLD: self._hold_until, K.RETARE_S: self._retare_s,
            K.HAS_LIMIT: self._limit is not None, K.LIMIT: self._limit or 0.0,
            K.SURFACE: surface, K.DRAG: drag, K.INSERTION: ins, K.PLAN: self._plan is not None,
            K.THRESHOLD: self.contact_threshold_N, K.SEARCH_STOP: self.search_stop_N,
            K.SEARCH_DELAY: c.search_delay_s, K.GAIN: c.admittance_gain,
            K.MAX_SPEED: c.max_speed, K.SEARCH_SPEED: c.search_speed,
            K.SEARCH_ACCEL: self._search_accel, K.LANDING: self._landing_speed,
            K.STANDOFF: c.standoff_m, K.MAX_OFFSET: c.max_offset_m,
            K.HAS_SEAT_LANDING: c.seat_landing_speed is not None,
            K.SEAT_LANDING: c.seat_landing_speed or 0.0, K.SEAT_TOL: c.seat_tolerance_m,
            K.CATCH_UP: c.catch_up_speed, K.GUARD_DECEL: c.guard_deceleration,
            K.GUARD: c.guard_m is not None,
        }  # fmt: skip
        if surface:
            values.update({K.AGE: self._age, K.FIT_FORCE: self._fit_force, K.R: self._R})
            for i in range(3):
                values[K.Q0 + i], values[K.B0 + i] = self._Q[i, i], self._theta_bound[i]
        if drag:
            values.update(
                {
                    K.DRAG_AGE: self._drag_age,
                    K.DRAG_FORCE: self._drag_force,
                    K.DRAG_GAIN: self._drag_gain,
                    K.MAX_MU: c.max_friction_coefficient,
                }
            )
        if c.guard_m is not None:
            values[K.GUARD0], values[K.GUARD1] = c.guard_m
        p = np.zeros(K.N_PARAMS)
        for i, value in values.items():
            p[i] = value
        self._p = p
        F, D = self._curve if self._curve is not None else (np.zeros(0), np.zeros(0))
        self._curve_F, self._curve_D = np.ascontiguousarray(F), np.ascontiguousarray(D)
        one = lambda *shape: np.zeros((1, *shape))  # noqa: E731
        self._k_uv = self._uv if surface else one(3)
        self._k_uv_rate = self._uv_rate if surface else one(3)
        self._k_sq = self._sq if surface else one(n)
        self._k_srow = self._srow if surface else one(n)
        self._k_drag_map = self._drag_map if drag else one(n)
        self._k_drag_dir = self._drag_dir if drag else one(3)
        self._k_drag_full = self._drag_full if drag else np.zeros(1, bool)
        self._k_plan = self._plan if self._plan is not None else one(3 * n)
        self._k_lat_maps = self._lat_maps if ins else one(n, 2)
        self._k_to_seat = self._to_seat if ins else np.zeros(1)
        self._none = np.zeros(2 * n)  # (a read-only state group the layer does not keep)
        self._none.flags.writeable = False
        self._no_state = np.zeros(2 * n)  # (the measured state, unread: no surface estimate)
        self._w = np.zeros(K.N_W)
        self._plane_out = np.zeros(13)
        self._stop_out = np.zeros(3)
        self._ff_out = np.zeros(n)
        self._theta = np.zeros(3)
        self._fs_value = np.zeros(1)
        #: Whether an update may fit the plane (it reads the measured state then).
        # The kernels' arguments that stay the same arrays from call to call.
        self._update_args = (
            self._normal, p, self._curve_F, self._curve_D, self._g, self._h, self._k_uv,
            self._k_uv_rate, self._k_sq, self._k_srow, self._k_drag_dir, self._k_drag_full,
            self._k_lat_maps, self._lat, self._lat_rate, self._k_plan, self._k_drag_map,
            self._k_to_seat, self._w, self._stop_out, self._mu, self._plane_out, self._offset,
            self._correction, self._ff_out, self._fs_value,
        )  # fmt: skip
        self._advance_args = (
            self._w, p, self._curve_F, self._curve_D, self._g, self._h, self._k_uv,
            self._k_uv_rate, self._k_lat_maps, self._lat, self._lat_rate, self._k_plan,
            self._k_drag_map, self._k_to_seat, self._offset, self._correction, self._ff_out,
            self._fs_value,
        )  # fmt: skip

    def follow_path(self, first: int, tables: dict) -> None:
        """The tables from grid row ``first`` on replaced (the online skill's re-planned
        remainder: the path the tool now follows).  ``tables``: rows from ``first`` on of
        ``g``, ``h``, ``plan`` and, where the layer keeps them, the surface estimate's
        ``sq``, ``srow``, ``uv`` (with its leading 1), ``uv_rate`` (leading 0) and the drag's
        ``drag_map``, ``drag_dir``, ``drag_full``; a table the layer does not keep is skipped."""
        for name, rows in tables.items():
            table = getattr(self, f"_{name}", None)
            if isinstance(table, np.ndarray):
                m = min(len(rows), len(table) - first)
                table[first : first + m] = rows[:m]

    def _index(self, t: float) -> int:
        """The tables' row at time ``t`` (the plan's clock, the lag taken off)."""
        return _layer_kernels.index(t, self._lag, self._p)

    def _compression(self, force: float) -> float:
        """The tool's compression (m) pressing ``force`` (N): the compression curve where
        given (linear past its ends), else f / k."""
        return _layer_kernels.compression(force, self._curve_F, self._curve_D, self._k)

    def _feedforward(
        self, t: float, f_d: float, f_static: float | None = None
    ) -> tuple[float, float]:
        """(the pressing force fed forward at ``t``: f_d while drawing else 0, the
        compression of the force target at ``t``, or while drawing of ``f_static`` where
        given: the lossy law's static force, :func:`._layer_kernels.lossy_static_force`)."""
        return _layer_kernels.feedforward(
            t,
            f_d,
            0.0 if f_static is None else f_static,
            f_static is not None,
            self._draw1,
            self._p,
            self._curve_F,
            self._curve_D,
        )

    def _outputs_for(
        self,
        k: int,
        t: float,
        delta_i: float,
        rate: float,
        f_d: float,
        theta,
        stopped: bool = False,
        stop_t: float = 0.0,
        mu: float = 0.0,
    ) -> tuple[np.ndarray, np.ndarray]:
        """(correction, feed-forward torque) for sample ``k`` at time ``t``; stopped (at
        ``stop_t``) with a plan, the correction also holds the plan where it was then.  With
        the drag's coefficient ``mu`` the feed-forward also pushes ``mu`` times the pressing
        force along the planned motion.  (The compiled update's own, for the first step.)"""
        self._theta[:] = theta
        _layer_kernels.outputs_for(
            k, t, delta_i, rate, f_d, self._theta, stopped, stop_t, mu, self._fs, self._lag,
            self._draw1, self._p, self._curve_F, self._curve_D, self._g, self._h, self._k_uv,
            self._k_uv_rate, self._k_lat_maps, self._lat, self._lat_rate, self._k_plan,
            self._k_drag_map, self._correction, self._ff_out,
        )  # fmt: skip
        return self._correction, self._ff_out

    def _write(self, xd: DiscreteValues, t: float, offset, f_d: float, theta) -> None:
        """The offset, and the correction and the feed-forward for it, into ``xd``."""
        correction, feedforward = self._outputs_for(
            self._index(t), t, offset[0], offset[1], f_d, theta
        )
        xd.set_value(self._offset_group, offset)  # (one binding call per group)
        xd.set_value(self._correction_group, correction)
        xd.set_value(self._feedforward_group, feedforward)

    def _initialize(self, context: Context, xd: DiscreteValues) -> None:
        st = context.get_discrete_state(self._insert_group).value()
        self._lat[:], self._lat_rate[:] = st[0:2], st[2:4]
        x = context.get_discrete_state(self._offset_group).value()
        plane = context.get_discrete_state(self._plane_group).value()
        self._fs = float(context.get_discrete_state(self._fs_group).value()[0])
        self._write(
            xd,
            context.get_time(),
            x.copy(),
            float(self.desired_force_input.Eval(context)[0]),
            plane[:3],
        )

    def _retare(
        self,
        t: float,
        tare: np.ndarray,
        depth: float,
        in_contact_s: float,
        f_hat: float,
        prev_rate: float,
        xd: DiscreteValues,
    ) -> float | None:
        """The re-tare's phases: the offset rate it imposes, or None (the layer's own law).
        ``depth``: the reference's depth under the tool now (m); ``prev_rate``: the offset's
        rate over the last step (m/s)."""
        c = self._cfg
        out = self._tare
        out[:] = tare
        rate = None
        if tare[0] == 0:
            if in_contact_s >= c.search_delay_s:  # found: lift off
                out[0], out[4], out[5] = 1.0, t, depth
        if out[0] == 1:
            # Lift to standoff_margin_m above the surface found, speeding up and slowing down
            # at the search's acceleration (no step in the joints' reference velocity).
            left = depth - (out[5] - self._compression(c.touch_force_N) - c.standoff_margin_m)
            if left <= 2.0 * self._search_accel * self._dt**2:
                out[0], out[2], out[3], out[4] = 2.0, 0.0, 0.0, t
                rate = 0.0
            else:
                rate = max(
                    prev_rate - self._search_accel * self._dt,
                    -min(c.search_speed, np.sqrt(2.0 * self._search_accel * left)),
                )
        if out[0] == 2:
            rate = 0.0
            out[2] += f_hat
            out[3] += 1.0
            if t - out[4] >= self._retare_s:
                shift = out[2] / out[3]
                out[0], out[1], out[6] = 3.0, out[1] + shift, shift
        xd.set_value(self._tare_group, out)
        return rate

    def _insertion(
        self,
        context: Context,
        t: float,
        force: np.ndarray,
        f_hat: float,
        delta_i: float,
        touching: bool,
        no_contact_s: float,
        f_t,
        xd,
    ):
        """The insertion's lateral compliance, search and jam (:class:`InsertionTables`):
        updates the lateral offset and returns (the force target, the axial offset rate it
        imposes or None).  Only the force estimate and the plan are read."""
        c, dt = self._cfg, self._dt
        st = self._insert
        st[:] = context.get_discrete_state(self._insert_group).value()
        k = self._index(t)
        short = self._to_seat[k] - delta_i > c.seat_tolerance_m
        active = f_t is not None and self._draw0 <= t <= self._draw1
        held = st[9] + dt if (active and touching and short) else 0.0
        st[9] = held
        mode = int(st[4]) if active else 0
        rate = None
        lat_rate = np.zeros(2)
        if active and mode != 2 and c.jam_force_N is not None and short and f_hat >= c.jam_force_N:
            mode, st[8], st[11] = 2, delta_i, st[11] + 1  # a jam: back out
        if mode == 2:
            if delta_i > st[8] - c.jam_backoff_m:
                rate = -c.search_speed
            else:  # backed out: search from there
                mode = 1 if c.spiral_pitch_m > 0 else 0
                st[5], st[6:8], st[8], st[9] = 0.0, st[0:2], delta_i, 0.0
                st[10] += mode == 1
        elif mode == 1:
            if (
                no_contact_s >= c.search_delay_s
                or not short
                or delta_i >= st[8] + c.seat_tolerance_m
            ):
                mode = 0  # the contact gave: in
            else:
                phase, r = spiral_step(st[5], c.spiral_pitch_m, c.spiral_speed, dt)
                if r > c.max_lateral_offset_m:
                    phase, r = 0.0, 0.0  # covered the bound: again from the centre
                target = st[6:8] + r * np.array([np.cos(phase), np.sin(phase)])
                lat_rate = (target - st[0:2]) / dt
                st[5] = phase
                f_t = self.contact_threshold_N  # press lightly while searching
        elif active and c.spiral_pitch_m > 0 and held >= c.search_after_s:
            mode = 1  # held on the socket's face: search
            st[5], st[6:8], st[8], st[9], st[10] = 0.0, st[0:2], delta_i, 0.0, st[10] + 1
        elif active and c.lateral_admittance_gain > 0:
            # (seated too: a wall pressing the plug sideways holds its push back)
            lateral = self._lat_axes.T @ force  # the chamfer's (or wall's) push across
            if (touching and short) or float(np.linalg.norm(lateral)) >= self.contact_threshold_N:
                lat_rate = np.clip(c.lateral_admittance_gain * lateral, -c.max_speed, c.max_speed)
        new = st[0:2] + dt * lat_rate
        norm = float(np.linalg.norm(new))
        if norm > c.max_lateral_offset_m:
            new *= c.max_lateral_offset_m / norm
        st[2:4] = (new - st[0:2]) / dt
        st[0:2] = new
        st[4] = mode
        self._lat[:] = new
        self._lat_rate[:] = st[2:4]
        xd.set_value(self._insert_group, st)
        return f_t, rate

    def _update(self, context: Context, xd: DiscreteValues) -> None:
        """The law's update (compiled: :func:`._layer_kernels.update`; the re-tare's and the
        insertion's phases here, between its ``sense`` and ``advance``).  A search in
        progress stops at the light touch, not at the threshold: in free space the estimate's
        model errors widen its spread, and a false contact would stop the search dead (a step
        in the joints' reference velocity), where a real touch passes from the threshold to
        the touch within a few steps.  The first touch only stops the search (the re-tare's
        lift follows at the search's acceleration, not the admittance's reversal on the
        estimate's touch-down overshoot); a search's speed ramps up at most as fast as the
        fastest search reaches its speed over ``lift_time_s``."""
        K = _layer_kernels
        t = context.get_time()
        if self.plan_time_input.HasValue(context):  # the reference behind the clock
            self._lag = t - float(self.plan_time_input.Eval(context)[0])
            self._draw1 = self._draw1_plan + self._lag
        lag, draw1, w = self._lag, self._draw1, self._w
        state = context.get_discrete_state()  # (one read of the groups)
        value = state.value
        plane, tare = value(self._plane_group), value(self._tare_group)
        f_d = self.desired_force_input.Eval(context)[0]
        lossy = self._lossy
        fs = value(self._fs_group) if lossy else self._none
        flags = K.update(
            t, lag, draw1, f_d, self.force_estimate_input.Eval(context),
            value(self._offset_group), plane, value(self._stop_group),
            value(self._contact_group), tare,
            value(self._drag_group) if self._drag is not None else self._none,
            self.measured_state_input.Eval(context) if self.estimates_surface else self._no_state,
            fs,
            *self._update_args,
        )  # fmt: skip
        # (Groups not written keep their value: Drake's update starts from the state.)
        if flags & K.F_STOP:
            xd.set_value(self._stop_group, self._stop_out)
        if flags & K.F_FIT:
            xd.set_value(self._plane_group, self._plane_out)
        if flags & K.F_CONTACT:
            self._contact[0] = w[K.W_IN_CONTACT]
            xd.set_value(self._contact_group, self._contact)
        if flags & K.F_DRAG:
            xd.set_value(self._drag_group, self._mu)
        if flags & K.F_PHASES:  # (then the kernel stopped before advance)
            self._phases(context, t, tare, xd)
            K.advance(t, lag, draw1, f_d, fs, *self._advance_args)
        if lossy:
            xd.set_value(self._fs_group, self._fs_value)
        # Arrays, not tuples, into the bindings: a tuple is converted element by element in
        # Python, where a pending SIGINT turned into a TypeError instead of the
        # KeyboardInterrupt the command line answers with exit 130.
        xd.set_value(self._offset_group, self._offset)  # (one binding call per group)
        xd.set_value(self._correction_group, self._correction)
        xd.set_value(self._feedforward_group, self._ff_out)

    def _phases(self, context: Context, t: float, tare: np.ndarray, xd: DiscreteValues) -> None:
        """The insertion's and the re-tare's parts of the update (Python: they run in some
        phases of some tasks only), between the compiled ``sense`` and ``advance``: they
        read and change the update's values ``self._w``."""
        K, w = _layer_kernels, self._w
        f_t = w[K.W_FT] if w[K.W_HAS_FT] > 0.0 else None
        touching, stopped = w[K.W_TOUCH] > 0.0, w[K.W_STOPPED] > 0.0
        if self._ins is not None:
            f_t, rate = self._insertion(
                context, t, w[K.W_FORCE : K.W_FORCE + 3], w[K.W_FHAT], w[K.W_DELTA], touching,
                w[K.W_NO_CONTACT], f_t, xd,
            )  # fmt: skip
            w[K.W_FT], w[K.W_HAS_FT] = (0.0, 0.0) if f_t is None else (f_t, 1.0)
            w[K.W_INSERT], w[K.W_HAS_INSERT] = (0.0, 0.0) if rate is None else (rate, 1.0)
        if w[K.W_PHASE] < 3 and not stopped and t < self._draw0:
            rate = self._retare(
                t, tare, w[K.W_DEPTH], w[K.W_IN_CONTACT], w[K.W_FHAT], w[K.W_PREV_RATE], xd
            )
            w[K.W_PHASE] = int(self._tare[0])
            w[K.W_RETARE], w[K.W_HAS_RETARE] = (0.0, 0.0) if rate is None else (rate, 1.0)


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

    def __init__(
        self,
        times: np.ndarray,
        g: np.ndarray,
        h: np.ndarray,
        board_normal,
        k_nominal: float,
        drawing: tuple[float, float],
        config: ForceLayerConfig,
        time_step: float,
        estimate_noise_std_N: float = 0.0,
        surface: SurfaceTables | None = None,
        hold_until_s: float = 0.0,
        force_limit_N: float | None = None,
        retare_s: float = 0.0,
        plan: np.ndarray | None = None,
        drag: DragTables | None = None,
        insertion: InsertionTables | None = None,
    ):
        super().__init__()
        n = g.shape[1]
        builder = DiagramBuilder()
        self.admittance = builder.AddNamedSystem(
            "admittance",
            NormalOffsetAdmittance(
                times,
                g,
                h,
                board_normal,
                k_nominal,
                drawing,
                config,
                time_step,
                estimate_noise_std_N,
                surface,
                hold_until_s,
                force_limit_N,
                retare_s,
                plan,
                drag,
                insertion,
            ),
        )
        total = builder.AddNamedSystem("reference_sum", Adder(2, 3 * n))
        builder.Connect(self.admittance.correction_output, total.get_input_port(1))
        builder.ExportInput(total.get_input_port(0), "desired_state")
        builder.ExportInput(self.admittance.desired_force_input, "desired_force")
        builder.ExportInput(self.admittance.force_estimate_input, "force_estimate")
        builder.ExportInput(self.admittance.measured_state_input, "measured_state")
        builder.ExportInput(self.admittance.plan_time_input, "plan_time")
        builder.ExportOutput(total.get_output_port(), "reference")
        builder.ExportOutput(self.admittance.feedforward_output, "feedforward")
        builder.ExportOutput(self.admittance.offset_output, "offset")
        builder.ExportOutput(self.admittance.correction_output, "correction")
        builder.ExportOutput(self.admittance.plane_output, "plane")
        builder.ExportOutput(self.admittance.protective_output, "protective")
        builder.ExportOutput(self.admittance.tare_output, "tare")
        builder.ExportOutput(self.admittance.drag_output, "drag")
        builder.ExportOutput(self.admittance.insertion_output, "insertion")
        builder.BuildInto(self)
        self.desired_state_input = self.GetInputPort("desired_state")
        self.desired_force_input = self.GetInputPort("desired_force")
        self.force_estimate_input = self.GetInputPort("force_estimate")
        self.measured_state_input = self.GetInputPort("measured_state")
        self.plan_time_input = self.GetInputPort("plan_time")
        self.plane_output = self.GetOutputPort("plane")
        self.protective_output = self.GetOutputPort("protective")
        #: The re-tare's state (NormalOffsetAdmittance): [phase, bias (N), ..., shift (N)].
        self.tare_output = self.GetOutputPort("tare")
        #: The drag's estimated friction coefficient and its updates (NormalOffsetAdmittance).
        self.drag_output = self.GetOutputPort("drag")
        #: The insertion's state (NormalOffsetAdmittance): lateral offset, mode, searches, jams.
        self.insertion_output = self.GetOutputPort("insertion")
        self.reference_output = self.GetOutputPort("reference")
        self.feedforward_output = self.GetOutputPort("feedforward")
        self.offset_output = self.GetOutputPort("offset")
        #: ``[g delta; g deltadot; 0]`` (3n), held over the period: reference - desired state.
        self.correction_output = self.GetOutputPort("correction")


def normal_offset_maps(
    kinematics, q: np.ndarray, board_normal, jacobian: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Per-sample g = J^-1 [0; -n] and h = J_v^T (-n) along joint samples ``q`` (T, n).

    ``kinematics`` is a :class:`fmil_drake.world.trajectory.ChainKinematics` (vectorized Jacobian,
    rows [w; v]).
    """
    n = np.asarray(board_normal, float)
    n = n / np.linalg.norm(n)
    J = kinematics.jacobian(q) if jacobian is None else jacobian  # (T, 6, nq)
    rhs = np.concatenate([np.zeros(3), -n])
    g = np.linalg.solve(J, np.broadcast_to(rhs, (len(q), 6))[..., None])[..., 0]
    h = J[:, 3:, :].transpose(0, 2, 1) @ (-n)
    return g, h


def resolve_layer_config(
    config: ForceLayerConfig,
    loop,
    stiffness: float,
    threshold_N: float,
    force_goal_N: float,
    start_lever_m: float,
    max_lever_m: float,
    loop_stiffness: float | None = None,
    damping: float = 0.0,
) -> ForceLayerConfig:
    """``config`` with its derived fields filled in (those it leaves null): the admittance
    gain, the search speed, the standoff and the offset's bound
    (:mod:`fmil_drake.systems.force_loop`).  ``loop``: the
    :class:`~fmil_drake.systems.force_loop.ContactLoop`; ``stiffness``: the contact stiffness
    the layer assumes (N/m); ``threshold_N``: the contact threshold; ``start_lever_m`` and
    ``max_lever_m``: the path's start point's and farthest point's distance from the assumed
    surface's centre (m).  The admittance's loop sees the contact's tangent stiffness and
    damping at the force goal (``loop_stiffness``, N/m, null: ``stiffness``; ``damping``,
    N s/m): a pad that stiffens and damps with the force gets the gain that keeps its
    margins there."""
    from dataclasses import replace

    from . import force_loop

    c = config
    changes = {}
    if c.admittance_gain is None:
        changes["admittance_gain"] = force_loop.admittance_gain(
            loop,
            stiffness if loop_stiffness is None else loop_stiffness,
            c.phase_margin_deg,
            damping,
            c.min_gain_margin,
        )
    if c.search_speed is None:
        overshoot = (
            c.touchdown_overshoot_N
            if c.touchdown_overshoot_N is not None
            else max(float(force_goal_N), c.min_touchdown_overshoot_N)
        )
        changes["search_speed"] = force_loop.search_speed(
            loop, stiffness, threshold_N, overshoot, c.max_search_speed
        )
    if c.landing_speed is None:
        changes["landing_speed"] = force_loop.search_speed(
            loop, stiffness, threshold_N, max(c.touch_force_N, threshold_N), c.max_search_speed
        )
    if c.seat_landing_speed is None and c.guard_m is not None:
        changes["seat_landing_speed"] = force_loop.search_speed(
            loop, stiffness, threshold_N, c.seat_overshoot_N, c.max_search_speed
        )
    if c.standoff_m is None:
        changes["standoff_m"] = force_loop.standoff(
            c.surface_offset_uncertainty_m,
            c.surface_tilt_uncertainty_deg,
            start_lever_m,
            c.standoff_margin_m,
        )
    if c.max_offset_m is None:
        changes["max_offset_m"] = force_loop.standoff(
            c.surface_offset_uncertainty_m,
            c.surface_tilt_uncertainty_deg,
            max_lever_m,
            c.standoff_margin_m,
        )
    return replace(c, **changes)


def surface_tables(
    h: np.ndarray,
    q: np.ndarray,
    path: np.ndarray,
    velocity: np.ndarray,
    centre,
    axes,
    measurement_age_s: float,
) -> SurfaceTables:
    """:class:`SurfaceTables` along the planned joints ``q`` (T, n) and tip path ``path``,
    ``velocity`` (T, 3) on the assumed surface (``centre``, in-plane ``axes`` (3, 2)).
    ``h`` (T, n) is :func:`normal_offset_maps`' J_v^T (-n), which is the depth row."""
    axes = np.asarray(axes, float)
    uv = (np.asarray(path, float) - np.asarray(centre, float)) @ axes
    return SurfaceTables(
        q=np.asarray(q, float),
        depth_row=np.asarray(h, float),
        uv=uv,
        uv_rate=np.asarray(velocity, float) @ axes,
        measurement_age_s=measurement_age_s,
    )
