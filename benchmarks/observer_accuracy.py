"""Accuracy figures of the momentum observer (docs/RESULTS.md, issue 3).

    .venv/bin/python benchmarks/observer_accuracy.py

1. 10 N step at the pen tip (ExternallyAppliedSpatialForce), arm held in free space:
   steady-state error and the 63 % rise time against 1/k.
2. Free motion, no contact: max |estimated external torque| per joint, both discretizations.
Reuses the test harness (tests/test_momentum_observer.py) so the numbers are the tests' own.
"""

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
import conftest  # noqa: E402,F401

from pydrake.trajectories import PiecewisePolynomial  # noqa: E402
from test_momentum_observer import free_pose, held_arm_diagram, run  # noqa: E402

from fmil_drake.io.scenario import default_scenario  # noqa: E402

s = default_scenario()
q0 = free_pose(s)
F = np.array([10.0, 0.0, 0.0])
out = run(
    *held_arm_diagram(
        s,
        PiecewisePolynomial.ZeroOrderHold([0, 5], np.column_stack([q0, q0])),
        tip_force=F,
        t_on=0.2,
    ),
    1.5,
)
t, est = out["t"], out["F"]
err = np.linalg.norm(est[t > 1.2] - F, axis=1)
proj = est @ F / (F @ F)
t63 = t[np.argmax((t > 0.2) & (proj >= 1 - np.exp(-1)))] - 0.2
print(
    f"step 10 N: steady-state error max {err.max():.2e} N, 63% rise {t63 * 1e3:.1f} ms "
    f"(1/k = {1e3 / s.observer.gains[0]:.1f} ms)"
)
for integration in ("trapezoidal", "euler"):
    s.observer.integration = integration
    times = np.linspace(0.0, 3.0, 61)
    amp = np.array([0.25, 0.2, 0.25, 0.4, 0.4, 0.6])
    knots = (
        q0[:, None]
        + amp[:, None]
        * np.sin(2 * np.pi * times / 1.5)[None, :]
        * np.sin(np.pi * times / 3.0)[None, :]
    )
    traj = PiecewisePolynomial.CubicShapePreserving(times, knots, zero_end_point_derivatives=True)
    out = run(*held_arm_diagram(s, traj), 3.0)
    print(
        f"free motion ({integration}): max |r| per joint "
        f"{np.array2string(np.abs(out['r']).max(axis=0), precision=4)} N m, "
        f"max joint speed {np.abs(out['x'][:, 6:]).max():.2f} rad/s"
    )
