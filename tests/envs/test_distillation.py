"""The Gymnasium environment (batchstill.envs.distillation)."""

from __future__ import annotations

import numpy as np
import pytest

import batchstill  # noqa: E402
import batchstill.envs  # noqa: E402,F401
from batchstill.control import OutputLimits, PIController  # noqa: E402
from batchstill.envs import OBSERVATION_FIELDS, BatchDistillationEnv  # noqa: E402
from batchstill.scenarios import get_scenario  # noqa: E402
from batchstill.scenarios.runner import run_scenario  # noqa: E402


def test_the_environment_renders_only_after_a_reset():
    from batchstill.envs.distillation import BatchDistillationEnv

    env = BatchDistillationEnv("fig8", render_mode="rgb_array")
    with pytest.raises(RuntimeError, match=r"^call reset\(\) before render\(\)$"):
        env.render()  # it said "call reset() before samples()", the simulator's insides
    env.reset(seed=1)
    frame = env.render()
    assert frame.ndim == 3 and frame.shape[2] == 3 and frame.dtype == np.uint8


gym = pytest.importorskip("gymnasium")


@pytest.fixture(scope="module")
def builtin_pi():
    return run_scenario(get_scenario("fig8"), figures=False).timeseries["timeseries_pi.csv"]


def test_the_environment_passes_gymnasiums_checker():
    from gymnasium.utils.env_checker import check_env

    env = gym.make("batchstill/BatchDistillation-v0", scenario="fig8", render_mode="rgb_array")
    check_env(env.unwrapped, skip_render_check=False)
    assert env.observation_space.shape == (len(OBSERVATION_FIELDS),)


def test_the_builtin_pi_through_the_environment_is_the_builtin_run(builtin_pi):
    scn = get_scenario("fig8")
    env = BatchDistillationEnv(scn)
    obs, info = env.reset()
    m = info["measurement"]
    pi = PIController(gain=scn.control.pi_gain, integral_time=scn.control.pi_integral_time,
                      limits=OutputLimits(0.0, scn.operation.reflux_max))
    pi.start(m, None, info["setpoint"], m.V_NT - scn.operation.distillate_flow)
    done = False
    while not done:
        R = pi.update(info["measurement"], None, info["setpoint"], scn.control_interval)
        obs, reward, done, truncated, info = env.step([R])
        assert not truncated and reward <= 0.0
    ours = env.sim.data
    assert len(ours) == len(builtin_pi)
    for col in ("t_min", "x_15", "m_15", "R", "D", "V_NT", "R_cmd", "x_D_meas"):
        a, b = ours[col].to_numpy(), builtin_pi[col].to_numpy()
        ok = np.isfinite(b)
        assert np.array_equal(np.isfinite(a), ok), col
        assert np.max(np.abs(a[ok] - b[ok])) <= 1e-9, col


def test_a_random_policy_runs_an_episode_to_its_end_and_rewards_penalise_the_bounds():
    env = gym.make("batchstill/BatchDistillation-v0", scenario="fig8")
    env.action_space.seed(3)
    obs, info = env.reset(seed=3)
    steps, penalised = 0, 0
    while True:
        obs, reward, term, trunc, info = env.step(env.action_space.sample())
        steps += 1
        penalised += info["at_bound"]
        assert env.observation_space.contains(obs)
        assert reward <= -(info["x_D_true"] - info["setpoint"]) ** 2 + 1e-15
        if term or trunc:
            break
    assert steps == 900 and info["message"] is None
    # an action outside the box is clipped and penalised
    env.reset(seed=3)
    _, r, *_ , info = env.step([1e6])
    assert info["at_bound"] and r <= -1e-4


def test_seeds_make_episodes_reproducible_and_different():
    def episode(seed):
        env = BatchDistillationEnv("noisy-servo")
        obs, _ = env.reset(seed=seed)
        out = [obs]
        for _ in range(30):
            out.append(env.step([120.0])[0])
        return np.array(out)

    a, b, c = episode(5), episode(5), episode(6)
    assert np.array_equal(a, b) and not np.array_equal(a, c)


def test_two_inputs_the_agent_sets_the_distillate():
    env = BatchDistillationEnv("fig8", action="reflux_distillate")
    assert env.action_space.shape == (2,)
    env.reset()
    for _ in range(20):
        obs, *_ = env.step([100.0, 30.0])
    i = OBSERVATION_FIELDS.index
    assert obs[i("D")] == pytest.approx(30.0) and obs[i("R")] == pytest.approx(100.0)


