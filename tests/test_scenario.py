"""Scenario loading: clear errors naming the field; the command line exits 2 on bad input."""

import copy
import dataclasses
import datetime
import math
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from fmil_drake.errors import InputError
from fmil_drake.io.scenario import (
    EMPTY_SCENARIO,
    Scenario,
    default_scenario,
    load_scenario,
    scenario_from_dict,
    scenario_label,
)
from fmil_drake.io.typed_yaml import load_yaml, to_dict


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
    s = load_scenario(
        write(
            tmp_path,
            """
demonstration: {shape: GShape, n_demos: 3, duration_s: 30.0}
board: {center: [0.45, 0.10, 0.45], normal: [-2.0, 0.0, 0.0], drawing_width_m: 0.20}
force: {goal_N: 10.0}
obstacles:
  - {center: [0.45, 0.175, 0.6], radius: 0.05}
d_min_m: 0.06
seed: 0
""",
        )
    )
    assert s.board.normal == [-1.0, 0.0, 0.0]  # normalized
    assert s.obstacles[0].center == [0.45, 0.175, 0.6]


@pytest.mark.parametrize(
    "text, expected",
    [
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
    ],
)
def test_bad_values_name_the_field(tmp_path, text, expected):
    path = write(tmp_path, text)
    with pytest.raises(InputError) as e:
        load_scenario(path)
    assert str(path) in str(e.value)
    assert expected in str(e.value)


def test_missing_file(tmp_path):
    with pytest.raises(InputError, match="scenario file not found"):
        load_scenario(tmp_path / "nope.yaml")


@pytest.mark.parametrize(
    "text", ["board: {centre: [1, 2, 3]}", "force: {goal_N: ten}", "", "seed: 0\nseed: 1\n"]
)
def test_cli_run_bad_file_exits_2_with_one_line(tmp_path, text):
    path = write(tmp_path, text)
    r = subprocess.run(
        [sys.executable, "-m", "fmil_drake", "run", str(path), "--out", str(tmp_path / "out")],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1, r.stderr
    assert str(path) in lines[0] and "Traceback" not in r.stderr
    assert not (tmp_path / "out").exists()


def test_cli_run_missing_file_exits_2(tmp_path):
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "fmil_drake",
            "run",
            str(tmp_path / "x.yaml"),
            "--out",
            str(tmp_path / "out"),
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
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

    monkeypatch.chdir(tmp_path)  # no file called "default" here
    assert asdict(load_scenario("default")) == asdict(default_scenario())
    with pytest.raises(InputError, match=r"not found \(packaged scenarios: .*default"):
        load_scenario("no_such_scenario")


# --- the file itself: encoding, YAML syntax, empty, top level ------------------------------


def error_of(path):
    """The message of the InputError ``load_scenario(path)`` raises; it starts with the file."""
    with pytest.raises(InputError) as e:
        load_scenario(path)
    message = str(e.value)
    assert message.startswith(f"{path}: "), message
    assert "\n" not in message
    return message


def test_non_utf8_file_names_the_file_and_byte(tmp_path):
    path = tmp_path / "latin1.yaml"
    path.write_bytes("seed: 0\nforce: {goal_N: 10}  # 10 N \u00b1 1\n".encode("latin-1"))
    assert error_of(path) == f"{path}: not a UTF-8 text file (byte 36, line 2)"


def test_utf8_byte_order_mark_is_accepted(tmp_path):
    path = tmp_path / "bom.yaml"
    path.write_bytes(b"\xef\xbb\xbfseed: 4\n")
    assert load_scenario(path).seed == 4


@pytest.mark.parametrize(
    "text, expected",
    [
        ("", EMPTY_SCENARIO),
        ("# only a comment\n\n   # another\n", EMPTY_SCENARIO),
        ("---\n", EMPTY_SCENARIO),
        ("{}\n", EMPTY_SCENARIO),
        (
            "- seed: 0\n- force: {goal_N: 3}\n",
            "top level: expected a mapping of scenario fields (`name: value` lines), "
            "got a list of 2 items",
        ),
        (
            "GShape\n",
            "top level: expected a mapping of scenario fields (`name: value` lines), got 'GShape'",
        ),
        ("42\n", "top level: expected a mapping of scenario fields"),
        ("seed: 0\n---\nseed: 1\n", "not valid YAML at line 2: "),
        ("seed: \x01\n", "not valid YAML at line 1: unacceptable character #x0001"),
    ],
)
def test_empty_or_non_mapping_file(tmp_path, text, expected):
    path = write(tmp_path, text)
    assert expected in error_of(path)


def test_empty_file_message_points_at_the_packaged_default(tmp_path):
    assert error_of(write(tmp_path, "")) == (
        f"{tmp_path / 's.yaml'}: the scenario file is empty (give at least one field; "
        "`fmil-drake run default` runs the packaged default scenario)"
    )


def test_empty_section_keeps_the_scenario_defaults(tmp_path):
    """``skill:`` with nothing under it (YAML null) is the same as ``skill: {}``."""
    s = load_scenario(write(tmp_path, "skill:\nboard:\n"))
    assert s.skill.spatial_scaling == "uniform"
    assert s.board.center == [0.45, 0.10, 0.45]


# --- numbers -------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "text, value",
    [
        ("6e-2", 0.06),
        ("1E3", 1000.0),
        (".5", 0.5),
        ("-1e-3", -0.001),
        ("-.5", -0.5),
        ("+2.5e+1", 25.0),
        ("1.5e3", 1500.0),
        ("1.", 1.0),
        ("1_000.5", 1000.5),
        ("10", 10.0),
    ],
)
def test_yaml_1_2_floats_are_numbers(tmp_path, text, value):
    s = load_scenario(write(tmp_path, f"reproduction: {{board_offset_m: {text}}}\n"))
    assert s.reproduction.board_offset_m == value
    assert isinstance(s.reproduction.board_offset_m, float)


