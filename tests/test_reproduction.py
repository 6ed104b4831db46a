"""System level: a learned skill reproduced on the whiteboard (paper Figs. 5, 6, 7, 10).

The variants reuse one skill learned from two shorter demonstrations (the properties they
check do not need 30 s drawings); the whole default scenario: test_default_scenario.py.
"""

import copy

import numpy as np
import pytest

from fmil_drake.io.scenario import default_scenario
from fmil_drake.run import pipeline

SHORT_S = 10.0


@pytest.fixture(scope="module")
def short():
    """The paper's comparisons (Figs. 5, 6, 7, 10) under the best-case sensing (``ideal``) at
    the 500 Hz rate; the real controllers' sensing: test_real_sensing_profiles."""
    s = default_scenario()
    s.sensing.profile = "ideal"
    s.control.period_s = 0.002
    s.demonstration.n_demos = 2
    s.demonstration.duration_s = SHORT_S
    demos = pipeline.demonstrate(s)
    skill, _ = pipeline.learn(s, demos)
    return s, skill


@pytest.fixture(scope="module")
def measured(short):
    """The short skill on a surface the user has measured (README, "Force control on an
    unknown surface"): the former fixed touch-down (5 mm standoff, 5 mm/s, 1.5 s approach)
    instead of the search across the whole stated uncertainty (about 11 s).  For the tests
    whose subject is not the touch-down; the default scenario, the force goals and the
    uncertain and tilted boards keep the derived approach."""
    s, skill = short
    s = copy.deepcopy(s)
    s.force_layer.standoff_m = 0.005
    s.force_layer.search_speed = 0.005
    s.reproduction.approach_s = 1.5
    return s, skill


@pytest.fixture(scope="module")
def refined(measured):
    """The measured-surface skill reproduced as it is (the paper's obstacles, the 2 ms
    period): one run for the tests that check different things of it (the obstacles'
    clearance, the 2 ms control period)."""
    return variant(measured)


@pytest.fixture(scope="module")
def e_series(measured):
    """The measured-surface skill under the e-series sensing at its own rate (latency
    compensation on, its default): one run for the profile's targets and the
    compensation's comparison."""
    s, skill = measured
    s = copy.deepcopy(s)
    s.sensing.profile = "e-series"
    s.control.period_s = None
    assert s.rbfnn_config.latency_compensation  # the profile's default
    return s, pipeline.reproduce(s, skill)


def variant(short, obstacles=True, check=True, ok=True, **changes):
    """The short skill reproduced with ``reproduction`` fields changed; its verdict must be
    ``ok`` unless ``ok=False``."""
    s, skill = short
    s = copy.deepcopy(s)
    if not obstacles:
        s.obstacles = []
    for key, value in changes.items():
        setattr(s.reproduction, key, value)
    rep = pipeline.reproduce(s, skill, check=check)
    if ok:
        assert rep.metrics["status"] == "ok", rep.metrics["failures"]
        # The logged torque is the saturated one: at the limit (ratio 1) it saturated.
        assert rep.metrics["max_torque_ratio"] < 1.0, rep.metrics
    return rep


def failed_checks(rep):
    return [f["check"] for f in rep.metrics["failures"]]


def hold(rep, lo=0.2, hi=0.8):
    """The middle of the drawing (away from the ramps)."""
    tl = rep.diagram.timeline
    t = rep.logs.t
    return (t >= tl.drawing_start + lo * tl.drawing_s) & (
        t <= tl.drawing_start + hi * tl.drawing_s
    )


@pytest.mark.parametrize("goal", [2.0, 5.0, 15.0, 40.0])
def test_force_follows_a_new_force_goal(short, goal):
    """Issue 23: light (2 N) to heavy (40 N) goals on the skill taught at 10 N."""
    rep = variant(short, force_goal_N=goal)
    m = rep.metrics
    assert m["force_tracking_rmse_N"] < max(0.5, 0.03 * goal), m  # 3 %: the touch-down
    # (0.989 at 2 and 5 N: the light touch lifts off for ~70 ms as the stroke starts, where
    # the surface estimate's first slopes come from a few mm of travel; docs/RESULTS.md)
    assert m["contact_fraction"] >= 0.98, m
    true = rep.logs.data["truth"][hold(rep), 3]
    assert abs(np.median(true) - goal) < 0.1 * goal


