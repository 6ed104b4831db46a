"""``fmil-drake identify``: the friction and payload model a user fits on the real robot.

What a user with a real UR5 does before trusting a sensorless force estimate: move the arm in
free space (no contact) through excitation trajectories, record what the robot measures (the
sensing profile's currents-as-torque and encoders, :mod:`fmil_drake.world.sensing`), run the
momentum observer on the nominal model *without* friction compensation, and fit its residual

    r ~= -(Fv v + a sat(v / va) + b sat(v / vb)) + sum_links Y_b(q) theta_b

per joint the friction (viscous, Coulomb with a linear zone of half-width ``va``, a
piecewise-linear Stribeck term reaching Coulomb at ``vb``), and for every link a mass and
first-moment correction theta_b = (dm, d(m c)) through the generalized gravity force
Y_b theta_b = J_v,b^T dm g + J_w,b^T ((R_WB d(m c)) x g) (the payload is wrist_3_link's part:
the pen and whatever the flange carries).  Everything comes from the data: the levels by
linear least squares, each joint's ``va`` and ``vb`` by variable projection (continuous, no
list of candidates), ``va`` at least the zone the observer's step needs
(:func:`~fmil_drake.world.sensing.stable_zone` of the fitted Coulomb level on the observer's
own model).  The simulated plant's friction is never read.  Constant per-joint
offsets are not fitted by default (``fit_offset``): near one pose they trade against gravity.

The arm is moved by the joint drives' own servo loop (Drake's ``JointStiffnessController``
with gravity compensation, on the drives' encoders: a real UR's joint servo runs inside the
drive at a higher rate than the controller's interface) about poses that trace the drawing
area (:func:`work_poses`); the whiteboard is moved ``board_clearance_m`` away, so nothing
touches (checked).  The fit is written as JSON (``friction_model.json``) for
``sensing.friction_model_file``; the observer then compensates the friction and runs on the
corrected model (:func:`observer_model`, below).
"""

from __future__ import annotations

import json
import logging
import os
import time
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..io.settings import IdentificationConfig, SensingParameters  # noqa: F401 (re-exported)
from .posture import start_posture
from .sensing import (
    FrictionModel,
    compensation_model,
    perturbed_urdf,
    stable_zone,
    start_mass_diagonal,
)

GRAVITY = np.array([0.0, 0.0, -9.81])
log = logging.getLogger("fmil_drake")


@dataclass
class Identified:
    friction: FrictionModel
    links: dict | None  # link name -> (dm, d(m c) in the link frame), or None
    rms_residual: np.ndarray  # per joint, N m, after the fit
    rms_before: np.ndarray  # per joint, N m, the residual's RMS before
    t: np.ndarray = field(repr=False, default=None)
    data: dict = field(repr=False, default=None)
    #: Per joint, the speed the excitation covered (rad/s, the fit's ``stribeck_coverage``
    #: quantile of |v|): the model is measured up to it.
    covered_speed: np.ndarray | None = None

    def to_dict(self) -> dict:
        out = {
            "friction": self.friction.to_dict(),
            "links": self.links,
            "rms_residual_Nm": self.rms_residual.tolist(),
            "rms_before_Nm": self.rms_before.tolist(),
        }
        if self.covered_speed is not None:
            out["covered_speed_rad_s"] = self.covered_speed.tolist()
        return out


def _first_guess(ident, model, tip, centre) -> np.ndarray:
    """A posture guess for the board centre: the start posture
    (:func:`~fmil_drake.world.posture.start_posture`) where the local IK solves from it,
    else the first demonstration's start pose (the posture branch the task uses; a table-top
    board's centre, for one, is not found from every ``q0`` that finds the drawing's start)."""
    from ..errors import UnreachableError
    from .kinematics import solve_tip_ik

    n = ident.cell.board_normal
    q0 = start_posture(ident.teaching)
    try:
        solve_tip_ik(model, tip, centre, n, q0)
        return q0
    except UnreachableError:
        if ident.teaching.demonstration.shape.endswith(".npz"):
            raise
        from .teacher_plan import teacher_path

        start = teacher_path(ident.teaching, 0).position[0]
        return solve_tip_ik(model, tip, start, n, q0)


def work_poses(ident, config: IdentificationConfig, t: np.ndarray) -> np.ndarray:
    """The excitation's centre (T, n): the joint configuration with the pen tip on the board
    (at its real position: it is moved away while identifying), perpendicular to it, tracing
    a slow Lissajous figure over the drawing area (``board.drawing_width_m`` square), so that
    the fit covers the poses the task will use; solved by IK at ``config.work_points``
    points and interpolated (cubic)."""
    from pydrake.trajectories import PiecewisePolynomial

    from .kinematics import solve_tip_ik
    from .scene import board_pose, make_plant_model

    cell = ident.cell
    model = make_plant_model(cell)
    tip = model.GetFrameByName("tool_tip")
    c = np.asarray(cell.board.center, float)
    R = board_pose(c, cell.board_normal).rotation().matrix()
    half = 0.5 * cell.board.drawing_width_m * config.work_area_fraction
    D = float(t[-1]) if len(t) > 1 else 1.0
    ts = np.linspace(0.0, D, config.work_points)
    q = _first_guess(ident, model, tip, c)
    knots = []
    for tk in ts:
        x = half * np.sin(2 * np.pi * tk / D)
        y = half * np.sin(4 * np.pi * tk / D)
        q = solve_tip_ik(model, tip, c + R[:, 0] * x + R[:, 1] * y, cell.board_normal, q)
        knots.append(q)
    spline = PiecewisePolynomial.CubicShapePreserving(ts, np.array(knots).T, True)
    # The same values as value(t) at each t, in one call.
    return np.ascontiguousarray(spline.vector_values(np.asarray(t, float)).T)


