"""A casadi model of the continuous driver's closed loop with a yaw washout in the vestibular
channel, on any tabulated path, for optimising the cueing settings (issue 8).

With small-angle kinematics, the small-angle arc ω̂* and no sideslip, the continuous driver's loop
(paper §2.2, spec §7) with the cueing filter of ``vvsteer.model.cueing`` (gain α = G, n first-order
ZOH washout sections of pole a = exp(−2π f_b Δt)) is a linear discrete system driven by the path
and by white cue noise. In the simulator's update order (``vvsteer.model.engine.run_kernel``):

    z_i = [Y, ψ, v_y, r, δ, x_1..x_n (washout states), ω_body,i−1, ψ_p (platform yaw), Δδ_i, …, Δδ_{i−L}]
    ω_body = W(r_i) (cascade y_k = u_k − x_k, x_k⁺ = a x_k + (1 − a) u_k) ;  ω_ves = G ω_body
    Δδ_i = −K(W_vis r_i + W_ves G ω_body − ω̂*_i) + w_i ,   δ̇_i = Δδ_{i−L}/ΔT
    ψ_p,i = ψ_p,i−1 + G ω_body,i−1 Δt

The mean recursion gives the expected steering trace E[δ_i] and platform yaw; the impulse response
to a unit noise sample gives the noise parts of E[J_path] and E[J_steer] exactly (as in
``vvsteer.ocp.expected_cost``, which covers the slalom without cueing). Everything is a casadi
expression of p = (G, f_b), so ipopt gets exact derivatives. For the simulator's default exact
kinematics and arc ω̂* this is the small-angle linearisation (a surrogate).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import casadi as ca
import numpy as np

from ..model.config import SteeringConfig
from ..model.perception import per_sample_std
from ..model.task import path_from_config
from ..model.vehicle import discretise, vehicle_from_config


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
    if c.kalman.get("scc"):
        raise ValueError("the cueing loop model has no canal dynamics (config.kalman['scc'])")
    if order not in (1, 2, 3):
        raise ValueError(f"order must be 1, 2 or 3, got {order!r}")
    path = path_from_config(c)
    v, dt = float(c.speed_m_s), float(c.dt_s)
    n_max = int(1.5 * math.ceil(path.length_m / (v * dt))) + 200
    xs, x = [], 0.0
    for _ in range(n_max):  # the simulator's own accumulation of X under small-angle kinematics
        if x >= path.length_m:
            break
        xs.append(x)
        x = x + v * 1.0 * dt
    X = np.array(xs)
    X0, Y0, psi0 = path.start_state()
    return CueingLoopData(c, order, len(xs), path.y(X), path.y(X + v * c.T_P_s), (Y0, psi0))


class CueingLoop:
    """``loop = CueingLoop(config, order)``; ``loop.function(G, f_b)`` → (E[J_path], E[J_steer],
    mean δ trace (1×N), platform yaw trace (1×N)) as casadi expressions or numbers."""

    def __init__(self, config: SteeringConfig, order: int = 2):
        self.data = d = loop_data(config, order)
        c = config
        F, g = discretise(vehicle_from_config(c), c.dt_s, "euler")
        v, dt, T_P, K = float(c.speed_m_s), float(c.dt_s), float(c.T_P_s), float(c.K_s)
        L, n, dT = c.n_delay_steps + int(round(c.tau_s / dt)) + int(round(c.tau_m / dt)), order, float(c.delta_T_s)
        W_vis = float(c.W_vis)
        self.L, self.n = L, n
        nz = 5 + n + 2 + L + 1
        iP = 5 + n + 2  # index of Δδ_i
        self.nz, self.iP = nz, iP

        def transition(z, y_t, G, a):
            Y, psi, vy, r, delta = z[0], z[1], z[2], z[3], z[4]
            xf = [z[5 + k] for k in range(n)]
            ob_prev, psi_p = z[5 + n], z[6 + n]
            buf = z[iP:]
            Yn = Y + v * dt * psi
            psin = psi + dt * r
            vyn = F[0, 0] * vy + F[0, 1] * r + g[0] * delta
            rn = F[1, 0] * vy + F[1, 1] * r + g[1] * delta
            deltan = delta + dt * buf[L] / dT
            u = rn
            xn = []
            for k in range(n):
                y = u - xf[k]
                xn.append(a * xf[k] + (1 - a) * u)
                u = y
            psi_pn = psi_p + G * ob_prev * dt
            om_star = 2.0 * ((y_t - Yn) - v * T_P * psin) / (v * T_P ** 2)
            P = -K * (W_vis * rn + (1 - W_vis) * G * u - om_star)
            return ca.vertcat(Yn, psin, vyn, rn, deltan, *xn, u, psi_pn, P, buf[:L])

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
        q = K ** 2 * (W_vis ** 2 * sv ** 2 + (1 - W_vis) ** 2 * sb ** 2)
        Jp = (acc_f[0] + q * acc_f[2]) / N
        steer_factor = dt if c.steer_cost_cont_sum == "time_average" else 1.0
        if c.steer_cost_units == "deg":
            steer_factor *= (180 / math.pi) ** 2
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
