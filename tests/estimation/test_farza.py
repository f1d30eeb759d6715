"""The Farza adaptive observer (batchstill.estimation.farza): the paper's eqs. 8 and 9, stability, convergence."""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from batchstill.estimation import FarzaObserver, affine_flow, lyapunov_S


def test_lyapunov_solution_and_gain_are_the_papers_eqs_8_and_9(rng):
    n, alpha = 2, 3.0
    S = lyapunov_S(alpha, n)
    I = np.eye(n)
    closed = np.block([[I / alpha, -I / alpha**2], [-I / alpha**2, 2 * I / alpha**3]])
    assert np.allclose(S, closed)
    F = rng.normal(size=(n, n)) + 3 * np.eye(n)
    obs = FarzaObserver(n, f=lambda y, u, d: F, g1=lambda y, u, d: np.zeros(n), alpha=alpha)
    Gamma = np.block([[I, np.zeros((n, n))], [np.zeros((n, n)), F]])
    C = np.hstack([I, np.zeros((n, n))])
    K = np.linalg.inv(Gamma) @ np.linalg.inv(S) @ C.T  # Gamma^-1 S^-1 C^T
    assert np.allclose(obs.gain(np.zeros(n)), K)
    assert np.allclose(K, np.vstack([2 * alpha * I, alpha**2 * np.linalg.inv(F)]))


@pytest.mark.parametrize("n", [2, 3, 4])
def test_affine_flow_is_exact(rng, n):
    A = rng.normal(size=(n, n)) - 2 * np.eye(n)
    b0, b1, z0, h = rng.normal(size=n), rng.normal(size=n), rng.normal(size=n), 0.3
    ref = solve_ivp(lambda t, z: A @ z + b0 + (b1 - b0) * t / h, (0, h), z0, method="Radau",
                    rtol=1e-12, atol=1e-14).y[:, -1]
    assert np.allclose(affine_flow(A, b0, z0, h, b_end=b1), ref, rtol=1e-9, atol=1e-11)
    ref0 = solve_ivp(lambda t, z: A @ z + b0, (0, h), z0, method="Radau", rtol=1e-12, atol=1e-14).y[:, -1]
    assert np.allclose(affine_flow(A, b0, z0, h), ref0, rtol=1e-9, atol=1e-11)


def test_step_is_stable_at_the_papers_gains_where_euler_is_not():
    # subsystem 1 at the paper's gains, m_D = 900 mol: eigenvalues -6.4 and -393.6 per minute
    obs = FarzaObserver(1, f=lambda y, u, d: [[1 / 900.0]], g1=lambda y, u, d: [-128 * y[0] / 900.0],
                        alpha=200.0, alpha_theta=50.0)
    A, b = obs.linear_system([0.87])
    assert np.max(np.abs(np.linalg.eigvals(np.eye(2) + 0.1 * A))) > 1  # explicit Euler diverges
    z = np.array([0.5, 80.0])
    for _ in range(100):
        z = obs.step(z, [0.87], h=0.1)
    # converges to the stationary estimate: x^ = y and theta^ = (R + D) x
    assert z[0] == pytest.approx(0.87, abs=1e-9)
    assert z[1] == pytest.approx(128 * 0.87, rel=1e-9)


def test_observer_converges_exponentially_on_a_linear_in_parameters_system():
    # x' = f theta + g1(u), theta constant, u(t) = sin t; exact x known in closed form
    f = np.diag([2.0, -1.0])
    theta = np.array([0.7, -1.3])

    def x_true(t):
        return np.array([1.0, 2.0]) + f @ theta * t + np.array([1 - np.cos(t), 0.5 * np.sin(t)])

    def g1(y, u, d):
        return np.array([np.sin(u), 0.5 * np.cos(u)])

    alpha = 4.0
    obs = FarzaObserver(2, f=lambda y, u, d: f, g1=g1, alpha=alpha)
    # integrate the continuous observer densely (the exponential-rate property is continuous-time)
    sol = solve_ivp(lambda t, z: obs.rhs(z, x_true(t), t, None), (0, 6), np.array([1.0, 2.0, 0.0, 0.0]),
                    rtol=1e-11, atol=1e-12, dense_output=True, method="Radau")
    ts = np.linspace(0.5, 6, 12)
    err = np.array([np.linalg.norm(sol.sol(t)[2:] - theta) for t in ts])
    # the error of e'' + 2 a e' + a^2 e = 0 decays like (c0 + c1 t) exp(-a t)
    assert np.all(err <= 10 * (1 + ts) * np.exp(-alpha * ts) + 1e-8)
    rate = -np.polyfit(ts[4:], np.log(err[4:] / (1 + ts[4:])), 1)[0]
    assert rate == pytest.approx(alpha, rel=0.15)


def test_first_order_hold_tracks_a_ramp_that_zero_order_hold_cannot():
    # x' = theta (f = 1, g1 = 0): with x ramping at theta = 0.05, the held-measurement (ZOH)
    # observer relaxes towards theta = 0 within each sample, the FOH one recovers 0.05
    obs = FarzaObserver(1, f=lambda y, u, d: [[1.0]], g1=lambda y, u, d: [0.0], alpha=30.0, alpha_theta=60.0)
    h = 0.1
    zf = np.array([0.0, 0.0])
    zz = np.array([0.0, 0.0])
    for k in range(200):
        y0, y1 = 0.05 * k * h, 0.05 * (k + 1) * h
        zf = obs.step(zf, [y0], h=h, end=([y1], None, None))
        zz = obs.step(zz, [y1], h=h)
    assert zf[1] == pytest.approx(0.05, rel=1e-6)
    assert abs(zz[1] - 0.05) > 0.01


@pytest.mark.parametrize("alpha", [1e-30, 5e-324, [1.0, 1e-9]])
def test_a_gain_below_the_least_solved_one_is_refused_naming_it(alpha):
    # far below 1e-6 1/min a numerical solution of eq. 8 is wrong by orders of magnitude
    n = 2 if isinstance(alpha, list) else 1
    with pytest.raises(ValueError, match=r"^alpha = .* must be at least 1e-06 \[1/min\]"):
        FarzaObserver(n, f=lambda y, u, d: np.eye(n), g1=lambda y, u, d: np.zeros(n), alpha=alpha)


def test_the_least_gain_is_solved_to_machine_precision():
    import warnings

    from batchstill.estimation.farza import MIN_GAIN

    with warnings.catch_warnings():
        warnings.simplefilter("error")  # scipy's warning about the Lyapunov equation is an error
        obs = FarzaObserver(1, f=lambda y, u, d: 1.0, g1=lambda y, u, d: 0.0, alpha=MIN_GAIN)
    assert obs.gain(np.zeros(1)).ravel() == pytest.approx([2 * MIN_GAIN, MIN_GAIN**2], rel=1e-15)
