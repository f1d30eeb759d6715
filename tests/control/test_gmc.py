"""The paper's GMC (batchstill.control.gmc)."""

import math

import pytest
from support import LIM, meas

from batchstill.control import GMCController
from batchstill.signals import Estimate


def test_gmc_is_the_papers_eq_20():
    g = GMCController(K1=5.0, K2=0.0005, limits=LIM)
    m = meas(x_D=0.86)
    g.start(m, None, 0.87, 68.0)
    est = Estimate(t=0.0, Vy=112.0, k_B=2.4)
    R = g.update(m, est, 0.87, 0.1)
    e = 0.87 - 0.86
    assert R == pytest.approx((112.0 - 900.0 * (5.0 * e + 0.0005 * e * 0.1)) / 0.86 - 60.0)
    # the drum model (eq. 19) calls for *less* reflux when the distillate is too lean
    assert R < 112.0 / 0.86 - 60.0


def test_gmc_falls_back_to_its_last_output_on_an_invalid_estimate():
    g = GMCController(limits=LIM)
    m = meas()
    g.start(m, None, 0.87, 68.0)
    first = g.update(m, Estimate(t=0.0, Vy=111.0, k_B=2.4), 0.87, 0.1)
    assert g.update(m, Estimate(t=0.1, Vy=math.nan, k_B=2.4, valid=False), 0.87, 0.1) == first
    assert g.update(m, None, 0.87, 0.1) == first
    assert g.fallbacks == 2
