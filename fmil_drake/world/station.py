"""The UR5 station: the simulated robot as a controller meets a real one, as one Diagram.

:class:`Station` (after ``MakeHardwareStation`` in RussTedrake/manipulation) holds the
scene's plant (UR5, tool, surface, obstacles, the task's fixture:
:func:`~fmil_drake.world.scene.add_scene`), the joint friction and the sensor model of the
sensing profile (:func:`~fmil_drake.world.sensing.add_robot_sensing`; the scenario's
``sensor_noise`` on the measured state after it), the momentum observer and the Kalman
filter on its tip force.  The
rest of a diagram sees it through named ports only:

* input ``ur5.actuation`` (n, N m): the motor torque command; input
  ``world.applied_spatial_force`` (optional): forces the world applies to the bodies (a
  person's push), which reach the loop only through the plant;
* what a real robot measures or estimates (the control loop reads only these):
  ``ur5.state_measured`` ([q; v], 2n), ``ur5.torque_measured`` (n, from the currents),
  ``ur5.external_torque_estimated`` (n, the observer's residual), ``tool.force_estimated``
  (3, world frame, the observer's tip force) and ``tool.force_filtered`` (3, the filter's);
* ground truth, for evaluation (loggers, the contact probes, a visualizer), the simulated
  human teacher and the identification's joint servo (a drive's own encoder loop), all
  under ``truth.``: ``truth.state`` ([q; v]), ``truth.torque_applied`` (the plant's net
  actuation), ``truth.contact_forces`` (generalized, n), ``truth.contact_results`` and
  ``truth.query_object``.

Everything here is Drake C++ except the observer (one Python update per control period), so
the extra Diagram level costs no Python per step.  The options that differ between callers
(which world, which observer model and friction compensation, the filter's settings) are
:class:`StationOptions`; :func:`fmil_drake.diagrams.station.make_station` fills the scenario's
defaults (the identified observer model and friction) and adds the station to a builder.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.systems.framework import Diagram, DiagramBuilder

#: The exported ports a real robot's controller may read (and the actuation it drives).
MEASURED_PORTS = (
    "ur5.state_measured",
    "ur5.torque_measured",
    "ur5.external_torque_estimated",
    "tool.force_estimated",
    "tool.force_filtered",
)
#: The prefix of every ground-truth port.
TRUTH = "truth."

#: An option :func:`fmil_drake.diagrams.station.make_station` fills from the scenario.
FROM_SCENARIO = "from scenario"


def unresolved(value) -> bool:
    """Whether an option is still :data:`FROM_SCENARIO`."""
    return isinstance(value, str) and value == FROM_SCENARIO


@dataclass
class StationOptions:
    """What differs between the station's users.  ``None`` and :data:`FROM_SCENARIO` say
    where a default comes from."""

    #: The simulated world's :class:`~fmil_drake.io.scenario.Cell` (surface, obstacles,
    #: fixture) when it differs from the station's (the teaching world, the real board, the
    #: board moved away); None: the station's.
    world: object = None
    #: The exact robot model (sizes the friction's linear zone); None: built here.
    model: object = None
    #: The observer's robot model; :data:`FROM_SCENARIO`: the sensing profile's (its mass
    #: errors, the identified corrections).
    observer_model: object = FROM_SCENARIO
    #: The friction model the observer compensates (a ``FrictionModel``), None for none;
    #: :data:`FROM_SCENARIO`: the sensing profile's (identified, nominal or none).
    observer_friction: object = FROM_SCENARIO
    #: The Kalman filter's settings; None: ``kalman_config`` derived at ``kalman_pose``.
    kalman: object = None
    #: The joint configuration the filter's noise model is derived at; None: ``robot.q0``
    #: (the reference posture where it is null).
    kalman_pose: object = None
    #: Zero the filtered force over its first ``kalman_tare_s`` seconds (0: never).
    kalman_tare_s: float = 0.0


class Station(Diagram):
    """The plant, friction, sensor model, observer and Kalman filter as one Diagram (named
    ``station``; ports in the module's docstring).  ``options`` must name the observer's
    model and friction (``make_station`` resolves :data:`FROM_SCENARIO`).

    Handles: ``scene`` (:class:`~fmil_drake.world.scene.SceneHandles`; its plant lives in
    this Diagram), ``model``, ``observer_model``, ``observer``, ``kalman``,
    ``kalman_config``, ``sensing`` (:class:`~fmil_drake.world.sensing.RobotSensing`).

    ``cell`` and ``sensing``: the scenario's :class:`~fmil_drake.io.scenario.Cell` (the robot
    and its model; the simulated world unless ``options.world``) and
    :class:`~fmil_drake.io.scenario.Sensing`."""

    def __init__(self, cell, sensing, options: StationOptions):
        super().__init__()
        from ..systems.force_kalman_filter import ForceKalmanFilter
        from ..systems.momentum_observer import MomentumObserver
        from .scene import add_scene, make_plant_model
        from .sensing import add_robot_sensing, joint_damping, kalman_config

        if unresolved(options.observer_model) or unresolved(options.observer_friction):
            raise ValueError(
                "Station: resolve the observer's model and friction first "
                "(fmil_drake.diagrams.station.make_station)"
            )
        self.options = options
        builder = DiagramBuilder()
        p = sensing.parameters
        period = sensing.control_period_s
        world = cell if options.world is None else options.world
        #: The simulated world's cell (the real board, the fixture).
        self.world = world
        self.scene = scene = add_scene(builder, world, joint_damping=joint_damping(p))
        plant = scene.plant
        self.model = model = make_plant_model(cell) if options.model is None else options.model
        self.sensing = robot = add_robot_sensing(builder, scene, sensing, model)
        measured_state = self._add_sensor_noise(builder, sensing, robot.measured_state)
        self.observer_model = obs = options.observer_model
        self.observer = builder.AddNamedSystem(
            "momentum_observer",
            MomentumObserver(
                obs,
                obs.GetFrameByName("tool_tip"),
                sensing.observer,
                period,
                friction=options.observer_friction,
            ),
        )
        builder.Connect(measured_state, self.observer.state_input)
        builder.Connect(robot.measured_torque, self.observer.applied_torque_input)
        pose = (
            (cell.robot.q0 if cell.robot.q0 is not None else sensing.reference_posture)
            if options.kalman_pose is None
            else options.kalman_pose
        )
        self.kalman_config = (
            kalman_config(sensing, obs, np.asarray(pose, float))
            if options.kalman is None
            else options.kalman
        )
        self.kalman = builder.AddNamedSystem(
            "force_kalman_filter",
            ForceKalmanFilter(self.kalman_config, period, tare_s=options.kalman_tare_s),
        )
        builder.Connect(self.observer.tip_force_output, self.kalman.measurement_input)

        ur5 = scene.ur5
        builder.ExportInput(plant.get_actuation_input_port(ur5), "ur5.actuation")
        # What the world does to the robot (a person's push): into the plant only.
        builder.ExportInput(
            plant.get_applied_spatial_force_input_port(), "world.applied_spatial_force"
        )
        for port, name in (
            (measured_state, "ur5.state_measured"),
            (robot.measured_torque, "ur5.torque_measured"),
            (self.observer.external_torque_output, "ur5.external_torque_estimated"),
            (self.observer.tip_force_output, "tool.force_estimated"),
            (self.kalman.force_output, "tool.force_filtered"),
            (plant.get_state_output_port(ur5), "truth.state"),
            (plant.get_net_actuation_output_port(ur5), "truth.torque_applied"),
            (plant.get_generalized_contact_forces_output_port(ur5), "truth.contact_forces"),
            (plant.get_contact_results_output_port(), "truth.contact_results"),
            (scene.scene_graph.get_query_output_port(), "truth.query_object"),
        ):
            builder.ExportOutput(port, name)
        builder.BuildInto(self)
        self.set_name("station")

    @staticmethod
    def _add_sensor_noise(builder, sensing, state):
        """``sensing.sensor_noise``: Gaussian noise (sampled at the plant step) on the
        measured q, v, after the sensor model; ``state`` unchanged without it."""
        noise = sensing.sensor_noise
        if not (noise.q_std > 0 or noise.v_std > 0):
            return state
        from pydrake.common import RandomDistribution
        from pydrake.systems.primitives import Adder, Gain, RandomSource

        n = state.size() // 2
        source = builder.AddNamedSystem(
            "sensor_noise",
            RandomSource(RandomDistribution.kGaussian, 2 * n, sensing.time_step),
        )
        scale = builder.AddNamedSystem(
            "noise_scale", Gain(np.concatenate([np.full(n, noise.q_std), np.full(n, noise.v_std)]))
        )
        noisy = builder.AddNamedSystem("measured_state", Adder(2, 2 * n))
        builder.Connect(source.get_output_port(), scale.get_input_port())
        builder.Connect(state, noisy.get_input_port(0))
        builder.Connect(scale.get_output_port(), noisy.get_input_port(1))
        return noisy.get_output_port()

    # --- ports --------------------------------------------------------------------------
    @property
    def actuation_input(self):
        return self.GetInputPort("ur5.actuation")

    @property
    def applied_spatial_force_input(self):
        return self.GetInputPort("world.applied_spatial_force")

    def port(self, name: str):
        """The exported output port ``name`` (e.g. ``"ur5.state_measured"``)."""
        return self.GetOutputPort(name)

    @property
    def plant(self):
        return self.scene.plant
