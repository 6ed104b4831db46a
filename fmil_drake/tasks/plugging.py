"""Power-plugging (paper Sec. 5.5, Figs. 8-9): a plug held at the flange goes into a socket.

The tool is a round plug (``models/plug/plug.sdf``: a peg 8 mm across with a hemispherical
nose, ``tool_tip`` at the nose's apex).  The socket is a fixture on the wall panel (the
scenario's ``board``): a block standing ``socket_height_m`` proud of the panel with a round hole
``hole_depth_m`` deep (a ``socket_sides``-sided prism of apothem ``hole_radius_m``: 0.8 mm
diametral clearance by default) and a 45 deg chamfer at its mouth, all boxes for Drake's point
contact (docs/DESIGN.md, "Plugging").  Its pose is the panel's plus ``socket_offset_m`` in the
panel plane and ``socket_rotation_deg`` about the panel normal.

The teacher moves the plug from a start out in front of the socket to a pre-insertion point on
the socket's axis along a curve (the teacher steers around obstacles present while teaching),
then straight in along the axis to the seat, and pushes it home with an axial push
(``force.goal_N``): the force profile is zero in the approach and the push at the seat.  Each
recording varies like a person (start point, timing, push), seeded.

The reproduction's socket is where ``reproduction_socket_offset_m`` and
``reproduction_socket_rotation_deg`` put it: the skill is told (the scenario stands in for the
paper's camera) through the DMP goal, the learned seat moved with the socket.  The socket may
really sit ``socket_position_error_m`` from where the skill is told (a camera error: the
skill's insertion then jams or misses, which the measures show).  The force layer regulates the
axial force along the socket's axis (:meth:`Task.contact_direction`); the path is not projected
on a surface (:attr:`Task.path_on_surface`); the layer neither touches down nor searches while
the profile asks for no force (``force_layer.touch_force_N`` 0, ``standoff_m`` 0 in
``scenarios/plugging.yaml``), and searches along the axis for the seat when the push starts.

Success (the truth, after the run): ``insertion_depth_fraction`` (how far the nose is in at the
end of the skill, over the hole's depth; 0 outside the hole) at least ``min_depth_fraction``;
the peak axial force at most ``max_force_ratio`` times the push the skill learned from the
demonstrations (the generated profile's peak); no jam (the plug pushing with at least
``jam_force_N`` short of seated without advancing ``jam_progress_m`` for longer than
``max_stall_s``); ``d_min`` is the shared check.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..paths import model_url
from .base import Task, TaskRun
from .registry import register_task


@dataclass
class PluggingConfig:
    #: Where the socket sits on the panel while teaching: in-plane x, y of the panel frame
    #: from its centre (m), and its rotation about the panel normal (deg).
    socket_offset_m: list[float] = field(default_factory=lambda: [0.0, 0.0])
    socket_rotation_deg: float = 0.0
    #: Where the socket is in the reproduction (what the skill is told, standing in for the
    #: paper's camera): in-plane offset from the panel centre (m) and rotation (deg).
    reproduction_socket_offset_m: list[float] = field(default_factory=lambda: [0.0, 0.0])
    reproduction_socket_rotation_deg: float = 0.0
    #: Where the reproduction's socket really is relative to what the skill is told (in-plane,
    #: m): a camera error.  Zero: the skill is told exactly.
    socket_position_error_m: list[float] = field(default_factory=lambda: [0.0, 0.0])
    #: The camera's angular errors (deg): the real socket rotated about its own axis from
    #: where it is told (a round plug does not care), and its axis tilted about the socket's
    #: in-plane x axis through the mouth's centre.
    socket_rotation_error_deg: float = 0.0
    socket_tilt_error_deg: float = 0.0
    #: The socket's tilt about its in-plane x axis (deg): what the camera error tilts.
    socket_tilt_deg: float = 0.0

    #: The plug's peg (models/plug/plug.sdf: must match it) and the socket's hole (m): the
    #: hole is a ``socket_sides``-sided prism whose faces are ``hole_radius_m`` from its axis.
    peg_radius_m: float = 0.004
    hole_radius_m: float = 0.0044
    hole_depth_m: float = 0.02
    #: The 45 deg chamfer at the hole's mouth: this much wider and deep (m).
    chamfer_m: float = 0.0015
    socket_sides: int = 12
    #: The socket block: square, this wide (m), standing this far proud of the panel (m).
    socket_width_m: float = 0.05
    socket_height_m: float = 0.04
    #: The socket's material (Drake point contact): stiffness (N/m), relaxation time (s),
    #: Hunt-Crossley dissipation (s/m), Coulomb friction.  A hard plastic, as the board.
    socket_stiffness_N_per_m: float = 1.0e6
    socket_relaxation_time_s: float = 0.002
    socket_dissipation_s_per_m: float = 20.0
    socket_friction: float = 0.3

    #: The teacher: the approach starts here relative to the socket's mouth (socket frame:
    #: in-plane x, y, out along the axis; m), each recording moved by up to this (m).
    start_offset_m: list[float] = field(default_factory=lambda: [0.06, 0.04, 0.10])
    start_jitter_m: float = 0.01
    #: The approach ends this far out on the socket's axis (m); from there straight in.
    pre_insertion_m: float = 0.025
    #: The approach curve's sideways bow (m, in the panel plane), varied by +-30 %.
    approach_bow_m: float = 0.03
    #: Shares of the demonstration: the approach, then the insertion to the seat; the rest
    #: is the push (its ramp ``push_ramp_s``), each recording's timing varied by +-this.
    approach_fraction: float = 0.5
    insertion_fraction: float = 0.2
    timing_jitter: float = 0.05
    push_ramp_s: float = 0.4
    #: The push's variability between recordings (relative).
    push_jitter: float = 0.1

    #: The insertion under a camera error (the force layer's, ``force_layer`` defaults):
    #: the sensorless estimate's error in free space, below which nothing counts as contact
    #: (N: e-series reads up to 2.9 N in the teaching approach, nothing touching); the
    #: lateral compliance (m / (N s)); how far from where it is told the socket may be
    #: (m, the search's bound); a jam is an estimated axial force over this times the push.
    contact_threshold_N: float = 3.0
    #: The axial admittance (m / (N s)): the plug on its seat is stiffer than the layer's
    #: prior, and at the e-series' 5e-4 the push rang +-1.5 N at about 5 Hz.
    admittance_gain: float = 2.5e-4
    lateral_admittance_gain: float = 0.002
    camera_error_bound_m: float = 0.003
    jam_push_ratio: float = 1.5
    #: The layer's guarded entry spans the chamfer and this much on either side of it (m).
    guard_margin_m: float = 0.002

    #: The verdict: the nose at least this share of the hole's depth in at the end of the
    #: skill; the peak axial force at most this times the learned push; no stall longer than
    #: ``max_stall_s`` while pushing with at least ``jam_force_N`` short of seated (advancing
    #: less than ``jam_progress_m``).
    min_depth_fraction: float = 0.95
    max_force_ratio: float = 2.0
    jam_force_N: float = 2.0
    jam_progress_m: float = 0.001
    max_stall_s: float = 1.0
    #: The push is judged (``push_tracking``: the axial force against the learned profile,
    #: within the shared ``checks.force_rmse_floor_N`` / ``force_rmse_fraction``) from this
    #: long after the nose first touches the seat (s): the layer's contact loop takes about
    #: 0.2 s to bring a late touch-down up to the push (2.5e-4 m / (N s) on 2e4 N/m).
    push_settle_s: float = 0.3


def _rot_z(deg: float) -> np.ndarray:
    a = np.radians(deg)
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _rot_x(deg: float) -> np.ndarray:
    a = np.radians(deg)
    c, s = np.cos(a), np.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def socket_frame(
    scenario, offset, rotation_deg, tilt_deg: float = 0.0
) -> tuple[np.ndarray, np.ndarray]:
    """The socket's mouth centre (3,) and axes (3, 3: columns in-plane x, y and the outward
    axis) for a socket at ``offset`` (in-plane, m) and ``rotation_deg`` on the scenario's
    panel (its face ``socket_height_m`` proud of the panel), its axis tilted ``tilt_deg``
    about its x axis through the mouth."""
    from ..world.scene import board_pose

    cfg = PLUGGING.settings(scenario)
    X = board_pose(scenario.board.center, scenario.board_normal)
    R_panel = X.rotation().matrix()
    R = R_panel @ _rot_z(rotation_deg) @ _rot_x(tilt_deg)
    mouth = (
        X.translation()
        + R_panel[:, 0] * offset[0]
        + R_panel[:, 1] * offset[1]
        + R_panel[:, 2] * cfg.socket_height_m
    )
    return mouth, R


def teaching_socket(scenario):
    cfg = PLUGGING.settings(scenario)
    return socket_frame(
        scenario, cfg.socket_offset_m, cfg.socket_rotation_deg, cfg.socket_tilt_deg
    )


def told_socket(scenario):
    """The reproduction's socket as the skill is told."""
    cfg = PLUGGING.settings(scenario)
    return socket_frame(
        scenario,
        cfg.reproduction_socket_offset_m,
        cfg.reproduction_socket_rotation_deg,
        cfg.socket_tilt_deg,
    )


