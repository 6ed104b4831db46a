"""Sensing as a real UR5 has it (issue 12): joint friction, current-based torque, encoder
quantization, noise, latency, the controller's rate and an inexact observer model.

``sensing.profile`` picks one of three profiles; every field below can be overridden in the
scenario (``sensing: {profile: e-series, latency_cycles: 3}``).  Figures and their sources
(tags as in ``shared/NOTES.md``: [P] primary text read, [S] a third-party copy of a paper's
values, [NF] not found: chosen here):

* ``ideal``: today's best case, kept for the paper comparison: no friction, the torque the
  plant applied, the exact state, no latency, an exact observer model, 1 kHz.
* ``e-series`` (UR5e, 500 Hz) and ``cb3`` (UR5 CB3, 125 Hz) [P: UR RTDE guide]:

  - **Joint friction** tau_f = -(Fv v + Coulomb/Stribeck(v) + F0), joint side (the motor current
    does not see it).  Viscous Fv: UR5e [4.75, 10.73, 3.82, 2.95, 1.14, 1.88] N m s/rad [S:
    Clochiatti et al., Robotica 42(7), 2024]; CB3 [NF]: the UR10e values [21.26, 20.22, 10.38,
    3.58, 2.49, 3.03] [P: shamilmamedov/dynamic_calibration, UR10E_parameters.txt] scaled by the
    UR5/UR10 effort-limit ratio [150/330, 150/330, 1, 28/56, 28/56, 28/56].  Coulomb Fc and offset
    F0 [NF for the UR5]: the UR10e's [12.55, 13.27, 4.99, 2.00, 2.69, 2.30] N m and [0.20, -0.75,
    0.20, 0.055, -0.010, 0.043] N m [P: same file] scaled by the same ratio, for both profiles.
    Stribeck: friction at the end of the linear zone ``stribeck_ratio`` x Fc, reaching Fc at
    ``stribeck_velocity_rad_s``; 0.73 and 0.12 rad/s from the one published UR wrist fit
    sgn(v)(0.2954 - 0.0798 e^(-24.78|v|) + 0.2347|v|) A [P, weak: rocos-sia/UR_RTDE_Dynamics]
    (0.2156 / 0.2954 = 0.73 at rest, within 5 % of Fc after 3/24.78 s).
  - **Torque from currents**: torque constants 12.6 N m/A (base, shoulder, elbow) and
    9.3 N m/A (wrists) [S: Kovincic 2019 / Raviola 2021 as quoted], used for both profiles (the
    UR5e's are not published [NF]).  Current noise [NF]: 10 mA (e-series), 30 mA (CB3) standard
    deviation, chosen so that the CB3's static tip-force noise through our observer is of the
    order of the 3.6 N sigma of UR's built-in CB3 estimate [P: UR forum thread t/229] before
    filtering; current quantization 1 mA [NF].
  - **Encoders**: 1e-5 rad per count [NF: NOTES' defensible assumption]; joint-velocity noise
    [NF] 5e-4 rad/s (e-series) and 1e-3 rad/s (CB3).
  - **Latency**: measurements reach the observer and the controller ``latency_cycles`` control
    periods late (the sample taken at t_{k-1} is used at t_k), and the command is held for a
    period: a round trip of 2 cycles, the low end of the UR10e's 2-3 cycles (4-6 ms) at 500 Hz
    [P: Universal_Robots_Client_Library issue #86]; 1 for both (CB3 [NF]: the same cycle
    count assumed).  The controller's gains shrink with it
    (:func:`~fmil_drake.systems.rbfnn_gains.latency_gain_factor`), unless it predicts
    the measured state over the round trip (``rbfnn.latency_compensation``, optional:
    :class:`~fmil_drake.systems.state_predictor.StatePredictor`, :func:`measurement_age_s`).
  - **Observer model errors** ("a few %", the issue): every link mass off by up to
    ``mass_error`` (3 % e-series, 5 % CB3; seeded signs and sizes) and every centre of mass by up
    to ``com_error_m`` (3 mm, 5 mm), [NF: chosen].
  - **Friction compensation** of the observer: ``identified`` (the default: the friction and
    payload fit of ``fmil-drake identify``, read from ``friction_model_file``, or, with no file,
    identified in this process first by the same excitation and fit, once per scenario),
    ``nominal`` (the catalogue model above, off by up to ``friction_model_error``, 15 %,
    seeded: what a user has before identifying; no Stribeck term) or ``none``.

Friction runs at every 1 ms physics step, so it is composed of Drake's C++ primitives (no
Python per step): joint damping (implicit in the discrete solver) for the viscous part;
``MatrixGain`` -> ``Saturation`` -> ``MatrixGain`` for a Coulomb term with a linear zone and
a piecewise-linear Stribeck bump; ``ConstantVectorSource`` for the offsets; ``Adder`` into the
plant's applied-generalized-force input.  The linear zone is at least
``2 Fc dt / M_kk`` wide (explicit step stability: slope dt / M_kk <= 1/2; the light wrist 3
gets a wide zone, i.e. almost viscous).  The sensor model (:func:`add_sensor_model`) is likewise
``RandomSource``, ``Gain``, ``Adder``, a quantizing ``SymbolicVectorSystem`` and a
``DiscreteTimeDelay``, all sampled at the control period.
"""

