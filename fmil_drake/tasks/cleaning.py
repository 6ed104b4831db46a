"""Surface cleaning (paper Sec. 5.5, Fig. 10): a sponge wipes a region of a surface.

The teacher wipes the region in zig-zag (boustrophedon rows joined by round turns) or
circular strokes (loops carried along such rows), with a person's variability, seeded by the
scenario's seed and the recording: the spacing of the rows, the speed along the stroke
(slower in the turns, a slow random modulation) and the pressing force
(:func:`~fmil_drake.world.teaching.force_profile`).  The skill learns the stroke and its pressing
profile like any other; it is reproduced on a surface that may sit ``reproduction.board_offset_m``
off and ``reproduction.board_tilt_deg`` tilted, unknown to it (the force layer finds it).

Success: ``coverage_fraction``, the share of the region that the pad's face passed over while
pressing at least ``coverage_force_N`` (the truth, evaluated after the run), at least
``min_coverage_fraction``; force and contact are the shared checks.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..paths import model_url
from .base import Task, TaskRun
from .registry import register_task


@dataclass
class CleaningConfig:
    #: "zigzag" (rows joined by round turns) or "circular" (loops carried along rows).
    pattern: str = "zigzag"
    #: The region to clean, centred on board.center: width along the surface's in-plane x,
    #: height along its in-plane y (m).
    region_m: list[float] = field(default_factory=lambda: [0.16, 0.10])
    #: The sponge's wiping face, across (m): models/sponge/sponge.sdf's pad.
    pad_diameter_m: float = 0.05
    #: How far the pad's centre stays inside the region's edge, as a fraction of the pad's
    #: radius (below 1: the pad overhangs the edge, as a person wipes over it).
    edge_inset_fraction: float = 0.6
    #: Zig-zag: distance between neighbouring rows (m).  Circular: advance per loop (m).
    stroke_spacing_m: float = 0.025
    #: Circular: the loops' radius (m).
    circle_radius_m: float = 0.02
    #: The person's variability (relative): row spacing per row, speed along the stroke.
    spacing_jitter: float = 0.15
    speed_jitter: float = 0.2
    #: Slower in the turns: speed divided by 1 + this times curvature (1/m).
    turn_slowdown_m: float = 0.01
    #: A cell counts as wiped when the pad's face passes over it pressing at least this (N).
    #: Null: ``coverage_force_fraction`` of ``force.goal_N``, at most ``max_coverage_force_N``
    #: (:meth:`CleaningTask.coverage_force`): a light wipe is asked for with a light goal,
    #: and a person's pressure varies about it (at a 4 N goal the taught profile is under
    #: 3 N for a fifth of the wiping; docs/RESULTS.md).
    coverage_force_N: float | None = None
    coverage_force_fraction: float = 0.5
    max_coverage_force_N: float = 3.0
    #: Size of the cells the coverage is counted on (m).
    coverage_cell_m: float = 0.002
    #: The verdict: at least this share of the region wiped.
    min_coverage_fraction: float = 0.95


def _rows(lo: float, hi: float, spacing: float, jitter: float, rng) -> np.ndarray:
    """Row positions from ``lo`` to ``hi`` at about ``spacing``, each interior row moved by
    up to +-jitter/2 of the spacing (kept in order)."""
    n = max(1, int(np.ceil((hi - lo) / spacing - 1e-9)) + 1)
    y = np.linspace(lo, hi, n)
    if n > 2:
        step = (hi - lo) / (n - 1)
        y[1:-1] += jitter * step * rng.uniform(-0.5, 0.5, n - 2)
    return y


def _boustrophedon(x_half: float, rows: np.ndarray, samples_per_m: float = 4000.0,
                   end_extra: float = 0.0) -> np.ndarray:
    """Points (N, 2) along rows ``rows`` (y values) from -x_half to +x_half and back,
    neighbouring rows joined by half-circles that bulge to +-x_half (the rows end a turn's
    radius before); the first row starts, and the last ends, ``end_extra`` farther out."""
    pts = []
    direction = 1.0
    for k, y in enumerate(rows):
        r_next = 0.5 * (rows[k + 1] - y) if k + 1 < len(rows) else 0.0
        r_prev = 0.5 * (y - rows[k - 1]) if k > 0 else 0.0
        a = -direction * (x_half - r_prev) if k > 0 else -direction * (x_half + end_extra)
        b = direction * (x_half - r_next) if k + 1 < len(rows) else \
            direction * (x_half + end_extra)
        n = max(2, int(abs(b - a) * samples_per_m))
        pts.append(np.column_stack([np.linspace(a, b, n), np.full(n, y)]))
        if k + 1 < len(rows):
            m = max(8, int(np.pi * r_next * samples_per_m))
            phi = np.linspace(-0.5 * np.pi, 0.5 * np.pi, m)[1:-1]
            cx, cy = b, y + r_next
            pts.append(np.column_stack([cx + direction * r_next * np.cos(phi),
                                        cy + r_next * np.sin(phi)]))
        direction = -direction
    return np.concatenate(pts)


def _arc_length(p: np.ndarray) -> np.ndarray:
    return np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(p, axis=0), axis=1))])


def _resample(p: np.ndarray, ds: float) -> np.ndarray:
    s = _arc_length(p)
    u = np.arange(0.0, s[-1] + 0.5 * ds, ds)
    return np.column_stack([np.interp(u, s, p[:, i]) for i in range(p.shape[1])])


def stroke_pattern(cfg: CleaningConfig, rng: np.random.Generator) -> np.ndarray:
    """The stroke (N, 2) in the region's frame (centred, metres), evenly sampled along it."""
    w, h = cfg.region_m
    R = 0.5 * cfg.pad_diameter_m
    inset = cfg.edge_inset_fraction * R
    if cfg.pattern == "zigzag":
        rows = _rows(-0.5 * h + inset, 0.5 * h - inset, cfg.stroke_spacing_m,
                     cfg.spacing_jitter, rng)
        return _resample(_boustrophedon(0.5 * w - inset, rows[::-1]), 5e-4)
    # circular: loops of radius r whose centre runs along rows 2r + R apart (each row's
    # loops wipe a band r + R either side of it).
    r = cfg.circle_radius_m
    reach = r + inset
    rows = _rows(-0.5 * h + reach, 0.5 * h - reach, 2.0 * r + R, cfg.spacing_jitter, rng) \
        if h > 2 * reach else np.array([0.0])
    # The loops' radius is blended in over the first loop and out over the last: the rows
    # run a radius farther there.
    centre = _resample(_boustrophedon(max(0.5 * w - reach, 1e-3), rows[::-1],
                                      end_extra=r), 2e-4)
    s = _arc_length(centre)
    theta = 2.0 * np.pi * s / cfg.stroke_spacing_m
    loops = centre + r * np.column_stack([np.cos(theta), np.sin(theta)])
    # Start and end on the loop's circle: blend in the radius over the first and last loop.
    blend = np.clip(np.minimum(s, s[-1] - s) / cfg.stroke_spacing_m, 0.0, 1.0)[:, None]
    return _resample(centre + blend * (loops - centre), 5e-4)


