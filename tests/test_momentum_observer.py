"""Momentum observer: unit checks and system-level checks against the simulator's truth."""

from conftest import hold_arm

import numpy as np
import pytest
from pydrake.autodiffutils import AutoDiffXd, InitializeAutoDiff
from pydrake.common.value import AbstractValue
from pydrake.multibody.math import SpatialForce
from pydrake.multibody.plant import ExternallyAppliedSpatialForce
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder, LeafSystem
from pydrake.systems.primitives import LogVectorOutput
from pydrake.trajectories import PiecewisePolynomial

from fmil_drake.systems.momentum_observer import (
    MomentumObserver,
    ObserverConfig,
    coriolis_transpose_v,
    damped_tip_force,
    smallest_eigenvalue_sym3,
)
from fmil_drake.world.kinematics import solve_tip_ik
from fmil_drake.world.scene import add_scene, make_plant_model


def test_ctv_matches_autodiff_kinetic_energy_gradient(scenario):
    """(C^T v)_i = dT/dq_i at fixed v, T = v^T M(q) v / 2: exact by autodiff."""
    model = make_plant_model(scenario.cell())
    ad = model.ToAutoDiffXd()
    ad_ctx = ad.CreateDefaultContext()
    rng = np.random.default_rng(1)
    for _ in range(5):
        q, v = rng.uniform(-2, 2, 6), rng.uniform(-1.5, 1.5, 6)
        ad.SetPositions(ad_ctx, InitializeAutoDiff(q))
        ad.SetVelocities(ad_ctx, np.array([AutoDiffXd(x, np.zeros(6)) for x in v]))
        exact = ad.CalcKineticEnergy(ad_ctx).derivatives()
        ctv = coriolis_transpose_v(model, model.CreateDefaultContext(), q, v)
        np.testing.assert_allclose(ctv, exact, atol=1e-8)
        assert np.abs(exact).max() > 0.01  # non-trivial velocity terms


def test_mass_matrix_difference_integrates_ctv(scenario):
    """The observer's step integral of C^T v: (M_k - M_{k-1}) (v_k + v_{k-1}) / 2 minus the
    trapezoid of C v equals the integral of the exact C^T v along the step to O(dt^3)."""
    model = make_plant_model(scenario.cell())
    ctx = model.CreateDefaultContext()
    rng = np.random.default_rng(3)

    def M(q):
        model.SetPositions(ctx, q)
        return model.CalcMassMatrix(ctx)

    def Cv(q, v):
        model.SetPositionsAndVelocities(ctx, np.concatenate([q, v]))
        return model.CalcBiasTerm(ctx)

    for dt in (1e-3, 5e-4):
        q0, v0 = rng.uniform(-2, 2, 6), rng.uniform(-1.5, 1.5, 6)
        a = rng.uniform(-5, 5, 6)  # constant acceleration over the step
        q1, v1 = q0 + dt * v0 + 0.5 * dt * dt * a, v0 + dt * a
        approx = (M(q1) - M(q0)) @ (0.5 * (v0 + v1)) - 0.5 * dt * (Cv(q0, v0) + Cv(q1, v1))
        s = np.linspace(0.0, dt, 41)  # Simpson on the exact integrand
        vals = np.array(
            [
                coriolis_transpose_v(model, ctx, q0 + t * v0 + 0.5 * t * t * a, v0 + t * a)
                for t in s
            ]
        )
        w = np.ones(41)
        w[1:-1:2], w[2:-1:2] = 4.0, 2.0
        exact = (w[:, None] * vals).sum(axis=0) * (s[1] - s[0]) / 3.0
        scale = np.abs(exact).max()
        assert scale > 1e-4
        # Local error O(dt^3): relative to the step integral it is O(dt^2).
        assert np.abs(approx - exact).max() < 1e-3 * scale, (dt, approx - exact)


