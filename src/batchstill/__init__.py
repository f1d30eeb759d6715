"""batchstill: simulation, estimation and control of binary batch distillation columns."""

__version__ = "0.1.0"


def __getattr__(name):  # the public API without importing the whole package at ``import batchstill``
    if name == "Simulator":
        from .simulation.simulator import Simulator

        return Simulator
    if name == "Measurement":
        from .signals import Measurement

        return Measurement
    raise AttributeError(f"module 'batchstill' has no attribute {name!r}")


__all__ = ["Simulator", "Measurement", "__version__"]
