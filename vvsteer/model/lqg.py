"""Optimal-control driver: LQR with path preview plus the Kalman yaw-rate estimator (LQG).

A third driver next to the intermittent and the continuous ones, built to ask the paper's open
question [P §4.3]: does an optimal-control driver (Nash & Cole 2018 style) show the sub-unity
motion-scaling optimum? It minimises the *same* cost as the continuous driver,

    J_tot = J_path + k_steer J_steer,cont = (1/N) Σ_i [ (y_i − y*_i)² + (k_steer/Δt) δ̇_i² ]      (Eqs. 5–6)

over the linearised (small-angle) driver–vehicle model with the shift-register path preview of
Sharp and of Cole et al. (2006): the previewed path points p_j = y*(X + j v Δt), j = 0…N_p, move one
place per step and the point entering the preview is unknown (zero mean). The control is the
steering rate δ̇, applied after the same delay as the continuous driver (ΔT/2 by default), with the
pending commands as states, so the LQR compensates the delay optimally. The gain comes from
``control.dlqr``. Perception is the only stochastic part, as in the paper: the yaw rate (and v_y)
come from the Kalman filter of ``vvsteer.model.kalman`` (or the static cue integration, as its
flat-prior limit) on [ω_vis, ω_ves] with the efference copy; heading, lateral position and the
previewed path are seen without noise, as the paper's ω̂* is.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import control as ct
import numpy as np
from numba import njit

from .config import SteeringConfig
from .costs import J_tot as J_total
from .engine import _linear_filter_step, accumulate_run_sums
from .perception import per_sample_std, vestibular_cue
from .simulator import SimulationResult, prepare, run_generators, run_seeds, seed_record
from .task import PATH_SINE, path_y
from .vehicle import kinematics_step, vehicle_from_config, vehicle_step

#: Options of the LQG driver and their defaults.
LQG_OPTIONS = {
    "preview_s": 12.0,  # preview horizon N_p Δt (s); the optimal preview gains have decayed long before 12 s
    "delay_s": None,  # control delay (s); None: ΔT/2 of the continuous driver (0.2 s)
    "k_steer": None,  # weight of J_steer,cont in the LQR cost; None: the continuous driver's 0.1
}

# prm slots
(L_DT, L_V, L_ALPHA, L_SIGVIS, L_SIGVES, L_EMAX, L_LENGTH, L_X0, L_Y0, L_PSI0, L_A11, L_A12, L_A21,
 L_A22, L_B1, L_B2, L_PATHA, L_PATHD, L_PATHDX) = range(19)
N_LPRM = 19
(LI_SIDESLIP, LI_SMALLANGLE, LI_PATHKIND, LI_NMAX, LI_DELAY, LI_RECORD) = range(6)
N_LIPRM = 6
#: Recorded columns of the LQG loop.
LQG_SIGNALS = ("t_s", "x_m", "y_m", "y_target_m", "psi_rad", "yaw_rate_rad_s", "omega_vis_rad_s",
               "omega_ves_rad_s", "omega_hat_rad_s", "steering_wheel_angle_rad", "steering_rate_rad_s", "v_y_m_s")


def lqg_options(config: SteeringConfig, **overrides) -> dict:
    """Merged, validated LQG options; ``delay_s`` and ``k_steer`` resolved to numbers."""
    unknown = set(overrides) - set(LQG_OPTIONS)
    if unknown:
        raise ValueError(f"unknown LQG option(s) {sorted(unknown)}; known: {sorted(LQG_OPTIONS)}")
    o = dict(LQG_OPTIONS, **overrides)
    if o["delay_s"] is None:
        o["delay_s"] = config.delta_T_s / 2
    if o["k_steer"] is None:
        o["k_steer"] = config.k_steer if config.k_steer is not None else 0.1
    for key, strict in (("preview_s", True), ("delay_s", False), ("k_steer", True)):
        v = o[key]
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v < 0 or (strict and v == 0):
            raise ValueError(f"LQG {key} must be a finite number {'>' if strict else '>='} 0, got {v!r}")
    for key in ("preview_s", "delay_s"):
        n = o[key] / config.dt_s
        if abs(n - round(n)) > 1e-6:
            raise ValueError(f"LQG {key}={o[key]} must be a whole number of dt_s={config.dt_s} steps")
    o["n_preview"] = int(round(o["preview_s"] / config.dt_s))
    o["n_delay"] = int(round(o["delay_s"] / config.dt_s))
    return o


@dataclass
class PreviewModel:
    """Linear model s_{i+1} = A s_i + B u_i of the driver–vehicle–preview system and its LQR cost.

    s = [v_y, r, ψ, Y, δ, u_{i−1} … u_{i−d}, p_0 … p_Np], u = δ̇ (steering-wheel rad/s);
    stage cost e² + ρ u² with e = Y − p_0 and ρ = k_steer/Δt.
    """

    A: np.ndarray
    B: np.ndarray
    Q: np.ndarray
    R: np.ndarray
    n_delay: int
    n_preview: int

    @property
    def n_plant(self) -> int:
        return 5 + self.n_delay


def preview_model(config: SteeringConfig, F: np.ndarray, g: np.ndarray, opts: dict) -> PreviewModel:
    """Build the small-angle linear model of the loop with the simulator's Euler steps (spec §3.2)."""
    dt, v = config.dt_s, config.speed_m_s
    d, Np = opts["n_delay"], opts["n_preview"]
    n = 5 + d + Np + 1
    A = np.zeros((n, n))
    B = np.zeros((n, 1))
    A[:2, :2] = F
    A[:2, 4] = g  # q_{i+1} = F q_i + g δ_i
    A[2, 2], A[2, 1] = 1.0, dt  # ψ_{i+1} = ψ_i + r_i Δt
    A[3, 3], A[3, 2] = 1.0, v * dt  # Y_{i+1} = Y_i + v ψ_i Δt (+ v_y Δt with sideslip)
    if config.sideslip:
        A[3, 0] = dt
    A[4, 4] = 1.0
    if d == 0:
        B[4, 0] = dt  # δ_{i+1} = δ_i + δ̇_i Δt
    else:
        A[4, 5 + d - 1] = dt  # δ_{i+1} = δ_i + u_{i−d} Δt
        B[5, 0] = 1.0
        for j in range(1, d):
            A[5 + j, 5 + j - 1] = 1.0
    p0 = 5 + d
    for j in range(Np):
        A[p0 + j, p0 + j + 1] = 1.0  # p_j ← p_{j+1}; the last point is new (zero mean)
    c = np.zeros(n)
    c[3], c[p0] = 1.0, -1.0  # e = Y − p_0
    Q = np.outer(c, c)
    R = np.array([[opts["k_steer"] / dt]])
    return PreviewModel(A, B, Q, R, d, Np)