def excitation(ident, config: IdentificationConfig, centre=None):
    """(t, q, v) of the excitation sampled at the plant step: sum-of-sines about ``centre``
    ((T, n) or (n,); default :func:`work_poses`).  ``ident``: the scenario's
    :class:`~fmil_drake.io.scenario.Identification`, as every function here takes."""
    dt = ident.cell.simulation.time_step
    t = np.arange(0.0, config.duration_s + dt / 2, dt)
    q0 = work_poses(ident, config, t) if centre is None else np.asarray(centre, float)
    q0 = np.broadcast_to(q0, (len(t), np.shape(q0)[-1]))
    v0 = np.gradient(q0, dt, axis=0)
    A = np.asarray(config.amplitude_rad, float)
    f = np.asarray(config.frequencies_hz, float)
    n = q0.shape[1]
    # A smooth start: the amplitude ramps in over the settle time.
    ramp = np.clip(t / max(config.settle_s, dt), 0.0, 1.0) ** 2
    dramp = np.where(t < config.settle_s, 2 * t / max(config.settle_s, dt) ** 2, 0.0)
    q = np.array(q0, float)
    v = np.array(v0, float)
    for k in range(n):
        phase = 2 * np.pi * (k + 1) / (n + 1) * np.arange(1, len(f) + 1)
        s = sum(np.sin(2 * np.pi * fi * t + ph) - np.sin(ph) for fi, ph in zip(f, phase)) / len(f)
        ds = sum(
            2 * np.pi * fi * np.cos(2 * np.pi * fi * t + ph) for fi, ph in zip(f, phase)
        ) / len(f)
        q[:, k] += A[k] * ramp * s
        v[:, k] += A[k] * (ramp * ds + dramp * s)
    return t, q, v


def free_space_cell(cell, config: IdentificationConfig):
    """``cell`` (a :class:`~fmil_drake.io.scenario.Cell`) with its board moved
    ``config.board_clearance_m`` away along its normal and no obstacles: nothing to touch."""
    center = np.asarray(cell.board.center, float) - config.board_clearance_m * cell.board_normal
    board = replace(cell.board, center=[float(c) for c in center])
    return replace(cell, board=board, obstacles=())


def _without_obstacles(ident):
    """``ident`` in its cell without the obstacles (the press test's world)."""
    t = ident.teaching
    teaching = replace(
        t, cell=replace(t.cell, obstacles=()), taught=replace(t.taught, obstacles=())
    )
    return replace(ident, cell=replace(ident.cell, obstacles=()), teaching=teaching)


def _add_joint_servo(
    builder, station, model, traj, q0, config: IdentificationConfig, name: str
) -> None:
    """The arm moved along ``traj`` (joint positions and velocities) by Drake's
    ``JointStiffnessController``: ``config.kp`` and ``kd = 2 zeta sqrt(kp M_kk)`` at ``q0``.
    It stands for the drives' own servo loop, on their encoders at the plant's rate: it reads
    the ``station``'s ``truth.state``."""
    from pydrake.systems.controllers import JointStiffnessController
    from pydrake.systems.primitives import TrajectorySource

    kp = np.asarray(config.kp, float)
    kd = 2.0 * config.damping_ratio * np.sqrt(kp * start_mass_diagonal(model, q0))
    servo = builder.AddNamedSystem("joint_servo", JointStiffnessController(model, kp, kd))
    source = builder.AddNamedSystem(name, TrajectorySource(traj, 1))
    builder.Connect(station.port("truth.state"), servo.get_input_port_estimated_state())
    builder.Connect(source.get_output_port(), servo.get_input_port_desired_state())
    builder.Connect(servo.get_output_port_actuation(), station.actuation_input)


def _simulate_from(diagram, scene, q0, seed: int, t_end: float):
    """Simulate ``diagram`` from the arm at rest at ``q0`` (its random sources seeded) to
    ``t_end``; returns the root context."""
    from pydrake.common import RandomGenerator
    from pydrake.systems.analysis import Simulator

    sim = Simulator(diagram)
    ctx = sim.get_mutable_context()
    diagram.SetRandomContext(ctx, RandomGenerator(seed))
    plant_ctx = scene.plant.GetMyMutableContextFromRoot(ctx)
    scene.plant.SetPositions(plant_ctx, scene.ur5, q0)
    scene.plant.SetVelocities(plant_ctx, scene.ur5, np.zeros(len(q0)))
    sim.Initialize()
    sim.AdvanceTo(t_end)
    return ctx