from __future__ import annotations

import json
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..io.settings import SensingParameters


# ---------------------------------------------------------------------------- friction model
@dataclass
class FrictionModel:
    """tau_f(v) = -(Fv v + a sat(v / va) + b sat(v / vb) + F0), per joint (N m).

    ``a``, ``b``, ``va``, ``vb`` encode a Coulomb term with a linear zone of half-width ``va``
    and a piecewise-linear Stribeck bump: |friction| rises linearly to ``ratio`` Fc at ``va``,
    then linearly to Fc at ``vb`` (b = 0 without a Stribeck part)."""

    viscous: np.ndarray
    a: np.ndarray
    b: np.ndarray
    va: np.ndarray
    vb: np.ndarray
    offset: np.ndarray

    def __post_init__(self):
        # (Both zones' half-widths and levels as (2, n) arrays for :meth:`torque`.)
        self._zones = np.array([self.va, self.vb], float)
        self._levels = np.array([self.a, self.b], float)

    @classmethod
    def from_terms(
        cls, viscous, coulomb, offset, zone, ratio=1.0, stribeck_velocity=None, min_zone=None
    ) -> FrictionModel:
        Fc = np.asarray(coulomb, float)
        va = np.full(len(Fc), float(zone))
        if min_zone is not None:
            va = np.maximum(va, min_zone)
        vb = np.full(len(Fc), float(stribeck_velocity or 1.0)) if stribeck_velocity else va * 2
        Fs = ratio * Fc
        stribeck = (ratio != 1.0) & (vb > 1.5 * va)
        # f(v >= vb) = a + b = Fc;  f(va) = a + b va / vb = Fs.
        b = np.where(stribeck, (Fc - Fs) / np.maximum(1.0 - va / vb, 1e-9), 0.0)
        a = Fc - b
        return cls(
            np.asarray(viscous, float),
            a,
            b,
            va,
            np.where(stribeck, vb, 2 * va),
            np.asarray(offset, float),
        )

    def torque(self, v: np.ndarray) -> np.ndarray:
        """The friction torque acting on the joints at velocities ``v`` (opposing motion)."""
        v = np.asarray(v, float)
        # Few numpy calls (the observer calls this every control period): both zones in one
        # (2, n) array, np.minimum + np.maximum for np.clip (several times dearer on small
        # arrays); the same numbers as term by term.
        z = v[..., None, :] / self._zones  # (..., 2, n)
        np.minimum(z, 1.0, out=z)
        np.maximum(z, -1.0, out=z)
        z *= self._levels
        out = self.viscous * v
        out += z[..., 0, :]
        out += z[..., 1, :]
        out += self.offset
        np.negative(out, out=out)
        return out

    def terms(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``(viscous, zones, levels, offset)``: the arrays of :meth:`torque` (``zones`` and
        ``levels`` (2, n): both saturations' half-widths and levels), for compiled loops."""
        return (
            np.asarray(self.viscous, float),
            np.array([self.va, self.vb], float),
            np.array([self.a, self.b], float),
            np.asarray(self.offset, float),
        )

    def to_dict(self) -> dict:
        return {
            k: np.asarray(getattr(self, k)).tolist()
            for k in ("viscous", "a", "b", "va", "vb", "offset")
        }

    @classmethod
    def from_dict(cls, d: dict) -> FrictionModel:
        return cls(
            **{k: np.asarray(d[k], float) for k in ("viscous", "a", "b", "va", "vb", "offset")}
        )


def stable_zone(coulomb, mass_matrix_diagonal, time_step: float) -> np.ndarray:
    """Smallest linear-zone half-width per joint for the explicit 1 ms step: the zone's slope
    Fc / va times dt / M_kk at most 1/2."""
    return 2.0 * np.asarray(coulomb, float) * time_step / np.asarray(mass_matrix_diagonal)


def simulated_friction(
    p: SensingParameters, mass_matrix_diagonal, time_step: float
) -> FrictionModel:
    """The plant's true friction for profile ``p``."""
    return FrictionModel.from_terms(
        p.viscous_friction,
        p.coulomb_friction,
        p.friction_offset,
        p.coulomb_zone_rad_s,
        p.stribeck_ratio,
        p.stribeck_velocity_rad_s,
        stable_zone(p.coulomb_friction, mass_matrix_diagonal, time_step),
    )


def compensation_model(
    p: SensingParameters, seed: int, mass_matrix_diagonal, time_step: float
) -> FrictionModel | None:
    """The friction model the observer compensates with (never the simulated one exactly)."""
    if p.friction_compensation == "none" or not p.has_friction:
        return None
    if p.friction_compensation == "identified":
        raise ValueError(
            "compensation_model: the identified model comes from "
            "observer_friction (a file or an identification run)"
        )
    rng = np.random.default_rng([seed, 12, 1])
    e = p.friction_model_error
    scale = lambda x: np.asarray(x) * (1.0 + rng.uniform(-e, e, len(x)))  # noqa: E731
    zone = stable_zone(p.coulomb_friction, mass_matrix_diagonal, time_step)
    return FrictionModel.from_terms(
        scale(p.viscous_friction),
        scale(p.coulomb_friction),
        scale(p.friction_offset),
        p.coulomb_zone_rad_s,
        1.0,
        None,
        zone,
    )


def save_friction_model(model: FrictionModel, path: Path, extra: dict | None = None) -> None:
    Path(path).write_text(
        json.dumps({"friction": model.to_dict(), **(extra or {})}, indent=2) + "\n"
    )


def load_friction_model(path) -> FrictionModel:
    data = json.loads(Path(path).read_text())
    return FrictionModel.from_dict(data["friction"])


def add_joint_friction(builder, plant, model: FrictionModel, name: str = "joint_friction"):
    """Coulomb/Stribeck + offset through Drake primitives into the plant's applied generalized
    force input (the viscous part is joint damping, set in the scene before ``Finalize``).
    Returns the Adder whose output is the friction torque (for logging)."""
    from pydrake.systems.primitives import Adder, ConstantVectorSource, MatrixGain, Saturation

    n = plant.num_velocities()
    nq = plant.num_positions()
    S = np.zeros((2 * n, nq + n))
    S[:n, nq:] = np.diag(1.0 / model.va)
    S[n:, nq:] = np.diag(1.0 / model.vb)
    scale = builder.AddNamedSystem(f"{name}_zone", MatrixGain(S))
    sat = builder.AddNamedSystem(f"{name}_saturation", Saturation(-np.ones(2 * n), np.ones(2 * n)))
    mix = builder.AddNamedSystem(
        f"{name}_coulomb", MatrixGain(-np.hstack([np.diag(model.a), np.diag(model.b)]))
    )
    offset = builder.AddNamedSystem(f"{name}_offset", ConstantVectorSource(-model.offset))
    total = builder.AddNamedSystem(name, Adder(2, n))
    builder.Connect(plant.get_state_output_port(), scale.get_input_port())
    builder.Connect(scale.get_output_port(), sat.get_input_port())
    builder.Connect(sat.get_output_port(), mix.get_input_port())
    builder.Connect(mix.get_output_port(), total.get_input_port(0))
    builder.Connect(offset.get_output_port(), total.get_input_port(1))
    builder.Connect(total.get_output_port(), plant.get_applied_generalized_force_input_port())
    return total


# ---------------------------------------------------------------------------- observer model
def perturbed_urdf(urdf: str, seed: int, mass_error: float, com_error_m: float) -> str:
    """The UR5 URDF with every link's mass (and inertia) off by up to ``mass_error`` and its
    centre of mass shifted by up to ``com_error_m`` per axis (seeded)."""
    rng = np.random.default_rng([seed, 12, 2])

    def inertial(m: re.Match) -> str:
        block = m.group(0)
        s = 1.0 + rng.uniform(-mass_error, mass_error)
        d = rng.uniform(-com_error_m, com_error_m, 3)
        block = re.sub(
            r'<mass value="([^"]+)"/>',
            lambda v: f'<mass value="{float(v.group(1)) * s!r}"/>',
            block,
        )
        block = re.sub(
            r"<inertia [^>]*/>",
            lambda v: re.sub(r'="([^"]+)"', lambda w: f'="{float(w.group(1)) * s!r}"', v.group(0)),
            block,
        )

        def origin(o: re.Match) -> str:
            xyz = np.array([float(x) for x in o.group(1).split()]) + d
            return o.group(0).replace(o.group(1), " ".join(repr(float(x)) for x in xyz))

        return re.sub(r'<origin xyz="([^"]+)"', origin, block, count=1)

    return re.sub(r"<inertial>.*?</inertial>", inertial, urdf, flags=re.S)


def _quantizer(size: int, steps: np.ndarray):
    """A feedthrough ``SymbolicVectorSystem``: y_i = step_i round(u_i / step_i) (C++)."""
    from pydrake.symbolic import Expression, Variable, floor
    from pydrake.systems.primitives import SymbolicVectorSystem

    u = [Variable(f"u{i}") for i in range(size)]
    y = [s * floor(ui / s + 0.5) if s > 0 else Expression(ui) for ui, s in zip(u, steps)]
    return SymbolicVectorSystem(input=u, output=y)


def add_sensor_model(
    builder,
    state_port,
    torque_port,
    p: SensingParameters,
    period: float,
    name: str = "sensor_model",
):
    """What the robot measures: returns ``(measured_state_port, measured_torque_port)``.

    Torque: the motor torque (the plant's net actuation: friction acts on the joint side, so
    it is not in it) as a current, plus noise, quantized, times the torque constant.  State:
    encoder-quantized positions, noisy velocities.  Both sampled at the control ``period``
    and delivered ``latency_cycles`` periods late (``DiscreteTimeDelay``).  Under ``ideal``
    the exact ports are returned unchanged."""
    if not p.has_sensor_model:
        return state_port, torque_port, None
    from pydrake.common import RandomDistribution
    from pydrake.systems.primitives import (
        Adder,
        Demultiplexer,
        DiscreteTimeDelay,
        Gain,
        MatrixGain,
        Multiplexer,
        RandomSource,
    )

    n = torque_port.size()
    kt = np.asarray(p.torque_constant, float)
    mux = builder.AddNamedSystem(f"{name}_signals", Multiplexer([2 * n, n]))
    builder.Connect(state_port, mux.get_input_port(0))
    builder.Connect(torque_port, mux.get_input_port(1))
    # Torque -> current (A): the signal vector [q; v; i].
    to_current = builder.AddNamedSystem(
        f"{name}_to_current", MatrixGain(np.diag(np.concatenate([np.ones(2 * n), 1.0 / kt])))
    )
    builder.Connect(mux.get_output_port(), to_current.get_input_port())
    signal = to_current.get_output_port()
    std = np.concatenate(
        [np.zeros(n), np.full(n, p.velocity_noise_rad_s), np.full(n, p.current_noise_A)]
    )
    if std.any():
        noise = builder.AddNamedSystem(
            f"{name}_noise", RandomSource(RandomDistribution.kGaussian, 3 * n, period)
        )
        scale = builder.AddNamedSystem(f"{name}_noise_std", Gain(std))
        noisy = builder.AddNamedSystem(f"{name}_noisy", Adder(2, 3 * n))
        builder.Connect(noise.get_output_port(), scale.get_input_port())
        builder.Connect(signal, noisy.get_input_port(0))
        builder.Connect(scale.get_output_port(), noisy.get_input_port(1))
        signal = noisy.get_output_port()
    steps = np.concatenate(
        [np.full(n, p.encoder_resolution_rad), np.zeros(n), np.full(n, p.current_resolution_A)]
    )
    if steps.any():
        quant = builder.AddNamedSystem(f"{name}_quantizer", _quantizer(3 * n, steps))
        builder.Connect(signal, quant.get_input_port())
        signal = quant.get_output_port()
    # Sampled at the control period and delivered latency_cycles periods later (at least
    # one: the controller's update at t_k reads the sample taken at t_{k-1}).
    delay = builder.AddNamedSystem(
        f"{name}_latency", DiscreteTimeDelay(period, max(int(p.latency_cycles), 1), 3 * n)
    )
    builder.Connect(signal, delay.get_input_port())
    to_torque = builder.AddNamedSystem(
        f"{name}_to_torque", MatrixGain(np.diag(np.concatenate([np.ones(2 * n), kt])))
    )
    builder.Connect(delay.get_output_port(), to_torque.get_input_port())
    split = builder.AddNamedSystem(f"{name}_measured", Demultiplexer([2 * n, n]))
    builder.Connect(to_torque.get_output_port(), split.get_input_port())
    return split.get_output_port(0), split.get_output_port(1), delay


def measurement_age_s(p: SensingParameters, period: float) -> float:
    """How long before a command starts to act the state the loop read for it was taken (s):
    ``(loop_delay_cycles + 1) * period`` under a sensor model, 0 under ``ideal`` (the loop
    reads the plant's own state).  Measured (tests/test_sensing.py): the update at t_k reads
    the plant's state of t_k - 2 T (the sample taken at t_{k-1} is of the state one physics
    step before it, which itself shows the torques up to one step before that), and its
    command acts from t_k on: the 2-cycle round trip, the commands t_{k-2} and t_{k-1} in
    between."""
    if not p.has_sensor_model:
        return 0.0
    return (p.loop_delay_cycles + 1) * float(period)


# ---------------------------------------------------------------------------- wiring
@dataclass
class RobotSensing:
    """What :func:`add_robot_sensing` added: the measured signals and the friction system."""

    params: SensingParameters
    measured_state: object
    measured_torque: object
    friction: object = None
    simulated_friction: FrictionModel | None = None
    #: The sensor model's sampling system (``DiscreteTimeDelay`` or ``ZeroOrderHold``) or None.
    sampler: object = None

    def set_initial_measurements(self, diagram, root_context, x0, tau0) -> None:
        """What the robot had measured before t = 0 (at rest at ``x0`` holding ``tau0``): the
        sensor model's held samples start there, not at zero (a zero state would read as
        q = 0 for the first periods and kick the controller)."""
        if self.sampler is None:
            return
        kt = np.asarray(self.params.torque_constant, float)
        sample = np.concatenate([np.asarray(x0, float), np.asarray(tau0, float) / kt])
        ctx = self.sampler.GetMyMutableContextFromRoot(root_context)
        size = ctx.get_discrete_state_vector().size()
        ctx.SetDiscreteState(np.tile(sample, size // len(sample)))


def joint_damping(p: SensingParameters) -> list[float] | None:
    """The scene's joint damping (the viscous friction), or None without friction."""
    return list(p.viscous_friction) if p.has_friction else None


def start_mass_diagonal(model, q) -> np.ndarray:
    ctx = model.CreateDefaultContext()
    model.SetPositions(ctx, np.asarray(q, float))
    return np.diag(model.CalcMassMatrix(ctx)).copy()


def add_robot_sensing(builder, scene, sensing, model) -> RobotSensing:
    """Friction into the scene's plant (whose joint damping :func:`joint_damping` set) and the
    sensor model between the plant and the loop, for ``sensing``'s profile (a
    :class:`~fmil_drake.io.scenario.Sensing`).  ``model``: the exact robot model (its mass
    matrix at the reference posture sizes the Coulomb zone the 1 ms step needs)."""
    p = sensing.parameters
    plant = scene.plant
    friction = sim = None
    if p.has_friction:
        sim = simulated_friction(
            p,
            start_mass_diagonal(model, sensing.reference_posture),
            sensing.time_step,
        )
        friction = add_joint_friction(builder, plant, sim)
    state, torque, sampler = add_sensor_model(
        builder,
        plant.get_state_output_port(scene.ur5),
        plant.get_net_actuation_output_port(scene.ur5),
        p,
        sensing.control_period_s,
    )
    return RobotSensing(p, state, torque, friction, sim, sampler)


def holding_torque(model, q) -> np.ndarray:
    """The motor torque that holds the arm at rest at ``q`` (gravity compensation)."""
    ctx = model.CreateDefaultContext()
    model.SetPositions(ctx, np.asarray(q, float))
    return -model.CalcGravityGeneralizedForces(ctx)


def observer_noise_std_N(model, q, p: SensingParameters, observer_gains, period: float) -> float:
    """Standard deviation (N, per axis) of the observer's tip-force estimate from the profile's
    measurement noise, at configuration ``q`` of ``model``.

    Per joint, torque noise sigma_tau = Kt sqrt(sigma_i^2 + step_i^2 / 12) enters the residual
    through its first-order filter, variance sigma_tau^2 (1 - a) / (1 + a) (a: the filter's
    pole at the period), and velocity noise enters directly through p = M v, times the gain
    k / (1 + k T / 2); both mapped to the tip by J^+ = (J J^T)^-1 J (encoder quantization
    enters through gravity's gradient, orders of magnitude smaller: left out)."""
    from pydrake.multibody.tree import JacobianWrtVariable

    ctx = model.CreateDefaultContext()
    model.SetPositions(ctx, np.asarray(q, float))
    k = np.asarray(observer_gains, float)
    gain = k / (1.0 + k * period / 2.0)
    a = (1.0 - k * period / 2.0) / (1.0 + k * period / 2.0)
    kt = np.asarray(p.torque_constant, float)
    tau_var = kt**2 * (p.current_noise_A**2 + p.current_resolution_A**2 / 12.0)
    M = model.CalcMassMatrix(ctx)
    cov = (
        np.diag(tau_var * (1 - a) / (1 + a))
        + (gain[:, None] * M) @ (gain[:, None] * M).T * p.velocity_noise_rad_s**2
    )
    tip = model.GetFrameByName("tool_tip")
    J = model.CalcJacobianTranslationalVelocity(
        ctx, JacobianWrtVariable.kV, tip, np.zeros(3), model.world_frame(), model.world_frame()
    )
    Jp = np.linalg.solve(J @ J.T, J)
    return float(np.sqrt(np.trace(Jp @ cov @ Jp.T) / 3.0))


def kalman_config(sensing, model, q):
    """The Kalman filter's settings for ``sensing`` (a :class:`~fmil_drake.io.scenario.Sensing`):
    its ``kalman`` as given under ``ideal`` (or with ``derive_from_sensing`` false), else with
    the measurement noise derived from the profile (:func:`observer_noise_std_N` at ``q``) and
    the observer's lag modelled (the mean of its gains)."""
    from dataclasses import replace as _replace

    cfg = sensing.kalman
    p = sensing.parameters
    if not (cfg.derive_from_sensing and p.has_sensor_model):
        return cfg
    period = sensing.control_period_s
    std = observer_noise_std_N(model, q, p, sensing.observer.gains, period)
    return _replace(
        cfg,
        measurement_std_N=max(std, 1e-3),
        observer_lag_rate=float(np.mean(sensing.observer.gains)),
    )
