"""Paper Table 1, side by side: this project's skill, a DMP, a ProMP and a GMM-DMP on the same
demonstrations.

Run from the repository root (movement-primitives and gmr come with the ``bench`` extra)::

    python -m benchmarks.table1            # the default scenario's demonstrations, simulated (3 x
    30 s, ~1.5 min) python -m benchmarks.table1 --short    # the teacher's paths of the same
    recordings, 10 s, no simulation python -m benchmarks.table1 --demos d0.npz d1.npz d2.npz   #
    recorded demonstrations python -m benchmarks.table1 --json     # ... and a last line of JSON

Every method learns the tip path (3-D) and the pressing force (1-D) from the same arrays that
``fmil_drake.run.pipeline.learn`` gives the skill (measured tip path, first-order hold of the
filtered force estimate), with 200 basis functions per dimension (alpha = 60, beta = 15 for the
DMPs), and generates both over the drawing's duration at the plant's period:

- **fmil-drake skill**: ``ForceMotionSkill.learn`` with the scenario's ``skill`` settings (motion
  and force DMPs, BLS refinement); generated as the reproduction does
  (``diagrams.reproduction.generation_kwargs``) without obstacles, and with the scenario's
  obstacles (the BLS avoidance refinement, whole-arm clearance; the row the run reports as
  ``trajectory_similarity_m`` and ``generation_time_s``).  ``--short`` refines the tip alone
  (no Drake clearance model).
- **DMP** (movement_primitives ``dmp.DMP``): one 4-D DMP imitating the demonstrations' mean in
  normalized time (its ``imitate`` takes one demonstration), rolled out with its default
  integrator (``rk4-cython``).
- **ProMP** (movement_primitives ``promp.ProMP``): each demonstration's weights by the package's
  regression (``ProMP.weights``), their Gaussian (``from_weight_distribution``), the mean
  trajectory.  Its dense design matrices have (dims x basis) x (dims x samples) entries (768 MB
  at 1 kHz over 30 s), so it learns and generates at ``--promp-rate-hz`` (100 Hz) and its mean
  is interpolated (linearly) to the plant's period.  The package's EM ``imitate`` inverts
  800 x 800 matrices per demonstration and iteration (up to 1000): not used.
- **the demonstrations' mean** (no model): the reference a perfect fit of the mean would score
  (the spread between the demonstrations sets this floor).
- **GMM-DMP**: no maintained package ships one (movement_primitives has DMP variants, ProMPs and
  state-space distributions; gmr has GMM/GMR only).  Composed here from maintained parts:
  movement_primitives' DMP (its forcing targets, canonical system and integrator) with the
  forcing term a Gaussian mixture regression (gmr) of the targets of all demonstrations on the
  phase, ``--gmm-components`` Gaussians (40: 40 x 21 parameters, about the DMP's 4 x 200
  weights), fitted by EM (k-means++ start, shrunk covariances) on the standardized targets,
  computed from the means of ``--gmm-stride`` consecutive samples (100 Hz: at 1 kHz the second
  derivative of the force estimate swamps the mixture).

Measures: trajectory similarity is the paper's "average distance of the generated trajectory
to demo", the project's ``fmil_drake.run.evaluation.trajectory_similarity`` (each
demonstration resampled to the generated path in normalized time, mean pointwise distance,
averaged over the demonstrations); beside it the path's distance to the demonstrations' mean
(the fit itself, which the spread hides), and the same two for the force (mean absolute
difference); learning and generation times are wall times
(``time.perf_counter``), median over ``--repeat`` runs, in one process, BLAS on one thread.
The paper's Table 1 gives, in its text, only the proposed method's figures (0.020 m, 5.56 s,
0.036 s, on a setup it does not state); the other methods' rows are not in the text this project
has.  ``--short``: 3 repeats; ``--duration``, ``--n-demos`` and ``--basis`` shrink the problem
(tests/test_table1.py).
"""

