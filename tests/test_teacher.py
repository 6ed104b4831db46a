"""The simulated teacher's hand (fmil_drake/systems/teacher.py): it pushes through the joints'
friction along the surface's normal (issue 24: on a board tilted 55 deg the friction of the
moving arm lifted the pen off for 7 % of a 5 s Trapezoid, and the demonstration failed)."""

import numpy as np

from fmil_drake.io.scenario import load_scenario

TILTED = np.array([-0.812, 0.0739, 0.579])


def _torques(feel: float, v: np.ndarray):
    """The teacher's torque at the default posture moving at ``v``, with the plant's friction
    felt (share ``feel``) and without; the tip Jacobian and the friction torque there."""
    from pydrake.multibody.tree import JacobianWrtVariable

    from fmil_drake.systems.teacher import CartesianImpedanceTeacher, TeacherConfig
    from fmil_drake.world.scene import make_plant_model
    from fmil_drake.world.sensing import simulated_friction, start_mass_diagonal

    s = load_scenario("default")
    s.sensing.profile = "e-series"
    model = make_plant_model(s.cell())
    tip = model.GetFrameByName("tool_tip")
    q = np.asarray(s.robot.q0, float)
    ctx = model.CreateDefaultContext()
    model.SetPositions(ctx, q)
    p = model.CalcRelativeTransform(ctx, model.world_frame(), tip).translation()
    friction = simulated_friction(s.sensing_parameters, start_mass_diagonal(model, q), 1e-3)
    t = np.array([0.0, 0.002])
    out = []
    for f in (friction, None):
        teacher = CartesianImpedanceTeacher(
            model,
            tip,
            TILTED,
            t,
            np.array([p, p]),
            np.zeros((2, 3)),
            np.array([5.0, 5.0]),
            q,
            TeacherConfig(normal_friction_feel=feel),
            1e5,
            0.002,
            friction=f,
        )
        tc = teacher.CreateDefaultContext()
        teacher.state_input.FixValue(tc, np.concatenate([q, v]))
        teacher.felt_force_input.FixValue(tc, [5.0])
        out.append(teacher._torque(tc, 0, 0.0))
    J = model.CalcJacobianSpatialVelocity(
        ctx, JacobianWrtVariable.kV, tip, np.zeros(3), model.world_frame(), model.world_frame()
    )
    return out[0], out[1], J, friction.torque(v)


def test_the_teacher_pushes_the_joints_friction_through_along_the_normal():
    """Moving the arm (0.1-0.2 rad/s), the torque the friction-feeling hand adds amounts at
    the tip to minus the friction's force along the normal, nothing across it and no moment:
    the friction neither lifts the tool nor presses it in, and still drags it along the
    surface.  With ``normal_friction_feel`` 0, the torques are the same as without friction.
    Would catch: the friction not felt (no torque added), its whole wrench cancelled, or the
    normal part cancelled with the wrong sign."""
    v = np.array([0.15, -0.2, 0.2, 0.1, -0.1, 0.05])
    felt, plain, J, tau_f = _torques(1.0, v)
    W_f = np.linalg.solve(J.T, tau_f)  # the tip wrench the friction amounts to [m; f]
    W_d = np.linalg.solve(J.T, felt - plain)
    n = TILTED / np.linalg.norm(TILTED)
    assert abs(W_f[3:] @ n) > 1.0  # the friction has a real normal part here (N)
    np.testing.assert_allclose(W_d[3:], -(W_f[3:] @ n) * n, atol=1e-6)
    np.testing.assert_allclose(W_d[:3], 0.0, atol=1e-6)
    off, plain0, _, _ = _torques(0.0, v)
    np.testing.assert_allclose(off, plain0)
