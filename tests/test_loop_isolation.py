"""Nothing in the control loop reads what a real robot could not know.

Walks the built reproduction diagram's connections: every input of the loop's systems
(observer, Kalman filter, force layer, controller) and the plant's actuation input is traced
upstream; no path may reach a ground-truth port (the plant's contact results, its generalized
contact forces, its reaction forces).  And every consumer of a ground-truth port is a logger.
"""
import pytest
from pydrake.systems.primitives import VectorLogSink

from fmil_drake.diagrams.reproduction import build_reproduction_diagram
from fmil_drake.learning import ForceMotionSkill


def _ground_truth_ports(plant):
    ports = [plant.get_contact_results_output_port(), plant.get_reaction_forces_output_port()]
    for i in range(plant.num_model_instances()):
        from pydrake.multibody.tree import ModelInstanceIndex
        mi = ModelInstanceIndex(i)
        if plant.num_velocities(mi) > 0:
            ports.append(plant.get_generalized_contact_forces_output_port(mi))
    return {(p.get_system().get_name(), int(p.get_index())) for p in ports}


@pytest.fixture(scope="module")
def diagram():
    from fmil_drake.io.scenario import default_scenario
    from fmil_drake.run.preflight import teacher_plans
    s = default_scenario()
    s.demonstration.duration_s = 4.0
    s.obstacles = []
    plans = teacher_plans(s)[:2]
    skill = ForceMotionSkill.learn([(p.t, p.position, p.force) for p in plans], s.skill)
    return build_reproduction_diagram(s, skill)


def test_no_ground_truth_port_feeds_the_loop(diagram):
    d = diagram.diagram
    plant = diagram.scene.plant
    truth = _ground_truth_ports(plant)
    # (input system, input index) -> (output system, output index)
    edges = {(i[0].get_name(), int(i[1])): (o[0].get_name(), int(o[1]))
             for i, o in d.connection_map().items()}
    by_name = {s.get_name(): s for s in d.GetSystems()}

    def upstream(system_name: str, seen: set) -> set:
        """Output ports reachable upstream of every input of ``system_name`` (the plant's
        outputs are where the walk stops: they are what the robot measures)."""
        reached = set()
        for (sys_in, _), src in edges.items():
            if sys_in != system_name or src in seen:
                continue
            seen.add(src)
            reached.add(src)
            if src[0] != plant.get_name():
                reached |= upstream(src[0], seen)
        return reached

    loop = [diagram.observer, diagram.kalman, diagram.layer, diagram.controller]
    for system in loop:
        reached = upstream(system.get_name(), set())
        assert reached, system.get_name()
        assert not (reached & truth), (system.get_name(), reached & truth)
    # The plant's actuation: only from the controller (and nothing of the truth behind it).
    act = [src for (s, k), src in edges.items() if s == plant.get_name()
           and k == int(plant.get_actuation_input_port(diagram.scene.ur5).get_index())]
    assert [a[0] for a in act] == [diagram.controller.get_name()]
    # Every consumer of a ground-truth port is a logger.
    for (sys_in, _), src in edges.items():
        if src in truth:
            assert isinstance(by_name[sys_in], VectorLogSink), sys_in


def test_the_walk_would_see_a_truth_port(diagram):
    """The walk is not vacuous: the generalized contact forces do reach a system (the logger),
    found by the same edge map."""
    d = diagram.diagram
    plant = diagram.scene.plant
    truth = _ground_truth_ports(plant)
    consumers = [i[0].get_name() for i, o in d.connection_map().items()
                 if (o[0].get_name(), int(o[1])) in truth]
    assert consumers == ["log_contact_forces"]


def test_the_loop_measures_through_the_sensor_model(diagram):
    """Under a real sensing profile (the default: e-series) the observer and the controller
    read the state and the torque only through the sensor model (current-based torque,
    encoders, noise, latency): no edge runs from the plant's state or actuation outputs into
    the loop, and the sensor model's latency system sits on every path from the plant."""
    d = diagram.diagram
    plant = diagram.scene.plant
    edges = {(i[0].get_name(), int(i[1])): (o[0].get_name(), int(o[1]))
             for i, o in d.connection_map().items()}
    sensor = {name for name in (s.get_name() for s in d.GetSystems())
              if name.startswith("sensor_model")}
    assert "sensor_model_latency" in sensor
    for system in (diagram.observer, diagram.controller):
        for (sys_in, k), src in edges.items():
            if sys_in == system.get_name():
                assert src[0] != plant.get_name(), (sys_in, k, src)
    # Walking upstream from the observer's inputs, the plant is reached only behind the delay.
    def sources(name, seen):
        out = set()
        for (sys_in, _), src in edges.items():
            if sys_in == name and src[0] not in seen:
                seen.add(src[0])
                out.add(src[0])
                if src[0] != "sensor_model_latency" and src[0] != plant.get_name():
                    out |= sources(src[0], seen)
        return out
    reached = sources(diagram.observer.get_name(), set())
    assert "sensor_model_latency" in reached
    # The friction acts on the plant (its applied generalized force), from the primitives.
    applied = int(plant.get_applied_generalized_force_input_port().get_index())
    assert edges[(plant.get_name(), applied)][0] == "joint_friction"