def test_float_resolver_leaves_other_scalars_alone():
    data = load_yaml(
        "a: 3\nb: 0x10\nc: 2001-12-14\nd: 1.2.3\ne: e3\nf: 1e\ng: '6e-2'\nh: .inf\ni: yes\n"
    )
    assert data["a"] == 3 and isinstance(data["a"], int)
    assert data["b"] == 16
    assert isinstance(data["c"], datetime.date)
    assert data["d"] == "1.2.3" and data["e"] == "e3" and data["f"] == "1e"
    assert data["g"] == "6e-2"  # quoted: a string
    assert data["h"] == math.inf and data["i"] is True


def test_the_plain_safe_loader_is_unchanged():
    assert yaml.safe_load("x: 6e-2") == {"x": "6e-2"}


@pytest.mark.parametrize(
    "text, expected",
    [
        ("force: {goal_N: yes}", "force.goal_N: expected a number, got True"),
        ("force: {goal_N: true}", "force.goal_N: expected a number, got True"),
        ("force: {goal_N: '10'}", "force.goal_N: expected a number, got '10'"),
        ('force: {goal_N: "6e-2"}', "force.goal_N: expected a number, got '6e-2'"),
        ("demonstration: {n_demos: 1e0}", "demonstration.n_demos: expected an integer, got 1.0"),
        ("force: {goal_N: .inf}", "force.goal_N: expected a finite number, got inf"),
    ],
)
def test_bools_and_strings_are_not_numbers(tmp_path, text, expected):
    path = write(tmp_path, text)
    assert error_of(path) == f"{path}: {expected}"


@pytest.mark.parametrize(
    "curve, expected",
    [
        ("[[0, 5, 5], [0, 0.001, 0.002]]", "the forces must increase strictly, got 5 then 5"),
        ("[[0, 5], [0.002, 0.001]]", "the depths must increase strictly, got 0.002 then 0.001"),
        ("[[0, 5], [0.001]]", "expected two rows of equal length, at least 2 points, got 2 "
         "forces and 1 depths"),
        ("[[0, 5]]", "expected two rows, [forces (N), depths (m)], of numbers"),
    ],
)  # fmt: skip
def test_a_compression_curve_the_layer_cannot_interpolate_is_refused(tmp_path, curve, expected):
    """The layer interpolates the curve between its points and divides by their steps: a
    repeated or decreasing point, or rows of unequal length, are refused when the scenario
    is read (exit 2, the field named), not met by the running layer."""
    from fmil_drake.systems.force_layer import compression_curve_arrays

    path = write(tmp_path, f"force_layer: {{compression_curve: {curve}}}")
    assert error_of(path) == f"{path}: force_layer.compression_curve: {expected}"
    with pytest.raises(ValueError, match="must increase strictly"):
        compression_curve_arrays([[1.0, 1.0], [0.0, 1e-3]])
    ok = "[[0, 5, 10], [0, 0.001, 0.0015]]"
    assert load_scenario(write(tmp_path, f"force_layer: {{compression_curve: {ok}}}"))


