"""The package's error hierarchy.

``InputError`` is anything the *user* got wrong (a scenario file, a demonstration file, a skill
file, an argument).  The command line maps it to exit status 2 with one line on stderr and no
traceback; every other exception is a bug or a failure and exits 1.
"""

from __future__ import annotations


class FmilError(Exception):
    """Base class of the package's own errors."""


class InputError(FmilError, ValueError):
    """Bad user input: the message names the file and the field or value at fault."""


class UnreachableError(FmilError):
    """A requested tip pose or path cannot be reached by the robot (names where it fails)."""


class DrakeSetupError(FmilError):
    """Drake itself cannot start as configured (its environment, not the user's files)."""
