"""The package's layers (docs/DESIGN.md, "Layout"): every import points down, none in a circle.

Each module of ``fmil_drake`` is parsed with ``ast`` and every ``import`` / ``from ... import``
in it (at the top and inside functions, relative and absolute) is mapped to the module it
names.  Importing a module also runs its packages' ``__init__``, so those count as imported
too.  The one way up the layers that this walk does not see, and that is allowed, is the task
registry loading the built-in task modules by name (``importlib``, like a plug-in entry point).
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "fmil_drake"

#: Bottom to top.  A module belongs to the first entry whose prefix names it (longest first).
LAYERS = [
    ("foundation", ["fmil_drake", "fmil_drake.errors", "fmil_drake.paths", "fmil_drake.geometry"]),
    ("learning", ["fmil_drake.learning"]),
    ("systems", ["fmil_drake.systems"]),
    ("task interface", ["fmil_drake.tasks", "fmil_drake.tasks.base", "fmil_drake.tasks.registry"]),
    ("io", ["fmil_drake.io"]),
    ("world", ["fmil_drake.world"]),
    ("diagrams", ["fmil_drake.diagrams"]),
    (
        "tasks",
        ["fmil_drake.tasks.drawing", "fmil_drake.tasks.cleaning", "fmil_drake.tasks.plugging"],
    ),
    ("run", ["fmil_drake.run"]),
    ("trials", ["fmil_drake.trials"]),
    ("app", ["fmil_drake.app", "fmil_drake.__main__"]),
    # The contract's old module names (shared/CONTRACT.md): re-exports for users, above all.
    ("contract shims", ["fmil_drake.scenario", "fmil_drake.pipeline"]),
]
SHIMS = ("fmil_drake.scenario", "fmil_drake.pipeline")


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(PACKAGE.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def modules() -> dict[str, Path]:
    return {_module_name(p): p for p in sorted(PACKAGE.rglob("*.py"))}


def layer_of(module: str) -> int:
    """The index in :data:`LAYERS` of ``module``'s layer (exact names first, then the longest
    package prefix)."""
    best, best_len = None, -1
    for i, (_, prefixes) in enumerate(LAYERS):
        for prefix in prefixes:
            exact = module == prefix
            inside = module.startswith(prefix + ".") and prefix != "fmil_drake"
            if (exact or inside) and (len(prefix) + exact) > best_len:
                best, best_len = i, len(prefix) + exact
    if best is None:
        raise AssertionError(f"{module}: in no layer of tests/test_layout.py; add it")
    return best


def imports_of(module: str, path: Path, known: set[str]) -> list[tuple[str, int]]:
    """``(imported fmil_drake module, line)`` for every import statement in ``path``."""
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    found = []
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - (node.level - 1)]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            # `from pkg import module` names a module; `from module import name` its module.
            targets = [
                f"{target}.{a.name}" if f"{target}.{a.name}" in known else target
                for a in node.names
            ]
        else:
            continue
        for target in targets:
            if target == "fmil_drake" or target.startswith("fmil_drake."):
                found.append((target, node.lineno))
    return found


def import_graph() -> dict[str, set[str]]:
    """Module -> the package modules importing it runs (named ones and their packages)."""
    mods = modules()
    known = set(mods)
    graph: dict[str, set[str]] = {m: set() for m in mods}
    for module, path in mods.items():
        for target, _ in imports_of(module, path, known):
            assert target in known, f"{module} imports {target}, which is not a module"
            parts = target.split(".")
            for n in range(1, len(parts) + 1):
                ancestor = ".".join(parts[:n])
                if ancestor != module and not module.startswith(ancestor + "."):
                    graph[module].add(ancestor)
    return graph


def back_arrows() -> list[str]:
    mods = modules()
    known = set(mods)
    out = []
    for module, path in mods.items():
        mine = layer_of(module)
        for target, line in imports_of(module, path, known):
            parts = target.split(".")
            # The module named, then the packages whose __init__ importing it runs.
            for n in range(len(parts), 0, -1):
                ancestor = ".".join(parts[:n])
                if ancestor == module or module.startswith(ancestor + "."):
                    continue
                if layer_of(ancestor) > mine:
                    out.append(
                        f"{path.relative_to(PACKAGE.parent)}:{line}: {module} "
                        f"({LAYERS[mine][0]}) imports {ancestor} "
                        f"({LAYERS[layer_of(ancestor)][0]})"
                    )
                    break
    return sorted(set(out))


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components with more than one module (Tarjan)."""
    index, low, stack, on, out = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                out.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def test_every_module_has_a_layer():
    for module in modules():
        layer_of(module)


