"""Run a sweep on Dask: learn each distinct skill once, reproduce it in every trial.

:func:`run_sweep` plans every trial (:func:`~fmil_drake.trials.sampling.plan_trials`),
submits one Dask task per distinct skill (:func:`learn_skill`: check, record and judge the
demonstrations, learn) and one per trial (:func:`run_trial`: reproduce the skill in the
trial's scenario, with its checks and verdict), and writes each finished trial to
``DIR/trials/trial_NNNN.json`` as it arrives.  The tasks take and return plain data (scenario
dicts, the skill file's bytes, row dicts), so workers need the package installed but no shared
file system.  At the end ``results.csv``, ``summary.json``, the plots and ``report.md`` are
rebuilt from the trial files (:mod:`fmil_drake.trials.results`).

The engine is ``dask.distributed``: by default a :class:`distributed.LocalCluster` of worker
processes (one thread each, as many as the machine has cores), its scheduler and dashboard
bound to 127.0.0.1 only; with ``scheduler="tcp://host:port"`` (or ``tls://``) the same tasks
run on an existing cluster (README, "Trials at scale").

Every trial becomes a row: ``ok`` (its verdict passed), ``failed`` (its verdict, or its skill's
demonstrations, failed: the checks in ``failed_checks``), ``infeasible`` (the scene checks
refused it before simulating, the drawing is out of reach, or no obstacle layout satisfies
the rules) or ``error`` (anything else it raised, a worker that died).  None stops the sweep.
Rerunning into the same folder skips finished trials (``error`` ones are tried again) and
reuses learned skills.
"""

from __future__ import annotations

import contextlib
import io
import json
import logging
import sys
import tempfile
import time
import traceback
import uuid
from pathlib import Path

import numpy as np

from ..errors import InputError, UnreachableError
from ..run.executor import (  # noqa: F401
    connect_scheduler,
    default_workers,
    drake_env,
    local_cluster,
    worker_setup,
)
from .results import METRICS, STATUSES, _json, write_atomic
from .sampling import TrialPlan, plan_trials
from .sweep_file import Sweep, load_sweep

log = logging.getLogger("fmil_drake")
#: While a sweep is planned, a progress line this often (s).
PLANNING_LINE_S = 2.0
#: How long a sweep on an existing cluster waits for its first worker (s).
WORKER_WAIT_S = 60.0


# ---------------------------------------------------------------------------------------------
# the tasks (run on the workers: top level, plain data in and out)
# ---------------------------------------------------------------------------------------------
def _one_line(e: BaseException) -> str:
    text = str(e).strip().splitlines()
    return text[0] if text else type(e).__name__


def learn_skill(scenario_data: dict, env: dict) -> dict:
    """Dask task: check the scenario, record and judge its demonstrations, learn the skill.

    Returns ``{"status": "ok", "skill": <skill.npz bytes>, "demos": [(t, tip_position)],
    "observer_force_rmse_N", "learning_time_s", ...}``; ``status`` ``failed`` (the
    demonstrations' verdict, in ``failures``), ``infeasible`` or ``error`` with ``reason``."""
    from ..io.scenario import scenario_from_dict
    from ..run import pipeline
    from ..run.evaluation import observer_force_rmse
    from ..run.preflight import check_scenario

    worker_setup(env)
    start = time.perf_counter()
    out: dict = {"status": "ok", "failures": [], "reason": ""}
    try:
        scenario = scenario_from_dict(scenario_data)
        scenario.source_file = "the sweep's demonstrations"
        check_scenario(scenario)
        recorded = pipeline.record_demonstrations(scenario)
        demos = [d for d, _ in recorded]
        failures, _ = pipeline.check_demonstrations(scenario, recorded)
        out["observer_force_rmse_N"] = observer_force_rmse(demos)
        out["demos"] = [(np.asarray(d.t), np.asarray(d.tip_position)) for d in demos]
        if failures:
            out.update(
                status="failed",
                failures=pipeline.jsonable(failures),
                reason="demonstrations failed: "
                + "; ".join(f"{f['check']}: {f['detail']}" for f in failures),
            )
        else:
            skill, learning_time = pipeline.learn(scenario, demos)
            out["skill"] = skill_bytes(skill)
            out["learning_time_s"] = learning_time
    except (InputError, UnreachableError) as e:
        out.update(status="infeasible", reason=_one_line(e))
    except Exception as e:  # noqa: BLE001 (a row, never a stopped sweep)
        out.update(
            status="error",
            reason=f"{type(e).__name__}: {_one_line(e)}",
            traceback=traceback.format_exc(),
        )
    out["wall_time_s"] = time.perf_counter() - start
    return out


