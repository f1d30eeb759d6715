"""The PI controllers (batchstill.control.pi): bumpless start, anti-windup, the level loop, numpy inputs."""

from __future__ import annotations

import numpy as np
import pytest
from support import LIM, meas

from batchstill.control import OutputLimits, PIController, level_controller
from batchstill.scenarios import get_scenario


def test_the_controllers_estimators_and_env_take_numpy_numbers():
    from batchstill.control.gmc import GMCController as GMC
    from batchstill.control.pi import PIController
    from batchstill.envs.distillation import BatchDistillationEnv
    from batchstill.estimation.ase import AdaptiveStateEstimator
    from batchstill.estimation.farza import FarzaObserver

    lim = OutputLimits(np.int64(0), np.float32(225.0))
    assert lim == OutputLimits(0, 225.0)
    pi = PIController(gain=np.float32(100.0), integral_time=np.int64(5), limits=lim)
    assert (pi.gain, pi.integral_time) == (100.0, 5.0)
    GMC(K1=np.float32(5.0), K2=np.float64(5e-4), plausible_factor=np.int64(5))
    AdaptiveStateEstimator(get_scenario("fig8").column.mixture, Vy0=np.float32(120.0), kB0=np.int64(2))
    FarzaObserver(np.int64(1), lambda x, u: x, lambda x, u: x, alpha=1.0)
    BatchDistillationEnv("fig8", bound_penalty=np.float32(1e-4), drum_penalty=np.int64(0))
    with pytest.raises(ValueError, match="GMC plausible_factor = 'x' must exceed 1"):
        GMC(plausible_factor="x")
    with pytest.raises(ValueError, match="OutputLimits.low = 'a' must be a number"):
        OutputLimits("a", 1.0)
    from batchstill.tuning import check_tune_pi_request, check_tune_request

    check_tune_request("pi_tuned", max_evals=np.int64(10))
    check_tune_pi_request(get_scenario("fig8"), max_evals=np.int32(10))
    with pytest.raises(ValueError, match=r"max_evals = np.int64\(2\) is outside the allowed range \[3, 10000\]"):
        check_tune_request("pi_tuned", max_evals=np.int64(2))


def test_pi_start_is_bumpless_and_raises_reflux_when_lean():
    pi = PIController(gain=9997.5, integral_time=0.992, limits=LIM)
    pi.start(meas(x_D=0.865), None, 0.87, 68.0)
    assert pi.output == 68.0
    assert pi.update(meas(x_D=0.865), None, 0.87, 0.1) == pytest.approx(68.0 + 9997.5 * 0.005 * 0.1 / 0.992)
    pi2 = PIController(gain=1000.0, integral_time=1.0, limits=LIM)
    pi2.start(meas(x_D=0.87), None, 0.87, 68.0)
    assert pi2.update(meas(x_D=0.86), None, 0.87, 0.1) > 68.0  # too lean: more reflux
    pi3 = PIController(gain=1000.0, integral_time=1.0, limits=LIM)
    pi3.start(meas(x_D=0.87), None, 0.87, 68.0)
    assert pi3.update(meas(x_D=0.88), None, 0.87, 0.1) < 68.0  # too rich: less reflux


def test_pi_clamps_and_does_not_wind_up():
    pi = PIController(gain=1000.0, integral_time=1.0, limits=LIM)
    pi.start(meas(), None, 0.87, 68.0)
    for _ in range(500):  # 50 min far too lean: saturates at the upper bound
        out = pi.update(meas(x_D=0.70), None, 0.87, 0.1)
    assert out == 225.0
    frozen = pi.integral.value
    pi.update(meas(x_D=0.70), None, 0.87, 0.1)
    assert pi.integral.value == frozen  # no integration while saturated in the error's direction
    # error reverses: the output leaves the bound at once (a wound-up integral would hold it)
    assert pi.update(meas(x_D=0.90), None, 0.87, 0.1) < 225.0


def test_level_controller_raises_distillate_when_the_drum_is_too_full():
    lc = level_controller(gain=0.5, integral_time=20.0, limits=OutputLimits(0.0, 225.0))
    lc.start(meas(m_D=900.0), None, 900.0, 60.0)
    assert lc.update(meas(m_D=950.0), None, 900.0, 0.1) > 60.0
    lc2 = level_controller(gain=0.5, integral_time=20.0, limits=OutputLimits(0.0, 225.0))
    lc2.start(meas(m_D=900.0), None, 900.0, 60.0)
    assert lc2.update(meas(m_D=850.0), None, 900.0, 0.1) < 60.0


@pytest.mark.parametrize("kwargs,needle", [
    (dict(gain=-1.0, integral_time=1.0, limits=LIM), "gain"),
    (dict(gain=1.0, integral_time=0.0, limits=LIM), "integral_time"),
    (dict(gain=1.0, integral_time=1.0, limits=LIM, direction=0), "direction"),
])
def test_pi_rejects_bad_settings(kwargs, needle):
    with pytest.raises(ValueError, match=needle):
        PIController(**kwargs)
