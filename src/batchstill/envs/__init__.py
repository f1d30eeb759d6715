"""Gymnasium environments (the optional extra ``batchstill[gym]``).

Importing this module registers ``batchstill/BatchDistillation-v0``::

    import gymnasium as gym
    import batchstill.envs  # noqa: F401  (registers the environment)
    env = gym.make("batchstill/BatchDistillation-v0", scenario="fig8")

or, without the import, ``gym.make("batchstill.envs:batchstill/BatchDistillation-v0")``.
"""

from .distillation import DEFAULT_EPISODE_STEPS, OBSERVATION_FIELDS, BatchDistillationEnv, scales

__all__ = ["BatchDistillationEnv", "DEFAULT_EPISODE_STEPS", "OBSERVATION_FIELDS", "scales"]

try:
    from gymnasium.envs.registration import register, registry

    if "batchstill/BatchDistillation-v0" not in registry:
        # the default scenario's episode; another scenario's length: gym.make(..., max_episode_steps=N)
        register(id="batchstill/BatchDistillation-v0", entry_point="batchstill.envs:BatchDistillationEnv",
                 max_episode_steps=DEFAULT_EPISODE_STEPS)
except ImportError:  # pragma: no cover - gymnasium is the [gym] extra
    pass
