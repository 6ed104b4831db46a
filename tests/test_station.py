"""The station (fmil_drake.world.station, make_station): one Diagram with named ports, its
options, and the sensor noise wired the same way for every user.  Cheap: stations built
alone, under the nominal friction compensation (no identification run)."""

import numpy as np
import pytest
from pydrake.systems.framework import DiagramBuilder, OutputPortIndex

from fmil_drake.diagrams.station import (
    FROM_SCENARIO,
    MEASURED_PORTS,
    Station,
    StationOptions,
    make_station,
    resolve_options,
)
from fmil_drake.io.scenario import default_scenario

TRUTH_PORTS = {
    "truth.state",
    "truth.torque_applied",
    "truth.contact_forces",
    "truth.contact_results",
    "truth.query_object",
}


def nominal_scenario():
    s = default_scenario()
    s.sensing.friction_compensation = "nominal"
    return s


@pytest.fixture(scope="module")
def built():
    s = nominal_scenario()
    builder = DiagramBuilder()
    station = make_station(s, builder)
    return s, station, builder.Build()


def _source(station, name):
    system, index = station.get_output_port_locator(
        OutputPortIndex(int(station.GetOutputPort(name).get_index()))
    )
    return system.get_name(), int(index)


def test_one_diagram_with_named_ports(built):
    """Would catch: a port renamed or dropped, ground truth exported without the ``truth.``
    prefix, or the chain's systems left in the caller's diagram instead of the station."""
    _, station, diagram = built
    assert station.get_name() == "station"
    assert [station.get_input_port(i).get_name() for i in range(station.num_input_ports())] == [
        "ur5.actuation",
        "world.applied_spatial_force",
    ]
    outputs = {station.get_output_port(i).get_name() for i in range(station.num_output_ports())}
    assert outputs == set(MEASURED_PORTS) | TRUTH_PORTS
    assert [s.get_name() for s in diagram.GetSystems()] == ["station"]
    inside = {s.get_name() for s in station.GetSystems()}
    assert {
        "plant",
        "scene_graph",
        "joint_friction",
        "sensor_model_latency",
        "momentum_observer",
        "force_kalman_filter",
    } <= inside
    # What the robot measures comes from the sensor model, not the plant (e-series).
    assert _source(station, "ur5.state_measured")[0] == "sensor_model_measured"
    assert _source(station, "truth.state")[0] == "plant"
    assert _source(station, "tool.force_filtered")[0] == "force_kalman_filter"


def test_options_reach_the_systems():
    """Would catch: an option ignored (the observer compensating friction it was told not
    to, a given observer model replaced, the world's board not moved), or an unresolved
    option accepted by the world-level station."""
    from fmil_drake.world.scene import make_plant_model

    s = nominal_scenario()
    model = make_plant_model(s.cell())
    world = default_scenario()
    world.board.center = [c - 0.05 * n for c, n in zip(world.board.center, world.board_normal)]
    station = make_station(
        s,
        DiagramBuilder(),
        StationOptions(
            world=world, observer_model=model, observer_friction=None, kalman_tare_s=0.5
        ),
    )
    assert station.observer_model is model and station.observer.friction is None
    np.testing.assert_allclose(station.scene.X_W_board.translation(), world.board.center)
    assert "tare_mean" in {x.get_name() for x in station.kalman.GetSystems()}
    # Resolved from the scenario: the profile's inexact model and its nominal friction.
    resolved = resolve_options(s)
    assert resolved.observer_model is not FROM_SCENARIO
    assert (
        resolved.observer_friction is not None and resolved.observer_friction is not FROM_SCENARIO
    )
    with pytest.raises(ValueError, match="resolve"):
        Station(s.cell(), s.sensing_slice(), StationOptions())


def test_sensor_noise_is_what_the_loop_and_the_observer_measure():
    """``sensor_noise`` (once wired in the demonstration only): in the station it is added
    after the sensor model, and the noisy state is both the ``ur5.state_measured`` port the
    loop reads and the observer's input.  Would catch: the noise added on one path only."""
    s = nominal_scenario()
    s.sensor_noise.q_std, s.sensor_noise.v_std = 1e-5, 1e-3
    station = make_station(s, DiagramBuilder())
    assert _source(station, "ur5.state_measured")[0] == "measured_state"
    edges = {
        (i[0].get_name(), int(i[1])): o[0].get_name() for i, o in station.connection_map().items()
    }
    observer = station.observer
    assert edges[(observer.get_name(), int(observer.state_input.get_index()))] == "measured_state"
    clean = make_station(nominal_scenario(), DiagramBuilder())
    assert "sensor_noise" not in {x.get_name() for x in clean.GetSystems()}


def test_the_station_is_the_only_place_the_chain_is_wired():
    """Would catch: a diagram wiring the friction and sensor model, the observer or the
    Kalman filter by hand again (the four copies had drifted: the sensor noise was in the
    demonstration's only)."""
    import ast
    from pathlib import Path

    import fmil_drake

    chain = {
        "add_robot_sensing",
        "add_sensor_model",
        "add_joint_friction",
        "MomentumObserver",
        "ForceKalmanFilter",
    }
    root = Path(fmil_drake.__file__).parent
    callers = set()
    for path in root.rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Call):
                f = node.func
                name = f.id if isinstance(f, ast.Name) else getattr(f, "attr", None)
                if name in chain:
                    callers.add(f"{path.relative_to(root)}:{name}")
    assert callers == {
        "world/station.py:add_robot_sensing",
        "world/station.py:MomentumObserver",
        "world/station.py:ForceKalmanFilter",
        "world/sensing.py:add_joint_friction",
        "world/sensing.py:add_sensor_model",
    }, callers
