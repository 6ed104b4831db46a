"""The world's settings the scenario aggregates: the sensing profiles (``sensing:``), the
identification (``identification:``), the checks and verdict limits (``checks:``) and the
teacher's force profile (``force.profile``).

Plain dataclasses and tables, so that :mod:`fmil_drake.io.scenario` can hold them without
importing the world that uses them (:mod:`fmil_drake.world.sensing`,
:mod:`~fmil_drake.world.identification`, :mod:`~fmil_drake.world.scene_checks`,
:mod:`~fmil_drake.world.teaching` re-export them under their old names).  The sensing
profiles' values and their sources: :mod:`fmil_drake.world.sensing`'s docstring.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields, replace
from pathlib import Path

import numpy as np

from ..errors import InputError

# ------------------------------------------------------------------- sensing (world.sensing)
PROFILES = ("ideal", "e-series", "cb3")
#: Control period (s) of each profile: what ``control.period_s: null`` means.
PROFILE_PERIOD_S = {"ideal": 0.001, "e-series": 0.002, "cb3": 0.008}
COMPENSATIONS = ("nominal", "identified", "none")
#: The controller's settings that follow the profile where the scenario leaves them null
#: (``rbfnn.latency_compensation``): measured on the default drawing (docs/RESULTS.md,
#: "Sensing profiles" and "Latency compensation with a scheduled mass matrix").  ``ideal`` has
#: no latency to compensate.  ``e-series``: the state prediction (its mass matrix scheduled
#: along the plan) keeps the latency-free joint gains, which the gains cut to a third cannot
#: (2.9 mrad against the 1e-3 rad asked); so does ``cb3``'s, with the network's adaptation
#: a quarter of the velocity loop's bandwidth (the gains cut to a third there left the
#: joints 16.9 mrad off, the verdict's limit 10 mrad; docs/RESULTS.md).  The force layer's
#: admittance: 1e-3, e-series 5e-4, unless ``force_layer.derive_admittance`` derives it from
#: the contact loop (:mod:`fmil_drake.systems.force_loop`).
PROFILE_CONTROLLER = {
    "ideal": {
        "rbfnn": {"latency_compensation": False},
        "force_layer": {"admittance_gain": 1.0e-3},
    },
    "e-series": {
        "rbfnn": {"latency_compensation": True},
        "force_layer": {"admittance_gain": 5.0e-4},
    },
    "cb3": {"rbfnn": {"latency_compensation": True}, "force_layer": {"admittance_gain": 1.0e-3}},
}

_UR5_UR10_RATIO = np.array([150 / 330, 150 / 330, 1.0, 0.5, 0.5, 0.5])
_UR10E_FV = np.array([21.26, 20.22, 10.38, 3.58, 2.49, 3.03])
_UR10E_FC = np.array([12.55, 13.27, 4.99, 2.00, 2.69, 2.30])
_UR10E_F0 = np.array([0.20, -0.75, 0.20, 0.055, -0.010, 0.043])
_UR5E_FV = [4.75, 10.73, 3.82, 2.95, 1.14, 1.88]
_UR5_KT = [12.6, 12.6, 12.6, 9.3, 9.3, 9.3]


def _r(x) -> list[float]:
    return [round(float(v), 4) for v in x]


@dataclass
class SensingConfig:
    """``sensing:`` section: a profile (``ideal``, ``e-series``, ``cb3``) and overrides; a field
    left null takes the profile's value (module docstring for each value and its source)."""

    profile: str = "e-series"
    #: Joint friction, N m s/rad, N m, N m (6 each); Coulomb linear-zone half-width (rad/s).
    viscous_friction: list[float] | None = None
    coulomb_friction: list[float] | None = None
    friction_offset: list[float] | None = None
    coulomb_zone_rad_s: float | None = None
    #: Stribeck: friction at the zone's end / Fc, and the speed where it reaches Fc (rad/s).
    stribeck_ratio: float | None = None
    stribeck_velocity_rad_s: float | None = None
    #: Motor torque constants (N m/A), current noise std and quantization step (A).
    torque_constant: list[float] | None = None
    current_noise_A: float | None = None
    current_resolution_A: float | None = None
    #: Encoder step (rad) and joint-velocity noise std (rad/s).
    encoder_resolution_rad: float | None = None
    velocity_noise_rad_s: float | None = None
    #: Measurement latency in control periods (at least 1 where measurements are modelled:
    #: the sample itself).
    latency_cycles: int | None = None
    #: Observer model: largest link-mass error (fraction) and centre-of-mass shift (m).
    mass_error: float | None = None
    com_error_m: float | None = None
    #: Observer friction compensation: nominal | identified | none; the catalogue model's
    #: largest error (fraction); the identified model's file (``fmil-drake identify``).
    friction_compensation: str | None = None
    friction_model_error: float | None = None
    friction_model_file: str | None = None
    #: The reproduction zeroes the force estimate at this time (s) in free space, before the
    #: pen reaches the board (0: never).
    tare_s: float | None = None
    #: The joint controller adds the compensation model's friction at the desired joint
    #: velocities as a feed-forward torque (as a robot controller's own friction
    #: compensation does).
    friction_feedforward: bool | None = None


