"""Masses, limits and gravity of the UR5 model against the published values.

Gravity torques are checked against an independent computation from the DH table in
test_kinematics.py: tau_j = -sum_i m_i g^T (z_{j-1} x (p_ci - o_{j-1})), with each centre of
mass p_ci published in DH frame i.
"""

import numpy as np
import pytest
from test_kinematics import dh_frames, ur5_alone

MASSES = {
    "shoulder_link": 3.7,
    "upper_arm_link": 8.393,
    "forearm_link": 2.275,
    "wrist_1_link": 1.219,
    "wrist_2_link": 1.219,
    "wrist_3_link": 0.1879,
    "base_link": 4.0,
}
COMS = [
    [0.0, -0.02561, 0.00193],
    [0.2125, 0.0, 0.11336],
    [0.15, 0.0, 0.0265],
    [0.0, -0.0018, 0.01634],
    [0.0, 0.0018, 0.01634],
    [0.0, 0.0, -0.001159],
]
LINK_MASSES = [3.7, 8.393, 2.275, 1.219, 1.219, 0.1879]
JOINTS = [
    "shoulder_pan_joint",
    "shoulder_lift_joint",
    "elbow_joint",
    "wrist_1_joint",
    "wrist_2_joint",
    "wrist_3_joint",
]
EFFORT = [150, 150, 150, 28, 28, 28]
G = 9.81


def test_masses_are_published_values():
    plant = ur5_alone()
    for name, m in MASSES.items():
        assert plant.GetBodyByName(name).default_mass() == pytest.approx(m, rel=1e-12)


def test_limits_are_published_values():
    plant = ur5_alone()
    for i, name in enumerate(JOINTS):
        joint = plant.GetJointByName(name)
        lim = np.pi if name == "elbow_joint" else 2 * np.pi
        assert joint.position_lower_limits()[0] == pytest.approx(-lim)
        assert joint.position_upper_limits()[0] == pytest.approx(lim)
        assert joint.velocity_upper_limits()[0] == pytest.approx(np.pi)
        actuator = plant.GetJointActuatorByName(f"{name}_motor")
        assert actuator.effort_limit() == pytest.approx(EFFORT[i])
    assert plant.num_actuators() == 6


def independent_gravity_torque(q):
    frames = dh_frames(q)
    axes = [np.array([0, 0, 1.0])] + [T[:3, 2] for T in frames[:-1]]
    origins = [np.zeros(3)] + [T[:3, 3] for T in frames[:-1]]
    g = np.array([0, 0, -G])
    tau = np.zeros(6)
    for i, T in enumerate(frames):
        p_c = T[:3, :3] @ COMS[i] + T[:3, 3]
        for j in range(i + 1):
            Jv = np.cross(axes[j], p_c - origins[j])
            tau[j] += LINK_MASSES[i] * g @ Jv
    return tau  # generalized gravity force (Drake's sign: M vdot + C v = tau_g + tau)


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_gravity_torques_match_independent_computation(seed):
    plant = ur5_alone()
    ctx = plant.CreateDefaultContext()
    q = np.random.default_rng(seed).uniform(-np.pi, np.pi, 6)
    plant.SetPositions(ctx, q)
    tau_drake = plant.CalcGravityGeneralizedForces(ctx)
    np.testing.assert_allclose(tau_drake, independent_gravity_torque(q), atol=1e-9, rtol=0)
    # Non-trivial: the shoulder carries tens of N m at a generic pose.
    assert np.abs(tau_drake[1:3]).max() > 1.0
