"""Surface cleaning (paper Sec. 5.5, Fig. 10): a sponge wipes a region of a surface.

The teacher wipes the region in zig-zag (boustrophedon rows joined by round turns) or
circular strokes (loops carried along such rows), with a person's variability, seeded by the
scenario's seed and the recording: the spacing of the rows, the speed along the stroke
(slower in the turns, a slow random modulation) and the pressing force
(:func:`~fmil_drake.world.teaching.force_profile`).  The skill learns the stroke and its pressing
profile like any other; it is reproduced on a surface that may sit ``reproduction.board_offset_m``
off and ``reproduction.board_tilt_deg`` tilted, unknown to it (the force layer finds it).

Success: ``coverage_fraction``, the share of the region that the simulated contact wiped, at
least ``min_coverage_fraction``; force and contact are the shared checks.  Under Drake's
hydroelastic contact (the packaged scenarios) the sponge is a compliant sphere on the rigid
table (models/sponge/sponge.sdf) and the coverage counts the contact surfaces the plant
computed, sampled every ``contact_sample_period_s`` by :class:`ContactPatchProbe`: a cell is
wiped where a patch face pressing at least the wiping pressure covers it
(``coverage_footprint: contact_surface``).  Under point contact it counts the contact sphere's
overlap with the surface where the force is at least ``coverage_force_N``
(``sphere_overlap``).

The teacher's stroke spacing comes from the same contact: :class:`SpongeContact` predicts the
patch from the sponge's hydroelastic modulus and radius, and the band it wipes at the force
goal (:meth:`CleaningTask.resolved`).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from functools import cache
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
    #: The sponge's face, across (m): models/sponge/sponge.sdf's pad, what the region must
    #: be larger than.  What it wipes is its contact patch, not this face.
    pad_diameter_m: float = 0.05
    #: How far the pad's centre stays inside the region's edge, as a fraction of half the
    #: wiping width (below 1: the band overhangs the edge, as a person wipes over it).
    edge_inset_fraction: float = 0.6
    #: Zig-zag: distance between neighbouring rows (m).  Circular: advance per loop (m).
    #: Null: the wiping width over 1 + ``spacing_jitter`` (the widest gap the jitter leaves
    #: between two rows is the width: no stripes at the force goal).
    stroke_spacing_m: float | None = None
    #: The band the sponge wipes (m) pressing at the force goal: where its patch presses at
    #: least the wiping pressure.  Null: predicted from the sponge's hydroelastic modulus and
    #: radius (:class:`SpongeContact`, the tool model's).
    wiping_width_m: float | None = None
    #: A patch face wipes where it presses at least this (Pa).  Null: the patch's mean
    #: pressure when the sponge presses with the coverage force
    #: (:meth:`CleaningTask.coverage_force`).
    wiping_pressure_Pa: float | None = None
    #: How often the contact surfaces are sampled for the coverage (s): the patch moves under
    #: 2 mm between samples at the teacher's speeds.
    contact_sample_period_s: float = 0.02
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


@dataclass(frozen=True)
class SpongeContact:
    """The sponge's hydroelastic contact: a compliant sphere of radius R and modulus E on a
    rigid plane.  Drake's pressure field of a compliant sphere is E (1 - r/R), r the distance
    to its centre; pressed d deep (h = R - d the centre's height) the patch is a disk of
    radius sqrt(R^2 - h^2), the pressure at rho from its centre E (1 - sqrt(h^2 + rho^2)/R),
    and the force F(d) = 2 pi E (R^2/6 - h^2/2 + h^3/(3R)) (about pi E d^2 when shallow)."""

    radius_m: float
    modulus_Pa: float
    #: Hunt and Crossley's dissipation d (s/m): the force pressed at a speed v is F (1 + d v),
    #: a damper of d F (N s/m) in the force layer's loop.
    dissipation_s_per_m: float = 0.0

    @classmethod
    def from_tool(cls, url: str) -> SpongeContact:
        """The tool model's compliant hydroelastic sphere (its ``hydroelastic_modulus`` and
        ``hunt_crossley_dissipation``)."""
        return _sponge_contact(url)

    def force(self, depth: float) -> float:
        R, h = self.radius_m, self.radius_m - float(np.clip(depth, 0.0, self.radius_m))
        return 2.0 * np.pi * self.modulus_Pa * (R * R / 6 - h * h / 2 + h**3 / (3 * R))

    def depth(self, force: float) -> float:
        """The compression (m) that presses ``force`` (N)."""
        from scipy.optimize import brentq

        if force <= 0:
            return 0.0
        if force >= self.force(self.radius_m):
            raise ValueError(f"SpongeContact: {force} N is past the sphere's whole depth")
        return float(brentq(lambda d: self.force(d) - force, 0.0, self.radius_m, xtol=1e-12))

    def patch_area(self, force: float) -> float:
        d = self.depth(force)
        return float(np.pi * (2 * self.radius_m * d - d * d))

    def mean_pressure(self, force: float) -> float:
        """F / patch area (Pa); 0 without force (the shallow limit E d / 2R)."""
        return float(force / self.patch_area(force)) if force > 0 else 0.0

    def secant_stiffness(self, force: float) -> float:
        """F / d(F) (N/m): the linear spring that presses ``force`` at the same depth."""
        return float(force / self.depth(force))

    def tangent_stiffness(self, force: float) -> float:
        """dF/dd at ``force`` (N/m): 2 pi E h d / R."""
        d = self.depth(force)
        return float(2 * np.pi * self.modulus_Pa * (self.radius_m - d) * d / self.radius_m)

    def damping(self, force: float) -> float:
        """dF/dv at ``force`` (N s/m): d F."""
        return float(self.dissipation_s_per_m * max(float(force), 0.0))

    def pressing_radius(self, force: float, pressure: float) -> float:
        """Radius (m) of the part of the patch pressing at least ``pressure`` (Pa)."""
        h = self.radius_m - self.depth(force)
        r = self.radius_m * (1.0 - pressure / self.modulus_Pa)
        return float(np.sqrt(max(r * r - h * h, 0.0)))


@cache
def _sponge_contact(url: str) -> SpongeContact:
    from pydrake.geometry import SceneGraph, Sphere
    from pydrake.multibody.plant import MultibodyPlant

    from ..world.scene import make_parser

    plant = MultibodyPlant(0.0)
    scene_graph = SceneGraph()
    plant.RegisterAsSourceForSceneGraph(scene_graph)
    make_parser(plant).AddModels(url=url)
    plant.Finalize()
    inspector = scene_graph.model_inspector()
    for gid in inspector.GetAllGeometryIds():
        props = inspector.GetProximityProperties(gid)
        shape = inspector.GetShape(gid)
        if (
            props is not None
            and isinstance(shape, Sphere)
            and props.HasProperty("hydroelastic", "hydroelastic_modulus")
        ):
            d = (
                props.GetProperty("material", "hunt_crossley_dissipation")
                if props.HasProperty("material", "hunt_crossley_dissipation")
                else 0.0
            )
            return SpongeContact(
                float(shape.radius()),
                float(props.GetProperty("hydroelastic", "hydroelastic_modulus")),
                float(d),
            )
    raise InputError(
        f"{url}: no compliant hydroelastic sphere (drake:hydroelastic_modulus) "
        "to predict the sponge's contact patch from"
    )


def _rows(lo: float, hi: float, spacing: float, jitter: float, rng) -> np.ndarray:
    """Row positions from ``lo`` to ``hi`` at about ``spacing``, each interior row moved by
    up to +-jitter/2 of the spacing (kept in order)."""
    n = max(1, int(np.ceil((hi - lo) / spacing - 1e-9)) + 1)
    y = np.linspace(lo, hi, n)
    if n > 2:
        step = (hi - lo) / (n - 1)
        y[1:-1] += jitter * step * rng.uniform(-0.5, 0.5, n - 2)
    return y


def _boustrophedon(
    x_half: float,
    rows: np.ndarray,
    samples_per_m: float = 4000.0,
    end_extra: float = 0.0,
    turns_beyond: bool = False,
) -> np.ndarray:
    """Points (N, 2) along rows ``rows`` (y values) from -x_half to +x_half and back,
    neighbouring rows joined by half-circles that bulge to +-x_half (the rows end a turn's
    radius before; ``turns_beyond``: the rows run to +-x_half and the turns bulge a radius
    past it); the first row starts, and the last ends, ``end_extra`` farther out."""
    pts = []
    direction = 1.0
    for k, y in enumerate(rows):
        r_next = 0.5 * (rows[k + 1] - y) if k + 1 < len(rows) else 0.0
        r_prev = 0.5 * (y - rows[k - 1]) if k > 0 else 0.0
        if turns_beyond:
            r_next_in = r_prev_in = 0.0
        else:
            r_next_in, r_prev_in = r_next, r_prev
        # (The radii are signed: negative where the rows run downwards.)
        a = -direction * (x_half - abs(r_prev_in)) if k > 0 else -direction * (x_half + end_extra)
        b = (
            direction * (x_half - abs(r_next_in))
            if k + 1 < len(rows)
            else direction * (x_half + end_extra)
        )
        n = max(2, int(abs(b - a) * samples_per_m))
        pts.append(np.column_stack([np.linspace(a, b, n), np.full(n, y)]))
        if k + 1 < len(rows):
            m = max(8, int(np.pi * r_next * samples_per_m))
            phi = np.linspace(-0.5 * np.pi, 0.5 * np.pi, m)[1:-1]
            cx, cy = b, y + r_next
            pts.append(
                np.column_stack(
                    [cx + direction * abs(r_next) * np.cos(phi), cy + r_next * np.sin(phi)]
                )
            )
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
    if cfg.wiping_width_m is None or cfg.stroke_spacing_m is None:
        raise ValueError(
            "stroke_pattern: resolve the wiping width and the stroke spacing "
            "first (CleaningTask.resolved)"
        )
    R = 0.5 * cfg.wiping_width_m
    inset = cfg.edge_inset_fraction * R
    if cfg.pattern == "zigzag":
        rows = _rows(
            -0.5 * h + inset, 0.5 * h - inset, cfg.stroke_spacing_m, cfg.spacing_jitter, rng
        )
        # A person wipes each row to its end and turns over the edge: the rows run to the
        # inset and the turns bulge past it (turned inside, a row's end left the region's
        # edge between two turns on one side unwiped: 5 % of a 12 x 8 cm region at 6 N).
        return _resample(_boustrophedon(0.5 * w - inset, rows[::-1], turns_beyond=True), 5e-4)
    # circular: loops of radius r whose centre runs along rows 2r + R apart (each row's
    # loops wipe a band r + R either side of it; R half the wiping width).
    r = cfg.circle_radius_m
    reach = r + inset
    rows = (
        _rows(-0.5 * h + reach, 0.5 * h - reach, 2.0 * r + R, cfg.spacing_jitter, rng)
        if h > 2 * reach
        else np.array([0.0])
    )
    # The loops' radius is blended in over the first loop and out over the last: the rows
    # run a radius farther there.
    centre = _resample(_boustrophedon(max(0.5 * w - reach, 1e-3), rows[::-1], end_extra=r), 2e-4)
    s = _arc_length(centre)
    theta = 2.0 * np.pi * s / cfg.stroke_spacing_m
    loops = centre + r * np.column_stack([np.cos(theta), np.sin(theta)])
    # Start and end on the loop's circle: blend in the radius over the first and last loop.
    blend = np.clip(np.minimum(s, s[-1] - s) / (0.5 * cfg.stroke_spacing_m), 0.0, 1.0)[:, None]
    return _resample(centre + blend * (loops - centre), 5e-4)


def stroke_recording(
    cfg: CleaningConfig, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray]:
    """A person's wiping stroke as a recording: times (N,) in 0..1 and positions (N, 2).

    The speed along the stroke is slower in the turns (``turn_slowdown_m``) and modulated by a
    slow random factor (``speed_jitter``); the times are normalized (the teacher stretches them
    to the demonstration's duration)."""
    p = stroke_pattern(cfg, rng)
    s = _arc_length(p)
    # The curvature averaged over +-10 mm of stroke: the heading's change over that arc (a
    # pointwise second difference reads the resampling's corner cuts as curvatures of
    # 1e3-1e5 /m, which slowed the strokes to a crawl for half the recording).
    heading = np.unwrap(np.arctan2(*np.gradient(p, axis=0).T[::-1]))
    half = max(1, int(round(0.01 / max(np.median(np.diff(s)), 1e-12))))
    ahead = np.minimum(np.arange(len(p)) + half, len(p) - 1)
    behind = np.maximum(np.arange(len(p)) - half, 0)
    kappa = np.abs(heading[ahead] - heading[behind]) / np.maximum(s[ahead] - s[behind], 1e-12)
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


def region_cells(cfg: CleaningConfig) -> tuple[np.ndarray, int]:
    """Centres (M, 2) of the region's cells (row by row, x fastest) and the cells per row."""
    w, h = cfg.region_m
    c = cfg.coverage_cell_m
    xs = (np.arange(int(np.ceil(w / c))) + 0.5) * c - 0.5 * w
    ys = (np.arange(int(np.ceil(h / c))) + 0.5) * c - 0.5 * h
    return np.stack(np.meshgrid(xs, ys, indexing="xy"), -1).reshape(-1, 2), len(xs)


def disk_coverage(
    cfg: CleaningConfig, centre: np.ndarray, axes: np.ndarray, points: np.ndarray, radii
) -> tuple[float, np.ndarray, np.ndarray]:
    """Share of the region's cells within ``radii`` (one, or one per point) of a point
    (N, 3), projected into the region's plane; also the cells (M, 2) and the wiped mask."""
    from scipy.spatial import cKDTree

    cells, _ = region_cells(cfg)
    wiped = np.zeros(len(cells), bool)
    pts = (np.atleast_2d(np.asarray(points, float)) - centre) @ axes
    r = np.broadcast_to(np.asarray(radii, float), (len(pts),))
    keep = r > 0
    if keep.any():
        hits = cKDTree(cells).query_ball_point(pts[keep], r[keep])
        idx = [np.asarray(h, int) for h in hits if len(h)]
        if idx:
            wiped[np.concatenate(idx)] = True
    return float(wiped.mean()), cells, wiped


def triangle_coverage(
    cfg: CleaningConfig,
    centre: np.ndarray,
    axes: np.ndarray,
    triangles: np.ndarray,
    chunk: int = 20000,
) -> tuple[float, np.ndarray, np.ndarray]:
    """Share of the region's cells whose centre lies inside one of ``triangles`` (K, 3, 3),
    projected into the region's plane (a patch's pressing faces: they tile it, so every cell
    under the pressing part of a patch is counted once); also the cells and the mask."""
    cells, nx = region_cells(cfg)
    ny = len(cells) // nx
    wiped = np.zeros((ny, nx), bool)
    tri = (np.asarray(triangles, float).reshape(-1, 3, 3) - centre) @ axes  # (K, 3, 2)
    if not len(tri):
        return 0.0, cells, wiped.ravel()
    c = cfg.coverage_cell_m
    w, h = cfg.region_m
    lo = np.floor((tri.min(axis=1) + [0.5 * w, 0.5 * h]) / c - 0.5).astype(int)
    span = int((np.ceil((tri.max(axis=1) - tri.min(axis=1)) / c) + 2).max())
    off = np.stack(np.meshgrid(np.arange(span), np.arange(span), indexing="xy"), -1).reshape(-1, 2)
    for s in range(0, len(tri), chunk):
        T, L = tri[s : s + chunk], lo[s : s + chunk]
        ij = L[:, None, :] + off[None]  # (k, S, 2)
        q = (ij + 0.5) * c - [0.5 * w, 0.5 * h]
        a, b, d = T[:, None, 0], T[:, None, 1], T[:, None, 2]

        def side(u, v, q=q):
            return (v[..., 0] - u[..., 0]) * (q[..., 1] - u[..., 1]) - (v[..., 1] - u[..., 1]) * (
                q[..., 0] - u[..., 0]
            )

        s1, s2, s3 = side(a, b), side(b, d), side(d, a)
        inside = ((s1 >= 0) & (s2 >= 0) & (s3 >= 0)) | ((s1 <= 0) & (s2 <= 0) & (s3 <= 0))
        inside &= (ij[..., 0] >= 0) & (ij[..., 0] < nx) & (ij[..., 1] >= 0) & (ij[..., 1] < ny)
        wiped[ij[..., 1][inside], ij[..., 0][inside]] = True
    wiped = wiped.ravel()
    return float(wiped.mean()), cells, wiped


def contact_patch_probe(tool_geometries, surface_geometries, period: float, pressure: float):
    """A Drake system sampling the plant's hydroelastic contact surfaces between the tool and
    the surface (geometry ids) every ``period`` s; evaluation only, nothing in the loop reads
    it.  Input ``contact_results_input``; ``result()`` after the run, per sample: the time,
    the number of patches, their total area (m^2) and force (N); and the faces that press at
    least ``pressure`` (Pa, at their centroid) as triangles (a fan of each polygon), for
    :func:`triangle_coverage`.  Python per sample, about one call per face and vertex: hence
    a logging rate, not every plant step."""
    return _probe_class()(tool_geometries, surface_geometries, period, pressure)


@cache
def _probe_class():
    from pydrake.common.value import AbstractValue
    from pydrake.multibody.plant import ContactResults
    from pydrake.systems.framework import LeafSystem

    class ContactPatchProbe(LeafSystem):
        def __init__(self, tool_geometries, surface_geometries, period, pressure):
            super().__init__()
            self._tool = set(tool_geometries)
            self._surface = set(surface_geometries)
            self._pressure = float(pressure)
            self.contact_results_input = self.DeclareAbstractInputPort(
                "contact_results", AbstractValue.Make(ContactResults())
            )
            self.DeclareInitializationPublishEvent(self._reset)
            self.DeclarePeriodicPublishEvent(float(period), 0.0, self._sample)
            self._reset(None)

        def _reset(self, context):
            self._t, self._n, self._area, self._force, self._tri, self._tri_t = (
                [],
                [],
                [],
                [],
                [],
                [],
            )

        def _sample(self, context):
            results = self.contact_results_input.Eval(context)
            n, area, force = 0, 0.0, 0.0
            for i in range(results.num_hydroelastic_contacts()):
                info = results.hydroelastic_contact_info(i)
                s = info.contact_surface()
                pair = {s.id_M(), s.id_N()}
                if not (pair & self._tool and pair & self._surface):
                    continue
                n += 1
                area += s.total_area()
                force += float(np.linalg.norm(info.F_Ac_W().translational()))
                mesh, field = (
                    (s.tri_mesh_W(), s.tri_e_MN())
                    if s.is_triangle()
                    else (s.poly_mesh_W(), s.poly_e_MN())
                )
                verts = None
                for f in range(s.num_faces()):
                    if field.EvaluateCartesian(f, s.centroid(f)) < self._pressure:
                        continue
                    if verts is None:
                        verts = np.array([mesh.vertex(v) for v in range(mesh.num_vertices())])
                    e = mesh.element(f)
                    k = [e.vertex(j) for j in range(e.num_vertices())]
                    for j in range(1, len(k) - 1):
                        self._tri.append(verts[[k[0], k[j], k[j + 1]]])
                        self._tri_t.append(len(self._t))
            self._t.append(context.get_time())
            self._n.append(n)
            self._area.append(area)
            self._force.append(force)

        def result(self) -> dict:
            return {
                "t": np.asarray(self._t),
                "patches": np.asarray(self._n),
                "area_m2": np.asarray(self._area),
                "force_N": np.asarray(self._force),
                "triangles": (np.asarray(self._tri) if self._tri else np.zeros((0, 3, 3))),
                "triangle_sample": np.asarray(self._tri_t, int),
                "pressure_Pa": self._pressure,
            }

    return ContactPatchProbe


#: The start posture's hint for wiping a table in front of the UR5 (rad): elbow up, the
#: sponge pointing down (:mod:`fmil_drake.world.posture` keeps it where it clears the scene).
TABLE_POSTURE_HINT = (0.458, -1.61, -2.071, -1.031, 1.571, 0.0)


class CleaningTask(Task):
    name = "cleaning"
    Config = CleaningConfig
    default_scenario = "cleaning"
    tool_url = model_url("sponge/sponge.sdf")
    extent_field = "cleaning.region_m"
    measure_docs = {
        "coverage_fraction": (
            "-",
            "share of the region the simulated contact wiped (see coverage_footprint)",
        ),
        "coverage_footprint": (
            "-",
            "contact_surface: the hydroelastic patches' faces pressing "
            "at least wiping_pressure_Pa; sphere_overlap: the contact "
            "sphere's overlap with the surface (point contact)",
        ),
        "contact_patch_area_mean_m2": ("m^2", "the contact patch's mean area while wiping"),
        "stroke_spacing_m": ("m", "the teacher's stroke spacing (derived from the patch)"),
    }
    figures = [("coverage.png", "Which part of the region did the pad wipe, pressing?")]

    def validate(self, scenario) -> None:
        cfg = self.settings(scenario)
        if cfg.pattern not in ("zigzag", "circular"):
            raise InputError(
                f"cleaning.pattern: expected 'zigzag' or 'circular', got {cfg.pattern!r}"
            )
        if len(cfg.region_m) != 2 or not all(v > 0 for v in cfg.region_m):
            raise InputError(
                f"cleaning.region_m: expected [width, height], both positive, got {cfg.region_m!r}"
            )
        for name in (
            "pad_diameter_m",
            "stroke_spacing_m",
            "circle_radius_m",
            "coverage_cell_m",
            "wiping_width_m",
            "wiping_pressure_Pa",
            "contact_sample_period_s",
        ):
            value = getattr(cfg, name)
            if value is not None and not value > 0:
                raise InputError(f"cleaning.{name}: must be positive, got {value!r}")
        if min(cfg.region_m) <= cfg.pad_diameter_m:
            raise InputError(
                f"cleaning.region_m: {cfg.region_m} is not larger than the pad "
                f"({cfg.pad_diameter_m} m across); wipe it in one press"
            )
        if cfg.coverage_force_N is not None and not cfg.coverage_force_N >= 0:
            raise InputError(
                f"cleaning.coverage_force_N: must be >= 0 (or null), got {cfg.coverage_force_N!r}"
            )
        if not 0 < cfg.coverage_force_fraction <= 1:
            raise InputError(
                "cleaning.coverage_force_fraction: expected 0 < x <= 1, got "
                f"{cfg.coverage_force_fraction!r}"
            )
        if not cfg.max_coverage_force_N >= 0:
            raise InputError(
                f"cleaning.max_coverage_force_N: must be >= 0, got {cfg.max_coverage_force_N!r}"
            )
        if not 0 <= cfg.min_coverage_fraction <= 1:
            raise InputError(
                f"cleaning.min_coverage_fraction: expected 0..1, got {cfg.min_coverage_fraction!r}"
            )
        if not 0.0 <= cfg.spacing_jitter < 1.0 or not 0.0 <= cfg.speed_jitter < 1.0:
            raise InputError("cleaning.spacing_jitter, speed_jitter: expected 0 <= x < 1")
        r = self.resolved(scenario)
        if cfg.pattern == "zigzag" and r.stroke_spacing_m > r.wiping_width_m:
            raise InputError(
                f"cleaning.stroke_spacing_m: {r.stroke_spacing_m} m leaves "
                f"stripes between the rows (the sponge wipes "
                f"{r.wiping_width_m:.4f} m across at the force goal)"
            )

    def coverage_force(self, scenario) -> float:
        """The pressing force (N) a wiped cell needs: ``cleaning.coverage_force_N``, or where
        null ``coverage_force_fraction`` of the force goal, at most ``max_coverage_force_N``."""
        cfg = self.settings(scenario)
        if cfg.coverage_force_N is not None:
            return float(cfg.coverage_force_N)
        return float(
            min(cfg.max_coverage_force_N, cfg.coverage_force_fraction * scenario.force.goal_N)
        )

    def sponge(self, scenario=None) -> SpongeContact:
        """The tool's hydroelastic contact law (the model file's sphere and modulus)."""
        return SpongeContact.from_tool(self.tool_url)

    def stiffness_prior(self, scenario, force_N: float) -> float:
        """The sponge's secant stiffness F / d(F) at ``force_N`` (the layer's depth is f / k;
        the law's force grows with the depth's square, so the prior follows the goal)."""
        return self.sponge(scenario).secant_stiffness(max(float(force_N), 0.1))

    def contact_loop_prior(self, scenario, force_N: float) -> tuple[float | None, float]:
        """The sponge's law at ``force_N``: its tangent stiffness and its damping, both
        growing with the force (at 27 N 1.3 and 2.7 times those at 10 N): the admittance
        derived from them keeps the loop's margins at any goal."""
        sponge = self.sponge(scenario)
        force = max(float(force_N), 0.1)
        return sponge.tangent_stiffness(force), sponge.damping(force)

    def dissipation_prior(self, scenario) -> float:
        """The sponge's Hunt and Crossley dissipation (the tool model's)."""
        return self.sponge(scenario).dissipation_s_per_m

    def compression_prior(self, scenario) -> list[list[float]]:
        """The sponge's law, depth against force, to 80 % of its radius: the force grows
        with the depth's square at first, so f / k at one stiffness is too deep at light
        forces and too shallow past the goal, and the surface estimate took the difference
        for the surface's tilt."""
        sponge = self.sponge(scenario)
        depths = np.linspace(0.0, 0.8 * sponge.radius_m, 161)
        return [[sponge.force(d) for d in depths], depths.tolist()]

    def scenario_defaults(self, data: dict) -> dict:
        """A sponge wiping a table: hydroelastic contact (the patches are what the coverage
        counts); the force layer's settings for the soft pad; the verdict's cleaning limits;
        the press test from further above (the pad's contact is deep); on a table, a posture
        hint with the elbow up and the sponge pointing down."""
        normal = np.asarray((data.get("board") or {}).get("normal") or [0.0, 0.0, 0.0], float)
        on_table = normal[2] > 0.7 * max(np.linalg.norm(normal), 1e-12)
        return {
            **({"robot": {"q0": list(TABLE_POSTURE_HINT)}} if on_table else {}),
            # The sponge meets the surface in a contact patch (the pen and the arm keep point
            # contact: they have no hydroelastic properties).
            "simulation": {"contact_model": "hydroelastic_with_fallback"},
            # The admittance is derived from the contact loop with the pad's tangent
            # stiffness and damping at the force goal (contact_loop_prior): the foam's force
            # grows with its speed in proportion to the force (Hunt and Crossley), so a gain
            # fixed for one force loses its margin at a harder press; a gain margin of 3
            # (docs/RESULTS.md, "Cleaning").  The pad starts 15 mm above the assumed surface,
            # searches at 20 mm/s and its offset may reach 30 mm.  The surface estimate's
            # per-sample noise: the pad's compression is read through the estimate, an error
            # of 0.3-0.5 mm that holds for about 50 updates, so 0.3 mm x sqrt(50), 2 mm a
            # sample; taken as white, the fit reads it as the surface's tilt.
            "force_layer": {
                "derive_admittance": True,
                "min_gain_margin": 3.0,
                "surface_noise_m": 0.002,
                "standoff_m": 0.015,
                "search_speed": 0.02,
                "max_speed": 0.02,
                "max_offset_m": 0.03,
            },
            # The pad on the surface for at least 98 % of the wiping, the force within 1 N
            # RMS at any pressing force (no share of the goal: 1 N is the floor).
            "checks": {"min_contact_fraction": 0.98, "force_rmse_fraction": 0.0},
            # Wiping drags the pad against the surface's friction: the controller predicts the
            # measured state forward (cut gains let the wrists lag).  The prediction's free-arm
            # model leaves out the pad, and with the latency-free gains wrist 2 (the lightest
            # joint that moves the pad across the surface) rings at the control period's
            # Nyquist frequency after its reversals; the gains keep the margin of a quarter
            # period of residual delay (a margin for this task, not derived from the models;
            # figures in docs/RESULTS.md, "Cleaning").
            "rbfnn": {"latency_compensation": True, "compensated_delay_cycles": 0.25},
            # identify's press test starts 5 mm above the surface; its depth is derived
            # (identification.press_depth_m null: the goal through the pad and the servo).
            "identification": {"press_standoff_m": 0.005},
        }

    def wiping_pressure(self, scenario) -> float:
        """The pressure (Pa) a patch face needs to wipe: ``cleaning.wiping_pressure_Pa``, or
        the patch's mean pressure pressing with the coverage force."""
        cfg = self.settings(scenario)
        if cfg.wiping_pressure_Pa is not None:
            return float(cfg.wiping_pressure_Pa)
        return self.sponge(scenario).mean_pressure(self.coverage_force(scenario))

    def resolved(self, scenario) -> CleaningConfig:
        """The scenario's cleaning settings with the wiping width and the stroke spacing
        derived where null: the band where the predicted patch presses at least the wiping
        pressure at the force goal, and that width over 1 + ``spacing_jitter``."""
        cfg = self.settings(scenario)
        width = cfg.wiping_width_m
        if width is None:
            width = 2.0 * self.sponge(scenario).pressing_radius(
                scenario.force.goal_N, self.wiping_pressure(scenario)
            )
            if not width > 0:
                raise InputError(
                    f"cleaning: at force.goal_N {scenario.force.goal_N} N the "
                    "sponge's patch presses nowhere at the wiping pressure "
                    f"({self.wiping_pressure(scenario):.0f} Pa); raise the goal "
                    "or lower cleaning.coverage_force_N"
                )
        spacing = (
            width / (1.0 + cfg.spacing_jitter)
            if cfg.stroke_spacing_m is None
            else cfg.stroke_spacing_m
        )
        return replace(cfg, wiping_width_m=float(width), stroke_spacing_m=float(spacing))

    def demonstration_label(self, scenario) -> str:
        return f"cleaning_{self.settings(scenario).pattern}"

    def teaching_path(self, scenario, recording: int):
        from ..world.scene import board_pose
        from ..world.teaching import teaching_path

        cfg = self.resolved(scenario)
        rng = np.random.default_rng([scenario.seed, recording, 17])
        t, p = stroke_recording(cfg, rng)
        X = board_pose(scenario.board.center, scenario.board_normal).GetAsMatrix4()
        width = float(p[:, 0].max() - p[:, 0].min())
        path = teaching_path(
            t,
            p,
            X,
            width,
            scenario.demonstration.duration_s,
            scenario.simulation.time_step,
            scenario.force.goal_N,
            scenario.force_profile,
            rng,
        )
        # teaching_path centres the stroke's bounding box on the board centre; put it back
        # where the pattern has it (the region's centre is its origin).
        shift = 0.5 * (p.min(axis=0) + p.max(axis=0))
        path.position += X[:3, :2] @ shift
        return path

    def contact_probe(self, scenario, scene):
        """The contact patches' probe (:func:`contact_patch_probe`) under hydroelastic
        contact; None under point contact (no patches to sample)."""
        if scenario.simulation.contact_model == "point":
            return None
        plant = scene.plant
        return contact_patch_probe(
            plant.GetCollisionGeometriesForBody(scene.pen_tip.body()),
            plant.GetCollisionGeometriesForBody(scene.board_surface.body()),
            self.settings(scenario).contact_sample_period_s,
            self.wiping_pressure(scenario),
        )

    def wiped(self, run: TaskRun) -> dict:
        """What the run wiped: ``{fraction, cells, mask, footprint, patch_area}``.

        From the sampled contact surfaces where there are any (the faces pressing at least
        the wiping pressure, in the working phase); else from the contact sphere's overlap
        with the real surface where the true force is at least the coverage force."""
        cfg = self.settings(run.scenario)
        centre, axes = region_frame(run.scenario)
        probe = run.contact
        if probe is not None and len(probe["t"]) and probe["patches"].any():
            k = np.clip(np.searchsorted(run.t, probe["t"] - 1e-9), 0, len(run.t) - 1)
            working = run.active[k]
            tri = probe["triangles"][working[probe["triangle_sample"]]]
            frac, cells, mask = triangle_coverage(cfg, centre, axes, tri)
            on = working & (probe["patches"] > 0)
            area = float(probe["area_m2"][on].mean()) if on.any() else 0.0
            return {
                "fraction": frac,
                "cells": cells,
                "mask": mask,
                "footprint": "contact_surface",
                "patch_area": area,
            }
        R = self.sponge(run.scenario).radius_m
        n_assumed = np.asarray(run.scenario.board_normal, float)
        sphere = run.tip + R * n_assumed  # the tool's axis is kept along -n
        depth = R - (sphere - run.surface_center) @ run.surface_normal
        pressing = (
            run.active
            & run.in_contact
            & (depth > 0)
            & (run.normal_force >= self.coverage_force(run.scenario))
        )
        d = np.clip(depth[pressing], 0.0, R)
        radii = np.sqrt(2 * R * d - d * d)
        frac, cells, mask = disk_coverage(cfg, centre, axes, run.tip[pressing], radii)
        area = float(np.mean(np.pi * radii**2)) if len(radii) else 0.0
        return {
            "fraction": frac,
            "cells": cells,
            "mask": mask,
            "footprint": "sphere_overlap",
            "patch_area": area,
        }

    def measures(self, run: TaskRun) -> dict:
        cfg = self.resolved(run.scenario)
        w = self.wiped(run)
        return {
            "coverage_fraction": w["fraction"],
            "coverage_force_N": self.coverage_force(run.scenario),
            "coverage_footprint": w["footprint"],
            "contact_patch_area_mean_m2": w["patch_area"],
            "wiping_pressure_Pa": self.wiping_pressure(run.scenario),
            "wiping_width_m": cfg.wiping_width_m,
            "stroke_spacing_m": cfg.stroke_spacing_m,
            "region_m": list(cfg.region_m),
            "pattern": cfg.pattern,
        }

    def failures(self, run: TaskRun, measures: dict) -> list[dict]:
        cfg = self.settings(run.scenario)
        frac = measures["coverage_fraction"]
        if frac >= cfg.min_coverage_fraction:
            return []
        how = (
            f"its contact patches pressing at least {measures['wiping_pressure_Pa']:.0f} Pa"
            if measures["coverage_footprint"] == "contact_surface"
            else f"pressing at least {measures['coverage_force_N']:g} N"
        )
        return [
            {
                "check": "coverage",
                "value": frac,
                "limit": cfg.min_coverage_fraction,
                "detail": f"the sponge wiped {100 * frac:.1f} % of the {cfg.region_m[0]:g} x "
                f"{cfg.region_m[1]:g} m region with {how} "
                f"(cleaning.min_coverage_fraction "
                f"{100 * cfg.min_coverage_fraction:.0f} %)",
            }
        ]

    def replay_trace(self, run: TaskRun) -> tuple[np.ndarray, float]:
        """The wiped band: where the sponge presses at least coverage_force_N, as wide as
        the band it wipes at the force goal."""
        return (
            run.active & run.in_contact & (run.normal_force >= self.coverage_force(run.scenario)),
            self.resolved(run.scenario).wiping_width_m,
        )

    def plots(self, run: TaskRun, measures: dict, out_dir: Path) -> list[str]:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        cfg = self.settings(run.scenario)
        centre, axes = region_frame(run.scenario)
        wipe = self.wiped(run)
        frac, wiped = wipe["fraction"], wipe["mask"]
        c = cfg.coverage_cell_m
        nx = int(np.ceil(cfg.region_m[0] / c))
        img = wiped.reshape(-1, nx)
        w, h = cfg.region_m
        fig, ax = plt.subplots(figsize=(6, 4.5))
        ax.imshow(
            img,
            origin="lower",
            extent=[-w / 2, w / 2, -h / 2, h / 2],
            cmap="Greens",
            vmin=-0.3,
            vmax=1.2,
            interpolation="nearest",
        )
        uv = (run.tip[run.active] - centre) @ axes
        ax.plot(uv[:, 0], uv[:, 1], lw=0.6, color="k", label="tool tip (reproduction)")
        ax.set_xlabel("surface x (m)")
        ax.set_ylabel("surface y (m)")
        how = (
            f"patches >= {measures['wiping_pressure_Pa'] / 1e3:.1f} kPa"
            if wipe["footprint"] == "contact_surface"
            else f"sphere overlap, >= {measures['coverage_force_N']:g} N"
        )
        ax.set_title(f"Wiped ({how}): {100 * frac:.1f} % of the region")
        ax.legend(loc="upper right", fontsize=8)
        ax.set_aspect("equal")
        fig.tight_layout()
        fig.savefig(Path(out_dir) / "coverage.png", dpi=120)
        plt.close(fig)
        return ["coverage.png"]


CLEANING = register_task(CleaningTask())