def run_trial(task: dict, learned: dict, env: dict) -> dict:
    """Dask task: one trial.  ``task``: ``{"trial", "seed", "values", "scenario", "key"}``
    (plain data, from a :class:`TrialPlan`); ``learned``: :func:`learn_skill`'s result.
    Returns the trial's row (plain data), whatever happens."""
    worker_setup(env)
    start = time.perf_counter()
    row = _row(task)
    try:
        if learned["status"] != "ok":
            row.update(
                status=learned["status"],
                stage="demonstration",
                reason=learned["reason"],
                failures=learned.get("failures", []),
            )
        else:
            row.update(_reproduce(task, learned))
    except (InputError, UnreachableError) as e:
        row.update(status="infeasible", reason=_one_line(e))
    except Exception as e:  # noqa: BLE001
        row.update(
            status="error",
            reason=f"{type(e).__name__}: {_one_line(e)}",
            traceback=traceback.format_exc(),
        )
    row["metrics"]["observer_force_rmse_N"] = learned.get("observer_force_rmse_N")
    row["metrics"]["learning_time_s"] = learned.get("learning_time_s")
    row["failed_checks"] = "; ".join(dict.fromkeys(f["check"] for f in row["failures"]))
    row["wall_time_s"] = time.perf_counter() - start
    return row


def _row(task: dict) -> dict:
    return {
        "trial": task["trial"],
        "seed": task["seed"],
        "values": task["values"],
        "skill": task["key"],
        "status": "error",
        "stage": "reproduction",
        "reason": "",
        "failures": [],
        "metrics": {},
    }


def _reproduce(task: dict, learned: dict) -> dict:
    from ..io.scenario import scenario_from_dict
    from ..run import pipeline
    from ..run.evaluation import trajectory_similarity
    from ..run.preflight import planned_start_goal, start_goal_findings, teacher_plans
    from ..world.scene_checks import SceneCheckError

    scenario = scenario_from_dict(task["scenario"])
    scenario.source_file = f"trial {task['trial']}"
    if scenario.obstacles and scenario.reproduction.obstacle_refinement:
        findings = start_goal_findings(
            scenario, *planned_start_goal(scenario, teacher_plans(scenario))
        )
        if findings:
            raise SceneCheckError(f"trial {task['trial']}", findings)
    rep = pipeline.reproduce(scenario, skill_from_bytes(learned["skill"]))
    m = rep.metrics
    demos = [_Path(t, p) for t, p in learned["demos"]]
    from ..io.scenario import task_of

    measures = tuple(METRICS) + tuple(getattr(task_of(scenario), "measure_docs", {}))
    metrics = {k: m.get(k) for k in measures if k in m}
    metrics["trajectory_similarity_m"] = trajectory_similarity(
        rep.diagram.generator.generated.position, demos
    )
    failures = pipeline.jsonable(m["failures"])
    reason = "; ".join(f"{f['check']}: {f['detail']}" for f in failures)
    return {
        "status": m["status"],
        "failures": failures,
        "reason": reason,
        "metrics": pipeline.jsonable(metrics),
        "unintended_contacts": pipeline.jsonable(m["unintended_contacts"]),
    }


class _Path:
    """A demonstration's tip path, all that trajectory_similarity reads."""

    def __init__(self, t, tip_position):
        self.t, self.tip_position = np.asarray(t), np.asarray(tip_position)


def skill_bytes(skill) -> bytes:
    """A skill's ``.npz`` file contents (for a task's result)."""
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "skill.npz"
        skill.save(path)
        return path.read_bytes()


def skill_from_bytes(data: bytes):
    from ..learning import ForceMotionSkill

    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "skill.npz"
        path.write_bytes(data)
        return ForceMotionSkill.load(path)


