"""Run folders that never lie, and the command line's exit status for every way a run ends.

* RunFolder: ``--out`` validated before any work; a run lands complete or not at all; a failed
  or interrupted attempt leaves the earlier run untouched (its files go to ``DIR.incomplete``).
* A subprocess run interrupted with SIGINT mid-reproduction: exit 130, one line, the earlier
  folder intact, no ``metrics.json`` anywhere without its logs.
* Reruns into a used folder never mix two runs; OS errors exit 1 with one line; a failed
  verdict exits 3 (demonstrations: before learning).
"""

import errno
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

from fmil_drake.app.cli import main
from fmil_drake.errors import InputError
from fmil_drake.io.run_folder import RunFolder, _sha256

#: Short but not too fast for the simulated teacher (a 4 s GShape is at the edge: its
#: estimate error reaches the 1 N limit).
SHORT = {"demonstration": {"shape": "GShape", "n_demos": 1, "duration_s": 6.0}, "obstacles": []}


def scenario_file(tmp_path, name="s.yaml", **sections):
    data = {**SHORT, **sections}
    path = tmp_path / name
    path.write_text(yaml.safe_dump(data))
    return path


def tree(folder: Path) -> dict:
    return {
        str(p.relative_to(folder)): _sha256(p) for p in sorted(folder.rglob("*")) if p.is_file()
    }


def earlier_run(out: Path, files: dict) -> Path:
    """A finished run folder at ``out`` holding ``files`` (name -> text)."""
    folder = RunFolder(out)
    with folder as work:
        for name, text in files.items():
            (work / name).write_text(text)
        folder.commit("ok")
    return out


# --- RunFolder --------------------------------------------------------------------------------
def test_commit_lands_the_run_with_run_json_last(tmp_path):
    out = tmp_path / "run"
    folder = RunFolder(out)
    with folder as work:
        (work / "metrics.json").write_text("{}")
        folder.commit("ok", {"seed": 0})
    record = json.loads((out / "run.json").read_text())
    assert record["status"] == "ok" and record["scenario"] == {"seed": 0}
    assert record["files"]["metrics.json"] == {"bytes": 2, "sha256": _sha256(out / "metrics.json")}
    assert record["versions"]["drake"] and record["versions"]["fmil-drake"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]
    assert oct(out.stat().st_mode & 0o777) != oct(0o700)  # an ordinary folder


def test_a_failed_attempt_keeps_the_earlier_run_and_parks_its_files(tmp_path):
    out = earlier_run(tmp_path / "run", {"a.txt": "first"})
    before = tree(out)
    with pytest.raises(RuntimeError):
        with RunFolder(out) as work:
            (work / "demo_0.npz").write_text("half")
            raise RuntimeError("boom")
    assert tree(out) == before
    assert (tmp_path / "run.incomplete" / "demo_0.npz").read_text() == "half"
    with pytest.raises(KeyboardInterrupt):  # an attempt that wrote nothing leaves nothing
        with RunFolder(out):
            raise KeyboardInterrupt
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run", "run.incomplete"]


def test_a_rerun_replaces_the_whole_folder(tmp_path):
    out = tmp_path / "run"
    for files in (["demo_0.npz", "demo_1.npz"], ["demo_0.npz"]):
        earlier_run(out, {f: f for f in files})
    assert sorted(p.name for p in out.iterdir()) == ["demo_0.npz", "run.json"]


def test_out_is_validated_before_any_work(tmp_path, monkeypatch):
    (tmp_path / "file").write_text("x")
    (tmp_path / "mine").mkdir()
    (tmp_path / "mine" / "thesis.tex").write_text("x")
    for bad, words in (
        (tmp_path / "file", "is a file, not a folder"),
        (tmp_path / "file" / "run", "is a file, not a folder"),
        (tmp_path / "mine", "not an fmil-drake run folder"),
    ):
        with pytest.raises(InputError, match=words):
            RunFolder(bad)
    import tempfile

    def refuse(**_):
        raise PermissionError(errno.EACCES, "Permission denied")

    monkeypatch.setattr(tempfile, "mkdtemp", refuse)
    with pytest.raises(InputError, match=r"cannot write in .* \(Permission denied\)"):
        RunFolder(tmp_path / "new")