_GAIN_CACHE: dict = {}


def preview_gains_recursive(model: PreviewModel):
    """LQR gain of the preview model without the big Riccati equation (same result as ``augmented``).

    The plant block x = [v_y, r, ψ, Y, δ, pending u] gets ``control.dlqr`` with Q = CᵀC (C picks Y),
    giving K_x and P. The cost-to-go is xᵀPx + 2xᵀΣ_j G_j p_j + c(p) with G_0 = −Cᵀ and
    G_j = A_cᵀ G_{j−1} (A_c = A − BK_x), so the preview gains are K_p,0 = 0 and
    K_p,j = (R + BᵀPB)⁻¹ Bᵀ G_{j−1}, j = 1…N_p (u = −K_x x − Σ_j K_p,j p_j).
    """
    nx = model.n_plant
    Ax, Bx = model.A[:nx, :nx], model.B[:nx]
    Qx = model.Q[:nx, :nx]
    Kx, P, _ = ct.dlqr(Ax, Bx, Qx, model.R)
    Kx = np.asarray(Kx, float)
    Ac = Ax - Bx @ Kx
    M = np.linalg.inv(model.R + Bx.T @ P @ Bx)
    c = np.zeros(nx)
    c[3] = 1.0
    G = -c
    Kp = np.zeros(model.n_preview + 1)
    MB = (M @ Bx.T)[0]
    for j in range(1, model.n_preview + 1):
        Kp[j] = MB @ G
        G = Ac.T @ G
    return np.concatenate([Kx[0], Kp])


def lqr_gain(model: PreviewModel, method: str = "recursive") -> np.ndarray:
    """State-feedback gain K (u = −K s) of the preview model (cached).

    ``recursive``: ``control.dlqr`` on the plant block plus the exact preview recursion
    (``preview_gains_recursive``); ``augmented``: ``control.dlqr`` on the whole model (slow for long previews).
    """
    if method not in ("recursive", "augmented"):
        raise ValueError(f"method={method!r}; expected 'recursive' or 'augmented'")
    key = (method, model.A.tobytes(), model.B.tobytes(), model.Q.tobytes(), model.R.tobytes())
    K = _GAIN_CACHE.get(key)
    if K is None:
        if method == "augmented":
            K = np.asarray(ct.dlqr(model.A, model.B, model.Q, model.R)[0], float)[0]
        else:
            K = preview_gains_recursive(model)
        _GAIN_CACHE[key] = K
        if len(_GAIN_CACHE) > 16:
            _GAIN_CACHE.pop(next(iter(_GAIN_CACHE)))
    return K.copy()


