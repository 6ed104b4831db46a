"""The ``fmil-drake`` command line: a thin layer over the package.

Exit status: 0 success; 2 bad input (one line on stderr naming the file and the field or value
at fault, no traceback); 1 any other failure.
"""
from __future__ import annotations

import argparse
import logging
import json
import sys
from pathlib import Path

from .errors import DrakeSetupError, InputError, UnreachableError
from .learning import SkillFileError

EXIT_OK, EXIT_FAILURE, EXIT_BAD_INPUT = 0, 1, 2


def _cmd_run(args: argparse.Namespace) -> int:
    from .scenario import load_scenario
    scenario = load_scenario(args.scenario)
    return _run(scenario, Path(args.out), args)


def _cmd_demonstrate(args: argparse.Namespace) -> int:
    from .pipeline import demonstrate_job
    from .scenario import load_scenario
    scenario = load_scenario(args.scenario)
    metrics = demonstrate_job(scenario, Path(args.out), Progress(not args.quiet))
    if not args.quiet:
        print(json.dumps(metrics, indent=2))
        print(f"wrote the demonstrations (.npz) and force_estimation.png to {args.out}")
    return EXIT_OK


def _cmd_export(args: argparse.Namespace) -> int:
    from .diagrams.export import export_diagrams
    paths = export_diagrams(args.out)
    if not args.quiet:
        for p in paths:
            print(p)
    return EXIT_OK


def _cmd_demo(args: argparse.Namespace) -> int:
    from .scenario import default_scenario
    return _run(default_scenario(), Path(args.out), args)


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
    from .pipeline import run
    metrics = run(scenario, out, Progress(not args.quiet))
    if not args.quiet:
        print(json.dumps(metrics, indent=2))
        print(f"wrote {out}/metrics.json, the plots, the skill and the logs")
    return EXIT_OK


def _cmd_press(args: argparse.Namespace) -> int:
    from .baseline import run_press_job
    from .scenario import default_scenario, load_scenario
    scenario = load_scenario(args.scenario) if args.scenario else default_scenario()
    metrics = run_press_job(scenario, Path(args.out))
    if not args.quiet:
        print(json.dumps(metrics, indent=2))
        print(f"wrote {args.out}/metrics.json and {args.out}/contact_force.png")
    return EXIT_OK


def make_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="fmil-drake",
        description="Force-motion imitation learning on Drake: a UR5 learns to draw on a "
                    "whiteboard with the right pen force from human demonstrations.")
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")

    def common(sp: argparse.ArgumentParser) -> None:
        sp.add_argument("--quiet", action="store_true", help="print nothing but errors")
        sp.add_argument("--verbose", action="store_true",
                        help="also print debugging detail (Drake's own log included)")

    def scenario_command(name: str, func, help_: str, description: str) -> None:
        sp = sub.add_parser(name, help=help_, description=description)
        sp.add_argument("scenario", help="scenario YAML file (see README, 'Scenario format'), "
                        "or a packaged scenario's name (default)")
        sp.add_argument("--out", required=True, help="output directory (created if missing)")
        common(sp)
        sp.set_defaults(func=func)

    scenario_command(
        "run", _cmd_run, "demonstrate, learn and reproduce one scenario",
        "Demonstrate (the teacher draws LASA recordings on the board, the sensorless force is "
        "recorded), learn the force-motion skill, reproduce it with the adaptive RBFNN "
        "controller and force tracking, and write metrics.json, report.md, the plots, the "
        "skill and the logs to --out.")
    scenario_command(
        "demonstrate", _cmd_demonstrate, "record the scenario's demonstrations",
        "The teacher draws the scenario's LASA recordings on the board; writes each "
        "demonstration (.npz: q, v, torque, tip pose, sensorless force estimate, ground truth) "
        "and force_estimation.png (paper Fig. 3).")

    press = sub.add_parser("press", help="baseline: press the pen on the board",
                           description="The position-control baseline: move from the start "
                                       "pose to the board and press with force.goal_N under "
                                       "Drake's JointStiffnessController plus a force "
                                       "feed-forward; writes metrics.json and "
                                       "contact_force.png.")
    press.add_argument("scenario", nargs="?", help="scenario YAML file [the default]")
    press.add_argument("--out", default="runs/press", help="output directory [runs/press]")
    common(press)
    press.set_defaults(func=_cmd_press)

    demo = sub.add_parser("demo", help="run the packaged default scenario",
                          description="Run the packaged default scenario (the whiteboard "
                                      "drawing) and write its results to --out.")
    demo.add_argument("--out", default="runs/demo", help="output directory [runs/demo]")
    common(demo)
    demo.set_defaults(func=_cmd_demo)
    export = sub.add_parser("export-diagrams", help="write the Graphviz graph of every diagram",
                            description="Write <name>.dot (top level) and <name>_expanded.dot "
                                        "(one level in) of the demonstration, reproduction and "
                                        "baseline diagrams, and .svg renderings when Graphviz's "
                                        "`dot` is installed.")
    export.add_argument("--out", default="diagrams", help="output directory [diagrams]")
    common(export)
    export.set_defaults(func=_cmd_export)
    return p


def main(argv: list[str] | None = None) -> int:
    args = make_parser().parse_args(argv)
    level = (logging.WARNING if args.quiet else
             logging.DEBUG if args.verbose else logging.INFO)
    logging.basicConfig(level=level, format="%(message)s")
    if not args.verbose:
        logging.getLogger("drake").setLevel(logging.WARNING)   # Drake's own (C++) log
    try:
        return args.func(args)
    except (InputError, SkillFileError) as e:
        print(f"fmil-drake: error: {e}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except (UnreachableError, DrakeSetupError) as e:
        print(f"fmil-drake: error: {e}", file=sys.stderr)
        return EXIT_FAILURE
    except KeyboardInterrupt:
        return EXIT_FAILURE


if __name__ == "__main__":
    sys.exit(main())
