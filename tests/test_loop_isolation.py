"""Nothing in the control loop reads what a real robot could not know.

The reproduction is the station (plant, friction, sensor model, observer, Kalman filter as
one Diagram: fmil_drake.world.station) and the loop around it.  Two walks over the built
diagram's connections:

* outside the station: everything upstream of the station's ``ur5.actuation`` input (the
  controller, the force layer, what feeds them) stops at the station's outputs, and none of
  those is a ``truth.`` port; the actuation comes from the controller only; every consumer
  of a ``truth.`` port is a logger or the task's contact probe (evaluation);
* inside the station: every measured port (``ur5.*``, ``tool.*``) traced upstream reaches no
  ground-truth port of the plant (its contact results, generalized contact forces, reaction
  forces) and the plant only behind the sensor model's latency.
"""

import pytest
from pydrake.systems.framework import OutputPortIndex
from pydrake.systems.primitives import Multiplexer, VectorLogSink

from fmil_drake.diagrams.reproduction import build_reproduction_diagram
from fmil_drake.learning import ForceMotionSkill
from fmil_drake.world.station import MEASURED_PORTS, TRUTH


def _ground_truth_ports(plant):
    ports = [plant.get_contact_results_output_port(), plant.get_reaction_forces_output_port()]
    for i in range(plant.num_model_instances()):
        from pydrake.multibody.tree import ModelInstanceIndex

        mi = ModelInstanceIndex(i)
        if plant.num_velocities(mi) > 0:
            ports.append(plant.get_generalized_contact_forces_output_port(mi))
    return {(p.get_system().get_name(), int(p.get_index())) for p in ports}


def _edges(diagram) -> dict:
    """(input system, input index) -> (output system, output index), by name."""
    return {
        (i[0].get_name(), int(i[1])): (o[0].get_name(), int(o[1]))
        for i, o in diagram.connection_map().items()
    }


def _upstream(edges: dict, start: set, stop: set) -> set:
    """Every output port ``(system, index)`` reachable upstream of the inputs of the systems
    in ``start``; the walk does not go through the systems in ``stop``."""
    reached, todo = set(), list(start)
    seen = set(start)
    while todo:
        name = todo.pop()
        for (sys_in, _), src in edges.items():
            if sys_in != name or src in reached:
                continue
            reached.add(src)
            if src[0] not in stop and src[0] not in seen:
                seen.add(src[0])
                todo.append(src[0])
    return reached


@pytest.fixture(scope="module")
def diagram():
    from fmil_drake.io.scenario import default_scenario, scenario_from_dict
    from fmil_drake.run.preflight import teacher_plans

    s = default_scenario()
    s.demonstration.duration_s = 4.0
    s.obstacles = []
    # A person's push on the forearm: the world's, not the loop's (it must enter the plant);
    # with an event the skill runs online (its generator, joint solver and phase coupling in
    # the loop, all reading measured ports).
    s.events = scenario_from_dict(
        {
            "events": [
                {
                    "at_s": 1.0,
                    "push": {"link": "forearm_link", "force_N": [0, 0, -20], "duration_s": 0.3},
                }
            ]
        }
    ).events
    plans = teacher_plans(s)[:2]
    skill = ForceMotionSkill.learn([(p.t, p.position, p.force) for p in plans], s.skill)
    return build_reproduction_diagram(s, skill)


def test_no_truth_port_feeds_the_loop(diagram):
    """Would catch: the force layer or the controller wired to ``truth.state`` or
    ``truth.contact_forces`` (the simulator's exact state or contact force), directly or
    through any system in between, or a second source of the robot's torque command."""
    d, station = diagram.diagram, diagram.station
    name = station.get_name()
    edges = _edges(d)
    actuation = int(station.actuation_input.get_index())
    assert [src[0] for (s, k), src in edges.items() if (s, k) == (name, actuation)] == [
        diagram.controller.get_name()
    ]
    # The loop: what drives the station's actuation input, back to the station's outputs.
    reached = _upstream(edges, {diagram.controller.get_name()}, stop={name})
    used = {station.get_output_port(k).get_name() for s, k in reached if s == name}
    assert used >= {"ur5.state_measured", "tool.force_filtered"}, used
    assert not {p for p in used if p.startswith(TRUTH)}, used
    assert used <= set(MEASURED_PORTS), used
    loop = {s for s, _ in reached} - {name}
    skill = (
        {"skill_generator", "joint_trajectory"}
        if diagram.online is None
        else {"online_skill_generator", "online_joint_reference", "phase_coupling"}
    )
    assert {diagram.layer.get_name()} | skill <= loop, loop
    # Every consumer of a truth port is evaluation: a logger (or a multiplexer feeding only
    # loggers, signal_logs) or the task's contact probe.
    by_name = {s.get_name(): s for s in d.GetSystems()}

    def evaluation_only(system: str) -> bool:
        if isinstance(by_name[system], VectorLogSink) or system == "contact_probe":
            return True
        fed = [sys_in for (sys_in, _), (src, _) in edges.items() if src == system]
        return (
            isinstance(by_name[system], Multiplexer)
            and bool(fed)
            and all(evaluation_only(f) for f in fed)
        )

    for (sys_in, _), (src, k) in edges.items():
        if src == name and station.get_output_port(k).get_name().startswith(TRUTH):
            assert sys_in not in loop, sys_in
            assert evaluation_only(sys_in), sys_in


