"""Export the project's diagrams as Graphviz files (``fmil-drake export-diagrams``).

For each diagram, ``<name>.dot`` shows its top level (every leaf system and the nested
diagrams as boxes, with their port names) and ``<name>_expanded.dot`` one level in (the nested
diagrams opened, e.g. the Kalman filter's LinearSystem; only where the diagram has any).  Drake
numbers its systems by creation order in the process; the ids are renumbered in order of appearance
so that the files depend only on the diagram's structure.  ``.svg`` files are rendered with
Graphviz's ``dot`` when it is installed (Debian package ``graphviz``); without it only the ``.dot``
files are written.
"""

from __future__ import annotations

import logging
import re
import shutil
import subprocess
from pathlib import Path

log = logging.getLogger("fmil_drake")

_ID = re.compile(
    r"\b(_|clusters|cluster|s)(\d+)(?=diagram\b|subsystems\b|inputs\b|outputs\b|in\b|out\b"
    r"|[\s:\[;{}]|$)"
)


def normalize_ids(dot: str) -> str:
    """Renumber Drake's process-dependent system ids (``_143``, ``cluster143diagram``,
    ``s2``, ``clusters327in``) in order of first appearance, and sort each run of edge
    statements (Drake emits them in an order that varies from process to process)."""
    mapping: dict[str, str] = {}

    def sub(m: re.Match) -> str:
        num = m.group(2)
        if num not in mapping:
            mapping[num] = str(len(mapping))
        return m.group(1) + mapping[num]

    lines = _ID.sub(sub, dot).split("\n")
    out: list[str] = []
    run: list[str] = []
    for line in lines + [""]:
        if " -> " in line:
            run.append(line)
            continue
        out.extend(sorted(run))
        run = []
        out.append(line)
    return "\n".join(out[:-1])


def _example_skill(scenario):
    """A skill learned straight from the task's teacher reference (no simulation): enough to
    build the reproduction diagram, whose structure does not depend on the skill's values."""
    from ..io.scenario import task_of
    from ..learning import ForceMotionSkill

    p = task_of(scenario).teaching_path(scenario, 0)
    return ForceMotionSkill.learn([(p.t, p.position, p.force)], scenario.skill)


def diagrams(scenario=None) -> dict:
    """The diagrams to export, by name, built on short versions of the packaged scenarios:
    the default (drawing) and, per other task, its demonstration and reproduction
    (``cleaning_demonstration``, ...; the same stages, the task's tool and fixture in the
    plant)."""
    from ..io.scenario import default_scenario, load_scenario
    from .demonstration import build_demonstration_diagram
    from .press import build_press_diagram
    from .reproduction import build_reproduction_diagram

    s = scenario or default_scenario()
    s.demonstration.duration_s = 2.0
    out = {
        "demonstration": build_demonstration_diagram(s, 0).diagram,
        "reproduction": build_reproduction_diagram(s, _example_skill(s)).diagram,
        "press_baseline": build_press_diagram(s).diagram,
    }
    if scenario is None:
        for task in TASK_SCENARIOS:
            t = load_scenario(task)
            t.demonstration.duration_s = 2.0
            out[f"{task}_demonstration"] = build_demonstration_diagram(t, 0).diagram
            out[f"{task}_reproduction"] = build_reproduction_diagram(t, _example_skill(t)).diagram
    return out


#: The packaged task scenarios whose diagrams are exported besides the default's.
TASK_SCENARIOS = ("cleaning", "plugging")


def export_diagrams(out_dir: str | Path = "diagrams") -> list[Path]:
    """Write the ``.dot`` (and, with Graphviz installed, ``.svg``) files; returns the paths.
    Refused (:class:`~fmil_drake.errors.InputError`, before building anything): an ``out_dir``
    that is a file or under one, and a run or sweep folder (its ``run.json`` or
    ``sweep.json`` would no longer describe it)."""
    from ..errors import InputError

    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise InputError(f"--out {out}: is a file, not a folder")
    for marker in ("run.json", "sweep.json"):
        if (out / marker).is_file():
            raise InputError(
                f"--out {out}: is an fmil-drake run or sweep folder ({marker}); "
                "give the diagrams a folder of their own"
            )
    try:
        out.mkdir(parents=True, exist_ok=True)
    except (FileExistsError, NotADirectoryError):
        raise InputError(f"--out {out}: a parent is a file, not a folder") from None
    dot_binary = shutil.which("dot")
    if dot_binary is None:
        log.warning(
            "Graphviz's `dot` is not installed (Debian: apt-get install graphviz): "
            "writing .dot files only, no .svg"
        )
    written = []
    for name, diagram in diagrams().items():
        top = normalize_ids(diagram.GetGraphvizString(max_depth=1))
        expanded = normalize_ids(diagram.GetGraphvizString(max_depth=2))
        versions = [("", top)] + ([("_expanded", expanded)] if expanded != top else [])
        for suffix, text in versions:
            path = out / f"{name}{suffix}.dot"
            path.write_text(text)
            written.append(path)
            if dot_binary is not None:
                svg = path.with_suffix(".svg")
                subprocess.run([dot_binary, "-Tsvg", str(path), "-o", str(svg)], check=True)
                written.append(svg)
    return written
