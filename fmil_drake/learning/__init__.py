"""Learning core of fmil-drake (paper Sec. 2.2 and 3.1): numpy and scipy only, never pydrake.

- :mod:`.phase`: canonical system (Eq. 12) and the normalized Gaussian basis (Eq. 13)
- :mod:`.dmp`: motion DMP and force DMP sharing phase and tau (Eq. 11-15)
- :mod:`.bls`: Broad Learning System with incremental enhancement nodes (Eq. 16-17)
- :mod:`.augmented`: BLS-augmented forcing term, refined node by node (Eq. 18-25)
- :mod:`.detour`: obstacle avoidance learned by enhancement nodes (target, local features,
  node-by-node refinement; paper Fig. 4)
- :mod:`.obstacles`: spheres, distances and the steering-angle coupling (an alternative target)
- :mod:`.style`: SVD style model over several demonstrations (Eq. 26-31)
- :mod:`.rhythmic`: rhythmic (periodic) DMPs and the split of a demonstration into a carrier
  and a loop (beyond the paper: wiping in circles)
- :mod:`.alignment`: demonstrations re-timed onto their mean progress before averaging
- :mod:`.skill`: :class:`ForceMotionSkill` (learn, generate, save, load; a package, one
  concept per private module)
- :mod:`.rbf_network`: the Gaussian RBF network of the adaptive controller (Eq. 38-39)
"""

from __future__ import annotations

from .augmented import AugmentationConfig, AugmentedForcing, RefinementStep, refine_until
from .bls import BLSConfig, BroadLearningSystem
from .detour import DetourConfig, PointClearance
from .dmp import DMP, DMPConfig, ForceDMP, linear_rollout
from .obstacles import (
    ObstacleAvoidanceError,
    Sphere,
    SteeringConfig,
    avoidance_target,
    min_surface_distance,
    surface_distances,
)
from .phase import CanonicalSystem, GaussianBasis
from .rbf_network import RBFNetwork
from .rhythmic import RhythmicConfig, RhythmicDMP, RhythmicState
from .skill import (
    SKILL_FILE_FORMAT,
    SKILL_FILE_VERSION,
    ForceMotionDemonstration,
    ForceMotionSkill,
    GeneratedTrajectory,
    SkillConfig,
    SkillFileError,
)
from .style import StyleConfig, StyleModel

__all__ = [
    "AugmentationConfig",
    "AugmentedForcing",
    "BLSConfig",
    "BroadLearningSystem",
    "CanonicalSystem",
    "DMP",
    "DMPConfig",
    "DetourConfig",
    "ForceDMP",
    "ForceMotionDemonstration",
    "ForceMotionSkill",
    "GaussianBasis",
    "GeneratedTrajectory",
    "ObstacleAvoidanceError",
    "PointClearance",
    "RBFNetwork",
    "RefinementStep",
    "RhythmicConfig",
    "RhythmicDMP",
    "RhythmicState",
    "SKILL_FILE_FORMAT",
    "SKILL_FILE_VERSION",
    "SkillConfig",
    "SkillFileError",
    "Sphere",
    "SteeringConfig",
    "StyleConfig",
    "StyleModel",
    "avoidance_target",
    "linear_rollout",
    "min_surface_distance",
    "refine_until",
    "surface_distances",
]