def test_smallest_eigenvalue_and_damped_force():
    rng = np.random.default_rng(2)
    for _ in range(200):
        J = rng.normal(size=(3, 6))
        A = J @ J.T
        assert smallest_eigenvalue_sym3(A) == pytest.approx(np.linalg.eigvalsh(A)[0], abs=1e-9)
    J = rng.normal(size=(3, 6))
    F = np.array([1.0, -2.0, 10.0])
    np.testing.assert_allclose(damped_tip_force(J, J.T @ F, 0.02, 1e-3), F, atol=1e-9)


def test_one_update_of_a_blocked_robot(scenario):
    """Torque applied but no motion: the observer attributes it to an external torque.

    At rest (v = 0, p = 0) with tau = -tau_g + tau_x applied over the step (what the plant's
    sampled net-actuation port reports inside an update), the trapezoidal update gives
    r_1 = -K dt tau_x / (1 + K dt / 2) exactly.
    """
    model = make_plant_model(scenario.cell())
    dt = 1e-3
    cfg = ObserverConfig(gains=[50, 60, 70, 80, 90, 100])
    obs = MomentumObserver(model, model.GetFrameByName("tool_tip"), cfg, dt)
    ctx = obs.CreateDefaultContext()
    q = np.asarray(scenario.robot.q0)
    mctx = model.CreateDefaultContext()
    model.SetPositions(mctx, q)
    tau_x = np.array([1.0, -2.0, 0.5, 0.2, -0.1, 0.05])
    tau = -model.CalcGravityGeneralizedForces(mctx) + tau_x
    obs.state_input.FixValue(ctx, np.concatenate([q, np.zeros(6)]))
    obs.applied_torque_input.FixValue(ctx, tau)
    # r = 0; internal = [I = p(0) = 0 (at rest), u_prev = tau_g (v = 0), v_prev = 0, M_prev]
    ctx.SetDiscreteState(
        1,
        np.concatenate(
            [
                np.zeros(6),
                model.CalcGravityGeneralizedForces(mctx),
                np.zeros(6),
                model.CalcMassMatrix(mctx).ravel(),
            ]
        ),
    )
    new = obs.EvalUniquePeriodicDiscreteUpdate(ctx).get_vector(0).value()
    K = np.asarray(cfg.gains)
    expected = -K * dt * tau_x / (1 + K * dt / 2)
    np.testing.assert_allclose(new[:6], expected, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(obs.external_torque_output.Eval(ctx), 0.0)  # not yet updated


class StepTipForce(LeafSystem):
    """A constant force at the pen tip from ``t_on`` on (ExternallyAppliedSpatialForce)."""

    def __init__(self, body_index, p_BoBq_B, force, t_on):
        super().__init__()
        self._on, self._off = ExternallyAppliedSpatialForce(), ExternallyAppliedSpatialForce()
        for f, value in ((self._on, force), (self._off, np.zeros(3))):
            f.body_index = body_index
            f.p_BoBq_B = p_BoBq_B
            f.F_Bq_W = SpatialForce(np.zeros(3), value)
        self._t_on = t_on
        self.DeclareAbstractOutputPort(
            "forces", lambda: AbstractValue.Make([ExternallyAppliedSpatialForce()]), self._calc
        )

    def _calc(self, context, out):
        out.set_value([self._on if context.get_time() >= self._t_on else self._off])


def held_arm_diagram(scenario, q_traj, tip_force=None, t_on=0.0, observer_model=None):
    """Arm held by a JointStiffnessController on ``q_traj``, observer attached, loggers."""
    builder = DiagramBuilder()
    scene = add_scene(builder, scenario.cell())
    plant = scene.plant
    model = make_plant_model(scenario.cell())
    hold_arm(builder, scene, model, q_traj, [800.0, 800.0, 400.0, 60.0, 40.0, 10.0])
    state = plant.get_state_output_port(scene.ur5)
    om = observer_model or model
    obs = builder.AddSystem(
        MomentumObserver(
            om, om.GetFrameByName("tool_tip"), scenario.observer, scenario.simulation.time_step
        )
    )
    builder.Connect(state, obs.state_input)
    builder.Connect(plant.get_net_actuation_output_port(scene.ur5), obs.applied_torque_input)
    if tip_force is not None:
        X_BT = scene.pen_tip.GetFixedPoseInBodyFrame()
        f = builder.AddSystem(
            StepTipForce(scene.pen_tip.body().index(), X_BT.translation(), tip_force, t_on)
        )
        builder.Connect(f.get_output_port(), plant.get_applied_spatial_force_input_port())
    dt = scenario.simulation.time_step
    logs = {
        "r": LogVectorOutput(obs.external_torque_output, builder, dt),
        "F": LogVectorOutput(obs.tip_force_output, builder, dt),
        "tau": LogVectorOutput(plant.get_net_actuation_output_port(scene.ur5), builder, dt),
        "x": LogVectorOutput(state, builder, dt),
        "tau_contact": LogVectorOutput(
            plant.get_generalized_contact_forces_output_port(scene.ur5), builder, dt
        ),
    }
    diagram = builder.Build()
    sim = Simulator(diagram)
    plant.SetPositions(
        plant.GetMyMutableContextFromRoot(sim.get_mutable_context()),
        scene.ur5,
        q_traj.value(0).ravel(),
    )
    return sim, logs


def run(sim, logs, t_end):
    sim.Initialize()
    sim.AdvanceTo(t_end)
    ctx = sim.get_context()
    out = {k: v.FindLog(ctx).data().T for k, v in logs.items()}
    out["t"] = logs["r"].FindLog(ctx).sample_times()
    return out


def free_pose(scenario):
    model = make_plant_model(scenario.cell())
    c, n = np.asarray(scenario.board.center), np.asarray(scenario.board.normal)
    return solve_tip_ik(
        model, model.GetFrameByName("tool_tip"), c + 0.12 * n, n, scenario.robot.q0
    )


def test_no_false_force_in_free_motion(scenario):
    """Arm moving (no contact): |estimate| < 0.05 N m on every joint (gravity, Coriolis,
    inertia all accounted for)."""
    q0 = free_pose(scenario)
    times = np.linspace(0.0, 3.0, 61)
    amp = np.array([0.25, 0.2, 0.25, 0.4, 0.4, 0.6])
    knots = (
        q0[:, None]
        + amp[:, None]
        * np.sin(2 * np.pi * times / 1.5)[None, :]
        * np.sin(np.pi * times / 3.0)[None, :]
    )
    q_traj = PiecewisePolynomial.CubicShapePreserving(
        times, knots, zero_end_point_derivatives=True
    )
    out = run(*held_arm_diagram(scenario, q_traj), 3.0)
    assert np.abs(out["x"][:, 6:]).max() > 0.5  # it really moves
    assert np.abs(out["r"]).max(axis=0).max() < 0.05, np.abs(out["r"]).max(axis=0)


def test_constant_tip_force_step(scenario):
    """10 N at the pen tip from t = 0.2 s: steady-state error < 0.01 N, time constant 1/k."""
    q0 = free_pose(scenario)
    q_traj = PiecewisePolynomial.ZeroOrderHold([0.0, 5.0], np.column_stack([q0, q0]))
    F = np.array([10.0, 0.0, 0.0])
    out = run(*held_arm_diagram(scenario, q_traj, tip_force=F, t_on=0.2), 1.5)
    t, est = out["t"], out["F"]
    steady = t > 1.2
    err = np.linalg.norm(est[steady] - F, axis=1)
    assert err.max() < 0.01, err.max()
    # First-order response: 63.2 % of the step after one time constant 1/k.
    k = scenario.observer.gains[0]
    proj = est @ F / (F @ F)
    t63 = t[np.argmax((t > 0.2) & (proj >= 1 - np.exp(-1)))] - 0.2
    assert abs(t63 - 1 / k) < 0.2 / k, (t63, 1 / k)
