"""The identified model file (``fmil-drake identify``'s ``friction_model.json``): read and
checked before anything simulates.

The file is what the observer compensates with, so a file that is truncated, of another
schema, or identified under another sensing profile or control period must be refused with
its name and the reason, not fail later inside the observer.  The same reader checks the
identification cache (:func:`fmil_drake.world.identification.identified_model`), which is
rebuilt when it does not pass.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

from ..errors import InputError

#: The friction model's terms (fmil_drake.world.sensing.FrictionModel), one number per joint.
FRICTION_TERMS = ("viscous", "a", "b", "va", "vb", "offset")


def _numbers(where: str, value, n: int) -> list[float]:
    if (
        not isinstance(value, list)
        or len(value) != n
        or not all(
            isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
            for v in value
        )
    ):
        raise InputError(f"{where}: expected {n} finite numbers")
    return value


def check_model_data(data, joints: int = 6) -> dict:
    """``data`` if it has the identified model's schema; raises :class:`InputError` naming
    the first field at fault (without the file: the caller adds it)."""
    if not isinstance(data, dict):
        raise InputError("expected a JSON object (fmil-drake identify's friction_model.json)")
    friction = data.get("friction")
    if not isinstance(friction, dict):
        raise InputError("friction: missing (not an identified model file)")
    for term in FRICTION_TERMS:
        if term not in friction:
            raise InputError(f"friction.{term}: missing")
        values = _numbers(f"friction.{term}", friction[term], joints)
        if term in ("va", "vb") and not all(v > 0 for v in values):
            raise InputError(f"friction.{term}: the linear zones must be positive")
    links = data.get("links", {})
    if not isinstance(links, dict):
        raise InputError("links: expected a mapping of link corrections")
    for name, corr in links.items():  # [dm, d(m c) x, y, z] per link
        _numbers(f"links.{name}", corr, 4)
    contact = data.get("contact")
    if contact is not None:
        k = contact.get("stiffness_N_per_m") if isinstance(contact, dict) else None
        if not isinstance(k, (int, float)) or isinstance(k, bool) or not k > 0:
            raise InputError("contact.stiffness_N_per_m: expected a positive number")
    return data


def read_model_file(path, profile: str | None = None) -> dict:
    """The identified model in ``path``, checked (:func:`check_model_data`), and, given the
    scenario's sensing ``profile``, identified under it (another profile's friction and
    model errors are another robot's).  Raises :class:`InputError` starting with the file's
    path."""
    path = Path(path)
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise InputError(f"{path}: not found") from None
    except (OSError, UnicodeDecodeError) as e:
        raise InputError(f"{path}: unreadable ({e})") from None
    except json.JSONDecodeError as e:
        raise InputError(
            f"{path}: not JSON (line {e.lineno}: {e.msg}); identify again "
            "with `fmil-drake identify`"
        ) from None
    try:
        check_model_data(data)
    except InputError as e:
        raise InputError(f"{path}: {e}") from None
    found = data.get("sensing_profile")
    if profile is not None and found is not None and found != profile:
        raise InputError(
            f"{path}: identified under sensing.profile {found!r}, the scenario's "
            f"is {profile!r} (identify under it)"
        )
    return data
