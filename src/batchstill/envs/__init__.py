"""Gymnasium environments (the optional extra ``batchstill[gym]``).

Importing this module registers ``batchstill/BatchDistillation-v0``::

    import gymnasium as gym
    import batchstill.envs  # noqa: F401  (registers the environment)
    env = gym.make("batchstill/BatchDistillation-v0", scenario="fig8")

or, without the import, ``gym.make("batchstill.envs:batchstill/BatchDistillation-v0")``.
"""

from .distillation import OBSERVATION_FIELDS, BatchDistillationEnv

__all__ = ["BatchDistillationEnv", "OBSERVATION_FIELDS"]

try:
    from gymnasium.envs.registration import register, registry

    if "batchstill/BatchDistillation-v0" not in registry:
        register(id="batchstill/BatchDistillation-v0", entry_point="batchstill.envs:BatchDistillationEnv")
except ImportError:  # pragma: no cover - gymnasium is the [gym] extra
    pass