def test_a_light_force_keeps_contact_only_without_the_solvers_gliding(measured):
    """The 2 N drawing under Drake's ``sap`` approximation: the sliding pen glides on the
    solver's own force (docs/DESIGN.md, "Contact model"), the plant's contact force drops to
    zero for single steps and the run fails ``contact_lost``; the default ``lagged`` keeps
    contact (test_force_follows_a_new_force_goal)."""
    s, skill = measured
    s = copy.deepcopy(s)
    s.simulation.discrete_contact_approximation = "sap"
    s.reproduction.force_goal_N = 2.0
    rep = pipeline.reproduce(s, skill)
    assert "contact_lost" in failed_checks(rep), rep.metrics
    on = rep.logs.data["truth"][hold(rep)]
    assert np.mean(on[:, 3] <= 0.0) > 0.05  # whole steps with no contact force at all


def test_generalization_moved_and_scaled_drawing_keeps_shape_and_force(measured):
    """Paper Fig. 5: the drawing moved 4 cm on the board and scaled to 80 % (no obstacles, so
    that only the generalization changes the path)."""
    s, _ = measured
    base = variant(measured, obstacles=False)
    shift, k = np.array([0.04, -0.03]), 0.8
    moved = variant(measured, obstacles=False, shift_m=list(shift), scale=k)
    from fmil_drake.world.scene import board_pose

    c = np.asarray(s.board.center)
    R = board_pose(c, s.board_normal).rotation().matrix()
    offset = R[:, 0] * shift[0] + R[:, 1] * shift[1]
    # The shape: the moved path, mapped back, is the original one.
    back = (moved.tip[moved.drawing] - c - offset) / k + c
    assert np.linalg.norm(back - base.tip[base.drawing], axis=1).mean() < 2e-3
    assert (
        np.linalg.norm(moved.tip[moved.drawing].mean(0) - base.tip[base.drawing].mean(0)) > 0.04
    )  # and it really moved
    # The force profile: the same desired profile, tracked as well (the drawing's: the
    # approaches differ, the standoff follows the start point's distance from the centre).
    np.testing.assert_allclose(
        moved.diagram.generator.generated.force, base.diagram.generator.generated.force, atol=1e-9
    )
    assert moved.metrics["force_tracking_rmse_N"] < 0.5
    assert moved.metrics["tip_path_error_m"] < 2e-3


def test_obstacle_refinement_is_what_clears_the_obstacles(measured, refined):
    """Refined: d_min kept, verdict ok, and the avoidance stopped at the first node count
    that met the clearance.  Plain: the planned reproduction is refused before simulating
    (exit 2, naming the body and the obstacle); simulated anyway, its verdict fails d_min."""
    from fmil_drake.world.scene_checks import SceneCheckError

    s, _ = measured
    assert refined.metrics["min_obstacle_distance_m"] >= s.d_min_m, refined.metrics
    g = refined.diagram.generator.generated
    required = s.d_min_m + s.reproduction.clearance_margin_m
    met = [h.nodes for h in g.avoidance_history if h.metric >= required]
    assert refined.metrics["avoidance_enhancement_nodes"] == met[0]
    assert refined.metrics["enhancement_nodes"] == measured[1].enhancement_nodes  # the skill's
    with pytest.raises(
        SceneCheckError,
        match=r"obstacles\[0\]: pen holder comes within "
        r"\d+\.\d mm of obstacles\[0\] along the planned "
        r"reproduction at t = \d+\.\d\d s \(required 60 mm",
    ):
        variant(measured, obstacle_refinement=False)
    plain = variant(measured, obstacle_refinement=False, check=False, ok=False)
    assert plain.metrics["min_obstacle_distance_m"] < s.d_min_m, plain.metrics
    assert "d_min" in failed_checks(plain)


def test_adaptive_vs_conventional_rbfnn(measured):
    """Paper Fig. 6d, fairly (issue 12): with switching thresholds that do switch (derived from
    the ideal weights' norm), the adaptive controller's leak is on only briefly, and it tracks
    about as well as the conventional one at the default fixed leak (10/s) -- not clearly
    better: the earlier "adaptive beats conventional" compared no leak with a fixed one.
    The conventional's best leak from a sweep: docs/RESULTS.md (benchmarks/
    compare_controllers.py).  On the plain drawing: the comparison is of the controllers, not
    of the obstacles' detour.  With the force layer's drag feed-forward off: the pen's drag is
    then the disturbance the networks must learn (with it fed forward the adaptive weights
    stay below their thresholds and the leak never switches)."""
    s, skill = measured
    s = copy.deepcopy(s)
    s.force_layer.drag_compensation = False
    adaptive = variant((s, skill), obstacles=False, controller="adaptive")
    conventional = variant((s, skill), obstacles=False, controller="conventional")
    a = adaptive.metrics["joint_tracking_error_max_rad"]
    c = conventional.metrics["joint_tracking_error_max_rad"]
    print(
        f"max joint tracking error after 1 s: adaptive {a:.2e} rad, conventional {c:.2e} rad; "
        f"adaptive leak switches {adaptive.metrics['rbfnn_leak_switches']}"
    )
    assert sum(adaptive.metrics["rbfnn_leak_switches"]) > 0  # the thresholds switch
    assert max(adaptive.metrics["rbfnn_leak_on_fraction"]) < 0.5
    assert conventional.metrics["rbfnn_leak_on_fraction"] == [1.0] * 6
    assert a < 1.05 * c
    assert a < 1e-3  # in contact, at the 2 ms control period


