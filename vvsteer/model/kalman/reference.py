"""Reference estimators: the time-varying filterpy Kalman yaw-rate estimator, a plain numpy Kalman step
and the gain's convergence time."""
from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from .design import InternalModel, internal_model, kalman_options, two_cues_only
from .gains import make_filterpy, steady_state_gain

if TYPE_CHECKING:
    from ..config import SteeringConfig

__all__ = ["KalmanYawRateEstimator", "gain_convergence_time_s", "kalman_step_numpy"]


class KalmanYawRateEstimator:
    """Time-varying Kalman yaw-rate estimator on ``filterpy.kalman.KalmanFilter`` (efference copy in B).

    Each step: ``predict(u=δ_{i−1})`` then ``update([ω_vis, ω_ves])`` on the samples delayed by the
    model's sensory delays (buffered here); returns r̂_i = x[1]. ``gains`` records K at every step.
    Use ``from_config`` for the same internal model as the engine hook.
    """

    def __init__(self, model: InternalModel, x0=None, P0=None):
        self.model = model
        self.kf = make_filterpy(model, x0, P0)
        self._buf = ([], [])
        self.gains: list = []
        self._first = True

    @classmethod
    def from_config(cls, config: SteeringConfig, alpha: float, P0=None):
        two_cues_only(config, "KalmanYawRateEstimator")
        opts = kalman_options(config)
        if math.isinf(opts["sigma_u_deg"]):
            raise ValueError("the filterpy estimator needs a finite kalman sigma_u_deg")
        return cls(internal_model(config, alpha, None, opts), P0=P0)

    def step(self, delta_prev: float, z_vis: float, z_ves: float) -> float:
        """One sample: predict with δ_{i−1} (skipped on the first sample, as in the engine), update, r̂."""
        if not self._first:
            self.kf.predict(u=np.array([[float(delta_prev)]]))
        self._first = False
        z = []
        for k, (val, d) in enumerate(((z_vis, self.model.delay_steps["vis_s"]),
                                      (z_ves, self.model.delay_steps["ves_s"]))):
            buf = self._buf[k]
            buf.append(float(val))
            z.append(buf.pop(0) if len(buf) > d else 0.0)
        self.kf.update(np.array([[z[0]], [z[1]]]))
        self.gains.append(self.kf.K.copy())
        return float(self.kf.x[1, 0])

    def run(self, delta, z_vis, z_ves) -> np.ndarray:
        """r̂ for whole sequences; delta[i] is the steering applied at sample i (δ_i)."""
        delta, z_vis, z_ves = (np.asarray(a, float) for a in (delta, z_vis, z_ves))
        out = np.empty(z_vis.size)
        for i in range(z_vis.size):
            out[i] = self.step(delta[i - 1] if i > 0 else 0.0, z_vis[i], z_ves[i])
        return out


def kalman_step_numpy(x, P, F, G, H, Q, R, u, z):
    """Reference Kalman step in plain numpy: predict with u, then update with z (returns x, P, K)."""
    x = F @ x + G * u
    P = F @ P @ F.T + Q
    S = H @ P @ H.T + R
    K = np.linalg.solve(S, H @ P).T
    x = x + K @ (z - H @ x)
    IKH = np.eye(P.shape[0]) - K @ H
    return x, IKH @ P @ IKH.T + K @ R @ K.T, K


def gain_convergence_time_s(config: SteeringConfig, alpha: float, rtol: float = 0.01) -> float:
    """Time (s) after which the time-varying gain from P₀ = Q (rest, exactly known start) stays within
    ``rtol`` of the steady-state gain on the yaw-rate row (filterpy iteration)."""
    opts = kalman_options(config)
    model = internal_model(config, alpha, None, opts)
    K_ss = steady_state_gain(model.F, model.H, model.Q, model.R)[0]
    kf = make_filterpy(model, P0=model.Q.copy())
    z = np.zeros((2, 1))
    last_bad = 0
    scale = np.max(np.abs(K_ss[1]))
    for i in range(int(round(60.0 / config.dt_s))):
        if i:
            kf.predict(u=np.zeros((1, 1)))
        kf.update(z)
        if np.max(np.abs(kf.K[1] - K_ss[1])) > rtol * scale:
            last_bad = i + 1
    return last_bad * config.dt_s