def stroke_recording(cfg: CleaningConfig, rng: np.random.Generator
                     ) -> tuple[np.ndarray, np.ndarray]:
    """A person's wiping stroke as a recording: times (N,) in 0..1 and positions (N, 2).

    The speed along the stroke is slower in the turns (``turn_slowdown_m``) and modulated by a
    slow random factor (``speed_jitter``); the times are normalized (the teacher stretches them
    to the demonstration's duration)."""
    p = stroke_pattern(cfg, rng)
    d1 = np.gradient(p, axis=0)
    d2 = np.gradient(d1, axis=0)
    ds = np.maximum(np.linalg.norm(d1, axis=1), 1e-12)
    kappa = np.abs(d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0]) / ds ** 3
    kappa = np.convolve(kappa, np.ones(41) / 41, mode="same")
    s = _arc_length(p)
    u = s / max(s[-1], 1e-12)
    wobble = np.zeros_like(u)
    for k in range(1, 4):
        wobble += rng.normal() / k * np.sin(2 * np.pi * k * u + rng.uniform(0, 2 * np.pi))
    wobble *= cfg.speed_jitter / max(np.abs(wobble).max(), 1e-12)
    speed = (1.0 + wobble) / (1.0 + cfg.turn_slowdown_m * kappa)
    dt = np.diff(s) / (0.5 * (speed[1:] + speed[:-1]))
    t = np.concatenate([[0.0], np.cumsum(dt)])
    return t / t[-1], p


