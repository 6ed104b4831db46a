"""Generate models/ur5/ur5.urdf from the published UR5 (CB3) parameters.

Run from the repository root:  python tools/make_ur5_urdf.py
The committed URDF must equal this script's output (tests/test_models.py checks it).

Sources of the numbers (facts, not code): Universal Robots' DH table for the UR5 (CB3),
and the ``physical_parameters.yaml`` / ``joint_limits.yaml`` files of the public UR ROS
description packages (masses, centres of mass, cylinder-approximation inertias, limits).

Frame convention
----------------
UR publishes standard DH parameters: ``T_i = Rz(q_i) Tz(d_i) Tx(a_i) Rx(alpha_i)``.
A URDF joint applies its fixed origin *before* its rotation, so each body frame ``J_i`` here is
"DH frame i-1 rotated by q_i" (the frame sits on joint i's axis, like the ROS models), and

    DH frame i  =  J_i * D_i,     D_i = Tz(d_i) Tx(a_i) Rx(alpha_i)   (constant).

Joint i's origin in body i-1 is therefore D_{i-1} (identity for joint 1, whose parent is
``base_link`` = DH frame 0).  Centres of mass, inertias and geometry are published / designed in
DH frame i and mapped through D_i here.  ``tool0`` is DH frame 6 (the flange).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

# --- published parameters -------------------------------------------------------------
D = [0.089159, 0.0, 0.0, 0.10915, 0.09465, 0.0823]
A = [0.0, -0.425, -0.39225, 0.0, 0.0, 0.0]
ALPHA = [math.pi / 2, 0.0, 0.0, math.pi / 2, -math.pi / 2, 0.0]
BODY = [
    "shoulder_link",
    "upper_arm_link",
    "forearm_link",
    "wrist_1_link",
    "wrist_2_link",
    "wrist_3_link",
]
JOINT = [
    "shoulder_pan_joint",
    "shoulder_lift_joint",
    "elbow_joint",
    "wrist_1_joint",
    "wrist_2_joint",
    "wrist_3_joint",
]
BASE_MASS = 4.0
MASS = [3.7, 8.393, 2.275, 1.219, 1.219, 0.1879]
COM = [
    [0.0, -0.02561, 0.00193],
    [0.2125, 0.0, 0.11336],
    [0.15, 0.0, 0.0265],
    [0.0, -0.0018, 0.01634],
    [0.0, 0.0018, 0.01634],
    [0.0, 0.0, -0.001159],
]
# Cylinder approximation about the CoM: (i_perpendicular, i_axial).
INERTIA = [
    (0.014972, 0.010406),
    (0.133886, 0.015107),
    (0.031217, 0.004095),
    (0.0020139, 0.0021942),
    (0.0018310, 0.0021942),
    (8.0625e-5, 1.3212e-4),
]
# Our choice (documented): the cylinder axis of each inertia, in DH frame i.  The two long links
# extend along DH x (a2, a3 are along x); the other links are housings around the next joint
# axis, DH z.
INERTIA_AXIS = ["z", "x", "x", "z", "z", "z"]
EFFORT = [150.0, 150.0, 150.0, 28.0, 28.0, 28.0]
VELOCITY = [math.pi] * 6
POSITION = [2 * math.pi, 2 * math.pi, math.pi, 2 * math.pi, 2 * math.pi, 2 * math.pi]

# --- geometry (designed here, in DH frame i): (kind, centre, axis, radius, length, colour) ---
# Cylinders follow the UR5's look: light-blue joint housings, grey tubes.
HOUSING = "0.55 0.72 0.85 1"
TUBE = "0.75 0.76 0.78 1"
DARK = "0.25 0.27 0.3 1"
GEOMETRY = {
    "base_link": [("cyl", (0, 0, 0.043), "z", 0.075, 0.086, DARK)],
    "shoulder_link": [
        ("cyl", (0, -0.045, 0), "y", 0.06, 0.10, HOUSING),
        ("cyl", (0, 0, 0.065), "z", 0.06, 0.13, HOUSING),
    ],
    "upper_arm_link": [
        ("cyl", (0.2125, 0, 0.136), "x", 0.045, 0.33, TUBE),
        ("cyl", (0.425, 0, 0.15), "z", 0.06, 0.04, HOUSING),
        ("cyl", (0, 0, 0.08), "z", 0.05, 0.13, HOUSING),
    ],
    "forearm_link": [
        ("cyl", (0.196, 0, 0.016), "x", 0.038, 0.30, TUBE),
        ("cyl", (0, 0, 0.06), "z", 0.045, 0.11, HOUSING),
    ],
    "wrist_1_link": [
        ("cyl", (0, -0.03, 0), "y", 0.045, 0.07, HOUSING),
        ("cyl", (0, 0, 0.045), "z", 0.045, 0.09, HOUSING),
    ],
    "wrist_2_link": [
        ("cyl", (0, 0.03, 0), "y", 0.045, 0.07, HOUSING),
        ("cyl", (0, 0, 0.04), "z", 0.045, 0.08, HOUSING),
    ],
    "wrist_3_link": [("cyl", (0, 0, -0.01), "z", 0.04, 0.02, DARK)],
}


def rot_x(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def dh_offset(i: int) -> np.ndarray:
    """D_i = Tz(d_i) Tx(a_i) Rx(alpha_i) as a 4x4 homogeneous transform."""
    T = np.eye(4)
    T[:3, :3] = rot_x(ALPHA[i])
    T[:3, 3] = [A[i], 0.0, D[i]]
    return T


def rpy_of(R: np.ndarray) -> tuple[float, float, float]:
    """Roll-pitch-yaw (URDF convention, R = Rz(y) Ry(p) Rx(r))."""
    p = math.asin(max(-1.0, min(1.0, -R[2, 0])))
    if abs(math.cos(p)) > 1e-9:
        r = math.atan2(R[2, 1], R[2, 2])
        y = math.atan2(R[1, 0], R[0, 0])
    else:
        r = math.atan2(-R[1, 2], R[1, 1])
        y = 0.0
    return r, p, y


AXIS_TO_Z = {
    "x": np.array([[0, 0, 1], [0, 1, 0], [-1, 0, 0]], float),  # Ry(+pi/2): z -> x
    "y": rot_x(-math.pi / 2),  # z -> y
    "z": np.eye(3),
}


def fmt(v) -> str:
    out = []
    for x in v:
        x = 0.0 if abs(x) < 1e-15 else float(x)
        out.append(repr(round(x, 13)))
    return " ".join(out)


def origin(T: np.ndarray) -> str:
    return f'<origin xyz="{fmt(T[:3, 3])}" rpy="{fmt(rpy_of(T[:3, :3]))}"/>'


def geometry_xml(link: str, X_J_DH: np.ndarray) -> list[str]:
    lines = []
    for k, (_, c, axis, r, length, rgba) in enumerate(GEOMETRY[link]):
        T = np.eye(4)
        T[:3, :3] = AXIS_TO_Z[axis]
        T[:3, 3] = c
        T = X_J_DH @ T
        shape = f'<cylinder radius="{r}" length="{length}"/>'
        lines += [
            f'    <visual name="{link}_visual_{k}">',
            f"      {origin(T)}",
            f"      <geometry>{shape}</geometry>",
            f'      <material name="{link}_mat_{k}"><color rgba="{rgba}"/></material>',
            "    </visual>",
            f'    <collision name="{link}_collision_{k}">',
            f"      {origin(T)}",
            f"      <geometry>{shape}</geometry>",
            "    </collision>",
        ]
    return lines


def inertial_xml(i: int, X_J_DH: np.ndarray) -> list[str]:
    T = np.eye(4)
    T[:3, :3] = AXIS_TO_Z[INERTIA_AXIS[i]]
    T[:3, 3] = COM[i]
    T = X_J_DH @ T
    perp, ax = INERTIA[i]
    return [
        "    <inertial>",
        f"      {origin(T)}",
        f'      <mass value="{MASS[i]}"/>',
        f'      <inertia ixx="{perp}" ixy="0" ixz="0" iyy="{perp}" iyz="0" izz="{ax}"/>',
        "    </inertial>",
    ]


def make_urdf() -> str:
    out = [
        '<?xml version="1.0"?>',
        "<!-- GENERATED by tools/make_ur5_urdf.py from the published UR5 (CB3) parameters;"
        " do not edit by hand. -->",
        '<robot name="ur5" xmlns:drake="http://drake.mit.edu">',
        '  <link name="base_link">',
        "    <inertial>",
        '      <origin xyz="0 0 0.03" rpy="0 0 0"/>',
        f'      <mass value="{BASE_MASS}"/>',
        '      <inertia ixx="0.00443" ixy="0" ixz="0" iyy="0.00443" iyz="0" izz="0.0072"/>',
        "    </inertial>",
    ]
    out += geometry_xml("base_link", np.eye(4))
    out.append("  </link>")
    for i in range(6):
        out.append(f'  <link name="{BODY[i]}">')
        X = dh_offset(i)
        out += inertial_xml(i, X)
        out += geometry_xml(BODY[i], X)
        out.append("  </link>")
    for i in range(6):
        parent = "base_link" if i == 0 else BODY[i - 1]
        X = np.eye(4) if i == 0 else dh_offset(i - 1)
        out += [
            f'  <joint name="{JOINT[i]}" type="revolute">',
            f'    <parent link="{parent}"/>',
            f'    <child link="{BODY[i]}"/>',
            f"    {origin(X)}",
            '    <axis xyz="0 0 1"/>',
            f'    <limit lower="{-POSITION[i]!r}" upper="{POSITION[i]!r}" '
            f'effort="{EFFORT[i]}" velocity="{VELOCITY[i]!r}"/>',
            '    <dynamics damping="0" friction="0"/>',
            "  </joint>",
            f'  <transmission name="{JOINT[i]}_trans">',
            "    <type>transmission_interface/SimpleTransmission</type>",
            f'    <joint name="{JOINT[i]}">'
            "<hardwareInterface>EffortJointInterface</hardwareInterface></joint>",
            f'    <actuator name="{JOINT[i]}_motor"><mechanicalReduction>1'
            "</mechanicalReduction></actuator>",
            "  </transmission>",
        ]
    out += [
        f'  <frame name="tool0" link="wrist_3_link" xyz="{fmt(dh_offset(5)[:3, 3])}" '
        'rpy="0 0 0"/>',
        # The arm's links overlap at every joint by design: no self-collision among them.
        '  <drake:collision_filter_group name="ur5_arm">',
    ]
    out += [f'    <drake:member link="{b}"/>' for b in ["base_link"] + BODY]
    out += [
        '    <drake:ignored_collision_filter_group name="ur5_arm"/>',
        "  </drake:collision_filter_group>",
        "</robot>",
        "",
    ]
    return "\n".join(out)


if __name__ == "__main__":
    path = Path(__file__).resolve().parents[1] / "models" / "ur5" / "ur5.urdf"
    path.write_text(make_urdf())
    print(f"wrote {path}")
