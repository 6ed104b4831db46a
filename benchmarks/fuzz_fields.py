"""Set every numeric scenario field to odd values and run each through the command line.

    PYTHONPATH=. .venv/bin/python benchmarks/fuzz_fields.py --out DIR [--stub]
        [--prefix skill. --prefix rbfnn. ...] [--values 0,-1,1e-9,1e9] [--base default]
        [--set FIELD=VALUE ...] [--limit-s 150] [--cases FILE.json]

Each case is ``fmil-drake run BASE --set FIELD=VALUE`` (plus the ``--set`` given to all, e.g.
one short demonstration) through ``fmil_drake.app.cli.main`` in this process: a float field
takes each of ``--values``, an integer field 0, -1, 1 and 100000, a boolean its other value.
``--stub`` replaces the stages after the pre-flight (identification, demonstrations,
learning, reproduction) by an ok verdict: the loading and the pre-flight of every case in
seconds.  Without it the cases run end to end (``--cases``: a JSON list of [field, value]
pairs, e.g. those the stub pass accepted).  Prints one line per case (exit code, seconds, the
last line on stderr) and the count per exit code; writes ``DIR.json``.  An exit 1 or a
raised exception is a bug; a refusal (2) should name the field it was given.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from collections import Counter
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(Path(__file__).resolve().parent))
from probe_exit_codes import run_cli  # noqa: E402  (benchmarks/probe_exit_codes.py)


def cases(scenario, prefixes: list[str], values: list[str]) -> list[tuple[str, str]]:
    """(field, value) for every numeric or boolean field of ``scenario`` under ``prefixes``."""
    out = []

    def walk(obj, prefix):
        for f in dataclasses.fields(obj):
            v, name = getattr(obj, f.name), prefix + f.name
            if dataclasses.is_dataclass(v):
                walk(v, name + ".")
            elif prefixes and not any(name.startswith(p) for p in prefixes):
                continue
            elif isinstance(v, bool):
                out.append((name, str(not v).lower()))
            elif isinstance(v, int):
                out.extend((name, x) for x in ("0", "-1", "1", "100000"))
            elif isinstance(v, float) or v is None:
                out.extend((name, x) for x in values)

    walk(scenario, "")
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", required=True, help="run folders go below it")
    ap.add_argument("--stub", action="store_true", help="load and pre-flight only")
    ap.add_argument("--prefix", action="append", default=[], help="fields starting so")
    ap.add_argument("--values", default="0,-1,1e-9,1e9", help="a float field's values")
    ap.add_argument("--base", default="default", help="the scenario the fields are set on")
    ap.add_argument("--set", dest="sets", action="append", default=[], metavar="FIELD=VALUE")
    ap.add_argument("--limit-s", type=int, default=150, help="seconds per case")
    ap.add_argument("--cases", help="a JSON list of [field, value] to run instead")
    args = ap.parse_args()
    sys.path.insert(0, str(ROOT / "tests"))
    import conftest  # noqa: F401  (the offline Drake cache)

    from fmil_drake.app.cli import main as cli
    from fmil_drake.io.scenario import default_scenario
    from fmil_drake.run import pipeline

    if args.stub:
        pipeline._run_into = lambda *a, **k: {"status": "ok", "failures": []}
    todo = (
        [tuple(c) for c in json.loads(Path(args.cases).read_text())]
        if args.cases
        else cases(default_scenario(), args.prefix, args.values.split(","))
    )
    rows = []
    for field, value in todo:
        cmd = ["run", args.base, "--out", f"{args.out}/{field}={value}", "--quiet"]
        cmd += ["--workers", "1", "--set", f"{field}={value}"]
        for s in args.sets:
            cmd += ["--set", s]
        rc, err, seconds, tb = run_cli(cli, cmd, args.limit_s)
        lines = [ln for ln in err.splitlines() if ln.strip()]
        last = "\n".join(lines[-12:] if rc in (1, "raised") else lines[-1:]) + tb
        rows.append(
            {
                "field": field,
                "value": value,
                "exit": rc,
                "seconds": seconds,
                "last": last[:3000],
            }
        )
        print(f"{field}={value}: exit {rc} ({rows[-1]['seconds']} s) {last[:200]}", flush=True)
        Path(f"{args.out}.json").write_text(json.dumps(rows, indent=1))
    counts = Counter(str(r["exit"]) for r in rows)
    print("exits: " + ", ".join(f"{k}: {v}" for k, v in sorted(counts.items())))
    return 1 if counts.get("1") or counts.get("raised") else 0


if __name__ == "__main__":
    sys.exit(main())
