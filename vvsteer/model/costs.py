"""Costs (paper Eq. 5 and Eq. 6; spec §8)."""
from __future__ import annotations

import numpy as np


def J_path(y_m, y_star_m):
    """J_path = (1/N) Σ_k (y_k − y*_k)²  [m²]."""
    e = np.asarray(y_m, float) - np.asarray(y_star_m, float)
    return float(np.mean(e * e))


def J_steer_intermittent(amplitudes_rad, T_s):
    """J_steer = (1/T) Σ_j g_j²  [rad²/s] over the adjustment amplitudes g_j."""
    g = np.asarray(amplitudes_rad, float)
    return float(np.sum(g * g) / T_s)


def J_steer_continuous(delta_dot_rad_s, T_s, dt_s, sum_mode="samples"):
    """Eq. 6: J_steer = (1/T) Σ_i δ̇_i² [rad²/s³] (``samples``), or mean(δ̇²) (``time_average``)."""
    d = np.asarray(delta_dot_rad_s, float)
    if sum_mode == "samples":
        return float(np.sum(d * d) / T_s)
    return float(np.sum(d * d) * dt_s / T_s)


def J_tot(J_path_m2, J_steer, k_path, k_steer):
    """J_tot = k_path J_path + k_steer J_steer."""
    return k_path * np.asarray(J_path_m2) + k_steer * np.asarray(J_steer)
