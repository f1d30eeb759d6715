"""Pure-component and binary-mixture data.

A mixture is data, not code: every number used by the thermodynamic kernels lives in a frozen
:class:`Component` or :class:`WilsonParameters` with its unit and source.  Another binary system
is added by writing another :class:`Mixture`; no kernel changes.

Conventions
-----------
Component 1 is the light (more volatile) component, component 2 the heavy one; ``x`` and ``y``
are always mole fractions of component 1.
"""

from __future__ import annotations

from dataclasses import field
from typing import Annotated

import numpy as np

from ..settings import Real, configuration, setting

#: Gas constant [cal/(mol K)] (Wilson energies are in cal/mol, as in ChemSep and Gmehling).
R_CAL = 1.98720425864083
#: Gas constant [J/(mol K)].
R_J = 8.314462618
#: 0 degC [K].
T0_C = 273.15
#: One standard atmosphere [Pa].
P_ATM = 101325.0
#: One mmHg [Pa].
MMHG = 101325.0 / 760.0


@configuration(None)  # read from [mixture.light] and [mixture.heavy]
class Component:
    """Pure-component constants, each with its source in ``sources`` (keyed by field name)."""

    name: Annotated[str, setting("component name")]
    antoine_a: Annotated[Real, setting("Antoine A of ln(P/kPa) = A - B/(T/degC + C)", "-", gt=-1e3, lt=1e3)]
    antoine_b: Annotated[Real, setting("Antoine B", "K", gt=0.0, lt=1e5)]
    antoine_c: Annotated[Real, setting("Antoine C", "K", gt=-1e4, lt=1e4)]
    molar_volume: Annotated[Real, setting("liquid molar volume (Wilson volumes, tray hydraulics)", "cm3/mol",
                                          gt=0.0, lt=1e4)]
    cp_liquid: Annotated[Real, setting("liquid heat capacity, taken constant", "J/(mol K)", gt=0.0, lt=1e4)]
    dh_vap_nbp: Annotated[Real, setting("enthalpy of vaporisation at the normal boiling point", "kJ/mol", gt=1.0,
                                        lt=1e3)]
    t_boil: Annotated[Real, setting("normal boiling point (reference of the Watson correlation)", "K", gt=0.0,
                                    lt=5000.0)]
    t_crit: Annotated[Real, setting("critical temperature, above t_boil", "K", gt=0.0, lt=1e4)]
    sources: Annotated[dict, setting("citations of the constants")] = field(default_factory=dict, compare=False,
                                                                           hash=False)

    def __post_init__(self) -> None:
        if not self.t_crit > self.t_boil:
            raise ValueError(f"Component.t_crit = {self.t_crit!r} ({self.name}) is outside the allowed range "
                             f"(t_boil = {self.t_boil!r}, 10000.0)")
        # the normal boiling point must agree with the vapour-pressure curve (within 10 % in P)
        den = self.t_boil - T0_C + self.antoine_c
        if not den > 0.0:
            raise ValueError(f"Component.t_boil = {self.t_boil} K ({self.name}): the Antoine denominator T/degC + C = {den:.4g} "
                             "there is not positive; the constants do not describe this boiling point")
        ln_p = self.antoine_a - self.antoine_b / den
        if not abs(ln_p - np.log(P_ATM / 1000.0)) <= 0.1:
            p = np.exp(min(ln_p, 700.0))
            raise ValueError(f"Component.t_boil = {self.t_boil} K ({self.name}) contradicts the Antoine constants: they give "
                             f"{p:.4g} kPa there, not 101.3 kPa (a normal boiling point; 10 % allowed)")


@configuration("mixture.wilson")
class WilsonParameters:
    """Wilson interaction energies: ``Lambda12 = (V2/V1) exp(-a12 / (R T))`` and
    ``Lambda21 = (V1/V2) exp(-a21 / (R T))``."""

    a12: Annotated[Real, setting("Wilson lambda12 - lambda11", "cal/mol", gt=-1e5, lt=1e5)]
    a21: Annotated[Real, setting("Wilson lambda21 - lambda22", "cal/mol", gt=-1e5, lt=1e5)]
    volume_ratio: Annotated[Real | None, setting("V2/V1; leave out to take it from the molar volumes", "-", gt=0.0,
                                                 lt=1e3)] = None
    source: Annotated[str, setting("where the parameters come from")] = ""


