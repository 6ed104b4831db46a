"""Pen-tip path -> joint trajectory (fmil_drake.world.trajectory)."""

import numpy as np
import pytest
from pydrake.multibody.tree import JacobianWrtVariable

from fmil_drake.errors import UnreachableError
from fmil_drake.world.scene import make_plant_model
from fmil_drake.world.trajectory import (
    ChainKinematics,
    JointTrajectory,
    PathIKConfig,
    _check_limits,
    circle_path,
    tip_path_to_joint_trajectory,
)


@pytest.fixture(scope="module")
def model():
    from fmil_drake.io.scenario import default_scenario

    return make_plant_model(default_scenario().cell())


@pytest.fixture(scope="module")
def tip(model):
    return model.GetFrameByName("tool_tip")


@pytest.fixture(scope="module")
def setup(model, tip):
    from fmil_drake.io.scenario import default_scenario

    s = default_scenario()
    n = s.board_normal
    centre = np.asarray(s.board.center) + 0.02 * n
    return s, n, centre


def test_chain_kinematics_matches_drake(model, tip):
    """FK, Jacobian and Jdot v of the vectorized model against the plant's own."""
    kin = ChainKinematics.from_plant(model, tip)
    ctx = model.CreateDefaultContext()
    rng = np.random.default_rng(1)
    Q = rng.uniform(-np.pi, np.pi, (8, 6))
    V = rng.uniform(-1, 1, (8, 6))
    R, p, J = kin.fk_and_jacobian(Q)
    bias = kin.jacobian_dot_times_v(Q, V)
    world = model.world_frame()
    for k in range(len(Q)):
        model.SetPositions(ctx, Q[k])
        model.SetVelocities(ctx, V[k])
        X = tip.CalcPoseInWorld(ctx)
        np.testing.assert_allclose(p[k], X.translation(), atol=1e-12)
        np.testing.assert_allclose(R[k], X.rotation().matrix(), atol=1e-12)
        J_drake = model.CalcJacobianSpatialVelocity(
            ctx, JacobianWrtVariable.kV, tip, np.zeros(3), world, world
        )
        np.testing.assert_allclose(J[k], J_drake, atol=1e-12)
        a_bias = model.CalcBiasSpatialAcceleration(
            ctx, JacobianWrtVariable.kV, tip, np.zeros(3), world, world
        )
        np.testing.assert_allclose(bias[k, :3], a_bias.rotational(), atol=1e-10)
        np.testing.assert_allclose(bias[k, 3:], a_bias.translational(), atol=1e-10)


def test_circle_path_derivatives():
    t, p, pd, pdd = circle_path([0.4, 0.1, 0.45], [-1, 0, 0], 0.03, 2.0, 4.0)
    np.testing.assert_allclose(np.gradient(p, t, axis=0)[1:-1], pd[1:-1], atol=1e-6)
    np.testing.assert_allclose(np.gradient(pd, t, axis=0)[1:-1], pdd[1:-1], atol=1e-5)
    np.testing.assert_allclose(pd[0], 0.0, atol=1e-15)
    np.testing.assert_allclose(np.linalg.norm(p - [0.4, 0.1, 0.45], axis=1), 0.03)