def socket_boxes(cfg: PluggingConfig) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """The socket's collision boxes in its frame (origin the mouth centre, +z out of the hole):
    ``(rotation (3, 3), centre (3,), size (3,))`` each: the seat plate, and per side of the
    hole's prism a wall, a chamfer and a face piece."""
    a, c, d = cfg.hole_radius_m, cfg.chamfer_m, cfg.hole_depth_m
    outer = 0.5 * cfg.socket_width_m
    h = cfg.socket_height_m
    boxes = [
        (np.eye(3), np.array([0.0, 0.0, -0.5 * (h + d)]), np.array([2 * outer, 2 * outer, h - d]))
    ]
    N = cfg.socket_sides
    tan = np.tan(np.pi / N)
    reach = outer  # the prism's sides reach the block's sides
    for k in range(N):
        phi = 2.0 * np.pi * k / N
        R = _rot_z(np.degrees(phi))  # local x: radial, y: tangential
        r_hat = R[:, 0]
        # The wall: radially a .. reach, z from the seat to the chamfer's foot.
        wall_len = d - c
        boxes.append(
            (
                R,
                r_hat * 0.5 * (a + reach) + np.array([0, 0, -c - 0.5 * wall_len]),
                np.array([reach - a, 2 * reach * tan, wall_len]),
            )
        )
        # The face piece: radially a + c .. reach, z from -c to 0.
        boxes.append(
            (
                R,
                r_hat * 0.5 * (a + c + reach) + np.array([0, 0, -0.5 * c]),
                np.array([reach - a - c, 2 * reach * tan, c]),
            )
        )
        # The chamfer: a box whose inner face runs from (a, -c) to (a + c, 0), 45 deg,
        # thickness c behind it (down and out: inside the wall and the face piece).
        k = np.sqrt(0.5)  # -45 deg about local y: local z -> (-1, 0, 1)/sqrt(2)
        tilt = np.array([[k, 0.0, -k], [0.0, 1.0, 0.0], [k, 0.0, k]])
        Rc = R @ tilt  # its local z: the chamfer face's normal into the hole
        mid = r_hat * (a + 0.5 * c) + np.array([0, 0, -0.5 * c])
        n_in = Rc[:, 2]
        boxes.append(
            (
                Rc,
                mid - n_in * 0.5 * c,
                np.array([c * np.sqrt(2.0), 2 * (a + 2 * c) * tan + 1e-4, c]),
            )
        )
    return boxes


