"""The high-gain adaptive observer of Farza, Busawon & Hammouri (1998), paper eqs. 5-9.

For systems of the form (paper eqs. 1, 5, 6)::

    dx/dt     = f(y, u, d) theta + g1(u, y, d),      y = x  (all x measured)
    dtheta/dt = g2(u, y, d) + eps

with ``x, theta`` in R^n and ``f`` an invertible n x n matrix, the observer (eq. 7) is::

    dx^/dt     = f(y) theta^ + g1 - 2 alpha (x^ - y)
    dtheta^/dt = g2 - alpha^2 f(y)^-1 (x^ - y)

i.e. the gain ``Gamma^-1 S^-1 C^T = [2 alpha I; alpha^2 f^-1]`` (eq. 9) where ``S`` solves the
Lyapunov equation ``alpha S + B^T S + S B - C^T C = 0`` (eq. 8).  For eps = 0 the error
decays exponentially: each channel obeys ``e'' + 2 alpha e' + alpha^2 e = 0``.

The paper tunes the two entries of the gain separately (``alpha1 .. alpha4``); this class
accepts a per-channel ``alpha`` (x correction, ``2 alpha``) and ``alpha_theta`` (theta
correction, ``alpha_theta^2``), both defaulting to a single ``alpha``.

Integration: the observer is stiff at high gains (explicit Euler at 0.1 min is unstable at the
paper's alpha = 200 /min).  Over a sample the observer is linear in (x^, theta^); with the
matrix frozen and the forcing held (zero-order hold) or linear in time between two
measurements (first-order hold), :meth:`step` integrates it *exactly* by the matrix
exponential: unconditionally stable for any gain and any sample time.
"""

from __future__ import annotations

import math
from typing import Callable

import numpy as np
from scipy.linalg import expm, solve_continuous_lyapunov

from ..validation import is_integer

#: The least observer gain alpha [1/min] (a time constant of 1e6 min): far below it a numerical
#: solution of eq. 8 loses its digits (at 1e-30 the gain is 1e14 times too large).
MIN_GAIN = 1e-6


def lyapunov_S(alpha: float, n: int = 1) -> np.ndarray:
    """Solution ``S`` of ``alpha S + B^T S + S B - C^T C = 0`` (paper eq. 8), 2n x 2n.

    Closed form: ``S = [[I/alpha, -I/alpha^2], [-I/alpha^2, 2 I/alpha^3]]``.
    """
    if not alpha > 0:
        raise ValueError(f"alpha = {alpha!r} must be positive [1/min]")
    I = np.eye(n)
    Z = np.zeros((n, n))
    B = np.block([[Z, I], [Z, Z]])
    C = np.hstack([I, Z])
    # alpha S + B^T S + S B = C^T C  <=>  (B^T + alpha/2 I) S + S (B + alpha/2 I) = C^T C
    A = B.T + 0.5 * alpha * np.eye(2 * n)
    return solve_continuous_lyapunov(A, C.T @ C)


def affine_flow(A: np.ndarray, b: np.ndarray, z0: np.ndarray, h: float,
                b_end: np.ndarray | None = None) -> np.ndarray:
    """Exact solution at ``h`` of ``z' = A z + b(t)`` from ``z0``, A constant and ``b`` constant
    (``b_end`` None) or varying linearly from ``b`` at 0 to ``b_end`` at ``h``.

    2 x 2 systems use the closed-form exponential (eigenvalues real, double or complex); larger
    ones the matrix exponential of the augmented system ``[z, 1, t]``.
    """
    n = len(z0)
    slope = np.zeros(n) if b_end is None else (np.asarray(b_end, dtype=float) - b) / h
    if n == 2:
        out = _affine_flow_2(A, b, slope, z0, h)
        if out is not None:
            return out
    M = np.zeros((n + 2, n + 2))
    M[:n, :n] = A * h
    M[:n, n] = b * h
    M[:n, n + 1] = slope * h
    M[n + 1, n] = h  # d t / d s = h on s in [0, 1]
    E = expm(M)
    return E[:n, :n] @ z0 + E[:n, n]


def _affine_flow_2(A, b, slope, z0, h):
    """Closed form for 2 x 2 ``A``; None when ``A`` is singular (caller falls back)."""
    out = _flow2(A[0, 0], A[0, 1], A[1, 0], A[1, 1], b[0], b[1], slope[0], slope[1], z0[0], z0[1], h)
    return None if out is None else np.array(out)


