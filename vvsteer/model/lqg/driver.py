"""Optimal-control driver: LQR with path preview plus the Kalman yaw-rate estimator (LQG).

A third driver next to the intermittent and the continuous ones, built to ask the paper's open
question (paper §4.3): does an optimal-control driver (Nash & Cole 2018 style) show the sub-unity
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

import dataclasses
import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import control as ct
import numpy as np
from numpy.random import SeedSequence

from ..costs import J_tot as J_total
from ..engine import slots as E
from ..engine.lqg import LQG_SIGNALS, lqg_kernel
from ..engine.streams import RunStreams
from ..result import SimulationResult
from .options import LQGOptions

if TYPE_CHECKING:  # the config holds an LQGOptions: the config, the packing and the simulator are imported late
    from ..config import SteeringConfig

__all__ = ["LQGDriver", "LQGOptions", "LQGResult", "LQG_SIGNALS", "PreviewModel", "lqr_gain", "preview_gains_recursive",
           "preview_model", "simulate_config", "static_estimator"]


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
    """Build the small-angle linear model of the loop with the simulator's Euler steps (docs/model.md)."""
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

    ``options`` (an ``LQGOptions`` or a dict; default ``config.lqg``) with ``changes`` (option=value) on top.
    ``config.perception`` picks the estimator ("kalman" with ``config.kalman`` options, or
    "cue_integration" as its flat-prior limit); costs use ``k_steer`` (default 0.1, as the continuous driver).
    """

    def __init__(self, config: SteeringConfig, options: LQGOptions | dict | None = None, **changes):
        if config.vestibular_rescaling:
            raise ValueError("the LQG driver has no vestibular_rescaling; use kalman alpha_hat='alpha'")
        if config.tau_s or config.tau_m or config.omega_star_noise:
            raise ValueError("the LQG driver supports no tau_s, tau_m or omega_star_noise (use LQG delay_s)")
        base = LQGOptions.from_dict(options) if options is not None else getattr(config, "lqg", LQGOptions())
        self.lqg = LQGOptions.from_dict(base).replace(**changes)
        from ..simulator import prepare

        self.config = config.replace(driver="continuous")
        self.options = self.lqg.resolve(self.config)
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
                from ..kalman import estimator_matrices

                est = estimator_matrices(self.config, alpha, self.prep)
                if est[2].shape[0] != 2:
                    raise ValueError("the LQG driver uses the visual and vestibular yaw cues only; "
                                     "kalman otolith must be off")
            self._est_cache[alpha] = est
        return est

    def simulate(self, n_runs: int | None = None, seed=0, seeds=None, record: bool | int = False,
                 alpha=None) -> LQGResult:
        """Simulate the LQG driver.

        Parameters
        ----------
        n_runs : int, optional
            Number of runs (default 1, or ``len(seeds)``); run i uses ``run_seeds(seed, n_runs)[i]``.
        seed : int or SeedSequence
            Root of the experiment.
        seeds : sequence of SeedSequence or int, optional
            Explicit seeds, one per run.
        record : bool or int
            Keep the time series (``LQG_SIGNALS``) of all runs or of the first ``record``.
        alpha : float or array, optional
            Motion scaling α, scalar or per run (default ``config.alpha``).

        Returns
        -------
        LQGResult
            J_path (m²), J_steer,cont (rad²/s³), J_tot with the LQG ``k_steer`` (Eqs. 5–6).
        """
        from ..engine.packing import batch_params, per_run_values
        from ..simulator import run_seeds, seed_record

        c, prep, o = self.config, self.prep, self.options
        if seeds is None:
            n_runs = 1 if n_runs is None else n_runs
            if not isinstance(n_runs, (int, np.integer)) or n_runs < 1:
                raise ValueError(f"n_runs must be a whole number >= 1, got {n_runs!r}")
            seeds = run_seeds(seed, int(n_runs))
        else:
            seeds = [s if isinstance(s, SeedSequence) else SeedSequence(s) for s in seeds]
        n = len(seeds)
        values = per_run_values(c, n, {} if alpha is None else {"alpha": alpha})
        alphas = values["alpha"]
        prm, iprm, _ = batch_params(prep, values)
        n_max = int(prep.iprm[E.I_NMAX])
        kind, pA, pD, pdx, table = prep.path.numba_args()
        d = o["n_delay"]
        Kx, Kb, Kp = self.K[:5].copy(), self.K[5:5 + d].copy(), self.K[5 + d:].copy()
        ph = math.pi / pD * c.speed_m_s * c.dt_s * np.arange(Kp.size)
        Kp_sine = np.array([np.dot(Kp, np.cos(ph)), np.dot(Kp, np.sin(ph))])
        vesA, vesB, vesC, vesD = prep.ves_filter
        n_rec = n if record is True else int(record)
        outs = np.zeros((n, E.N_OUT))
        timeseries = []
        # each run's sensory numbers, two per step (ν_vis, ν_ves), from its own stream as for the other drivers
        streams = RunStreams()
        rows = min(n, _NOISE_ROWS)
        noise_s, noise_m = np.empty((rows, 2 * n_max)), np.empty((rows, 1))
        for start in range(0, n, rows):
            chunk = seeds[start:start + rows]
            streams.fill(chunk, noise_s, noise_m)
            for j in range(len(chunk)):
                i = start + j
                iprm[i, E.I_RECORD] = int(i < n_rec)
                rec = np.zeros((n_max if i < n_rec else 1, len(LQG_SIGNALS)))
                est = self.estimator(float(alphas[i]))
                lqg_kernel(prm[i], iprm[i], d, noise_s[j], table, vesA, vesB, vesC, vesD, *est, Kx, Kb, Kp, Kp_sine,
                           rec, outs[i])
                if i < n_rec:
                    m = int(outs[i, E.O_N])
                    timeseries.append({name: rec[:m, q].copy() for q, name in enumerate(LQG_SIGNALS)})
        n_s = outs[:, E.O_N]
        div = outs[:, E.O_DIVERGED] > 0
        n_cost = np.where(div, np.maximum(n_s, prep.n_nominal), n_s)
        sum_e2 = outs[:, E.O_SUM_E2] + np.where(div, (n_cost - n_s) * c.max_lateral_error_m ** 2, 0.0)
        Jp = sum_e2 / n_cost
        Js = outs[:, E.O_STEER] / (n_cost * c.dt_s)
        params = {"alpha": np.asarray(alphas, float)}
        return LQGResult(
            config=c, seeds=[seed_record(s) for s in seeds], params=params, J_path=Jp, J_steer=Js,
            J_tot=J_total(Jp, Js, c.k_path, o["k_steer"]), n_adjustments=np.zeros(n, int), diverged=div,
            n_samples=n_s.astype(int), peak_yaw_rate_rad_s=outs[:, E.O_PEAK_R], ssq_vis=outs[:, E.O_SSQ_VIS],
            ssq_ves=outs[:, E.O_SSQ_VES], sum_r2=outs[:, E.O_SUM_R2], adjustments=[], timeseries=timeseries,
            lqg={k: v for k, v in o.items()})


#: Runs whose noise blocks are drawn at a time.
_NOISE_ROWS = 32


def simulate_config(config: SteeringConfig, seeds, values: dict, record: bool | int = False, path=None) -> LQGResult:
    """``simulate`` for ``config.driver="lqg"`` (the driver registry's entry): options from ``config.lqg``.

    Parameters
    ----------
    config : SteeringConfig
        The model, ``driver="lqg"``.
    seeds : list of SeedSequence
        One per run.
    values : dict
        ``per_run_values``; only α may vary from run to run.
    record : bool or int
        Time series of all runs or of the first ``record``.
    path : None
        The LQG driver follows the config's manoeuvre only.

    Returns
    -------
    LQGResult
        With ``config`` the given one.
    """
    if path is not None:
        raise ValueError("the LQG driver follows the config's manoeuvre; path= is not supported")
    for name, arr in values.items():
        if name != "alpha" and np.any(np.asarray(arr) != getattr(config, name)):
            raise ValueError(f"the LQG driver takes only alpha per run, not {name}")
    res = LQGDriver(config).simulate(seeds=seeds, record=record, alpha=values["alpha"])
    return dataclasses.replace(res, config=config)
