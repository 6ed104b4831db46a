"""Scenario loading: clear errors naming the field; the command line exits 2 on bad input."""
import subprocess
import sys

import pytest

from fmil_drake.errors import InputError
from fmil_drake.scenario import default_scenario, load_scenario


def write(tmp_path, text):
    p = tmp_path / "s.yaml"
    p.write_text(text)
    return p


def test_default_scenario_loads(scenario):
    assert scenario.demonstration.shape == "GShape"
    assert scenario.force.goal_N == 10.0
    assert [o.center for o in scenario.obstacles] == [[0.45, 0.175, 0.6], [0.425, 0.275, 0.275]]
    assert all(o.radius == 0.05 for o in scenario.obstacles) and scenario.d_min_m == 0.06


def test_contract_example_loads(tmp_path):
    s = load_scenario(write(tmp_path, """
demonstration: {shape: GShape, n_demos: 3, duration_s: 30.0}
board: {center: [0.45, 0.10, 0.45], normal: [-2.0, 0.0, 0.0], drawing_width_m: 0.20}
force: {goal_N: 10.0}
obstacles:
  - {center: [0.45, 0.175, 0.6], radius: 0.05}
d_min_m: 0.06
seed: 0
"""))
    assert s.board.normal == [-1.0, 0.0, 0.0]        # normalized
    assert s.obstacles[0].center == [0.45, 0.175, 0.6]


@pytest.mark.parametrize("text, expected", [
    ("board: {centre: [1, 2, 3]}", "board: unknown key 'centre'"),
    ("forces: {goal_N: 3}", "top level: unknown key 'forces'"),
    ("board: {center: [0.4, abc, 0.4]}", "board.center[1]: expected a number, got 'abc'"),
    ("force: {goal_N: ten}", "force.goal_N: expected a number, got 'ten'"),
    ("demonstration: {n_demos: 2.5}", "demonstration.n_demos: expected an integer"),
    ("demonstration: {n_demos: 9}", "demonstration.n_demos"),
    ("board: {normal: [0, 0, 0]}", "board.normal: must be a nonzero vector"),
    ("obstacles: [{center: [1, 2], radius: 0.1}]", "obstacles[0].center: expected 3 numbers"),
    ("board: [1, 2]", "board: expected a mapping"),
    ("board: {center: [1, 2", "not valid YAML"),
])
def test_bad_values_name_the_field(tmp_path, text, expected):
    path = write(tmp_path, text)
    with pytest.raises(InputError) as e:
        load_scenario(path)
    assert str(path) in str(e.value)
    assert expected in str(e.value)


def test_missing_file(tmp_path):
    with pytest.raises(InputError, match="scenario file not found"):
        load_scenario(tmp_path / "nope.yaml")


@pytest.mark.parametrize("text", ["board: {centre: [1, 2, 3]}", "force: {goal_N: ten}"])
def test_cli_run_bad_file_exits_2_with_one_line(tmp_path, text):
    path = write(tmp_path, text)
    r = subprocess.run([sys.executable, "-m", "fmil_drake", "run", str(path), "--out",
                        str(tmp_path / "out")], capture_output=True, text=True, timeout=120)
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1, r.stderr
    assert str(path) in lines[0] and "Traceback" not in r.stderr
    assert not (tmp_path / "out").exists()


def test_cli_run_missing_file_exits_2(tmp_path):
    r = subprocess.run([sys.executable, "-m", "fmil_drake", "run", str(tmp_path / "x.yaml"),
                        "--out", str(tmp_path / "out")], capture_output=True, text=True,
                       timeout=120)
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1


def test_partial_section_keeps_the_scenario_defaults(tmp_path):
    """``skill: {n_basis: 100}`` overrides one field; the scenario's own skill defaults (e.g.
    uniform spatial scaling, the avoidance settings) stay."""
    s = load_scenario(write(tmp_path, "skill: {n_basis: 100, avoidance: {max_nodes: 20}}\n"))
    default = load_scenario(write(tmp_path, "seed: 0\n"))
    assert s.skill.n_basis == 100 and s.skill.avoidance.max_nodes == 20
    assert s.skill.spatial_scaling == default.skill.spatial_scaling == "uniform"
    assert s.skill.avoidance.n_features == default.skill.avoidance.n_features


def test_packaged_scenario_by_name(tmp_path, monkeypatch):
    from dataclasses import asdict
    monkeypatch.chdir(tmp_path)                # no file called "default" here
    assert asdict(load_scenario("default")) == asdict(default_scenario())
    with pytest.raises(InputError, match=r"not found \(packaged scenarios: .*default"):
        load_scenario("no_such_scenario")