def _flow2(a11, a12, a21, a22, b1, b2, s1, s2, z1, z2, h):
    """``z(h)`` of ``z' = A z + b + s t`` for 2 x 2 ``A``; None if singular (the compiled
    :func:`batchstill.estimation.kernels.flow2`, which the built-in ASE steps with too)."""
    from .kernels import flow2

    ok, x1, x2 = flow2(float(a11), float(a12), float(a21), float(a22), float(b1), float(b2), float(s1), float(s2),
                       float(z1), float(z2), float(h))
    return (x1, x2) if ok else None


def _scalar(v) -> float:
    """The single entry of a 1-element (possibly nested) sequence or array, or a number."""
    if type(v) is float:
        return v
    while isinstance(v, (list, tuple)):
        v = v[0]
    return float(v) if not isinstance(v, np.ndarray) else float(v.ravel()[0])


class FarzaObserver:
    """Adaptive observer for ``x' = f(y,u,d) theta + g1(u,y,d)``, ``theta' = g2(u,y,d)``.

    Parameters
    ----------
    n : int
        Dimension of x and of theta.
    f : callable ``(y, u, d) -> (n, n) array``
        The matrix multiplying theta; must be invertible along the trajectory.
    g1 : callable ``(y, u, d) -> (n,) array``
        The known part of dx/dt.
    g2 : callable ``(y, u, d) -> (n,) array`` or None
        The known part of dtheta/dt (zero if None, as in the paper).
    alpha : float or (n,) array
        Gain of the x correction ``2 alpha (x^ - y)`` [1/time].
    alpha_theta : float or (n,) array or None
        Gain of the theta correction ``alpha_theta^2 f^-1 (x^ - y)``; ``None`` = ``alpha``
        (the single-parameter observer of eq. 9).
    """

    def __init__(self, n: int, f: Callable, g1: Callable, g2: Callable | None = None, *,
                 alpha, alpha_theta=None):
        if not (is_integer(n) and n >= 1):
            raise ValueError(f"n = {n!r} must be a positive integer")
        self.n = int(n)
        self.f, self.g1, self.g2 = f, g1, g2
        self.alpha = self._gain("alpha", alpha)
        if np.any(self.alpha < MIN_GAIN):
            raise ValueError(f"alpha = {alpha!r:.60} must be at least {MIN_GAIN:g} [1/min] (a time constant of at "
                             f"most {1 / MIN_GAIN:g} min)")
        self.alpha_theta = self.alpha.copy() if alpha_theta is None else self._gain("alpha_theta", alpha_theta)
        self._S_inv_CT = self._lyapunov_gain()

    def _gain(self, name, value):
        a = np.full(self.n, np.nan)  # refused below unless one or n positive numbers (not bools)
        given = np.asarray(value)
        if given.dtype.kind != "b":
            try:
                a = np.broadcast_to(given.astype(float), (self.n,)).copy()
            except (TypeError, ValueError, OverflowError):
                pass
        if not np.all(np.isfinite(a) & (a > 0)):
            raise ValueError(f"{name} = {value!r:.60} must be positive [1/min]: one number or {self.n}")
        return a

    def _terms(self, y, u, d):
        F = np.atleast_2d(np.asarray(self.f(y, u, d), dtype=float))
        g1 = np.atleast_1d(np.asarray(self.g1(y, u, d), dtype=float))
        g2 = np.zeros(self.n) if self.g2 is None else np.atleast_1d(np.asarray(self.g2(y, u, d), dtype=float))
        return F, g1, g2

    def _lyapunov_gain(self) -> np.ndarray:
        """``S^-1 C^T`` (2n x n) from the solution of eq. 8, channel by channel.

        Channel i solves the 2 x 2 Lyapunov equation with its own alpha_i, which gives
        ``[2 alpha_i; alpha_i^2]``; with ``alpha_theta`` set separately (the paper's tuning) the
        second entry becomes ``alpha_theta_i^2``.
        """
        n = self.n
        K = np.zeros((2 * n, n))
        for i in range(n):
            k = np.linalg.solve(lyapunov_S(float(self.alpha[i]), 1), np.array([1.0, 0.0]))
            K[i, i] = k[0]
            K[n + i, i] = k[1] * (self.alpha_theta[i] / self.alpha[i]) ** 2
        return K

    def gain(self, y, u=None, d=None, scale: float = 1.0) -> np.ndarray:
        """The observer gain ``Gamma(y)^-1 S^-1 C^T = [2 alpha I; alpha_theta^2 f(y)^-1]``
        (2n x n), paper eqs. 7-9; ``scale`` multiplies every alpha (a gain schedule)."""
        F = np.atleast_2d(np.asarray(self.f(y, u, d), dtype=float))
        n = self.n
        K = self._S_inv_CT.copy()
        K[:n] *= scale
        K[n:] *= scale * scale
        K[n:] = np.linalg.solve(F, K[n:])  # Gamma^-1 = blockdiag(I, f^-1)
        return K

    def linear_system(self, y, u=None, d=None, scale: float = 1.0):
        """``(A, b)`` of the observer ``z^' = A z^ + b`` with ``y, u, d`` held."""
        y = np.atleast_1d(np.asarray(y, dtype=float))
        F, g1, g2 = self._terms(y, u, d)
        return self._assemble(F, self.gain(y, u, d, scale), g1, g2, y)

    def _assemble(self, F, K, g1, g2, y):
        n = self.n
        A = np.zeros((2 * n, 2 * n))
        A[:n, n:] = F
        A[:, :n] -= K
        return A, np.concatenate([g1, g2]) + K @ y

    def _scalar_terms(self, y, u, d):
        return (_scalar(self.f(y, u, d)), _scalar(self.g1(y, u, d)),
                0.0 if self.g2 is None else _scalar(self.g2(y, u, d)))

    def _step_scalar(self, z, y, u, d, h, end, scale=1.0):
        """:meth:`step` for n = 1 in plain floats (same equations; the closed loop's hot path)."""
        ax = float(self._S_inv_CT[0, 0]) * scale  # 2 alpha
        at = float(self._S_inv_CT[1, 0]) * scale * scale  # alpha_theta^2
        y0 = _scalar(y)
        f0, g10, g20 = self._scalar_terms(y, u, d)
        if end is not None:
            f1, g11, g21 = self._scalar_terms(*end)
        if f0 == 0.0 or (end is not None and f1 == 0.0):
            raise ValueError("f(y) = 0: the observer's f must be invertible along the trajectory")
        if end is None:
            f, k2, y1, g11, g21 = f0, at / f0, y0, g10, g20
        else:
            y1 = _scalar(end[0])
            f, k2 = 0.5 * (f0 + f1), 0.5 * (at / f0 + at / f1)
        # A = [[-ax, f], [-k2, 0]], b = [g1 + ax y, g2 + k2 y]
        b10, b20 = g10 + ax * y0, g20 + k2 * y0
        b11, b21 = g11 + ax * y1, g21 + k2 * y1
        out = _flow2(-ax, f, -k2, 0.0, b10, b20, (b11 - b10) / h, (b21 - b20) / h,
                     float(z[0]), float(z[1]), h)
        return None if out is None else np.array(out)

    def rhs(self, z, y, u=None, d=None) -> np.ndarray:
        """``dz^/dt`` of the observer (eq. 7) at ``z^ = [x^, theta^]``."""
        A, b = self.linear_system(y, u, d)
        return A @ np.asarray(z, dtype=float) + b

    def step(self, z, y, u=None, d=None, h: float = 0.1, end=None, scale: float = 1.0) -> np.ndarray:
        """``z^`` after ``h``: exact, stable for any gain and any ``h``.

        With ``end`` None the data ``y, u, d`` are held over the step (zero-order hold).  With
        ``end = (y1, u1, d1)``, the data at the end of the step, the observer's forcing moves
        linearly from its value at the start to its value at the end (first-order hold; ``f``
        and the gain taken at their mean): a high-gain observer then follows a measured signal
        that changes within the step instead of relaxing towards the held value.  ``scale``
        multiplies every alpha over this step (a gain schedule, e.g. on the measurement noise).
        """
        if not h > 0:
            raise ValueError(f"h = {h!r} must be positive")
        if not (math.isfinite(scale) and scale > 0):
            raise ValueError(f"scale = {scale!r} must be positive")
        if self.n == 1:
            out = self._step_scalar(z, y, u, d, h, end, scale)
            if out is not None:
                return out
        z = np.asarray(z, dtype=float)
        if end is None:
            A, b = self.linear_system(y, u, d, scale)
            return affine_flow(A, b, z, h)
        # f and the gain frozen at their mean over the step (one gain in A and in b, so that the
        # large terms of K (x^ - y) cancel exactly); y and g1, g2 linear between the two ends
        y0 = np.atleast_1d(np.asarray(y, dtype=float))
        y1 = np.atleast_1d(np.asarray(end[0], dtype=float))
        F0, g10, g20 = self._terms(y0, u, d)
        F1, g11, g21 = self._terms(y1, end[1], end[2])
        K = 0.5 * (self.gain(y0, u, d, scale) + self.gain(y1, end[1], end[2], scale))
        A, b0 = self._assemble(0.5 * (F0 + F1), K, g10, g20, y0)
        b1 = np.concatenate([g11, g21]) + K @ y1
        return affine_flow(A, b0, z, h, b_end=b1)
