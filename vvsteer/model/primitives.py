"""Motor primitive Ġ, G and prediction primitive H (paper §2.1.2)."""
from __future__ import annotations

import numpy as np
from scipy.integrate import cumulative_trapezoid, trapezoid
from scipy.stats import norm

__all__ = ["motor_primitive", "motor_primitive_rate", "prediction_primitive", "yaw_rate_burst_response"]


def motor_primitive_rate(delta_T_s: float = 0.4, dt_s: float = 0.01) -> np.ndarray:
    """Ġ(τ), τ ∈ [0, ΔT] at Δt: a zero-floored Gaussian of σ_G = ΔT/4 centred at ΔT/2, unit area (1/s)."""
    tau = np.arange(int(round(delta_T_s / dt_s)) + 1) * dt_s
    sd = delta_T_s / 4.0
    num = np.maximum(0.0, norm.pdf(tau, delta_T_s / 2, sd) - norm.pdf(delta_T_s / 2, 0.0, sd))
    return num / trapezoid(num, tau)


def motor_primitive(delta_T_s: float = 0.4, dt_s: float = 0.01) -> np.ndarray:
    """G(τ) = ∫₀^τ Ġ (cumulative trapezoid); G(0) = 0, G(ΔT) = 1."""
    return cumulative_trapezoid(motor_primitive_rate(delta_T_s, dt_s), dx=dt_s, initial=0.0)


def yaw_rate_burst_response(F: np.ndarray, g: np.ndarray, G: np.ndarray, n_samples: int) -> np.ndarray:
    """r_G(t): yaw rate of the discretised vehicle q_i = F q_{i-1} + g δ_{i-1}, from rest, δ = G then 1."""
    delta = np.ones(n_samples)
    delta[: G.size] = G[:n_samples]
    q = np.zeros(F.shape[0])
    r = np.zeros(n_samples)
    for i in range(1, n_samples):
        q = F @ q + g * delta[i - 1]
        r[i] = q[1]
    return r


def prediction_primitive(F, g, delta_T_s=0.4, dt_s=0.01, H_duration_s=2.0, scale=1.0, persist=False) -> np.ndarray:
    """H(t) = 1 − scale·r_G(t)/r_G(T_H) on [0, T_H], with H(0) = H(T_H) = 0 (paper §2.1.2).

    ``scale`` = 1 for ``H_scaling="normalised"``; K·G_ss for ``"scaled_K_Gss"``. ``persist``
    (``"scaled_K_Gss_persist"``): H(T_H) keeps its value 1 − scale, which the kernels carry on for t > T_H.
    """
    n = int(round(H_duration_s / dt_s)) + 1
    r = yaw_rate_burst_response(F, g, motor_primitive(delta_T_s, dt_s), n)
    H = 1.0 - scale * r / r[-1]
    H[0] = 0.0
    if not persist:
        H[-1] = 0.0
    return H
