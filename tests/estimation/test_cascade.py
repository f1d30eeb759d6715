"""The cascade's observers (batchstill.estimation.cascade)."""

from __future__ import annotations

import numpy as np
import pytest


@pytest.mark.parametrize("alpha", [10**400, "x", None, -1.0, float("nan"), [1.0, 2.0, 3.0], True],
                         ids=["1e400", "str", "None", "negative", "nan", "three for two", "bool"])
def test_the_observers_gain_that_is_not_one_is_refused_by_name(alpha):
    # a string and a list of the wrong length raised numpy's messages, 1e400 an OverflowError,
    # and True was a gain of 1
    from batchstill.estimation.farza import FarzaObserver

    with pytest.raises(ValueError, match=r"^alpha = .* must be positive \[1/min\]: one number or 2$"):
        FarzaObserver(2, lambda x, u: x, lambda x, u: x, alpha=alpha)
    ok = FarzaObserver(np.int64(2), lambda x, u: x, lambda x, u: x, alpha=np.array([np.float32(0.5), 2]))
    assert ok.n == 2 and type(ok.n) is int and ok.alpha.tolist() == [0.5, 2.0]
