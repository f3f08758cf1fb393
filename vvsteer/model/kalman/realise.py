"""The engine's form of the steady-state Kalman estimator: ``estimator_matrices`` is the engine hook used
when ``config.perception == "kalman"``."""
from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from .design import InternalModel, internal_model, kalman_options
from .gains import estimator_gain

if TYPE_CHECKING:
    from ..config import SteeringConfig

__all__ = ["engine_form", "estimator_matrices"]


def engine_form(model: InternalModel, Kf: np.ndarray):
    """(F, G, H, K_f, x0) for the engine's step x = F x + G δ; x += K_f (z − H x).

    Without delays this is the filter itself. With delays the measurements must reach the filter
    late, but the engine hands it the current z; so the delayed filter is realised as one LTI system
    x = A_o x + B_o δ + B_z z with H = 0: measurement buffers hold the last d samples of z, and the
    correction with the delayed sample is folded into F (the state 1 is still the current r̂).
    """
    F, G, H = model.F, model.G, model.H
    n = F.shape[0]
    dv, db = model.delay_steps["vis_s"], model.delay_steps["ves_s"]
    if dv == 0 and db == 0:
        return F.copy(), G.copy(), H.copy(), np.asarray(Kf, float).copy(), np.zeros(n)
    M = np.eye(n) - Kf @ H
    N = n + dv + db
    Fe = np.zeros((N, N))
    Ge = np.zeros(N)
    Ke = np.zeros((N, 2))
    Fe[:n, :n] = M @ F
    Ge[:n] = M @ G
    for k, (d, off) in enumerate(((dv, n), (db, n + dv))):
        if d == 0:
            Ke[:n, k] = Kf[:, k]
            continue
        Fe[:n, off + d - 1] = Kf[:, k]  # correction with z_{i−d}, the oldest buffered sample
        Ke[off, k] = 1.0  # buffer 1 ← z_i
        for j in range(1, d):
            Fe[off + j, off + j - 1] = 1.0
    return Fe, Ge, np.zeros((2, N)), Ke, np.zeros(N)


def estimator_matrices(config: SteeringConfig, alpha: float, prep=None):
    """Engine hook: (F, G, H, K_f, x0) of the steady-state Kalman yaw-rate estimator at motion scaling α.

    Shapes (nx,nx), (nx,), (2,nx), (nx,2), (nx,); state 1 is r̂. R comes from ``config.sigma_*_rad_s``
    (or the ``sigma_*_hat_rad_s`` options), so per-run σ overrides of ``simulate`` are not seen by it.
    """
    opts = kalman_options(config)
    model = internal_model(config, alpha, prep, opts)
    return engine_form(model, estimator_gain(model, opts))
