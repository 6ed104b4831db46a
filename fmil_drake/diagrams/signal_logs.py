"""Signals logged at the same period through one logger: a ``Multiplexer`` in front of one
``VectorLogSink`` per period, and the signals taken apart again after the simulation.

Every logger is a periodic event the simulator schedules, dispatches at each of its periods
and asks for its next time at every step: one logger per period keeps that work to the
number of periods, for the same samples.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.systems.primitives import LogVectorOutput, Multiplexer

__all__ = ["LoggedSignal", "log_signals", "read_logs"]


@dataclass(frozen=True)
class LoggedSignal:
    """Where one signal is in its period's log: the logger and the signal's rows."""

    sink: object  # pydrake.systems.primitives.VectorLogSink
    start: int
    size: int


def _label(period: float) -> str:
    return f"log_every_{period * 1e3:g}ms"


def log_signals(builder, signals: dict) -> dict[str, LoggedSignal]:
    """Log ``signals`` (name -> (output port, period s)): one ``Multiplexer`` and one
    ``LogVectorOutput`` per distinct period, named ``log_every_<period>ms`` (the multiplexer
    ``..._signals``), the signals in the order given.  Returns name -> :class:`LoggedSignal`."""
    by_period: dict[float, list] = {}
    for name, (port, period) in signals.items():
        by_period.setdefault(float(period), []).append((name, port))
    out = {}
    for period, group in by_period.items():
        sizes = [port.size() for _, port in group]
        label = _label(period)
        mux = builder.AddNamedSystem(f"{label}_signals", Multiplexer(sizes))
        for i, (_, port) in enumerate(group):
            builder.Connect(port, mux.get_input_port(i))
        sink = LogVectorOutput(mux.get_output_port(), builder, period)
        sink.set_name(label)
        start = 0
        for (name, _), size in zip(group, sizes):
            out[name] = LoggedSignal(sink, start, size)
            start += size
    return out


def read_logs(logged: dict[str, LoggedSignal], root) -> tuple[dict, dict]:
    """(data, times) of each signal after a simulation with root context ``root``: data
    (samples, size) copies, times the period's sample times (shared by its signals)."""
    logs = {}
    data, times = {}, {}
    for name, where in logged.items():
        log = logs.get(id(where.sink))
        if log is None:
            found = where.sink.FindLog(root)
            log = logs[id(where.sink)] = (found.data(), found.sample_times())
        values, ts = log
        data[name] = np.ascontiguousarray(values[where.start : where.start + where.size].T)
        times[name] = ts
    return data, times