def static_estimator(config: SteeringConfig, F: np.ndarray, g: np.ndarray):
    """The static cue integration (Eqs. 2–3) as the flat-prior filter: r̂ = W_vis z_vis + W_ves z_ves exactly."""
    H = np.array([[0.0, 1.0], [0.0, 1.0]])
    w = np.array([config.W_vis, config.W_ves])
    return F.copy(), g.copy(), H, np.outer(g / g[1], w), np.zeros(2)


@njit(cache=True)
def lqg_kernel(prm, iprm, rng_sense, table, vesA, vesB, vesC, vesD, estF, estG, estH, estK, est_x0,
               Kx, Kb, Kp, Kp_sine, record, out):
    """One run of the LQG driver; ``out`` = [n, Σe², Σδ̇², diverged, Σ(z_vis−r)², Σ(z_ves−r)², Σr², peak |r|].

    For the sine path the preview term Σ_j Kp_j A sin(k(X + j v Δt)) is A[sin(kX) C + cos(kX) S] with
    ``Kp_sine`` = (C, S) = (Σ Kp_j cos(k j v Δt), Σ Kp_j sin(k j v Δt)); other paths sum the points.
    """
    dt = prm[L_DT]
    v = prm[L_V]
    alpha = prm[L_ALPHA]
    n_max = iprm[LI_NMAX]
    d = iprm[LI_DELAY]
    kind = iprm[LI_PATHKIND]
    pA, pD, pdx = prm[L_PATHA], prm[L_PATHD], prm[L_PATHDX]
    Np1 = Kp.size
    ves_state = np.zeros(vesA.shape[0])
    est_x = est_x0.copy()
    buf = np.zeros(d + 1)
    X, Y, psi = prm[L_X0], prm[L_Y0], prm[L_PSI0]
    vy = 0.0
    r = 0.0
    delta = 0.0
    delta_prev = 0.0
    rate = 0.0
    sum_e2 = 0.0
    steer = 0.0
    ssq_vis = 0.0
    ssq_ves = 0.0
    sum_r2 = 0.0
    peak_r = 0.0
    diverged = 0
    n = n_max
    do_record = iprm[LI_RECORD] != 0
    for i in range(n_max):
        if i > 0:
            X, Y, psi = kinematics_step(X, Y, psi, math.cos(psi), math.sin(psi), v, vy, r, dt,
                                        iprm[LI_SIDESLIP] != 0, iprm[LI_SMALLANGLE] != 0)
            delta_prev = delta
            vy, r = vehicle_step(vy, r, delta, prm[L_A11], prm[L_A12], prm[L_A21], prm[L_A22],
                                 prm[L_B1], prm[L_B2], dt)
            delta = delta + rate * dt
        if X >= prm[L_LENGTH]:
            n = i
            break
        y_star = path_y(X, kind, pA, pD, pdx, table)
        e = Y - y_star
        if not (abs(e) <= prm[L_EMAX]) or math.cos(psi) <= 0.0 or not math.isfinite(delta):
            diverged = 1
            n = i
            break
        # --- perception (as the engine): noisy cues, Kalman filter with the efference copy ---------
        nu_vis = prm[L_SIGVIS] * rng_sense.standard_normal()
        nu_ves = prm[L_SIGVES] * rng_sense.standard_normal()
        om_body = _linear_filter_step(ves_state, r, vesA, vesB, vesC, vesD[0])
        om_vis = r + nu_vis
        om_ves = vestibular_cue(om_body, alpha, nu_ves, False)
        if i > 0:
            est_x[:] = estF @ est_x + estG * delta_prev
        z0 = om_vis - (estH[0] @ est_x)
        z1 = om_ves - (estH[1] @ est_x)
        est_x[:] = est_x + estK[:, 0] * z0 + estK[:, 1] * z1
        # --- optimal control: u = −K s with s = [v̂_y, r̂, ψ, Y, δ, pending u, previewed path] ---------
        u = -(Kx[0] * est_x[0] + Kx[1] * est_x[1] + Kx[2] * psi + Kx[3] * Y + Kx[4] * delta)
        for j in range(d):
            u -= Kb[j] * buf[j]
        if kind == PATH_SINE:
            ph = math.pi * X / pD
            u -= pA * (math.sin(ph) * Kp_sine[0] + math.cos(ph) * Kp_sine[1])
        else:
            for j in range(Np1):
                u -= Kp[j] * path_y(X + j * v * dt, kind, pA, pD, pdx, table)
        if d > 0:
            rate = buf[d - 1]
            for j in range(d - 1, 0, -1):
                buf[j] = buf[j - 1]
            buf[0] = u
        else:
            rate = u
        steer += rate * rate
        sum_e2, ssq_vis, ssq_ves, sum_r2, peak_r = accumulate_run_sums(sum_e2, ssq_vis, ssq_ves, sum_r2, peak_r,
                                                                       e, om_vis, om_ves, r)
        if do_record:
            rec = record[i]
            rec[0] = i * dt
            rec[1] = X
            rec[2] = Y
            rec[3] = y_star
            rec[4] = psi
            rec[5] = r
            rec[6] = om_vis
            rec[7] = om_ves
            rec[8] = est_x[1]
            rec[9] = delta
            rec[10] = rate
            rec[11] = vy
    if not diverged and n == n_max:
        diverged = 1
    out[0] = n
    out[1] = sum_e2
    out[2] = steer
    out[3] = diverged
    out[4] = ssq_vis
    out[5] = ssq_ves
    out[6] = sum_r2
    out[7] = peak_r


