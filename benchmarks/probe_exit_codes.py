"""Run scenario files end to end through the command line and count their exit codes.

    PYTHONPATH=. .venv/bin/python benchmarks/probe_exit_codes.py [FILES or DIRS]
        [--set FIELD=VALUE ...] [--limit-s 240] [--out DIR] [--json F]

Each file goes through ``fmil_drake.app.cli.main(["run", FILE, "--out", ...])`` in this one
process, as a user would run it, with the ``--set`` overrides given (short demonstrations keep
a probe of many files affordable).  The default files are ``benchmarks/odd_scenarios/``: odd
but valid scenarios a user might write (surfaces off the packaged ones, unusual periods and
profiles, obstacles, events) and malformed ones (non-finite numbers, tiny and huge values).
Prints one line per file (exit code, seconds, the last line it wrote to stderr) and a count
per exit code; an exit 1 is a bug (tests/test_never_exit1.py runs a grid of such cases).
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import signal
import sys
import time
import traceback
from collections import Counter
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


class _Timeout(BaseException):
    """Raised by the alarm when one file runs past ``--limit-s``."""


def _alarm(*_args):
    raise _Timeout()


def _files(paths: list[str]) -> list[Path]:
    found = []
    for p in map(Path, paths):
        found += sorted(p.glob("*.yaml")) if p.is_dir() else [p]
    return found


def run_cli(cli, cmd: list[str], limit_s: int) -> tuple[object, str, float, str]:
    """``cli(cmd)`` in this process, stopped after ``limit_s``: (its exit code, or "timeout",
    or "raised" for an exception that escaped it; its stderr; the seconds; the traceback)."""
    err, tb = io.StringIO(), ""
    t0 = time.perf_counter()
    signal.signal(signal.SIGALRM, _alarm)
    signal.alarm(limit_s)
    try:
        with contextlib.redirect_stderr(err):
            rc = cli(cmd)
    except _Timeout:
        rc = "timeout"
    except SystemExit as e:  # argparse refusals
        rc = e.code
    except Exception:  # a bug: the command line must not let one escape
        rc, tb = "raised", traceback.format_exc()[-1500:]
    finally:
        signal.alarm(0)
    return rc, err.getvalue(), round(time.perf_counter() - t0, 1), tb


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("paths", nargs="*", default=[str(ROOT / "benchmarks/odd_scenarios")])
    ap.add_argument("--set", dest="sets", action="append", default=[], metavar="FIELD=VALUE")
    ap.add_argument("--limit-s", type=int, default=240, help="seconds per file before a timeout")
    ap.add_argument("--out", default="runs/probe_exit_codes", help="run folders go below it")
    ap.add_argument("--json", help="write the per-file results here")
    args = ap.parse_args(argv)

    sys.path.insert(0, str(ROOT / "tests"))
    import conftest  # noqa: F401  (the offline Drake cache)

    from fmil_drake.app.cli import main as cli

    rows = []
    for f in _files(args.paths):
        cmd = ["run", str(f), "--out", str(Path(args.out) / f.stem), "--quiet", "--workers", "1"]
        for s in args.sets:
            cmd += ["--set", s]
        rc, err, seconds, tb = run_cli(cli, cmd, args.limit_s)
        lines = [ln for ln in err.splitlines() if ln.strip()]
        row = {"file": f.name, "exit": rc, "seconds": seconds}
        row["last_line"] = (lines[-1][:400] if lines else "") + tb
        rows.append(row)
        print(f"{f.stem}: exit {rc} ({row['seconds']:.0f} s) {row['last_line']}", flush=True)
    counts = Counter(str(r["exit"]) for r in rows)
    print("exits: " + ", ".join(f"{k}: {v}" for k, v in sorted(counts.items())))
    if args.json:
        Path(args.json).write_text(json.dumps({"counts": counts, "runs": rows}, indent=1))
    return 1 if counts.get("1") or counts.get("raised") else 0


if __name__ == "__main__":
    sys.exit(main())