def test_imports_point_down_the_layers():
    arrows = back_arrows()
    assert not arrows, "imports up the layers:\n" + "\n".join(arrows)


def test_the_import_graph_has_no_cycle():
    found = cycles(import_graph())
    assert not found, "import cycles:\n" + "\n".join(" <-> ".join(c) for c in found)


def test_nothing_in_the_package_imports_the_contract_shims():
    graph = import_graph()
    users = sorted(m for m, targets in graph.items() if targets & set(SHIMS))
    assert not users, f"import fmil_drake.io.scenario / fmil_drake.run.pipeline instead: {users}"


def test_learning_imports_no_drake():
    for path in sorted((PACKAGE / "learning").rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text())):
            names = (
                [a.name for a in node.names]
                if isinstance(node, ast.Import)
                else [node.module or ""]
                if isinstance(node, ast.ImportFrom)
                else []
            )
            assert not any(n == "pydrake" or n.startswith("pydrake.") for n in names), (
                f"{path.name}:{node.lineno} imports pydrake"
            )


def test_learning_and_geometry_need_only_numpy_and_scipy():
    """``fmil_drake/learning/`` and ``fmil_drake/geometry.py`` import the standard library,
    numpy, scipy, numba (the generation's compiled loops, ``learning/_kernels.py``) and
    (learning) each other only: would catch a pydrake, matplotlib or ``fmil_drake.systems``
    import creeping into the math (at the top or inside a function)."""
    import sys

    allowed = {"numpy", "scipy", "numba", "fmil_drake"} | set(sys.stdlib_module_names)
    mods = modules()
    known = set(mods)
    for module, path in mods.items():
        if not (module.startswith("fmil_drake.learning") or module == "fmil_drake.geometry"):
            continue
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and not node.level:
                names = [node.module or ""]
            else:
                continue
            for name in names:
                assert name.split(".")[0] in allowed, f"{path.name}:{node.lineno} imports {name}"
        for target, line in imports_of(module, path, known):  # the package's own modules
            ok = module != "fmil_drake.geometry" and target.startswith("fmil_drake.learning")
            assert ok, f"{path.name}:{line} imports {target}"


def test_the_split_modules_keep_their_old_import_paths():
    """The names that moved out of ``learning/skill.py``, ``systems/rbfnn_controller.py`` and
    ``io/scenario.py`` (docs/DESIGN.md, "Layout") are the same objects at their old paths:
    would catch a dropped re-export, or a copy left behind that drifts."""
    from fmil_drake import geometry
    from fmil_drake.io import scenario
    from fmil_drake.learning import rbf_network, skill
    from fmil_drake.learning.skill import _file
    from fmil_drake.systems import (
        rbfnn_barrier,
        rbfnn_config,
        rbfnn_controller,
        rbfnn_gains,
        state_predictor,
    )

    for name in ("SkillFileError", "SKILL_FILE_FORMAT", "SKILL_FILE_VERSION"):
        assert getattr(skill, name) is getattr(_file, name)
    moved = {
        rbf_network: ["RBFNetwork"],
        rbfnn_config: rbfnn_config.__all__,
        rbfnn_gains: rbfnn_gains.__all__,
        rbfnn_barrier: rbfnn_barrier.__all__,
        state_predictor: state_predictor.__all__,
    }
    for home, names in moved.items():
        for name in names:
            assert getattr(rbfnn_controller, name) is getattr(home, name), name
            assert name in rbfnn_controller.__all__, name
    assert scenario.COVER_SPLITS is geometry.COVER_SPLITS


