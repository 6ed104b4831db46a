"""ForceMotionSkill: learn motion + force from demonstrations, generate, save and load.

Learning (paper Sec. 2.2 and 3.1):

1. every demonstration is time-normalized (``x = (t - t0) / tau_k``) and turned into forcing-term
   targets for the motion (Eq. 14) and for the pressing force (Eq. 15);
2. the mean targets are fitted with one shared design matrix (motion and force share phase and
   tau);
3. the fit residual is refined by a BLS compensation (Eq. 18-25) with enhancement nodes added one
   at a time (Greville) up to ``reproduction_nodes``;
4. with two or more demonstrations an SVD style model (Eq. 26-31) captures their variations.

With ``config.rhythm.enabled`` (beyond the paper, for wiping in circles) each demonstration is
first split into a slow carrier and a periodic loop around it
(:func:`~fmil_drake.learning.rhythmic.periodic_part`): the steps above learn the carrier and
the pressing force, and a rhythmic DMP (:class:`~fmil_drake.learning.rhythmic.RhythmicDMP`)
learns one period of the loop from all the demonstrations' turns.  Generation adds the loop,
faded in and out, to the generated carrier, with its amplitude and frequency given per sample
(run-time modulation); the loop's centre is the carrier.

Generation is an open-loop evaluation: the forcing term is tabulated in normalized time and the
exact linear rollout runs in ``lfilter``.  With obstacles, the path is refined by BLS
enhancement nodes alone (:mod:`.detour`): a local detour target, its forcing compensation (Eq. 25),
nodes added one at a time until the path keeps ``d_min`` (the whole arm's clearance with a
clearance model from :mod:`fmil_drake.world.arm_clearance`; the tip's otherwise); the history after
0, 1, 2, ... nodes is returned (paper Fig. 4d).

The skill file is a versioned ``.npz`` (no pickles) written atomically.
"""

from __future__ import annotations

import json
import os
import tempfile
import zipfile
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import numpy as np

from .alignment import align_by_progress
from .augmented import AugmentationConfig, AugmentedForcing, RefinementStep
from .detour import DetourConfig, PointClearance, detour_target, detour_windows, refine_with_nodes
from .dmp import (
    DMP,
    DMPConfig,
    ForceDMP,
    ForcingTable,
    _validate_time,
    bin_average,
    contact_level,
    fit_forcing_weights,
    forcing_target,
    linear_rollout,
    regression_bins,
)
from .obstacles import (
    ObstacleAvoidanceError,
    SteeringConfig,
    as_spheres,
    avoidance_target,
)
from .phase import normalized_time
from .rhythmic import RhythmicConfig, RhythmicDMP, fade_envelope, periodic_part, shared_phases
from .style import StyleConfig, StyleModel

__all__ = [
    "SkillConfig",
    "Demonstration",
    "GeneratedTrajectory",
    "ForceMotionSkill",
    "SkillFileError",
    "SKILL_FILE_FORMAT",
    "SKILL_FILE_VERSION",
]

SKILL_FILE_FORMAT = "fmil_drake.ForceMotionSkill"
SKILL_FILE_VERSION = 1
#: default sample period of ``generate(duration)``.
DEFAULT_DT: float = 1e-3


class SkillFileError(ValueError):
    """A skill file is missing, corrupted, of another version or holds inconsistent arrays."""


@dataclass(frozen=True)
class SkillConfig:
    """Everything that configures learning and generation (paper values as defaults)."""

    n_basis: int = 200
    alpha: float = 60.0
    beta: float = 15.0
    force_alpha: float = 60.0
    force_beta: float = 15.0
    s_end: float = 0.01
    basis_width: float = 1.0
    regularization: float = 1e-9
    #: forcing-regression bins per basis function: fewer bins average the noisy force
    #: estimate's second derivative over wider stretches, and the force DMP then misses
    #: the demonstrations' mean force (docs/RESULTS.md, "Table 1, side by side")
    samples_per_basis: int = 50
    table_per_basis: int = 32
    spatial_scaling: str = "none"
    #: at most this many BLS enhancement nodes refining the reproduction (0: none)
    reproduction_nodes: int = 15
    #: a refinement step (the first fit, then each node) is kept only if it lowers the forcing
    #: residual's RMS by at least this fraction: nodes that change nothing are not counted
    reproduction_min_gain: float = 1e-3
    reproduction: AugmentationConfig = field(
        default_factory=lambda: AugmentationConfig(n_features=20, max_nodes=15)
    )
    #: the enhancement nodes that learn the avoidance (features: :class:`DetourConfig`'s local
    #: ones)
    avoidance: AugmentationConfig = field(
        default_factory=lambda: AugmentationConfig(
            enhancement_scale=2.0, regularization=1e-12, max_nodes=60
        )
    )
    detour: DetourConfig = field(default_factory=DetourConfig)
    steering: SteeringConfig = field(default_factory=SteeringConfig)
    style: StyleConfig = field(default_factory=StyleConfig)
    #: A periodic loop around the discrete motion (wiping in circles); off by default.
    rhythm: RhythmicConfig = field(default_factory=RhythmicConfig)
    #: Re-time the demonstrations before averaging them: "none" (the paper: equal normalized
    #: time) or "progress" (equal shares of each one's path, :mod:`.alignment`).
    time_alignment: str = "none"
    d_min: float = 0.06  #: required clearance from every obstacle surface (m)
    require_clearance: bool = True  #: raise ObstacleAvoidanceError if max nodes do not reach d_min
    seed: int = 0

    def dmp_config(self) -> DMPConfig:
        return DMPConfig(
            n_basis=self.n_basis,
            alpha=self.alpha,
            beta=self.beta,
            s_end=self.s_end,
            basis_width=self.basis_width,
            regularization=self.regularization,
            samples_per_basis=self.samples_per_basis,
            table_per_basis=self.table_per_basis,
        )

    def to_json(self) -> str:
        return json.dumps(asdict(self), sort_keys=True)

    @classmethod
    def from_json(cls, text: str) -> SkillConfig:
        raw = json.loads(text)
        return cls(
            **{
                **raw,
                "reproduction": AugmentationConfig(**raw["reproduction"]),
                # Files written before the nodes learned the detours (no "detour" entry) hold
                # the old avoidance features: generation uses today's defaults for both.
                "avoidance": (AugmentationConfig(**raw["avoidance"]) if "detour" in raw
                              else cls.__dataclass_fields__["avoidance"].default_factory()),
                "steering": SteeringConfig(**raw["steering"]),
                "detour": DetourConfig(**raw.get("detour", {})),
                "style": StyleConfig(**raw["style"]),
                # Files written before the rhythm existed have none.
                "rhythm": RhythmicConfig(**raw.get("rhythm", {})),
            }
        )


