"""``--set FIELD=VALUE`` on the scenario commands (../shared/CONTRACT.md): a dotted scenario
field (a task's section too) set to a YAML value over the file, checked as the file is."""

from __future__ import annotations

import pytest

from fmil_drake.app.cli import main
from fmil_drake.errors import InputError
from fmil_drake.io.dotted import override_scenario, parse_overrides
from fmil_drake.io.scenario import default_scenario, load_scenario
from fmil_drake.trials import load_sweep


def test_overrides_set_fields_of_any_section_and_keep_the_source():
    s = default_scenario()
    out = override_scenario(
        s,
        parse_overrides(
            [
                "force.goal_N=5",
                "reproduction.shift_m=[0.01, 0]",
                "sensing.profile=cb3",
                "obstacles=[]",
            ]
        ),
    )
    assert (out.force.goal_N, out.reproduction.shift_m, out.sensing.profile) == (
        5.0,
        [0.01, 0.0],
        "cb3",
    )
    assert out.obstacles == [] and out.source_file == s.source_file
    assert out.control_period_s == 0.008  # the profile's, resolved
    c = override_scenario(
        load_scenario("cleaning"), parse_overrides(["cleaning.region_m=[0.12, 0.08]"])
    )
    assert c.task_config.region_m == [0.12, 0.08]


def test_a_sweeps_base_takes_the_overrides_over_its_set():
    sweep = load_sweep("surface", {"sensing.profile": "cb3", "demonstration.n_demos": 2})
    assert sweep.base_scenario.sensing.profile == "cb3"
    assert sweep.base_scenario.demonstration.n_demos == 2


@pytest.mark.parametrize(
    "pairs, words",
    [
        (["force.goal_N"], "--set force.goal_N: expected FIELD=VALUE"),
        (["force.goal=5"], "--set force.goal: unknown scenario field 'goal' in force"),
        (["force.goal_N=ten"], "--set force.goal_N: expected a number"),
        (["force.goal_N=-1"], "force.goal_N: must be >= 0"),
        (["cleaning.region_m=[1, 1]"], "a field of the 'cleaning' task, but the scenario's task"),
    ],
)
def test_bad_overrides_exit_2_with_one_line_naming_the_field(tmp_path, capsys, pairs, words):
    args = ["run", "default", "--out", str(tmp_path / "out")]
    for p in pairs:
        args += ["--set", p]
    assert main(args) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and words in err, err
    assert not (tmp_path / "out").exists()
    with pytest.raises(InputError):
        override_scenario(default_scenario(), parse_overrides(pairs))