@dataclass
class SensingParameters:
    """A profile with every value resolved (what the diagrams build from)."""

    profile: str
    viscous_friction: list[float]
    coulomb_friction: list[float]
    friction_offset: list[float]
    coulomb_zone_rad_s: float
    stribeck_ratio: float
    stribeck_velocity_rad_s: float
    torque_constant: list[float]
    current_noise_A: float
    current_resolution_A: float
    encoder_resolution_rad: float
    velocity_noise_rad_s: float
    latency_cycles: int
    mass_error: float
    com_error_m: float
    friction_compensation: str
    friction_model_error: float
    friction_model_file: str | None
    tare_s: float
    friction_feedforward: bool

    @property
    def has_friction(self) -> bool:
        return bool(
            np.any(self.viscous_friction)
            or np.any(self.coulomb_friction)
            or np.any(self.friction_offset)
        )

    @property
    def loop_delay_cycles(self) -> int:
        """The feedback delay the controller's gains must tolerate, in control periods: the
        measurement latency, at least the one period of the sample itself (0 under ``ideal``:
        the loop reads the plant's own state)."""
        return max(int(self.latency_cycles), 1) if self.has_sensor_model else 0

    @property
    def has_sensor_model(self) -> bool:
        """Whether measurements differ from the simulator's exact signals."""
        return bool(
            self.current_noise_A
            or self.current_resolution_A
            or self.encoder_resolution_rad
            or self.velocity_noise_rad_s
            or self.latency_cycles
        )


#: The largest measurement latency (control periods) and control period (s) accepted: the
#: range the derived gains were tested in (the UR controllers: 1 period, 2-8 ms).  Beyond it
#: the gains leave the loop too weak to press (identify's press test finds no contact).
MAX_LATENCY_CYCLES = 2
MAX_CONTROL_PERIOD_S = 0.008

_ZERO6 = [0.0] * 6
_IDEAL = SensingParameters(
    profile="ideal",
    viscous_friction=_ZERO6,
    coulomb_friction=_ZERO6,
    friction_offset=_ZERO6,
    coulomb_zone_rad_s=0.02,
    stribeck_ratio=1.0,
    stribeck_velocity_rad_s=0.12,
    torque_constant=list(_UR5_KT),
    current_noise_A=0.0,
    current_resolution_A=0.0,
    encoder_resolution_rad=0.0,
    velocity_noise_rad_s=0.0,
    latency_cycles=0,
    mass_error=0.0,
    com_error_m=0.0,
    friction_compensation="none",
    friction_model_error=0.0,
    friction_model_file=None,
    tare_s=0.0,
    friction_feedforward=False,
)
_E_SERIES = replace(
    _IDEAL,
    profile="e-series",
    viscous_friction=list(_UR5E_FV),
    coulomb_friction=_r(_UR10E_FC * _UR5_UR10_RATIO),
    friction_offset=_r(_UR10E_F0 * _UR5_UR10_RATIO),
    stribeck_ratio=0.73,
    current_noise_A=0.01,
    current_resolution_A=0.001,
    encoder_resolution_rad=1e-5,
    velocity_noise_rad_s=5e-4,
    latency_cycles=1,
    mass_error=0.03,
    com_error_m=0.003,
    friction_compensation="identified",
    friction_model_error=0.15,
    tare_s=0.5,
    friction_feedforward=True,
)
_CB3 = replace(
    _E_SERIES,
    profile="cb3",
    viscous_friction=_r(_UR10E_FV * _UR5_UR10_RATIO),
    current_noise_A=0.03,
    velocity_noise_rad_s=1e-3,
    mass_error=0.05,
    com_error_m=0.005,
)
_BASE = {"ideal": _IDEAL, "e-series": _E_SERIES, "cb3": _CB3}