@pytest.mark.parametrize("offset", [+0.005, -0.005])
def test_uncertain_surface(short, offset):
    """Paper Fig. 10 (cleaning): the board 5 mm nearer (+) or further (-) than the skill
    assumes.  Plain position control overshoots the force or loses contact; the sensorless
    force tracking keeps the force within 1 N of the profile."""
    ours = variant(short, board_offset_m=offset)
    plain = variant(short, board_offset_m=offset, force_control=False, ok=False)
    # Its verdict says so: pushed in, the force is far off and the arm saturates; short of
    # the board, the contact is lost.
    expected = {"force_tracking"} if offset > 0 else {"contact_lost", "force_tracking"}
    assert expected <= set(failed_checks(plain)), plain.metrics["failures"]
    h = hold(ours)
    desired = ours.diagram.generator.sample("force", ours.logs.t)
    err = np.abs(ours.logs.data["truth"][:, 3] - desired)
    assert err[h].max() < 1.0, err[h].max()
    assert ours.metrics["contact_fraction"] > 0.95
    # It draws the shape on the real board: in-plane on the path, the offset along the normal.
    assert ours.metrics["tip_path_in_plane_error_m"] < 1e-3
    assert ours.metrics["tip_path_error_m"] == pytest.approx(abs(offset), rel=0.1)
    if offset > 0:  # nearer: the position-controlled pen is pushed into the board until
        # the layer's protective stop halts it
        assert "protective_stop" in failed_checks(plain)
        assert plain.metrics["max_contact_force_N"] > 2 * ours.logs.data["truth"][h, 3].max()
    else:  # further: it never reaches the board
        assert plain.metrics["contact_fraction"] < 0.1


@pytest.mark.parametrize("period", [0.001, 0.002, 0.008])
def test_control_periods(measured, request, period):
    """The controller's rate is its own setting (the plant stays at 1 ms): at 1 kHz, at
    500 Hz (UR e-Series, the default) and at 125 Hz (CB3) the gains derive from the period
    and the reproduction's verdict is ok; the stages update once per period.  (At 2 ms,
    the measured fixture's own period: the ``refined`` run.)"""
    s, skill = measured
    s = copy.deepcopy(s)
    assert measured[0].control.period_s == 0.002
    s.control.period_s = period
    rep = request.getfixturevalue("refined") if period == 0.002 else pipeline.reproduce(s, skill)
    assert rep.metrics["status"] == "ok", rep.metrics["failures"]
    # 0.5 N at 1-2 ms; 1 N at 125 Hz (issue 12's CB3 target; 0.74 N measured)
    assert rep.metrics["force_tracking_rmse_N"] < (0.5 if period <= 0.002 else 1.0), rep.metrics
    # The controller's torque is held over the period: it changes at most once per period.
    tau = rep.logs.data["tau_applied"]
    steps = round(period / s.simulation.time_step)
    changed = np.flatnonzero(np.abs(np.diff(tau, axis=0)).max(axis=1) > 0)[1:]  # after t = 0
    assert len(changed) > 0.9 * len(tau) / steps and np.all(np.diff(changed) % steps == 0)