# Indices of the packed parameter vector used by the compiled kernels (see Mixture.packed).
IA1, IB1, IC1, IA2, IB2, IC2 = 0, 1, 2, 3, 4, 5
IR21, IR12, IW12, IW21 = 6, 7, 8, 9  # V2/V1, V1/V2, a12/R, a21/R  [-, -, K, K]
IV1, IV2 = 10, 11  # molar volumes [m3/mol]
ICP1, ICP2 = 12, 13  # Cp_L [kJ/(mol K)]
IH1, IH2, ITB1, ITB2, ITC1, ITC2 = 14, 15, 16, 17, 18, 19  # dHvap [kJ/mol], Tb, Tc [K]
ITREF = 20  # enthalpy reference temperature [K]
N_MIX_PARAMS = 21
#: Points of the bubble-point table packed after the constants
#: (:func:`batchstill.thermo.tables.packed_with_table`).
GUESS_N = 2049
#: Length of the table block ``[pressure, T, dT/ds, K1, dK1/ds, H1, dH1/ds, H2, dH2/ds]`` (each
#: at the grid points ``s_i = sqrt(x_i) = i / 2048``, dense near x = 0 where T(x) is steepest):
#: the bubble temperature, the light component's K-value (``y = K1 x``) and the pure
#: components' vapour enthalpies at the bubble temperature.  Its cubic Hermite interpolant is
#: within 2e-11 K of the bubble temperature and 2e-13 of the vapour composition for
#: ethanol/water, closer than the Newton iteration it replaces is asked to be (4e-10 K).
GUESS_SIZE = 1 + 8 * GUESS_N
#: Length of a packed vector with its table.
N_MIX_TABLE = N_MIX_PARAMS + GUESS_SIZE

#: Enthalpy reference temperature [K]: liquid at 25 degC has zero enthalpy.
T_REF = 298.15


@configuration("mixture")
class Mixture:
    """A binary mixture: the more volatile component (1), the other (2) and their Wilson
    parameters."""

    light: Annotated[Component, setting("the more volatile component (1): [mixture.light]")]
    heavy: Annotated[Component, setting("the other component (2): [mixture.heavy]")]
    wilson: Annotated[WilsonParameters, setting("the Wilson interaction energies: [mixture.wilson]")]

    def __post_init__(self) -> None:
        if not self.light.t_boil < self.heavy.t_boil:
            raise ValueError(f"Mixture: the light component {self.light.name!r} boils at {self.light.t_boil} K, not below "
                             f"the heavy {self.heavy.name!r} at {self.heavy.t_boil} K; component 1 (light) must be "
                             "the more volatile (light and heavy swapped?)")

    @property
    def volume_ratio(self) -> float:
        """``V2/V1`` used in the Wilson equation [-]."""
        if self.wilson.volume_ratio is not None:
            return self.wilson.volume_ratio
        return self.heavy.molar_volume / self.light.molar_volume

    def with_wilson(self, wilson: WilsonParameters) -> "Mixture":
        """The same components with other Wilson parameters."""
        return Mixture(self.light, self.heavy, wilson)

    def packed(self) -> np.ndarray:
        """Constants packed in one float array for the compiled kernels (indices ``I*``); with a
        table of bubble points at one pressure after them:
        :func:`batchstill.thermo.tables.packed_with_table`."""
        p = np.zeros(N_MIX_PARAMS)
        c1, c2 = self.light, self.heavy
        p[IA1], p[IB1], p[IC1] = c1.antoine_a, c1.antoine_b, c1.antoine_c
        p[IA2], p[IB2], p[IC2] = c2.antoine_a, c2.antoine_b, c2.antoine_c
        r21 = self.volume_ratio
        p[IR21], p[IR12] = r21, 1.0 / r21
        p[IW12], p[IW21] = self.wilson.a12 / R_CAL, self.wilson.a21 / R_CAL
        p[IV1], p[IV2] = c1.molar_volume * 1e-6, c2.molar_volume * 1e-6
        p[ICP1], p[ICP2] = c1.cp_liquid * 1e-3, c2.cp_liquid * 1e-3
        p[IH1], p[IH2] = c1.dh_vap_nbp, c2.dh_vap_nbp
        p[ITB1], p[ITB2] = c1.t_boil, c2.t_boil
        p[ITC1], p[ITC2] = c1.t_crit, c2.t_crit
        p[ITREF] = T_REF
        return p


