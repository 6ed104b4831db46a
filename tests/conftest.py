"""Shared test set-up: Drake without network, fixtures for the scenario and the models.

``DRAKE_ALLOW_NETWORK=none`` makes any attempt to download a remote package fail at once.  In
the Drake 1.51 wheel, however, *constructing* a ``Parser`` registers the remote
``drake_models`` package and fails fast when it is neither downloadable nor in Drake's download
cache.  The tests therefore point Drake's cache (``XDG_CACHE_HOME``) at a private temporary
directory holding an *empty* ``drake_models`` entry: a ``Parser`` can be built, and any
``package://drake_models/...`` URL fails immediately with "file not found".  The user's real
cache is never touched.  This project's own models never use ``drake_models``.
"""
from __future__ import annotations

import atexit
import hashlib
import json
import os
import shutil
import tempfile
from pathlib import Path

import pydrake


def _offline_drake_cache() -> str:
    spec = Path(pydrake.__file__).parent / "share/drake/multibody/parsing/drake_models.json"
    params = json.loads(spec.read_text())
    strip = hashlib.sha256(params.get("strip_prefix", "").encode()).hexdigest()
    root = tempfile.mkdtemp(prefix="fmil-drake-offline-cache-")
    atexit.register(shutil.rmtree, root, ignore_errors=True)
    (Path(root) / "drake" / "package_map" / f"{params['sha256']}-{strip}").mkdir(parents=True)
    return root


os.environ["DRAKE_ALLOW_NETWORK"] = "none"
os.environ["XDG_CACHE_HOME"] = _offline_drake_cache()
os.environ.setdefault("MPLBACKEND", "Agg")

import pytest  # noqa: E402

from fmil_drake.scenario import default_scenario  # noqa: E402


@pytest.fixture
def scenario():
    """A fresh copy of the packaged default scenario."""
    return default_scenario()