@pytest.mark.parametrize("profile", ["e-series", "cb3"])
def test_real_sensing_profiles(measured, request, profile):
    """The short skill on a measured surface, reproduced with a real UR controller's sensing
    (joint friction, current-based torque, encoders, noise, one period of latency, an
    observer model a few % off with identified friction): issue 12's targets where they are
    met (docs/RESULTS.md, "Sensing profiles").  On this 10 s skill under e-series: 0.41 N,
    contact 1.000, joints 0.85 mrad (the default scenario keeps issue 12's 1 mrad too:
    test_default_scenario_tracks_force_and_path).  CB3: force under 1.3 N, contact 0.99,
    joints under the verdict's 10 mrad."""
    s, skill = measured
    s = copy.deepcopy(s)
    s.sensing.profile = profile
    s.control.period_s = None  # the profile's rate
    if profile == "e-series":
        m = request.getfixturevalue("e_series")[1].metrics
    else:
        m = pipeline.reproduce(s, skill).metrics
    print(
        f"{profile}: force {m['force_tracking_rmse_N']:.2f} N, contact "
        f"{m['contact_fraction']:.4f}, tip {m['tip_path_error_m'] * 1e3:.2f} mm, joint "
        f"{m['joint_tracking_error_max_rad'] * 1e3:.2f} mrad, estimate "
        f"{m['reproduction_force_estimate_rmse_N']:.2f} N, leak switches "
        f"{m['rbfnn_leak_switches']}"
    )
    assert m["max_torque_ratio"] < 0.5, m
    if profile == "e-series":
        assert m["status"] == "ok", m["failures"]
        assert m["force_tracking_rmse_N"] <= 0.5, m
        assert m["contact_fraction"] >= 0.98, m  # 0.985 here (this skill), 0.998 default
        assert m["tip_path_error_m"] <= 2e-3, m
        assert m["joint_tracking_error_max_rad"] <= 1e-3, m  # issue 12's target
        assert m["reproduction_force_estimate_rmse_N"] <= 0.6, m
    else:
        assert m["tip_path_error_m"] <= 3e-3, m
        assert m["contact_fraction"] >= 0.99, m  # 0.996 here: the search is not stalled
        assert m["force_tracking_rmse_N"] < 1.3, m
        assert m["joint_tracking_error_max_rad"] <= 10e-3, m  # 17 mrad with the cut gains
        # The drag's feed-forward: mu found near the materials' 0.2 (the loop never reads
        # them), and without it the tip's in-plane error grows (the drag is the soft CB3
        # joints' largest disturbance while drawing).
        drag = m["drag_estimate"]
        assert drag["used"] and drag["true_friction_coefficient"] == pytest.approx(0.2)
        assert drag["friction_coefficient"] == pytest.approx(0.2, abs=0.05), drag
        s.force_layer.drag_compensation = False
        off = pipeline.reproduce(s, skill).metrics
        print(
            f"cb3 without the drag's feed-forward: tip {off['tip_path_in_plane_error_m']:.2e}"
            f" m (with it {m['tip_path_in_plane_error_m']:.2e} m)"
        )
        assert off["drag_estimate"]["friction_coefficient"] is None
        assert m["tip_path_in_plane_error_m"] < 0.7 * off["tip_path_in_plane_error_m"]


def test_latency_compensation_is_what_brings_the_joint_error_down(measured, e_series):
    """Under e-series sensing (2-period round trip) the controller's state prediction
    (``rbfnn.latency_compensation``, the e-series default) lets it keep the zero-latency
    gains; switched off, the gains are cut to a third and the wrists' error comes back
    (docs/RESULTS.md, "Sensing profiles")."""
    _, skill = measured
    s = copy.deepcopy(e_series[0])
    s.rbfnn.latency_compensation = False
    off = pipeline.reproduce(s, skill).metrics
    on = e_series[1].metrics
    print(
        f"joint error: {on['joint_tracking_error_max_rad'] * 1e3:.2f} mrad compensated, "
        f"{off['joint_tracking_error_max_rad'] * 1e3:.2f} mrad without; force "
        f"{on['force_tracking_rmse_N']:.2f} / {off['force_tracking_rmse_N']:.2f} N"
    )
    assert on["status"] == "ok", on["failures"]
    assert on["joint_tracking_error_max_rad"] < 0.7 * off["joint_tracking_error_max_rad"]
    assert on["tip_path_error_m"] < off["tip_path_error_m"]


def test_tilted_surface(short):
    """Paper Fig. 10: the real board 8 mm nearer and tilted 5 deg about its horizontal axis,
    unknown to the skill.  The force layer's surface estimate finds it (its offset within
    1 mm, its tilt within 0.5 deg) and feeds the depth forward along the path: verdict ok.
    With the estimate switched off, the admittance alone lags the depth that changes along
    the path and the force check fails; position control fails too."""
    s, skill = short  # the defaults: the touch-down derived, the estimate on
    board = dict(obstacles=False, board_tilt_deg=5.0, board_offset_m=0.008)
    ours = variant(short, **board)
    se = ours.metrics["surface_estimate"]
    assert se["used"] and abs(se["tilt_deg"] - 5.0) < 0.5, se
    assert abs(se["offset_m"] - 0.008) < 1e-3, se
    assert ours.metrics["max_contact_force_N"] < 3 * 10.0 + 10.0
    blind = copy.deepcopy(s)
    blind.force_layer.surface_estimate = False
    plain = variant((blind, skill), ok=False, **board)
    assert not plain.metrics["surface_estimate"]["used"]
    assert "force_tracking" in failed_checks(plain), plain.metrics["failures"]
    assert plain.metrics["force_tracking_rmse_N"] > 2 * ours.metrics["force_tracking_rmse_N"]
    position = variant(short, ok=False, force_control=False, **board)
    assert "force_tracking" in failed_checks(position) or "contact_lost" in failed_checks(position)