def record_excitation(ident, config: IdentificationConfig):
    """Simulate the excitation; returns (t, measured state, observer residual, exact state,
    observer model), all at the control period.  The station's board is moved away, and its
    observer runs on the uncorrected model (what is being calibrated) compensating no
    friction."""
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import LogVectorOutput
    from pydrake.trajectories import PiecewisePolynomial

    from .scene import make_plant_model
    from .station import Station, StationOptions

    free = free_space_cell(ident.cell, config)
    p = ident.sensing.parameters
    period = ident.sensing.control_period_s
    dt = free.simulation.time_step
    builder = DiagramBuilder()
    model = make_plant_model(free)
    t, q, v = excitation(
        ident, config, work_poses(ident, config, np.arange(0.0, config.duration_s + dt / 2, dt))
    )
    traj = PiecewisePolynomial.CubicHermite(t, q.T, v.T)
    obs_model = observer_model(ident, p, corrected=False)  # what is being calibrated
    station = builder.AddSystem(
        Station(
            free,
            ident.sensing,
            StationOptions(
                model=model, observer_model=obs_model, observer_friction=None, kalman_pose=q[0]
            ),
        )
    )
    _add_joint_servo(builder, station, model, traj, q[0], config, "excitation")
    logs = {
        "measured": LogVectorOutput(station.port("ur5.state_measured"), builder, period),
        "residual": LogVectorOutput(
            station.port("ur5.external_torque_estimated"), builder, period
        ),
        "contact": LogVectorOutput(station.port("truth.contact_forces"), builder, period),
    }
    ctx = _simulate_from(builder.Build(), station.scene, q[0], ident.sensing.seed, float(t[-1]))
    out = {k: sink.FindLog(ctx).data().T.copy() for k, sink in logs.items()}
    ts = logs["measured"].FindLog(ctx).sample_times()
    if np.abs(out["contact"]).max() > 1e-9:
        raise InputError(
            "identification.board_clearance_m: the arm touched something during the "
            f"free-space excitation with the board moved {config.board_clearance_m:g} m "
            "away: move it farther, or the excitation's amplitude_rad down"
        )
    return ts, out, obs_model


#: The arm's moving links, whose mass and centre of mass the fit corrects (wrist_3_link
#: carries the pen and any payload).
LINKS = (
    "shoulder_link",
    "upper_arm_link",
    "forearm_link",
    "wrist_1_link",
    "wrist_2_link",
    "wrist_3_link",
)


def gravity_regressor(model, q: np.ndarray) -> np.ndarray:
    """Y(q) (T, n, 4 L): the generalized gravity force of a mass change dm and a first-moment
    change d(m c) (link frame) of each link of :data:`LINKS`:
    Y_b theta_b = J_v,b^T dm g + J_w,b^T ((R_WB d(m c)) x g), linear in theta_b."""
    from pydrake.multibody.tree import JacobianWrtVariable

    ctx = model.CreateDefaultContext()
    world = model.world_frame()
    frames = [model.GetBodyByName(b).body_frame() for b in LINKS]
    n, L = model.num_velocities(), len(frames)
    J = np.empty((len(q), L, 6, n))
    R = np.empty((len(q), L, 3, 3))
    for i, qi in enumerate(q):
        model.SetPositions(ctx, qi)
        for b, frame in enumerate(frames):
            J[i, b] = model.CalcJacobianSpatialVelocity(
                ctx, JacobianWrtVariable.kV, frame, np.zeros(3), world, world
            )
            R[i, b] = model.CalcRelativeRotationMatrix(ctx, world, frame).matrix()
    out = np.empty((len(q), n, L, 4))
    out[..., 0] = np.einsum("tbkn,k->tnb", J[:, :, 3:], GRAVITY)
    # (R_WB e_j) x g for each link axis j, then through the angular Jacobian.
    torque_dir = np.cross(np.swapaxes(R, 2, 3), GRAVITY)  # (T, L, j, 3)
    out[..., 1:] = np.einsum("tbkn,tbjk->tnbj", J[:, :, :3], torque_dir)
    return out.reshape(len(q), n, 4 * L)


def corrected_urdf(urdf: str, links: dict) -> str:
    """The URDF with each link's identified (dm, d(m c)) applied: mass m + dm, centre of mass
    (m c + d(m c)) / (m + dm) in the link frame (rotational inertia kept)."""
    import re

    def link(m: re.Match) -> str:
        block = m.group(0)
        name = m.group(1)
        if name not in links:
            return block
        dm, *dmc = links[name]
        mass = float(re.search(r'<mass value="([^"]+)"/>', block).group(1))
        xyz = np.array(
            [
                float(x)
                for x in re.search(r'<inertial>\s*<origin xyz="([^"]+)"', block).group(1).split()
            ]
        )
        new_mass = mass + dm
        if new_mass <= 0.1 * mass:  # not identifiable this way: keep the link
            return block
        com = (mass * xyz + np.asarray(dmc)) / new_mass
        block = re.sub(r'<mass value="[^"]+"/>', f'<mass value="{new_mass!r}"/>', block)
        return re.sub(
            r'(<inertial>\s*<origin xyz=")[^"]+"',
            lambda o: o.group(1) + " ".join(repr(float(c)) for c in com) + '"',
            block,
        )

    return re.sub(r'<link name="([^"]+)">.*?</link>', link, urdf, flags=re.S)