@dataclass
class LQGResult(SimulationResult):
    """A ``SimulationResult`` of the LQG driver (J_steer is J_steer,cont in rad²/s³), plus its options."""

    lqg: dict = field(default_factory=dict)

    def summary(self) -> dict:
        out = super().summary()
        out["lqg"] = {k: v for k, v in self.lqg.items()}
        return out


class LQGDriver:
    """Prepared LQG driver for one config: the LQR gain (computed once) and the simulator inputs.

    ``config.perception`` picks the estimator ("kalman" with ``config.kalman`` options, or
    "cue_integration" as its flat-prior limit); costs use ``k_steer`` (default 0.1, as the continuous driver).
    """

    def __init__(self, config: SteeringConfig, **options):
        if config.vestibular_rescaling:
            raise ValueError("the LQG driver has no vestibular_rescaling; use kalman alpha_hat='alpha'")
        if config.tau_s or config.tau_m or config.omega_star_noise:
            raise ValueError("the LQG driver supports no tau_s, tau_m or omega_star_noise (use LQG delay_s)")
        self.config = config.replace(driver="continuous")
        self.options = lqg_options(self.config, **options)
        self.prep = prepare(self.config)
        self.model = preview_model(self.config, self.prep.F, self.prep.g, self.options)
        self.K = lqr_gain(self.model)
        self._est_cache: dict = {}

    def with_perception(self, config: SteeringConfig) -> "LQGDriver":
        """The same driver (LQR gain, plant, task) with another perception config (``perception``,
        ``kalman``, σ or W fields); used for run-to-run R adaptation without rebuilding the LQR."""
        import copy
        import dataclasses

        new_cfg = config.replace(driver="continuous")
        free = {"perception", "kalman", "sigma_vis_rad_s", "sigma_ves_rad_s", "W_vis", "alpha"}
        a, b = self.config.to_dict(), new_cfg.to_dict()
        changed = sorted(k for k in a if a[k] != b[k] and k not in free)
        if changed:
            raise ValueError(f"with_perception may change only {sorted(free)}; {changed} differ")
        new = copy.copy(self)
        new.config = new_cfg
        new.prep = dataclasses.replace(self.prep, config=new_cfg)
        if hasattr(new.prep, "estimators"):
            new.prep.estimators = {}
        new._est_cache = {}
        return new

    def estimator(self, alpha: float):
        est = self._est_cache.get(alpha)
        if est is None:
            if self.config.perception == "cue_integration":
                est = static_estimator(self.config, self.prep.F, self.prep.g)
            else:
                from .kalman import estimator_matrices

                est = estimator_matrices(self.config, alpha, self.prep)
                if est[2].shape[0] != 2:
                    raise ValueError("the LQG driver uses the visual and vestibular yaw cues only; "
                                     "kalman otolith must be off")
            self._est_cache[alpha] = est
        return est

    def simulate(self, n_runs: int | None = None, seed=0, seeds=None, record: bool | int = False,
                 alpha=None) -> LQGResult:
        """``n_runs`` runs (run i: ``run_seeds(seed, n)[i]``) at motion scaling ``alpha`` (scalar or per run)."""
        c, prep, o = self.config, self.prep, self.options
        if seeds is None:
            n_runs = 1 if n_runs is None else n_runs
            if not isinstance(n_runs, (int, np.integer)) or n_runs < 1:
                raise ValueError(f"n_runs must be a whole number >= 1, got {n_runs!r}")
            seeds = run_seeds(seed, int(n_runs))
        n = len(seeds)
        alphas = np.broadcast_to(np.asarray(c.alpha if alpha is None else alpha, float), (n,))
        if not np.all(np.isfinite(alphas)) or np.any(alphas < 0):
            raise ValueError(f"alpha must be finite and >= 0, got {alphas}")
        n_max = int(1.5 * prep.n_nominal) + 200
        kind, pA, pD, pdx, table = prep.path.numba_args()
        X0, Y0, psi0 = prep.path.start_state(c.start_state)
        veh = vehicle_from_config(c)
        Av, bv = np.asarray(veh.A, float), np.asarray(veh.B, float)[:, 0]
        prm = np.zeros(N_LPRM)
        prm[[L_DT, L_V, L_EMAX, L_LENGTH, L_X0, L_Y0, L_PSI0]] = [c.dt_s, c.speed_m_s, c.max_lateral_error_m,
                                                                   prep.path.length_m, X0, Y0, psi0]
        prm[L_A11:L_B2 + 1] = [Av[0, 0], Av[0, 1], Av[1, 0], Av[1, 1], bv[0], bv[1]]
        prm[[L_PATHA, L_PATHD, L_PATHDX]] = [pA, pD, pdx]
        prm[L_SIGVIS] = per_sample_std(c.sigma_vis_rad_s, c.dt_s, c.noise_mode)
        prm[L_SIGVES] = per_sample_std(c.sigma_ves_rad_s, c.dt_s, c.noise_mode)
        iprm = np.zeros(N_LIPRM, np.int64)
        iprm[[LI_SIDESLIP, LI_SMALLANGLE, LI_PATHKIND, LI_NMAX, LI_DELAY]] = [
            int(c.sideslip), int(c.kinematics == "small_angle"), kind, n_max, o["n_delay"]]
        d = o["n_delay"]
        Kx, Kb, Kp = self.K[:5].copy(), self.K[5:5 + d].copy(), self.K[5 + d:].copy()
        ph = math.pi / pD * c.speed_m_s * c.dt_s * np.arange(Kp.size)
        Kp_sine = np.array([np.dot(Kp, np.cos(ph)), np.dot(Kp, np.sin(ph))])
        vesA, vesB, vesC, vesD = prep.ves_filter
        n_rec = n if record is True else int(record)
        outs = np.zeros((n, 8))
        timeseries = []
        for i, ss in enumerate(seeds):
            p = prm.copy()
            p[L_ALPHA] = alphas[i]
            ip = iprm.copy()
            ip[LI_RECORD] = int(i < n_rec)
            rec = np.zeros((n_max, len(LQG_SIGNALS))) if i < n_rec else np.zeros((1, len(LQG_SIGNALS)))
            est = self.estimator(float(alphas[i]))
            rs, _ = run_generators(ss)
            lqg_kernel(p, ip, rs, table, vesA, vesB, vesC, vesD, *est, Kx, Kb, Kp, Kp_sine, rec, outs[i])
            if i < n_rec:
                m = int(outs[i, 0])
                timeseries.append({name: rec[:m, j].copy() for j, name in enumerate(LQG_SIGNALS)})
        n_s = outs[:, 0]
        div = outs[:, 3] > 0
        n_cost = np.where(div, np.maximum(n_s, prep.n_nominal), n_s)
        sum_e2 = outs[:, 1] + np.where(div, (n_cost - n_s) * c.max_lateral_error_m ** 2, 0.0)
        Jp = sum_e2 / n_cost
        Js = outs[:, 2] / (n_cost * c.dt_s)
        params = {"alpha": np.asarray(alphas, float)}
        return LQGResult(
            config=c, seeds=[seed_record(s) for s in seeds], params=params, J_path=Jp, J_steer=Js,
            J_tot=J_total(Jp, Js, c.k_path, o["k_steer"]), n_adjustments=np.zeros(n, int), diverged=div,
            n_samples=n_s.astype(int), peak_yaw_rate_rad_s=outs[:, 7], ssq_vis=outs[:, 4], ssq_ves=outs[:, 5],
            sum_r2=outs[:, 6], adjustments=[], timeseries=timeseries,
            lqg={k: v for k, v in o.items()})


def simulate_lqg(config: SteeringConfig | None = None, n_runs: int | None = None, seed=0, seeds=None,
                 record: bool | int = False, alpha=None, **options) -> LQGResult:
    """Simulate the LQG driver; ``options`` are ``LQG_OPTIONS`` (preview_s, delay_s, k_steer)."""
    return LQGDriver(config or SteeringConfig(perception="kalman"), **options).simulate(
        n_runs, seed=seed, seeds=seeds, record=record, alpha=alpha)
