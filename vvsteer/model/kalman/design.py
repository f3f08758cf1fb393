"""The Kalman filter's internal model and noise design (the paper's scheme (c), ``docs/kalman_vs_cue.md``).

The driver's internal model is the simulated vehicle (by default exactly the simulator's Euler
discretisation, the "exact internal model"), driven by the driver's own applied steering δ (efference
copy); the measurements are the visual and vestibular yaw rates z = [ω_vis, ω_ves] with
H = [[0, 1], [0, α̂]]; R = diag(σ_vis², σ_ves²) per sample and Q = G Gᵀ σ_u². Optional states:
semicircular-canal dynamics, an otolith measurement of lateral specific force and sensory-delay
registers (``vvsteer.model.sensors``).

Reference: Nash & Cole (2018), Vehicle System Dynamics 56(5):689–718, doi:10.1080/00423114.2017.1326615.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from ..perception import per_sample_std
from ..sensors import otolith_discrete, otolith_noise_std, scc_discrete
from ..vehicle import discretise, vehicle_from_config
from .options import KalmanOptions

if TYPE_CHECKING:  # the configuration imports this package's options; no import back at run time
    from ..config import SteeringConfig

__all__ = ["EPS_Q", "InternalModel", "internal_model", "kalman_options", "measurement_noise", "process_noise",
           "resolve_alpha_hat", "two_cues_only"]

#: Tiny process noise on the sensor and delay states, keeping the DARE well posed.
EPS_Q = 1e-12


def kalman_options(config: SteeringConfig) -> dict:
    """The Kalman options of ``config`` with every default filled in, as a dict.

    Parameters
    ----------
    config : SteeringConfig
        Its ``kalman`` (``KalmanOptions``, validated on construction), ``dt_s`` and ``vestibular_rescaling``.

    Returns
    -------
    dict
        The keys of ``KALMAN_OPTIONS`` (``scc``/``otolith`` True resolved to "sensory_dynamics") plus
        ``delay_steps`` ``{"vis_s": n, "ves_s": n}``; ValueError for ``vestibular_rescaling`` (mechanism (B)
        of the static model, whose filter analogue is ``alpha_hat="alpha"``).
    """
    kal = KalmanOptions.coerce(config.kalman)
    opts = kal.resolved()
    opts["delay_steps"] = kal.delay_steps(config.dt_s)
    if config.vestibular_rescaling:
        raise ValueError("vestibular_rescaling is mechanism (B) of the static model; with perception='kalman' "
                         "use kalman alpha_hat='alpha', its filter analogue")
    return opts


def resolve_alpha_hat(opts: dict, alpha: float) -> float:
    """α̂: the internal vestibular gain, fixed (1 = non-adapted) or equal to the true α."""
    return float(alpha) if opts["alpha_hat"] == "alpha" else float(opts["alpha_hat"])


@dataclass
class InternalModel:
    """The filter's internal model x_{i} = F x_{i−1} + G δ_{i−1}, z_i = H x_i + ν, with noise Q, R.

    State order: [v_y, r, (SCC states), (visual delay register), (vestibular delay register)];
    ``names`` labels them. State 1 is the yaw rate r.
    """

    F: np.ndarray
    G: np.ndarray
    H: np.ndarray
    Q: np.ndarray
    R: np.ndarray
    names: tuple
    alpha_hat: float
    delay_steps: dict


def measurement_noise(config: SteeringConfig, opts: dict) -> np.ndarray:
    """R = diag(σ_vis², σ_ves²[, σ_oto²]), per-sample variances as the simulator draws them."""
    s_vis = opts["sigma_vis_hat_rad_s"] or per_sample_std(config.sigma_vis_rad_s, config.dt_s, config.noise_mode)
    s_ves = opts["sigma_ves_hat_rad_s"] or per_sample_std(config.sigma_ves_rad_s, config.dt_s, config.noise_mode)
    if not (s_vis > 0 and s_ves > 0):
        raise ValueError("the Kalman filter needs sigma_vis_rad_s > 0 and sigma_ves_rad_s > 0 (R must be positive)")
    var = [s_vis ** 2, s_ves ** 2]
    if opts["otolith"]:
        var.append(otolith_noise_std(config, opts, config.speed_m_s) ** 2)
    return np.diag(var)


def process_noise(G: np.ndarray, sigma_u_rad: float, n_states: int) -> np.ndarray:
    """Q = G Gᵀ σ_u² (steering-equivalent disturbance of σ_u rad per step) + EPS_Q on the sensor states."""
    Q = np.zeros((n_states, n_states))
    Q[:G.size, :G.size] = np.outer(G, G) * sigma_u_rad ** 2
    idx = np.arange(G.size, n_states)
    Q[idx, idx] += EPS_Q
    return Q


def internal_model(config: SteeringConfig, alpha: float, prep=None, opts: dict | None = None) -> InternalModel:
    """Build the filter's internal model (vehicle, optional SCC, optional delay registers)."""
    opts = kalman_options(config) if opts is None else opts
    a_hat = resolve_alpha_hat(opts, alpha)
    if opts["internal_model"] == "plant":
        if prep is not None:
            Fq, gq = np.asarray(prep.F, float), np.asarray(prep.g, float)
        else:
            Fq, gq = discretise(vehicle_from_config(config), config.dt_s, "euler")
    else:
        Fq, gq = discretise(vehicle_from_config(config), config.dt_s, "zoh")
    names = ["v_y", "r"]
    F = Fq.copy()
    c_body = np.array([0.0, 1.0])  # the vestibular organ's output as a row over the states so far
    if opts["scc"]:
        As, Bs, Cs, Ds = scc_discrete(config.dt_s, opts["scc"])
        ns = As.shape[0]
        F = np.zeros((2 + ns, 2 + ns))
        F[:2, :2] = Fq
        F[2:, 2:] = As
        F[2:, 1] = Bs  # ξ_{i} = A ξ_{i−1} + B r_{i−1}
        c_body = np.concatenate([[0.0, Ds[0]], Cs])
        names += [f"scc{j + 1}" for j in range(ns)]
    c_oto = None
    if opts["otolith"]:  # otolith states driven by the vehicle's a_y = v̇_y + u r (no cueing expected)
        Ao, Bo, Co, Do = otolith_discrete(config.dt_s, opts["otolith"])
        if np.any(Do != 0):
            raise ValueError("the otolith model must be strictly proper (D = 0)")
        veh = vehicle_from_config(config)
        Ac, bc = np.asarray(veh.A, float), np.asarray(veh.B, float)[:, 0]
        c_ay = Ac[0] + np.array([0.0, config.speed_m_s])  # a_y = c_ay·q + b_1 δ
        n0, no = F.shape[0], Ao.shape[0]
        F2 = np.zeros((n0 + no, n0 + no))
        F2[:n0, :n0] = F
        F2[n0:, n0:] = Ao
        F2[n0:, :2] = np.outer(Bo, c_ay)
        F = F2
        c_oto = (n0, Co, Bo * bc[0])
        names += [f"oto{j + 1}" for j in range(no)]
    n = F.shape[0]
    c_vis = np.zeros(n)
    c_vis[1] = 1.0
    dv, db = opts["delay_steps"]["vis_s"], opts["delay_steps"]["ves_s"]
    rows = []
    for label, c, d in (("vis", c_vis, dv), ("ves", c_body, db)):
        if d == 0:
            rows.append(("direct", c))
            continue
        n0 = F.shape[0]
        F2 = np.zeros((n0 + d, n0 + d))
        F2[:n0, :n0] = F
        F2[n0, :c.size] = c  # register 1 ← the organ output one step ago
        for j in range(1, d):
            F2[n0 + j, n0 + j - 1] = 1.0
        F = F2
        names += [f"{label}_delay{j + 1}" for j in range(d)]
        rows.append(("register", n0 + d - 1))
    n = F.shape[0]
    H = np.zeros((2, n))
    for k, (kind, val) in enumerate(rows):
        if kind == "direct":
            H[k, :val.size] = val
        else:
            H[k, val] = 1.0
    H[1] *= a_hat
    G = np.zeros(n)
    G[:2] = gq
    if c_oto is not None:
        n0, Co, g_oto = c_oto
        H = np.vstack([H, np.zeros(n)])
        H[2, n0:n0 + Co.size] = Co
        G[n0:n0 + Co.size] = g_oto
    Q = process_noise(gq, math.radians(opts["sigma_u_deg"]), n)
    return InternalModel(F, G, H, Q, measurement_noise(config, opts), tuple(names), a_hat,
                         dict(opts["delay_steps"]))


def two_cues_only(config: SteeringConfig, name: str):
    if kalman_options(config)["otolith"]:
        raise ValueError(f"{name} covers the visual and vestibular yaw cues only; kalman otolith must be off")