# ---------------------------------------------------------------------------------------------
# the sweep folder
# ---------------------------------------------------------------------------------------------
class SweepFolder:
    """``DIR`` of a sweep: a new or empty folder, or an earlier run of the same sweep (its
    ``sweep.json`` holds the resolved sweep; anything else is refused, exit 2).

    Layout: ``sweep.json``; ``trials/trial_NNNN.json`` (one per finished trial, written
    atomically); ``skills/<key>.skill.npz``, ``<key>.demos.npz``, ``<key>.json`` (each learned
    skill, its demonstrations' tip paths and its record); ``skill.npz`` (the base's skill);
    ``results.csv``, ``summary.json``, the plots and ``report.md`` (rebuilt at the end)."""

    def __init__(self, out: str | Path, sweep: Sweep, option: str = "--out"):
        self.out = Path(out)
        self.sweep = sweep
        resolved = json.loads(_json(sweep.resolved()))
        out_, opt = self.out, option
        if out_.exists() and not out_.is_dir():
            raise InputError(f"{opt} {out_}: is a file, not a folder")
        marker = out_ / "sweep.json"
        if out_.is_dir() and any(out_.iterdir()):
            if not marker.is_file():
                raise InputError(
                    f"{opt} {out_}: the folder exists and is not a sweep folder "
                    "(no sweep.json); give a new or empty folder"
                )
            try:
                stored = json.loads(marker.read_text())["sweep"]
            except (ValueError, KeyError, OSError):
                raise InputError(
                    f"{opt} {out_}: sweep.json is unreadable; give a new folder"
                ) from None
            # What the trials are: not how the base was named, the sweep described or its
            # success judged (success_goal is only reported).
            what = sorted(
                k
                for k in set(stored) | set(resolved)
                if k not in ("base", "description", "success_goal")
                and stored.get(k) != resolved.get(k)
            )
            if what:
                raise InputError(
                    f"{opt} {out_}: holds a different sweep ({', '.join(what)} "
                    "differ); give a new folder, or the same sweep to resume it"
                )
        try:
            for sub in ("trials", "skills"):
                (out_ / sub).mkdir(parents=True, exist_ok=True)
        except OSError as e:
            raise InputError(f"{opt} {out_}: cannot create the folder ({e.strerror})") from None
        if not marker.is_file():
            from ..io.run_folder import _versions

            write_atomic(
                marker,
                _json(
                    {
                        "name": sweep.name,
                        "source": str(sweep.source) if sweep.source else None,
                        "created": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
                        "versions": _versions(),
                        "sweep": resolved,
                    }
                ),
            )

    def remove_if_unused(self, keep_folder: bool = False) -> None:
        """Remove what this sweep created in a folder that was new or empty, when nothing
        was kept in it yet (no trial, no skill): a refused or failed start (a bad base, a
        scheduler that cannot be reached) leaves no folder that blocks the corrected sweep."""
        out = self.out
        kept = [
            f
            for sub in ("trials", "skills")
            if (out / sub).is_dir()
            for f in (out / sub).iterdir()
        ]
        if kept:
            return
        for sub in ("trials", "skills"):
            if (out / sub).is_dir():
                (out / sub).rmdir()
        (out / "sweep.json").unlink(missing_ok=True)
        if not keep_folder:
            try:
                out.rmdir()
            except OSError:
                pass

    def trial_file(self, i: int) -> Path:
        return self.out / "trials" / f"trial_{i:04d}.json"

    def finished(self, plans: list[TrialPlan]) -> dict[int, dict]:
        """The rows of trials already finished (their plan unchanged).  A trial that ended in
        ``error`` (it raised, or its worker died) is not finished: a rerun tries it again."""
        out = {}
        for p in plans:
            f = self.trial_file(p.trial)
            if f.is_file():
                try:
                    record = json.loads(f.read_text())
                except ValueError:
                    continue
                if (
                    record.get("plan") == json.loads(_json(_plan_record(p)))
                    and record["row"].get("status") != "error"
                ):
                    out[p.trial] = record["row"]
        return out

    def save_trial(self, plan: TrialPlan, row: dict) -> None:
        write_atomic(self.trial_file(plan.trial), _json({"plan": _plan_record(plan), "row": row}))

    def learned(self, key: str) -> dict | None:
        """A skill learned by an earlier run into this folder, as :func:`learn_skill` returns."""
        base = self.out / "skills" / key
        record = Path(f"{base}.json")
        if not record.is_file():
            return None
        try:
            out = json.loads(record.read_text())
            if out["status"] == "error":  # learn it again
                return None
            if out["status"] == "ok":
                out["skill"] = Path(f"{base}.skill.npz").read_bytes()
            with np.load(f"{base}.demos.npz") as z:
                out["demos"] = [(z[f"t_{k}"], z[f"tip_{k}"]) for k in range(len(z.files) // 2)]
        except (OSError, ValueError, KeyError):
            return None
        return out

    def save_learned(self, key: str, learned: dict, is_base: bool) -> None:
        base = self.out / "skills" / key
        if "demos" in learned:
            buf = io.BytesIO()
            arrays = {}
            for k, (t, tip) in enumerate(learned["demos"]):
                arrays[f"t_{k}"], arrays[f"tip_{k}"] = t, tip
            np.savez_compressed(buf, **arrays)
            write_atomic(Path(f"{base}.demos.npz"), buf.getvalue())
        if learned.get("skill") is not None:
            write_atomic(Path(f"{base}.skill.npz"), learned["skill"])
            if is_base:
                write_atomic(self.out / "skill.npz", learned["skill"])
        record = {k: v for k, v in learned.items() if k not in ("skill", "demos")}
        write_atomic(Path(f"{base}.json"), _json(record))


def _plan_record(p: TrialPlan) -> dict:
    return {"values": p.values, "key": p.key, "problem": p.problem}


def _task(sweep: Sweep, p: TrialPlan) -> dict:
    return {
        "trial": p.trial,
        "seed": sweep.seed,
        "values": p.values,
        "scenario": p.scenario,
        "key": p.key,
    }


# ---------------------------------------------------------------------------------------------
# progress
# ---------------------------------------------------------------------------------------------
class SweepProgress:
    """Trials done / total with the ETA: one rewritten line on a terminal, a line per ~10 %
    otherwise (logs), nothing when disabled.  A callable passed as ``progress`` to
    :func:`run_sweep` is called ``(done, total, row)`` instead."""

    def __init__(self, total: int, done: int, enabled, stream=None, statuses=()):
        """``statuses``: those of the ``done`` trials a resumed sweep found finished (the
        line counts the whole sweep's, not this run's alone)."""
        self.total, self.done, self.start_done = total, done, done
        self.stream = stream or sys.stderr
        self.callback = enabled if callable(enabled) else None
        self.enabled = bool(enabled) and self.callback is None
        self.tty = self.enabled and hasattr(self.stream, "isatty") and self.stream.isatty()
        self.t0 = self.t_first = time.perf_counter()
        self.counts = dict.fromkeys(STATUSES, 0)
        for status in statuses:
            self.counts[status] = self.counts.get(status, 0) + 1
        self.next_tenth = 1
        self.planned_line = self.t0  # when planning last printed a line

    def __call__(self, row: dict) -> None:
        self.done += 1
        self.counts[row["status"]] = self.counts.get(row["status"], 0) + 1
        if self.callback is not None:
            self.callback(self.done, self.total, row)
            return
        if not self.enabled:
            return
        now = time.perf_counter()
        elapsed = now - self.t0
        ran = self.done - self.start_done
        if ran == 1:
            self.t_first = now
        # The pace since the first trial finished (before it: learning, the cluster's start).
        eta = (
            (now - self.t_first) / (ran - 1) * (self.total - self.done)
            if ran > 1
            else float("nan")
        )
        counts = ", ".join(f"{v} {k}" for k, v in self.counts.items() if v)
        line = (
            f"  sweep: {self.done}/{self.total} trials ({counts}), "
            f"{_clock(elapsed)} elapsed, ETA {_clock(eta)}"
        )
        if self.tty:
            end = "\n" if self.done >= self.total else ""
            self.stream.write(f"\r{line}\033[K{end}")
            self.stream.flush()
        elif self.done * 10 >= self.next_tenth * self.total or self.done >= self.total:
            while self.done * 10 >= self.next_tenth * self.total:
                self.next_tenth += 1
            print(line, file=self.stream, flush=True)

    def planning(self, planned: int, total: int) -> None:
        """While the trials are planned (random layouts take a while): a line every
        ``PLANNING_LINE_S`` once planning has taken that long."""
        if not self.enabled:
            return
        now = time.perf_counter()
        last = self.planned_line
        if now - last >= PLANNING_LINE_S or (planned == total and last != self.t0):
            self.planned_line = now
            print(
                f"  planning: {planned}/{total} trials, {_clock(now - self.t0)} elapsed",
                file=self.stream,
                flush=True,
            )

    def note(self, text: str) -> None:
        if self.enabled:
            print(
                ("\n" if self.tty and self.done > self.start_done else "") + f"  {text}",
                file=self.stream,
                flush=True,
            )


def _clock(s: float) -> str:
    if not np.isfinite(s):
        return "--:--"
    s = int(round(s))
    return (
        f"{s // 3600}:{s // 60 % 60:02d}:{s % 60:02d}" if s >= 3600 else f"{s // 60}:{s % 60:02d}"
    )


# ---------------------------------------------------------------------------------------------
# the sweep
# ---------------------------------------------------------------------------------------------
def run_sweep(
    sweep: Sweep | str | Path,
    out_dir: str | Path,
    workers: int | None = None,
    scheduler: str | None = None,
    progress=True,
) -> dict:
    """Run (or resume) ``sweep`` into ``out_dir``; returns the summary (``summary.json``).

    ``workers``: worker processes of the LocalCluster started for it (default: one per core);
    ``scheduler``: the address of an existing Dask scheduler (``tcp://host:8786``) to run on
    instead.  ``progress``: True prints progress with the ETA on stderr, False nothing, a
    callable is called ``(done, total, row)`` per finished trial.  Raises
    :class:`~fmil_drake.errors.InputError` for a bad sweep, a folder holding something else,
    or an infeasible base scenario (before anything runs); ``KeyboardInterrupt`` leaves every
    finished trial in ``out_dir/trials/`` for the next run to skip.
    """
    if not isinstance(sweep, Sweep):
        sweep = load_sweep(sweep)
    if scheduler and workers:
        raise InputError(
            "--workers: sizes the local cluster; with --scheduler the cluster's "
            "own workers run the trials"
        )
    if workers is not None and workers < 1:
        raise InputError(f"--workers: expected at least 1, got {workers}")
    if workers is not None and workers > default_workers():
        log.warning(
            "--workers %d: this machine has %d cores; using %d",
            workers,
            default_workers(),
            default_workers(),
        )
        workers = default_workers()
    existed = Path(out_dir).exists()
    fresh = not existed or (Path(out_dir).is_dir() and not any(Path(out_dir).iterdir()))
    folder = SweepFolder(out_dir, sweep)
    try:
        return _run_into(sweep, folder, workers, scheduler, progress)
    except BaseException:
        if fresh:
            folder.remove_if_unused(keep_folder=existed)
        raise


def _run_into(sweep, folder: SweepFolder, workers, scheduler, progress) -> dict:
    """:func:`run_sweep` once its folder is accepted: check the base, plan, run, write."""
    from ..run.preflight import check_scenario
    from .results import write_results

    started = time.perf_counter()
    base = sweep.base_scenario
    # Refusals name the sweep file and its base (with the sweep's `set` on it), not the
    # base's own file, which does not hold what is refused.
    base.source_file = (
        f"{sweep.source}: base {sweep.base}"
        if sweep.source
        else getattr(base, "source_file", None) or "base"
    )
    check_scenario(base)
    bar = SweepProgress(sweep.trials, 0, progress)
    plans, learn = plan_trials(sweep, bar.planning)
    rows = folder.finished(plans)
    pending = [p for p in plans if p.trial not in rows]
    bar = SweepProgress(
        len(plans), len(rows), progress, statuses=[r["status"] for r in rows.values()]
    )
    if rows:
        bar.note(f"resuming: {len(rows)} of {len(plans)} trials already finished in {folder.out}")
    for p in [p for p in pending if p.problem]:  # no layout: nothing to run
        stage = "surface" if p.problem.startswith("vary.board.surface") else "layout"
        row = _row(_task(sweep, p)) | {
            "status": "infeasible",
            "stage": stage,
            "reason": p.problem,
            "failed_checks": "",
            "wall_time_s": 0.0,
        }
        folder.save_trial(p, row)
        rows[p.trial] = row
        bar(row)
    pending = [p for p in pending if not p.problem]
    n_workers = None
    if pending:
        n_workers = _run_pending(sweep, folder, pending, learn, rows, workers, scheduler, bar)
    summary = write_results(
        sweep,
        folder.out,
        [rows[i] for i in sorted(rows)],
        {
            "wall_time_s": time.perf_counter() - started,
            "workers": n_workers,
            "scheduler": scheduler,
        },
    )
    return summary


def _run_pending(sweep, folder, pending, learn, rows, workers, scheduler, bar) -> int:
    from distributed import Client, as_completed

    from ..io.typed_yaml import to_dict
    from .sampling import learn_key

    env = drake_env()
    base_key = learn_key(to_dict(sweep.base_scenario))
    with contextlib.ExitStack() as stack:
        # Dask's own chatter (cluster start, connections) would bury the progress line; its
        # errors still show.  --verbose (the package's DEBUG level) keeps it.
        quiet = logging.getLogger("distributed")
        stack.callback(quiet.setLevel, quiet.level)
        if not log.isEnabledFor(logging.DEBUG):
            quiet.setLevel(logging.ERROR)
        if scheduler:
            client = stack.enter_context(connect_scheduler(scheduler))
            try:  # a cluster without workers would wait forever, silently
                client.wait_for_workers(1, timeout=WORKER_WAIT_S)
            except TimeoutError:
                raise InputError(
                    f"--scheduler {scheduler}: no Dask worker joined in "
                    f"{WORKER_WAIT_S:g} s (start some with `dask worker "
                    f"{scheduler}`)"
                ) from None
            n_workers = len(client.scheduler_info(n_workers=-1)["workers"])
            address = scheduler
        else:
            cluster = stack.enter_context(local_cluster(workers))
            client = stack.enter_context(Client(cluster))
            n_workers, address = workers or default_workers(), cluster.scheduler_address
        futures: dict = {}
        try:
            _submit_and_collect(
                client,
                sweep,
                folder,
                pending,
                learn,
                rows,
                bar,
                env,
                base_key,
                futures,
                n_workers,
                address,
                as_completed,
            )
        finally:
            unfinished = [f for f in futures if not f.done()]
            if unfinished:
                client.cancel(unfinished)
        return n_workers


def _submit_and_collect(
    client,
    sweep,
    folder,
    pending,
    learn,
    rows,
    bar,
    env,
    base_key,
    futures,
    n_workers,
    address,
    as_completed,
) -> None:
    """Submit a learning task per skill not learned yet and a task per trial (each depending
    on its skill); save each result as it arrives."""
    bar.note(f"{len(pending)} trial(s) on {n_workers} Dask worker(s) at {address}")
    tag = uuid.uuid4().hex[:8]
    learned = {}
    for key in dict.fromkeys(p.key for p in pending):
        cached = folder.learned(key)
        if cached is not None:
            learned[key] = client.scatter([cached], broadcast=False)[0]
        else:
            f = client.submit(learn_skill, learn[key], env, key=f"learn-{key}-{tag}", pure=False)
            futures[f] = ("learn", key)
            learned[key] = f
    for p in pending:
        f = client.submit(
            run_trial,
            _task(sweep, p),
            learned[p.key],
            env,
            key=f"trial-{p.trial:04d}-{tag}",
            pure=False,
        )
        futures[f] = ("trial", p)
    for f in as_completed(list(futures)):
        what, item = futures[f]
        if what == "learn":
            try:
                folder.save_learned(item, f.result(), item == base_key)
            except Exception as e:  # noqa: BLE001 (its trials say why)
                log.debug("learning %s failed: %s", item, e)
            continue
        try:
            row = f.result()
        except Exception as e:  # noqa: BLE001 (a worker died, a lost task)
            row = _row(_task(sweep, item)) | {
                "status": "error",
                "reason": f"{type(e).__name__}: {_one_line(e)}",
                "failed_checks": "",
                "wall_time_s": None,
            }
        folder.save_trial(item, row)
        rows[item.trial] = row
        bar(row)
