"""Mixture data (batchstill.thermo.mixture)."""

import pytest

from batchstill.thermo import vle
from batchstill.thermo.mixture import ETHANOL, WATER, Mixture, WilsonParameters


def test_mixture_is_data():
    # another binary is only data: a hypothetical ideal pair (Wilson 0, equal volumes) obeys Raoult
    ideal = Mixture(ETHANOL, WATER, WilsonParameters(0.0, 0.0, volume_ratio=1.0))
    g1, g2 = vle.wilson_gammas(ideal, 0.3, 350.0)
    assert g1 == pytest.approx(1.0) and g2 == pytest.approx(1.0)
    assert vle.azeotrope(ideal, 101325.0) is None
    with pytest.raises(ValueError, match="WilsonParameters.a12"):
        WilsonParameters(float("nan"), 1.0)
