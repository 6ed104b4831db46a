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

__all__ = ["SkillConfig", "DEFAULT_DT"]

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
