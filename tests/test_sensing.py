"""Sensing as a real UR5 has it (issue 12): profiles, joint friction from Drake primitives, the
sensor model, the observer's inexact model and friction compensation, identification."""

import copy

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import LogVectorOutput

from fmil_drake.errors import InputError
from fmil_drake.io.scenario import default_scenario, scenario_from_dict
from fmil_drake.systems.rbfnn_controller import latency_gain_factor, resolve_gains
from fmil_drake.world.identification import identified_model, observer_model
from fmil_drake.world.scene import add_scene, make_plant_model
from fmil_drake.world.sensing import (
    FrictionModel,
    add_robot_sensing,
    joint_damping,
    simulated_friction,
    start_mass_diagonal,
)


def test_profiles_set_the_rate_and_can_be_overridden():
    assert default_scenario().sensing.profile == "e-series"
    for profile, period in (("ideal", 0.001), ("e-series", 0.002), ("cb3", 0.008)):
        s = scenario_from_dict({"sensing": {"profile": profile}})
        assert s.control_period_s == period
    s = scenario_from_dict(
        {"sensing": {"profile": "cb3", "latency_cycles": 2}, "control": {"period_s": 0.008}}
    )
    assert s.control_period_s == 0.008 and s.sensing_parameters.latency_cycles == 2
    assert s.sensing_parameters.current_noise_A == 0.03  # the profile's, kept
    s = scenario_from_dict({"sensing": {"profile": "e-series"}, "control": {"period_s": 0.004}})
    assert s.control_period_s == 0.004  # every other cycle of the robot's 500 Hz loop
    # Faster than the robot's real-time loop, or off its cycle: no UR controller runs it (under
    # e-series at 1 ms the latency compensation's gains rang: contact 79 %, 5.5 N RMS).
    for profile, period in (("e-series", 0.001), ("e-series", 0.005), ("cb3", 0.004)):
        with pytest.raises(InputError, match=r"control\.period_s: the .* real-time loop runs"):
            scenario_from_dict({"sensing": {"profile": profile}, "control": {"period_s": period}})
    assert scenario_from_dict({"sensing": {"profile": "ideal"}, "control": {"period_s": 0.003}})
    ideal = scenario_from_dict({"sensing": {"profile": "ideal"}}).sensing_parameters
    assert not ideal.has_friction and not ideal.has_sensor_model


def test_controller_settings_follow_the_profile_unless_the_scenario_sets_them():
    """``rbfnn.latency_compensation`` and ``force_layer.admittance_gain`` left null take the
    profile's (io/settings.PROFILE_CONTROLLER); a value in the scenario is kept, and the raw
    sections stay null (what the run folder's scenario.yaml writes back)."""
    expected = {"ideal": (False, 1.0e-3), "e-series": (True, 5.0e-4), "cb3": (True, 1.0e-3)}
    for profile, (compensation, admittance) in expected.items():
        s = scenario_from_dict({"sensing": {"profile": profile}})
        assert s.rbfnn_config.latency_compensation is compensation
        assert s.force_layer_config.admittance_gain == admittance
        assert s.rbfnn.latency_compensation is None and s.force_layer.admittance_gain is None
    s = scenario_from_dict(
        {
            "sensing": {"profile": "e-series"},
            "rbfnn": {"latency_compensation": False},
            "force_layer": {"admittance_gain": 0.004},
        }
    )
    assert s.rbfnn_config.latency_compensation is False
    assert s.force_layer_config.admittance_gain == 0.004
    s = scenario_from_dict({"sensing": {"profile": "e-series"}})
    s.sensing.profile = "ideal"  # resolved when read, not when loaded
    assert s.rbfnn_config.latency_compensation is False


@pytest.mark.parametrize(
    "data, field",
    [
        ({"profile": "cb4"}, "sensing.profile"),
        ({"coulomb_friction": [1.0] * 5}, "sensing.coulomb_friction"),
        ({"current_noise_A": -0.1}, "sensing.current_noise_A"),
        ({"friction_compensation": "exact"}, "sensing.friction_compensation"),
        ({"colomb_friction": [1.0] * 6}, "colomb_friction"),
        ({"latency_cycles": 1000}, "sensing.latency_cycles: at most 2 control periods"),
    ],
)
def test_bad_sensing_values_name_the_field(data, field):
    with pytest.raises(InputError, match=field):
        scenario_from_dict({"sensing": data})


