"""Vapour-liquid equilibrium of a binary mixture, vectorised numpy (the reference path).

Antoine vapour pressure, Wilson activity coefficients, ideal vapour (modified Raoult:
``y_i P = x_i gamma_i P_i^s(T)``), bubble point with analytic derivatives.  The compiled
kernels in :mod:`batchstill.thermo.kernels` implement the same equations and are tested
against these functions.

Temperatures in K, pressures in Pa, ``x`` and ``y`` mole fractions of the light component.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from .mixture import R_CAL, T0_C, Component, Mixture


def vapor_pressure(component: Component, T):
    """Antoine vapour pressure [Pa].

    ``ln(P/kPa) = A - B / (T/degC + C)`` (Smith, Van Ness & Abbott, Table B.2).

    >>> from batchstill.thermo.mixture import WATER
    >>> round(float(vapor_pressure(WATER, 373.15)) / 1000, 2)
    101.33
    """
    T = np.asarray(T, dtype=float)
    return 1000.0 * np.exp(component.antoine_a - component.antoine_b / (T - T0_C + component.antoine_c))


def dln_vapor_pressure_dT(component: Component, T):
    """``d ln P^s / dT`` [1/K]."""
    T = np.asarray(T, dtype=float)
    return component.antoine_b / (T - T0_C + component.antoine_c) ** 2


def _numbers(name: str, value) -> np.ndarray:
    """``value`` as an array of floats, or ``ValueError`` naming ``name``."""
    try:
        return np.asarray(value, dtype=float)
    except (TypeError, ValueError, OverflowError):
        raise ValueError(f"bubble_point: {name} = {value!r:.60} must be a number or an array of numbers") from None


def saturation_temperature(component: Component, P):
    """Inverse Antoine: temperature [K] at which the pure component boils at ``P`` [Pa]."""
    P = np.asarray(P, dtype=float)
    return component.antoine_b / (component.antoine_a - np.log(P / 1000.0)) - component.antoine_c + T0_C


def wilson_lambdas(mixture: Mixture, T):
    """Wilson ``Lambda12, Lambda21`` [-] at ``T`` [K]."""
    T = np.asarray(T, dtype=float)
    r21 = mixture.volume_ratio
    l12 = r21 * np.exp(-mixture.wilson.a12 / (R_CAL * T))
    l21 = (1.0 / r21) * np.exp(-mixture.wilson.a21 / (R_CAL * T))
    return l12, l21


def wilson_gammas(mixture: Mixture, x, T):
    """Wilson activity coefficients ``(gamma1, gamma2)`` [-] (Wilson 1964).

    ``ln g1 = -ln(x1 + L12 x2) + x2 D``, ``ln g2 = -ln(x2 + L21 x1) - x1 D`` with
    ``D = L12/(x1 + L12 x2) - L21/(x2 + L21 x1)``.
    """
    lg1, lg2 = _ln_gammas(mixture, np.asarray(x, dtype=float), np.asarray(T, dtype=float))[:2]
    return np.exp(lg1), np.exp(lg2)


def _ln_gammas(mixture: Mixture, x, T):
    """ln gammas with their derivatives in x (total, x2 = 1 - x) and in T."""
    x1, x2 = x, 1.0 - x
    l12, l21 = wilson_lambdas(mixture, T)
    s1 = x1 + l12 * x2
    s2 = x2 + l21 * x1
    d = l12 / s1 - l21 / s2
    lg1 = -np.log(s1) + x2 * d
    lg2 = -np.log(s2) - x1 * d
    dd_dx = -l12 * (1.0 - l12) / s1**2 + l21 * (l21 - 1.0) / s2**2
    lg1_x = -(1.0 - l12) / s1 - d + x2 * dd_dx
    lg2_x = -(l21 - 1.0) / s2 - d - x1 * dd_dx
    # dLambda/dT = Lambda * a / (R T^2)
    dl12 = l12 * mixture.wilson.a12 / (R_CAL * T**2)
    dl21 = l21 * mixture.wilson.a21 / (R_CAL * T**2)
    lg1_t = (-x2 / s1 + x1 * x2 / s1**2) * dl12 + (-x2 * x2 / s2**2) * dl21
    lg2_t = (-x1 * x1 / s1**2) * dl12 + (-x1 / s2 + x1 * x2 / s2**2) * dl21
    return lg1, lg2, lg1_x, lg2_x, lg1_t, lg2_t


@dataclass(frozen=True)
class BubblePoint:
    """Bubble point of a liquid and its derivatives at fixed pressure.

    Attributes
    ----------
    T : ndarray
        Bubble temperature [K].
    y : ndarray
        Equilibrium vapour mole fraction of the light component [-].
    dT_dx, dy_dx : ndarray
        Derivatives along the liquid composition at fixed P [K, -].
    dT_dP : ndarray
        Derivative of T along pressure at fixed x [K/Pa].
    K1 : ndarray
        K-value of the light component ``y/x = gamma1 P1s / P`` [-].
    iterations : int
        Newton iterations used.
    """

    T: np.ndarray
    y: np.ndarray
    dT_dx: np.ndarray
    dy_dx: np.ndarray
    dT_dP: np.ndarray
    K1: np.ndarray
    iterations: int


def bubble_point(mixture: Mixture, x, P, *, T_guess=None, tol: float = 1e-11,
                 max_iter: int = 50) -> BubblePoint:
    """Bubble temperature and vapour composition of liquid ``x`` at pressure ``P`` [Pa].

    Newton's method on ``g(T) = ln(sum_i x_i gamma_i P_i^s) - ln P``, which is nearly linear in
    ``1/T``; it starts from the mole-fraction average of the pure boiling points and converges
    in 3 to 5 iterations for every ``x`` in [0, 1].

    >>> from batchstill.thermo.mixture import ethanol_water
    >>> bp = bubble_point(ethanol_water(), [0.0, 1.0], 101325.0)
    >>> [round(float(t) - 273.15, 2) for t in bp.T]
    [100.0, 78.2]

    Parameters
    ----------
    mixture : Mixture
        The binary.
    x : float or array_like
        Liquid mole fraction of the light component [-], in [0, 1].
    P : float or array_like
        Pressure [Pa].
    T_guess : float or array_like, optional
        Where Newton starts [K].
    tol : float
        Convergence on the temperature [K].
    max_iter : int
        Newton iterations at most.

    Returns
    -------
    BubblePoint
        The temperature, the vapour composition and their derivatives.
    """
    x = _numbers("x", x)
    bad = ~((x >= -1e-9) & (x <= 1.0 + 1e-9))
    if np.any(bad):
        raise ValueError(f"bubble_point: x = {float(x[bad].ravel()[0])!r} is outside the allowed range [0, 1]")
    x = np.clip(x, 0.0, 1.0)
    try:
        P = np.broadcast_to(_numbers("P", P), x.shape)
    except ValueError as err:
        if str(err).startswith("bubble_point"):
            raise
        raise ValueError(f"bubble_point: P = {P!r:.60} must be one pressure or one for each x {x.shape}") from None
    bad = ~((P > 0.0) & np.isfinite(P))
    if np.any(bad):
        raise ValueError(f"bubble_point: P = {float(P[bad].ravel()[0])!r} Pa must be a positive finite pressure")
    c1, c2 = mixture.light, mixture.heavy
    for c in (c1, c2):  # past the asymptote of its Antoine equation the branch is another
        beyond = ~(c.antoine_a - np.log(P / 1000.0) > 0.0)
        if np.any(beyond):
            raise ValueError(f"bubble_point: P = {float(P[beyond].ravel()[0])!r} Pa is beyond {c.name}'s Antoine "
                             "equation (it gives no boiling temperature there)")
    if T_guess is None:
        T = x * saturation_temperature(c1, P) + (1.0 - x) * saturation_temperature(c2, P)
    else:
        T = np.broadcast_to(np.asarray(T_guess, dtype=float), x.shape).copy()
    lnP = np.log(P)
    for it in range(1, max_iter + 1):
        lg1, lg2, _, _, lg1_t, lg2_t = _ln_gammas(mixture, x, T)
        p1 = vapor_pressure(c1, T)
        p2 = vapor_pressure(c2, T)
        a1 = x * np.exp(lg1) * p1
        a2 = (1.0 - x) * np.exp(lg2) * p2
        s = a1 + a2
        g = np.log(s) - lnP
        gt = (a1 * (lg1_t + dln_vapor_pressure_dT(c1, T)) + a2 * (lg2_t + dln_vapor_pressure_dT(c2, T))) / s
        step = g / gt
        T = T - step
        if np.all(np.abs(step) < tol * T):
            break
    else:
        raise RuntimeError("bubble point did not converge")
    lg1, lg2, lg1_x, lg2_x, lg1_t, lg2_t = _ln_gammas(mixture, x, T)
    g1, g2 = np.exp(lg1), np.exp(lg2)
    p1, p2 = vapor_pressure(c1, T), vapor_pressure(c2, T)
    s = x * g1 * p1 + (1.0 - x) * g2 * p2
    dlp1, dlp2 = dln_vapor_pressure_dT(c1, T), dln_vapor_pressure_dT(c2, T)
    gt = (x * g1 * p1 * (lg1_t + dlp1) + (1.0 - x) * g2 * p2 * (lg2_t + dlp2)) / s
    gx = (g1 * p1 * (1.0 + x * lg1_x) - g2 * p2 * (1.0 - (1.0 - x) * lg2_x)) / s
    dT_dx = -gx / gt
    K1 = g1 * p1 / s
    y = x * K1
    dy_dx = K1 * (1.0 + x * (lg1_x + (lg1_t + dlp1) * dT_dx))
    dT_dP = 1.0 / (P * gt)
    return BubblePoint(T=T, y=y, dT_dx=dT_dx, dy_dx=dy_dx, dT_dP=dT_dP, K1=K1, iterations=it)


def check_mixture(mixture: Mixture, P: float) -> None:
    """Raise ``ValueError`` unless the mixture's bubble point is physical at ``P`` [Pa]: finite,
    in (150, 1000) K and below both critical temperatures (where the Watson latent heats vanish)
    for x = 0, 0.5 and 1.  A pair that passed is remembered (a configuration is checked where it
    is read, where its column is made and where its scenario is: three times a sweep's run).

    Parameters
    ----------
    mixture : Mixture
        The binary.
    P : float
        Pressure [Pa].
    """
    _passed(mixture, float(P))


def _check_mixture(mixture: Mixture, P: float) -> bool:
    t_max = min(mixture.light.t_crit, mixture.heavy.t_crit)
    for x in (0.0, 0.5, 1.0):
        try:
            with np.errstate(all="ignore"):
                T = float(bubble_point(mixture, x, P).T)
        except (RuntimeError, FloatingPointError, ZeroDivisionError, OverflowError, ValueError):
            T = float("nan")
        if not (np.isfinite(T) and 150.0 < T < t_max):
            raise ValueError(
                f"mixture: the bubble point of x = {x} at {P:.0f} Pa is T = {T:.1f} K, outside "
                f"(150 K, {t_max:.1f} K) (the lower critical temperature): check the Antoine, "
                "Wilson and critical constants, or the pressure")
    return True


#: the (mixture, pressure) pairs that passed :func:`check_mixture` (a failure raises, so is not kept)
_passed = functools.lru_cache(maxsize=256)(_check_mixture)


def azeotrope(mixture: Mixture, P: float = 101325.0, bracket=(0.3, 0.9999)):
    """Minimum-boiling azeotrope ``(x_az, T_az)`` at ``P`` [Pa], or ``None`` if there is none.

    Root of ``y(x) - x`` inside ``bracket``.

    Parameters
    ----------
    mixture : Mixture
        The binary.
    P : float
        Pressure [Pa].
    bracket : tuple of float
        Where to look for the root [-].

    Returns
    -------
    tuple of float or None
        ``(x_az [-], T_az [K])``, or None.
    """
    from scipy.optimize import brentq

    def f(x):
        return float(bubble_point(mixture, x, P).y - x)

    lo, hi = bracket
    if f(lo) * f(hi) > 0:
        return None
    x_az = brentq(f, lo, hi, xtol=1e-12)
    return x_az, float(bubble_point(mixture, x_az, P).T)


# ---------------------------------------------------------------------------------------------
# Enthalpies (algebraic, paper section 3)
# ---------------------------------------------------------------------------------------------

def heat_of_vaporization(component: Component, T):
    """Watson correlation ``dH(T) = dH_nb ((Tc - T)/(Tc - Tb))^0.38`` [kJ/mol].

    Watson, Ind. Eng. Chem. 35 (1943) 398; exponent 0.38 as in Poling, Prausnitz & O'Connell,
    The Properties of Gases and Liquids, 5th ed., eq. 7-12.1.
    """
    T = np.asarray(T, dtype=float)
    tr = np.clip((component.t_crit - T) / (component.t_crit - component.t_boil), 0.0, None)
    return component.dh_vap_nbp * tr**0.38


def liquid_enthalpy(mixture: Mixture, x, T, T_ref: float = 298.15):
    """Liquid molar enthalpy ``h = sum x_i Cp_L,i (T - T_ref)`` [kJ/mol] (ideal mixing)."""
    x = np.asarray(x, dtype=float)
    T = np.asarray(T, dtype=float)
    cp = x * mixture.light.cp_liquid + (1.0 - x) * mixture.heavy.cp_liquid
    return cp * 1e-3 * (T - T_ref)


def vapor_enthalpy(mixture: Mixture, y, T, T_ref: float = 298.15):
    """Vapour molar enthalpy ``H = sum y_i [Cp_L,i (T - T_ref) + dHvap_i(T)]`` [kJ/mol]."""
    y = np.asarray(y, dtype=float)
    T = np.asarray(T, dtype=float)
    h1 = mixture.light.cp_liquid * 1e-3 * (T - T_ref) + heat_of_vaporization(mixture.light, T)
    h2 = mixture.heavy.cp_liquid * 1e-3 * (T - T_ref) + heat_of_vaporization(mixture.heavy, T)
    return y * h1 + (1.0 - y) * h2


def liquid_molar_volume(mixture: Mixture, x):
    """Liquid molar volume by ideal mixing ``v = x V1 + (1 - x) V2`` [m3/mol]."""
    x = np.asarray(x, dtype=float)
    return (x * mixture.light.molar_volume + (1.0 - x) * mixture.heavy.molar_volume) * 1e-6
