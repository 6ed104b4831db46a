"""ForceMotionSkill: learn motion and force from demonstrations, and generate them.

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
enhancement nodes alone (:func:`~fmil_drake.learning.detour.avoid_obstacles`): a local detour
target, its forcing compensation (Eq. 25), nodes added one at a time until the path keeps
``d_min`` (the whole arm's clearance with a clearance model from
:mod:`fmil_drake.world.arm_clearance`; the tip's otherwise); the history after 0, 1, 2, ...
nodes is returned (paper Fig. 4d).

Saving and loading: :mod:`._file`.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import asdict
from pathlib import Path

import numpy as np

from ..alignment import align_by_progress
from ..augmented import AugmentationConfig, AugmentedForcing, RefinementStep
from ..detour import PointClearance, Rollout, avoid_obstacles
from ..dmp import (
    DMP,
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
from ..obstacles import as_spheres
from ..phase import normalized_time
from ..rhythmic import RhythmicDMP, fade_envelope, periodic_part, shared_phases
from ..style import StyleModel
from ._config import DEFAULT_DT, SkillConfig, check_skill_config
from ._demonstration import ForceMotionDemonstration, as_demonstration
from ._file import read_skill_file, write_skill_file
from ._trajectory import GeneratedTrajectory

__all__ = ["ForceMotionSkill"]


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
        check_skill_config(cfg)
        if isinstance(demos, (ForceMotionDemonstration, dict)) or (
            isinstance(demos, tuple)
            and len(demos) == 3
            and np.ndim(demos[0]) == 1
            and np.ndim(demos[1]) == 2
        ):
            demos = [demos]  # a single demonstration
        items = [as_demonstration(d, i) for i, d in enumerate(demos)]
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
                ForceMotionDemonstration(*d)
                for d in align_by_progress([(d.t, d.position, d.force) for d in items])
            ]
        elif cfg.time_alignment != "none":
            raise ValueError(
                f"time_alignment: expected 'none' or 'progress', got {cfg.time_alignment!r}"
            )
        skill._learn(items)
        return skill

    def _learn_rhythm(
        self, demos: list[ForceMotionDemonstration]
    ) -> list[ForceMotionDemonstration]:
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
        return [ForceMotionDemonstration(d.t, p.carrier, d.force) for d, p in zip(demos, parts)]

    def _learn(self, demos: list[ForceMotionDemonstration]) -> None:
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
            binned = (
                [bin_average(xk, tk, n_bins) for xk, tk, _, _, _ in per_demo]
                if all(d.t.shape[0] > n_bins for d in demos)
                else []
            )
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
            if kept and kept < aug.n_nodes:  # refit without the step that did nothing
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

    def _rhythm_modulation(
        self, t: np.ndarray, amplitude, frequency_scale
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
                raise ValueError(
                    "rhythm_amplitude and rhythm_frequency_scale need a skill "
                    "learned with a rhythm (config.rhythm.enabled)"
                )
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

    def _avoid(
        self,
        out: GeneratedTrajectory,
        spheres,
        d_min,
        plane_normal,
        x,
        f,
        y0,
        yd0,
        goal,
        tau,
        style,
        k,
        clearance_model=None,
    ) -> None:
        """Refine ``out`` clear of the obstacles with BLS enhancement nodes
        (:func:`~fmil_drake.learning.detour.avoid_obstacles`)."""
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
        m = self.motion
        rollout = Rollout(
            out.t,
            x,
            f,
            y0,
            yd0,
            goal,
            tau,
            m.alpha,
            m.beta,
            m.canonical,
            lambda xx: self._forcing(xx, style, k),
        )
        base = out.position.copy()
        nodes = AugmentationConfig(**{**asdict(cfg.avoidance), "seed": cfg.seed})
        det = avoid_obstacles(
            rollout,
            base,
            model,
            clearance,
            spheres,
            normal,
            cfg.detour,
            nodes,
            cfg.steering,
            cfg.require_clearance,
        )
        if det.motion is not None:
            out.position, out.velocity, out.acceleration = det.motion
        out.detour_target = det.target
        out.unrefined_position = base
        out.unrefined_worst = det.unrefined_worst
        out.unrefined_worst_t = det.unrefined_worst_t
        out.min_obstacle_distance = det.clearance
        out.clearance_met = det.met
        out.avoidance_history = det.history
        out.enhancement_nodes = det.nodes

    # ------------------------------------------------------------------------------------------
    # the skill file (:mod:`._file`)
    # ------------------------------------------------------------------------------------------
    def save(self, path: str | os.PathLike[str]) -> Path:
        """Write the skill to ``path`` (a versioned .npz) atomically: temp file +
        ``os.replace``."""
        return write_skill_file(self, path)

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> ForceMotionSkill:
        """Read a skill file; :class:`SkillFileError` names the file and the problem."""
        return read_skill_file(path, cls)