def test_a_control_period_beyond_the_tested_rates_is_refused_when_loaded():
    """Issue 27: ``control.period_s: 0.1`` exited 1 from identify's press test."""
    with pytest.raises(InputError, match=r"control\.period_s: at most 0\.008 s"):
        scenario_from_dict({"control": {"period_s": 0.1}})
    assert scenario_from_dict({"control": {"period_s": 0.008}}).control_period_s == 0.008


def friction_diagram(profile="e-series"):
    s = default_scenario()
    s.sensing.profile = profile
    builder = DiagramBuilder()
    scene = add_scene(builder, s.cell(), joint_damping=joint_damping(s.sensing_parameters))
    model = make_plant_model(s.cell())
    robot = add_robot_sensing(builder, scene, s.sensing_slice(), model)
    return s, scene, robot, builder.Build()


def test_friction_is_drake_primitives_equal_to_the_model():
    """The Coulomb/Stribeck/offset part through MatrixGain -> Saturation -> MatrixGain + a
    constant equals FrictionModel.torque minus its viscous part (which is joint damping)."""
    s, scene, robot, diagram = friction_diagram()
    ctx = diagram.CreateDefaultContext()
    plant_ctx = scene.plant.GetMyMutableContextFromRoot(ctx)
    model = robot.simulated_friction
    joints = [
        scene.plant.get_joint(j)
        for j in scene.plant.GetJointIndices(scene.ur5)
        if scene.plant.get_joint(j).num_velocities()
    ]
    assert [j.default_damping() for j in joints] == s.sensing_parameters.viscous_friction
    for v in (np.zeros(6), np.full(6, 0.01), np.array([0.3, -0.05, 0.1, -1.0, 0.002, 2.0])):
        scene.plant.SetVelocities(plant_ctx, scene.ur5, v)
        out = robot.friction.get_output_port().Eval(robot.friction.GetMyContextFromRoot(ctx))
        np.testing.assert_allclose(out, model.torque(v) + model.viscous * v, atol=1e-12)
    # Stribeck: friction at the zone's end is 0.73 of Coulomb, reaching it at 0.12 rad/s.
    Fc = np.asarray(s.sensing_parameters.coulomb_friction)
    k = 1  # the shoulder: a narrow stable zone
    np.testing.assert_allclose(
        -model.torque(np.eye(6)[k] * model.va[k])[k]
        - model.viscous[k] * model.va[k]
        - model.offset[k],
        0.73 * Fc[k],
        rtol=1e-9,
    )
    np.testing.assert_allclose(
        -model.torque(np.eye(6)[k] * 0.2)[k] - model.viscous[k] * 0.2 - model.offset[k],
        Fc[k],
        rtol=1e-9,
    )
    # The zone is wide enough for the explicit 1 ms step on every joint.
    M = start_mass_diagonal(make_plant_model(s.cell()), s.robot.q0)
    assert np.all((model.a + model.b) / model.va * 1e-3 / M <= 0.5 + 1e-9)


