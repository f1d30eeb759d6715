"""The estimator interface: one signature for every estimator.

The closed loop calls, once at the start of production and then once per sample::

    estimate = estimator.start(measurement)     # at t_p
    estimate = estimator.update(measurement)    # each new sample t_k

``measurement`` (:class:`batchstill.signals.Measurement`) is what the instruments say at
``t_k``; its flows ``R, D`` are the flow meters' readings, i.e. the flows applied over the
interval that ends at ``t_k``.  ``update`` advances the estimator from the previous measurement
to this one and returns the :class:`batchstill.signals.Estimate` at ``t_k``.  Nothing else is
passed: an EKF, a moving-horizon estimator or the paper's ASE all see the same data.
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

from ..signals import Estimate, Measurement


@runtime_checkable
class Estimator(Protocol):
    """What the closed loop needs from an estimator."""

    name: str

    def start(self, measurement: Measurement) -> Estimate:
        """Initialise at the first measurement of production.

        Parameters
        ----------
        measurement : Measurement
            The instruments' first reading.

        Returns
        -------
        Estimate
            The initial estimate.
        """
        ...

    def update(self, measurement: Measurement) -> Estimate:
        """Advance from the previous measurement to this one.

        Parameters
        ----------
        measurement : Measurement
            The instruments' reading now.

        Returns
        -------
        Estimate
            The estimate at the reading's time.
        """
        ...
