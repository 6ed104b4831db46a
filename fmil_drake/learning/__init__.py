"""Learning core of fmil-drake (paper Sec. 2.2 and 3.1): numpy and scipy only, never pydrake.

- :mod:`.phase`: canonical system (Eq. 12) and the normalized Gaussian basis (Eq. 13)
- :mod:`.dmp`: motion DMP and force DMP sharing phase and tau (Eq. 11-15)
"""
from __future__ import annotations

from .dmp import DMP, DMPConfig, ForceDMP, linear_rollout
from .phase import CanonicalSystem, GaussianBasis

__all__ = ["DMP", "DMPConfig", "ForceDMP", "linear_rollout", "CanonicalSystem", "GaussianBasis"]