def test_sensor_model_quantizes_delays_and_is_seeded():
    """Encoder steps, one control period of latency, currents quantized; the noise repeats
    with the seed."""
    from pydrake.common import RandomGenerator

    s, scene, robot, _ = friction_diagram()
    runs = []
    for seed in (0, 0, 1):
        s2 = copy.deepcopy(s)
        builder = DiagramBuilder()
        scene = add_scene(builder, s2.cell(), joint_damping=joint_damping(s2.sensing_parameters))
        model = make_plant_model(s2.cell())
        robot = add_robot_sensing(builder, scene, s2.sensing_slice(), model)
        from pydrake.systems.primitives import ConstantVectorSource

        tau = builder.AddSystem(ConstantVectorSource(np.array([0.0, 20.0, 10.0, 1.0, 0.0, 0.0])))
        builder.Connect(tau.get_output_port(), scene.plant.get_actuation_input_port(scene.ur5))
        period = s2.control_period_s
        true = LogVectorOutput(
            scene.plant.get_state_output_port(scene.ur5), builder, s2.simulation.time_step
        )
        meas = LogVectorOutput(robot.measured_state, builder, period)
        torque = LogVectorOutput(robot.measured_torque, builder, period)
        diagram = builder.Build()
        sim = Simulator(diagram)
        ctx = sim.get_mutable_context()
        diagram.SetRandomContext(ctx, RandomGenerator(seed))
        scene.plant.SetPositions(
            scene.plant.GetMyMutableContextFromRoot(ctx), scene.ur5, s2.robot.q0
        )
        robot.set_initial_measurements(diagram, ctx, np.r_[s2.robot.q0, np.zeros(6)], np.zeros(6))
        sim.AdvanceTo(0.05)
        runs.append([log.FindLog(ctx).data().T for log in (true, meas, torque)])
    x, m, tq = runs[0]
    res = s.sensing_parameters.encoder_resolution_rad
    np.testing.assert_allclose(m[:, :6] / res, np.round(m[:, :6] / res), atol=1e-6)
    # One period late: the measurement at t_k is the sample the delay took at t_{k-1}, i.e.
    # the plant's state at the start of that step (logged at t_{k-1} - dt).
    steps = round(s.control_period_s / s.simulation.time_step)
    k = np.arange(2, len(m))
    np.testing.assert_allclose(m[k, :6], x[steps * k - steps - 1, :6], atol=res)
    kt = np.asarray(s.sensing_parameters.torque_constant)
    current = tq[2:] / kt
    step = s.sensing_parameters.current_resolution_A
    np.testing.assert_allclose(current / step, np.round(current / step), atol=1e-6)
    np.testing.assert_array_equal(runs[0][1], runs[1][1])  # seeded
    assert np.abs(runs[0][1] - runs[2][1]).max() > 0  # another seed differs


def test_observer_model_is_not_the_simulated_robot():
    s = default_scenario()
    s.sensing.friction_compensation = "nominal"
    exact, obs = (
        make_plant_model(s.cell()),
        observer_model(s.identification_slice(), s.sensing_parameters),
    )
    masses = [
        (exact.GetBodyByName(b).default_mass(), obs.GetBodyByName(b).default_mass())
        for b in ("upper_arm_link", "forearm_link", "wrist_1_link")
    ]
    errors = [abs(o / e - 1.0) for e, o in masses]
    assert all(0 < err <= 0.03 for err in errors), errors
    s.sensing.profile = "ideal"
    ideal = observer_model(s.identification_slice(), s.sensing_parameters)
    assert ideal.GetBodyByName("forearm_link").default_mass() == masses[1][0]


@pytest.mark.parametrize("task", ["drawing", "cleaning"])
def test_the_corrected_observer_model_holds_the_scenarios_tool(task):
    """With identified link corrections the observer's model still carries the task's tool
    (the press test reads its tip: with the pen's on the sponge it was 40 mm off)."""
    from fmil_drake.io.scenario import load_scenario

    s = default_scenario() if task == "drawing" else load_scenario("cleaning")
    links = {"forearm_link": [0.1, 0.0, 0.0, 0.01]}
    exact = make_plant_model(s.cell())
    from fmil_drake.world.identification import _corrected_observer_model

    obs = _corrected_observer_model(s.identification_slice(), s.sensing_parameters, links)
    assert obs.GetBodyByName("forearm_link").default_mass() == pytest.approx(
        observer_model(s.identification_slice(), s.sensing_parameters, corrected=False)
        .GetBodyByName("forearm_link")
        .default_mass()
        + 0.1
    )
    ce, co = exact.CreateDefaultContext(), obs.CreateDefaultContext()
    tip = [
        m.CalcRelativeTransform(c, m.world_frame(), m.GetFrameByName("tool_tip")).translation()
        for m, c in ((exact, ce), (obs, co))
    ]
    np.testing.assert_allclose(tip[0], tip[1], atol=1e-12)


def test_latency_shrinks_the_gains():
    M = [0.4, 1.0, 0.5, 0.02, 0.005, 1e-4]
    from fmil_drake.systems.rbfnn_controller import RBFNNConfig

    g0, g1 = (resolve_gains(RBFNNConfig(), M, 0.002, d) for d in (0, 1))
    assert latency_gain_factor(0) == 1.0 and latency_gain_factor(1) == pytest.approx(1 / 3)
    np.testing.assert_allclose(np.asarray(g1.p2) / g0.p2, 1 / 3)
    np.testing.assert_allclose(np.asarray(g1.p1) / g0.p1, 1 / 3)


