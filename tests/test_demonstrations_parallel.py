"""The demonstrations of one run, simulated in parallel (Dask workers), equal the serial ones
exactly: each is deterministic in the scenario and its recording index."""

import dataclasses

import numpy as np

from fmil_drake.io.scenario import default_scenario
from fmil_drake.run import pipeline


def test_parallel_demonstrations_equal_the_serial_ones():
    s = default_scenario()
    s.demonstration.n_demos = 2
    s.demonstration.duration_s = 3.0
    s.obstacles = []
    serial = pipeline.record_demonstrations(s)  # the library's default: serial
    parallel = pipeline.record_demonstrations(s, workers=2)
    assert [d.recording for d, _ in parallel] == [0, 1]
    for (a, ea), (b, eb) in zip(serial, parallel):
        for f in dataclasses.fields(a):
            x, y = getattr(a, f.name), getattr(b, f.name)
            if isinstance(x, np.ndarray):
                np.testing.assert_array_equal(x, y, err_msg=f.name)
            else:
                assert x == y, f.name
        assert ea == eb