from __future__ import annotations

import os

# Small problems: a multi-threaded BLAS only adds synchronization on a shared 2-core machine.
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import json  # noqa: E402
import math  # noqa: E402
import platform  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from collections.abc import Callable, Sequence  # noqa: E402
from dataclasses import dataclass, field  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
if __package__ in (None, ""):  # `python benchmarks/table1.py`
    sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests"))
import conftest  # noqa: E402,F401  (Drake offline: a private, empty drake_models cache)

from fmil_drake.io.scenario import Scenario, default_scenario, task_of  # noqa: E402
from fmil_drake.learning import ForceMotionSkill  # noqa: E402
from fmil_drake.learning.dmp import first_order_hold  # noqa: E402
from fmil_drake.run.evaluation import trajectory_similarity  # noqa: E402
from fmil_drake.systems.skill_generator import Timeline  # noqa: E402

N_BASIS = 200
ALPHA, BETA = 60.0, 15.0
#: The paper's Table 1 row for its own method (the only row its text gives).
PAPER = {"trajectory_similarity_m": 0.020, "learning_time_s": 5.56, "generation_time_s": 0.036}


@dataclass
class Demo:
    """What every method learns from, and what the similarity is measured against: times,
    tip path (T, 3) and the pressing force (T,) as the skill learns it."""

    t: np.ndarray
    tip_position: np.ndarray
    force: np.ndarray


@dataclass
class Method:
    """``learn(demos) -> model`` and ``generate(model, ctx, t) -> (position (T, 3), force (T,))``
    are timed; ``prepare(model) -> ctx`` (what the reproduction computes before generating:
    obstacle covers, a clearance model) is not."""

    name: str
    learn: Callable[[list[Demo]], object]
    generate: Callable[[object, object, np.ndarray], tuple[np.ndarray, np.ndarray]]
    prepare: Callable[[object], object] = lambda model: None
    note: str = ""


@dataclass
class Row:
    name: str
    trajectory_similarity_m: float = math.nan
    #: mean distance of the generated tip path to the demonstrations' mean (m): the fit itself
    mean_demo_distance_m: float = math.nan
    force_error_N: float = math.nan
    #: mean absolute difference of the generated force to the demonstrations' mean force (N)
    mean_demo_force_distance_N: float = math.nan
    learning_time_s: float = math.nan
    generation_time_s: float = math.nan
    note: str = ""
    error: str = ""
    learning_times_s: list[float] = field(default_factory=list)
    generation_times_s: list[float] = field(default_factory=list)


# --- demonstrations -------------------------------------------------------------------------


def demos_from_recordings(recorded: Sequence[object]) -> list[Demo]:
    """The arrays the pipeline's ``learn`` gives the skill, from recorded demonstrations."""
    return [
        Demo(
            np.asarray(d.t, float),
            np.asarray(d.tip_position, float),
            first_order_hold(np.asarray(d.pressing_force, float)),
        )
        for d in recorded
    ]


def teacher_demos(scenario: Scenario) -> list[Demo]:
    """The teacher's intended paths and forces for the scenario's recordings (no simulation:
    what the simulated teacher is asked to draw)."""
    task = task_of(scenario)
    out = []
    for i in range(scenario.demonstration.n_demos):
        p = task.teaching_path(scenario, i)
        out.append(
            Demo(np.asarray(p.t, float), np.asarray(p.position, float), np.asarray(p.force, float))
        )
    return out


def similarity(position: np.ndarray, demos: Sequence[Demo]) -> float:
    """The paper's trajectory similarity: the project's own measure, unchanged."""
    return trajectory_similarity(np.asarray(position, float), list(demos))


def force_error(force: np.ndarray, demos: Sequence[Demo]) -> float:
    """Mean over the demonstrations of the mean absolute force difference (N), each
    demonstration resampled to the generated samples in normalized time."""
    s = np.linspace(0.0, 1.0, len(force))
    return float(
        np.mean(
            [
                np.abs(force - np.interp(s, (d.t - d.t[0]) / (d.t[-1] - d.t[0]), d.force)).mean()
                for d in demos
            ]
        )
    )