def test_kalman_lag_model_undoes_the_observers_lag():
    """With the observer's first-order lag (1/k = 6.7 ms) in its model, the filter's output
    leads its input (the observer's estimate), taking part of that lag back; without, it adds
    its own lag on top (2 Hz, the e-series period and noise)."""
    from dataclasses import replace

    from fmil_drake.systems.force_kalman_filter import KalmanConfig, filter_lag_s

    cfg = KalmanConfig(measurement_std_N=0.26)
    lagged = replace(cfg, observer_lag_rate=150.0)
    plain, lead = filter_lag_s(0.002, cfg, 2.0), filter_lag_s(0.002, lagged, 2.0)
    print(
        f"filter delay at 2 Hz: {plain * 1e3:.1f} ms without the lag model, "
        f"{lead * 1e3:.1f} ms with it"
    )
    assert plain > 2e-3 and lead < -1e-3, (plain, lead)


@pytest.fixture(scope="module")
def identified():
    s = default_scenario()
    return s, identified_model(s.identification_slice())


def test_identification_recovers_the_friction(identified):
    s, data = identified
    fit = FrictionModel.from_dict(data["friction"])
    true = simulated_friction(
        s.sensing_parameters, start_mass_diagonal(make_plant_model(s.cell()), s.robot.q0), 1e-3
    )
    # From the default excitation's data alone: the Coulomb level (a + b) of the three big
    # joints within 5 %; the friction curve over the speeds the excitation covered within 10 %
    # of the Coulomb level on every joint (measured: 1-6 %); the viscous coefficient within
    # 15 % on the shoulder and the elbow and 30 % on the base joint (measured 24 %: its data
    # pass the Stribeck speed least, so its viscous and Stribeck parts trade off).
    np.testing.assert_allclose((fit.a + fit.b)[:3], (true.a + true.b)[:3], rtol=0.05)
    covered = np.asarray(data["covered_speed_rad_s"])
    v = np.linspace(-1.0, 1.0, 401)[:, None] * covered
    assert np.all(np.abs(fit.torque(v) - true.torque(v)).max(axis=0) <= 0.1 * (true.a + true.b))
    np.testing.assert_allclose(fit.viscous[1:3], true.viscous[1:3], rtol=0.15)
    assert fit.viscous[0] == pytest.approx(true.viscous[0], rel=0.3)
    assert max(data["rms_residual_Nm"]) < 0.25
    assert min(data["rms_before_Nm"][:3]) > 3.0


def test_identification_recovers_a_friction_no_catalogue_holds():
    """The plant's friction is not the catalogue's (viscous 1.4x, Coulomb 1.3x, a Stribeck
    speed of 0.3 rad/s with ratio 0.6): the fit, from the excitation's data alone, recovers
    the viscous and Coulomb levels, the Stribeck speed and the friction at the zone's edge
    within 20 % on the four joints whose zones the excitation passes, and the friction curve
    within 10 % of the Coulomb level on every joint over the speeds it covered.  It would
    catch a fit that reads the catalogue's zone or Coulomb level (the former fit: viscous
    2.7x on the base joint), a Stribeck speed picked from a list, or an excitation too slow
    to pass the Stribeck speed (with the default one the fit is right over the speeds it
    covers, and says how far that is).  The fit reads nothing of the plant's friction: given the
    catalogue's scenario with the same data, it gives the same model."""
    from fmil_drake.world.identification import fit, record_excitation

    s = default_scenario()
    base = s.sensing_parameters
    s.sensing.viscous_friction = [1.4 * x for x in base.viscous_friction]
    s.sensing.coulomb_friction = [1.3 * x for x in base.coulomb_friction]
    s.sensing.stribeck_velocity_rad_s = 0.3
    s.sensing.stribeck_ratio = 0.6
    s.identification.duration_s = 8.0
    # Twice the default frequencies: the big joints then pass 0.35 rad/s, beyond this
    # plant's Stribeck speed (a speed the data never covers cannot be fitted).
    s.identification.frequencies_hz = [0.22, 0.46, 0.82]
    t, data, obs = record_excitation(s.identification_slice(), s.identification)
    result = fit(s.identification_slice(), s.identification, t, data, obs)
    f = result.friction
    true = simulated_friction(
        s.sensing_parameters,
        start_mass_diagonal(make_plant_model(s.cell()), s.robot.q0),
        s.simulation.time_step,
    )
    edge = lambda m: m.a + m.b * m.va / m.vb  # noqa: E731
    print(
        "viscous",
        f.viscous / true.viscous,
        "coulomb",
        (f.a + f.b) / (true.a + true.b),
        "stribeck",
        f.vb / true.vb,
    )
    big = slice(0, 4)
    np.testing.assert_allclose(f.viscous[big], true.viscous[big], rtol=0.2)
    np.testing.assert_allclose((f.a + f.b)[big], (true.a + true.b)[big], rtol=0.2)
    np.testing.assert_allclose(f.vb[big], true.vb[big], rtol=0.2)
    np.testing.assert_allclose(edge(f)[big], edge(true)[big], rtol=0.2)
    v = np.linspace(-1.0, 1.0, 401)[:, None] * result.covered_speed
    assert np.all(np.abs(f.torque(v) - true.torque(v)).max(axis=0) <= 0.1 * (true.a + true.b)), (
        f,
        true,
    )
    catalogue = default_scenario()
    catalogue.identification.duration_s = 8.0
    catalogue.identification.frequencies_hz = [0.22, 0.46, 0.82]
    same = fit(catalogue.identification_slice(), catalogue.identification, t, data, obs).friction
    for k in ("viscous", "a", "b", "va", "vb"):
        np.testing.assert_array_equal(getattr(same, k), getattr(f, k))


