"""
A Gymnasium environment
=======================

``batchstill/BatchDistillation-v0`` is the same plant for a learning agent: the observation is
the instruments' readings, the set point and the time left; the action is the reflux; the
reward is minus the squared composition error per step, with penalties while the reflux sits
on a bound or the drum at its minimum holdup. On the servo benchmark, a random policy and the
tuned PI used as a policy (on the same readings) set the scale of the returns an agent should
beat. Much of either's cost comes right after each set-point step, which no reflux can follow
at once.

Needs the ``gym`` extra (``pip install ".[gym]"``); run it alone with
``python examples/plant/plot_gym_environment.py``.
"""

import gymnasium as gym
import matplotlib.pyplot as plt
import numpy as np

import batchstill.envs  # noqa: F401  (registers the environment)
from batchstill.control import OutputLimits, PIController
from batchstill.scenarios import get_scenario

scn = get_scenario("servo")


def episode(make_policy, seed=0):
    env = gym.make("batchstill/BatchDistillation-v0", scenario=scn)
    obs, info = env.reset(seed=seed)
    policy = make_policy(env, info)
    rewards, done = [], False
    while not done:
        obs, reward, terminated, truncated, info = env.step(policy(obs, info))
        rewards.append(reward)
        done = terminated or truncated
    env.close()
    return np.array(rewards)


def random_policy(env, info):
    env.action_space.seed(0)  # reproducible draws
    return lambda obs, info: env.action_space.sample()


def pi_policy(env, info):
    m = info["measurement"]
    pi = PIController(gain=scn.control.pi_tuned_gain, integral_time=scn.control.pi_tuned_integral_time,
                      limits=OutputLimits(0.0, scn.operation.reflux_max))
    pi.start(m, None, info["setpoint"], m.V_NT - scn.operation.distillate_flow)
    low, high = env.action_space.low, env.action_space.high
    return lambda obs, info: np.clip([pi.update(info["measurement"], None, info["setpoint"], scn.control_interval)],
                                     low, high)


runs = {"random": episode(random_policy), "tuned PI": episode(pi_policy)}
for name, r in runs.items():
    print(f"{name:>15}: return {r.sum():.4f} over {len(r)} steps")

fig, ax = plt.subplots(figsize=(7, 3.5))
for name, r in runs.items():
    ax.plot(np.cumsum(r), label=f"{name} (return {r.sum():.3f})")
ax.set_xlabel("step (0.05 min each)")
ax.set_ylabel("cumulative reward")
ax.legend()
ax.set_title("the servo benchmark as a Gymnasium environment: two policies")
plt.show()
