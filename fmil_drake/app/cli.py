"""The ``fmil-drake`` command line: a thin layer over the package.

Exit status (``shared/CONTRACT.md``): 0 the run's verdict is ok; 2 bad input or an infeasible
scenario, found before simulating where it can be (one line on stderr naming the file and the
field or value at fault, no traceback); 3 the run finished but its verdict failed
(``status: failed``, the reasons in ``failures``); 130 interrupted; 1 any other failure (one
line; ``--verbose`` adds the traceback).
"""

from __future__ import annotations

import argparse
import contextlib
import json
import logging
import sys
import traceback
from pathlib import Path

from ..errors import DrakeSetupError, InputError, UnreachableError
from ..learning import SkillFileError

EXIT_OK, EXIT_FAILURE, EXIT_BAD_INPUT, EXIT_VERDICT_FAILED, EXIT_INTERRUPTED = 0, 1, 2, 3, 130


def _verdict_exit(metrics: dict, out, report: str = "report.md") -> int:
    """Exit status of a finished run from its verdict; a failed one says why on stderr."""
    if metrics.get("status") == "ok":
        return EXIT_OK
    failures = metrics.get("failures") or []
    print(
        f"fmil-drake: the run failed {len(failures)} check(s): "
        + "; ".join(f"{f['check']}: {f['detail']}" for f in failures)
        + f" (see {out}/{report})",
        file=sys.stderr,
    )
    return EXIT_VERDICT_FAILED


def _scenario(args: argparse.Namespace, name: str | None = None):
    """The command's scenario: its file (or packaged name, the default when none), with
    ``--set FIELD=VALUE`` on top, checked as the file is."""
    from ..io.dotted import override_scenario, parse_overrides
    from ..io.scenario import default_scenario, load_scenario

    name = name if name is not None else getattr(args, "scenario", None)
    scenario = load_scenario(name) if name else default_scenario()
    return override_scenario(scenario, parse_overrides(getattr(args, "set", None)))


def _cmd_run(args: argparse.Namespace) -> int:
    return _run(_scenario(args), Path(args.out), args)


def _cmd_demonstrate(args: argparse.Namespace) -> int:
    from ..run.pipeline import demonstrate_job

    scenario = _scenario(args)
    metrics = demonstrate_job(
        scenario, Path(args.out), Progress(not args.quiet), _demo_workers(args)
    )
    if not args.quiet:
        print(json.dumps(metrics, indent=2))
        print(f"wrote the demonstrations (.npz) and force_estimation.png to {args.out}")
    return _verdict_exit(metrics, args.out, "demonstration_metrics.json")


def _cmd_export(args: argparse.Namespace) -> int:
    from ..diagrams.export import export_diagrams

    paths = export_diagrams(args.out)
    if not args.quiet:
        for p in paths:
            print(p)
    return EXIT_OK


def _cmd_demo(args: argparse.Namespace) -> int:
    return _run(_scenario(args, ""), Path(args.out), args)


class Progress:
    """Simulated time / total per phase on a terminal (one rewritten line on stderr); nothing
    when stderr is not a terminal (CI logs) or with --quiet."""

    def __init__(self, enabled: bool):
        self.enabled = enabled and sys.stderr.isatty()

    def __call__(self, phase: str, t: float, total: float) -> None:
        if not self.enabled:
            return
        end = "\n" if t >= total - 1e-9 else ""
        sys.stderr.write(f"\r  {phase}: {t:5.1f} / {total:.1f} s simulated{end}")
        sys.stderr.flush()


def _run(scenario, out: Path, args: argparse.Namespace) -> int:
    from ..run.pipeline import run

    with _reach_is_the_scenarios(scenario):
        metrics = run(scenario, out, Progress(not args.quiet), _demo_workers(args))
    if not args.quiet:
        print(json.dumps(metrics, indent=2))
        print(
            f"wrote {out}/metrics.json, the plots, the skill and the logs "
            f"(status: {metrics['status']})"
        )
    return _verdict_exit(metrics, out)


@contextlib.contextmanager
def _reach_is_the_scenarios(scenario):
    """A pose out of the UR5's reach that the pre-flight checks did not name is still the
    scenario's (exit 2, naming the file and the pose), not a failure of the program."""
    from ..io.scenario import scenario_label

    try:
        yield
    except UnreachableError as e:
        raise InputError(
            f"{scenario_label(scenario)}: the scenario asks for a pose out of the UR5's reach: {e}"
        ) from e


def _cmd_press(args: argparse.Namespace) -> int:
    from ..run.baseline import run_press_job

    scenario = _scenario(args)
    metrics = run_press_job(scenario, Path(args.out))
    if not args.quiet:
        print(json.dumps(metrics, indent=2))
        print(f"wrote {args.out}/metrics.json and {args.out}/contact_force.png")
    return _verdict_exit(metrics, args.out, "metrics.json")


