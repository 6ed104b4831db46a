"""The skill's configuration: learning and generation settings, paper values as defaults."""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field

from ..augmented import AugmentationConfig
from ..detour import DetourConfig
from ..dmp import DMPConfig
from ..obstacles import SteeringConfig
from ..rhythmic import RhythmicConfig
from ..style import StyleConfig

__all__ = ["SkillConfig", "DEFAULT_DT", "check_skill_config"]

#: default sample period of ``generate(duration)`` (s).
DEFAULT_DT: float = 1e-3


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
                "avoidance": (
                    AugmentationConfig(**raw["avoidance"])
                    if "detour" in raw
                    else cls.__dataclass_fields__["avoidance"].default_factory()
                ),
                "steering": SteeringConfig(**raw["steering"]),
                "detour": DetourConfig(**raw.get("detour", {})),
                "style": StyleConfig(**raw["style"]),
                # Files written before the rhythm existed have none.
                "rhythm": RhythmicConfig(**raw.get("rhythm", {})),
            }
        )


#: The largest sizes accepted: beyond them a fit's matrices or a generation's tables take
#: minutes and gigabytes for no gain (defaults: 200 basis functions, 50 and 32 samples per
#: basis, 20 features, at most 60 nodes).
MAX_BASIS = 5000
MAX_SAMPLES_PER_BASIS = 1000
MAX_NODES = 1000


def _rule(name: str, ok: bool, rule: str, value) -> None:
    if not ok:
        raise ValueError(f"{name}: {rule}, got {value!r}")


def _check_augmentation(prefix: str, c: AugmentationConfig) -> None:
    _rule(
        f"{prefix}.n_features",
        1 <= c.n_features <= MAX_NODES,
        f"expected 1 to {MAX_NODES}",
        c.n_features,
    )
    _rule(f"{prefix}.feature_width", c.feature_width > 0, "must be positive", c.feature_width)
    for name in ("initial_nodes", "max_nodes"):
        value = getattr(c, name)
        _rule(f"{prefix}.{name}", 0 <= value <= MAX_NODES, f"expected 0 to {MAX_NODES}", value)
    # (max_nodes 0 switches the refinement off, whatever initial_nodes)
    _rule(
        f"{prefix}.nodes_per_step", c.nodes_per_step >= 1, "expected at least 1", c.nodes_per_step
    )
    _rule(f"{prefix}.regularization", c.regularization >= 0, "must be >= 0", c.regularization)
    _rule(
        f"{prefix}.enhancement_scale",
        c.enhancement_scale > 0,
        "must be positive",
        c.enhancement_scale,
    )


def check_skill_config(c: SkillConfig) -> None:
    """Refuse settings the learning cannot use, before any demonstration is recorded: raises
    ValueError naming the field (relative to the skill section, e.g. ``alpha``) and its rule,
    the same rules the DMPs, the phase's basis and the BLS apply when they are built."""
    _rule("n_basis", 2 <= c.n_basis <= MAX_BASIS, f"expected 2 to {MAX_BASIS}", c.n_basis)
    for name in ("alpha", "beta", "force_alpha", "force_beta", "basis_width"):
        _rule(name, getattr(c, name) > 0, "must be positive", getattr(c, name))
    _rule("s_end", 0 < c.s_end < 1, "expected between 0 and 1", c.s_end)
    _rule("regularization", c.regularization >= 0, "must be >= 0", c.regularization)
    for name in ("samples_per_basis", "table_per_basis"):
        value, top = getattr(c, name), MAX_SAMPLES_PER_BASIS
        _rule(name, 1 <= value <= top, f"expected 1 to {top}", value)
    _rule(
        "reproduction_nodes",
        0 <= c.reproduction_nodes <= MAX_NODES,
        f"expected 0 to {MAX_NODES}",
        c.reproduction_nodes,
    )
    _rule(
        "reproduction_min_gain",
        c.reproduction_min_gain >= 0,
        "must be >= 0",
        c.reproduction_min_gain,
    )
    _check_augmentation("reproduction", c.reproduction)
    _check_augmentation("avoidance", c.avoidance)
    _rule("style.energy", 0 < c.style.energy <= 1, "expected in (0, 1]", c.style.energy)
    if c.style.max_components is not None:
        _rule(
            "style.max_components",
            c.style.max_components >= 1,
            "expected at least 1",
            c.style.max_components,
        )
    _rule(
        "style.regularization", c.style.regularization >= 0, "must be >= 0", c.style.regularization
    )
    r = c.rhythm
    if r.enabled:
        for name in ("n_basis", "phase_bins"):
            value = getattr(r, name)
            _rule(f"rhythm.{name}", value >= 4, "expected at least 4", value)
        if not 0 < r.min_period_s < r.max_period_s:
            raise ValueError(
                "rhythm.min_period_s, max_period_s: expected 0 < min < max, got "
                f"{r.min_period_s!r}, {r.max_period_s!r}"
            )
        _rule("rhythm.fade_periods", r.fade_periods >= 0, "must be >= 0", r.fade_periods)
        for name in ("width", "alpha", "beta"):
            value = getattr(r, name)
            _rule(f"rhythm.{name}", value > 0, "must be positive", value)
