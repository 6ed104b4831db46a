"""The notebooks in ``notebooks/`` run top to bottom and are committed without outputs.

Each notebook is executed with nbclient in short mode (``FMIL_NOTEBOOK_SHORT=1``: short
drawings) in a fresh kernel that runs *this* interpreter: a private kernelspec (in a temporary
directory, the user's Jupyter configuration is never read or written) launches
``sys.executable -m ipykernel_launcher``, and a first cell added to the executed copy checks the
kernel's interpreter and environment.  The kernel inherits this process's environment, which
``conftest.py`` has made offline for Drake (``DRAKE_ALLOW_NETWORK=none`` and the private
``XDG_CACHE_HOME``).  Any cell error fails the test.
"""

from __future__ import annotations

import json
import os
import sys
import time
from pathlib import Path

import nbformat
import pytest
from jupyter_client.kernelspec import KernelSpecManager
from jupyter_client.manager import KernelManager
from nbclient import NotebookClient

ROOT = Path(__file__).resolve().parents[1]
NOTEBOOKS_DIR = ROOT / "notebooks"
EXPECTED = [
    "01_scene_and_observer.ipynb",
    "02_learning_force_motion_skills.ipynb",
    "03_reproduction_and_force_tracking.ipynb",
    "04_generalization.ipynb",
    "05_trials.ipynb",
    "06_cleaning.ipynb",
    "07_plugging.ipynb",
    "08_events.ipynb",
]
NOTEBOOKS = sorted(p.name for p in NOTEBOOKS_DIR.glob("*.ipynb"))

CHECK_KERNEL = """\
import os, sys
assert os.path.realpath(sys.executable) == os.path.realpath({executable!r}), sys.executable
assert os.environ.get("FMIL_NOTEBOOK_SHORT") == "1"
assert os.environ.get("DRAKE_ALLOW_NETWORK") == "none"
assert os.environ.get("XDG_CACHE_HOME") == {cache!r}
import fmil_drake
assert os.path.realpath(fmil_drake.__file__).startswith({root!r}), fmil_drake.__file__
"""


def test_the_notebooks_exist():
    assert NOTEBOOKS == EXPECTED


@pytest.mark.parametrize("name", NOTEBOOKS)
def test_committed_notebook_has_no_outputs(name):
    nb = nbformat.read(NOTEBOOKS_DIR / name, as_version=4)
    nbformat.validate(nb)
    assert nb.metadata.get("kernelspec", {}).get("name") == "python3"
    for i, cell in enumerate(nb.cells):
        if cell.cell_type == "code":
            assert cell.outputs == [], f"{name}: cell {i} has stored outputs (strip them)"
            assert cell.execution_count is None, f"{name}: cell {i} has an execution count"
            assert cell.source.strip(), f"{name}: cell {i} is empty"


@pytest.fixture(scope="module")
def kernel_dir(tmp_path_factory) -> Path:
    """A private kernelspec directory whose ``python3`` runs this very interpreter."""
    root = tmp_path_factory.mktemp("kernels")
    spec = root / "python3"
    spec.mkdir()
    (spec / "kernel.json").write_text(
        json.dumps(
            {
                "argv": [sys.executable, "-m", "ipykernel_launcher", "-f", "{connection_file}"],
                "display_name": "fmil-drake test kernel",
                "language": "python",
            }
        )
    )
    return root


@pytest.mark.slow
@pytest.mark.parametrize("name", NOTEBOOKS)
def test_notebook_runs_in_short_mode(name, kernel_dir, monkeypatch):
    monkeypatch.setenv("FMIL_NOTEBOOK_SHORT", "1")
    monkeypatch.setenv("MPLBACKEND", "Agg")
    monkeypatch.setenv("PYDEVD_DISABLE_FILE_VALIDATION", "1")
    # The kernel starts in notebooks/: without this checkout first on its path it would
    # import the package the interpreter has installed (another checkout's, for a clone).
    path = os.environ.get("PYTHONPATH")
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join([str(ROOT)] + ([path] if path else [])))
    assert os.environ["DRAKE_ALLOW_NETWORK"] == "none"  # conftest.py: Drake offline
    nb = nbformat.read(NOTEBOOKS_DIR / name, as_version=4)
    nb.cells.insert(
        0,
        nbformat.v4.new_code_cell(
            CHECK_KERNEL.format(
                executable=sys.executable,
                cache=os.environ["XDG_CACHE_HOME"],
                root=os.path.realpath(ROOT) + os.sep,
            )
        ),
    )
    km = KernelManager(
        kernel_name="python3", kernel_spec_manager=KernelSpecManager(kernel_dirs=[str(kernel_dir)])
    )
    client = NotebookClient(
        nb,
        km=km,
        kernel_name="python3",
        timeout=600,
        allow_errors=False,
        resources={"metadata": {"path": str(NOTEBOOKS_DIR)}},
    )
    start = time.perf_counter()
    client.execute()
    print(f"{name}: {time.perf_counter() - start:.1f} s")
    errors = [
        o for c in nb.cells if c.cell_type == "code" for o in c.outputs if o.output_type == "error"
    ]
    assert not errors, errors


def test_notebook_helpers(monkeypatch, capsys):
    """Short mode sizing and the text fallback of the diagram display (no Graphviz)."""
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import ConstantVectorSource, Gain

    from fmil_drake.app import notebook

    monkeypatch.setenv(notebook.SHORT_ENV, "1")
    assert notebook.short_mode()
    s = notebook.sized_scenario(n_demos=2)
    assert (s.demonstration.duration_s, s.demonstration.n_demos) == (notebook.SHORT_DURATION_S, 2)
    assert notebook.start_meshcat() is None
    monkeypatch.setenv(notebook.SHORT_ENV, "0")
    assert not notebook.short_mode()
    assert notebook.sized_scenario().demonstration.duration_s == 30.0

    builder = DiagramBuilder()
    source = builder.AddNamedSystem("source", ConstantVectorSource([1.0]))
    gain = builder.AddNamedSystem("gain", Gain(2.0, 1))
    builder.Connect(source.get_output_port(), gain.get_input_port())
    diagram = builder.Build()
    diagram.set_name("tiny")
    assert notebook.connections(diagram) == ["source.y0 -> gain.u0"]
    monkeypatch.setattr(notebook.shutil, "which", lambda name: None)
    assert notebook.render_svg(diagram) is None
    notebook.show_diagram(diagram)
    out = capsys.readouterr().out
    assert "Graphviz 'dot' is not installed" in out and "source.y0 -> gain.u0" in out