def _friction_columns(v: np.ndarray, va: float, vb: float | None, offset: bool) -> np.ndarray:
    cols = [-v, -np.clip(v / va, -1, 1)]
    if vb is not None:
        cols.append(-np.clip(v / vb, -1, 1))
    if offset:
        cols.append(-np.ones_like(v))
    return np.column_stack(cols)


def observer_lag_filter(gain: float, period: float) -> tuple[np.ndarray, np.ndarray]:
    """(b, a) of the momentum observer's response to an external torque: the first-order
    lag ``r' = k (tau - r)`` discretized as the observer is (trapezoid, one control period).
    The fit passes its model's columns through it, so that the residual's lag (a 6.7 ms time
    constant at k = 150/s) is not read as a wider Coulomb zone."""
    g = 0.5 * gain * period
    return np.array([g, g]) / (1.0 + g), np.array([1.0, -(1.0 - g) / (1.0 + g)])


def _lagged(columns: np.ndarray, lag) -> np.ndarray:
    from scipy.signal import lfilter

    return columns if lag is None else lfilter(lag[0], lag[1], columns, axis=0)


class _ShapeCost:
    """One joint's variable-projection cost: the residual's sum of squares after the best
    viscous, Coulomb and Stribeck levels for a shape (va, vb), through the observer's lag."""

    def __init__(self, v: np.ndarray, r: np.ndarray, lag):
        self.v, self.r, self.lag = v, r, lag
        self.viscous = _lagged(-v, lag)  # the one column that has no shape
        self.rr = float(r @ r)
        self._columns = None
        if lag is not None:  # the shaped columns computed in place (:mod:`._ident_kernels`)
            from ._ident_kernels import lagged_saturations

            (b0, b1), (_, a1) = lag
            self._columns = {m: np.empty((len(v), m)) for m in (2, 3)}
            for A in self._columns.values():
                A[:, 0] = self.viscous
            self._kernel = (lagged_saturations, np.ascontiguousarray(v, dtype=float))
            self._kernel += (float(b0), float(b1), float(a1))

    def _sat(self, speed: float) -> np.ndarray:
        z = self.v / speed
        np.minimum(z, 1.0, out=z)
        np.maximum(z, -1.0, out=z)
        return _lagged(-z, self.lag)

    def _stacked(self, va: float, vb: float | None) -> np.ndarray:
        """The columns ``[viscous, sat(va), sat(vb)]`` (the last where ``vb``), C order."""
        if self._columns is None:
            return np.column_stack(
                [self.viscous, self._sat(va)] + ([self._sat(vb)] if vb is not None else [])
            )
        A = self._columns[2 if vb is None else 3]
        kernel, v, b0, b1, a1 = self._kernel
        kernel(v, b0, b1, a1, va, 0.0 if vb is None else vb, A)
        return A

    def __call__(self, va: float, vb: float | None) -> float:
        A = self._stacked(va, vb)
        Ar = A.T @ self.r
        try:
            x = np.linalg.solve(A.T @ A, Ar)
        except np.linalg.LinAlgError:
            x = np.linalg.lstsq(A, self.r, rcond=None)[0]
        return self.rr - float(x @ Ar)


def _joint_shape(
    v: np.ndarray,
    r: np.ndarray,
    floor: float,
    config: IdentificationConfig,
    lag=None,
    start: tuple | None = None,
) -> tuple[float, float | None]:
    """One joint's Coulomb zone half-width ``va`` and Stribeck speed ``vb`` (None: no
    Stribeck term) fitted to its residual ``r`` (the links' part removed): a log grid (or,
    given the previous round's ``start``, from there), then a bounded Nelder-Mead on
    (log va, log(vb / va - 1.5)).  ``va`` is searched from ``floor`` (the step's stable zone)
    to ``identification.zone_max_rad_s``; ``vb`` up to the speed the data covers
    (``identification.stribeck_coverage`` quantile of |v|): a Stribeck speed the excitation
    never passed cannot be told from viscous friction."""
    from scipy.optimize import minimize

    hi = float(config.zone_max_rad_s)
    lo = min(max(floor, 1e-4), hi)
    vb_hi = float(np.quantile(np.abs(v), config.stribeck_coverage))
    if lo >= hi or vb_hi <= 1.5 * lo * 1.01:
        return lo, None
    shape_cost = _ShapeCost(v, r, lag)

    def cost(z):
        return shape_cost(
            float(np.exp(z[0])),
            float(np.exp(z[0])) * (1.5 + float(np.exp(z[1]))),
        )

    bounds = [(np.log(lo), np.log(hi)), (np.log(1e-2), np.log(max(vb_hi / lo - 1.5, 2e-2)))]
    clip = lambda z: tuple(float(np.clip(x, *b)) for x, b in zip(z, bounds))  # noqa: E731
    if start is not None:
        va0, vb0 = start
        starts = [clip((np.log(va0), np.log(max((vb0 or 2 * va0) / va0 - 1.5, 1e-2))))]
    else:
        grid = [
            (a, b)
            for a in np.linspace(*bounds[0], config.shape_grid)
            for b in np.linspace(*bounds[1], config.shape_grid)
            if np.exp(a) * (1.5 + np.exp(b)) <= vb_hi
        ] or [(bounds[0][0], bounds[1][0])]
        costs = np.array([cost(z) for z in grid])
        # The cost has a kink wherever a sample's speed crosses va or vb: the best few grid
        # points each start a Nelder-Mead, and the best end wins.
        starts = [grid[i] for i in np.argsort(costs)[: config.shape_starts]]
    options = {"xatol": config.shape_tolerance, "fatol": 0.0, "maxiter": 400}
    out = min(
        (minimize(cost, z, method="Nelder-Mead", bounds=bounds, options=options) for z in starts),
        key=lambda o: o.fun,
    )
    va = float(np.exp(out.x[0]))
    vb = va * (1.5 + float(np.exp(out.x[1])))
    plain = minimize(
        lambda z: shape_cost(float(np.exp(z[0])), None),
        [out.x[0]],
        method="Nelder-Mead",
        bounds=bounds[:1],
        options=options,
    )
    if plain.fun <= out.fun * (1.0 + config.stribeck_min_gain) or vb > vb_hi:
        return float(np.exp(plain.x[0])), None
    return va, vb


