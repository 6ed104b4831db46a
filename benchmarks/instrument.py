"""What the step benchmarks share: exclusive per-method timing of the Python systems, and
loading ``fmil_drake`` from another checkout for side-by-side runs.

Nothing here imports ``fmil_drake`` or pydrake at import time, so a benchmark can choose
the checkout first (:func:`use_source`) and pass the classes in.
"""

from __future__ import annotations

import functools
import inspect
import os
import pkgutil
import sys
import time
from collections import defaultdict
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def use_source(source: str | Path):
    """Import ``fmil_drake`` from the checkout ``source`` (with the tests' offline Drake
    cache); refuses one that comes from elsewhere.  Returns the package."""
    source = Path(source).resolve()
    sys.path.insert(0, str(source))
    sys.path.insert(0, str(ROOT / "tests"))
    os.environ.setdefault("DRAKE_ALLOW_NETWORK", "none")
    import conftest  # noqa: F401  (offline Drake cache, as in the tests)

    import fmil_drake

    if not Path(fmil_drake.__file__).resolve().is_relative_to(source):
        raise SystemExit(f"fmil_drake came from {fmil_drake.__file__}, not {source}")
    return fmil_drake


class Instrument:
    """Exclusive thread-CPU time of wrapped methods and port evaluations (a timing stack):
    each entry's own time, without the wrapped calls it made.  ``time`` and ``calls`` are
    keyed by ``(kind, name, method)``."""

    def __init__(self):
        self.time = defaultdict(float)
        self.calls = defaultdict(int)
        self._stack: list[float] = []
        self._names: dict[int, tuple[object, tuple]] = {}
        self._undo: list[tuple[type, str, object]] = []

    def clear(self) -> None:
        """Forget the times, the calls and the names (a system is named after it is built)."""
        self.time.clear()
        self.calls.clear()
        self._names.clear()

    def _key(self, obj, make):
        hit = self._names.get(id(obj))
        if hit is None:
            hit = self._names[id(obj)] = (obj, make(obj))  # obj kept: ids stay unique
        return hit[1]

    def _timed(self, fn, label):
        stack, clock = self._stack, time.thread_time

        @functools.wraps(fn)
        def wrapper(obj, *args, **kwargs):
            t0 = clock()
            stack.append(0.0)
            try:
                return fn(obj, *args, **kwargs)
            finally:
                elapsed = clock() - t0
                key = self._key(obj, label) + (fn.__name__,)
                self.time[key] += elapsed - stack.pop()
                self.calls[key] += 1
                if stack:
                    stack[-1] += elapsed

        return wrapper

    def patch(self, cls, name, label):
        fn = cls.__dict__[name]
        self._undo.append((cls, name, fn))
        setattr(cls, name, self._timed(fn, label))

    def install(self, package, LeafSystem, InputPort, extra=()):
        """Wrap every method of every LeafSystem subclass defined in ``package``, every
        ``InputPort.Eval``, and each ``(cls, method name, label)`` of ``extra``."""
        for m in pkgutil.walk_packages(package.__path__, package.__name__ + "."):
            if ".notebooks" not in m.name:
                __import__(m.name)
        todo, seen = [LeafSystem], set()
        while todo:
            for sub in todo.pop().__subclasses__():
                if sub in seen:
                    continue
                seen.add(sub)
                todo.append(sub)
                if not sub.__module__.startswith(package.__name__):
                    continue
                for name, fn in list(sub.__dict__.items()):
                    if inspect.isfunction(fn) and not name.startswith("__"):
                        self.patch(sub, name, lambda s: ("system", s.get_name()))
        for cls, name, label in extra:
            self.patch(cls, name, label)
        self.patch(
            InputPort, "Eval", lambda p: ("port", f"{p.get_system().get_name()}.{p.get_name()}")
        )

    def remove(self):
        for cls, name, fn in reversed(self._undo):
            setattr(cls, name, fn)