def test_the_contract_names_still_work():
    from fmil_drake import learning, pipeline, scenario
    from fmil_drake.io.scenario import load_scenario
    from fmil_drake.run.pipeline import run

    assert scenario.load_scenario is load_scenario
    assert pipeline.run is run
    assert learning.DMP and learning.BroadLearningSystem


@pytest.mark.parametrize(
    "source, expected",
    [
        ("from ..run.pipeline import run\n", "imports fmil_drake.run.pipeline (run)"),
        ("def f():\n    from fmil_drake.app import cli\n", "imports fmil_drake.app.cli (app)"),
    ],
)
def test_a_back_arrow_is_found(tmp_path, monkeypatch, source, expected):
    """The check itself: a world module that imports the run (at the top or in a function)."""
    import shutil

    copy = tmp_path / "fmil_drake"
    shutil.copytree(PACKAGE, copy, ignore=shutil.ignore_patterns("__pycache__"))
    (copy / "world" / "scene.py").write_text((copy / "world" / "scene.py").read_text() + source)
    monkeypatch.setitem(globals(), "PACKAGE", copy)
    arrows = back_arrows()
    assert any("fmil_drake.world.scene (world) " + expected in a for a in arrows), arrows
    assert cycles(import_graph())


#: The layers whose functions get their own config or the resolved sections they use, never
#: the whole scenario (docs/DESIGN.md, "Layout").
SLICED = ("fmil_drake.learning", "fmil_drake.systems", "fmil_drake.world")


def whole_scenario_uses(source: str, where: str) -> list[str]:
    """``where:line`` for each function or method (or lambda) in ``source`` with a parameter
    named ``scenario`` or annotated ``Scenario``, and each import of the name ``Scenario``."""
    found = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda)):
            a = node.args
            for arg in a.posonlyargs + a.args + a.kwonlyargs + [a.vararg, a.kwarg]:
                if arg is None:
                    continue
                note = ast.unparse(arg.annotation) if arg.annotation is not None else ""
                note = note.replace("'", "").replace('"', "")
                if arg.arg == "scenario" or re.search(r"\bScenario\b", note):
                    found.append(f"{where}:{arg.lineno} parameter {arg.arg}: {note or '-'}")
        elif isinstance(node, ast.ImportFrom):
            if any(alias.name == "Scenario" for alias in node.names):
                found.append(f"{where}:{node.lineno} imports Scenario")
    return found


def test_no_function_below_the_diagrams_takes_the_whole_scenario():
    """Below ``diagrams/`` (the learning, the systems and the world) nothing takes the whole
    :class:`~fmil_drake.io.scenario.Scenario`: a parameter named ``scenario`` or annotated
    ``Scenario``, or an import of the name ``Scenario``, in any of their modules fails, named
    by module and line.  They get their own config or the resolved slices and sections they
    read (:class:`~fmil_drake.io.scenario.Cell` and its kin), so none can read a scenario
    property the load did not resolve, nor a section it was not given."""
    found = []
    for module, path in modules().items():
        if module.startswith(SLICED):
            found += whole_scenario_uses(path.read_text(), module)
    assert not found, "the whole scenario below the diagrams:\n" + "\n".join(found)


@pytest.mark.parametrize(
    "source, expected",
    [
        ("def f(scenario):\n    pass\n", "x:1 parameter scenario"),
        ("def f(s: 'Scenario'):\n    pass\n", "x:1 parameter s: Scenario"),
        ("def f(x, s: Scenario | None = None): ...\n", "x:1 parameter s: Scenario | None"),
        ("class A:\n    def m(self, *, s: io.Scenario = None): ...\n", "x:2 parameter s"),
        ("def f():\n    from ..io.scenario import Cell, Scenario\n", "x:2 imports Scenario"),
    ],
)
def test_a_whole_scenario_parameter_is_found(source, expected):
    """The check itself: each way a function can take the scenario is named with its line."""
    found = whole_scenario_uses(source, "x")
    assert any(f.startswith(expected) for f in found), found
    assert not whole_scenario_uses("def f(cell: Cell, scenarios=None): ...\n", "x")