# --------------------------------------------------------------------------------------------
# Ethanol / water
# --------------------------------------------------------------------------------------------
_SVA = ("Smith, Van Ness & Abbott, Introduction to Chemical Engineering Thermodynamics, "
        "7th ed., Table B.2")
_CRC = "CRC Handbook of Chemistry and Physics, 95th ed. (2014)"

ETHANOL = Component(
    name="ethanol",
    antoine_a=16.8958, antoine_b=3795.17, antoine_c=230.918,
    molar_volume=58.68, cp_liquid=112.3, dh_vap_nbp=38.56, t_boil=351.44, t_crit=513.9,
    sources={"antoine": _SVA, "molar_volume": "Gmehling et al., DECHEMA VLE Data Collection "
             "(Wilson volumes, 25 degC)", "cp_liquid": _CRC + ", 298 K",
             "dh_vap_nbp": _CRC, "t_boil": _CRC, "t_crit": _CRC},
)

WATER = Component(
    name="water",
    antoine_a=16.3872, antoine_b=3885.70, antoine_c=230.170,
    molar_volume=18.07, cp_liquid=75.3, dh_vap_nbp=40.65, t_boil=373.12, t_crit=647.1,
    sources={"antoine": _SVA, "molar_volume": "Gmehling et al., DECHEMA VLE Data Collection "
             "(Wilson volumes, 25 degC)", "cp_liquid": _CRC + ", 298 K",
             "dh_vap_nbp": _CRC, "t_boil": _CRC, "t_crit": _CRC},
)

#: ChemSep Wilson set as shipped with the ``thermo`` package (azeotrope near x = 0.875).
WILSON_CHEMSEP = WilsonParameters(
    a12=382.30, a21=955.45, volume_ratio=0.30822,
    source="ChemSep binary interaction data (as shipped with the thermo package)",
)

#: Wilson set fitted by :func:`batchstill.thermo.fit.fit_wilson` to the Perry (1963) 1 atm table
#: (``data/ethanol_water_vle_1atm_perry.csv``), least squares on bubble T [K] and y (scales 1 K
#: and 0.01), Wilson volumes from the components.  Re-fitted and compared in the tests.
WILSON_FITTED = WilsonParameters(
    a12=384.3645, a21=928.5202, volume_ratio=None,
    source="fitted to Perry's Chemical Engineers' Handbook (1963) p. 13-5, 1 atm",
)

ETHANOL_WATER = Mixture(ETHANOL, WATER, WILSON_FITTED)
ETHANOL_WATER_CHEMSEP = Mixture(ETHANOL, WATER, WILSON_CHEMSEP)

WILSON_SETS = {"fitted": ETHANOL_WATER, "chemsep": ETHANOL_WATER_CHEMSEP}


def ethanol_water(wilson: str = "fitted") -> Mixture:
    """The ethanol/water mixture with the named Wilson set (``"fitted"`` or ``"chemsep"``).

    Parameters
    ----------
    wilson : {"fitted", "chemsep"}
        The Wilson set: fitted to Perry's 1 atm table, or ChemSep's.

    Returns
    -------
    Mixture
        Ethanol (light) and water (heavy) with that set.
    """
    try:
        return WILSON_SETS[wilson]
    except KeyError:
        raise ValueError(f"wilson = {wilson!r} is not one of {sorted(WILSON_SETS)}") from None
