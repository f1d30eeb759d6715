"""Controllers: the interface, the paper's GMC, PI and the drum level PI."""

from .base import ConditionalIntegrator, Controller, OutputLimits
from .cascade import CascadeGMC, CascadeTuning
from .gmc import GMCController
from .pi import PIController, level_controller

__all__ = ["CascadeGMC", "CascadeTuning", "ConditionalIntegrator", "Controller", "GMCController", "OutputLimits", "PIController", "level_controller"]