def test_press_test_skips_the_first_samples_and_refuses_a_fit_that_is_no_contact():
    """On a table (tests/scenarios/table_ball.yaml under e-series) the press's first measured
    samples precede the sensor model's first sample (the tip read 55 mm into the table) and
    the observer starts with a transient of up to 42 N: fitted, they gave a stiffness of
    -132 N/m, which the force layer's feed-forward turned into a pen held 76 mm above the
    table (contact 1.9 %).  ``identification.press_settle_s`` leaves them out; a fit that still
    does not grow with the depth is refused, naming the press test.  (Here without identified
    corrections, so the stiffness itself is not the simulator's: the default board's test
    below holds that.)"""
    from dataclasses import replace
    from pathlib import Path

    from fmil_drake.io.scenario import load_scenario
    from fmil_drake.world.identification import press_stiffness

    s = load_scenario(Path(__file__).parent / "scenarios" / "table_ball.yaml")
    s.sensing.profile = "e-series"
    s.control.period_s = None
    # The shallow press the transient broke (1.5 mm; the derived depth has enough deep bins
    # that the first samples no longer turn the fit's sign).
    shallow = replace(s.identification, press_depth_m=0.0015)
    press = press_stiffness(s.identification_slice(), shallow, None, None)
    assert press["stiffness_N_per_m"] > 5e3, press
    assert abs(press["surface_offset_m"]) < 3e-4, press
    with pytest.raises(RuntimeError, match="press test's fit"):
        press_stiffness(s.identification_slice(), replace(shallow, press_settle_s=0.0), None, None)
    derived = press_stiffness(s.identification_slice(), s.identification, None, None)
    assert derived["stiffness_N_per_m"] > 5e3 and derived["max_force_N"] > 10.0, derived


def test_press_test_measures_the_contact_stiffness(identified):
    """``fmil-drake identify``'s press test (the pen pressed on the board by the joint servo,
    the observer's force estimate against the measured tip depth) measures the contact
    stiffness within 15 % of the simulator's (4.8e4 N/m; the prior guess is 2e4) and the
    surface within 0.1 mm of where it is; the force layer then uses it."""
    from pydrake.systems.framework import DiagramBuilder

    from fmil_drake.diagrams.plan import assumed_contact_stiffness as layer_stiffness
    from fmil_drake.world.scene import true_contact_stiffness

    s, data = identified
    press = data["contact"]
    builder = DiagramBuilder()
    true = true_contact_stiffness(add_scene(builder, s.cell()))
    print(
        f"press test: k = {press['stiffness_N_per_m']:.4g} N/m (simulator {true:.4g}), "
        f"surface {press['surface_offset_m'] * 1e3:+.3f} mm, fit RMS {press['rms_N']:.2f} N, "
        f"up to {press['max_force_N']:.1f} N"
    )
    assert press["stiffness_N_per_m"] == pytest.approx(true, rel=0.15)
    assert abs(press["surface_offset_m"]) < 1e-4
    assert layer_stiffness(s, s.force_layer) == press["stiffness_N_per_m"]
    s = copy.deepcopy(s)
    s.force_layer.identified_stiffness = False
    assert layer_stiffness(s, s.force_layer) is None


