"""
Your own controller and estimator
=================================

Plug your own controller and estimator into a paper scenario (here fig8, the servo test).

Run:  ``python examples/control/custom_controller.py``

Both classes follow the interfaces every built-in uses (batchstill.control.base.Controller and
batchstill.estimation.base.Estimator): they see only the instruments (a Measurement) and the
estimate, never the plant's true state.  The scenario runner puts them on exactly the same
startup, schedule and noise as GMC-ASE and PI, and computes the same metrics.
"""

from __future__ import annotations

from batchstill.control import OutputLimits
from batchstill.scenarios import get_scenario
from batchstill.scenarios.runner import run_scenario
from batchstill.signals import Estimate, Measurement
from batchstill.thermo.kernels import bubble_T_y
from batchstill.thermo.mixture import ethanol_water


class RefluxRatioPI:
    """A plant engineer's loop: a PI on x_D that sets the reflux *ratio* R/D, not R itself.

    r = r0 + Kc (e + (1/tau_i) int e dt),  R = r D,  with r clamped to [0, r_max]
    and the integral frozen while r is clamped (anti-windup).
    """

    name = "ratio_pi"

    def __init__(self, gain: float = 60.0, integral_time: float = 5.0, r_max: float = 10.0,
                 limits: OutputLimits = OutputLimits(0.0, 225.0)):
        self.gain, self.integral_time, self.r_max, self.limits = gain, integral_time, r_max, limits
        self.r0 = 1.0
        self.integral = 0.0
        self.output = 0.0

    def start(self, measurement: Measurement, estimate: Estimate | None, setpoint: float, bias: float) -> None:
        D = measurement.D if measurement.D > 0 else 60.0
        self.r0 = bias / D  # bumpless: start at the reflux ratio in force
        self.integral = 0.0
        self.output = self.limits.clamp(bias)

    def update(self, measurement: Measurement, estimate: Estimate | None, setpoint: float, dt: float) -> float:
        e = setpoint - measurement.x_D
        candidate = self.integral + e * dt
        r = self.r0 + self.gain * (e + candidate / self.integral_time)
        clamped = min(max(r, 0.0), self.r_max)
        if clamped == r or (r > self.r_max and e < 0) or (r < 0 and e > 0):
            self.integral = candidate
        self.output = self.limits.clamp(clamped * measurement.D)
        return self.output


class EnergyBalanceEstimator:
    """A model-only estimator (no feedback correction): V_NT·y_NT from the still energy balance
    at the nominal heat input, times x_D; k_B from the equilibrium at the measured x_B."""

    name = "energy_balance"

    def __init__(self):
        self.mixture = ethanol_water()
        self.packed = self.mixture.packed()
        self.t = float("nan")

    def _estimate(self, m: Measurement) -> Estimate:
        from batchstill.estimation.ase import still_flows

        V_B, _ = still_flows(self.mixture, self.packed, m)
        _, y_B, K = bubble_T_y(m.x_B, m.pressure, self.packed)
        return Estimate(t=m.t, Vy=V_B * m.x_D, k_B=K, x_D=m.x_D, x_B=m.x_B)

    def start(self, measurement: Measurement) -> Estimate:
        return self._estimate(measurement)

    def update(self, measurement: Measurement) -> Estimate:
        return self._estimate(measurement)


def main():
    scenario = get_scenario("fig8")
    outcome = run_scenario(scenario, figures=False, controllers={
        # name -> factory(context) -> (controller, estimator)
        "ratio_pi": lambda ctx: (RefluxRatioPI(limits=OutputLimits(0.0, scenario.operation.reflux_max)),
                                 EnergyBalanceEstimator()),
    })
    print(f"{'run':<10} {'ISE':>10} {'IAE':>8} {'R total var.':>13} {'distillate':>11} {'purity':>7}")
    for name, run in outcome.metrics["runs"].items():
        print(f"{name:<10} {run['ise']:10.4g} {run['iae']:8.4g} {run['reflux_total_variation']:13.1f} "
              f"{run['distillate_mol']:11.1f} {run['distillate_purity']:7.4f}")
    est = outcome.metrics["runs"]["ratio_pi"]["estimator"]
    print(f"energy-balance estimator: V_NT·y_NT RMSE {est['Vy_rmse']:.2f} mol/min, k_B RMSE {est['kB_rmse']:.3f}")
    return outcome


if __name__ == "__main__":
    main()
