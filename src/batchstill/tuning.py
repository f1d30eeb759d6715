"""ISE-optimal PI tuning on a scenario, as the paper did for its PI (section 4.2)."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from .scenarios.base import Scenario


def pi_ise(scenario: Scenario, gain: float, integral_time: float) -> float:
    """ISE of the PI run of ``scenario`` with |K_c| = ``gain`` and tau_i = ``integral_time``."""
    from .scenarios.runner import run_scenario

    scn = replace(scenario, controllers=("pi",),
                  control=replace(scenario.control, pi_gain=gain, pi_integral_time=integral_time))
    run = run_scenario(scn, figures=False).metrics["runs"]["pi"]
    return run["ise"] if run["completed"] else math.inf


def tune_pi(scenario: Scenario, *, max_evals: int = 60, progress=None) -> dict:
    """Minimise the PI's ISE over (log |K_c|, log tau_i) by Nelder-Mead from the paper's values.

    Returns the paper's and the optimal settings with their ISE, and the evaluations made.
    """
    from scipy.optimize import minimize

    if scenario.kind != "control":
        raise ValueError(f"scenario {scenario.id!r} is of kind {scenario.kind!r}; tune-pi needs a control "
                         "scenario (fig8, fig9, fig10 or fig11)")
    if not (isinstance(max_evals, int) and 3 <= max_evals <= 10_000):
        raise ValueError(f"max_evals = {max_evals!r} is outside the allowed range [3, 10000]")
    c = scenario.control
    history = []

    def f(z):
        k, ti = float(np.exp(z[0])), float(np.exp(z[1]))
        v = pi_ise(scenario, k, ti)
        history.append({"gain": k, "integral_time_min": ti, "ise": v})
        if progress is not None:
            progress(len(history), max_evals)
        return v

    z0 = np.log([c.pi_gain, c.pi_integral_time])
    res = minimize(f, z0, method="Nelder-Mead",
                   options={"maxfev": max_evals, "xatol": 1e-3, "fatol": 1e-9,
                            "initial_simplex": np.array([z0, z0 + [0.5, 0.0], z0 + [0.0, 0.5]])})
    best = min(history, key=lambda h: h["ise"])
    return {"scenario": scenario.id,
            "paper": {"gain": c.pi_gain, "integral_time_min": c.pi_integral_time, "ise": history[0]["ise"]},
            "optimal": best, "evaluations": len(history), "converged": bool(res.success),
            "history": history}
