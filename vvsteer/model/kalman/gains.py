"""Steady-state Kalman gain K_f by three routes: the DARE (scipy), the flat-prior limit (Eqs. 2–3) and
filterpy iteration, plus the filterpy adapter ``make_filterpy``."""
from __future__ import annotations

import math

import numpy as np
from scipy.linalg import solve_discrete_are

from .design import InternalModel

__all__ = ["estimator_gain", "filterpy_gain", "flat_prior_gain", "make_filterpy", "steady_state_gain"]


def steady_state_gain(F, H, Q, R):
    """Steady-state Kalman gain K_f = P⁻Hᵀ(HP⁻Hᵀ + R)⁻¹, P⁻ from the DARE P = F(P − PHᵀ(HPHᵀ+R)⁻¹HP)Fᵀ + Q.

    Returns (K_f, P⁻) with P⁻ the a-priori (predicted) covariance.
    """
    P = solve_discrete_are(np.asarray(F).T, np.asarray(H).T, Q, R)
    P = 0.5 * (P + P.T)
    S = H @ P @ H.T + R
    return np.linalg.solve(S, H @ P).T, P


def flat_prior_gain(G, H, R):
    """The σ_u → ∞ limit of K_f for the 2-state model: the r-row is w = (hᵀR⁻¹h)⁻¹hᵀR⁻¹ (Eqs. 2–3).

    h = H[:, 1] = [1, α̂]; the v_y row follows the direction of the disturbance, G/G_r.
    """
    h = np.asarray(H)[:, 1]
    Ri = np.linalg.inv(R)
    w = (h @ Ri) / (h @ Ri @ h)
    return np.outer(np.asarray(G)[:2] / G[1], w)


def filterpy_gain(model: InternalModel, tol: float = 1e-13, max_steps: int = 200000, P0=None):
    """Steady-state gain by iterating ``filterpy.kalman.KalmanFilter`` predict/update to convergence.

    Starts from P₀ = Q (the start state is known up to one step of disturbance) unless P0 is given.
    Returns (K_f, P⁻, n_steps). The gain sequence does not depend on the data, so z = 0 is used.
    """
    kf = make_filterpy(model, P0=model.Q.copy() if P0 is None else P0)
    K_prev = None
    z = np.zeros((model.H.shape[0], 1))
    for i in range(max_steps):
        kf.predict(u=np.zeros((1, 1)))
        P_prior = kf.P.copy()
        kf.update(z)
        if K_prev is not None and np.max(np.abs(kf.K - K_prev)) < tol:
            return kf.K.copy(), P_prior, i + 1
        K_prev = kf.K.copy()
    raise ValueError(f"the filterpy Kalman gain did not converge within {max_steps} steps")


def estimator_gain(model: InternalModel, opts: dict):
    """K_f of the model by the configured route: flat prior, DARE (``numpy``) or filterpy iteration."""
    if math.isinf(opts["sigma_u_deg"]):
        return flat_prior_gain(model.G, model.H, model.R)
    if opts["backend"] == "filterpy":
        return filterpy_gain(model)[0]
    return steady_state_gain(model.F, model.H, model.Q, model.R)[0]


def make_filterpy(model: InternalModel, x0=None, P0=None):
    """A ``filterpy.kalman.KalmanFilter`` for the model, with B = G set (the efference copy).

    Without ``kf.B``, filterpy's ``predict(u)`` silently ignores u. P0 defaults to the
    DARE prior covariance, so the filter starts at steady state.
    """
    from filterpy.kalman import KalmanFilter

    n = model.F.shape[0]
    kf = KalmanFilter(dim_x=n, dim_z=model.H.shape[0], dim_u=1)
    kf.F = model.F.copy()
    kf.B = model.G.reshape(n, 1).copy()
    kf.H = model.H.copy()
    kf.Q = model.Q.copy()
    kf.R = model.R.copy()
    kf.x = np.zeros((n, 1)) if x0 is None else np.asarray(x0, float).reshape(n, 1)
    kf.P = steady_state_gain(model.F, model.H, model.Q, model.R)[1] if P0 is None else np.array(P0, float)
    return kf