def mean_demo_distance(position: np.ndarray, demos: Sequence[Demo]) -> float:
    """Mean pointwise distance (m) of a path to the demonstrations' mean, in normalized time."""
    _, y = mean_demo(demos)
    return similarity(position, [Demo(demos[0].t, y[:, :3], y[:, 3])])


def _resampled(d: Demo, s: np.ndarray) -> np.ndarray:
    """The demonstration's (tip, force) (len(s), 4) at normalized times ``s``."""
    x = (d.t - d.t[0]) / (d.t[-1] - d.t[0])
    y = np.column_stack([d.tip_position, d.force])
    return np.column_stack([np.interp(s, x, y[:, j]) for j in range(4)])


def mean_demo(demos: Sequence[Demo]) -> tuple[np.ndarray, np.ndarray]:
    """The demonstrations' mean (tip, force) on the first one's time grid, in normalized time."""
    t = demos[0].t - demos[0].t[0]
    s = t / t[-1]
    return t, np.mean([_resampled(d, s) for d in demos], axis=0)


# --- this project's skill -------------------------------------------------------------------


def drawing_times(scenario: Scenario, duration_s: float) -> np.ndarray:
    """The reproduction's sample times of the drawing (``Timeline.drawing_times``)."""
    return Timeline(0.0, duration_s, 0.0, scenario.simulation.time_step).drawing_times()


def skill_methods(scenario: Scenario, whole_arm: bool) -> list[Method]:
    """The skill, generated without obstacles and with the scenario's obstacles (whole-arm
    clearance as the reproduction plans it, or with ``whole_arm=False`` the tip alone)."""
    dt = scenario.simulation.time_step

    def learn(demos):
        return ForceMotionSkill.learn(
            [(d.t, d.tip_position, d.force) for d in demos], scenario.skill
        )

    def plain(skill):
        return {}  # the demonstrated force level (the others reproduce theirs)

    def with_obstacles(skill):
        from fmil_drake.diagrams.reproduction import generation_kwargs

        if whole_arm:
            return generation_kwargs(scenario, skill, None)
        from fmil_drake.io.scenario import obstacle_covers
        from fmil_drake.learning.obstacles import Sphere

        return {
            "force_goal": scenario.reproduction_force_goal_N,
            "obstacles": [
                Sphere(np.asarray(c, float), r) for c, r in obstacle_covers(scenario.obstacles)[0]
            ],
            "d_min": scenario.d_min_m + scenario.reproduction.clearance_margin_m,
            "plane_normal": np.asarray(scenario.board_normal, float),
        }

    def generate(skill, kwargs, t):
        g = skill.generate(t, dt=dt, **kwargs)
        return g.position, g.force

    out = [
        Method(
            "fmil-drake skill (DMP + BLS)",
            learn,
            generate,
            plain,
            f"{scenario.skill.n_basis} basis, BLS up to {scenario.skill.reproduction_nodes} nodes",
        )
    ]
    if scenario.obstacles and scenario.reproduction.obstacle_refinement:
        out.append(
            Method(
                "fmil-drake skill + obstacle refinement",
                learn,
                generate,
                with_obstacles,
                f"as the reproduction: {len(scenario.obstacles)} obstacles, "
                + ("whole-arm clearance" if whole_arm else "tip clearance")
                + f", force goal {scenario.reproduction_force_goal_N:g} N",
            )
        )
    return out


# --- movement_primitives: DMP, ProMP; GMM-DMP from movement_primitives + gmr -----------------


def _mp_dmp(n_dims: int, t: np.ndarray, n_basis: int = N_BASIS):
    from movement_primitives.dmp import DMP as MPDMP

    return MPDMP(
        n_dims=n_dims,
        execution_time=float(t[-1] - t[0]),
        dt=float(t[1] - t[0]),
        n_weights_per_dim=n_basis,
        alpha_y=ALPHA,
        beta_y=BETA,
    )