def test_path_ik_reproduces_the_tip_path(model, tip, setup):
    s, n, centre = setup
    t, p, pd, pdd = circle_path(centre, n, 0.04, 2.5, 5.0)
    traj = tip_path_to_joint_trajectory(model, tip, t, p, pd, pdd, n, s.robot.q0)
    assert isinstance(traj, JointTrajectory) and traj.q.shape == (len(t), 6)
    # Forward kinematics of the plant itself, on a spread of samples.
    ctx = model.CreateDefaultContext()
    world = model.world_frame()
    for k in range(0, len(t), 250):
        model.SetPositions(ctx, traj.q[k])
        model.SetVelocities(ctx, traj.qd[k])
        X = tip.CalcPoseInWorld(ctx)
        assert np.abs(X.translation() - p[k]).max() < 1e-5
        axis_angle = np.arccos(np.clip(X.rotation().col(2) @ -n, -1.0, 1.0))
        assert axis_angle < 1e-4
        V = tip.CalcSpatialVelocity(ctx, world, world)
        np.testing.assert_allclose(V.translational(), pd[k], atol=1e-9)
        np.testing.assert_allclose(V.rotational(), 0.0, atol=1e-9)  # the pen does not spin
        a = model.CalcBiasSpatialAcceleration(
            ctx, JacobianWrtVariable.kV, tip, np.zeros(3), world, world
        )
        J = model.CalcJacobianSpatialVelocity(
            ctx, JacobianWrtVariable.kV, tip, np.zeros(3), world, world
        )
        np.testing.assert_allclose(J[3:] @ traj.qdd[k] + a.translational(), pdd[k], atol=1e-8)
    # Every sample, by the vectorized model (checked against the plant above).
    R, pk = ChainKinematics.from_plant(model, tip).fk(traj.q)
    assert np.abs(pk - p).max() < 1e-5
    assert np.arccos(np.clip(-R[:, :, 2] @ n, -1, 1)).max() < 1e-4
    # Derivatives consistent with each other (central differences, O(dt^2)).
    dt = t[1] - t[0]
    np.testing.assert_allclose(np.gradient(traj.q, dt, axis=0)[1:-1], traj.qd[1:-1], atol=1e-6)
    np.testing.assert_allclose(np.gradient(traj.qd, dt, axis=0)[1:-1], traj.qdd[1:-1], atol=1e-5)
    # The 3n-vector source layout.
    assert traj.samples().shape == (len(t), 18)
    pp = traj.as_piecewise_polynomial()
    np.testing.assert_allclose(pp.value(t[1234])[:, 0], traj.samples()[1234], atol=1e-12)


def test_closed_path_gives_closed_joint_path(model, tip, setup):
    s, n, centre = setup
    t, p, pd, pdd = circle_path(centre, n, 0.03, 1.0, 3.0, ramp_s=1.0)
    traj = tip_path_to_joint_trajectory(model, tip, t, p, pd, pdd, n, s.robot.q0)
    # After the ramp the circle repeats every second: so must the joints.
    np.testing.assert_allclose(traj.q[1000], traj.q[2000], atol=1e-9)
    np.testing.assert_allclose(traj.q[1000], traj.q[3000], atol=1e-9)


def test_long_path_is_exact_smooth_and_periodic(model, tip, setup):
    """30 s at 1 kHz (30001 samples, five turns of a 6 s circle after a 1 s ramp): the plant's
    own kinematics reproduce the path, the derivatives agree, and the joint path repeats with
    the circle.  (Measured: tip position within 1e-10 m, pen-axis sine 1e-15, repeats 1e-10.)"""
    s, n, centre = setup
    period, ramp = 6.0, 1.0
    t, p, pd, pdd = circle_path(centre, n, 0.05, period, 30.0, ramp_s=ramp)
    kin = ChainKinematics.from_plant(model, tip)
    traj = tip_path_to_joint_trajectory(model, tip, t, p, pd, pdd, n, s.robot.q0, kinematics=kin)
    assert len(traj.t) == 30001 and traj.q.shape == traj.qd.shape == traj.qdd.shape == (30001, 6)
    np.testing.assert_array_equal(traj.t, t)
    # Forward kinematics of the Drake plant itself, on a spread of samples over all 30 s.
    ctx = model.CreateDefaultContext()
    world = model.world_frame()
    for k in list(range(0, len(t), 997)) + [len(t) - 1]:
        model.SetPositions(ctx, traj.q[k])
        model.SetVelocities(ctx, traj.qd[k])
        X = tip.CalcPoseInWorld(ctx)
        np.testing.assert_allclose(X.translation(), p[k], rtol=0, atol=1e-8)
        assert np.linalg.norm(np.cross(X.rotation().col(2), -n)) < 1e-8  # pen along -n
        assert X.rotation().col(2) @ -n > 0.0  # not reversed
        V = tip.CalcSpatialVelocity(ctx, world, world)
        np.testing.assert_allclose(V.translational(), pd[k], rtol=0, atol=1e-9)
        np.testing.assert_allclose(V.rotational(), 0.0, atol=1e-9)
        a = model.CalcBiasSpatialAcceleration(
            ctx, JacobianWrtVariable.kV, tip, np.zeros(3), world, world
        )
        J = model.CalcJacobianSpatialVelocity(
            ctx, JacobianWrtVariable.kV, tip, np.zeros(3), world, world
        )
        np.testing.assert_allclose(
            J[3:] @ traj.qdd[k] + a.translational(), pdd[k], rtol=0, atol=1e-8
        )
    # Every sample, by the vectorized model (checked against the plant in another test).
    R, pk = kin.fk(traj.q)
    assert np.abs(pk - p).max() < 1e-8
    assert np.linalg.norm(np.cross(R[:, :, 2], -n), axis=1).max() < 1e-8
    # qd and qdd are the time derivatives of q and qd (central differences, O(dt^2)).
    dt = t[1] - t[0]
    np.testing.assert_allclose(
        np.gradient(traj.q, dt, axis=0)[1:-1], traj.qd[1:-1], rtol=0, atol=1e-6
    )
    np.testing.assert_allclose(
        np.gradient(traj.qd, dt, axis=0)[1:-1], traj.qdd[1:-1], rtol=0, atol=1e-5
    )
    # After the ramp the circle repeats every period: so do the joints, turn after turn.
    k0, kp = int(round(ramp / dt)), int(round(period / dt))
    for m in range(1, 5):
        np.testing.assert_allclose(traj.q[k0 + m * kp], traj.q[k0], rtol=0, atol=1e-9)
        np.testing.assert_allclose(traj.qd[k0 + m * kp], traj.qd[k0], rtol=0, atol=1e-9)
    # ... and the joints really move over a turn (the repeat above is not a standstill).
    assert np.ptp(traj.q[k0 : k0 + kp], axis=0).max() > 0.1


