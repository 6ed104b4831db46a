"""The models package: generated URDF is current, and the package resolves from a wheel too."""

import importlib.util
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

from fmil_drake import paths

ROOT = Path(__file__).resolve().parents[1]


def test_committed_urdf_is_generator_output():
    spec = importlib.util.spec_from_file_location(
        "make_ur5_urdf", ROOT / "tools" / "make_ur5_urdf.py"
    )
    gen = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(gen)
    assert (ROOT / "models/ur5/ur5.urdf").read_text() == gen.make_urdf(), (
        "models/ur5/ur5.urdf is stale: run python tools/make_ur5_urdf.py"
    )


def test_models_dir_has_package_xml():
    d = paths.models_dir()
    assert (d / "package.xml").is_file()
    assert "<name>fmil_drake_models</name>" in (d / "package.xml").read_text()


def test_installed_package_location_is_found(tmp_path, monkeypatch):
    """Without a source tree, models_dir() finds the installed ``fmil_drake_models`` package."""
    pkg = tmp_path / "site" / "fmil_drake_models"
    pkg.mkdir(parents=True)
    (pkg / "package.xml").write_text("<package><name>fmil_drake_models</name></package>")
    monkeypatch.setattr(paths, "_SOURCE_MODELS", tmp_path / "no-such-dir")
    monkeypatch.syspath_prepend(str(tmp_path / "site"))
    paths.models_dir.cache_clear()
    try:
        assert paths.models_dir() == pkg
    finally:
        paths.models_dir.cache_clear()


@pytest.mark.slow
def test_wheel_ships_models(tmp_path):
    r = subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", str(tmp_path), str(ROOT)],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert r.returncode == 0, r.stderr[-2000:]
    (wheel,) = tmp_path.glob("fmil_drake-*.whl")
    names = set(zipfile.ZipFile(wheel).namelist())
    for f in [
        "fmil_drake_models/package.xml",
        "fmil_drake_models/ur5/ur5.urdf",
        "fmil_drake_models/pen/pen.sdf",
        "fmil_drake_models/whiteboard/whiteboard.sdf",
        "fmil_drake_models/sponge/sponge.sdf",
        "fmil_drake_models/plug/plug.sdf",
        "fmil_drake/scenarios/default.yaml",
        "fmil_drake/scenarios/cleaning.yaml",
        "fmil_drake/scenarios/plugging.yaml",
        "fmil_drake/tasks/cleaning.py",
    ]:
        assert f in names, f
    # Every module of every subpackage (pyproject's package list names each one).
    for src in sorted((ROOT / "fmil_drake").rglob("*.py")):
        f = src.relative_to(ROOT).as_posix()
        assert f in names, f
    entry_points = next(n for n in names if n.endswith(".dist-info/entry_points.txt"))
    assert (
        "fmil-drake = fmil_drake.app.cli:main"
        in zipfile.ZipFile(wheel).read(entry_points).decode()
    )
