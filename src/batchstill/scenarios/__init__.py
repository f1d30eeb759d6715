"""The scenario registry: one declaration per figure of the paper."""

from __future__ import annotations

from .base import CONTROLLERS, ControlSettings, Scenario
from .benchmark import BENCHMARK, TRUST
from .control_figs import FIG8, FIG9, FIG10, FIG11
from .estimator_figs import FIG3, FIG4, FIG5, FIG6, FIG7
from .fig2 import SCENARIO as FIG2

#: The paper's figures.
PAPER_SCENARIOS: dict[str, Scenario] = {s.id: s for s in (FIG2, FIG3, FIG4, FIG5, FIG6, FIG7, FIG8, FIG9, FIG10, FIG11)}
#: Every built-in scenario: the paper's figures, the benchmark beyond the paper, then the cases
#: of trust (:data:`~batchstill.scenarios.benchmark.TRUST`) that no controller was tuned on.
SCENARIOS: dict[str, Scenario] = {**PAPER_SCENARIOS, **{s.id: s for s in BENCHMARK + TRUST}}


def get_scenario(scenario_id: str) -> Scenario:
    """The scenario called ``scenario_id``; an unknown name raises with the list of known ones.

    Parameters
    ----------
    scenario_id : str
        A built-in scenario's id (``batchstill list``).

    Returns
    -------
    Scenario
        The declaration (immutable; vary it with :func:`dataclasses.replace`).
    """
    try:
        return SCENARIOS[scenario_id]
    except KeyError:
        raise ValueError(f"unknown scenario {scenario_id!r}; known scenarios: "
                         f"{', '.join(SCENARIOS)}") from None


__all__ = ["BENCHMARK", "TRUST", "CONTROLLERS", "ControlSettings", "PAPER_SCENARIOS", "SCENARIOS", "Scenario", "get_scenario"]
