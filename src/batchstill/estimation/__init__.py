"""Estimators: the interface, the general Farza adaptive observer and the paper's ASE."""

from .ase import AdaptiveStateEstimator, ASETuning
from .base import Estimator
from .cascade import CascadeObserver
from .farza import FarzaObserver, affine_flow, lyapunov_S

__all__ = ["AdaptiveStateEstimator", "ASETuning", "CascadeObserver", "Estimator", "FarzaObserver", "affine_flow", "lyapunov_S"]
