"""The controllers' common parts (batchstill.control.base): output limits and conditional integration."""

import pytest

from batchstill.control import ConditionalIntegrator, GMCController, OutputLimits


def test_conditional_integrator_integrates_when_the_error_pulls_out_of_saturation():
    ci = ConditionalIntegrator(1.0)
    ci.accept(2.0, raw=300.0, clamped=225.0, pushes_up=False)
    assert ci.value == 2.0
    ci.accept(3.0, raw=300.0, clamped=225.0, pushes_up=True)
    assert ci.value == 2.0


def test_output_limits_validate():
    with pytest.raises(ValueError, match="OutputLimits"):
        OutputLimits(10.0, 5.0)
    with pytest.raises(ValueError, match="GMC K1"):
        GMCController(K1=-1.0)