def _on_grid(tt: np.ndarray, y: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A rollout ``(tt, y (K, 4))`` at the times ``t`` (from 0): (position, force)."""
    t = t - t[0]
    out = np.column_stack([np.interp(t, tt, y[:, j]) for j in range(y.shape[1])])
    return out[:, :3], out[:, 3]


def dmp_method(n_basis: int = N_BASIS) -> Method:
    def learn(demos):
        t, y = mean_demo(demos)
        dmp = _mp_dmp(4, t, n_basis)
        dmp.imitate(t, y)
        return dmp

    def generate(dmp, _, t):
        tt, y = dmp.open_loop()
        return _on_grid(tt, y, t)

    return Method(
        "DMP (movement_primitives)",
        learn,
        generate,
        note=f"mean demo, {n_basis} basis, rk4-cython",
    )


def promp_method(rate_hz: float = 100.0, n_basis: int = N_BASIS) -> Method:
    def grid(t0: float, t1: float) -> np.ndarray:
        return np.linspace(0.0, t1 - t0, int(round((t1 - t0) * rate_hz)) + 1)

    def learn(demos):
        from movement_primitives.promp import ProMP

        promp = ProMP(n_dims=4, n_weights_per_dim=n_basis)
        weights = []
        for d in demos:
            tk = grid(d.t[0], d.t[-1])
            # (ProMP normalizes the times it is given in place: always a fresh array.)
            weights.append(promp.weights(tk.copy(), _resampled(d, tk / tk[-1])))
        w = np.asarray(weights)
        cov = np.cov(w, rowvar=False) if len(w) > 1 else np.zeros((w.shape[1],) * 2)
        return promp.from_weight_distribution(w.mean(axis=0), cov)

    def generate(promp, _, t):
        tk = grid(t[0], t[-1])
        return _on_grid(tk, promp.mean_trajectory(tk.copy()), t)

    return Method(
        "ProMP (movement_primitives)",
        learn,
        generate,
        note=f"{n_basis} basis, weights per demo, at {rate_hz:g} Hz",
    )


class _TabulatedForcing:
    """A DMP forcing term given as a table over the phase (what movement_primitives' step
    functions call: ``phase(t)`` and ``forcing_term(z)`` -> (n_dims, len(z)))."""

    def __init__(self, base, z: np.ndarray, f: np.ndarray) -> None:
        self._base = base  # movement_primitives' ForcingTerm (its phase)
        order = np.argsort(z)
        self._z, self._f = z[order], f[order]
        self._index = np.arange(len(z), dtype=float)
        self.n_dims = f.shape[1]

    def phase(self, t):
        return self._base.phase(t)

    def forcing_term(self, z):
        z = np.atleast_1d(z)
        k = np.interp(z, self._z, self._index)  # fractional row of the table
        i = np.minimum(k.astype(int), len(self._z) - 2)
        w = (k - i)[:, None]
        return ((1.0 - w) * self._f[i] + w * self._f[i + 1]).T

    def __call__(self, t):
        return self.forcing_term(self.phase(t))


@dataclass
class GMMDMP:
    dmp: object  # movement_primitives DMP: canonical system, transformation system
    gmm: object  # gmr GMM over (phase, forcing (4)), each standardized
    mean: np.ndarray  # (5,) the samples' mean and standard deviation (the standardization)
    std: np.ndarray

    def forcing(self, z: np.ndarray) -> np.ndarray:
        """GMR: the expected forcing (len(z), 4) given the phase."""
        zs = (np.asarray(z, float)[:, None] - self.mean[0]) / self.std[0]
        return self.mean[1:] + self.std[1:] * self.gmm.predict(np.array([0]), zs)


def gmm_dmp_method(n_components: int = 40, stride: int = 10, seed: int = 0) -> Method:
    def learn(demos):
        from gmr import GMM
        from movement_primitives.dmp._dmp import determine_forces

        t, y = mean_demo(demos)
        dmp = _mp_dmp(4, t)
        ft = dmp.forcing_term
        samples, starts, goals = [], [], []
        for d in demos:
            tk = d.t - d.t[0]
            yk = _resampled(d, tk / tk[-1])
            # The targets from the means of `stride` samples: at the plant's rate the second
            # derivative of the force estimate swamps a mixture (targets' std ~1e7 against a
            # signal of ~1e4 on the default demonstrations); least squares averages it out.
            n = len(tk) // stride * stride
            tb = np.concatenate([[0.0], tk[:n].reshape(-1, stride).mean(axis=1)[1:-1], [tk[-1]]])
            yb = np.vstack([yk[:1], yk[:n].reshape(-1, stride, 4).mean(axis=1)[1:-1], yk[-1:]])
            F, *_ = determine_forces(tb, yb, dmp.alpha_y, dmp.beta_y, ft.alpha_z, False)
            samples.append(np.column_stack([ft.phase(tb), F]))
            starts.append(yk[0])
            goals.append(yk[-1])
        # Standardized: the force's targets are ~100x the motion's, which would otherwise take
        # every Gaussian.
        X = np.vstack(samples)
        mean, std = X.mean(axis=0), np.maximum(X.std(axis=0), 1e-12)
        gmm = GMM(n_components=n_components, random_state=seed)
        gmm.from_samples(
            (X - mean) / std,
            R_diff=1e-4,
            n_iter=200,
            init_params="kmeans++",
            oracle_approximating_shrinkage=True,
        )
        dmp.configure(start_y=np.mean(starts, axis=0), goal_y=np.mean(goals, axis=0))
        return GMMDMP(dmp, gmm, mean, std)

    def generate(model, _, t):
        dmp = model.dmp
        tt = np.arange(0.0, dmp.execution_time_ + dmp.dt_, dmp.dt_)
        z = dmp.forcing_term.phase(tt)
        f = model.forcing(z)
        tabulated = _TabulatedForcing(dmp.forcing_term, z, f)
        from movement_primitives.dmp._dmp import DMP_STEP_FUNCTIONS, dmp_open_loop

        T, Y = dmp_open_loop(
            dmp.execution_time_,
            0.0,
            dmp.dt_,
            dmp.start_y,
            dmp.goal_y,
            dmp.alpha_y,
            dmp.beta_y,
            tabulated,
            None,
            None,
            dmp.int_dt,
            DMP_STEP_FUNCTIONS["rk4-cython"],
        )
        return _on_grid(T, Y, t)

    return Method(
        "GMM-DMP (gmr GMR forcing, composed)",
        learn,
        generate,
        note=f"{n_components} Gaussians; no maintained package ships a GMM-DMP",
    )


def mean_reference() -> Method:
    """The demonstrations' mean itself (no model): what the similarity is for a path that
    follows the mean exactly (the spread between the demonstrations)."""

    def generate(mean, _, t):
        tm, y = mean
        return _on_grid(tm, y, t)

    return Method(
        "demonstrations' mean (reference, no model)",
        mean_demo,
        generate,
        note="the floor set by the demonstrations' spread",
    )


def baseline_methods(
    promp_rate_hz: float = 100.0,
    gmm_components: int = 40,
    gmm_stride: int = 10,
    n_basis: int = N_BASIS,
) -> list[Method]:
    """The packages' DMP and ProMP (``n_basis`` per dimension) and the composed GMM-DMP."""
    return [
        dmp_method(n_basis),
        promp_method(promp_rate_hz, n_basis),
        gmm_dmp_method(gmm_components, gmm_stride),
    ]


# --- the comparison ---------------------------------------------------------------------------


def measure(method: Method, demos: list[Demo], t: np.ndarray, repeat: int) -> Row:
    """One method: learning and generation timed ``repeat`` times each (median kept), its
    generated path's similarity to the demonstrations and its force error."""
    row = Row(method.name, note=method.note)
    try:
        model = None
        for _ in range(repeat):
            start = time.perf_counter()
            model = method.learn(demos)
            row.learning_times_s.append(time.perf_counter() - start)
        ctx = method.prepare(model)
        out = None
        for _ in range(repeat):
            start = time.perf_counter()
            out = method.generate(model, ctx, t)
            row.generation_times_s.append(time.perf_counter() - start)
    except Exception as e:  # noqa: BLE001  (a method that fails is reported, not fatal)
        row.error = f"{type(e).__name__}: {e}"
        return row
    position, force = out
    row.trajectory_similarity_m = similarity(position, demos)
    row.mean_demo_distance_m = mean_demo_distance(position, demos)
    force = np.asarray(force, float).ravel()
    row.force_error_N = force_error(force, demos)
    _, y = mean_demo(demos)
    row.mean_demo_force_distance_N = force_error(force, [Demo(demos[0].t, y[:, :3], y[:, 3])])
    row.learning_time_s = float(np.median(row.learning_times_s))
    row.generation_time_s = float(np.median(row.generation_times_s))
    return row


def compare(
    demos: list[Demo],
    scenario: Scenario,
    repeat: int,
    whole_arm: bool = True,
    baselines: list[Method] | None = None,
) -> list[Row]:
    """Every method on the same demonstrations, generated over the drawing's duration."""
    t = drawing_times(scenario, float(demos[0].t[-1] - demos[0].t[0]))
    methods = [mean_reference()] + skill_methods(scenario, whole_arm)
    methods += baseline_methods() if baselines is None else baselines
    return [measure(m, demos, t, repeat) for m in methods]


def _ms(x: float) -> str:
    return "-" if not math.isfinite(x) else (f"{x:.3f} s" if x >= 1.0 else f"{1e3 * x:.1f} ms")


def markdown(rows: list[Row], command: str, source: str, repeat: int) -> str:
    lines = [
        "## Table 1, side by side",
        "",
        f"Command: `{command}` (Python {platform.python_version()}, numpy {np.__version__}, "
        f"{platform.machine()}, {os.cpu_count()} CPUs, BLAS on 1 thread; times: wall, median of "
        f"{repeat}).",
        f"Demonstrations: {source}.",
        "",
        "| method | trajectory similarity (m) | path to the mean demo (m) | force error (N) "
        "| force to the mean demo (N) | learning time | generation time | notes |",
        "| --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for r in rows:
        if r.error:
            lines.append(f"| {r.name} | failed: {r.error} | | | | | | {r.note} |")
            continue
        lines.append(
            f"| {r.name} | {r.trajectory_similarity_m:.5f} | {r.mean_demo_distance_m:.2e} | "
            f"{r.force_error_N:.3f} | {r.mean_demo_force_distance_N:.3f} | "
            f"{_ms(r.learning_time_s)} | {_ms(r.generation_time_s)} "
            f"| {r.note} |"
        )
    lines += [
        f"| paper, proposed method (their setup) | {PAPER['trajectory_similarity_m']:.3f} | | | | "
        f"{PAPER['learning_time_s']:.2f} s | {PAPER['generation_time_s']:.3f} s | Table 1; DMP, "
        "GMM-DMP, ProDMP and CDPMM-DMP rows are not in the paper's text |",
        "",
        "Trajectory similarity: mean distance of the generated tip path to each demonstration "
        "(normalized time), averaged over the demonstrations (`trajectory_similarity_m`); the "
        "path's distance to the demonstrations' mean (normalized time) shows the fit itself. "
        "Force error: mean absolute difference to each demonstration's force, averaged; and to "
        "their mean force. "
        "GMM-DMP: no maintained package provides one; composed from movement_primitives' DMP "
        "and gmr's GMR.",
    ]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--short",
        action="store_true",
        help="the teacher's paths (no simulation), 10 s, 3 repeats, tip clearance",
    )
    parser.add_argument("--demos", nargs="+", metavar="NPZ", help="recorded demonstrations")
    parser.add_argument(
        "--save-demos", metavar="DIR", help="write the simulated demonstrations here"
    )
    parser.add_argument(
        "--repeat", type=int, default=None, help="timing runs (median kept; 5, --short 3)"
    )
    parser.add_argument(
        "--workers", type=int, default=1, help="processes simulating the demonstrations"
    )
    parser.add_argument(
        "--duration",
        type=float,
        default=None,
        help="seconds per demonstration (default: the scenario's 30, --short 10)",
    )
    parser.add_argument(
        "--n-demos", type=int, default=None, help="demonstrations (default: the scenario's 3)"
    )
    parser.add_argument(
        "--basis",
        type=int,
        default=N_BASIS,
        help="basis functions per dimension of the packages' DMP and ProMP",
    )
    parser.add_argument("--promp-rate-hz", type=float, default=100.0)
    parser.add_argument("--gmm-components", type=int, default=40)
    parser.add_argument("--gmm-stride", type=int, default=10)
    parser.add_argument("--json", action="store_true", help="print a last line of JSON")
    args = parser.parse_args(argv)
    try:
        import gmr  # noqa: F401
        import movement_primitives  # noqa: F401
    except ImportError:
        print(
            "needs the bench extra: pip install -e '.[bench]' (movement-primitives, gmr)",
            file=sys.stderr,
        )
        return 1
    scenario = default_scenario()
    repeat = args.repeat or (3 if args.short else 5)
    if args.duration:
        scenario.demonstration.duration_s = args.duration
    if args.n_demos:
        scenario.demonstration.n_demos = args.n_demos
    if args.demos:
        from fmil_drake.io.demonstrations import load_demonstration

        demos = demos_from_recordings([load_demonstration(p) for p in args.demos])
        source = f"{len(demos)} recorded ({', '.join(Path(p).name for p in args.demos)})"
    elif args.short:
        scenario.demonstration.duration_s = args.duration or 10.0
        demos = teacher_demos(scenario)
        source = (
            f"the teacher's paths and forces of the default scenario's {len(demos)} "
            f"{scenario.demonstration.shape} recordings, "
            f"{scenario.demonstration.duration_s:g} s each, not simulated"
        )
    else:
        from fmil_drake.run.pipeline import demonstrate

        recorded = demonstrate(scenario, workers=args.workers)
        if args.save_demos:
            from fmil_drake.io.demonstrations import save_demonstration

            Path(args.save_demos).mkdir(parents=True, exist_ok=True)
            for d in recorded:
                save_demonstration(d, Path(args.save_demos) / f"demo_{d.shape}_{d.recording}.npz")
        demos = demos_from_recordings(recorded)
        source = (
            f"the default scenario's {len(demos)} x {scenario.demonstration.duration_s:g} s "
            f"{scenario.demonstration.shape} demonstrations, simulated "
            f"({scenario.sensing.profile} sensing: measured tip path, filtered force estimate)"
        )
    rows = compare(
        demos,
        scenario,
        repeat,
        whole_arm=not args.short,
        baselines=baseline_methods(
            args.promp_rate_hz, args.gmm_components, args.gmm_stride, args.basis
        ),
    )
    command = "python -m benchmarks.table1" + "".join(
        f" {a}" for a in (argv if argv is not None else sys.argv[1:])
    )
    print(markdown(rows, command, source, repeat))
    if args.json:
        print(
            json.dumps(
                {
                    "command": command,
                    "demonstrations": source,
                    "repeat": repeat,
                    "paper": PAPER,
                    "rows": [r.__dict__ for r in rows],
                }
            )
        )
    return 0 if not any(r.error for r in rows) else 2


if __name__ == "__main__":
    raise SystemExit(main())