@pytest.mark.parametrize("command", ["run", "demonstrate"])
def test_cli_out_problems_exit_2_with_one_line_before_simulating(
    tmp_path, capsys, command, monkeypatch
):
    from fmil_drake.run import pipeline

    monkeypatch.setattr(
        pipeline,
        "record_demonstrations",
        lambda *a, **k: pytest.fail("simulated before checking --out"),
    )
    s = scenario_file(tmp_path)
    (tmp_path / "file").write_text("x")
    for out in (tmp_path / "file", tmp_path / "file" / "sub"):
        assert main([command, str(s), "--out", str(out)]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and f"--out {out}" in err, err


def test_identify_follows_the_run_folder_rules(tmp_path, capsys, monkeypatch):
    """Issue 27: ``identify`` into a run folder exited 0 and overwrote its
    friction_model.json (the folder's run.json then lied), wrote into any folder, and
    ``--out`` a file failed only after the excitation.  Now each is refused before the
    excitation (exit 2, one line); a new folder, or an earlier identify's, gets the model
    with its own run.json."""
    from fmil_drake.world import identification

    calls = []
    model = {
        "sensing_profile": "e-series",
        "rms_residual_Nm": [0.1] * 6,
        "duration_s": 1.0,
        "friction": {k: [0.1] * 6 for k in ("viscous", "a", "b", "va", "vb", "offset")},
    }
    monkeypatch.setattr(
        identification, "identify_model", lambda s, c=None: calls.append(1) or dict(model)
    )
    run = earlier_run(tmp_path / "run", {"friction_model.json": "{}"})
    before = tree(run)
    (tmp_path / "file").write_text("x")
    (tmp_path / "notes").mkdir()
    (tmp_path / "notes" / "a.txt").write_text("mine")
    for out, words in (
        (run, "holds the output of `fmil-drake run`"),
        (tmp_path / "notes", "not an fmil-drake run folder"),
        (tmp_path / "file", "is a file, not a folder"),
    ):
        assert main(["identify", "--out", str(out)]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and words in err, err
    far = scenario_file(
        tmp_path, "far.yaml", board={"center": [1.5, 0.1, 0.45], "normal": [-1.0, 0.0, 0.0]}
    )
    assert main(["identify", str(far), "--out", str(tmp_path / "far")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "board.center: identify's press test is out of" in err, err
    assert calls == [] and tree(run) == before and not (tmp_path / "far").exists()
    out = tmp_path / "model"
    for _ in range(2):  # new, then its own: replaced
        assert main(["identify", "--out", str(out), "--quiet"]) == 0
        record = json.loads((out / "run.json").read_text())
        assert record["command"] == "identify" and "friction_model.json" in record["files"]
    assert main(["run", str(scenario_file(tmp_path)), "--out", str(out)]) == 2
    assert "holds the output of `fmil-drake identify`" in capsys.readouterr().err


def test_os_errors_exit_1_with_one_line_and_keep_the_earlier_run(tmp_path, capsys, monkeypatch):
    from fmil_drake.run import pipeline

    out = earlier_run(tmp_path / "run", {"metrics.json": '{"status": "ok"}'})
    before = tree(out)

    def disk_full(*_, **__):
        raise OSError(errno.ENOSPC, "No space left on device", str(out / "demo_0.npz"))

    monkeypatch.setattr(pipeline, "record_demonstrations", disk_full)
    assert main(["run", str(scenario_file(tmp_path)), "--out", str(out)]) == 1
    err = capsys.readouterr().err
    assert err == f"fmil-drake: error: No space left on device: {out / 'demo_0.npz'}\n"
    assert tree(out) == before


def test_unexpected_errors_exit_1_with_one_line(tmp_path, capsys, monkeypatch):
    from fmil_drake.run import pipeline

    monkeypatch.setattr(
        pipeline,
        "record_demonstrations",
        lambda *a, **k: (_ for _ in ()).throw(ValueError("bad thing")),
    )
    assert main(["run", str(scenario_file(tmp_path)), "--out", str(tmp_path / "o")]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "ValueError: bad thing" in err and "Traceback" not in err


# --- real runs --------------------------------------------------------------------------------
def test_rerun_with_fewer_demos_leaves_no_stale_files(tmp_path):
    out = tmp_path / "demos"
    for n in (2, 1):
        s = scenario_file(
            tmp_path, demonstration={"shape": "GShape", "n_demos": n, "duration_s": 6.0}
        )
        assert main(["demonstrate", str(s), "--out", str(out), "--quiet"]) == 0
    names = sorted(p.name for p in out.iterdir())
    assert names == [
        "demo_GShape_0.npz",
        "demonstration_metrics.json",
        "force_estimation.png",
        "friction_model.json",
        "run.json",
    ]  # (the identified model: e-series)
    record = json.loads((out / "run.json").read_text())
    assert sorted(record["files"]) == names[:-1]
    assert record["scenario"]["demonstration"]["n_demos"] == 1


def test_demonstrations_that_fail_their_checks_stop_before_learning(tmp_path, capsys):
    """Velocity noise of 0.02 rad/s makes the sensorless estimate 1.3 N RMS off: exit 3, the
    run folder says why, and nothing is learned from it."""
    s = scenario_file(tmp_path, sensor_noise={"q_std": 0.0, "v_std": 0.02})
    out = tmp_path / "out"
    assert main(["run", str(s), "--out", str(out), "--quiet"]) == 3
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "estimate_error: demonstration 1" in err
    m = json.loads((out / "metrics.json").read_text())
    assert m["status"] == "failed" and m["stage"] == "demonstration"
    assert [f["check"] for f in m["failures"]] == ["estimate_error"]
    assert m["failures"][0]["value"] > m["failures"][0]["limit"] == 1.0
    assert not (out / "skill.npz").exists()
    assert json.loads((out / "run.json").read_text())["status"] == "failed"
    assert (out / "report.md").read_text().splitlines()[2].startswith("**Verdict: FAILED**")


def test_a_failed_verdict_exits_3_and_the_report_opens_with_it(tmp_path, capsys):
    """Position control alone on a board 5 mm further than the skill assumes (paper Fig. 10a)
    never reaches it: contact lost, exit 3."""
    s = scenario_file(tmp_path, reproduction={"force_control": False, "board_offset_m": -0.005})
    out = tmp_path / "out"
    assert main(["run", str(s), "--out", str(out), "--quiet"]) == 3
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "contact_lost" in err
    m = json.loads((out / "metrics.json").read_text())
    assert m["status"] == "failed" and "contact_lost" in [f["check"] for f in m["failures"]]
    lost = next(f for f in m["failures"] if f["check"] == "contact_lost")
    assert lost["value"] < 0.1 and lost["t_s"] is not None
    report = (out / "report.md").read_text().splitlines()
    assert report[2].startswith("**Verdict: FAILED**") and "`contact_lost`" in report[4]
    record = json.loads((out / "run.json").read_text())
    assert record["status"] == "failed"
    assert {"metrics.json", "reproduction_log.npz", "skill.npz", "force.png"} <= set(
        record["files"]
    )


def _terminal_sigint():
    """In the child, before it runs: Ctrl-C's default action, as a shell gives a command.  An
    ignored SIGINT is inherited across exec, and the test runner's process may have it
    ignored (seen in the full suite: the child then ran to its end and exited 0)."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def test_sigint_mid_reproduction_leaves_the_earlier_run_intact(tmp_path):
    s = scenario_file(tmp_path, demonstration={"shape": "GShape", "n_demos": 1, "duration_s": 8.0})
    out = tmp_path / "out"
    # The earlier run: a finished folder (run.json) of the same scenario's demonstrations.
    assert main(["demonstrate", str(s), "--out", str(out), "--quiet"]) == 0
    before = tree(out)
    proc = subprocess.Popen(
        [sys.executable, "-m", "fmil_drake", "run", str(s), "--out", str(out)],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
        env={**os.environ, "PYTHONUNBUFFERED": "1"},
        preexec_fn=_terminal_sigint,
    )
    seen = []
    deadline = time.monotonic() + 240
    for line in proc.stderr:
        seen.append(line)
        if line.startswith("reproducing"):
            break
        assert time.monotonic() < deadline, seen
    time.sleep(2.0)  # building is ~0.5 s: now it simulates
    proc.send_signal(signal.SIGINT)
    rest = proc.stderr.read()
    assert proc.wait(timeout=60) == 130, seen + [rest]
    assert rest.strip().splitlines()[-1] == f"fmil-drake: interrupted; {out} was left as it was"
    assert "Traceback" not in rest
    assert tree(out) == before
    parked = tmp_path / "out.incomplete"
    assert (parked / "skill.npz").exists() and not (parked / "metrics.json").exists()
    assert not list(tmp_path.glob(".out.*"))  # no partial folder left behind


@pytest.mark.parametrize("command", ["sweep", "run"])
def test_ctrl_c_on_the_local_cluster_is_one_line(tmp_path, command):
    """Issue 27: Ctrl-C reaches the terminal's whole process group; every Dask worker and
    nanny printed its traceback (a sweep 35 lines, a run's parallel demonstrations 77).  Now
    exit 130 and the command's one line (after its progress lines), no traceback."""
    if command == "sweep":
        file = tmp_path / "s.yaml"
        file.write_text(
            yaml.safe_dump(
                {
                    "base": "default",
                    "set": {
                        "demonstration.n_demos": 1,
                        "demonstration.duration_s": 5.0,
                        "obstacles": [],
                        "sensing.profile": "ideal",
                        "control.period_s": 0.002,
                    },
                    "vary": {"reproduction.board_offset_m": {"grid": [0.0, 0.001, 0.002, 0.003]}},
                }
            )
        )
        args, ready = ["sweep", str(file), "--workers", "2"], "Dask worker(s)"
    else:
        file = scenario_file(
            tmp_path,
            demonstration={"shape": "GShape", "n_demos": 2, "duration_s": 10.0},
            sensing={"profile": "ideal"},
        )
        args, ready = ["run", str(file), "--workers", "2"], "demonstration(s) of the"
    out = tmp_path / "out"
    proc = subprocess.Popen(
        [sys.executable, "-m", "fmil_drake", *args, "--out", str(out)],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,  # a terminal's foreground job
        env={**os.environ, "PYTHONUNBUFFERED": "1"},
        preexec_fn=_terminal_sigint,
    )
    seen = []
    deadline = time.monotonic() + 240
    for line in proc.stderr:
        seen.append(line)
        if ready in line:
            break
        assert time.monotonic() < deadline, seen
    time.sleep(4.0)  # the workers are up and simulating
    for _ in range(6):  # Ctrl-C: the whole group; again if it came while the cluster
        os.killpg(proc.pid, signal.SIGINT)  # started (ignored then, as a user sees)
        try:
            proc.wait(timeout=10)
            break
        except subprocess.TimeoutExpired:
            pass
    rest = proc.stderr.read()
    assert proc.wait(timeout=60) == 130, seen + [rest]
    lines = rest.strip().splitlines()
    assert lines[-1] == f"fmil-drake: interrupted; {out} was left as it was", rest
    assert "Traceback" not in rest and len(lines) <= 2, rest