def test_unreachable_path_names_time_and_position(model, tip, setup):
    s, n, centre = setup
    t = np.arange(3001) * 1e-3
    x = t / t[-1]
    up = np.array([0.0, 0.0, 1.0])
    p = centre + np.outer(x**2 * (3 - 2 * x), up)  # rises 1 m, out of reach
    pd = np.gradient(p, t, axis=0)
    pdd = np.gradient(pd, t, axis=0)
    with pytest.raises(UnreachableError, match=r"unreachable at t = \d+\.\d+ s, tip position"):
        tip_path_to_joint_trajectory(model, tip, t, p, pd, pdd, n, s.robot.q0)


def test_unreachable_start(model, tip, setup):
    s, n, centre = setup
    t, p, pd, pdd = circle_path(centre + [2.0, 0, 0], n, 0.03, 2.0, 1.0)
    with pytest.raises(UnreachableError, match=r"at its start \(t = 0.000 s"):
        tip_path_to_joint_trajectory(model, tip, t, p, pd, pdd, n, s.robot.q0)


def test_velocity_limit_is_an_error(model, tip, setup):
    s, n, centre = setup
    t, p, pd, pdd = circle_path(centre, n, 0.08, 0.3, 1.5, ramp_s=0.5)
    with pytest.raises(UnreachableError, match=r"velocity beyond its limit at t = "):
        tip_path_to_joint_trajectory(model, tip, t, p, pd, pdd, n, s.robot.q0)
    # The same path at a slow pace is fine; a lowered velocity limit rejects it.
    t, p, pd, pdd = circle_path(centre, n, 0.08, 4.0, 2.0, ramp_s=0.5)
    tip_path_to_joint_trajectory(model, tip, t, p, pd, pdd, n, s.robot.q0)
    with pytest.raises(UnreachableError, match="velocity beyond its limit"):
        tip_path_to_joint_trajectory(
            model, tip, t, p, pd, pdd, n, s.robot.q0, PathIKConfig(velocity_limit_fraction=0.01)
        )


def test_position_limit_message():
    t = np.arange(5) * 1e-3
    p = np.zeros((5, 3))
    q = np.zeros((5, 6))
    q[3, 2] = 3.2
    with pytest.raises(
        UnreachableError,
        match=r"joint elbow position above its upper limit at "
        r"t = 0.003 s",
    ):
        _check_limits(
            t,
            p,
            q,
            np.zeros((5, 6)),
            -np.pi * np.ones(6),
            np.pi * np.ones(6),
            np.pi * np.ones(6),
            ["a", "b", "elbow", "d", "e", "f"],
        )