def test_the_station_exports_ground_truth_only_under_truth(diagram):
    """Would catch: a measured port (what the loop may read) fed, inside the station, from
    the plant's contact results or contact forces, or the plant's exact state exported
    under a name without ``truth.`` (under the default e-series profile)."""
    station = diagram.station
    plant = station.plant
    truth = _ground_truth_ports(plant)
    edges = _edges(station)
    for k in range(station.num_output_ports()):
        port_name = station.get_output_port(k).get_name()
        system, index = station.get_output_port_locator(OutputPortIndex(k))
        source = (system.get_name(), int(index))
        if port_name.startswith(TRUTH):
            continue
        assert port_name in MEASURED_PORTS, port_name
        assert source[0] != plant.get_name(), (port_name, source)
        reached = _upstream(edges, {source[0]}, stop={plant.get_name()}) | {source}
        assert not (reached & truth), (port_name, reached & truth)


def test_the_walk_would_see_a_truth_port(diagram):
    """The walks are not vacuous: the generalized contact forces reach a logger (outside)
    and a truth port (inside), found by the same edge maps."""
    d, station = diagram.diagram, diagram.station
    consumers = [
        i[0].get_name()
        for i, o in d.connection_map().items()
        if o[0] is station and station.get_output_port(o[1]).get_name() == "truth.contact_forces"
    ]
    assert consumers == ["log_every_1ms_signals"]  # the plant step's logger (signal_logs)
    k = int(station.GetOutputPort("truth.contact_forces").get_index())
    system, index = station.get_output_port_locator(OutputPortIndex(k))
    assert (system.get_name(), int(index)) in _ground_truth_ports(station.plant)


def test_the_loop_measures_through_the_sensor_model(diagram):
    """Under a real sensing profile (the default: e-series) the observer reads the state and
    the torque only through the sensor model (current-based torque, encoders, noise,
    latency): no edge runs from the plant's state or actuation outputs into it, and the
    sensor model's latency system sits on every path from the plant."""
    station = diagram.station
    plant = station.plant
    edges = _edges(station)
    sensor = {
        s.get_name() for s in station.GetSystems() if s.get_name().startswith("sensor_model")
    }
    assert "sensor_model_latency" in sensor
    observer = diagram.observer.get_name()
    for (sys_in, k), src in edges.items():
        if sys_in == observer:
            assert src[0] != plant.get_name(), (sys_in, k, src)
    # Walking upstream from the observer's inputs, the plant is reached only behind the delay.
    reached = {
        s for s, _ in _upstream(edges, {observer}, stop={"sensor_model_latency", plant.get_name()})
    }
    assert "sensor_model_latency" in reached and plant.get_name() not in reached, reached
    # The measured state the loop reads is the one the observer reads.
    k = int(station.GetOutputPort("ur5.state_measured").get_index())
    system, index = station.get_output_port_locator(OutputPortIndex(k))
    state_in = int(diagram.observer.state_input.get_index())
    assert edges[(observer, state_in)] == (system.get_name(), int(index))
    # The friction acts on the plant (its applied generalized force), from the primitives.
    applied = int(plant.get_applied_generalized_force_input_port().get_index())
    assert edges[(plant.get_name(), applied)][0] == "joint_friction"


def test_a_push_reaches_the_robot_through_the_plant_only(diagram):
    """The scripted push feeds the station's world input and nothing else (would catch a
    push wired to the observer, the layer or the controller, which no real robot is told)."""
    edges = _edges(diagram.diagram)
    consumers = [dst for dst, src in edges.items() if src[0] == "pushes"]
    station = diagram.station
    assert consumers == [("station", int(station.applied_spatial_force_input.get_index()))]