@pytest.mark.parametrize(
    "text, expected",
    [
        ("simulation: {time_step: 1.0e-9}", "simulation.time_step: at least 0.0001 s"),
        ("simulation: {time_step: 0.1}", "simulation.time_step: at most the control period "
         "(0.002 s), got 0.1 s"),
        ("force_profile: {ramp_out_fraction: 0}", "force_profile.ramp_out_fraction: must be "
         "positive, got 0.0"),
        ("force_profile: {ramp_in_fraction: 0.6, ramp_out_fraction: 0.6}",
         "force_profile.ramp_in_fraction + ramp_out_fraction: at most 1"),
        ("force_profile: {lift_off_m: 1.0e9}", "force_profile.lift_off_m: expected 0 to 0.1"),
        ("force_profile: {level_spread: -1}", "force_profile.level_spread: expected 0 to 0.99"),
        ("force_profile: {harmonics: -1}", "force_profile.harmonics: expected 0 to 100"),
        ("sensor_noise: {v_std: -1}", "sensor_noise.v_std: expected >= 0, got -1.0"),
        ("kalman: {jerk_psd: -1}", "kalman.jerk_psd: must be positive, got -1.0"),
        ("observer: {gains: [150, 150, 150, 150, 150, 0]}",
         "observer.gains[5]: must be positive, got 0.0"),
        # The learning's own rules, before any demonstration is recorded (they failed the
        # run's "learning" check after the demonstrations, exit 3).
        ("skill: {alpha: 0}", "skill.alpha: must be positive, got 0.0"),
        # (divided by in the derivations: a zero exited 1 with a ZeroDivisionError)
        ("force_layer: {search_speed: 0}", "force_layer.search_speed: must be positive"),
        ("force_layer: {admittance_gain: 0}", "force_layer.admittance_gain: must be positive"),
        ("rbfnn: {barrier_clip: 1.0}", "rbfnn.barrier_clip: expected above 0 and below 1"),
        ("rbfnn: {p2_ratio: 0}", "rbfnn.p2_ratio: expected above 0 and at most 0.65"),
        ("teacher: {friction_tilt_deg: 0}", "teacher.friction_tilt_deg: must be positive"),
        ("force_layer: {max_speed: -1}", "force_layer.max_speed: must be positive"),
        ("reproduction: {clearance_margin_m: -1}",
         "reproduction.clearance_margin_m: expected >= 0"),
        ("identification: {settle_s: 0}", "identification.settle_s: must be positive"),
        ("identification: {work_points: 0}", "identification.work_points: expected 2 to 10000"),
        ("skill: {n_basis: 1}", "skill.n_basis: expected 2 to 5000, got 1"),
        ("skill: {s_end: 1.5}", "skill.s_end: expected between 0 and 1, got 1.5"),
        ("skill: {reproduction: {nodes_per_step: 0}}",
         "skill.reproduction.nodes_per_step: expected at least 1, got 0"),
    ],
)  # fmt: skip
def test_values_the_simulation_cannot_use_are_refused_naming_the_field(tmp_path, text, expected):
    """Found by setting every numeric field to 0, -1, 1e-9 and 1e9 through the command line:
    a zero ramp divided by zero in the teacher's profile and a 1e-9 s step or a 1e9 m lift-off
    asked for hundreds of GiB (exit 1), a zero ramp-in was refused naming force.goal_N ("needs
    nan N m"), negative noise or gains reached the filters.  Each is refused when read."""
    path = write(tmp_path, text)
    assert error_of(path).startswith(f"{path}: {expected}"), error_of(path)


# --- duplicate keys ------------------------------------------------------------------------


@pytest.mark.parametrize(
    "text, expected",
    [
        (
            "board:\n  center: [0.45, 0.1, 0.45]\n  center: [0.5, 0.1, 0.45]\n",
            "line 3: duplicate key 'center' in board (first at line 2)",
        ),
        (
            "seed: 0\nforce: {goal_N: 3}\nseed: 1\n",
            "line 3: duplicate key 'seed' at the top level (first at line 1)",
        ),
        (
            "obstacles:\n  - {center: [0.4, 0.2, 0.5], radius: 0.05}\n"
            "  - {center: [0.4, 0.2, 0.3], radius: 0.05, radius: 0.1}\n",
            "line 3: duplicate key 'radius' in obstacles[1] (first at line 3)",
        ),
        (
            "skill:\n  avoidance: {max_nodes: 20, 'max_nodes': 30}\n",
            "line 2: duplicate key 'max_nodes' in skill.avoidance (first at line 2)",
        ),
    ],
)
def test_duplicate_keys_are_rejected(tmp_path, text, expected):
    path = write(tmp_path, text)
    assert error_of(path) == f"{path}: {expected}"


def test_merge_keys_may_be_overridden():
    data = load_yaml(
        "base: &b {radius: 0.05, center: [0, 0, 0]}\nob: {<<: *b, radius: 0.1}\nsame: *b\n"
    )
    assert data["ob"] == {"radius": 0.1, "center": [0, 0, 0]}


# --- a recorded demonstration file as demonstration.shape ----------------------------------


