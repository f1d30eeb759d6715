"""The compiled thermodynamics (batchstill.thermo.kernels)."""

from __future__ import annotations

import numpy as np
import pytest


def test_the_compiled_bubble_point_never_returns_an_unconverged_iterate():
    from batchstill.thermo import kernels
    from batchstill.thermo.mixture import ethanol_water
    from batchstill.thermo.vle import bubble_point

    mix = ethanol_water()
    p = mix.packed()
    assert 350 < kernels.bubble_T_y(0.3, 101325.0, p)[0] < 360
    # at 1e11 Pa, past the Antoine equations' asymptote, Newton does not converge: the reference
    # path refuses the pressure by name, the kernels return NaN
    with pytest.raises(ValueError, match=r"^bubble_point: P = 100000000000\.0 Pa is beyond ethanol's Antoine"):
        bubble_point(mix, 0.5, 1e11)
    assert np.isnan(kernels.bubble_T_y(0.5, 1e11, p)[0])
    assert np.isnan(kernels.bubble_point_1(0.5, 1e11, p)[0])