def record(profile, duration=8.0, **sensing):
    from fmil_drake.diagrams.demonstration import record_demonstration
    from fmil_drake.run.evaluation import observer_force_rmse

    s = default_scenario()
    s.sensing.profile = profile
    s.demonstration.duration_s = duration
    for k, v in sensing.items():
        setattr(s.sensing, k, v)
    d, _ = record_demonstration(s, 0)
    return observer_force_rmse([d])


def test_e_series_observer_within_half_a_newton():
    assert record("e-series") <= 0.5


def test_cb3_friction_compensation_is_what_brings_it_under_1_N():
    """Under CB3 sensing the identified friction model keeps the sensorless estimate within
    1 N; without compensation friction reads as several N of contact force."""
    with_it = record("cb3")
    without = record("cb3", friction_compensation="none")
    print(f"cb3 observer RMSE: identified {with_it:.2f} N, none {without:.2f} N")
    assert with_it <= 1.0 and without > 3.0


@pytest.mark.parametrize("profile", ["e-series", "cb3"])
def test_the_loop_reads_the_state_of_two_periods_ago(profile):
    """What the latency compensation predicts over (:func:`measurement_age_s`): the state a
    controller update at t_k reads through the sensor model is the one the simulator shows
    at t_k - 2 T + dt (dt: the physics step; the simulator shows the torque applied at a
    step from the next step on), so the loop's round trip is 2 periods: the predictor spans
    ``(loop_delay_cycles + 1) T`` (measured in closed loop too: over T + dt the compensated
    full gains went unstable, over 2 T they do not)."""
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.framework import DiagramBuilder, LeafSystem

    from fmil_drake.diagrams.demonstration import start_at_rest
    from fmil_drake.world.scene import add_scene
    from fmil_drake.world.sensing import (
        add_robot_sensing,
        holding_torque,
        joint_damping,
        measurement_age_s,
    )

    s = default_scenario()
    s.sensing.profile = profile
    s.obstacles = []
    s.sensing.current_noise_A = s.sensing.velocity_noise_rad_s = 0.0
    p, T, dt = s.sensing_parameters, s.control_period_s, s.simulation.time_step
    assert measurement_age_s(p, T) == pytest.approx(2 * T)
    builder = DiagramBuilder()
    scene = add_scene(builder, s.cell(), joint_damping=joint_damping(p))
    model = make_plant_model(s.cell())
    q0 = np.asarray(s.robot.q0)
    tau0 = holding_torque(model, q0)

    class Push(LeafSystem):  # holds the arm, then pushes the base joint from t_10
        def __init__(self):
            super().__init__()
            self.x = self.DeclareVectorInputPort("x", 12)
            self.tau = self.DeclareDiscreteState(tau0)
            self.DeclareStateOutputPort("tau", self.tau)
            self.DeclarePeriodicDiscreteUpdateEvent(T, 0.0, self.update)
            self.read = {}

        def update(self, context, xd):
            k = round(context.get_time() / T)
            self.read[k] = self.x.Eval(context)[6]
            xd.set_value(self.tau, tau0 + (10.0 if k >= 10 else 0.0) * np.eye(6)[0])

    push = builder.AddSystem(Push())
    robot = add_robot_sensing(builder, scene, s.sensing_slice(), model)
    builder.Connect(robot.measured_state, push.get_input_port(0))
    builder.Connect(push.get_output_port(0), scene.plant.get_actuation_input_port(scene.ur5))
    diagram = builder.Build()
    sim = Simulator(diagram)
    root = sim.get_mutable_context()
    start_at_rest(diagram, root, scene, q0, robot, model, 0)
    sim.Initialize()
    plant_ctx = scene.plant.GetMyContextFromRoot(root)
    shown = []
    for i in range(round(18 * T / dt) + 1):
        sim.AdvanceTo(i * dt)
        shown.append(scene.plant.GetVelocities(plant_ctx, scene.ur5)[0])
    shown = np.asarray(shown)
    lag = round((2 * T - dt) / dt)
    for k in range(13, 17):  # while the push is visible
        assert push.read[k] == pytest.approx(shown[round(k * T / dt) - lag], abs=1e-12), k
        assert abs(push.read[k] - shown[round(k * T / dt) - lag + 1]) > 1e-6, k
