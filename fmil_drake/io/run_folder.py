"""Run folders that never lie: written aside, renamed into place when complete.

:class:`RunFolder` validates ``--out`` before any work, gives the run a temporary sibling
folder (``.NAME.partial-XXXX`` next to ``NAME``) to write into, and on :meth:`RunFolder.commit`
writes ``run.json`` last (status, every file with its size and SHA-256, the resolved scenario,
package versions) and renames the folder into place, replacing an earlier run there.

A run that raises or is interrupted never replaces anything: the earlier results stay
untouched and complete, and the failed attempt's files (if it wrote any) are moved to
``NAME.incomplete/`` beside it (replacing an older incomplete attempt) for inspection; an
attempt that wrote nothing leaves nothing.  A run whose verdict failed is complete: it lands
like any other, with ``status: failed`` in ``metrics.json`` and ``run.json``.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import sys
import tempfile
import time
from importlib import metadata
from pathlib import Path

from ..errors import InputError

#: Files a folder must hold to count as an earlier fmil-drake run (and be replaced).
MARKERS = ("run.json",)
#: Packages whose versions ``run.json`` records.
VERSIONED = ("fmil-drake", "drake", "numpy", "scipy", "PyYAML", "matplotlib")


def _versions() -> dict[str, str | None]:
    out = {"python": sys.version.split()[0]}
    for name in VERSIONED:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = None
    return out


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with path.open("rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


class RunFolder:
    """The output folder of one run (``--out``).

    >>> with RunFolder("runs/demo") as work:        # doctest: +SKIP
    ...     (work / "metrics.json").write_text("{}")
    ...     folder.commit("ok", scenario_dict)

    Raises :class:`~fmil_drake.errors.InputError` (exit 2) when ``out`` cannot be a run
    folder: an existing file, a path under a file, a folder that holds something other than an
    earlier run, a place that cannot be written.
    """

    def __init__(self, out: str | Path, option: str = "--out", command: str = "run"):
        """``command``: what writes the folder (``run``, ``demonstrate``, ``press``:
        replaceable by one another; ``identify``: only by ``identify``), kept in
        ``run.json``."""
        self.out = Path(out)
        self.option = option
        self.command = command
        self.work: Path | None = None
        self.committed = False
        self.started = time.time()
        self._validate()

    @property
    def incomplete(self) -> Path:
        """Where a failed or interrupted attempt's files go."""
        return self.out.parent / f"{self.out.name}.incomplete"

    def _validate(self) -> None:
        out, opt = self.out, self.option
        if out.name in ("", ".", ".."):
            raise InputError(f"{opt} {out}: give a folder name for the run")
        if out.exists() and not out.is_dir():
            raise InputError(f"{opt} {out}: is a file, not a folder")
        anc = out.parent
        while not anc.exists():
            anc = anc.parent
        if not anc.is_dir():
            raise InputError(f"{opt} {out}: {anc} is a file, not a folder")
        if out.is_dir():
            entries = [p for p in out.iterdir()]
            if entries and not any((out / m).is_file() for m in MARKERS):
                raise InputError(
                    f"{opt} {out}: the folder exists and is not an fmil-drake run "
                    "folder (no run.json); give a new or empty folder"
                )
            if entries:
                try:
                    stored = json.loads((out / "run.json").read_text()).get("command", "run")
                except (OSError, ValueError, AttributeError):
                    raise InputError(
                        f"{opt} {out}: run.json is unreadable; give a new folder"
                    ) from None
                if (stored == "identify") != (self.command == "identify"):
                    raise InputError(
                        f"{opt} {out}: holds the output of `fmil-drake {stored}`, "
                        f"which `{self.command}` does not replace; give a new "
                        "or empty folder"
                    )
        try:  # can we write beside it?
            probe = tempfile.mkdtemp(prefix=f".{out.name}.probe-", dir=anc)
            os.rmdir(probe)
        except OSError as e:
            raise InputError(f"{opt} {out}: cannot write in {anc} ({e.strerror})") from None

    def __enter__(self) -> Path:
        self.out.parent.mkdir(parents=True, exist_ok=True)
        self.work = Path(
            tempfile.mkdtemp(prefix=f".{self.out.name}.partial-", dir=self.out.parent)
        )
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(self.work, 0o777 & ~umask)  # mkdtemp's 0700 -> an ordinary folder
        return self.work

    def commit(self, status: str, scenario: dict | None = None, extra: dict | None = None) -> Path:
        """Write ``run.json`` (last) and move the run into place; returns ``out``."""
        assert self.work is not None, "commit() inside the with block"
        files = {}
        for p in sorted(self.work.rglob("*")):
            if p.is_file():
                files[str(p.relative_to(self.work))] = {
                    "bytes": p.stat().st_size,
                    "sha256": _sha256(p),
                }
        record = {
            "status": status,
            "started": time.strftime("%Y-%m-%dT%H:%M:%S%z", time.localtime(self.started)),
            "wall_time_s": time.time() - self.started,
            "command": self.command,
            "files": files,
            "scenario": scenario,
            "versions": _versions(),
            **(extra or {}),
        }
        tmp = self.work / "run.json.tmp"
        with tmp.open("w") as f:
            json.dump(record, f, indent=2)
            f.write("\n")
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, self.work / "run.json")
        old = None
        if self.out.exists():
            old = Path(tempfile.mkdtemp(prefix=f".{self.out.name}.old-", dir=self.out.parent))
            os.rename(self.out, old / "run")
        os.rename(self.work, self.out)
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)
        self.committed = True
        return self.out

    def __exit__(self, exc_type, exc, tb) -> bool:
        if not self.committed and self.work is not None and self.work.exists():
            if any(self.work.iterdir()):
                if self.incomplete.exists():
                    shutil.rmtree(self.incomplete, ignore_errors=True)
                os.rename(self.work, self.incomplete)
            else:
                shutil.rmtree(self.work, ignore_errors=True)
        return False