def _cmd_identify(args: argparse.Namespace) -> int:
    from ..world.identification import identify

    scenario = _scenario(args)
    p = scenario.sensing_parameters
    if not p.has_friction:
        from ..errors import InputError

        raise InputError(
            f"sensing.profile: {scenario.sensing.profile!r} simulates no joint "
            "friction: nothing to identify (use e-series or cb3)"
        )
    from ..io.typed_yaml import to_dict

    data = identify(scenario.identification_slice(), Path(args.out), record=to_dict(scenario))
    if not args.quiet:
        rms = ", ".join(f"{x:.3f}" for x in data["rms_residual_Nm"])
        print(
            f"identified the friction and link-mass model ({scenario.sensing.profile}, "
            f"{data['duration_s']:.0f} s excitation): residual RMS per joint {rms} N m"
        )
        print(
            f"wrote {Path(args.out) / 'friction_model.json'} (use it with "
            "sensing.friction_model_file)"
        )
    return EXIT_OK


def _cmd_sweep(args: argparse.Namespace) -> int:
    from ..io.dotted import parse_overrides
    from ..trials import load_sweep, run_sweep

    sweep = load_sweep(args.sweep, parse_overrides(args.set))
    summary = run_sweep(
        sweep,
        Path(args.out),
        workers=args.workers,
        scheduler=args.scheduler,
        progress=not args.quiet,
    )
    if not args.quiet:
        goal = summary["success_goal"]
        met = (
            ""
            if goal is None
            else (f"; goal {goal:.2f} {'met' if summary['goal_met'] else 'not met'}")
        )
        statuses = ", ".join(f"{n} {s}" for s, n in summary["by_status"].items() if n)
        print(
            f"{sweep.name}: {summary['succeeded']} of {summary['trials']} trials succeeded "
            f"(success rate {summary['success_rate']:.2f}{met}; {statuses})"
        )
        print(f"wrote {args.out}/results.csv, summary.json, report.md and the plots")
    return EXIT_OK


def _demo_workers(args: argparse.Namespace) -> int:
    """Processes for the demonstrations: ``--workers``, else one per core."""
    from ..run.executor import default_workers

    return args.workers or default_workers()


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be at least 1, got {value}")
    return value