def test_the_public_simulator_drives_fig8_with_a_user_loop(builtin_pi):
    # the README's ten-line loop
    scn = get_scenario("fig8")
    sim = batchstill.Simulator(scn)
    meas = sim.reset()
    pi = PIController(gain=scn.control.pi_gain, integral_time=scn.control.pi_integral_time,
                      limits=OutputLimits(0.0, scn.operation.reflux_max))
    pi.start(meas, None, sim.setpoint, meas.V_NT - scn.operation.distillate_flow)
    while not sim.done:
        meas = sim.step(reflux=pi.update(meas, None, sim.setpoint, sim.dt))
    d = sim.data
    assert {"x_D", "x_B", "m_D", "T_D"} <= set(d.columns)
    assert np.max(np.abs(d["x_D"].to_numpy() - builtin_pi["x_15"].to_numpy())) <= 1e-9


def test_bad_environment_arguments_are_refused():
    with pytest.raises(ValueError, match="startup"):
        BatchDistillationEnv("fig2")
    with pytest.raises(ValueError, match="action"):
        BatchDistillationEnv("fig8", action="heat")
    env = BatchDistillationEnv("fig8")
    with pytest.raises(RuntimeError):
        env.step([100.0])
    env.reset()
    with pytest.raises(ValueError, match="finite"):
        env.step([float("nan")])


def test_an_environment_of_what_is_not_a_scenario_is_refused_naming_the_argument():
    with pytest.raises(TypeError, match=r"^scenario = 5 must be a Scenario"):
        BatchDistillationEnv(scenario=5)


def test_the_environment_takes_numpy_integer_seeds_and_refuses_others_as_the_simulator_does():
    env = BatchDistillationEnv("noisy-servo")
    a, _ = env.reset(seed=np.int64(3))
    b, _ = env.reset(seed=3)
    assert np.array_equal(a, b)
    for bad in (-1, 2.5, "3", True):
        with pytest.raises(ValueError, match=r"^seed = .* must be a non-negative integer"):
            env.reset(seed=bad)


def test_a_normalised_environment_passes_the_checker_without_warnings_and_maps_to_the_physical_one():
    import warnings

    from gymnasium.utils.env_checker import check_env

    from batchstill.envs import DEFAULT_EPISODE_STEPS, scales

    env = gym.make("batchstill/BatchDistillation-v0", normalize=True, render_mode="rgb_array")
    assert env.spec.max_episode_steps == DEFAULT_EPISODE_STEPS == 900
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # any warning of the checker fails the test
        check_env(env.unwrapped, skip_render_check=False)
    norm, phys = BatchDistillationEnv("noisy-servo", normalize=True), BatchDistillationEnv("noisy-servo")
    low, high = scales(norm.scenario)
    a, _ = norm.reset(seed=4)
    b, _ = phys.reset(seed=4)
    for _ in range(50):  # the action -1 ... 1 is the reflux 0 ... R_max
        a, ra, *_ = norm.step([0.2])
        b, rb, *_ = phys.step([0.6 * norm.scenario.operation.reflux_max])
    assert ra == rb and np.all(np.abs(a) <= 1.0)
    assert np.allclose(a, np.clip(2.0 * (b - low) / (high - low) - 1.0, -1.0, 1.0), rtol=0, atol=1e-12)


def test_an_environment_pickles_mid_episode_and_goes_on_as_the_original():
    import pickle

    env = BatchDistillationEnv("noisy-servo", render_mode="rgb_array")
    env.reset(seed=7)
    for R in np.linspace(0.0, 128.0, 40):
        env.step([R])
    env.render()
    twin = pickle.loads(pickle.dumps(env))
    for _ in range(20):
        a, b = env.step([90.0]), twin.step([90.0])
        assert np.array_equal(a[0], b[0]) and a[1] == b[1] and a[2] == b[2]
    assert np.array_equal(env.render(), twin.render())
    fresh = pickle.loads(pickle.dumps(BatchDistillationEnv("fig8")))  # before any reset
    with pytest.raises(RuntimeError):
        fresh.step([1.0])


def test_info_holds_no_nan_to_the_end_of_an_episode():
    env = BatchDistillationEnv("fig8")
    env.reset()
    done = False
    while not done:
        *_, done, _, info = env.step([110.0])
        assert np.isfinite(info["distillate_demand"]) and np.isfinite(info["x_D_true"])
