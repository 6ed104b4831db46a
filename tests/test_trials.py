"""Sweeps on Dask (issue 14): the sweep file, seeded sampling, random layouts, the runner.

One 6-trial sweep of a tiny skill (one 5 s demonstration) is run once on a LocalCluster of 2
workers through the command line; the other tests compare against it, resume it (copies of
its folder) on a scheduler and two workers started here with ``dask scheduler`` and ``dask
worker``, and call the task functions in-process (the serial run).
"""

from __future__ import annotations

import copy
import json
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

from fmil_drake.app import cli
from fmil_drake.errors import InputError
from fmil_drake.io.scenario import scenario_from_dict
from fmil_drake.run.preflight import check_scenario, planned_start_goal
from fmil_drake.trials import load_sweep, random_layout, run_sweep, runner
from fmil_drake.trials.layouts import LayoutSite
from fmil_drake.trials.results import TIMING, columns
from fmil_drake.trials.sampling import learn_key, plan_trials
from fmil_drake.trials.sweep_file import sweep_from_dict

#: The sweep machinery is tested on the paper's best-case sensing (``ideal``) at the 500 Hz
#: rate, with the force layer given the contact's stiffness (as a user who measured it would;
#: with the default prior guess the nearer-board trial misses by 1.4-1.7 N: docs/RESULTS.md)
#: and the board known to 6 mm and 1 deg (the grid moves it 3-5 mm; the approach's search
#: covers that, 4 s instead of the default 15 mm and 5 deg's 11 s); the real controllers'
#: sensing is tested in test_sensing.py and test_reproduction.py.
TINY = {
    "demonstration.n_demos": 1,
    "demonstration.duration_s": 5.0,
    "obstacles": [],
    "sensing.profile": "ideal",
    "control.period_s": 0.002,
    "force_layer.nominal_stiffness_N_per_m": 4.76e4,
    "force_layer.surface_offset_uncertainty_m": 0.006,
    "force_layer.surface_tilt_uncertainty_deg": 1.0,
}
#: 2 x 3 grid: force control on / off x the drawing where it was, 20 mm up, 1 m off the board
#: (out of reach: infeasible); the real board 3-5 mm nearer than assumed (position control
#: presses far too hard: force_tracking).
SWEEP = {
    "base": "default",
    "seed": 5,
    "set": TINY,
    "vary": {
        "reproduction.force_control": {"grid": [True, False]},
        "reproduction.shift_m": {"grid": [[0.0, 0.0], [0.0, 0.02], [1.0, 0.0]]},
        "reproduction.board_offset_m": {"uniform": [0.003, 0.005]},
    },
}
#: Columns that depend on the machine, not on the trial.
NONDETERMINISTIC = set(TIMING)


def write_sweep(path: Path, data: dict) -> Path:
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def rows_of(out: Path) -> list[dict]:
    import csv

    with (out / "results.csv").open() as f:
        return list(csv.DictReader(f))


def deterministic(rows: list[dict]) -> list[dict]:
    return [{k: v for k, v in r.items() if k not in NONDETERMINISTIC} for r in rows]


@pytest.fixture(scope="module")
def swept(tmp_path_factory):
    """The sweep run once: ``fmil-drake sweep SWEEP.yaml --out DIR --workers 2``."""
    root = tmp_path_factory.mktemp("sweep")
    file = write_sweep(root / "tiny.yaml", SWEEP)
    out = root / "out"
    start = time.perf_counter()
    code = cli.main(["sweep", str(file), "--out", str(out), "--workers", "2", "--quiet"])
    print(f"2-worker sweep: {time.perf_counter() - start:.1f} s")
    assert code == 0
    return file, out


