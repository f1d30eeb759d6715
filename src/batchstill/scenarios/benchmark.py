"""The benchmark beyond the paper: four scenarios on the physical plant with a level loop that
holds the drum (docs/cgmc.md).

The paper's level PI (K_cD = 1e-6) does not hold the drum, and a composition controller
that asks for more reflux than the condensate drains it whatever the level loop does, so
the comparison of fig8-fig11 mixes composition control with the drum's buffer and its
minimum-holdup limiter.  Here every run has a level loop that holds the drum: the
distillate follows the drum's material balance, D = V_NT - R, trimmed by a level PI (K_cD = 1
mol/min per mol, tau_D = 5 min), and the reflux is limited to the condensate V_NT, so that the
drum stays within the paper's stated +-0.5 % and the limiter stays out of play.  Every
controller runs on identical conditions: ``gmc_ase`` (the paper's law), ``cgmc_ase`` (the
cascade), ``pi`` (the paper's gains, physical sign) and ``pi_tuned`` (tuned with the same
optimiser, budget and objective as ``cgmc_ase``).

The disturbance scenarios hold x_D at 0.83, a set point the column can hold while it draws
about 35 mol/min of product (0.87, the paper's, is at the total-reflux limit of this charge:
every controller then sits at total reflux, so that no one can reject a disturbance), and
their error metrics start at 155 min, after the approach from the startup's 0.869 to 0.83
(which would otherwise make up almost all of their ISE) and 5 min before the disturbance.
"""

from ..simulation.schedule import Noise, Schedule, SensorFault
from .base import CONTROLLERS, SERVO, ControlSettings, Scenario

#: Level PI that holds the drum and the reflux ceiling at the condensate.
HELD_DRUM = ControlSettings(level="retuned", level_gain=1.0, level_integral_time=5.0, reflux_ceiling="condensate",
                            level_feedforward=True)
#: Set point of the disturbance scenarios [-].
REGULATION_SETPOINT = ((140.0, 0.83),)
#: Start of the error metrics of the disturbance scenarios [min].
REGULATION_ASSESSMENT = 155.0
#: Noise seeds a noisy scenario is judged over.
SEEDS = 20

SERVO_BENCH = Scenario(
    id="servo", figure="Fig. 8 (benchmark)", kind="control", controllers=CONTROLLERS, control=HELD_DRUM,
    title="set point x_Dsp 0.87 -> 0.85 (155 min) -> 0.83 (170 min), drum held",
    schedule=Schedule(setpoint=SERVO))

HEAT_STEP = Scenario(
    id="heat-step", figure="Fig. 9 (benchmark)", kind="control", controllers=CONTROLLERS, control=HELD_DRUM,
    title="unmeasured Q_R 5000 -> 4000 kJ/min at 160.3 min, back at 165, x_Dsp 0.83, drum held",
    assessment_start=REGULATION_ASSESSMENT,
    schedule=Schedule(setpoint=REGULATION_SETPOINT, heat_input=((160.3, 4000.0), (165.0, 5000.0))))

EFFICIENCY_STEP = Scenario(
    id="efficiency-step", figure="Fig. 10 (benchmark)", kind="control", controllers=CONTROLLERS,
    control=HELD_DRUM,
    title="tray efficiency 80 % -> 30 % at 160.3 min, back at 165, x_Dsp 0.83, drum held",
    assessment_start=REGULATION_ASSESSMENT,
    schedule=Schedule(setpoint=REGULATION_SETPOINT, efficiency=((160.3, 0.3), (165.0, 0.8))))

NOISY_SERVO = Scenario(
    id="noisy-servo", figure="Fig. 11 (benchmark)", kind="control", controllers=CONTROLLERS, control=HELD_DRUM,
    title="the servo set points with Gaussian noise on T_D and T_NT (0.05 K), drum held",
    schedule=Schedule(setpoint=SERVO, noise=Noise(T_D=0.05, T_NT=0.05, seed=2007)), noise_seeds=SEEDS)

BENCHMARK = (SERVO_BENCH, HEAT_STEP, EFFICIENCY_STEP, NOISY_SERVO)


def _always(sensor: str, value: float, start: float = 0.0) -> tuple[SensorFault, ...]:
    """A thermometer offset of ``value`` [K] from ``start`` [min] to the end of any batch."""
    return (SensorFault(sensor=sensor, kind="bias", start=start, end=1e5, value=value),)


#: x_Dsp 0.87 to 150 min, then down to 0.83 over 30 min in steps of 0.5 min.
RAMP = ((140.0, 0.87),) + tuple((150.0 + 0.5 * k, round(0.87 - 0.04 * k / 60, 6)) for k in range(1, 61))

#: Cases of the kinds a plant meets that no controller was tuned on (the tuner's scenarios are
#: :data:`BENCHMARK`): thermometer offsets from the start and appearing mid-batch, a set-point
#: ramp, a heat step under twice the noise, a measured pressure change (docs/cgmc.md).
TRUST = (
    Scenario(id="sensor-bias", figure="trust", kind="control", controllers=CONTROLLERS, control=HELD_DRUM,
             title="the servo set points with T_NT reading 0.3 K cold from the start, drum held",
             schedule=Schedule(setpoint=SERVO, faults=_always("T_NT", -0.3))),
    Scenario(id="sensor-bias-warm", figure="trust", kind="control", controllers=CONTROLLERS, control=HELD_DRUM,
             title="the servo set points with T_NT reading 0.3 K warm from the start, drum held",
             schedule=Schedule(setpoint=SERVO, faults=_always("T_NT", 0.3))),
    Scenario(id="bias-onset", figure="trust", kind="control", controllers=CONTROLLERS, control=HELD_DRUM,
             title="x_Dsp 0.83; T_NT reads 0.3 K cold from 160 min, drum held",
             assessment_start=REGULATION_ASSESSMENT,
             schedule=Schedule(setpoint=REGULATION_SETPOINT, faults=_always("T_NT", -0.3, 160.0))),
    Scenario(id="ramp", figure="trust", kind="control", controllers=CONTROLLERS, control=HELD_DRUM,
             title="x_Dsp 0.87, ramped down to 0.83 from 150 to 180 min (steps of 0.5 min), drum held",
             assessment_start=150.0, schedule=Schedule(setpoint=RAMP)),
    Scenario(id="noisy-heat", figure="trust", kind="control", controllers=CONTROLLERS, control=HELD_DRUM,
             title="the heat-step disturbance with Gaussian noise on T_D and T_NT (0.1 K), drum held",
             assessment_start=REGULATION_ASSESSMENT, noise_seeds=SEEDS,
             schedule=Schedule(setpoint=REGULATION_SETPOINT, heat_input=((160.3, 4000.0), (165.0, 5000.0)),
                               noise=Noise(T_D=0.1, T_NT=0.1, seed=2007))),
    Scenario(id="pressure-step", figure="trust", kind="control", controllers=CONTROLLERS, control=HELD_DRUM,
             title="x_Dsp 0.83; column pressure 760 -> 780 mmHg at 160.3 min (measured), back at 175, drum held",
             assessment_start=REGULATION_ASSESSMENT,
             schedule=Schedule(setpoint=REGULATION_SETPOINT,
                               pressure=((160.3, 780.0 / 760.0 * 101325.0), (175.0, 101325.0)))),
)
