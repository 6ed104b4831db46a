"""``make_station(scenario, builder)``: the UR5 station added to a diagram.

The station (:class:`~fmil_drake.world.station.Station`: plant and scene, joint friction,
sensor model, momentum observer, Kalman filter as one Diagram with named ports) is built in
the world layer, so that the identification's runs (:mod:`fmil_drake.world.identification`)
can use it; this module fills what a scenario's sensing profile decides, which needs the
identified model (itself found by running stations): the observer's model and its friction
compensation.  Demonstration, reproduction and identification all build on it.
"""

from __future__ import annotations

from dataclasses import replace

from ..world.station import (
    FROM_SCENARIO,
    MEASURED_PORTS,
    TRUTH,
    Station,
    StationOptions,
    unresolved,
)

__all__ = [
    "FROM_SCENARIO",
    "MEASURED_PORTS",
    "TRUTH",
    "Station",
    "StationOptions",
    "make_station",
    "resolve_options",
    "station_for",
]


def resolve_options(scenario, options: StationOptions | None = None) -> StationOptions:
    """``options`` with every :data:`FROM_SCENARIO` filled from ``scenario``: the observer's
    model (:func:`~fmil_drake.world.identification.observer_model`) and the friction it
    compensates (:func:`~fmil_drake.world.identification.observer_friction`, on that model)."""
    from ..world.identification import observer_friction, observer_model

    options = StationOptions() if options is None else options
    model = options.observer_model
    if unresolved(model):
        model = observer_model(scenario.identification_slice(), scenario.sensing_parameters)
    friction = options.observer_friction
    if unresolved(friction):
        friction = observer_friction(scenario.identification_slice(), model)["friction"]
    return replace(options, observer_model=model, observer_friction=friction)


def make_station(scenario, builder, options: StationOptions | None = None) -> Station:
    """Add the station for ``scenario`` (:func:`station_for`) to ``builder``; returns it (its
    ports and handles)."""
    return builder.AddSystem(station_for(scenario, options))


def station_for(scenario, options: StationOptions | None = None) -> Station:
    """The station for ``scenario``, not yet in a diagram: ``options``
    (:class:`StationOptions`) resolved by :func:`resolve_options`, its ``world`` a scenario
    (the world layer's station gets its :class:`~fmil_drake.io.scenario.Cell`) or a cell.
    Its ``world_scenario``: the simulated world's scenario (``scenario`` where ``world`` is
    None; None where ``world`` is a cell), for the diagrams' wiring (events, the task's
    contact probe)."""
    options = resolve_options(scenario, options)
    world = options.world
    world_scenario = scenario if world is None else None
    if world is not None and callable(getattr(world, "cell", None)):
        world_scenario, options = world, replace(options, world=world.cell())
    station = Station(scenario.cell(), scenario.sensing_slice(), options)
    station.world_scenario = world_scenario
    return station
