"""Drivers: the intermittent evidence-accumulation controller and the continuous delay-gain variant.

Paper Eq. 1 and §2.1.2 (intermittent) and §2.2 (continuous).
"""
from __future__ import annotations

import math

from numba import njit

__all__ = ["accumulator_step", "continuous_rate", "needed_adjustment"]


@njit(cache=True)
def needed_adjustment(omega_hat, omega_star, K):
    """Eq. 1: Δδ = −K (ω̂ − ω̂*) (steering-wheel rad; K in s)."""
    return -K * (omega_hat - omega_star)


@njit(cache=True)
def accumulator_step(A, eps, k, leak, gating, noise, dt):
    """A_i = A_{i−1} + (γ(k ε) − λ A_{i−1}) Δt + noise,  γ(x) = sign(x)·max(0, |x| − ε₀)."""
    x = k * eps
    ax = abs(x) - gating
    drive = math.copysign(ax, x) if ax > 0.0 else 0.0
    return A + (drive - leak * A) * dt + noise


@njit(cache=True, error_model="numpy")
def continuous_rate(delta_error_delayed, delta_T):
    """Continuous driver: δ̇(t) = (1/ΔT)·Δδ(t − ΔT/2)."""
    return delta_error_delayed / delta_T
