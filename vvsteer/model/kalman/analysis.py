"""Frequency-domain analysis of the perceived yaw rate: open-loop gain r̂/r and noise SD of r̂ for the
static cue integration and the Kalman estimator."""
from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np
from scipy.linalg import solve_discrete_lyapunov

from ..perception import per_sample_std
from ..vehicle import discretise, vehicle_from_config
from .design import two_cues_only
from .realise import estimator_matrices

if TYPE_CHECKING:
    from ..config import SteeringConfig

__all__ = ["estimate_noise_sd", "perceived_gain"]


def perceived_gain(config: SteeringConfig, alpha: float, omega_rad_s: float | None = None, prep=None,
                   ves_filter=None) -> complex:
    """Perceived yaw-rate gain g = r̂/r (complex) under open-loop sinusoidal steering at ω_rad_s.

    Default ω: the slalom frequency πv/D. z_vis = r, z_ves = α·V(z)·r with V the vestibular channel
    (``ves_filter`` (A, B, C, D); default: that of ``prep``, else none). Static cue integration gives
    W_vis + αW_ves V, i.e. (1+α)/2.
    """
    if ves_filter is None and prep is not None:
        ves_filter = prep.ves_filter
    if omega_rad_s is None:
        omega_rad_s = math.pi * config.speed_m_s / config.cone_spacing_m
    zc = np.exp(1j * omega_rad_s * config.dt_s)
    V = 1.0
    if ves_filter is not None and np.asarray(ves_filter[0]).size:
        A, B, C, D = (np.asarray(a, float) for a in ves_filter)
        V = complex(C @ np.linalg.solve(zc * np.eye(A.shape[0]) - A, B) + D[0])
    if config.perception == "cue_integration":
        return complex(config.W_vis + config.W_ves * alpha * V)
    two_cues_only(config, "perceived_gain")
    F, G, H, Kf, _ = estimator_matrices(config, alpha, prep)
    Fq, gq = (prep.F, prep.g) if prep is not None else discretise(vehicle_from_config(config), config.dt_s, "euler")
    Gr = complex(np.linalg.solve(zc * np.eye(2) - Fq, gq)[1])  # r/δ of the plant
    M = np.eye(F.shape[0]) - Kf @ H
    rhs = (M @ G) / Gr + zc * (Kf @ np.array([1.0, alpha * V]))
    return complex(np.linalg.solve(zc * np.eye(F.shape[0]) - M @ F, rhs)[1])


def estimate_noise_sd(config: SteeringConfig, alpha: float, prep=None) -> float:
    """Open-loop SD of r̂ due to the sensory noise alone (rad/s): the static model gives σ/√2."""
    if config.perception == "cue_integration":
        sv = per_sample_std(config.sigma_vis_rad_s, config.dt_s, config.noise_mode)
        sb = per_sample_std(config.sigma_ves_rad_s, config.dt_s, config.noise_mode)
        return math.hypot(config.W_vis * sv, config.W_ves * sb)
    two_cues_only(config, "estimate_noise_sd")
    F, G, H, Kf, _ = estimator_matrices(config, alpha, prep)
    s = np.array([per_sample_std(config.sigma_vis_rad_s, config.dt_s, config.noise_mode),
                  per_sample_std(config.sigma_ves_rad_s, config.dt_s, config.noise_mode)])
    M = np.eye(F.shape[0]) - Kf @ H
    # x_i = M F x_{i−1} + K_f ν_i  ⇒  Σ = (MF) Σ (MF)ᵀ + K_f R K_fᵀ
    Sigma = solve_discrete_lyapunov(M @ F, Kf @ np.diag(s ** 2) @ Kf.T)
    return float(math.sqrt(max(Sigma[1, 1], 0.0)))