def resolve(config: SensingConfig) -> SensingParameters:
    """The profile's parameters with the config's non-null fields on top.  Raises
    :class:`InputError` naming ``sensing.<field>`` for a bad value."""
    if config.profile not in PROFILES:
        raise InputError(
            f"sensing.profile: expected one of {', '.join(PROFILES)}, got {config.profile!r}"
        )
    base = _BASE[config.profile]
    changes = {
        f.name: getattr(config, f.name)
        for f in fields(config)
        if f.name != "profile" and getattr(config, f.name) is not None
    }
    p = replace(base, **changes)
    for name in ("viscous_friction", "coulomb_friction", "friction_offset", "torque_constant"):
        if len(getattr(p, name)) != 6:
            raise InputError(f"sensing.{name}: expected 6 numbers, got {len(getattr(p, name))}")
    for name in ("viscous_friction", "coulomb_friction"):
        if min(getattr(p, name)) < 0:
            raise InputError(f"sensing.{name}: must be >= 0")
    if min(p.torque_constant) <= 0:
        raise InputError("sensing.torque_constant: must be positive")
    for name in (
        "current_noise_A",
        "current_resolution_A",
        "encoder_resolution_rad",
        "velocity_noise_rad_s",
        "mass_error",
        "com_error_m",
        "friction_model_error",
        "latency_cycles",
        "tare_s",
    ):
        if getattr(p, name) < 0:
            raise InputError(f"sensing.{name}: must be >= 0, got {getattr(p, name)!r}")
    if p.latency_cycles > MAX_LATENCY_CYCLES:
        raise InputError(
            f"sensing.latency_cycles: at most {MAX_LATENCY_CYCLES} control periods "
            f"(the controller's gains are derived for the delay and tested up to "
            f"it; the UR controllers have 1), got {p.latency_cycles}"
        )
    if not p.coulomb_zone_rad_s > 0:
        raise InputError("sensing.coulomb_zone_rad_s: must be positive")
    if not p.stribeck_velocity_rad_s > 0 or not p.stribeck_ratio > 0:
        raise InputError("sensing.stribeck_ratio/stribeck_velocity_rad_s: must be positive")
    if p.friction_compensation not in COMPENSATIONS:
        raise InputError(
            f"sensing.friction_compensation: expected one of "
            f"{', '.join(COMPENSATIONS)}, got {p.friction_compensation!r}"
        )
    if p.friction_model_file and not Path(p.friction_model_file).is_file():
        raise InputError(f"sensing.friction_model_file: not found: {p.friction_model_file}")
    return p


# ----------------------------------------------------- identification (world.identification)
@dataclass
class IdentificationConfig:
    """``identification:`` section (``fmil-drake identify``)."""

    #: Excitation time (s); the first ``settle_s`` are not fitted.
    duration_s: float = 20.0
    settle_s: float = 1.0
    #: Sum-of-sines excitation about the work poses (:func:`work_poses`): amplitude per joint
    #: (rad) and the frequencies (Hz, each joint gets them phase-shifted).  The fit can only
    #: tell a Stribeck speed from viscous friction below the speeds the data covers (the big
    #: joints pass 0.2 rad/s a tenth of the time here; the model file says how far:
    #: ``covered_speed_rad_s``): a robot whose Stribeck speed is higher needs a faster
    #: excitation (twice these frequencies cover 0.35 rad/s), which under CB3's larger model
    #: errors costs the inertial part of the fit (docs/RESULTS.md).
    amplitude_rad: list[float] = field(default_factory=lambda: [0.15, 0.15, 0.15, 0.2, 0.2, 0.3])
    frequencies_hz: list[float] = field(default_factory=lambda: [0.11, 0.23, 0.41])
    #: The excitation's centre traces this fraction of the drawing area, through this many
    #: IK points (:func:`work_poses`).
    work_area_fraction: float = 1.0
    work_points: int = 25
    #: The joint servo's stiffness (N m/rad) and damping ratio.
    kp: list[float] = field(default_factory=lambda: [800.0, 800.0, 600.0, 120.0, 60.0, 10.0])
    damping_ratio: float = 1.0
    #: The board is moved this far back along its normal while identifying (m).
    board_clearance_m: float = 0.5
    #: The friction shape's fit (:func:`~fmil_drake.world.identification.fit`): the Coulomb
    #: zone's first guess and largest half-width (rad/s); the quantile of |v| up to which a
    #: Stribeck speed can be fitted (a speed the excitation never passed is viscous friction
    #: to the data); the search's grid size per axis, local starts and tolerance (on the
    #: logarithms); the relative residual gain a Stribeck term must bring to be kept; and
    #: the rounds alternating the shapes and the link corrections.
    zone_guess_rad_s: float = 0.02
    zone_max_rad_s: float = 0.3
    stribeck_coverage: float = 0.9
    shape_grid: int = 16
    shape_starts: int = 3
    shape_tolerance: float = 2e-3
    stribeck_min_gain: float = 1e-3
    fit_rounds: int = 3
    #: Fit a constant torque offset per joint too (off: near one pose a constant is hard to
    #: tell from a gravity error, and the fit then trades one for the other, which does not
    #: extrapolate over the task's poses; the links' corrections absorb the offsets instead).
    fit_offset: bool = False
    #: Fit the links' mass and centre-of-mass corrections (the payload's among them: the pen
    #: and whatever the flange carries are part of wrist_3_link's).
    payload: bool = True
    #: The press test (:func:`press_stiffness`): after the free-space fit, the joint servo
    #: moves the pen tip at the board's centre along the normal from ``press_standoff_m``
    #: above the assumed surface to ``press_depth_m`` into it and back, over
    #: ``press_duration_s``; the contact stiffness is fitted to the observer's force
    #: estimate above ``press_min_force_N`` against the measured tip depth.
    press: bool = True
    press_standoff_m: float = 0.002
    #: Null: derived (:func:`~fmil_drake.world.identification.press_depth`): the depth that
    #: presses the force goal, at least ``press_force_floor_N``, through the tool's stiffness
    #: prior and the servo's compliance.
    press_depth_m: float | None = None
    press_force_floor_N: float = 8.0
    press_duration_s: float = 3.0
    press_min_force_N: float = 2.0
    #: The press test's first samples left out of the fit (s): the measured state's first
    #: samples precede the sensor model's first sample (on the table of
    #: tests/scenarios/table_ball.yaml under e-series they read the tip 55 mm into the surface),
    #: and the observer's start transient (up to 42 N) decays within 40 ms; the pen reaches the
    #: surface about 0.5 s into the press.
    press_settle_s: float = 0.1
    #: Depth bins of the fit (the force estimate averaged per bin).
    press_bins: int = 40