def _approach_curve(A, P, axis, side, bow, s):
    """A cubic Bezier from A to P (s in 0..1) that arrives along -axis and bows by ``bow``
    along ``side``."""
    L = np.linalg.norm(P - A)
    b0, b3 = A, P
    b1 = A + 0.3 * (P - A) + bow * side
    b2 = P + 0.4 * L * axis
    s = s[:, None]
    return (1 - s) ** 3 * b0 + 3 * (1 - s) ** 2 * s * b1 + 3 * (1 - s) * s**2 * b2 + s**3 * b3


def _min_jerk(x):
    x = np.clip(x, 0.0, 1.0)
    return x**3 * (10 - 15 * x + 6 * x**2)


def insertion_progress(cfg: PluggingConfig, mouth, R, tip) -> tuple[np.ndarray, np.ndarray]:
    """Depth of the nose below the socket's mouth along its axis (m, (T,)) and its distance
    from the axis (m, (T,))."""
    rel = np.asarray(tip) - mouth
    depth = -(rel @ R[:, 2])
    radial = np.linalg.norm(rel @ R[:, :2], axis=1)
    return depth, radial


def _config_from(data: dict) -> PluggingConfig:
    """The plugging section of plain scenario data over the defaults (what the task's
    defaults derive from; a field the section does not know is left to the loader to
    refuse)."""
    from dataclasses import fields

    section = (data or {}).get("plugging") or {}
    known = {f.name for f in fields(PluggingConfig)}
    return PluggingConfig(**{k: v for k, v in section.items() if k in known})