def region_frame(scenario) -> tuple[np.ndarray, np.ndarray]:
    """Centre and in-plane axes (3, 2) of the region on the assumed surface."""
    from ..world.scene import board_pose
    X = board_pose(scenario.board.center, scenario.board_normal)
    return X.translation(), X.rotation().matrix()[:, :2]


def coverage(cfg: CleaningConfig, centre: np.ndarray, axes: np.ndarray, tip: np.ndarray,
             pressing: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
    """Share of the region's cells within the pad's radius of a tip sample where
    ``pressing``; also the cells' centres (M, 2) and the wiped mask (M,).  Positions are
    projected into the region's plane."""
    from scipy.spatial import cKDTree
    w, h = cfg.region_m
    c = cfg.coverage_cell_m
    xs = (np.arange(int(np.ceil(w / c))) + 0.5) * c - 0.5 * w
    ys = (np.arange(int(np.ceil(h / c))) + 0.5) * c - 0.5 * h
    cells = np.stack(np.meshgrid(xs, ys, indexing="xy"), -1).reshape(-1, 2)
    pts = (np.asarray(tip)[np.asarray(pressing, bool)] - centre) @ axes
    if not len(pts):
        return 0.0, cells, np.zeros(len(cells), bool)
    d, _ = cKDTree(pts).query(cells, distance_upper_bound=cfg.pad_diameter_m)
    wiped = d <= 0.5 * cfg.pad_diameter_m
    return float(wiped.mean()), cells, wiped


class CleaningTask(Task):
    name = "cleaning"
    Config = CleaningConfig
    default_scenario = "cleaning"
    tool_url = model_url("sponge/sponge.sdf")
    extent_field = "cleaning.region_m"
    measure_docs = {"coverage_fraction": ("-", "share of the region the pad passed over "
                                          "pressing at least coverage_force_N")}
    figures = [("coverage.png", "Which part of the region did the pad wipe, pressing?")]

    def validate(self, scenario) -> None:
        cfg = self.settings(scenario)
        if cfg.pattern not in ("zigzag", "circular"):
            raise InputError(f"cleaning.pattern: expected 'zigzag' or 'circular', got "
                             f"{cfg.pattern!r}")
        if len(cfg.region_m) != 2 or not all(v > 0 for v in cfg.region_m):
            raise InputError(f"cleaning.region_m: expected [width, height], both positive, "
                             f"got {cfg.region_m!r}")
        for name in ("pad_diameter_m", "stroke_spacing_m", "circle_radius_m",
                     "coverage_cell_m"):
            if not getattr(cfg, name) > 0:
                raise InputError(f"cleaning.{name}: must be positive, got "
                                 f"{getattr(cfg, name)!r}")
        inset = cfg.edge_inset_fraction * 0.5 * cfg.pad_diameter_m
        if min(cfg.region_m) <= 2 * inset:
            raise InputError(f"cleaning.region_m: {cfg.region_m} is not larger than the pad "
                             f"({cfg.pad_diameter_m} m across); wipe it in one press")
        if cfg.pattern == "zigzag" and cfg.stroke_spacing_m > cfg.pad_diameter_m:
            raise InputError(f"cleaning.stroke_spacing_m: {cfg.stroke_spacing_m} m leaves "
                             f"stripes between the rows (the pad is {cfg.pad_diameter_m} m "
                             "across)")
        if cfg.coverage_force_N is not None and not cfg.coverage_force_N >= 0:
            raise InputError(f"cleaning.coverage_force_N: must be >= 0 (or null), got "
                             f"{cfg.coverage_force_N!r}")
        if not 0 < cfg.coverage_force_fraction <= 1:
            raise InputError("cleaning.coverage_force_fraction: expected 0 < x <= 1, got "
                             f"{cfg.coverage_force_fraction!r}")
        if not cfg.max_coverage_force_N >= 0:
            raise InputError("cleaning.max_coverage_force_N: must be >= 0, got "
                             f"{cfg.max_coverage_force_N!r}")
        if not 0 <= cfg.min_coverage_fraction <= 1:
            raise InputError("cleaning.min_coverage_fraction: expected 0..1, got "
                             f"{cfg.min_coverage_fraction!r}")
        if not 0.0 <= cfg.spacing_jitter < 1.0 or not 0.0 <= cfg.speed_jitter < 1.0:
            raise InputError("cleaning.spacing_jitter, speed_jitter: expected 0 <= x < 1")

    def coverage_force(self, scenario) -> float:
        """The pressing force (N) a wiped cell needs: ``cleaning.coverage_force_N``, or where
        null ``coverage_force_fraction`` of the force goal, at most ``max_coverage_force_N``."""
        cfg = self.settings(scenario)
        if cfg.coverage_force_N is not None:
            return float(cfg.coverage_force_N)
        return float(min(cfg.max_coverage_force_N,
                         cfg.coverage_force_fraction * scenario.force.goal_N))

    def demonstration_label(self, scenario) -> str:
        return f"cleaning_{self.settings(scenario).pattern}"

    def teaching_path(self, scenario, recording: int):
        from ..world.scene import board_pose
        from ..world.teaching import teaching_path
        cfg = self.settings(scenario)
        rng = np.random.default_rng([scenario.seed, recording, 17])
        t, p = stroke_recording(cfg, rng)
        X = board_pose(scenario.board.center, scenario.board_normal).GetAsMatrix4()
        width = float(p[:, 0].max() - p[:, 0].min())
        path = teaching_path(t, p, X, width, scenario.demonstration.duration_s,
                             scenario.simulation.time_step, scenario.force.goal_N,
                             scenario.force_profile, rng)
        # teaching_path centres the stroke's bounding box on the board centre; put it back
        # where the pattern has it (the region's centre is its origin).
        shift = 0.5 * (p.min(axis=0) + p.max(axis=0))
        path.position += X[:3, :2] @ shift
        return path

    def measures(self, run: TaskRun) -> dict:
        cfg = self.settings(run.scenario)
        centre, axes = region_frame(run.scenario)
        force = self.coverage_force(run.scenario)
        pressing = run.active & run.in_contact & (run.normal_force >= force)
        frac, _, _ = coverage(cfg, centre, axes, run.tip, pressing)
        return {"coverage_fraction": frac, "coverage_force_N": force,
                "region_m": list(cfg.region_m), "pattern": cfg.pattern}

    def failures(self, run: TaskRun, measures: dict) -> list[dict]:
        cfg = self.settings(run.scenario)
        frac = measures["coverage_fraction"]
        if frac >= cfg.min_coverage_fraction:
            return []
        return [{"check": "coverage", "value": frac, "limit": cfg.min_coverage_fraction,
                 "detail": f"the pad wiped {100 * frac:.1f} % of the {cfg.region_m[0]:g} x "
                           f"{cfg.region_m[1]:g} m region pressing at least "
                           f"{measures['coverage_force_N']:g} N (cleaning.min_coverage_fraction "
                           f"{100 * cfg.min_coverage_fraction:.0f} %)"}]

    def replay_trace(self, run: TaskRun) -> tuple[np.ndarray, float]:
        """The wiped area: the pad's face, where it presses at least coverage_force_N."""
        cfg = self.settings(run.scenario)
        return (run.active & run.in_contact
                & (run.normal_force >= self.coverage_force(run.scenario)), cfg.pad_diameter_m)

    def plots(self, run: TaskRun, measures: dict, out_dir: Path) -> list[str]:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        cfg = self.settings(run.scenario)
        centre, axes = region_frame(run.scenario)
        force = self.coverage_force(run.scenario)
        pressing = run.active & run.in_contact & (run.normal_force >= force)
        frac, cells, wiped = coverage(cfg, centre, axes, run.tip, pressing)
        c = cfg.coverage_cell_m
        nx = int(np.ceil(cfg.region_m[0] / c))
        img = wiped.reshape(-1, nx)
        w, h = cfg.region_m
        fig, ax = plt.subplots(figsize=(6, 4.5))
        ax.imshow(img, origin="lower", extent=[-w / 2, w / 2, -h / 2, h / 2], cmap="Greens",
                  vmin=-0.3, vmax=1.2, interpolation="nearest")
        uv = (run.tip[run.active] - centre) @ axes
        ax.plot(uv[:, 0], uv[:, 1], lw=0.6, color="k", label="tool tip (reproduction)")
        ax.set_xlabel("surface x (m)")
        ax.set_ylabel("surface y (m)")
        ax.set_title(f"Wiped while pressing >= {force:g} N: {100 * frac:.1f} % "
                     f"of the region")
        ax.legend(loc="upper right", fontsize=8)
        ax.set_aspect("equal")
        fig.tight_layout()
        fig.savefig(Path(out_dir) / "coverage.png", dpi=120)
        plt.close(fig)
        return ["coverage.png"]


CLEANING = register_task(CleaningTask())
