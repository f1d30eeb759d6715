"""The scenario registry: one declaration per figure of the paper."""

from __future__ import annotations

from .base import Scenario
from .fig2 import SCENARIO as FIG2

SCENARIOS: dict[str, Scenario] = {s.id: s for s in (FIG2,)}


def get_scenario(scenario_id: str) -> Scenario:
    """The scenario called ``scenario_id``; an unknown name raises with the list of known ones."""
    try:
        return SCENARIOS[scenario_id]
    except KeyError:
        raise ValueError(f"unknown scenario {scenario_id!r}; known scenarios: "
                         f"{', '.join(SCENARIOS)}") from None


__all__ = ["SCENARIOS", "Scenario", "get_scenario"]
