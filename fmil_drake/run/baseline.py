"""The press baseline's job (``fmil-drake press``): check the press before simulating, simulate
it (:mod:`fmil_drake.diagrams.press`), judge it and write its run folder.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ..diagrams.press import PressResult, press_metrics, press_plan, simulate_press
from ..io.scenario import Scenario
from ..world.posture import start_posture
from ..world.scene import make_plant_model
from .plots import plot_press


def check_press(scenario: Scenario) -> None:
    """The press's scene checks before simulating: its set-point path (start pose, approach,
    press) against the surface and the obstacles, and the pressing torque at the press pose.
    Raises :class:`~fmil_drake.world.scene_checks.SceneCheckError` (exit 2)."""
    from ..errors import UnreachableError
    from ..io.scenario import scenario_label
    from ..world.scene_checks import Finding, SceneCheckError, SceneProbe, check_path, torque_check

    probe = SceneProbe(scenario.cell())
    model = make_plant_model(scenario.cell())
    label = scenario_label(scenario)
    try:
        q_traj, _, q_press = press_plan(scenario, probe.scene, model)
    except UnreachableError as e:
        # The press's set-point lies goal / stiffness into the board: with the board's centre
        # itself within reach, it is the force that puts it out of reach (a 1e6 N press).
        from ..world.kinematics import tip_reachable

        field, why = "board.center", "the press is out of the UR5's reach"
        if tip_reachable(
            model,
            model.GetFrameByName("tool_tip"),
            scenario.board.center,
            scenario.board_normal,
            start_posture(scenario.teaching_slice()),
        ):
            field = "force.goal_N"
            why = (
                f"pressing {scenario.force.goal_N:g} N puts the press's set-point out of "
                "the UR5's reach (it lies the force over the contact stiffness into the "
                "board)"
            )
        raise SceneCheckError(label, [Finding("reachability", field, f"{why}: {e}")]) from None
    t = np.arange(0.0, q_traj.end_time(), scenario.checks.path_stride_s)
    q = np.array([q_traj.value(x).ravel() for x in t])
    cfg = scenario.checks
    findings = check_path(
        probe,
        t[:1],
        q[:1],
        what="at the start pose",
        d_min=0.0,
        surface_clearance=cfg.surface_clearance_m,
        stride_s=cfg.path_stride_s,
    )
    findings += check_path(
        probe,
        t,
        q,
        what="along the press",
        d_min=scenario.d_min_m,
        surface_clearance=cfg.surface_clearance_m,
        stride_s=cfg.path_stride_s,
    )
    names = [
        model.get_joint(j).name()
        for j in model.GetJointIndices()
        if model.get_joint(j).num_positions() == 1
    ]
    zero = np.zeros((1, len(q_press)))
    findings += torque_check(
        model,
        model.GetFrameByName("tool_tip"),
        t[-1:],
        q_press[None],
        zero,
        zero,
        scenario.force.goal_N * probe.scene.board_normal[None],
        model.GetEffortUpperLimits(),
        cfg.torque_fraction,
        what=f"pressing {scenario.force.goal_N:g} N at the press pose",
        field="force.goal_N",
        joint_names=names,
    )
    if findings:
        raise SceneCheckError(label, findings)


def press_failures(scenario: Scenario, r: PressResult, metrics: dict) -> list[dict]:
    """The press's verdict: no contact but the tool tip's (the contact watch), the force
    reached within max(1 N, 10 %) of the command, contact held after the touch."""
    from ..world.scene_checks import SceneProbe, contact_events
    from .verdict import contact_failures, failure

    cfg = scenario.checks
    n = r.state.shape[1] // 2
    events = contact_events(
        SceneProbe(scenario.cell()), r.t, r.state[:, :n], stride_s=cfg.path_stride_s
    )
    metrics["unintended_contacts"] = [{"phase": "press", **e.as_dict()} for e in events]
    out = contact_failures(events, "press")
    limit = max(cfg.force_rmse_floor_N, cfg.force_rmse_fraction * r.commanded_force)
    err = abs(metrics["contact_force_N"] - r.commanded_force)
    if not err <= limit:
        out.append(
            failure(
                "force_tracking",
                err,
                limit,
                f"the held contact force is {metrics['contact_force_N']:.2f} N, "
                f"commanded {r.commanded_force:g} N",
                r.t[-1],
            )
        )
    frac = metrics["contact_fraction_after_touch"]
    if frac < cfg.min_contact_fraction:
        out.append(
            failure(
                "contact_lost",
                frac,
                cfg.min_contact_fraction,
                f"the tool touched the surface for only {frac * 100:.0f} % of the "
                "press after the touch",
                r.touch_time,
            )
        )
    return out


def run_press_job(scenario: Scenario, out_dir: Path) -> dict:
    """Check, simulate the press and judge it; write ``metrics.json`` (with ``status`` and
    ``failures``), ``press_log.npz`` and ``contact_force.png`` into a
    :class:`~fmil_drake.io.run_folder.RunFolder`."""
    from ..io.run_folder import RunFolder
    from ..io.typed_yaml import to_dict

    folder = RunFolder(out_dir)
    check_press(scenario)
    with folder as work:
        r = simulate_press(scenario)
        metrics = press_metrics(r)
        failures = press_failures(scenario, r, metrics)
        metrics["status"] = "failed" if failures else "ok"
        metrics["failures"] = failures
        np.savez(
            work / "press_log.npz", t=r.t, state=r.state, truth=r.truth, commanded=r.commanded
        )
        (work / "metrics.json").write_text(json.dumps(metrics, indent=2) + "\n")
        plot_press(r.t, r.commanded, r.truth[:, 3], work / "contact_force.png")
        folder.commit(metrics["status"], to_dict(scenario))
    return metrics