def longest_stall(t, depth, pushing, progress_m, step_s=0.01) -> float:
    """The longest time (s) during which ``pushing`` held throughout and the depth stayed
    within ``progress_m`` (the plug pushed and did not advance)."""
    t = np.asarray(t, float)
    if len(t) < 2:
        return 0.0
    every = max(1, int(round(step_s / max(np.median(np.diff(t)), 1e-9))))
    tt, dd, pp = t[::every], np.asarray(depth)[::every], np.asarray(pushing, bool)[::every]
    best, i, n = 0.0, 0, len(tt)
    while i < n:
        if not pp[i]:
            i += 1
            continue
        j = i
        while j + 1 < n and pp[j + 1]:
            j += 1
        seg_t, seg_d = tt[i : j + 1], dd[i : j + 1]
        lo = 0
        for k in range(len(seg_t)):
            while np.ptp(seg_d[lo : k + 1]) > progress_m:
                lo += 1
            best = max(best, float(seg_t[k] - seg_t[lo]))
        i = j + 1
    return best


class PluggingTask(Task):
    name = "plugging"
    Config = PluggingConfig
    default_scenario = "plugging"
    tool_url = model_url("plug/plug.sdf")
    extent_field = "plugging.socket_offset_m"
    measure_docs = {
        "insertion_depth_fraction": (
            "-",
            "how far the plug went in at the end, over the hole's depth",
        ),
        "axial_force_ratio": ("-", "peak axial contact force over the learned push"),
        "longest_stall_s": ("s", "longest time pushing short of seated without progress (a jam)"),
        "push_tracking_rmse_N": (
            "N",
            "the axial force against the learned push, once home and settled",
        ),
    }
    figures = [("insertion.png", "Did the plug go home, and how hard was it pushed?")]

    def scenario_defaults(self, data: dict) -> dict:
        """A plug pushed into a socket: the teacher's hand, the force layer's axial push,
        the skill's local detours and short approach and retreat phases (docs/RESULTS.md,
        "Plugging")."""
        cfg = _config_from(data)
        goal = float(((data or {}).get("force") or {}).get("goal_N") or 10.0)
        return {
            # The teacher feels the board, not the socket (a fixture): its push is its
            # impedance's.  Its posture spring is weak: the approach moves the arm far from
            # its start pose, where the drawing's 2 N m/rad would push the plug sideways
            # against the hole's wall and hold it back.  Along the axis the hand is stiffer
            # and well damped (the drawing's 400 N/m, 15 N s/m ring at about 0.2 damping
            # ratio over the 15 cm approach, and the plug would hit the seat).
            # Against the joints' friction (e-series, cb3) the hand holds the plug firmer
            # (teacher.friction_lag_m, friction_tilt_deg: systems/teacher.py): at most the
            # chamfer's width off its path (the chamfer still catches the nose) and tilted at
            # most half the angle the hole's clearance admits over its depth.
            "teacher": {
                "force_feel_rate": 0.0,
                "posture_stiffness": 0.2,
                "normal_stiffness": 1000.0,
                "normal_damping": 60.0,
                "friction_lag_m": cfg.chamfer_m,
                "friction_tilt_deg": 0.5
                * np.degrees(
                    np.arctan(2.0 * (cfg.hole_radius_m - cfg.peg_radius_m) / cfg.hole_depth_m)
                ),
            },
            # identify's press test presses at the board's centre, where the socket stands:
            # off (the layer keeps the plug's stiffness prior).
            "identification": {"press": False},
            # No touch-down: the plug moves in free space (held 1 mm back along the socket's
            # axis) until the push; then the layer searches along the axis for the seat (at
            # most 10 mm beyond the learned one) and regulates the axial push; after the
            # skill it backs off the 1 mm (the push released, the plug stays in).
            #
            # Below ``plugging.contact_threshold_N`` (at most half the push) nothing counts
            # as a contact or a push: the learned profile carries the sensorless estimate's
            # error in free space into the approach.  Short of the seat the layer is
            # compliant across the axis (the chamfer centres the nose), searches along a
            # spiral of the chamfer's pitch where the nose is held on the socket's face,
            # within the camera's error bound, and backs out of a jam (the estimate over
            # ``jam_push_ratio`` times the push) instead of pushing through.
            "force_layer": {
                "touch_force_N": 0.0,
                "standoff_m": 0.001,
                "max_offset_m": cfg.hole_depth_m,
                "contact_threshold_N": min(cfg.contact_threshold_N, 0.5 * goal),
                "admittance_gain": cfg.admittance_gain,
                "lateral_admittance_gain": cfg.lateral_admittance_gain,
                "max_lateral_offset_m": cfg.camera_error_bound_m,
                "spiral_pitch_m": cfg.chamfer_m,
                "jam_force_N": cfg.jam_push_ratio * goal,
                "guard_m": [
                    cfg.hole_depth_m - cfg.chamfer_m - cfg.guard_margin_m,
                    cfg.hole_depth_m + cfg.guard_margin_m,
                ],
            },
            "reproduction": {"approach_s": 0.5, "retreat_s": 0.5},
            # The detour stays local: the nodes are added until the refined path moves by at
            # most 0.05 mm on average where the detour's target leaves it in place (the
            # default 1 mm lets the fit's ripple reach the insertion, where the hole's
            # clearance is 0.4 mm: the plug then hits the hole's wall).
            "skill": {"detour": {"shape_tolerance_m": 0.00005}},
        }

    path_on_surface = False
    #: A plug touches only once it is in (``contact_lost``), and with the socket not where
    #: it was told it goes home later than the learned push starts: the force is judged
    #: from the seat on (``push_tracking``, for ``force_tracking``).
    replaced_checks = ("contact_lost", "force_tracking")

    def validate(self, scenario) -> None:
        cfg = self.settings(scenario)
        for name in ("socket_offset_m", "reproduction_socket_offset_m", "socket_position_error_m"):
            if len(getattr(cfg, name)) != 2:
                raise InputError(
                    f"plugging.{name}: expected [x, y] in the panel plane, got "
                    f"{getattr(cfg, name)!r}"
                )
        n_panel = socket_frame(scenario, [0.0, 0.0], 0.0)[1][:, 2]
        for i, e in enumerate(scenario.events):
            if e.goal_moves is not None and abs(np.asarray(e.goal_moves.shift_m) @ n_panel) > 1e-9:
                raise InputError(
                    f"events[{i}].goal_moves.shift_m: the socket moves on the panel; expected "
                    f"a shift in its plane (normal {np.round(n_panel, 3).tolist()})"
                )
        for name in ("socket_tilt_deg", "socket_tilt_error_deg"):
            if not abs(getattr(cfg, name)) <= 30.0:
                raise InputError(
                    f"plugging.{name}: {getattr(cfg, name)!r} deg; at most 30 deg either way"
                )
        if len(cfg.start_offset_m) != 3:
            raise InputError(
                f"plugging.start_offset_m: expected [x, y, out] (m), got {cfg.start_offset_m!r}"
            )
        if not 0 < cfg.peg_radius_m < cfg.hole_radius_m:
            raise InputError(
                f"plugging.hole_radius_m: {cfg.hole_radius_m} m must be larger "
                f"than peg_radius_m {cfg.peg_radius_m} m"
            )
        if 2 * (cfg.hole_radius_m - cfg.peg_radius_m) > 0.001 + 1e-12:
            raise InputError(
                "plugging.hole_radius_m: the diametral clearance "
                f"{2e3 * (cfg.hole_radius_m - cfg.peg_radius_m):.2f} mm exceeds "
                "1 mm (a realistic socket)"
            )
        if not 0 < cfg.chamfer_m < cfg.hole_depth_m < cfg.socket_height_m:
            raise InputError("plugging: expected 0 < chamfer_m < hole_depth_m < socket_height_m")
        if cfg.socket_sides < 6:
            raise InputError("plugging.socket_sides: at least 6")
        if not (
            0 < cfg.approach_fraction
            and 0 < cfg.insertion_fraction
            and cfg.approach_fraction + cfg.insertion_fraction < 1
        ):
            raise InputError(
                "plugging.approach_fraction + insertion_fraction must be in "
                "(0, 1): the rest is the push"
            )
        if scenario.teacher.force_feel_rate != 0.0:
            raise InputError(
                "teacher.force_feel_rate: the simulated teacher feels the board "
                "only, not the socket (a fixture): set 0 for plugging (the push "
                "is its impedance's)"
            )

    # -- the world ----------------------------------------------------------------------------
    def reproduction_world(self, scenario):
        """The reproduction's world: its socket where it really is (told + the error), moved
        by the ``goal_moves`` events' shifts (in the panel's plane).  The socket is a fixture
        that nothing touches before the insertion, so it stands at its moved place from the
        start; the skill learns of the move only at the event (its told goal)."""
        cfg = self.settings(scenario)
        out = copy.deepcopy(scenario)
        real = copy.deepcopy(cfg)
        off = np.asarray(cfg.reproduction_socket_offset_m, float)
        err = np.asarray(cfg.socket_position_error_m, float)
        R_panel = socket_frame(scenario, [0.0, 0.0], 0.0)[1]
        for e in scenario.events:
            if e.goal_moves is not None:
                off = off + R_panel[:, :2].T @ np.asarray(e.goal_moves.shift_m, float)
        real.socket_offset_m = [float(v) for v in off + err]
        real.socket_rotation_deg = (
            cfg.reproduction_socket_rotation_deg + cfg.socket_rotation_error_deg
        )
        real.socket_tilt_deg = cfg.socket_tilt_deg + cfg.socket_tilt_error_deg
        out.task_config = real
        return out

    def add_fixture(self, plant, parser, scenario) -> None:
        from pydrake.geometry import Box, ProximityProperties
        from pydrake.math import RigidTransform, RotationMatrix
        from pydrake.multibody.plant import CoulombFriction

        cfg = self.settings(scenario)
        mouth, R = teaching_socket(scenario)
        X_WS = RigidTransform(RotationMatrix(R), mouth)
        props = ProximityProperties()
        props.AddProperty("material", "point_contact_stiffness", cfg.socket_stiffness_N_per_m)
        props.AddProperty("material", "relaxation_time", cfg.socket_relaxation_time_s)
        props.AddProperty("material", "hunt_crossley_dissipation", cfg.socket_dissipation_s_per_m)
        mu = cfg.socket_friction
        props.AddProperty("material", "coulomb_friction", CoulombFriction(mu, mu))
        world = plant.world_body()
        for i, (Rb, c, size) in enumerate(socket_boxes(cfg)):
            X = X_WS.multiply(RigidTransform(RotationMatrix(Rb), c))
            plant.RegisterCollisionGeometry(world, X, Box(*size), f"socket_{i}", props)
            plant.RegisterVisualGeometry(
                world, X, Box(*size), f"socket_{i}_visual", np.array([0.92, 0.92, 0.88, 1.0])
            )

    def contact_surface(self, scenario) -> tuple[np.ndarray, np.ndarray]:
        """The seat (the hole's bottom) and the socket's outward axis: the nose touches it
        when the plug is home."""
        cfg = self.settings(scenario)
        mouth, R = teaching_socket(scenario)
        return mouth - cfg.hole_depth_m * R[:, 2], R[:, 2]

    def reproduction_field(self, scenario) -> str:
        cfg = self.settings(scenario)
        if any(cfg.reproduction_socket_offset_m) or cfg.reproduction_socket_rotation_deg:
            return "plugging.reproduction_socket_offset_m"
        return super().reproduction_field(scenario)

    def reproduction_goals(self, scenario) -> list:
        """The told socket's seat, the plug along its axis."""
        cfg = self.settings(scenario)
        mouth, R = told_socket(scenario)
        return [
            ("plugging.reproduction_socket_offset_m", mouth - cfg.hole_depth_m * R[:, 2], R[:, 2])
        ]

    def contact_direction(self, scenario) -> np.ndarray:
        """The insertion axis (outward): the reproduction's socket, as the skill is told."""
        return told_socket(scenario)[1][:, 2]

    def generation_targets(self, scenario, skill) -> dict:
        """The learned goal (the seat) moved with the socket, from where it was taught to
        where the skill is told it is; the start stays the demonstrations'."""
        m0, R0 = teaching_socket(scenario)
        m1, R1 = told_socket(scenario)
        g = np.asarray(skill.motion.goal, float)
        return {"goal": m1 + R1 @ (R0.T @ (g - m0))}

    # -- the teacher --------------------------------------------------------------------------
    def teaching_path(self, scenario, recording: int):
        from ..world.teaching import TeachingPath

        cfg = self.settings(scenario)
        rng = np.random.default_rng([scenario.seed, recording, 23])
        mouth, R = teaching_socket(scenario)
        axis = R[:, 2]
        dt = scenario.simulation.time_step
        T = scenario.demonstration.duration_s
        t = np.arange(int(round(T / dt)) + 1) * dt
        j = cfg.timing_jitter
        t1 = T * cfg.approach_fraction * (1 + j * rng.uniform(-1, 1))
        t2 = t1 + T * cfg.insertion_fraction * (1 + j * rng.uniform(-1, 1))
        A = (
            mouth
            + R @ np.asarray(cfg.start_offset_m, float)
            + cfg.start_jitter_m * rng.uniform(-1, 1, 3)
        )
        P = mouth + cfg.pre_insertion_m * axis
        seat = mouth - cfg.hole_depth_m * axis
        toward = (P - A) - ((P - A) @ axis) * axis
        side = np.cross(axis, toward / max(np.linalg.norm(toward), 1e-9))
        bow = cfg.approach_bow_m * (1 + 0.3 * rng.uniform(-1, 1))
        s1 = _min_jerk(t / t1)
        pos = _approach_curve(A, P, axis, side, bow, s1)
        s2 = _min_jerk((t - t1) / (t2 - t1))
        inserting = t > t1
        pos[inserting] = P + (seat - P) * s2[inserting, None]
        vel = np.gradient(pos, dt, axis=0)
        acc = np.gradient(vel, dt, axis=0)
        push = scenario.force.goal_N * (1 + cfg.push_jitter * rng.uniform(-1, 1))
        ramp = np.clip((t - t2) / cfg.push_ramp_s, 0.0, 1.0)
        force = push * ramp * ramp * (3 - 2 * ramp)
        return TeachingPath(
            t=t, position=pos, velocity=vel, acceleration=acc, force=force, lift=np.zeros_like(t)
        )

    # -- the measures -------------------------------------------------------------------------
    def _progress(self, run: TaskRun):
        cfg = self.settings(run.scenario)
        real = self.reproduction_world(run.scenario)
        mouth, R = teaching_socket(real)
        depth, radial = insertion_progress(cfg, mouth, R, run.tip)
        inside = radial <= cfg.hole_radius_m
        return cfg, depth, radial, inside

    def measures(self, run: TaskRun) -> dict:
        cfg, depth, radial, inside = self._progress(run)
        active = np.flatnonzero(run.active)
        end = active[-1] if active.size else len(run.t) - 1
        last = (run.t >= run.t[end] - 0.1) & (run.t <= run.t[end])
        d_end = float(np.median(depth[last]))
        frac = d_end / cfg.hole_depth_m if bool(np.all(inside[last])) else 0.0
        peak = float(np.max(run.normal_force))
        learned = float(np.max(run.desired_force))
        seated = inside & (depth >= cfg.min_depth_fraction * cfg.hole_depth_m)
        pushing = run.active & (run.normal_force >= cfg.jam_force_N) & ~seated
        stall = longest_stall(run.t, depth, pushing, cfg.jam_progress_m)
        t_seat = run.t[np.argmax(seated)] if seated.any() else None
        # The push once home: the true axial force against the learned profile, from
        # ``push_settle_s`` after the nose's first touch of the seat to the end of the skill
        # (the touch-down itself is the axial_force check's).
        on_seat = seated & run.in_contact
        t_home = run.t[np.argmax(on_seat)] if on_seat.any() else np.inf
        home = run.active & (run.t >= t_home + cfg.push_settle_s)
        push = (
            float(np.sqrt(np.mean((run.normal_force[home] - run.desired_force[home]) ** 2)))
            if home.any()
            else None
        )
        return {
            "push_tracking_rmse_N": push,
            "insertion_depth_fraction": float(frac),
            "insertion_depth_m": d_end,
            "insertion_radial_offset_m": float(np.median(radial[last])),
            "peak_axial_force_N": peak,
            "learned_push_N": learned,
            "axial_force_ratio": peak / learned if learned > 0 else None,
            "longest_stall_s": stall,
            "seated_at_s": None if t_seat is None else float(t_seat),
        }

    def failures(self, run: TaskRun, measures: dict) -> list[dict]:
        cfg = self.settings(run.scenario)
        out = []
        frac = measures["insertion_depth_fraction"]
        if frac < cfg.min_depth_fraction:
            out.append(
                {
                    "check": "insertion_depth",
                    "value": frac,
                    "limit": cfg.min_depth_fraction,
                    "detail": f"the plug ended {measures['insertion_depth_m'] * 1e3:.1f} "
                    f"mm into the {cfg.hole_depth_m * 1e3:.0f} mm hole, "
                    f"{measures['insertion_radial_offset_m'] * 1e3:.1f} mm off "
                    f"its axis (insertion_depth_fraction {frac:.2f}; "
                    f"plugging.min_depth_fraction {cfg.min_depth_fraction:g})",
                }
            )
        ratio = measures["axial_force_ratio"]
        if ratio is not None and ratio > cfg.max_force_ratio:
            out.append(
                {
                    "check": "axial_force",
                    "value": ratio,
                    "limit": cfg.max_force_ratio,
                    "detail": f"the peak axial force {measures['peak_axial_force_N']:.1f} N "
                    f"is {ratio:.1f} x the learned push "
                    f"{measures['learned_push_N']:.1f} N (plugging."
                    f"max_force_ratio {cfg.max_force_ratio:g})",
                }
            )
        checks = run.scenario.checks
        limit = max(
            checks.force_rmse_floor_N,
            checks.force_rmse_fraction * run.scenario.reproduction_force_goal_N,
        )
        push = measures["push_tracking_rmse_N"]
        if push is not None and push > limit:
            out.append(
                {
                    "check": "push_tracking",
                    "value": push,
                    "limit": limit,
                    "detail": f"seated, the axial force missed the learned push by "
                    f"{push:.2f} N RMS (limit max({checks.force_rmse_floor_N:g} "
                    f"N, {checks.force_rmse_fraction * 100:.0f} % of the goal))",
                }
            )
        if measures["longest_stall_s"] > cfg.max_stall_s:
            out.append(
                {
                    "check": "jam",
                    "value": measures["longest_stall_s"],
                    "limit": cfg.max_stall_s,
                    "detail": f"the plug pushed with at least {cfg.jam_force_N:g} N short "
                    f"of seated without advancing "
                    f"{cfg.jam_progress_m * 1e3:g} mm for "
                    f"{measures['longest_stall_s']:.2f} s (plugging.max_stall_s "
                    f"{cfg.max_stall_s:g} s)",
                }
            )
        return out

    def replay_trace(self, run: TaskRun) -> tuple[np.ndarray, float]:
        """The nose's path inside the hole (the plug going in)."""
        cfg, depth, radial, inside = self._progress(run)
        return inside & (depth > 0.0), 2.0 * cfg.peg_radius_m

    def plots(self, run: TaskRun, measures: dict, out_dir: Path) -> list[str]:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        cfg, depth, radial, inside = self._progress(run)
        fig, (a1, a2) = plt.subplots(2, 1, figsize=(7, 5.5), sharex=True)
        a1.plot(run.t, 1e3 * depth, label="nose depth below the mouth")
        a1.axhline(1e3 * cfg.hole_depth_m, color="k", lw=0.8, ls="--", label="seat")
        a1.axhline(
            1e3 * cfg.min_depth_fraction * cfg.hole_depth_m,
            color="g",
            lw=0.8,
            ls=":",
            label=f"{cfg.min_depth_fraction:g} of the depth",
        )
        a1.set_ylim(-10, 1e3 * cfg.hole_depth_m + 5)
        a1.set_ylabel("depth (mm)")
        a1.legend(fontsize=8, loc="upper left")
        a1.set_title(
            f"Insertion: {100 * measures['insertion_depth_fraction']:.0f} % of the "
            f"depth, peak {measures['peak_axial_force_N']:.1f} N, longest stall "
            f"{measures['longest_stall_s']:.2f} s"
        )
        a2.plot(run.t, run.normal_force, label="axial force (true)")
        a2.plot(run.t, run.desired_force, label="learned push", ls="--")
        a2.axhline(
            cfg.max_force_ratio * measures["learned_push_N"],
            color="r",
            lw=0.8,
            ls=":",
            label=f"{cfg.max_force_ratio:g} x the learned push",
        )
        a2.set_xlabel("t (s)")
        a2.set_ylabel("N")
        a2.legend(fontsize=8, loc="upper left")
        fig.tight_layout()
        fig.savefig(Path(out_dir) / "insertion.png", dpi=110)
        plt.close(fig)
        return ["insertion.png"]


PLUGGING = register_task(PluggingTask())
