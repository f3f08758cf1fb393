"""Kalman-filter perception: the Nash & Cole style yaw-rate estimator (the paper's scheme (c)).

Spec ``kalman_and_vehicle.md`` §1–2. The driver's internal model is the simulated vehicle (by
default exactly the simulator's Euler discretisation, the "exact internal model" of spec §2.1),
driven by the driver's own applied steering δ (efference copy); the measurements are the visual and
vestibular yaw rates z = [ω_vis, ω_ves] with H = [[0, 1], [0, α̂]]; R = diag(σ_vis², σ_ves²) per
sample and Q = G Gᵀ σ_u². ``estimator_matrices`` is the engine hook used when
``config.perception == "kalman"``; options live in ``config.kalman`` (see ``KALMAN_OPTIONS``).

Exact relations to the paper's static cue integration (spec §2.1, tested in tests/model/test_kalman.py):
a flat prior (σ_u → ∞) gives Eqs. 2–3 (W = 0.5/0.5 for equal σ); H_ves = α (``alpha_hat="alpha"``)
is mechanism (B); adapting R_ves from the residuals (``R_adaptation="paper"``) is mechanism (A).

Reference: Nash & Cole (2018), Vehicle System Dynamics 56(5):689–718, doi:10.1080/00423114.2017.1326615.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.linalg import solve_discrete_are, solve_discrete_lyapunov

from .config import DEG, SteeringConfig
from .perception import per_sample_std
from .vehicle import discretise, vehicle_from_config

#: Options of ``config.kalman`` with their defaults.
KALMAN_OPTIONS = {
    "sigma_u_deg": 1.0,  # σ_u, steering-equivalent process noise per step (deg); math.inf = flat prior
    "alpha_hat": 1.0,  # α̂, internal vestibular gain: a number >= 0, or "alpha" (the mechanism-B analogue)
    "scc": False,  # semicircular-canal dynamics in the internal model: False, True, "sensory_dynamics", "threshold_fit"
    "delays": None,  # {"vis_s": d_vis, "ves_s": d_ves}: sensory delays (s), whole multiples of dt_s
    "R_adaptation": "none",  # "none" | "paper" (use sigma_*_hat from adapt_R; the mechanism-A analogue)
    "sigma_vis_hat_rad_s": None,  # internal per-sample σ_vis in R (None: from config.sigma_vis_rad_s)
    "sigma_ves_hat_rad_s": None,  # internal per-sample σ_ves in R (None: from config.sigma_ves_rad_s)
    "otolith": False,  # otolith measurement of lateral specific force: False, True, "sensory_dynamics", "threshold_fit"
    "sigma_oto_m_s2": None,  # otolith noise (m/s², noise_mode as the cues); None: u·σ_ves (cueing.otolith_noise_std)
    "backend": "numpy",  # steady-state gain from the DARE ("numpy", scipy) or by iterating filterpy ("filterpy")
    "internal_model": "plant",  # "plant": the simulator's Euler (F, g); "zoh": exact ZOH of the ODE
}
#: Tiny process noise on the sensor and delay states, keeping the DARE well posed (spec §2.3).
EPS_Q = 1e-12


def kalman_options(config: SteeringConfig) -> dict:
    """``config.kalman`` merged with the defaults and validated (ValueError names the bad key)."""
    opts = dict(KALMAN_OPTIONS)
    unknown = set(config.kalman) - set(KALMAN_OPTIONS)
    if unknown:
        raise ValueError(f"unknown kalman option(s) {sorted(unknown)}; known: {sorted(KALMAN_OPTIONS)}")
    opts.update(config.kalman)
    s = opts["sigma_u_deg"]
    if isinstance(s, bool) or not isinstance(s, (int, float)) or not s > 0:
        raise ValueError(f"kalman sigma_u_deg must be a number > 0 (math.inf for a flat prior), got {s!r}")
    a = opts["alpha_hat"]
    if a != "alpha" and (isinstance(a, bool) or not isinstance(a, (int, float)) or not math.isfinite(a) or a < 0):
        raise ValueError(f"kalman alpha_hat must be a number >= 0 or 'alpha', got {a!r}")
    if opts["scc"] is True:
        opts["scc"] = "sensory_dynamics"
    if opts["scc"] not in (False, None, "sensory_dynamics", "threshold_fit"):
        raise ValueError(f"kalman scc must be False, True, 'sensory_dynamics' or 'threshold_fit', got {opts['scc']!r}")
    if opts["otolith"] is True:
        opts["otolith"] = "sensory_dynamics"
    if opts["otolith"] not in (False, None, "sensory_dynamics", "threshold_fit"):
        raise ValueError(f"kalman otolith must be False, True, 'sensory_dynamics' or 'threshold_fit', "
                         f"got {opts['otolith']!r}")
    so = opts["sigma_oto_m_s2"]
    if so is not None and (isinstance(so, bool) or not isinstance(so, (int, float)) or not so > 0):
        raise ValueError(f"kalman sigma_oto_m_s2 must be None or a number > 0, got {so!r}")
    d = opts["delays"] or {}
    if not isinstance(d, dict) or set(d) - {"vis_s", "ves_s"}:
        raise ValueError(f"kalman delays must be a dict with keys 'vis_s', 'ves_s', got {opts['delays']!r}")
    steps = {}
    for key in ("vis_s", "ves_s"):
        v = d.get(key, 0.0)
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v < 0:
            raise ValueError(f"kalman delays[{key!r}] must be a number >= 0 (s), got {v!r}")
        n = v / config.dt_s
        if abs(n - round(n)) > 1e-6:
            raise ValueError(f"kalman delays[{key!r}]={v} must be a whole number of dt_s={config.dt_s} steps")
        steps[key] = int(round(n))
    opts["delay_steps"] = steps
    if opts["R_adaptation"] not in ("none", "paper"):
        raise ValueError(f"kalman R_adaptation must be 'none' or 'paper', got {opts['R_adaptation']!r}")
    for key in ("sigma_vis_hat_rad_s", "sigma_ves_hat_rad_s"):
        v = opts[key]
        if v is not None and (isinstance(v, bool) or not isinstance(v, (int, float)) or not v > 0):
            raise ValueError(f"kalman {key} must be None or a number > 0, got {v!r}")
    if opts["backend"] not in ("numpy", "filterpy"):
        raise ValueError(f"kalman backend must be 'numpy' or 'filterpy', got {opts['backend']!r}")
    if opts["internal_model"] not in ("plant", "zoh"):
        raise ValueError(f"kalman internal_model must be 'plant' or 'zoh', got {opts['internal_model']!r}")
    if math.isinf(opts["sigma_u_deg"]) and (opts["scc"] or opts["otolith"] or any(steps.values())):
        raise ValueError("kalman sigma_u_deg=inf (flat prior) is defined only for the 2-state model "
                         "(scc=False, otolith=False, no delays); use a large finite value instead")
    if opts["otolith"] and any(steps.values()):
        raise ValueError("kalman otolith is not supported together with sensory delays")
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
        from .cueing import otolith_noise_std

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
        from .sensors import scc_discrete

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
        from .sensors import otolith_discrete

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
    Q = process_noise(gq, opts["sigma_u_deg"] * DEG, n)
    return InternalModel(F, G, H, Q, measurement_noise(config, opts), tuple(names), a_hat,
                         dict(opts["delay_steps"]))


def steady_state_gain(F, H, Q, R):
    """Steady-state Kalman gain K_f = P⁻Hᵀ(HP⁻Hᵀ + R)⁻¹, P⁻ from the DARE P = F(P − PHᵀ(HPHᵀ+R)⁻¹HP)Fᵀ + Q.

    Returns (K_f, P⁻) with P⁻ the a-priori (predicted) covariance.
    """
    P = solve_discrete_are(np.asarray(F).T, np.asarray(H).T, Q, R)
    P = 0.5 * (P + P.T)
    S = H @ P @ H.T + R
    return np.linalg.solve(S, H @ P).T, P


def flat_prior_gain(G, H, R):
    """The σ_u → ∞ limit of K_f for the 2-state model: the r-row is w = (hᵀR⁻¹h)⁻¹hᵀR⁻¹ (Eqs. 2–3).

    h = H[:, 1] = [1, α̂]; the v_y row follows the direction of the disturbance, G/G_r.
    """
    h = np.asarray(H)[:, 1]
    Ri = np.linalg.inv(R)
    w = (h @ Ri) / (h @ Ri @ h)
    return np.outer(np.asarray(G)[:2] / G[1], w)


def filterpy_gain(model: InternalModel, tol: float = 1e-13, max_steps: int = 200000, P0=None):
    """Steady-state gain by iterating ``filterpy.kalman.KalmanFilter`` predict/update to convergence.

    Starts from P₀ = Q (the start state is known up to one step of disturbance) unless P0 is given.
    Returns (K_f, P⁻, n_steps). The gain sequence does not depend on the data, so z = 0 is used.
    """
    kf = make_filterpy(model, P0=model.Q.copy() if P0 is None else P0)
    K_prev = None
    z = np.zeros((model.H.shape[0], 1))
    for i in range(max_steps):
        kf.predict(u=np.zeros((1, 1)))
        P_prior = kf.P.copy()
        kf.update(z)
        if K_prev is not None and np.max(np.abs(kf.K - K_prev)) < tol:
            return kf.K.copy(), P_prior, i + 1
        K_prev = kf.K.copy()
    raise ValueError(f"the filterpy Kalman gain did not converge within {max_steps} steps")


def estimator_gain(model: InternalModel, opts: dict):
    """K_f of the model by the configured route: flat prior, DARE (``numpy``) or filterpy iteration."""
    if math.isinf(opts["sigma_u_deg"]):
        return flat_prior_gain(model.G, model.H, model.R)
    if opts["backend"] == "filterpy":
        return filterpy_gain(model)[0]
    return steady_state_gain(model.F, model.H, model.Q, model.R)[0]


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


# ------------------------------------------------------------------ filterpy estimator

def make_filterpy(model: InternalModel, x0=None, P0=None):
    """A ``filterpy.kalman.KalmanFilter`` for the model, with B = G set (the efference copy).

    Without ``kf.B``, filterpy's ``predict(u)`` silently ignores u (spec §2.3). P0 defaults to the
    DARE prior covariance, so the filter starts at steady state.
    """
    from filterpy.kalman import KalmanFilter

    n = model.F.shape[0]
    kf = KalmanFilter(dim_x=n, dim_z=model.H.shape[0], dim_u=1)
    kf.F = model.F.copy()
    kf.B = model.G.reshape(n, 1).copy()
    kf.H = model.H.copy()
    kf.Q = model.Q.copy()
    kf.R = model.R.copy()
    kf.x = np.zeros((n, 1)) if x0 is None else np.asarray(x0, float).reshape(n, 1)
    kf.P = steady_state_gain(model.F, model.H, model.Q, model.R)[1] if P0 is None else np.array(P0, float)
    return kf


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
        _two_cues_only(config, "KalmanYawRateEstimator")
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


# ------------------------------------------------------------------ frequency-domain analysis

def _two_cues_only(config: SteeringConfig, name: str):
    if kalman_options(config)["otolith"]:
        raise ValueError(f"{name} covers the visual and vestibular yaw cues only; kalman otolith must be off")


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
    _two_cues_only(config, "perceived_gain")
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
    _two_cues_only(config, "estimate_noise_sd")
    F, G, H, Kf, _ = estimator_matrices(config, alpha, prep)
    s = np.array([per_sample_std(config.sigma_vis_rad_s, config.dt_s, config.noise_mode),
                  per_sample_std(config.sigma_ves_rad_s, config.dt_s, config.noise_mode)])
    M = np.eye(F.shape[0]) - Kf @ H
    # x_i = M F x_{i−1} + K_f ν_i  ⇒  Σ = (MF) Σ (MF)ᵀ + K_f R K_fᵀ
    Sigma = solve_discrete_lyapunov(M @ F, Kf @ np.diag(s ** 2) @ Kf.T)
    return float(math.sqrt(max(Sigma[1, 1], 0.0)))


# ------------------------------------------------------------------ R adaptation (mechanism-A analogue)

def adapt_R(config: SteeringConfig, result) -> SteeringConfig:
    """Next run's config with R from the last run's residuals (``R_adaptation="paper"``, Eq. 4).

    σ̂²_cue = (1/(N−1)) Σ_i (z_cue,i − r_i)², with the true r standing in for the prediction, as in
    the paper; uses the mean over the runs of ``result``.
    """
    dof = np.asarray(result.n_samples, float) - 1.0
    s_vis = float(np.sqrt(np.mean(result.ssq_vis / dof)))
    s_ves = float(np.sqrt(np.mean(result.ssq_ves / dof)))
    if not (s_vis > 0 and s_ves > 0 and math.isfinite(s_vis) and math.isfinite(s_ves)):
        raise ValueError("adapt_R: the run gave no usable residuals (did it diverge at once?)")
    kal = dict(config.kalman, R_adaptation="paper", sigma_vis_hat_rad_s=s_vis, sigma_ves_hat_rad_s=s_ves)
    return config.replace(kalman=kal)


def simulate_R_adapted(config: SteeringConfig, n_runs: int = 10, seed=0, n_convergence_runs: int | None = None,
                       simulate_fn=None, **per_run):
    """Consecutive runs with R re-estimated after every run (2 convergence runs, then ``n_runs``).

    Run j uses ``run_seeds(seed, n_conv + n_runs)[j]``; returns (SimulationResult of the last n_runs,
    list of the (σ̂_vis, σ̂_ves) used in each of them). ``simulate_fn(config, seeds)`` defaults to the
    simulator with ``per_run`` parameters.
    """
    import dataclasses

    from .simulator import per_run_values, prepare, run_prepared, run_seeds

    if simulate_fn is None:
        prep = prepare(config)  # R only changes the estimator, so the rest is built once

        def simulate_fn(c, seeds):
            fresh = dataclasses.replace(prep, config=c, estimators={}) if hasattr(prep, "estimators") else \
                dataclasses.replace(prep, config=c)
            return run_prepared(fresh, seeds, per_run_values(c, len(seeds), per_run))
    n_conv = config.n_convergence_runs if n_convergence_runs is None else int(n_convergence_runs)
    seeds = run_seeds(seed, n_conv + n_runs)
    cfg = config.replace(kalman=dict(config.kalman, R_adaptation="paper"))
    kept, used = [], []
    for j, ss in enumerate(seeds):
        res = simulate_fn(cfg, [ss])
        if j >= n_conv:
            kept.append(res)
            o = kalman_options(cfg)
            used.append((o["sigma_vis_hat_rad_s"], o["sigma_ves_hat_rad_s"]))
        if not res.diverged[0]:
            cfg = adapt_R(cfg, res)
    return concat_results(kept), used


def concat_results(results):
    """One SimulationResult from several (per-run arrays joined; config of the last)."""
    import dataclasses

    first = results[-1]
    arrays = ("J_path", "J_steer", "J_tot", "n_adjustments", "diverged", "n_samples", "peak_yaw_rate_rad_s",
              "ssq_vis", "ssq_ves", "sum_r2")
    kw = {name: np.concatenate([getattr(r, name) for r in results]) for name in arrays}
    kw["seeds"] = [s for r in results for s in r.seeds]
    kw["params"] = {k: np.concatenate([r.params[k] for r in results]) for k in first.params}
    kw["adjustments"] = [a for r in results for a in r.adjustments]
    kw["timeseries"] = [t for r in results for t in r.timeseries]
    return dataclasses.replace(first, **kw)
