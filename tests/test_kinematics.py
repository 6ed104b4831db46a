"""The UR5 model's kinematics agree with Universal Robots' published DH table.

The reference forward kinematics below is computed independently of the URDF: straight from the
DH table, T_i = Rz(q_i) Tz(d_i) Tx(a_i) Rx(alpha_i).  The constant base transform between the
model's world frame and DH frame 0 is the identity (base_link *is* DH frame 0).
"""
import numpy as np
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import MultibodyPlant

from fmil_drake.paths import MODELS_PACKAGE, models_dir

DH_D = [0.089159, 0.0, 0.0, 0.10915, 0.09465, 0.0823]
DH_A = [0.0, -0.425, -0.39225, 0.0, 0.0, 0.0]
DH_ALPHA = [np.pi / 2, 0.0, 0.0, np.pi / 2, -np.pi / 2, 0.0]


def dh_transform(q, d, a, alpha):
    cq, sq, ca, sa = np.cos(q), np.sin(q), np.cos(alpha), np.sin(alpha)
    return np.array([[cq, -sq * ca, sq * sa, a * cq],
                     [sq, cq * ca, -cq * sa, a * sq],
                     [0.0, sa, ca, d],
                     [0.0, 0.0, 0.0, 1.0]])


def dh_frames(q):
    """World poses of DH frames 1..6."""
    T = np.eye(4)
    out = []
    for i in range(6):
        T = T @ dh_transform(q[i], DH_D[i], DH_A[i], DH_ALPHA[i])
        out.append(T.copy())
    return out


def ur5_alone():
    plant = MultibodyPlant(0.0)
    parser = Parser(plant)
    parser.package_map().Add(MODELS_PACKAGE, str(models_dir()))
    (ur5,) = parser.AddModels(url=f"package://{MODELS_PACKAGE}/ur5/ur5.urdf")
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("base_link", ur5))
    plant.Finalize()
    return plant


def test_flange_matches_dh_forward_kinematics():
    plant = ur5_alone()
    ctx = plant.CreateDefaultContext()
    tool0 = plant.GetFrameByName("tool0")
    rng = np.random.default_rng(0)
    for _ in range(50):
        q = rng.uniform(-np.pi, np.pi, 6)
        plant.SetPositions(ctx, q)
        X = plant.CalcRelativeTransform(ctx, plant.world_frame(), tool0)
        T = dh_frames(q)[-1]
        np.testing.assert_allclose(X.translation(), T[:3, 3], atol=1e-9, rtol=0)
        np.testing.assert_allclose(X.rotation().matrix(), T[:3, :3], atol=1e-9, rtol=0)


def test_zero_configuration_is_ur_stretched_pose():
    """At q = 0 the UR5 lies stretched along -x: flange at (a2 + a3, -(d4 + d6), d1 - d5)."""
    plant = ur5_alone()
    ctx = plant.CreateDefaultContext()
    X = plant.CalcRelativeTransform(ctx, plant.world_frame(), plant.GetFrameByName("tool0"))
    np.testing.assert_allclose(X.translation(), [-0.81725, -0.19145, -0.005491], atol=1e-12)


def test_pen_tip_is_on_tool_axis(scenario):
    from pydrake.systems.framework import DiagramBuilder

    from fmil_drake.world.scene import add_scene
    h = add_scene(DiagramBuilder(), scenario)
    ctx = h.plant.CreateDefaultContext()
    X = h.plant.CalcRelativeTransform(ctx, h.tool0, h.pen_tip)
    np.testing.assert_allclose(X.translation(), [0, 0, 0.12], atol=1e-12)
    np.testing.assert_allclose(X.rotation().matrix(), np.eye(3), atol=1e-12)
