"""benchmarks/table1.py on a short setting: the measure, and every method's reproduction.

The demonstrations are the teacher's paths of the default scenario's first two GShape
recordings, shortened to 4 s (no simulation).  The benchmark runs as its command line does, in a
process of its own with BLAS on one thread (in this process, with the suite's multi-threaded
BLAS on a loaded 2-core machine, its 800 x 800 ProMP regression alone took 10 s); the packages'
DMP and ProMP get 50 basis functions and the GMM-DMP 10 Gaussians, the skill keeps its own.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
from benchmarks import table1  # noqa: E402

SHORT = [
    "--short",
    "--duration",
    "4",
    "--n-demos",
    "2",
    "--basis",
    "50",
    "--gmm-components",
    "10",
    "--repeat",
    "1",
    "--json",
]


@pytest.fixture(scope="module")
def demos():
    scenario = table1.default_scenario()
    scenario.demonstration.duration_s = 4.0
    scenario.demonstration.n_demos = 2
    return table1.teacher_demos(scenario)


@pytest.fixture(scope="module")
def rows():
    out = subprocess.run(
        [sys.executable, "-m", "benchmarks.table1", *SHORT],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert out.returncode == 0, out.stdout[-2000:] + out.stderr[-2000:]
    assert "| fmil-drake skill (DMP + BLS) |" in out.stdout  # the markdown table
    result = json.loads(out.stdout.strip().splitlines()[-1])
    assert result["paper"]["trajectory_similarity_m"] == 0.020
    return {r["name"].split(" (")[0]: r for r in result["rows"]}


def test_similarity_is_zero_for_the_demonstration_and_the_shift_for_a_shifted_one(demos):
    """Catches a broken measure: comparing against the wrong samples (time misalignment,
    wrong resampling), a wrong norm or axis, or averaging that hides a shift."""
    d = demos[0]
    one = [d]
    assert table1.similarity(d.tip_position, one) < 1e-12
    shift = np.array([0.0, 0.003, -0.004])  # 5 mm
    assert table1.similarity(d.tip_position + shift, one) == pytest.approx(0.005, rel=1e-9)
    # Resampled to another number of samples (normalized time): still the demonstration.
    T = len(d.t)
    half = np.column_stack(
        [
            np.interp(np.linspace(0, 1, T // 2 + 1), np.linspace(0, 1, T), d.tip_position[:, j])
            for j in range(3)
        ]
    )
    assert table1.similarity(half, one) < 1e-6
    # Against two different demonstrations: the average of the two distances, never zero.
    both = table1.similarity(d.tip_position, demos)
    assert both == pytest.approx(0.5 * table1.similarity(d.tip_position, demos[1:]), rel=1e-9)
    assert both > 1e-3


def test_every_method_reproduces_the_demonstrations(rows):
    """Catches a method mis-wired in the benchmark (force in a position column, a rollout not
    put on the drawing's times, a demonstration left out of the mean, a failed fit): each
    generated path must be finite, close to the demonstrations' mean, and score about the
    spread between the demonstrations; the times are measured."""
    floor = rows["demonstrations' mean"]["trajectory_similarity_m"]
    assert floor > 1e-3  # two different human recordings
    # Distance to the demonstrations' mean (m): the skill (200 basis, BLS) reproduces it to well
    # under 0.1 mm; the packages' 50-basis DMP and ProMP to 2 mm; the coarse GMM-DMP to 1 cm.
    bounds = {"fmil-drake skill": 1e-4, "DMP": 2e-3, "ProMP": 2e-3, "GMM-DMP": 1e-2}
    for name, bound in bounds.items():
        r = rows[name]
        assert not r["error"], (name, r["error"])
        assert r["mean_demo_distance_m"] < bound, (name, r["mean_demo_distance_m"])
        assert abs(r["trajectory_similarity_m"] - floor) < bound, name
        assert math.isfinite(r["force_error_N"]) and r["force_error_N"] < 2.0, name
        assert len(r["learning_times_s"]) == len(r["generation_times_s"]) == 1


def test_the_obstacle_refinement_moves_the_path_off_the_demonstrations(rows):
    """Catches the refinement row not refining (obstacles not passed to ``generate``): the
    paper's two obstacles lie on the GShape's path, so the refined path must leave the mean by
    millimetres, while keeping the shape (within 3 cm on average)."""
    plain, refined = rows["fmil-drake skill"], rows["fmil-drake skill + obstacle refinement"]
    assert not refined["error"], refined["error"]
    assert 2e-3 < refined["mean_demo_distance_m"] < 0.03, refined["mean_demo_distance_m"]
    assert refined["trajectory_similarity_m"] > plain["trajectory_similarity_m"] + 1e-3