def fit(ident, config: IdentificationConfig, t, data, obs_model) -> Identified:
    """The friction (per joint) and link-correction (shared) fit of the residual, from the
    data alone: the linear levels by least squares, each joint's zone and Stribeck speed by
    variable projection (:func:`_joint_shape`), alternated ``config.fit_rounds`` times with
    the links' fit.  The only model it reads is the observer's own (its mass diagonal gives
    the zone the step needs, :func:`~fmil_drake.world.sensing.stable_zone`)."""
    n = obs_model.num_velocities()
    keep = t >= config.settle_s
    q = data["measured"][keep, :n]
    v = data["measured"][keep, n:]
    r = data["residual"][keep]
    sensing = ident.sensing
    mass = start_mass_diagonal(obs_model, sensing.reference_posture)
    period = sensing.control_period_s
    lags = [observer_lag_filter(k, period) for k in sensing.observer.gains]
    Y = gravity_regressor(obs_model, q) if config.payload else None
    if Y is not None:
        Y = np.stack([_lagged(Y[:, k], lags[k]) for k in range(n)], axis=1)
    T = len(q)

    def solve(shapes):
        blocks = [
            _lagged(_friction_columns(v[:, k], va, vb, config.fit_offset), lags[k])
            for k, (va, vb) in enumerate(shapes)
        ]
        widths = [b.shape[1] for b in blocks]
        A = np.zeros((T * n, sum(widths) + (Y.shape[2] if Y is not None else 0)))
        col = 0
        for k, b in enumerate(blocks):
            A[k::n, col : col + b.shape[1]] = b
            col += b.shape[1]
        if Y is not None:
            A[:, col:] = Y.reshape(T * n, Y.shape[2])
        x, *_ = np.linalg.lstsq(A, r.reshape(-1), rcond=1e-6)
        res = (A @ x - r.reshape(-1)).reshape(T, n)
        per_joint = np.split(x[:col], np.cumsum(widths)[:-1])
        return per_joint, x[col:], np.sqrt((res**2).mean(axis=0))

    shapes = [(float(config.zone_guess_rad_s), None)] * n
    for round_ in range(config.fit_rounds):
        per_joint, theta, _ = solve(shapes)
        coulomb = np.array(
            [
                abs(w[1] + (w[2] if vb is not None else 0.0))
                for w, (_, vb) in zip(per_joint, shapes)
            ]
        )
        floor = stable_zone(coulomb, mass, sensing.time_step)
        friction_part = r - (Y @ theta if Y is not None else 0.0)
        shapes = [
            _joint_shape(
                v[:, k],
                friction_part[:, k],
                floor[k],
                config,
                lags[k],
                shapes[k] if round_ else None,
            )
            for k in range(n)
        ]
    per_joint, theta, rms = solve(shapes)
    Fv, a, b, F0, va, vb = (np.zeros(n) for _ in range(6))
    for k, (w, (zone, stribeck)) in enumerate(zip(per_joint, shapes)):
        Fv[k], a[k], va[k] = w[0], w[1], zone
        if config.fit_offset:
            F0[k] = w[-1]
        if stribeck is not None:
            b[k], vb[k] = w[2], stribeck
        else:
            vb[k] = 2 * zone
    links = None
    if Y is not None:
        links = {name: theta[4 * i : 4 * i + 4].tolist() for i, name in enumerate(LINKS)}
    return Identified(
        FrictionModel(Fv, a, b, va, vb, F0),
        links,
        rms,
        np.sqrt((r**2).mean(axis=0)),
        t,
        data,
        np.quantile(np.abs(v), config.stribeck_coverage, axis=0),
    )