@dataclass(frozen=True)
class Demonstration:
    """One demonstration: ``t`` (T,) s, ``position`` (T, D) m, ``force`` (T,) N (positive =
    pressing)."""

    t: np.ndarray
    position: np.ndarray
    force: np.ndarray


@dataclass
class GeneratedTrajectory:
    """A generated reproduction: motion (T, D) and pressing force (T,) sharing phase and tau."""

    t: np.ndarray
    position: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray
    force: np.ndarray
    force_rate: np.ndarray
    phase: np.ndarray
    enhancement_nodes: int = 0
    min_obstacle_distance: float | None = None
    clearance_met: bool | None = None
    #: clearance (m) after 0, 1, 2, ... avoidance nodes (paper Fig. 4d)
    avoidance_history: list[RefinementStep] = field(default_factory=list)
    #: the path before the avoidance refinement, and the avoiding target the nodes learned
    unrefined_position: np.ndarray | None = None
    detour_target: np.ndarray | None = None
    #: where the unrefined path came closest (what the detour is for) and when (s)
    unrefined_worst: object = None
    unrefined_worst_t: float | None = None
    #: with a rhythm: the carrier (T, D) the loop was added to (``position`` is their sum)
    carrier: np.ndarray | None = None


def _as_demo(demo: object, index: int) -> Demonstration:
    if isinstance(demo, Demonstration):
        t, pos, force = demo.t, demo.position, demo.force
    elif isinstance(demo, dict):
        t, pos, force = demo["t"], demo["position"], demo["force"]
    else:
        try:
            t, pos, force = demo  # type: ignore[misc]
        except (TypeError, ValueError):
            raise ValueError(f"demonstration {index}: give (t, position, force) arrays") from None
    try:
        t = _validate_time(t, f"demonstration {index}: t")
    except ValueError as exc:
        raise ValueError(str(exc)) from None
    pos = np.asarray(pos, dtype=float)
    force = (
        np.asarray(force, dtype=float).reshape(-1)
        if np.ndim(force)
        else np.asarray(force, dtype=float)
    )
    if t.shape[0] < 3:
        raise ValueError(f"demonstration {index}: needs at least 3 samples")
    if pos.ndim != 2 or pos.shape[0] != t.shape[0]:
        raise ValueError(
            f"demonstration {index}: position must have shape ({t.shape[0]}, D), got {pos.shape}"
        )
    if force.shape != (t.shape[0],):
        raise ValueError(
            f"demonstration {index}: force must have shape ({t.shape[0]},), got {force.shape}"
        )
    if not (np.all(np.isfinite(pos)) and np.all(np.isfinite(force))):
        raise ValueError(f"demonstration {index}: position or force contains non-finite values")
    return Demonstration(t, pos, force)