def test_relative_npz_shape_resolves_from_the_scenario_folder(tmp_path, monkeypatch):
    folder = tmp_path / "scenarios"
    (folder / "demos").mkdir(parents=True)
    (folder / "demos" / "d.npz").write_bytes(b"")
    scenario = folder / "s.yaml"
    scenario.write_text("demonstration: {shape: demos/d.npz}\n")
    monkeypatch.chdir(tmp_path)  # not the scenario's folder
    s = load_scenario("scenarios/s.yaml")
    assert s.demonstration.shape == str((folder / "demos" / "d.npz").resolve())
    assert Path(s.demonstration.shape).is_absolute()


def test_absolute_npz_shape_and_n_demos_1_are_accepted(tmp_path):
    demo = tmp_path / "d.npz"
    demo.write_bytes(b"")
    s = load_scenario(write(tmp_path, f"demonstration: {{shape: '{demo}', n_demos: 1}}\n"))
    assert s.demonstration.shape == str(demo)


def test_missing_npz_shape_names_scenario_field_and_resolved_path(tmp_path, monkeypatch):
    (tmp_path / "sub").mkdir()
    path = tmp_path / "sub" / "s.yaml"
    path.write_text("demonstration: {shape: ../demos/nope.npz}\n")
    monkeypatch.chdir(tmp_path / "sub")
    assert error_of(Path("s.yaml")) == (
        "s.yaml: demonstration.shape: demonstration file not found: "
        f"{(tmp_path / 'demos' / 'nope.npz').resolve()}"
    )


@pytest.mark.parametrize("n_demos", [3, 9])
def test_n_demos_with_npz_shape_is_rejected(tmp_path, n_demos):
    (tmp_path / "d.npz").write_bytes(b"")
    path = write(tmp_path, f"demonstration: {{shape: d.npz, n_demos: {n_demos}}}\n")
    assert error_of(path) == (
        f"{path}: demonstration.n_demos: a recorded demonstration file holds one "
        "demonstration; remove n_demos (or set it to 1)"
    )


def test_scenario_from_dict_npz_shape_is_relative_to_the_working_directory(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(InputError, match="demonstration.shape: demonstration file not found"):
        scenario_from_dict({"demonstration": {"shape": "d.npz"}})
    (tmp_path / "d.npz").write_bytes(b"")
    assert scenario_from_dict({"demonstration": {"shape": "d.npz"}}).demonstration.shape == "d.npz"
    with pytest.raises(InputError, match="^demonstration.n_demos: a recorded demonstration"):
        scenario_from_dict({"demonstration": {"shape": "d.npz", "n_demos": 2}})


# --- where a scenario came from ------------------------------------------------------------


def test_source_file_is_recorded_but_not_a_field(tmp_path):
    path = write(tmp_path, "seed: 3\n")
    s = load_scenario(path)
    assert s.source_file == path and scenario_label(s) == str(path)
    assert "source_file" not in to_dict(s)
    assert "source_file" not in {f.name for f in dataclasses.fields(s)}
    assert copy.deepcopy(s).source_file == path
    assert scenario_label(copy.deepcopy(s)) == str(path)


def test_packaged_scenario_records_its_file(scenario):
    assert scenario.source_file.name == "default.yaml" and scenario.source_file.is_file()


def test_scenarios_not_from_a_file_have_no_source(tmp_path):
    assert not hasattr(scenario_from_dict({"seed": 1}), "source_file")
    assert not hasattr(Scenario(), "source_file")
    assert scenario_label(Scenario()) == scenario_label(scenario_from_dict({})) == "scenario"
    path = write(tmp_path, "source_file: x.yaml\n")
    assert "top level: unknown key 'source_file'" in error_of(path)


@pytest.mark.parametrize("name", ["default", "cleaning", "plugging"])
@pytest.mark.parametrize("profile", ["ideal", "e-series", "cb3"])
def test_the_resolved_scenario_holds_what_the_run_uses(name, profile):
    """``resolve_scenario`` writes the profile's and the task's values into the sections: on
    the resolved scenario ``rbfnn`` is ``rbfnn_config`` (the trap of reading the section is
    gone), and resolving again changes nothing (would catch a field left null that the
    profile decides, or a resolution that depends on what was resolved)."""
    from fmil_drake.io.scenario import load_scenario, resolve_scenario
    from fmil_drake.io.typed_yaml import to_dict

    s = load_scenario(name)
    s.sensing.profile = profile
    r = resolve_scenario(s)
    assert to_dict(resolve_scenario(r)) == to_dict(r)
    assert r.rbfnn == s.rbfnn_config and r.force_layer == s.force_layer_config
    assert r.sensing_parameters == s.sensing_parameters
    assert r.control.period_s == s.control_period_s
    assert r.force_layer.nominal_stiffness_N_per_m is not None
    assert all(
        v is not None for k, v in to_dict(r.sensing).items() if k not in ("friction_model_file",)
    )