def press_depth(ident, config: IdentificationConfig, model, q_surface) -> float:
    """How far past the assumed surface the press test's set-point goes (m), where
    ``identification.press_depth_m`` is null: the depth that presses
    F = max(``force.goal_N``, ``press_force_floor_N``) through the tool's contact (the task's
    stiffness prior at F) in series with the joint servo's compliance along the normal,
    ``n^T J_v K_p^-1 J_v^T n`` at the pose on the surface (``q_surface``; ``K_p`` the servo's
    ``kp``).  The prior is a guess: a stiffer contact presses harder, a softer one less."""
    from pydrake.multibody.tree import JacobianWrtVariable

    force = max(float(ident.force_goal_N), float(config.press_force_floor_N))
    prior = float(ident.stiffness_prior(force))
    ctx = model.CreateDefaultContext()
    model.SetPositions(ctx, np.asarray(q_surface, float))
    world = model.world_frame()
    J = model.CalcJacobianTranslationalVelocity(
        ctx, JacobianWrtVariable.kV, model.GetFrameByName("tool_tip"), np.zeros(3), world, world
    )
    g = J.T @ ident.cell.board_normal
    servo = float(g @ (g / np.asarray(config.kp, float)))
    return force * (1.0 / prior + servo)


def press_trajectory(ident, config: IdentificationConfig, model):
    """(t, q) of the press: the pen tip at the board's centre, perpendicular to it, moved along
    the normal from the standoff into the board and back (IK at 21 depths, interpolated
    linearly in time), held for a quarter of the time at the deepest."""
    from .kinematics import solve_tip_ik

    tip = model.GetFrameByName("tool_tip")
    c = np.asarray(ident.cell.board.center, float)
    n = ident.cell.board_normal
    q = _first_guess(ident, model, tip, c + config.press_standoff_m * n)
    depth = config.press_depth_m
    if depth is None:
        depth = press_depth(ident, config, model, solve_tip_ik(model, tip, c, n, q))
    depths = np.linspace(-config.press_standoff_m, depth, 21)
    knots = []
    for d in depths:
        q = solve_tip_ik(model, tip, c - d * n, n, q)
        knots.append(q)
    knots = np.array(knots)
    D = config.press_duration_s
    t_in = np.linspace(0.0, 0.375 * D, len(knots))
    t = np.concatenate([t_in, [0.625 * D], 0.625 * D + t_in[1:]])
    q = np.concatenate([knots, knots[-1:], knots[-2::-1]])
    return t, q


def record_press(ident, config: IdentificationConfig, links: dict | None, friction):
    """Simulate the press against the board where it stands; returns (t, measured tip depth
    beyond the assumed surface (m, from the measured joints), the observer's normal force
    estimate (N)), at the control period.  The observer runs on the model with the identified
    link corrections ``links`` and compensates the identified ``friction``, as in the task
    (the station's observer options)."""
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import LogVectorOutput
    from pydrake.trajectories import PiecewisePolynomial

    from .scene import make_plant_model
    from .station import Station, StationOptions
    from .trajectory import ChainKinematics

    s = _without_obstacles(ident)
    p = s.sensing.parameters
    period = s.sensing.control_period_s
    builder = DiagramBuilder()
    model = make_plant_model(s.cell)
    t, q = press_trajectory(s, config, model)
    traj = PiecewisePolynomial.FirstOrderHold(t, q.T)
    obs_model = _corrected_observer_model(s, p, links)
    station = builder.AddSystem(
        Station(
            s.cell,
            s.sensing,
            StationOptions(
                model=model, observer_model=obs_model, observer_friction=friction, kalman_pose=q[0]
            ),
        )
    )
    _add_joint_servo(builder, station, model, traj, q[0], config, "press")
    logs = {
        "measured": LogVectorOutput(station.port("ur5.state_measured"), builder, period),
        "force": LogVectorOutput(station.port("tool.force_estimated"), builder, period),
    }
    ctx = _simulate_from(builder.Build(), station.scene, q[0], s.sensing.seed, float(t[-1]))
    x = logs["measured"].FindLog(ctx).data().T
    F = logs["force"].FindLog(ctx).data().T
    ts = logs["measured"].FindLog(ctx).sample_times()
    n = s.cell.board_normal
    kin = ChainKinematics.from_plant(obs_model, obs_model.GetFrameByName("tool_tip"))
    _, tip = kin.fk(x[:, : model.num_positions()])
    depth = -(tip - np.asarray(s.cell.board.center, float)) @ n
    return ts, depth, F @ n


def _corrected_observer_model(ident, p, links):
    """The observer's model with the link corrections just identified (the cell's tool on
    the flange: the press test reads its tip)."""
    return observer_model(ident, p, corrected=bool(links), links=links or None)


class NoContactMeasured(RuntimeError):
    """The press test measured no contact it can fit (where the board's centre is not a
    surface the tool presses on, e.g. a socket there): the model leaves its contact out."""