class ForceMotionSkill:
    """A learned force-motion skill (see module docstring).  Build it with :meth:`learn` or
    :meth:`load`."""

    def __init__(self, config: SkillConfig, n_dims: int) -> None:
        self.config = config
        self.n_dims = int(n_dims)
        self.motion = DMP(
            self.n_dims,
            config.n_basis,
            config.alpha,
            config.beta,
            spatial_scaling=config.spatial_scaling,
            config=config.dmp_config(),
        )  # type: ignore[arg-type]
        self.force = ForceDMP(
            config.n_basis, config.force_alpha, config.force_beta, config=config.dmp_config()
        )
        self.reproduction: AugmentedForcing | None = None
        self.reproduction_history: list[RefinementStep] = []
        self.style_model: StyleModel | None = None
        self.n_demos = 0
        self._table: ForcingTable | None = None
        self._style_tables: np.ndarray | None = None
        #: the periodic loop around the carrier (``config.rhythm.enabled``)
        self.rhythm: RhythmicDMP | None = None

    # ------------------------------------------------------------------------------------------
    # learning
    # ------------------------------------------------------------------------------------------
    @classmethod
    def learn(cls, demos: Sequence[object], config: SkillConfig | None = None) -> ForceMotionSkill:
        """Learn from one or more demonstrations, each ``(t (T,), position (T, D), force
        (T,))``."""
        cfg = config or SkillConfig()
        if isinstance(demos, (Demonstration, dict)) or (
            isinstance(demos, tuple)
            and len(demos) == 3
            and np.ndim(demos[0]) == 1
            and np.ndim(demos[1]) == 2
        ):
            demos = [demos]  # a single demonstration
        items = [_as_demo(d, i) for i, d in enumerate(demos)]
        if not items:
            raise ValueError("learn needs at least one demonstration")
        n_dims = items[0].position.shape[1]
        for i, d in enumerate(items):
            if d.position.shape[1] != n_dims:
                raise ValueError(
                    f"demonstration {i}: position has {d.position.shape[1]} columns, expected "
                    f"{n_dims}"
                )
        skill = cls(cfg, n_dims)
        if cfg.rhythm.enabled:
            items = skill._learn_rhythm(items)
        if cfg.time_alignment == "progress":
            items = [
                Demonstration(*d)
                for d in align_by_progress([(d.t, d.position, d.force) for d in items])
            ]
        elif cfg.time_alignment != "none":
            raise ValueError(
                f"time_alignment: expected 'none' or 'progress', got {cfg.time_alignment!r}"
            )
        skill._learn(items)
        return skill

    def _learn_rhythm(self, demos: list[Demonstration]) -> list[Demonstration]:
        """Learn the loop from every demonstration's steady turns; return the carriers (with
        the demonstrations' forces) for the discrete learning."""
        rc = self.config.rhythm
        parts = []
        for i, d in enumerate(demos):
            try:
                parts.append(periodic_part(d.t, d.position, rc))
            except ValueError as exc:
                raise ValueError(f"demonstration {i}: {exc}") from None
        period = float(np.mean([p.period_s for p in parts]))
        phases = shared_phases(parts, [d.t for d in demos])
        self.rhythm = RhythmicDMP(self.n_dims, rc).fit_cycles(
            [ph[p.steady] for ph, p in zip(phases, parts)],
            [p.loop[p.steady] for p in parts],
            period,
        )
        return [Demonstration(d.t, p.carrier, d.force) for d, p in zip(demos, parts)]

    def _learn(self, demos: list[Demonstration]) -> None:
        cfg = self.config
        a, b, fa, fb = cfg.alpha, cfg.beta, cfg.force_alpha, cfg.force_beta
        per_demo = []
        for d in demos:
            tau = float(d.t[-1] - d.t[0])
            ft, yd = forcing_target(d.t, d.position, a, b)
            Ft, Fd = forcing_target(d.t, d.force[:, None], fa, fb)
            per_demo.append((normalized_time(d.t), np.hstack([ft, Ft]), tau, yd, Fd))
        n = self.n_dims
        if len(demos) == 1:
            x0, targets, _, _, _ = per_demo[0]
            xb, tb, wb = regression_bins(x0, targets, cfg.n_basis, cfg.samples_per_basis)
            all_targets = tb[None]
        else:
            n_bins = cfg.samples_per_basis * cfg.n_basis
            binned = [bin_average(xk, tk, n_bins) for xk, tk, _, _, _ in per_demo] \
                if all(d.t.shape[0] > n_bins for d in demos) else []
            if binned and all(b[0].shape[0] == n_bins for b in binned):
                # Long recordings: average each over the same bins (a quadrature of the normal
                # equations that also low-passes the targets' second derivatives; point
                # sampling would alias measurement noise of the force into the late weights).
                xb = np.mean([b[0] for b in binned], axis=0)
                wb = np.mean([b[2] for b in binned], axis=0)
                all_targets = np.stack([b[1] for b in binned])
            else:
                m = min(n_bins, min(d.t.shape[0] for d in demos))
                xb, wb = np.linspace(0.0, 1.0, m), None
                all_targets = np.stack(
                    [
                        np.column_stack([np.interp(xb, xk, tk[:, j]) for j in range(tk.shape[1])])
                        for xk, tk, _, _, _ in per_demo
                    ]
                )
            tb = all_targets.mean(axis=0)
        weights = fit_forcing_weights(self.motion.basis, xb, tb, wb, cfg.regularization)
        taus = np.array([p[2] for p in per_demo])
        y0s = np.stack([d.position[0] for d in demos])
        gs = np.stack([d.position[-1] for d in demos])
        v0s = np.stack([p[2] * p[3][0] for p in per_demo])
        extent = np.ptp(np.concatenate([d.position for d in demos]), axis=0)
        self.motion.set_parameters(
            weights[:, :n], y0s.mean(0), gs.mean(0), v0s.mean(0), taus.mean(), extent
        )
        f0 = np.mean([d.force[0] for d in demos])
        fg = np.mean([d.force[-1] for d in demos])
        fv0 = np.mean([p[2] * p[4][0, 0] for p in per_demo])
        self.force.dmp.set_parameters(
            weights[:, n:],
            [f0],
            [fg],
            [fv0],
            taus.mean(),
            [np.ptp(np.concatenate([d.force for d in demos]))],
        )
        self.force.reference_level = float(np.mean([contact_level(d.force) for d in demos]))
        self.n_demos = len(demos)
        # BLS refinement of the reproduction (Eq. 18-25) on the motion residual
        self.reproduction, self.reproduction_history = None, []
        if cfg.reproduction_nodes > 0:
            s = self.motion.canonical.phase(xb)
            residual = tb[:, :n] - s[:, None] * self.motion.basis.combine(xb, weights[:, :n])
            rcfg = AugmentationConfig(
                **{
                    **asdict(cfg.reproduction),
                    "seed": cfg.seed,
                    "max_nodes": cfg.reproduction_nodes,
                }
            )
            aug = AugmentedForcing(self.motion.canonical, n, rcfg).fit(xb, residual, wb)
            def rms(r: np.ndarray) -> float:
                return float(np.sqrt(np.average((r**2).sum(1), weights=wb)))

            # Every step is recorded (the curve over nodes); a step that lowers the residual by
            # less than reproduction_min_gain ends the refinement, and only the nodes before it
            # are kept (none, and no refinement, when the first fit already changes nothing).
            keep = 1.0 - cfg.reproduction_min_gain
            prev = rms(residual)
            history = [RefinementStep(0, prev)]
            kept = 0
            while aug.n_nodes <= cfg.reproduction_nodes:
                r = rms(residual - aug(xb))
                history.append(RefinementStep(aug.n_nodes, r))
                if r > keep * prev:
                    break
                kept, prev = aug.n_nodes, r
                if aug.n_nodes == cfg.reproduction_nodes:
                    break
                aug.add_nodes(min(rcfg.nodes_per_step, cfg.reproduction_nodes - aug.n_nodes))
            if kept and kept < aug.n_nodes:       # refit without the step that did nothing
                aug = AugmentedForcing(self.motion.canonical, n, rcfg).fit(xb, residual, wb)
                while aug.n_nodes < kept:
                    aug.add_nodes(min(rcfg.nodes_per_step, kept - aug.n_nodes))
            self.reproduction = aug if kept else None
            self.reproduction_history = history
        # style model over several demonstrations (Eq. 26-31)
        self.style_model = None
        if len(demos) >= 2:
            deltas = all_targets[:, :, :n] - tb[None, :, :n]
            extras = np.hstack([y0s - y0s.mean(0), gs - gs.mean(0), v0s - v0s.mean(0)])
            self.style_model = StyleModel(self.motion.basis, cfg.style).fit(xb, deltas, extras)
        self._build_tables()

    def _build_tables(self) -> None:
        n_knots = self.config.table_per_basis * (self.config.n_basis - 1) + 1
        knots = np.linspace(0.0, 1.0, n_knots)
        self._table = ForcingTable(n_knots, self._nominal_exact(knots), self._nominal_exact)
        # builds the force table now, not on the first generate()
        self.force.dmp.forcing(knots[:1])
        if self.style_model is not None:
            self._style_tables = self.style_model.components(knots)
        else:
            self._style_tables = None

    def _nominal_exact(self, x: np.ndarray) -> np.ndarray:
        f = self.motion.forcing_exact(x)
        if self.reproduction is not None:
            f = f + self.reproduction(x)
        return f

    # ------------------------------------------------------------------------------------------
    # generation
    # ------------------------------------------------------------------------------------------
    @property
    def duration(self) -> float:
        assert self.motion.duration is not None
        return self.motion.duration

    @property
    def styles(self) -> np.ndarray | None:
        """Style coefficients (K, r) of the demonstrations (None with a single demonstration)."""
        return None if self.style_model is None else self.style_model.styles

    @property
    def enhancement_nodes(self) -> int:
        return 0 if self.reproduction is None else self.reproduction.n_nodes

    def _forcing(self, x: np.ndarray, style: np.ndarray | None, k: np.ndarray) -> np.ndarray:
        assert self._table is not None
        f = self._table(x)
        if style is not None and self._style_tables is not None:
            for i, c in enumerate(style):
                if c != 0.0:
                    f += c * np.column_stack(
                        [
                            np.interp(x, self._table.x, self._style_tables[i, :, j])
                            for j in range(self.n_dims)
                        ]
                    )
        return f * k[None, :]

    def generate(
        self,
        t: np.ndarray | float | None = None,
        start: np.ndarray | None = None,
        goal: np.ndarray | None = None,
        force_goal: float | None = None,
        obstacles: Sequence[object] | None = None,
        d_min: float | None = None,
        style: np.ndarray | None = None,
        plane_normal: np.ndarray | None = None,
        dt: float = DEFAULT_DT,
        clearance_model=None,
        rhythm_amplitude: np.ndarray | float = 1.0,
        rhythm_frequency_scale: np.ndarray | float = 1.0,
    ) -> GeneratedTrajectory:
        """Generate motion and force over ``t`` (array) or a duration (float, sampled at ``dt``).

        ``start``/``goal`` default to the (style's) demonstrated ones; a start alone translates the
        whole drawing.  ``force_goal`` scales the pressing profile to that hold force.
        ``obstacles`` (spheres: the envelopes of the obstacles) trigger the avoidance refinement,
        measured by ``clearance_model`` (a :class:`~fmil_drake.learning.detour.ClearanceModel`;
        default: the tip as a point); ``plane_normal`` keeps the avoidance in the
        plane through the start with that normal.  ``style`` (r,) picks a style coefficient vector.
        With a rhythm, ``rhythm_amplitude`` and ``rhythm_frequency_scale`` (scalars, or one value
        per sample of ``t``: changes while it runs) scale the learned loop's size and frequency.
        """
        if t is None:
            t = self.duration
        if np.ndim(t) == 0:
            duration = float(t)  # type: ignore[arg-type]
            if not duration > 0.0:
                raise ValueError(f"duration must be positive, got {duration}")
            t = np.linspace(0.0, duration, int(round(duration / dt)) + 1)
        t = _validate_time(np.asarray(t, dtype=float))
        tau = float(t[-1] - t[0])
        x = normalized_time(t)
        m = self.motion
        assert m.y0 is not None and m.goal is not None and m.phase_velocity0 is not None
        y0_s, g_s, v0_s = m.y0, m.goal, m.phase_velocity0
        if style is not None:
            if self.style_model is None:
                raise ValueError("this skill was learned from one demonstration and has no styles")
            ex = self.style_model.extras_for(style)
            n = self.n_dims
            y0_s, g_s, v0_s = y0_s + ex[:n], g_s + ex[n : 2 * n], v0_s + ex[2 * n :]
            style = self.style_model.check_style(style)
        y_start = y0_s if start is None else self._vec(start, "start")
        if goal is None:
            y_goal = g_s if start is None else y_start + (g_s - y0_s)
        else:
            y_goal = self._vec(goal, "goal")
        k = m.scaling(y_start, y_goal, y0_s, g_s)
        yd0 = k * v0_s / tau
        f = self._forcing(x, style, k)
        fd = self.force.dmp
        kf = self.force.scale_for(force_goal)
        if (fd.alpha, fd.beta) == (m.alpha, m.beta):
            # same linear system: one filter pass for motion and force (shared phase and tau, Eq.
            # 14)
            n = self.n_dims
            both = linear_rollout(
                t,
                np.hstack([f, kf * fd.forcing(x)]),
                np.concatenate([y_start, kf * fd.y0]),
                np.concatenate([yd0, kf * fd.phase_velocity0 / tau]),
                np.concatenate([y_goal, kf * fd.goal]),
                tau,
                m.alpha,
                m.beta,
            )
            pos, vel, acc = (a[:, :n] for a in both)
            force, force_rate = both[0][:, n], both[1][:, n]
        else:
            pos, vel, acc = linear_rollout(t, f, y_start, yd0, y_goal, tau, m.alpha, m.beta)
            force, force_rate, _ = self.force.rollout(t, force_goal=force_goal)
        out = GeneratedTrajectory(
            t, pos, vel, acc, force, force_rate, m.canonical.phase(x), self.enhancement_nodes
        )
        amplitude, omega = self._rhythm_modulation(t, rhythm_amplitude, rhythm_frequency_scale)
        spheres = as_spheres(obstacles)
        if spheres:
            if self.rhythm is not None and d_min is not None:
                # The loop swings the tool this far around the carrier being refined.
                d_min = d_min + float(np.max(amplitude)) * self.rhythm.loop_radius
            self._avoid(
                out,
                spheres,
                d_min,
                plane_normal,
                x,
                f,
                y_start,
                yd0,
                y_goal,
                tau,
                style,
                k,
                clearance_model,
            )
        if self.rhythm is not None:
            self._add_loop(out, amplitude, omega)
        return out

    def _rhythm_modulation(self, t: np.ndarray, amplitude, frequency_scale
                           ) -> tuple[np.ndarray, np.ndarray]:
        """Per-sample loop amplitude and frequency (rad/s), faded in and out."""
        T = t.shape[0]

        def per_sample(v, name):
            a = np.broadcast_to(np.asarray(v, dtype=float), (T,))
            if not (np.all(np.isfinite(a)) and np.all(a >= 0.0)):
                raise ValueError(f"{name} must be finite and non-negative")
            return a
        amp = per_sample(amplitude, "rhythm_amplitude")
        scale = per_sample(frequency_scale, "rhythm_frequency_scale")
        if self.rhythm is None:
            if np.any(amp != 1.0) or np.any(scale != 1.0):
                raise ValueError("rhythm_amplitude and rhythm_frequency_scale need a skill "
                                 "learned with a rhythm (config.rhythm.enabled)")
            return amp, scale
        fade = fade_envelope(t, self.config.rhythm.fade_periods * 2.0 * np.pi / self.rhythm.omega)
        return amp * fade, scale * self.rhythm.omega

    def _add_loop(
        self, out: GeneratedTrajectory, amplitude: np.ndarray, omega: np.ndarray
    ) -> None:
        """The loop around ``out``'s carrier, from rest at its centre (amplitude faded in)."""
        assert self.rhythm is not None
        r = self.rhythm
        centre = np.broadcast_to(r.centre, out.position.shape)
        p, v, a = r.rollout_full(out.t, omega, amplitude, centre, r.rest_state())
        out.carrier = out.position.copy()
        out.position = out.position + (p - r.centre)
        out.velocity = out.velocity + v
        out.acceleration = out.acceleration + a
        if out.unrefined_position is not None:
            out.unrefined_position = out.unrefined_position + (p - r.centre)

    def _vec(self, v: object, name: str) -> np.ndarray:
        arr = np.asarray(v, dtype=float).reshape(-1)
        if arr.shape != (self.n_dims,) or not np.all(np.isfinite(arr)):
            raise ValueError(f"{name} must be {self.n_dims} finite numbers, got {v!r}")
        return arr

    def _avoid(self, out, spheres, d_min, plane_normal, x, f, y0, yd0, goal, tau, style, k,
               clearance_model=None) -> None:
        """Refine ``out`` clear of the obstacles with BLS enhancement nodes (module docstring)."""
        cfg = self.config
        if self.n_dims != 3:
            raise ValueError("obstacle avoidance needs a 3-D skill")
        clearance = cfg.d_min if d_min is None else float(d_min)
        if not clearance >= 0.0:
            raise ValueError(f"d_min must be >= 0, got {d_min}")
        normal = None
        if plane_normal is not None:
            normal = self._vec(plane_normal, "plane_normal")
            norm = float(np.linalg.norm(normal))
            if norm < 1e-12:
                raise ValueError("plane_normal must be non-zero")
            normal = normal / norm
        model = clearance_model if clearance_model is not None else PointClearance(spheres)
        m, dcfg = self.motion, cfg.detour
        idx = np.unique(
            np.append(np.arange(0, len(out.t), max(1, dcfg.check_stride)), len(out.t) - 1)
        )
        base = out.position.copy()

        def rollout(comp):
            return linear_rollout(
                out.t, f if comp is None else f + comp(x), y0, yd0, goal, tau, m.alpha, m.beta
            )

        # The unrefined path's clearance, once (a model may keep its work for the moves).
        d_base = model.clearance(base[idx])[0]
        unrefined_worst = model.worst(base[idx])
        for name, row in (("start", 0), ("goal", -1)):   # fixed ends: no detour can move them
            d_end = float(d_base[row])
            if d_end < clearance - 1e-6:
                w = model.worst(base[idx][[row]])
                err = ObstacleAvoidanceError(
                    f"at the {name} {np.round(base[idx][row], 4).tolist()} the {w.body} is only "
                    f"{d_end:.4f} m from obstacles[{w.obstacle}] (required {clearance} m): the "
                    f"path "
                    f"starts and ends there, no refinement can clear it"
                )
                err.distance, err.body, err.obstacle = d_end, w.body, w.obstacle  # type: ignore[attr-defined]
                err.t, err.end = float(out.t[idx][row]), name  # type: ignore[attr-defined]
                raise err

        def response(F: np.ndarray) -> np.ndarray:   # forcing columns -> motion from rest, at idx
            # At rest until the forcing starts (the columns are local): rolled out from the
            # sample before (the first-order hold reaches into the step before a sample).
            nz = np.flatnonzero(np.any(F != 0.0, axis=1))
            first = max(0, min(int(nz[0]) - 1 if nz.size else len(out.t), len(out.t) - 3))
            y = np.zeros((len(out.t), F.shape[1]))
            y[first:] = linear_rollout(out.t[first:], F[first:], np.zeros(F.shape[1]),
                                       np.zeros(F.shape[1]), np.zeros(F.shape[1]), tau,
                                       m.alpha, m.beta)[0]
            return y[idx]

        fast_min = getattr(model, "min_clearance", None)

        def clearance_of(rows: np.ndarray) -> float:
            """The clearance of a candidate path: measured where it differs from the
            unrefined one by more than 1 um (the nodes are local), the unrefined clearance
            elsewhere (a clearance moves by at most what the path moves)."""
            changed = np.flatnonzero(np.abs(rows - base[idx]).max(axis=1) > 1e-6)
            if not changed.size:
                return float(d_base.min())
            if fast_min is not None:    # the model skips samples that cannot be the closest
                rest = np.ones(len(d_base), bool)
                rest[changed] = False
                return float(fast_min(rows[changed], warm_rows=changed,
                                      above=float(d_base[rest].min(initial=np.inf))))
            d = d_base.copy()
            d[changed] = model.clearance(rows[changed], warm_rows=changed)[0]
            return float(d.min())

        acfg = AugmentationConfig(**{**asdict(cfg.avoidance), "seed": cfg.seed})
        if acfg.max_nodes < 1:      # the nodes switched off: the unrefined path, no target
            dcfg = replace(dcfg, target="detour", max_iterations=0)
        for attempt in range(max(1, dcfg.margin_doublings + 1)):
            # A target farther out when the nodes' fit of the last one fell short of it.
            tcfg = replace(dcfg, target_margin_m=dcfg.target_margin_m * 2.0 ** attempt)
            if dcfg.target == "detour":
                new = detour_target(base[idx], model, clearance, normal, tcfg)
                moved = np.linalg.norm(new - base[idx], axis=1) > dcfg.window_threshold_m
                windows = detour_windows(x[idx], moved, dcfg.window_padding)
            else:  # the steering-angle coupling of obstacles.py (the tip's alone), as the target
                st = avoidance_target(lambda xx: self._forcing(xx, style, k), y0, yd0, goal, tau,
                                      m.alpha, m.beta, spheres, clearance,
                                      replace(cfg.steering, margin_m=tcfg.target_margin_m), normal)
                new = np.column_stack([np.interp(x[idx], st.x, st.y[:, j]) for j in range(3)])
                windows = detour_windows(st.x, np.linalg.norm(st.coupling, axis=1) > 1e-9,
                                         dcfg.window_padding)
            out.detour_target = new
            result = refine_with_nodes(m.canonical, x, response, base[idx], new, windows,
                                       clearance_of, clearance, acfg, tcfg, normal)
            if result.met or acfg.max_nodes < 1:
                break
        if result.compensation is not None:
            out.position, out.velocity, out.acceleration = rollout(result.compensation)
        out.unrefined_position = base
        out.unrefined_worst = unrefined_worst
        out.unrefined_worst_t = float(out.t[idx][out.unrefined_worst.index])
        dist = next(s.metric for s in result.history if s.nodes == result.nodes)
        out.min_obstacle_distance = float(dist)  # type: ignore[arg-type]
        out.clearance_met = result.met
        out.avoidance_history = result.history
        out.enhancement_nodes = int(result.nodes)  # type: ignore[call-overload]
        if not result.met and cfg.require_clearance:
            w = model.worst(out.position[idx])
            err = ObstacleAvoidanceError(
                f"{result.history[-1].nodes} enhancement nodes kept the {w.body} only "
                f"{w.distance:.4f} m from obstacles[{w.obstacle}] at t = "
                f"{out.t[idx][w.index]:.2f} s; "
                f"required {clearance} m"
            )
            err.distance = float(w.distance)  # type: ignore[attr-defined]
            err.body, err.obstacle = w.body, w.obstacle  # type: ignore[attr-defined]
            err.t = float(out.t[idx][w.index])  # type: ignore[attr-defined]
            raise err

    # ------------------------------------------------------------------------------------------
    # persistence
    # ------------------------------------------------------------------------------------------
    def _arrays(self) -> dict[str, np.ndarray]:
        m, fd = self.motion, self.force.dmp
        arrays: dict[str, np.ndarray] = {
            "format": np.array(SKILL_FILE_FORMAT),
            "version": np.array(SKILL_FILE_VERSION),
            "config_json": np.array(self.config.to_json()),
            "n_dims": np.array(self.n_dims),
            "n_demos": np.array(self.n_demos),
            "motion_weights": m.weights,
            "motion_y0": m.y0,
            "motion_goal": m.goal,
            "motion_v0": m.phase_velocity0,
            "motion_extent": m.extent,
            "duration": np.array(m.duration),
            "force_weights": fd.weights,
            "force_y0": fd.y0,
            "force_goal": fd.goal,
            "force_v0": fd.phase_velocity0,
            "force_extent": fd.extent,
            "force_reference": np.array(self.force.reference_level),
            "reproduction_history": np.array(
                [[s.nodes, s.metric] for s in self.reproduction_history]
            ).reshape(-1, 2),
        }
        if self.reproduction is not None:
            arrays.update({f"repro_{k}": v for k, v in self.reproduction.state().items()})
        if self.style_model is not None:
            sm = self.style_model
            arrays.update(
                style_weights=sm.component_weights,
                style_styles=sm.styles,
                style_extras=sm.extras_map,
            )
        if self.rhythm is not None:
            arrays.update({f"rhythm_{k}": v for k, v in self.rhythm.state_arrays().items()})
        return arrays

    def save(self, path: str | os.PathLike[str]) -> Path:
        """Write the skill to ``path`` (a versioned .npz) atomically: temp file +
        ``os.replace``."""
        path = Path(path)
        arrays = self._arrays()
        fd, tmp = tempfile.mkstemp(
            prefix=f".{path.name}.", suffix=".tmp", dir=path.parent if str(path.parent) else "."
        )
        try:
            _ordinary_permissions(fd)
            with os.fdopen(fd, "wb") as fh:
                np.savez(fh, **arrays)
                fh.flush()
                os.fsync(fh.fileno())
            os.replace(tmp, path)
        except BaseException:
            try:
                os.unlink(tmp)
            except FileNotFoundError:
                pass
            raise
        return path

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> ForceMotionSkill:
        """Read a skill file; :class:`SkillFileError` names the file and the problem."""
        path = Path(path)
        try:
            with np.load(path, allow_pickle=False) as npz:
                data = {k: npz[k] for k in npz.files}
        except FileNotFoundError:
            raise SkillFileError(f"{path}: no such skill file") from None
        except (zipfile.BadZipFile, OSError, ValueError, EOFError, KeyError) as exc:
            raise SkillFileError(
                f"{path}: not a readable skill file ({type(exc).__name__}: {exc})"
            ) from None
        try:
            return cls._from_arrays(data)
        except SkillFileError as exc:
            raise SkillFileError(f"{path}: {exc}") from None
        except (KeyError, ValueError, TypeError, json.JSONDecodeError) as exc:
            raise SkillFileError(
                f"{path}: inconsistent skill file ({type(exc).__name__}: {exc})"
            ) from None

    @classmethod
    def _from_arrays(cls, data: dict[str, np.ndarray]) -> ForceMotionSkill:
        fmt = str(data.get("format", ""))
        if fmt != SKILL_FILE_FORMAT:
            raise SkillFileError(
                f"not a skill file (format {fmt!r}, expected {SKILL_FILE_FORMAT!r})"
            )
        for key in ("version", "config_json", "n_dims"):
            if key not in data:
                raise SkillFileError(f"missing field {key!r}")
        version = int(data["version"])
        if version != SKILL_FILE_VERSION:
            raise SkillFileError(
                f"skill file version {version} is not supported (this build reads version "
                f"{SKILL_FILE_VERSION})"
            )
        config = SkillConfig.from_json(str(data["config_json"]))
        n = int(data["n_dims"])
        nb = config.n_basis

        def get(key: str, shape: tuple[int, ...]) -> np.ndarray:
            if key not in data:
                raise SkillFileError(f"missing field {key!r}")
            arr = np.asarray(data[key], dtype=float)
            if arr.shape != shape:
                raise SkillFileError(f"field {key!r} has shape {arr.shape}, expected {shape}")
            if not np.all(np.isfinite(arr)):
                raise SkillFileError(f"field {key!r} contains non-finite values")
            return arr

        skill = cls(config, n)
        skill.motion.set_parameters(
            get("motion_weights", (nb, n)),
            get("motion_y0", (n,)),
            get("motion_goal", (n,)),
            get("motion_v0", (n,)),
            float(get("duration", ())),
            get("motion_extent", (n,)),
        )
        if not skill.motion.duration > 0.0:  # type: ignore[operator]
            raise SkillFileError("field 'duration' must be positive")
        skill.force.dmp.set_parameters(
            get("force_weights", (nb, 1)),
            get("force_y0", (1,)),
            get("force_goal", (1,)),
            get("force_v0", (1,)),
            skill.motion.duration,
            get("force_extent", (1,)),
        )
        skill.force.reference_level = float(get("force_reference", ()))
        skill.n_demos = int(data.get("n_demos", 1))
        hist = np.asarray(data.get("reproduction_history", np.zeros((0, 2))), dtype=float).reshape(
            -1, 2
        )
        skill.reproduction_history = [RefinementStep(int(a), float(b)) for a, b in hist]
        repro = {
            k[len("repro_") :]: np.asarray(v, dtype=float)
            for k, v in data.items()
            if k.startswith("repro_")
        }
        if repro:
            rcfg = AugmentationConfig(
                **{
                    **asdict(config.reproduction),
                    "seed": config.seed,
                    "max_nodes": config.reproduction_nodes,
                }
            )
            nz = rcfg.n_features
            nodes = repro.get("bls_enhancement_bias", np.zeros(0)).shape[0]
            expected = {
                "bls_z_center": (nz,),
                "bls_z_scale": (nz,),
                "bls_enhancement_weights": (nz, nodes),
                "bls_enhancement_bias": (nodes,),
                "bls_weights": (nz + nodes, n),
            }
            for key, shape in expected.items():
                get("repro_" + key, shape)
            skill.reproduction = AugmentedForcing.from_state(
                repro, skill.motion.canonical, n, rcfg
            )
        if "style_weights" in data:
            w = np.asarray(data["style_weights"], dtype=float)
            if w.ndim != 3 or w.shape[1:] != (nb, n):
                raise SkillFileError(
                    f"field 'style_weights' has shape {w.shape}, expected (r, {nb}, {n})"
                )
            r = w.shape[0]
            sm = StyleModel(skill.motion.basis, config.style)
            sm.component_weights = get("style_weights", (r, nb, n))
            sm.styles = get("style_styles", (skill.n_demos, r))
            sm.extras_map = get("style_extras", (r, 3 * n))
            skill.style_model = sm
        if config.rhythm.enabled:
            rb = config.rhythm.n_basis
            rhythm = {
                "weights": get("rhythm_weights", (rb, n)),
                "omega": get("rhythm_omega", ()),
                "centre": get("rhythm_centre", (n,)),
                "start_phase": get("rhythm_start_phase", ()),
                "start_y": get("rhythm_start_y", (n,)),
                "start_z": get("rhythm_start_z", (n,)),
            }
            if not float(rhythm["omega"]) > 0.0:
                raise SkillFileError("field 'rhythm_omega' must be positive")
            skill.rhythm = RhythmicDMP.from_state_arrays(rhythm, config.rhythm)
        skill._build_tables()
        return skill


def _ordinary_permissions(fd: int) -> None:
    """mkstemp creates 0600 files; give the written file the permissions of an ordinary one
    (0666 less the umask)."""
    umask = os.umask(0)
    os.umask(umask)
    os.fchmod(fd, 0o666 & ~umask)
