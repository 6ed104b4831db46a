"""Small helpers for the notebooks in ``notebooks/``: short mode, diagram display, live Meshcat.

Short mode (``FMIL_NOTEBOOK_SHORT=1``, set by ``tests/test_notebooks.py``) shortens the
demonstrations so that every notebook runs in seconds; without it the notebooks use the
scenario's real settings (30 s drawings, 3 demonstrations).

>>> from fmil_drake.app.notebook import short_mode, sized_scenario
>>> s = sized_scenario()          # the default scenario, shortened in short mode
"""

from __future__ import annotations

import os
import shutil
import subprocess

from ..io.scenario import Scenario, default_scenario

#: The environment variable that switches the notebooks to short mode.
SHORT_ENV = "FMIL_NOTEBOOK_SHORT"
#: Drawing time and number of demonstrations in short mode.
SHORT_DURATION_S = 5.0
SHORT_N_DEMOS = 1


def short_mode() -> bool:
    """True when ``FMIL_NOTEBOOK_SHORT`` is set to 1 / true / yes / on."""
    return os.environ.get(SHORT_ENV, "").strip().lower() in ("1", "true", "yes", "on")


def sized_scenario(scenario: Scenario | None = None, n_demos: int | None = None) -> Scenario:
    """``scenario`` (default: the packaged default) with short demonstrations in short mode.

    In short mode the drawing takes ``SHORT_DURATION_S`` and ``n_demos`` (default
    ``SHORT_N_DEMOS``) recordings are demonstrated; otherwise ``n_demos`` (if given) is the only
    change.  The scenario is modified in place and returned.
    """
    s = default_scenario() if scenario is None else scenario
    if short_mode():
        s.demonstration.duration_s = SHORT_DURATION_S
        s.demonstration.n_demos = SHORT_N_DEMOS if n_demos is None else n_demos
    elif n_demos is not None:
        s.demonstration.n_demos = n_demos
    return s


def connections(diagram) -> list[str]:
    """The diagram's wiring, one ``source.output -> destination.input`` line per connection."""
    lines = []
    for (dst, i), (src, o) in diagram.connection_map().items():
        lines.append(
            f"{src.get_name()}.{src.get_output_port(o).get_name()} -> "
            f"{dst.get_name()}.{dst.get_input_port(i).get_name()}"
        )
    return sorted(lines)


def render_svg(diagram, max_depth: int = 1) -> str | None:
    """The diagram as SVG text, rendered by Graphviz ``dot``; None when ``dot`` is missing."""
    dot = shutil.which("dot")
    if dot is None:
        return None
    graph = diagram.GetGraphvizString(max_depth=max_depth)
    result = subprocess.run(
        [dot, "-Tsvg"], input=graph.encode(), capture_output=True, check=True, timeout=60
    )
    return result.stdout.decode()


def show_diagram(diagram, max_depth: int = 1) -> None:
    """Display the diagram in a notebook: an SVG when Graphviz ``dot`` is installed, else its
    subsystems and connections as text (with a note)."""
    svg = render_svg(diagram, max_depth)
    if svg is not None:
        from IPython.display import SVG, display

        display(SVG(svg))
        return
    print(
        "(Graphviz 'dot' is not installed, so the diagram is listed as text; install the "
        "Debian package 'graphviz' to see it drawn.)"
    )
    print(f"diagram {diagram.get_name()!r}, subsystems:")
    for system in diagram.GetSystems():
        print(f"  {system.get_name()}  [{type(system).__name__}]")
    print("connections:")
    for line in connections(diagram):
        print(f"  {line}")


def start_meshcat():
    """A live Meshcat viewer bound to localhost, or None in short mode or when it cannot start."""
    if short_mode():
        return None
    try:
        from pydrake.geometry import Meshcat, MeshcatParams

        meshcat = Meshcat(MeshcatParams(host="localhost"))
    except Exception as e:  # noqa: BLE001 (a viewer is optional)
        print(f"Meshcat not available ({e}); continuing without the 3-D view.")
        return None
    print(f"Meshcat: open {meshcat.web_url()} in a browser.")
    return meshcat
