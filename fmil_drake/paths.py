"""Where the package's data lives, from a source tree or an installed wheel.

``models/`` is a Drake package (it has a ``package.xml`` named ``fmil_drake_models``).  From a
source checkout (including an editable install) it is the ``models/`` folder at the repository
root; in a wheel it is installed as the data-only package ``fmil_drake_models``.
"""

from __future__ import annotations

import importlib.util
from functools import cache
from pathlib import Path

MODELS_PACKAGE = "fmil_drake_models"
_SOURCE_MODELS = Path(__file__).resolve().parents[1] / "models"


@cache
def models_dir() -> Path:
    """The directory holding ``package.xml`` of the ``fmil_drake_models`` Drake package."""
    if (_SOURCE_MODELS / "package.xml").is_file():
        return _SOURCE_MODELS
    spec = importlib.util.find_spec(MODELS_PACKAGE)
    if spec is not None and spec.submodule_search_locations:
        for location in spec.submodule_search_locations:
            if (Path(location) / "package.xml").is_file():
                return Path(location)
    raise FileNotFoundError(
        f"cannot find the {MODELS_PACKAGE} Drake package (models/package.xml); "
        "reinstall fmil-drake"
    )


def scenarios_dir() -> Path:
    """The packaged scenario files (``default.yaml`` and friends)."""
    return Path(__file__).resolve().parent / "scenarios"


def model_url(relative: str) -> str:
    """``package://`` URL of a file inside the models package, e.g. ``ur5/ur5.urdf``."""
    return f"package://{MODELS_PACKAGE}/{relative}"
