"""The rigorous batch rectifier: configuration, state layout, right-hand sides, startup state."""

from .config import Charge, Column, Operation, TrayGeometry
from .startup import initial_state

__all__ = ["Charge", "Column", "Operation", "TrayGeometry", "initial_state"]
