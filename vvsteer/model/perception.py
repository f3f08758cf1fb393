"""Visual–vestibular cue integration (paper Eqs. 2–4, §2.1.4).

The per-step functions are compiled so the engine can compose them; the reliability estimate
(Eq. 4) and weights (Eq. 3) are plain numpy.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = ["NOISE_MODES", "integrate_cues", "optimal_weights", "per_sample_std", "reliabilities", "vestibular_cue",
           "weights_from_noise"]

NOISE_MODES = ("per_sample", "density", "evidence_step")


def per_sample_std(sigma_rad_s: float, dt_s: float, noise_mode: str) -> float:
    """Per-sample standard deviation of ν for a noise level σ (docs/model.md).

    ``per_sample``: σ; ``density``: σ/√Δt (σ in (rad/s)/√Hz); ``evidence_step``: σ·(1 s)/Δt.
    """
    if noise_mode == "per_sample":
        return sigma_rad_s
    if noise_mode == "density":
        return sigma_rad_s / math.sqrt(dt_s)
    if noise_mode == "evidence_step":
        return sigma_rad_s / dt_s
    raise ValueError(f"noise_mode={noise_mode!r}; expected one of {NOISE_MODES}")


@njit(cache=True, error_model="numpy")
def vestibular_cue(omega, alpha, nu_ves, rescale):
    """ω̂_ves = α ω + ν_ves; with rescaling (mechanism B) (α ω + ν_ves)/α (0 at α = 0)."""
    z = alpha * omega + nu_ves
    if rescale:
        return z / alpha if alpha > 0.0 else 0.0
    return z


@njit(cache=True)
def integrate_cues(omega_vis_hat, omega_ves_hat, W_vis, W_ves):
    """Eq. 2: ω̂ = W_vis ω̂_vis + W_ves ω̂_ves."""
    return W_vis * omega_vis_hat + W_ves * omega_ves_hat


def optimal_weights(r_vis, r_ves):
    """Eq. 3: W_vis = r_vis/(r_vis + r_ves), W_ves = r_ves/(r_vis + r_ves)."""
    r_vis, r_ves = np.asarray(r_vis, float), np.asarray(r_ves, float)
    return r_vis / (r_vis + r_ves), r_ves / (r_vis + r_ves)


def weights_from_noise(sigma_vis_rad_s, sigma_ves_rad_s):
    """Pre-exposure weights from r = σ⁻² (paper §2.1.4)."""
    return optimal_weights(np.asarray(sigma_vis_rad_s, float) ** -2, np.asarray(sigma_ves_rad_s, float) ** -2)


def reliabilities(ssq_vis, ssq_ves, n_samples):
    """Eq. 4: r = 1 / [(1/(N−1)) Σ (ω̂_cue,i − ω_i)²] from the run's summed squared deviations."""
    dof = np.asarray(n_samples, float) - 1.0
    return dof / np.asarray(ssq_vis, float), dof / np.asarray(ssq_ves, float)
