"""Identification from the data alone, measured against the simulated plant's friction.

    PYTHONPATH=. .venv/bin/python benchmarks/bench_identification.py [--odd]
        [--frequencies 0.22 0.46 0.82] [--duration 20] [--reproduce SKILL.npz]

Runs the free-space excitation on the default scenario (``--odd``: a plant whose friction no
catalogue holds: viscous 1.4x, Coulomb 1.3x, a 0.3 rad/s Stribeck speed with ratio 0.6) and
the fit, then prints per joint the fitted over the true viscous coefficient, Coulomb level
and Stribeck speed, and the friction curve's largest error over the speeds the excitation
covered (over the Coulomb level).  The true friction is read for this comparison only.
``--reproduce`` then identifies the whole model (press test included) and reproduces the
given skill with it (``sensing.friction_model_file``): the force and estimate errors
docs/RESULTS.md ("Identification from the data alone") compares.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--odd", action="store_true", help="a friction no catalogue holds")
    ap.add_argument(
        "--frequencies",
        type=float,
        nargs="+",
        default=None,
        help="the excitation's frequencies (Hz; default: the scenario's)",
    )
    ap.add_argument("--duration", type=float, default=None, help="excitation time (s)")
    ap.add_argument(
        "--reproduce",
        default=None,
        metavar="SKILL.npz",
        help="reproduce this skill with the identified model",
    )
    args = ap.parse_args()
    sys.path.insert(0, str(ROOT))
    sys.path.insert(0, str(ROOT / "tests"))
    import conftest  # noqa: F401  (offline Drake cache, as in the tests)

    import numpy as np

    from fmil_drake.io.scenario import default_scenario
    from fmil_drake.world import identification as ident
    from fmil_drake.world.scene import make_plant_model
    from fmil_drake.world.sensing import simulated_friction, start_mass_diagonal

    s = default_scenario()
    if args.odd:
        base = s.sensing_parameters
        s.sensing.viscous_friction = [1.4 * x for x in base.viscous_friction]
        s.sensing.coulomb_friction = [1.3 * x for x in base.coulomb_friction]
        s.sensing.stribeck_velocity_rad_s = 0.3
        s.sensing.stribeck_ratio = 0.6
    if args.frequencies:
        s.identification.frequencies_hz = list(args.frequencies)
    if args.duration:
        s.identification.duration_s = args.duration
    t0 = time.perf_counter()
    t, data, obs = ident.record_excitation(s.identification_slice(), s.identification)
    t1 = time.perf_counter()
    result = ident.fit(s.identification_slice(), s.identification, t, data, obs)
    t2 = time.perf_counter()
    f = result.friction
    true = simulated_friction(
        s.sensing_parameters,
        start_mass_diagonal(make_plant_model(s.cell()), s.robot.q0),
        s.simulation.time_step,
    )
    v = np.linspace(-1.0, 1.0, 401)[:, None] * result.covered_speed
    out = {
        "excitation_s": t1 - t0,
        "fit_s": t2 - t1,
        "viscous_ratio": (f.viscous / true.viscous).tolist(),
        "coulomb_ratio": ((f.a + f.b) / (true.a + true.b)).tolist(),
        "stribeck_speed_ratio": (f.vb / true.vb).tolist(),
        "curve_error_over_coulomb": (
            np.abs(f.torque(v) - true.torque(v)).max(axis=0) / (true.a + true.b)
        ).tolist(),
        "covered_speed_rad_s": result.covered_speed.tolist(),
        "rms_residual_Nm": result.rms_residual.tolist(),
    }
    for key, values in out.items():
        text = (
            f"{values:.2f}" if isinstance(values, float) else " ".join(f"{x:7.3f}" for x in values)
        )
        print(f"{key:26s} {text}")
    if args.reproduce:
        from fmil_drake.learning import ForceMotionSkill
        from fmil_drake.run import pipeline

        with tempfile.TemporaryDirectory() as tmp:
            model = Path(tmp) / "friction_model.json"
            model.write_text(json.dumps(ident.identify_model(s.identification_slice())))
            s.sensing.friction_model_file = str(model)
            m = pipeline.reproduce(s, ForceMotionSkill.load(args.reproduce)).metrics
        out["reproduction"] = {
            k: m[k]
            for k in (
                "status",
                "force_tracking_rmse_N",
                "reproduction_force_estimate_rmse_N",
                "joint_tracking_error_max_rad",
                "contact_fraction",
            )
        }
        print("reproduction", out["reproduction"])
    print(json.dumps(out))


if __name__ == "__main__":
    main()