def make_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="fmil-drake",
        description="Force-motion imitation learning on Drake: a UR5 learns a contact skill "
        "with its motion and its force from human demonstrations (drawing on a "
        "whiteboard, cleaning a surface, plugging into a socket: the scenario's "
        "task).",
    )
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")

    def set_option(sp: argparse.ArgumentParser) -> None:
        sp.add_argument(
            "--set",
            action="append",
            default=None,
            metavar="FIELD=VALUE",
            help="set a dotted scenario field to a YAML value over the file "
            "(repeatable; checked like the file), e.g. --set force.goal_N=5",
        )

    def common(sp: argparse.ArgumentParser) -> None:
        sp.add_argument("--quiet", action="store_true", help="print nothing but errors")
        sp.add_argument(
            "--verbose",
            action="store_true",
            help="also print debugging detail (Drake's own log included)",
        )

    def workers_option(sp: argparse.ArgumentParser) -> None:
        sp.add_argument(
            "--workers",
            type=_positive_int,
            default=None,
            metavar="N",
            help="processes simulating the demonstrations in parallel (a local "
            "Dask cluster) [one per core, at most one per demonstration; "
            "1: in this process]",
        )

    def scenario_command(name: str, func, help_: str, description: str) -> None:
        sp = sub.add_parser(name, help=help_, description=description)
        sp.add_argument(
            "scenario",
            help="scenario YAML file (see README, 'Scenario format'), "
            "or a packaged scenario's name (default)",
        )
        sp.add_argument("--out", required=True, help="output directory (created if missing)")
        workers_option(sp)
        set_option(sp)
        common(sp)
        sp.set_defaults(func=func)

    scenario_command(
        "run",
        _cmd_run,
        "demonstrate, learn and reproduce one scenario",
        "Demonstrate (the simulated teacher does the scenario's task: draws, wipes or plugs; "
        "the sensorless force is recorded), learn the force-motion skill, reproduce it with the "
        "adaptive RBFNN "
        "controller and force tracking, and write metrics.json, report.md, the plots, the "
        "skill and the logs to --out.",
    )
    scenario_command(
        "demonstrate",
        _cmd_demonstrate,
        "record the scenario's demonstrations",
        "The simulated teacher does the scenario's task (draws LASA recordings, wipes, "
        "plugs); writes each "
        "demonstration (.npz: q, v, torque, tip pose, sensorless force estimate, ground truth) "
        "and force_estimation.png (paper Fig. 3).",
    )

    press = sub.add_parser(
        "press",
        help="baseline: press the pen on the board",
        description="The position-control baseline: move from the start "
        "pose to the board and press with force.goal_N under "
        "Drake's JointStiffnessController plus a force "
        "feed-forward; writes metrics.json and "
        "contact_force.png.",
    )
    press.add_argument("scenario", nargs="?", help="scenario YAML file [the default]")
    press.add_argument("--out", default="runs/press", help="output directory [runs/press]")
    set_option(press)
    common(press)
    press.set_defaults(func=_cmd_press)

    ident = sub.add_parser(
        "identify",
        help="fit the joint friction and link-mass model in free space",
        description="What a user with a real robot does first: free-space excitation "
        "trajectories (the board moved away) under the scenario's sensing profile, "
        "then a least-squares fit of the joint friction (viscous, Coulomb, "
        "Stribeck) and the links' mass and centre-of-mass corrections from the "
        "measured currents through the momentum observer's residual; writes "
        "friction_model.json to --out, for sensing.friction_model_file.",
    )
    ident.add_argument(
        "scenario", nargs="?", help="scenario YAML file or packaged name [the default]"
    )
    ident.add_argument("--out", required=True, help="output directory (created if missing)")
    set_option(ident)
    common(ident)
    ident.set_defaults(func=_cmd_identify)

    demo = sub.add_parser(
        "demo",
        help="run the packaged default scenario",
        description="Run the packaged default scenario (the whiteboard "
        "drawing) and write its results to --out.",
    )
    demo.add_argument("--out", default="runs/demo", help="output directory [runs/demo]")
    workers_option(demo)
    set_option(demo)
    common(demo)
    demo.set_defaults(func=_cmd_demo)
    sweep = sub.add_parser(
        "sweep",
        help="many trials of one skill, on Dask",
        description="Learn the sweep's skill once and reproduce it in every trial (varied "
        "fields, random obstacle layouts; README, 'Trials at scale'), one Dask task "
        "per trial; writes results.csv, summary.json, the plots and report.md to "
        "--out.  Rerunning into the same --out resumes.  Exit 0 when the sweep ran "
        "(whatever its success rate), 2 for a bad sweep file.",
    )
    sweep.add_argument(
        "sweep", help="sweep YAML file, or a packaged sweep's name (fig7, surface, forces)"
    )
    sweep.add_argument(
        "--out",
        required=True,
        help="output directory: new, empty, or an earlier run of the same sweep (resumed)",
    )
    sweep.add_argument(
        "--workers",
        type=int,
        default=None,
        help="worker processes of the local Dask cluster [one per core]",
    )
    sweep.add_argument(
        "--scheduler",
        default=None,
        metavar="ADDRESS",
        help="run on an existing Dask cluster (tcp://host:8786) instead",
    )
    sweep.add_argument(
        "--set",
        action="append",
        default=None,
        metavar="FIELD=VALUE",
        help="set a dotted scenario field of the base (over the sweep's own "
        "`set`; repeatable), e.g. --set sensing.profile=cb3",
    )
    common(sweep)
    sweep.set_defaults(func=_cmd_sweep)
    export = sub.add_parser(
        "export-diagrams",
        help="write the Graphviz graph of every diagram",
        description="Write <name>.dot (top level) and <name>_expanded.dot "
        "(one level in) of the demonstration, reproduction and "
        "baseline diagrams, and .svg renderings when Graphviz's "
        "`dot` is installed.",
    )
    export.add_argument("--out", default="diagrams", help="output directory [diagrams]")
    common(export)
    export.set_defaults(func=_cmd_export)
    return p


def _configure_logging(quiet: bool, verbose: bool) -> None:
    """The package's log on stderr; Drake's own (C++) log with ``--verbose`` (warnings
    otherwise); other libraries' debug chatter (matplotlib's font search, PIL) off."""
    import pydrake.common  # noqa: F401  (sets the "drake" logger's level on import: first)

    level = logging.WARNING if quiet else logging.DEBUG if verbose else logging.INFO
    logging.basicConfig(level=logging.WARNING, format="%(message)s")
    logging.getLogger("fmil_drake").setLevel(level)
    # Drake's Python logger drives its C++ spdlog level too (pydrake keeps them in sync).
    logging.getLogger("drake").setLevel(logging.DEBUG if verbose else logging.WARNING)


def main(argv: list[str] | None = None) -> int:
    args = make_parser().parse_args(argv)
    _configure_logging(args.quiet, args.verbose)
    try:
        return args.func(args)
    except (InputError, SkillFileError) as e:
        print(f"fmil-drake: error: {e}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        out = getattr(args, "out", None)
        where = f"; {out} was left as it was" if out else ""
        print(f"fmil-drake: interrupted{where}", file=sys.stderr)
        return EXIT_INTERRUPTED
    except OSError as e:
        what = f"{e.strerror or e}" + (f": {e.filename}" if e.filename else "")
        print(f"fmil-drake: error: {what}", file=sys.stderr)
        return EXIT_FAILURE
    except (UnreachableError, DrakeSetupError) as e:
        print(f"fmil-drake: error: {e}", file=sys.stderr)
        return EXIT_FAILURE
    except Exception as e:  # a bug or an unforeseen failure: one line
        if args.verbose:
            traceback.print_exc()
        print(
            f"fmil-drake: error: {type(e).__name__}: {e}"
            + ("" if args.verbose else " (--verbose shows the traceback)"),
            file=sys.stderr,
        )
        return EXIT_FAILURE


if __name__ == "__main__":
    sys.exit(main())