def press_stiffness(ident, config: IdentificationConfig, links: dict | None, friction) -> dict:
    """The press test's least-squares fit ``F = k (d - d0)`` of the force estimate averaged
    per depth bin (``press_bins``), over the bins whose mean is above ``press_min_force_N``:
    the contact stiffness k (N/m, pen and board in series) and where the surface is (d0, m
    beyond the assumed one), with the fit's RMS (N)."""
    t, d, F = record_press(ident, config, links, friction)
    settled = t >= config.press_settle_s
    t, d, F = t[settled], d[settled], F[settled]
    # The estimate's noise (about 1.3 N per sample under CB3) and its lag (the in-stroke
    # reads low, the out-stroke high) average out in the mean force per depth bin of both
    # strokes (bins of equal sample counts: the servo's compliance keeps most of the press
    # within a few tenths of a mm); the fit is over the bins whose mean is above the
    # threshold.
    edges = np.quantile(d, np.linspace(0.0, 1.0, config.press_bins + 1))  # equal counts
    which = np.clip(np.digitize(d, edges) - 1, 0, config.press_bins - 1)
    count = np.bincount(which, minlength=config.press_bins)
    full = count > 0
    depth = np.bincount(which, d, config.press_bins)[full] / count[full]
    force = np.bincount(which, F, config.press_bins)[full] / count[full]
    on = force > config.press_min_force_N
    if on.sum() < 3:
        raise NoContactMeasured(
            "identification: the press test found no contact (the board "
            "is further than identification.press_depth_m)"
        )
    A = np.column_stack([depth[on], -np.ones(on.sum())])
    (k, kd0), *_ = np.linalg.lstsq(A, force[on], rcond=None)
    if not k > 0:
        raise NoContactMeasured(
            f"identification: the press test's fit gives a contact "
            f"stiffness of {k:.4g} N/m (the force estimate does not grow "
            "with the depth): no contact was measured; check "
            "identification.press_depth_m and press_standoff_m against "
            "where the board is"
        )
    res = A @ np.array([k, kd0]) - force[on]
    return {
        "stiffness_N_per_m": float(k),
        "surface_offset_m": float(kd0 / k),
        "rms_N": float(np.sqrt(np.mean(res**2))),
        "bins": int(on.sum()),
        "max_force_N": float(force.max()),
    }


def identify_model(ident, config: IdentificationConfig | None = None) -> dict:
    """Run the excitation and the fit, then the press test (``config.press``); returns the
    model file's data (plain JSON types).  ``config``: ``ident.config`` where None."""
    config = config or ident.config
    start = time.perf_counter()
    t, data, obs_model = record_excitation(ident, config)
    result = fit(ident, config, t, data, obs_model)
    out = _rounded(result.to_dict())
    if config.press:
        try:
            out["contact"] = _rounded(
                press_stiffness(
                    ident, config, out["links"], FrictionModel.from_dict(out["friction"])
                )
            )
        except NoContactMeasured as e:  # the model holds no contact: the layer's prior stands
            log.warning("%s; the force layer keeps its contact stiffness prior", e)
    return {
        "sensing_profile": ident.sensing.profile,
        "control_period_s": ident.sensing.control_period_s,
        **out,
        "duration_s": config.duration_s,
        "wall_time_s": time.perf_counter() - start,
    }


def _rounded(data, digits: int = 8):
    """``data`` with every float rounded to ``digits`` significant digits and values below
    1e-9 set to zero: the least-squares solution differs in the last bits with the BLAS
    thread count (and unidentifiable parameters are pure round-off), and a demonstration must
    be the same in a worker process as in this one."""
    if isinstance(data, dict):
        return {k: _rounded(v, digits) for k, v in data.items()}
    if isinstance(data, (list, tuple)):
        return [_rounded(v, digits) for v in data]
    if isinstance(data, float):
        if abs(data) < 1e-9:  # an unidentifiable parameter's round-off: zero
            return 0.0
        return float(f"{data:.{digits - 1}e}")
    return data


def _check_press_reach(ident) -> None:
    """The press test presses at the board's centre: refuse (exit 2, naming
    ``board.center``) before the excitation when the tool cannot reach it there."""
    from .kinematics import tip_reachable
    from .scene import make_plant_model
    from .scene_checks import Finding, SceneCheckError

    cell = ident.cell
    model = make_plant_model(cell)
    if not tip_reachable(
        model,
        model.GetFrameByName("tool_tip"),
        cell.board.center,
        cell.board_normal,
        start_posture(ident.teaching),
    ):
        c = np.round(cell.board.center, 3).tolist()
        raise SceneCheckError(
            cell.label,
            [
                Finding(
                    "reachability",
                    "board.center",
                    "identify's press test is out of the UR5's reach: no pose puts the tool "
                    f"tip at {c} m perpendicular to the board",
                )
            ],
        )


def identify(
    ident,
    out_dir: str | Path,
    config: IdentificationConfig | None = None,
    *,
    record: dict | None = None,
) -> dict:
    """``fmil-drake identify``: :func:`identify_model`, written to ``out_dir``'s
    ``friction_model.json`` (for ``sensing.friction_model_file``) with its ``run.json``
    (``record``: the scenario's plain data it holds); returns its data.  ``out_dir`` follows
    the run folders' rules (:class:`~fmil_drake.io.run_folder.RunFolder`, checked before the
    excitation): new, empty, or an earlier ``identify``'s, replaced whole when complete."""
    from ..io.run_folder import RunFolder

    folder = RunFolder(out_dir, command="identify")
    if (config or ident.config).press:
        _check_press_reach(ident)
    with folder as work:
        summary = identify_model(ident, config)
        (work / "friction_model.json").write_text(json.dumps(summary, indent=2) + "\n")
        folder.commit("ok", record or {})
    return summary