@pytest.fixture(scope="module")
def scheduler(tmp_path_factory):
    """A Dask scheduler and two workers on 127.0.0.1, started as a user would on machines
    (``dask scheduler`` / ``dask worker``); yields the scheduler's address."""
    root = tmp_path_factory.mktemp("dask")
    info = root / "scheduler.json"
    dask = [sys.executable, "-m", "distributed.cli.dask_scheduler"]
    procs = [
        subprocess.Popen(
            dask
            + [
                "--host",
                "127.0.0.1",
                "--port",
                "0",
                "--no-dashboard",
                "--scheduler-file",
                str(info),
            ],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
    ]
    try:
        for _ in range(300):
            if info.is_file() and info.read_text().strip():
                break
            time.sleep(0.1)
        address = json.loads(info.read_text())["address"]
        for _ in range(2):
            procs.append(
                subprocess.Popen(
                    [
                        sys.executable,
                        "-m",
                        "distributed.cli.dask_worker",
                        address,
                        "--host",
                        "127.0.0.1",
                        "--nthreads",
                        "1",
                        "--no-dashboard",
                    ],
                    stdout=subprocess.DEVNULL,
                    stderr=subprocess.DEVNULL,
                )
            )
        from distributed import Client

        with Client(address, timeout="30s") as c:
            c.wait_for_workers(2, timeout=60)
        yield address
    finally:
        for p in procs[::-1]:
            p.terminate()
        for p in procs:
            try:
                p.wait(timeout=5)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()


# ---------------------------------------------------------------------------------------------
# the sweep file
# ---------------------------------------------------------------------------------------------
BAD = [
    ({"trails": 3}, "top level: unknown key 'trails'"),
    (
        {"vary": {"board.centre": {"choice": [[0.45, 0.1, 0.45]]}}},
        "vary.board.centre: unknown scenario field 'centre' in board",
    ),
    (
        {"vary": {"force.goal_N": {"choice": [5.0, "ten"]}}},
        "vary.force.goal_N.choice[1]: expected a number, got 'ten'",
    ),
    (
        {"vary": {"force.goal_N": {"choice": [5.0, -1.0]}}},
        "vary.force.goal_N.choice[1]: -1.0: force.goal_N: must be >= 0",
    ),
    ({"vary": {"force.goal_N": {"between": [1, 2]}}}, "vary.force.goal_N: expected one of"),
    (
        {"vary": {"reproduction.force_control": {"uniform": [0, 1]}}},
        "vary.reproduction.force_control: uniform needs a number field",
    ),
    (
        {"vary": {"reproduction.scale": {"uniform": [2.0, 1.0]}}},
        "vary.reproduction.scale.uniform: low 2.0 is above high 1.0",
    ),
    ({"vary": {"reproduction": {"choice": [{}]}}}, "vary.reproduction: reproduction is a section"),
    ({"vary": {"d_min_m": {"random": {}}}}, "vary.d_min_m: random layouts are for obstacles only"),
    (
        {"vary": {"obstacles": {"random": {"count": [3, 1]}}}},
        "vary.obstacles.random.count: expected [low, high]",
    ),
    (
        {"vary": {"obstacles": {"random": {"radius": [0.03, 0.06], "size": 2}}}},
        "vary.obstacles.random: unknown key 'size'",
    ),
    (
        {"trials": 5, "vary": {"reproduction.scale": {"grid": [0.9, 1.0]}}},
        "trials: 5 is not a multiple of the grid's 2 points",
    ),
    (
        {"trials": 0, "vary": {"reproduction.scale": {"choice": [1.0]}}},
        "trials: expected at least 1",
    ),
    ({"vary": {"reproduction.scale": {"choice": [1.0]}}}, "trials: required"),
    (
        {"base": "no_such_scenario", "trials": 1, "vary": {"seed": {"choice": [1]}}},
        "base: no_such_scenario: scenario file not found",
    ),
    (
        {"trials": 2, "set": {"demonstration.n_demos": 9}, "vary": {"seed": {"choice": [1]}}},
        "set: demonstration.n_demos: LASA has 7 recordings",
    ),
    ({"trials": 2}, "vary: give at least one field"),
    (
        {"seed": -1, "trials": 2, "vary": {"seed": {"choice": [1]}}},
        "seed: expected a whole number >= 0, got -1",
    ),
    ({"trials": 10**6, "vary": {"seed": {"choice": [1]}}}, "trials: at most 10000"),
    (
        {
            "vary": {
                "seed": {"grid": list(range(101))},
                "reproduction.scale": {"grid": [0.9 + 0.001 * i for i in range(101)]},
            }
        },
        "vary: the grid has 10201 points",
    ),
    (
        {"trials": 2, "vary": {"obstacles": {"random": {"max_tries": 10**9}}}},
        "vary.obstacles.random.max_tries: expected 1 to 100000",
    ),
    (
        {"trials": 2, "vary": {"board": {"surface": {"kinds": ["floor"]}}}},
        "vary.board.surface.kinds[0]: expected one of wall, table, tilted, got 'floor'",
    ),
    (
        {"trials": 2, "vary": {"board": {"surface": {"colour": 1}}}},
        "vary.board.surface: unknown key 'colour'",
    ),
    (
        {"trials": 2, "vary": {"board": {"surface": {"wall": {"tilt_deg": [80, 100]}}}}},
        "vary.board.surface.wall.tilt_deg: expected [low, high] with 0 <= low <= high <= 90",
    ),
    (
        {"trials": 2, "vary": {"board": {"surface": {"arm_clearance_m": -0.01}}}},
        "vary.board.surface.arm_clearance_m: expected 0 to 0.5",
    ),
    (
        {"trials": 2, "vary": {"force.goal_N": {"surface": {}}}},
        "vary.force.goal_N: surface draws the board's pose",
    ),
    (
        {
            "trials": 2,
            "vary": {"board": {"surface": {}}, "board.center": {"choice": [[0.45, 0.1, 0.45]]}},
        },
        "vary.board.center: the board's pose is drawn by vary.board.surface",
    ),
]


@pytest.mark.parametrize("data, message", BAD, ids=[m.split(":")[0] for _, m in BAD])
def test_bad_sweep_file_exits_2_naming_the_field(tmp_path, capsys, data, message):
    file = write_sweep(tmp_path / "bad.yaml", data)
    assert cli.main(["sweep", str(file), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith(f"fmil-drake: error: {file}: "), err
    assert message in err, err
    assert len(err.splitlines()) == 1 and "Traceback" not in err
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize(
    "text, message",
    [
        ("trials: 2\ntrials: 3\n", "duplicate key 'trials'"),
        ("", "the sweep file is empty"),
        ("- 1\n", "top level: expected a mapping"),
    ],
)
def test_bad_sweep_text_exits_2(tmp_path, capsys, text, message):
    file = tmp_path / "bad.yaml"
    file.write_text(text)
    assert cli.main(["sweep", str(file), "--out", str(tmp_path / "out")]) == 2
    assert message in capsys.readouterr().err


def test_bad_out_and_options_exit_2(tmp_path, capsys):
    file = write_sweep(tmp_path / "s.yaml", SWEEP)
    (tmp_path / "full").mkdir()
    (tmp_path / "full" / "notes.txt").write_text("mine")
    assert cli.main(["sweep", str(file), "--out", str(tmp_path / "full")]) == 2
    assert "is not a sweep folder" in capsys.readouterr().err
    assert (
        cli.main(
            [
                "sweep",
                str(file),
                "--out",
                str(tmp_path / "o"),
                "--workers",
                "2",
                "--scheduler",
                "tcp://127.0.0.1:1",
            ]
        )
        == 2
    )
    assert "--workers" in capsys.readouterr().err
    # A different sweep into a folder that holds one: refused before any work.
    runner.SweepFolder(tmp_path / "other", load_sweep(file))
    changed = copy.deepcopy(SWEEP)
    changed["seed"] = 6
    assert (
        cli.main(
            [
                "sweep",
                str(write_sweep(tmp_path / "s2.yaml", changed)),
                "--out",
                str(tmp_path / "other"),
            ]
        )
        == 2
    )
    assert "holds a different sweep (seed differ)" in capsys.readouterr().err


def test_a_refused_start_leaves_no_folder_and_workers_are_capped(
    tmp_path, capsys, caplog, monkeypatch
):
    """Issue 27: a sweep refused after its folder was accepted (its base out of reach, a
    scheduler address that is none) left sweep.json, trials/ and skills/ behind, and the
    corrected sweep was then refused as "a different sweep"; --workers beyond the cores
    started that many processes."""
    import logging

    bad = copy.deepcopy(SWEEP)
    bad["set"] = {**TINY, "board.center": [2.5, 0.1, 0.4]}  # no pen tip reaches it
    file = write_sweep(tmp_path / "bad.yaml", bad)
    out = tmp_path / "out"
    with caplog.at_level(logging.WARNING, logger="fmil_drake"):
        assert cli.main(["sweep", str(file), "--out", str(out), "--workers", "1000"]) == 2
    assert f"error: {file}: base default: board.center" in capsys.readouterr().err
    assert not out.exists()
    assert any("--workers 1000: this machine has" in r.message for r in caplog.records)
    empty = tmp_path / "empty"
    empty.mkdir()
    good = write_sweep(tmp_path / "good.yaml", SWEEP)
    assert cli.main(["sweep", str(good), "--out", str(empty), "--scheduler", "nowhere"]) == 2
    assert "--scheduler nowhere" in capsys.readouterr().err
    assert empty.is_dir() and not any(empty.iterdir())  # as it was: empty
    from fmil_drake.run import executor

    monkeypatch.setattr(executor, "CONNECT_TIMEOUT_S", 1.0)
    # An address where no scheduler listens: exit 2, nothing left.
    assert (
        cli.main(["sweep", str(good), "--out", str(out), "--scheduler", "tcp://127.0.0.1:9"]) == 2
    )
    assert "cannot reach the Dask scheduler" in capsys.readouterr().err
    assert not out.exists()
    runner.SweepFolder(out, load_sweep(good))  # the corrected one: accepted


def test_a_resume_counts_the_whole_sweep_and_success_goal_may_change(tmp_path):
    """Issue 27: after a resume the progress line counted this run's trials only, and a
    changed success_goal (only reported) blocked the resume."""
    import io

    stream = io.StringIO()
    bar = runner.SweepProgress(5, 2, True, stream=stream, statuses=["ok", "failed"])
    bar({"status": "ok"})
    assert "3/5 trials (2 ok, 1 failed)" in stream.getvalue()
    plan = io.StringIO()
    bar = runner.SweepProgress(3, 0, True, stream=plan)
    bar.t0 -= 10.0  # planning has taken 10 s
    bar.planned_line = bar.t0
    bar.planning(1, 3)
    bar.planning(3, 3)
    assert "planning: 1/3 trials" in plan.getvalue() and "planning: 3/3" in plan.getvalue()
    file = write_sweep(tmp_path / "s.yaml", SWEEP)
    runner.SweepFolder(tmp_path / "out", load_sweep(file))
    goal = copy.deepcopy(SWEEP)
    goal["success_goal"] = 0.5
    runner.SweepFolder(tmp_path / "out", load_sweep(write_sweep(tmp_path / "g.yaml", goal)))


def test_a_tasks_own_measure_is_in_every_output():
    """Issue 27: cleaning's coverage_fraction was missing from results.csv, summary.json and
    the report."""
    from fmil_drake.trials.results import flat, summarize

    sweep = sweep_from_dict(
        {"base": "cleaning", "trials": 2, "vary": {"seed": {"choice": [1, 2]}}}
    )
    assert "coverage_fraction" in columns(sweep)
    rows = [
        {
            "trial": i,
            "seed": i,
            "values": {"seed": i},
            "status": "ok",
            "metrics": {"coverage_fraction": c},
        }
        for i, c in ((0, 0.9), (1, 1.0))
    ]
    table = [flat(sweep, r) for r in rows]
    assert [r["coverage_fraction"] for r in table] == [0.9, 1.0]
    summary = summarize(sweep, table, {})
    assert summary["metrics"]["coverage_fraction"]["median"] == pytest.approx(0.95)


def test_task_fields_can_be_set_and_varied():
    """Issue 27: ``cleaning.region_m`` in ``vary`` was an "unknown scenario field"."""
    sweep = sweep_from_dict(
        {
            "base": "cleaning",
            "set": {"cleaning.coverage_force_N": 2.5},
            "vary": {"cleaning.region_m": {"grid": [[0.12, 0.08], [0.16, 0.10]]}},
        }
    )
    assert sweep.base_scenario.task_config.coverage_force_N == 2.5
    plans, learn = plan_trials(sweep)
    assert [p.values["cleaning.region_m"] for p in plans] == [[0.12, 0.08], [0.16, 0.10]]
    assert len(learn) == 2  # another region: another demonstration
    with pytest.raises(
        InputError,
        match=r"vary\.cleaning\.region_m: a field of the 'cleaning' "
        r"task, but the scenario's task is 'drawing'",
    ):
        sweep_from_dict(
            {"base": "default", "vary": {"cleaning.region_m": {"grid": [[0.12, 0.08]]}}}
        )


def test_a_scheduler_without_workers_is_refused_in_time(tmp_path, monkeypatch):
    """Issue 27: a scheduler with no workers made the sweep wait forever, silently; nothing
    is left in --out for the corrected command."""
    from distributed import LocalCluster

    monkeypatch.setattr(runner, "WORKER_WAIT_S", 1.0)
    file = write_sweep(tmp_path / "s.yaml", SWEEP)
    with LocalCluster(n_workers=0, host="127.0.0.1", dashboard_address=None) as cluster:
        with pytest.raises(InputError, match="no Dask worker joined in 1 s"):
            run_sweep(
                load_sweep(file),
                tmp_path / "out",
                scheduler=cluster.scheduler_address,
                progress=False,
            )
    assert not (tmp_path / "out").exists()


def test_packaged_sweeps_load():
    fig7, surface, forces = (load_sweep(n) for n in ("fig7", "surface", "forces"))
    assert (fig7.trials, fig7.success_goal, fig7.base_scenario.obstacles) == (20, 0.95, [])
    assert [v.kind for v in fig7.vary] == ["random"]
    assert surface.trials == 30 and surface.grid_size == 30
    _, learn = plan_trials(surface)
    assert len(learn) == 1  # offset and tilt unknown to the skill: one
    wide = load_sweep("surface_wide")
    assert wide.trials == 30 and len(plan_trials(wide)[1]) == 1
    assert wide.base_scenario.force_layer.standoff_m is None  # derived touch-down
    assert wide.base_scenario.force_layer.surface_estimate
    plans, learn = plan_trials(forces)
    assert len(learn) == 1  # reproduction.force_goal_N: learned once
    assert [p.values["reproduction.force_goal_N"] for p in plans] == [
        3.0,
        5.0,
        7.5,
        10.0,
        12.5,
        15.0,
        17.5,
        20.0,
    ]


# ---------------------------------------------------------------------------------------------
# sampling
# ---------------------------------------------------------------------------------------------
def test_sampling_is_seeded_per_trial_and_field():
    data = {
        "base": "default",
        "trials": 8,
        "seed": 1,
        "set": TINY,
        "vary": {
            "reproduction.board_offset_m": {"uniform": [-0.01, 0.01]},
            "reproduction.shift_m": {"uniform": [[0.0, 0.0], [0.02, 0.01]]},
            "reproduction.force_goal_N": {"choice": [5.0, 10.0, 15.0]},
        },
    }
    plans, learn = plan_trials(sweep_from_dict(data))
    again, _ = plan_trials(sweep_from_dict(data))
    assert [p.values for p in plans] == [p.values for p in again]
    assert len(learn) == 1  # reproduction fields only: one skill
    offsets = [p.values["reproduction.board_offset_m"] for p in plans]
    assert len(set(offsets)) == 8 and all(-0.01 <= x <= 0.01 for x in offsets)
    assert all(0 <= p.values["reproduction.shift_m"][0] <= 0.02 for p in plans)
    # One stream per field: adding a field leaves the others' values alone.
    data["vary"]["reproduction.scale"] = {"choice": [0.9, 1.1]}
    more, _ = plan_trials(sweep_from_dict(data))
    assert [p.values["reproduction.board_offset_m"] for p in more] == offsets
    for p in more:
        s = scenario_from_dict(p.scenario)
        assert s.reproduction.scale == p.values["reproduction.scale"]
        assert s.reproduction.board_offset_m == p.values["reproduction.board_offset_m"]
    # force.goal_N is the teacher's: one skill per distinct value.
    data["vary"] = {"force.goal_N": {"choice": [5.0, 10.0]}}
    plans, learn = plan_trials(sweep_from_dict(data))
    assert len(learn) == 2 and {p.key for p in plans} == set(learn)
    for key, scenario in learn.items():
        assert learn_key(scenario) == key


def test_grid_is_the_product_repeated():
    data = {
        "base": "default",
        "trials": 8,
        "set": TINY,
        "vary": {
            "reproduction.scale": {"grid": [0.9, 1.0]},
            "reproduction.force_control": {"grid": [True, False]},
            "reproduction.board_offset_m": {"uniform": [0.0, 0.001]},
        },
    }
    plans, _ = plan_trials(sweep_from_dict(data))
    points = [
        (p.values["reproduction.scale"], p.values["reproduction.force_control"]) for p in plans
    ]
    assert points == [(0.9, True), (0.9, False), (1.0, True), (1.0, False)] * 2
    assert sweep_from_dict({k: v for k, v in data.items() if k != "trials"}).trials == 4


# ---------------------------------------------------------------------------------------------
# random layouts
# ---------------------------------------------------------------------------------------------
def test_random_layouts_follow_the_rules():
    s = scenario_from_dict({"demonstration": {"n_demos": 1, "duration_s": 5.0}})
    site = LayoutSite(s)
    start, goal = planned_start_goal(s, site.plans)
    need = s.d_min_m + s.reproduction.clearance_margin_m
    counts = set()
    for i in range(4):
        layout = random_layout(s, np.random.default_rng([0, i]), site=site)
        assert layout == random_layout(s, np.random.default_rng([0, i]), site=site)
        assert 1 <= len(layout) <= 3
        counts.add(len(layout))
        for j, ob in enumerate(layout):
            c = np.asarray(ob.center)
            assert 0.03 <= ob.radius <= 0.06
            for end in (start, goal):  # off start and goal
                assert np.linalg.norm(end - c) - ob.radius >= need
            gap = np.min(np.linalg.norm(site.tip_path - c, axis=1)) - ob.radius
            assert 0 < gap <= need  # near enough to matter
            for other in layout[j + 1 :]:  # spaced
                d = np.linalg.norm(c - np.asarray(other.center)) - ob.radius - other.radius
                assert d >= s.d_min_m
        s2 = copy.deepcopy(s)
        s2.obstacles = layout
        check_scenario(s2)  # reachable; the teacher's paths touch nothing
    assert len(counts) > 1
    assert random_layout(s, np.random.default_rng([0, 0]), site=site) != random_layout(
        s, np.random.default_rng([0, 1]), site=site
    )


# ---------------------------------------------------------------------------------------------
# the runner
# ---------------------------------------------------------------------------------------------
def test_sweep_outputs(swept):
    file, out = swept
    rows = rows_of(out)
    sweep = load_sweep(file)
    assert list(rows[0]) == columns(sweep)
    assert [int(r["trial"]) for r in rows] == list(range(6))
    by = {(r["reproduction.force_control"], r["reproduction.shift_m"]): r for r in rows}
    # Out of reach: infeasible, with the reason; never a stopped sweep.
    for fc in ("true", "false"):
        r = by[(fc, "[1.0,0.0]")]
        assert r["status"] == "infeasible" and "unreachable" in r["reason"], r
    # Position control on a board 3-5 mm nearer than assumed presses far too hard.
    r = by[("false", "[0.0,0.0]")]
    assert r["status"] == "failed" and "force_tracking" in r["failed_checks"].split("; "), r
    assert "force_tracking: the contact force missed the desired profile" in r["reason"]
    # The sensorless force control finds it.
    assert by[("true", "[0.0,0.0]")]["status"] == "ok", by[("true", "[0.0,0.0]")]
    summary = json.loads((out / "summary.json").read_text())
    ok = sum(r["status"] == "ok" for r in rows)
    assert (summary["trials"], summary["succeeded"]) == (6, ok)
    assert summary["success_rate"] == pytest.approx(ok / 6)
    assert summary["by_status"]["infeasible"] == 2
    q = summary["metrics"]["force_tracking_rmse_N"]
    x = [float(r["force_tracking_rmse_N"]) for r in rows if r["force_tracking_rmse_N"]]
    assert q["n"] == 4 == len(x)
    assert (q["min"], q["median"], q["max"]) == pytest.approx(
        (min(x), float(np.median(x)), max(x)), rel=1e-9
    )
    for name in (
        "report.md",
        "heatmap.png",
        "by_reproduction_force_control.png",
        "by_reproduction_shift_m.png",
        "by_reproduction_board_offset_m.png",
        "skill.npz",
        "sweep.json",
    ):
        assert (out / name).is_file(), name
    assert len(list((out / "trials").glob("trial_*.json"))) == 6
    assert "success rate" in (out / "report.md").read_text()


def test_two_workers_equal_the_serial_run(swept):
    """The same trial tasks called one after another in this process (the serial run) give
    the 2-worker sweep's rows, value for value: the skill, and the trials of the drawing
    where it was (force control on and off) and out of reach (refused), each run on a
    worker of its own in the sweep."""
    file, out = swept
    sweep = load_sweep(file)
    plans, learn = plan_trials(sweep)
    env = runner.drake_env()
    ((key, scenario),) = learn.items()
    learned = runner.learn_skill(scenario, env)
    assert learned["status"] == "ok"
    assert learned["skill"] == (out / "skill.npz").read_bytes()
    picked = [i for i, p in enumerate(plans) if p.values["reproduction.shift_m"] != [0.0, 0.02]]
    assert len(picked) == 4
    serial = [runner.run_trial(runner._task(sweep, plans[i]), learned, env) for i in picked]
    from fmil_drake.trials.results import _cell, flat

    expected = [{k: _cell(v) for k, v in flat(sweep, r).items()} for r in serial]
    rows = rows_of(out)
    assert deterministic([rows[i] for i in picked]) == deterministic(expected)


def test_resume_on_a_dask_scheduler_skips_finished_trials(swept, scheduler, tmp_path):
    """A copy of the finished sweep with two trial files removed and one marked ``error``:
    rerun on the scheduler and workers started here, only those three run; the rest and the
    skill are not touched."""
    file, out = swept
    copy_ = tmp_path / "resumed"
    shutil.copytree(out, copy_)
    before = rows_of(copy_)
    for i in (1, 4):
        (copy_ / "trials" / f"trial_{i:04d}.json").unlink()
    errored = copy_ / "trials" / "trial_0002.json"  # an error is tried again
    record = json.loads(errored.read_text())
    record["row"]["status"] = "error"
    errored.write_text(json.dumps(record))
    kept = {p.name: p.stat().st_mtime_ns for p in (copy_ / "trials").iterdir() if p != errored}
    skills = {p.name: p.stat().st_mtime_ns for p in (copy_ / "skills").iterdir()}
    ran = []
    run_sweep(
        load_sweep(file),
        copy_,
        scheduler=scheduler,
        progress=lambda done, total, row: ran.append(row["trial"]),
    )
    assert sorted(ran) == [1, 2, 4]
    assert {
        p.name: p.stat().st_mtime_ns for p in (copy_ / "trials").iterdir() if p.name in kept
    } == kept
    assert {p.name: p.stat().st_mtime_ns for p in (copy_ / "skills").iterdir()} == skills
    assert deterministic(rows_of(copy_)) == deterministic(before)


def test_interrupted_sweep_resumes(swept, scheduler, tmp_path):
    """Ctrl-C after one more trial (three of the six are left to run, the other three's
    files kept as a resumed sweep would find them): its file stays with theirs, no results
    are written; the rerun does the last two only."""
    file, out = swept
    copy_ = tmp_path / "interrupted"
    shutil.copytree(
        out,
        copy_,
        ignore=shutil.ignore_patterns("results.csv", "summary.json", "report.md"),
    )
    for i in (0, 1, 3):
        (copy_ / "trials" / f"trial_{i:04d}.json").unlink()

    def interrupt(done, total, row):
        if done == 4:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_sweep(load_sweep(file), copy_, scheduler=scheduler, progress=interrupt)
    finished = sorted(int(p.stem[-4:]) for p in (copy_ / "trials").glob("trial_*.json"))
    assert len(finished) == 4 and not (copy_ / "results.csv").exists()
    ran = []
    run_sweep(
        load_sweep(file),
        copy_,
        scheduler=scheduler,
        progress=lambda done, total, row: ran.append(row["trial"]),
    )
    assert sorted(ran + finished) == list(range(6))
    assert deterministic(rows_of(copy_)) == deterministic(rows_of(out))


def test_a_trial_that_raises_is_a_row(swept, monkeypatch):
    file, out = swept
    sweep = load_sweep(file)
    plans, _ = plan_trials(sweep)
    folder = runner.SweepFolder(out, sweep)
    learned = folder.learned(plans[0].key)

    def boom(*args, **kwargs):
        raise RuntimeError("the simulator fell over\nsecond line")

    from fmil_drake.run import pipeline

    monkeypatch.setattr(pipeline, "reproduce", boom)
    row = runner.run_trial(runner._task(sweep, plans[0]), learned, {})
    assert (row["status"], row["reason"]) == ("error", "RuntimeError: the simulator fell over")
    assert "Traceback" in row["traceback"] and "the simulator fell over" in row["traceback"]
    failed = {
        "status": "failed",
        "reason": "demonstrations failed: estimate_error: ...",
        "failures": [{"check": "estimate_error", "detail": "..."}],
    }
    row = runner.run_trial(runner._task(sweep, plans[0]), failed, {})
    assert (row["status"], row["stage"], row["failed_checks"]) == (
        "failed",
        "demonstration",
        "estimate_error",
    )