# ---------------------------------------------------------- checks (world.scene_checks,
# run.verdict)
@dataclass
class ChecksConfig:
    """The limits every run is held to: scene checks before simulating, the verdict after.

    Documented in README ("Checks and verdict").  Units are SI."""

    #: Required gap (m) between the work surface and every robot or tool geometry other than
    #: the tool tip, along the planned paths (0: they may not touch).
    surface_clearance_m: float = 0.0
    #: How long after an event ends (s) its force error is still counted (``events`` in
    #: metrics.json): the loop's recovery.
    event_recovery_s: float = 0.5
    #: Largest share of a joint's effort limit the planned motion may need (inverse dynamics
    #: with gravity and the pressing force); the rest is the controller's headroom.
    torque_fraction: float = 0.9
    #: Planned paths are checked at this interval (s), then at every sample near any contact.
    path_stride_s: float = 0.01
    # --- the verdict (after each simulation) ---
    #: Contact lost: smallest share of the drawing phase with the tool on the surface.
    min_contact_fraction: float = 0.95
    #: Force tracking: largest RMSE, max(floor, fraction x goal).
    force_rmse_floor_N: float = 1.0
    force_rmse_fraction: float = 0.10
    #: Torque saturation: a joint at >= ``saturation_ratio`` of its effort limit for more
    #: than ``max_saturated_fraction`` of the steps.
    saturation_ratio: float = 0.999
    max_saturated_fraction: float = 0.01
    #: Joint tracking: largest error after the first second (rad).
    max_joint_error_rad: float = 0.01
    #: Tip path: largest mean distance of the tip to the generated path while drawing (m).
    max_tip_path_error_m: float = 0.005
    #: Detour: largest ``shape_preservation_m``, the refined drawing's mean distance from the
    #: unrefined one away from the obstacles (m): a detour that would redraw the shape is
    #: refused before simulating (exit 2, naming the body that needs it).
    max_shape_deviation_m: float = 0.01
    #: The demonstrations' sensorless estimate: largest RMSE against the truth over contact (N).
    max_estimate_rmse_N: float = 1.0
    #: A demonstration's contact: smallest share of the teacher's pressing phase in contact.
    min_demo_contact_fraction: float = 0.95


# --------------------------------------------------------------- teacher (world.teaching)
@dataclass
class ForceProfileConfig:
    #: Ramp-in and ramp-out durations as fractions of the drawing time.
    ramp_in_fraction: float = 0.08
    ramp_out_fraction: float = 0.08
    #: Relative amplitude of the slow variation during the hold, and how many slow harmonics.
    variation: float = 0.12
    harmonics: int = 3
    #: Relative spread of the hold level between recordings.
    level_spread: float = 0.05
    #: The teacher lifts the pen off the board (m, along the normal) over the last half of the
    #: ramp-out, as a person does, instead of dragging it at zero force.
    lift_off_m: float = 0.002
    #: The stroke starts and ends at rest: the recording's time is eased in and out over these
    #: fractions of the drawing time (a C1 speed envelope; the human's speed profile is kept in
    #: between).  Without it a short drawing ends with the recording's last speed stopped
    #: within one sample (over 100 m/s^2 at the end of a 2 s drawing).
    speed_ramp_fraction: float = 0.02