# ---------------------------------------------------------------------------------------------
# the identified model, as the observer uses it (the diagrams' observer model and friction)
# ---------------------------------------------------------------------------------------------
def observer_model(ident, p: SensingParameters, corrected: bool = True, links: dict | None = None):
    """The robot model the observer runs on: the exact one under ``ideal``, else a model with
    the profile's mass and centre-of-mass errors (a second plant, never the simulated one),
    and, with ``friction_compensation: identified`` (and ``corrected``), the identified link
    mass and centre-of-mass corrections applied to it (``links``: those corrections given
    instead, as identification has them before it saves them).  The scenario's tool is
    welded to the flange, as in the scene.  ``ident``: the scenario's
    :class:`~fmil_drake.io.scenario.Identification`."""
    from ..paths import models_dir
    from .scene import _add_robot, make_parser, make_plant_model

    if links is None and corrected and p.friction_compensation == "identified" and p.has_friction:
        links = identified_model(ident).get("links")
    if not (p.mass_error or p.com_error_m or links):
        return make_plant_model(ident.cell)
    from pydrake.multibody.plant import MultibodyPlant

    plant = MultibodyPlant(time_step=ident.cell.simulation.time_step)
    urdf = perturbed_urdf(
        (models_dir() / "ur5" / "ur5.urdf").read_text(),
        ident.sensing.seed,
        p.mass_error,
        p.com_error_m,
    )
    if links:
        urdf = corrected_urdf(urdf, links)
    _add_robot(plant, make_parser(plant), urdf, tool=ident.cell.tool_url)
    plant.Finalize()
    return plant


# ---------------------------------------------------------------------------- sensor model


def observer_friction(ident, obs_model) -> dict:
    """The observer's friction compensation for ``ident``'s sensing: keyword argument
    ``friction``
    (a :class:`FrictionModel` or None; the nominal one's zone sized by the observer's own
    model) of :class:`~fmil_drake.systems.momentum_observer.MomentumObserver`."""
    sensing = ident.sensing
    p = sensing.parameters
    if p.friction_compensation == "identified" and p.has_friction:
        return {"friction": FrictionModel.from_dict(identified_model(ident)["friction"])}
    return {
        "friction": compensation_model(
            p,
            sensing.seed,
            start_mass_diagonal(obs_model, sensing.reference_posture),
            sensing.time_step,
        )
    }


def identified_model(ident) -> dict:
    """The identified friction/payload model's data: ``sensing.friction_model_file``, or (no
    file) :func:`fmil_drake.world.identification.identify_model` run for this scenario, kept
    in this machine's cache (:func:`_disk_cache`) for the same robot, sensing, board,
    identification settings and code.  Nothing is kept in the process: a pipeline identifies
    as its own stage and hands the file on
    (:func:`fmil_drake.run.pipeline.with_identified_model`)."""
    from ..io.model_file import read_model_file

    p = ident.sensing.parameters
    profile = ident.sensing.profile
    if p.friction_model_file:
        return read_model_file(p.friction_model_file, profile)
    cached = _disk_cache(_identification_key(ident))
    if cached is not None and cached.is_file():
        try:
            return read_model_file(cached, profile)
        except InputError as e:  # truncated, another schema: identify again
            log.warning("the identification cache is unreadable (%s): identifying again", e)
    data = identify_model(ident)
    if cached is not None:
        try:  # shared by this machine's processes (workers, kernels,
            cached.parent.mkdir(parents=True, exist_ok=True)  # commands)
            tmp = cached.with_suffix(f".{os.getpid()}.tmp")
            tmp.write_text(json.dumps(data))
            os.replace(tmp, cached)
        except OSError:
            pass
    return data


def _disk_cache(key: str) -> Path | None:
    """Where this machine keeps the identified model for ``key``: the user's cache folder
    (``XDG_CACHE_HOME`` or ``~/.cache``)/fmil-drake/identified/, the file named by a hash of
    the key and of the identification code (a code change identifies again); None when
    ``FMIL_DRAKE_NO_CACHE`` is set."""
    if os.environ.get("FMIL_DRAKE_NO_CACHE"):
        return None
    import hashlib

    package = Path(__file__).parent.parent
    code = b"".join(
        (package / name).read_bytes()
        for name in (
            "world/sensing.py",
            "world/identification.py",
            "world/_ident_kernels.py",
            "world/station.py",
            "systems/momentum_observer.py",
            "io/settings.py",
        )
    )
    digest = hashlib.sha256(key.encode() + code).hexdigest()[:32]
    root = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    return root / "fmil-drake" / "identified" / f"{digest}.json"


def _identification_key(ident) -> str:
    """What the identified model depends on (the robot and its tool, its resolved sensing,
    the board's place, the identification settings, the seed and the rate): the slice's
    content, never a scenario's text."""
    from ..io.typed_yaml import to_dict

    sensing, cell = ident.sensing, ident.cell
    return json.dumps(
        [
            sensing.profile,
            to_dict(sensing.parameters),
            to_dict(ident.config),
            to_dict(cell.robot),
            to_dict(cell.board),
            to_dict(cell.simulation),
            to_dict(sensing.observer),
            to_dict(sensing.sensor_noise),
            sensing.seed,
            sensing.control_period_s,
            cell.tool_url,
        ],
        sort_keys=True,
    )
