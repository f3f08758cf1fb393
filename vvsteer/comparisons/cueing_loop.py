"""A casadi model of the continuous driver's closed loop with a yaw washout in the vestibular
channel, on any tabulated path, for optimising the cueing settings .

With small-angle kinematics, the small-angle arc ω̂* and no sideslip, the continuous driver's loop
(paper §2.2) with the cueing filter of ``vvsteer.model.cueing`` (gain α = G, n first-order
ZOH washout sections of pole a = exp(−2π f_b Δt)) is a linear discrete system driven by the path
and by white cue noise: ``vvsteer.model.linear.ContinuousLoop`` with its washout states, whose
``step`` is the transition used here. In the simulator's update order (docs/model.md):

    z_i = [Y, ψ, v_y, r, δ, x_1..x_n (washout states), ω_body,i, ψ_p (platform yaw), Δδ_i, …, Δδ_{i−L}]
    ω_body = W(r_i) (cascade y_k = u_k − x_k, x_k⁺ = a x_k + (1 − a) u_k) ;  ω_ves = G ω_body
    Δδ_i = −K(W_vis r_i + W_ves G ω_body − ω̂*_i) + w_i ,   δ̇_i = Δδ_{i−L}/ΔT
    ψ_p,i = ψ_p,i−1 + G ω_body,i−1 Δt

The mean recursion gives the expected steering trace E[δ_i] and platform yaw; the impulse response
to a unit noise sample gives the noise parts of E[J_path] and E[J_steer] exactly (as in
``vvsteer.ocp.expected_cost``, which covers the slalom without cueing). Everything is a casadi
expression of p = (G, f_b), so ipopt gets exact derivatives (the sections are the symbolic form of
the simulator's ``ct.c2d`` sections, ``vvsteer.model.cueing.yaw_washout_discrete``). For the simulator's default exact
kinematics and arc ω̂* this is the small-angle linearisation (a surrogate).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import casadi as ca
import numpy as np

from ..model.config import SteeringConfig
from ..model.linear import continuous_loop, small_angle_positions
from ..model.manoeuvres import path_from_config
from ..model.perception import per_sample_std

__all__ = ["CueingLoopData", "loop_data", "CueingLoop"]


@dataclass(frozen=True)
class CueingLoopData:
    config: SteeringConfig
    order: int
    N: int
    y_star: np.ndarray  # y*(X_i)
    y_target: np.ndarray  # y*(X_i + v T_P)
    start: tuple  # (Y0, ψ0)


def loop_data(config: SteeringConfig, order: int) -> CueingLoopData:
    """Constants of the linear loop of ``config`` (continuous driver, cue integration)."""
    c = config
    if c.driver != "continuous":
        raise ValueError(f"driver={c.driver!r}: the cueing loop model is for driver='continuous'")
    if c.sideslip or c.perception != "cue_integration" or c.omega_star_mode == "bearing":
        raise ValueError("the cueing loop model needs sideslip=False, perception='cue_integration' "
                         "and an arc omega_star_mode")
    if c.kalman and c.kalman.get("scc"):
        raise ValueError("the cueing loop model has no canal dynamics (config.kalman['scc'])")
    if c.vestibular_rescaling:
        raise ValueError("the cueing loop model has no vestibular rescaling (mechanism B)")
    if order not in (1, 2, 3):
        raise ValueError(f"order must be 1, 2 or 3, got {order!r}")
    path = path_from_config(c)
    v, dt = float(c.speed_m_s), float(c.dt_s)
    X = small_angle_positions(path.length_m, v, dt)  # the simulator's accumulation of X
    X0, Y0, psi0 = path.start_state()
    return CueingLoopData(c, order, len(X), path.y(X), path.y(X + v * c.T_P_s), (Y0, psi0))


class CueingLoop:
    """``loop = CueingLoop(config, order)``; ``loop.function(G, f_b)`` → (E[J_path], E[J_steer],
    mean δ trace (1×N), platform yaw trace (1×N)) as casadi expressions or numbers."""

    def __init__(self, config: SteeringConfig, order: int = 2):
        self.data = d = loop_data(config, order)
        c = config
        self.model = model = continuous_loop(c, washout_order=order)  # pole a and gain G: the parameters p
        v, dt, T_P, K = model.speed_m_s, model.dt_s, model.T_P_s, model.K_s
        L, n, dT = model.delay_steps, order, model.delta_T_s
        W_vis = model.W_vis
        self.L, self.n = L, n
        nz = model.n_states
        iP = model.index_delta_error  # index of Δδ_i
        self.nz, self.iP = nz, iP

        def transition(z, y_t, G, a):
            return ca.vertcat(*model.step(z, y_t, G=G, a=a))

        s = ca.SX.sym("s", 2 * nz + 4)
        dd = ca.SX.sym("d", 3)  # [y*(X_i), y*(X_i + vT_P), N − i]
        p = ca.SX.sym("p", 2)
        G, f_b = p[0], p[1]
        a = ca.exp(-2 * math.pi * f_b * dt)
        m, h = s[:nz], s[nz:2 * nz]
        mn = transition(m, dd[1], G, a)
        hn = transition(h, 0.0, G, a)
        acc = s[2 * nz:] + ca.vertcat((mn[0] - dd[0]) ** 2, (mn[iP + L] / dT) ** 2,
                                      dd[2] * hn[0] ** 2, dd[2] * (hn[iP + L] / dT) ** 2)
        step = ca.Function("cueing_loop_step", [s, dd, p], [ca.vertcat(mn, hn, acc)])
        N = d.N
        Y0, psi0 = d.start
        om0 = 2.0 * ((d.y_target[0] - Y0) - v * T_P * psi0) / (v * T_P ** 2)
        m0 = np.zeros(nz)
        m0[0], m0[1], m0[iP] = Y0, psi0, K * om0
        h0 = np.zeros(nz)
        h0[iP] = 1.0
        s0 = np.concatenate([m0, h0, [(Y0 - d.y_star[0]) ** 2, 0.0, 0.0, 0.0]])
        data = np.vstack([d.y_star[1:], d.y_target[1:], N - np.arange(1, N)])
        run = step.mapaccum("cueing_loop_run", N - 1)
        pp = ca.MX.sym("p", 2)
        traj = run(ca.DM(s0), ca.DM(data), ca.repmat(pp, 1, N - 1))
        acc_f = traj[2 * nz:, -1]
        sv = per_sample_std(c.sigma_vis_rad_s, dt, c.noise_mode)
        sb = per_sample_std(c.sigma_ves_rad_s, dt, c.noise_mode)
        q = model.noise_variance(K, W_vis, model.alpha, sv, sb)
        Jp = (acc_f[0] + q * acc_f[2]) / N
        steer_factor = model.steer_cost_factor
        Js = (acc_f[1] + q * acc_f[3]) / (N * dt) * steer_factor
        delta_tr = ca.horzcat(ca.DM([[0.0]]), traj[4, :])
        psi_p_tr = ca.horzcat(ca.DM([[0.0]]), traj[6 + n, :])
        self.function = ca.Function("cueing_loop", [pp], [Jp, Js, delta_tr, psi_p_tr], ["p"],
                                    ["J_path", "J_steer", "delta", "psi_platform"])

    def evaluate(self, G: float, f_b: float) -> dict:
        """Numbers at one setting: J_path, J_steer, the mean steering trace and platform yaw (rad)."""
        out = self.function(p=[G, f_b])
        return {"J_path": float(out["J_path"]), "J_steer": float(out["J_steer"]),
                "delta": np.asarray(out["delta"]).ravel(), "psi_platform": np.asarray(out["psi_platform"]).ravel()}
