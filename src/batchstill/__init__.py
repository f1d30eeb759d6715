"""batchstill: simulation, estimation and control of binary batch distillation columns."""

__version__ = "0.1.0"
