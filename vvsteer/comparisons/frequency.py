"""Frequency-response study: the vehicle, the continuous driver loop against motion scaling α, and
empirical (cross-spectral) frequency responses of the simulated continuous and intermittent drivers.

Empirical method. The desired path is a periodic multisine y*(x) = Σ_k a_k sin(ω_k x/v + φ_k)
(Schroeder phases, harmonics of one period of the run), tabulated with ``task.table_path`` and passed to
the simulator. The exogenous signal is the previewed target y_t(t) = y*(X + vT_P), which the driver
uses in ω̂*. With the small-angle ω̂*, Δδ = m_ref − m, where m_ref = K g y_t/(v T_P²) and the loop's
feedback is m = K[ω̂ + (g/T_P) ψ + g Y/(v T_P²)]. Cross-spectra with y_t (``scipy.signal.csd``,
rectangular window over whole periods, the first period dropped) give, at each excited line,

    L̂ = S_{y_t m}/S_{y_t Δδ}     (the loop broken at δ)
    Ĉ = S_{y_t δ}/S_{y_t Δδ}     (the driver: Δδ → δ; continuous: (1/ΔT) e^{−jωΔT/2}/(jω))
    T̂ = S_{y_t Y}/S_{y_t y_t}    (closed loop, target → lateral position)

which are unbiased by the sensory noise because the noise is uncorrelated with y_t. For the
intermittent driver Ĉ is its describing function at this excitation: the paper's statement that the
continuous model "behaves roughly as an average-filtered version" of the intermittent one predicts
Ĉ_int ≈ (1/ΔT) e^{−jωΔT/2}/(jω).
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy import signal

from ..model.config import SteeringConfig
from ..model import linear as lin
from ..model.simulator import run_seeds, seed_record, simulate
from ..model.task import table_path

__all__ = ["Multisine", "EmpiricalResponse", "empirical_response", "analytic_closed_loop", "discrete_closed_loop",
           "FrequencyStudy", "frequency_study", "washout_margins", "intermittent_equivalents", "plot_vehicle_bode",
           "plot_loop_bode", "plot_nyquist", "plot_frf"]


# ============================================================================ excitation


@dataclass(frozen=True)
class Multisine:
    """A periodic multisine desired path (harmonics of one period of ``period_samples`` steps).

    Line amplitudes a_k = amplitude_m / min(ω_k/knee, 1) (m): constant lateral-velocity content below
    ``knee_rad_s``, constant amplitude above. Schroeder phases keep the crest factor low.
    """

    period_samples: int = 4096
    n_periods: int = 6
    omega_min_rad_s: float = 0.3
    omega_max_rad_s: float = 12.0
    n_lines: int = 24
    amplitude_m: float = 0.2
    knee_rad_s: float = 1.0
    dx_m: float = 0.05

    def __post_init__(self):
        if not (isinstance(self.period_samples, (int, np.integer)) and self.period_samples >= 64):
            raise ValueError(f"period_samples must be a whole number >= 64, got {self.period_samples!r}")
        if not (isinstance(self.n_periods, (int, np.integer)) and self.n_periods >= 2):
            raise ValueError(f"n_periods must be a whole number >= 2 (the first is dropped), got {self.n_periods!r}")
        if not (0 < self.omega_min_rad_s < self.omega_max_rad_s):
            raise ValueError(f"need 0 < omega_min_rad_s < omega_max_rad_s, got {self.omega_min_rad_s}, "
                             f"{self.omega_max_rad_s}")
        for name in ("amplitude_m", "knee_rad_s", "dx_m"):
            if not (getattr(self, name) > 0 and math.isfinite(getattr(self, name))):
                raise ValueError(f"{name} must be > 0, got {getattr(self, name)!r}")
        if self.n_lines < 1:
            raise ValueError(f"n_lines must be >= 1, got {self.n_lines!r}")

    def lines(self, dt_s: float):
        """(harmonic indices, ω_k rad/s, a_k m, φ_k rad) of the excited lines."""
        w0 = 2 * math.pi / (self.period_samples * dt_s)
        if self.omega_max_rad_s >= math.pi / dt_s:
            raise ValueError(f"omega_max_rad_s={self.omega_max_rad_s} is above the Nyquist frequency {math.pi / dt_s}")
        if self.omega_min_rad_s < 0.5 * w0:
            raise ValueError(f"omega_min_rad_s={self.omega_min_rad_s} is below the period's base frequency {w0:.4f}; "
                             "use more period_samples")
        ks = np.unique(np.round(np.geomspace(max(self.omega_min_rad_s / w0, 1.0), self.omega_max_rad_s / w0,
                                             self.n_lines)).astype(int))
        w = ks * w0
        amp = self.amplitude_m / np.minimum(w / self.knee_rad_s, 1.0)
        n = ks.size
        phase = -math.pi * np.arange(1, n + 1) * np.arange(n) / n  # Schroeder
        return ks, w, amp, phase

    def path(self, config: SteeringConfig):
        """The multisine as a tabulated ``DesiredPath`` long enough for ``n_periods`` periods plus preview."""
        v, dt = config.speed_m_s, config.dt_s
        _, w, amp, phase = self.lines(dt)
        length = self.n_periods * self.period_samples * dt * v
        x = np.arange(0.0, length + v * config.T_P_s + 50.0, self.dx_m)
        y = np.sum(amp[:, None] * np.sin(w[:, None] * x[None, :] / v + phase[:, None]), axis=0)
        return table_path(x, y, length, "multisine", dx_m=self.dx_m)

    def to_dict(self) -> dict:
        return {k: getattr(self, k) for k in self.__dataclass_fields__}


# ============================================================================ empirical FRF


@dataclass
class EmpiricalResponse:
    """Cross-spectral frequency responses of the simulated driver–vehicle loop at the excited lines."""

    config: SteeringConfig
    multisine: Multisine
    seeds: list
    omega_rad_s: np.ndarray
    loop: np.ndarray  # L̂
    driver: np.ndarray  # Ĉ = δ/Δδ
    closed_loop: np.ndarray  # T̂ = Y/y_t
    coherence: dict  # γ² of y_t with Δδ, m, δ at the lines
    diverged: np.ndarray
    n_used_runs: int
    driver_fit: dict  # Ĉ ≈ G e^{−τ s}/s over the fit band
    elapsed_s: float = 0.0
    analytic: dict = field(default_factory=dict)

    def crossover(self) -> dict:
        """Crossover of |L̂| (log-interpolated between lines) and the phase margin there."""
        return _crossover_from_lines(self.omega_rad_s, self.loop)

    def to_dict(self) -> dict:
        z = lambda a: {"re": np.real(a).tolist(), "im": np.imag(a).tolist(),
                       "mag": np.abs(a).tolist(), "phase_deg": np.degrees(np.angle(a)).tolist()}
        return {"driver": self.config.driver, "alpha": self.config.alpha, "W_vis": self.config.W_vis,
                "omega_rad_s": self.omega_rad_s.tolist(), "loop": z(self.loop), "driver_response": z(self.driver),
                "closed_loop": z(self.closed_loop),
                "coherence": {k: v.tolist() for k, v in self.coherence.items()},
                "diverged_runs": [bool(x) for x in self.diverged], "n_used_runs": self.n_used_runs,
                "driver_fit": self.driver_fit, "crossover": self.crossover(),
                "analytic": {k: z(v) for k, v in self.analytic.items()},
                "multisine": self.multisine.to_dict(), "config": self.config.to_dict(), "seeds": self.seeds,
                "elapsed_s": self.elapsed_s}

    def plot(self, fig=None):
        return plot_frf([self], fig=fig)

    def save(self, out_dir) -> dict:
        from ..io import atomic_savefig, atomic_write_json

        out = Path(out_dir)
        fig = self.plot()
        paths = {"json": atomic_write_json(out / f"frf_{self.config.driver}.json", self.to_dict()),
                 "figure": atomic_savefig(fig, out / f"frf_{self.config.driver}.png")}
        _close(fig)
        return paths


def _crossover_from_lines(omega, L) -> dict:
    mag = np.abs(L)
    idx = np.flatnonzero((mag[:-1] >= 1.0) & (mag[1:] < 1.0))
    if idx.size == 0:
        return {"crossover_rad_s": None, "phase_margin_deg": None}
    i = int(idx[-1])
    f = math.log(mag[i]) / (math.log(mag[i]) - math.log(mag[i + 1]))
    w_c = math.exp(math.log(omega[i]) + f * (math.log(omega[i + 1]) - math.log(omega[i])))
    ph = np.unwrap(np.angle(L))
    ph_c = ph[i] + f * (ph[i + 1] - ph[i])
    pm = (math.degrees(ph_c) + 180.0 + 180.0) % 360.0 - 180.0
    return {"crossover_rad_s": w_c, "phase_margin_deg": pm}


def _driver_fit(omega, C, band) -> dict:
    """Fit Ĉ ≈ G e^{−τ s}/s (the continuous driver's form) — same algebra as the crossover model."""
    fit = lin.crossover_model_fit(omega, C, band)
    return {"gain_1_s": fit["omega_c_rad_s"], "delay_s": fit["tau_e_s"],
            "rms_log_mag_error_db": fit["rms_log_mag_error_db"], "rms_phase_error_deg": fit["rms_phase_error_deg"],
            "band_rad_s": fit["band_rad_s"]}


def empirical_response(config: SteeringConfig | None = None, multisine: Multisine | None = None,
                       n_runs: int = 8, seed: int = 0, fit_band=(0.5, 6.0)) -> EmpiricalResponse:
    """Simulate ``n_runs`` runs on a multisine path and estimate L̂, Ĉ, T̂ cross-spectrally.

    Runs flagged ``diverged`` are left out of the estimate (and counted). ``fit_band`` (rad/s) is
    where Ĉ is fitted by G e^{−τ s}/s.
    """
    t0 = time.perf_counter()
    config = config or SteeringConfig()
    ms = multisine or Multisine()
    if n_runs < 1:
        raise ValueError(f"n_runs must be >= 1, got {n_runs}")
    ks, w, _, _ = ms.lines(config.dt_s)
    path = ms.path(config)
    seeds = run_seeds(seed, n_runs)
    res = simulate(config, seeds=seeds, record=True, path=path)
    v, T_P, K = config.speed_m_s, config.T_P_s, config.K_s
    g = lin.preview_gain(config.omega_star_mode)
    N = ms.period_samples
    fs = 1.0 / config.dt_s
    acc = {name: np.zeros(N // 2 + 1, complex) for name in ("dd", "m", "d", "Y", "yt")}
    auto = {name: np.zeros(N // 2 + 1) for name in ("dd", "m", "d")}
    used = 0
    for ts, div in zip(res.timeseries, res.diverged):
        n = ts["t_s"].size
        n_per = n // N
        if div or n_per < 2:
            continue
        used += 1
        sl = slice(N, n_per * N)
        y_t = path.y(ts["x_m"] + v * T_P)
        dd = ts["delta_error_rad"]
        sig = {"dd": dd, "m": K * g * y_t / (v * T_P**2) - dd, "d": ts["steering_wheel_angle_rad"],
               "Y": ts["y_m"], "yt": y_t}
        for name, x in sig.items():
            _, P = signal.csd(y_t[sl], x[sl], fs=fs, window="boxcar", nperseg=N, noverlap=0, detrend="constant")
            acc[name] += P
            if name in auto:
                _, Pxx = signal.welch(x[sl], fs=fs, window="boxcar", nperseg=N, noverlap=0, detrend="constant")
                auto[name] += Pxx
    if used == 0:
        raise ValueError("every run diverged on the multisine path: no frequency response can be estimated "
                         "(lower Multisine.amplitude_m)")
    L = acc["m"][ks] / acc["dd"][ks]
    C = acc["d"][ks] / acc["dd"][ks]
    T = acc["Y"][ks] / acc["yt"][ks]
    Pyy = acc["yt"][ks].real
    coh = {name: np.abs(acc[name][ks]) ** 2 / (Pyy * auto[name][ks]) for name in auto}
    out = EmpiricalResponse(config, ms, [seed_record(s) for s in seeds], w, L, C, T, coh,
                            np.asarray(res.diverged), used, _driver_fit(w, C, fit_band))
    # analytic counterparts (the continuous driver's loop at the same α, W_vis)
    loop = lin.driver_loop(config.replace(driver="continuous"))
    C_cont = loop.gain_1_s * np.exp(-1j * w * loop.delay_s) / (1j * w)
    L_cont = loop.response(w)
    out.analytic = {"loop_continuous": L_cont, "loop_discrete": lin.discrete_loop_response(loop, config.dt_s, w),
                    "driver_continuous": C_cont,
                    "closed_loop_continuous": analytic_closed_loop(loop, w),
                    "closed_loop_discrete": discrete_closed_loop(loop, config.dt_s, w)}
    out.elapsed_s = time.perf_counter() - t0
    return out


def analytic_closed_loop(loop: lin.DriverLoop, omega_rad_s) -> np.ndarray:
    """T(jω) = Y/y_t = (K g/(v T_P²))·C(jω)·G_Y(jω)/(1 + L(jω)) of the continuous driver (exact delay)."""
    import control as ct

    w = np.asarray(omega_rad_s, float)
    A, b = np.asarray(loop.plant_state.A), np.asarray(loop.plant_state.B)
    G_Y = lin.frequency_response(ct.ss(A, b, _y_row(A.shape[0]), 0.0), w)
    C = loop.gain_1_s * np.exp(-1j * w * loop.delay_s) / (1j * w)
    ref = loop.K_s * loop.preview_gain / (loop.speed_m_s * loop.T_P_s**2)
    return ref * C * G_Y / (1.0 + loop.response(w))


def _y_row(n: int) -> np.ndarray:
    row = np.zeros((1, n))
    row[0, 3] = 1.0  # states v_y, r, ψ, Y, [washout]
    return row


def discrete_closed_loop(loop: lin.DriverLoop, dt_s: float, omega_rad_s) -> np.ndarray:
    """T(e^{jωΔt}) = Y/y_t of the loop the simulator implements (explicit Euler, delay buffer)."""
    import control as ct

    w = np.asarray(omega_rad_s, float)
    F, g, _ = lin.discrete_plant(loop, dt_s)
    n = round(loop.delay_s / dt_s)
    z = np.exp(1j * w * dt_s)
    plant_d = ct.ss(F, g.reshape(-1, 1), _y_row(F.shape[0]), 0.0, dt_s)
    G_Y = np.asarray(ct.frequency_response(plant_d, w).complex).reshape(w.shape)
    C = z ** (-n) * (dt_s * loop.gain_1_s) / (z - 1.0)
    ref = loop.K_s * loop.preview_gain / (loop.speed_m_s * loop.T_P_s**2)
    return ref * C * G_Y / (1.0 + lin.discrete_loop_response(loop, dt_s, w))


# ============================================================================ whole study


@dataclass
class FrequencyStudy:
    """Vehicle responses, the α sweep of the continuous loop, and empirical responses."""

    config: SteeringConfig
    vehicles: dict
    sweep: lin.LoopSweep
    empirical_continuous: EmpiricalResponse
    empirical_intermittent: dict  # α → EmpiricalResponse
    seed: int
    elapsed_s: float = 0.0

    def margins(self) -> list:
        """One entry per α: alpha, crossover_rad_s, phase_margin_deg, gain_margin_db, stable (+ details)."""
        rows = []
        for p in self.sweep.points:
            d = p.to_dict()
            emp = self.empirical_intermittent.get(p.alpha)
            row = {"alpha": d["alpha"], "crossover_rad_s": d["crossover_rad_s"],
                   "phase_margin_deg": d["phase_margin_deg"], "gain_margin_db": d["gain_margin_db"],
                   "stable": d["stable"]}
            row.update({k: v for k, v in d.items() if k not in row})
            if emp is not None:
                cr = emp.crossover()
                row["intermittent_empirical"] = {
                    "crossover_rad_s": cr["crossover_rad_s"], "phase_margin_deg": cr["phase_margin_deg"],
                    "driver_gain_1_s": emp.driver_fit["gain_1_s"], "driver_delay_s": emp.driver_fit["delay_s"],
                    "diverged_runs": int(np.sum(emp.diverged)), "n_runs": int(emp.diverged.size)}
            row["config"] = self.sweep.config.replace(alpha=p.alpha).to_dict()
            row["seed"] = self.seed
            rows.append(row)
        return rows

    def to_dict(self) -> dict:
        return {"config": self.config.to_dict(), "seed": self.seed, "elapsed_s": self.elapsed_s,
                "vehicles": {k: v.to_dict() for k, v in self.vehicles.items()},
                "loop_sweep": {"W_vis": self.sweep.config.W_vis, "pade_order": self.sweep.pade_order,
                               "n_runs": self.sweep.n_runs, "check_n_cones": self.sweep.check_n_cones,
                               "simulator_agrees_linearised": self.sweep.simulator_agrees("linearised"),
                               "simulator_agrees_exact_long": self.sweep.simulator_agrees("long"),
                               "points": self.sweep.to_list()},
                "empirical_continuous": self.empirical_continuous.to_dict(),
                "empirical_intermittent": {str(a): e.to_dict() for a, e in self.empirical_intermittent.items()}}

    # ------------------------------------------------------------------ figures
    def plot_vehicle(self, fig=None):
        return plot_vehicle_bode(self.vehicles, fig=fig)

    def plot_loop_bode(self, fig=None):
        return plot_loop_bode(self.sweep, fig=fig)

    def plot_nyquist(self, fig=None):
        return plot_nyquist(self.sweep, fig=fig)

    def plot_frf(self, fig=None, alphas=(1.0, 0.4)):
        """The continuous driver at α = 1 and the intermittent driver at ``alphas`` (those simulated)."""
        emp = [self.empirical_continuous] + [self.empirical_intermittent[a] for a in alphas
                                             if a in self.empirical_intermittent]
        if len(emp) == 1 and self.empirical_intermittent:
            emp.append(self.empirical_intermittent[max(self.empirical_intermittent)])
        return plot_frf(emp, fig=fig)

    def plot(self) -> dict:
        return {"bode_vehicle": self.plot_vehicle(), "loop_bode": self.plot_loop_bode(),
                "nyquist": self.plot_nyquist(), "frf_intermittent": self.plot_frf()}

    def save(self, out_dir) -> dict:
        """DIR/bode_vehicle.png, loop_bode.png, nyquist.png, frf_intermittent.png, margins.json, frequency.json."""
        from ..io import atomic_savefig, atomic_write_json, json_ready

        out = Path(out_dir)
        paths = {}
        for name, fig in self.plot().items():
            paths[name] = atomic_savefig(fig, out / f"{name}.png")
            _close(fig)
        paths["margins"] = atomic_write_json(out / "margins.json", json_ready(self.margins()))
        paths["frequency"] = atomic_write_json(out / "frequency.json", json_ready(self.to_dict()))
        return paths


def frequency_study(config: SteeringConfig | None = None, alphas=lin.ALPHAS, W_vis: float | None = None,
                    n_runs: int = 10, n_runs_frf: int = 8, seed: int = 0, multisine: Multisine | None = None,
                    intermittent_alphas=lin.ALPHAS, progress: bool = True) -> FrequencyStudy:
    """Run the whole study: vehicles, the continuous-loop α sweep with simulator cross-check, and
    empirical responses of the continuous driver (α = 1) and the intermittent driver (``intermittent_alphas``).

    Seeds: the sweep uses ``seed``; empirical run sets use children of ``seed`` (one per response).

    Parameters
    ----------
    config : SteeringConfig or None
        Task, vehicle and driver parameters (default ``SteeringConfig()``).
    alphas : sequence of float
        Motion scalings α of the continuous-loop sweep (``linear.loop_sweep``).
    W_vis : float or None
        Visual weight W_vis held fixed over the sweep (default ``config.W_vis``).
    n_runs : int
        Simulated runs per α of the sweep's stability cross-check.
    n_runs_frf : int
        Runs per empirical frequency response (multisine path).
    seed : int
        Root seed.
    multisine : Multisine or None
        The multisine desired path of the empirical responses (default ``Multisine()``).
    intermittent_alphas : sequence of float
        α of the intermittent driver's empirical responses.
    progress : bool
        Show a progress bar.

    Returns
    -------
    FrequencyStudy
        The vehicle analyses, the loop sweep (margins, crossover, simulator cross-check per α) and the
        empirical responses L̂, Ĉ, T̂ (continuous at α = 1; intermittent per α); ``elapsed_s`` its wall time.
    """
    from tqdm import tqdm

    t0 = time.perf_counter()
    config = config or SteeringConfig()
    W = config.W_vis if W_vis is None else float(W_vis)
    steps = tqdm(total=3 + len(intermittent_alphas), desc="vvsteer freq", disable=not progress)
    vehicles = {name: lin.vehicle_analysis(veh, name, config.speed_m_s, config.sideslip)
                for name, veh in lin.vehicle_models(config.speed_m_s, config.steering_ratio).items()}
    steps.update()
    sweep = lin.loop_sweep(config, alphas, W, n_runs=n_runs, seed=seed)
    steps.update()
    child = np.random.SeedSequence(seed).spawn(1 + len(intermittent_alphas))
    base = config.replace(W_vis=W)
    cont = empirical_response(base.replace(driver="continuous", alpha=1.0), multisine, n_runs_frf,
                              seed=child[0])
    steps.update()
    inter = {}
    for i, a in enumerate(intermittent_alphas):
        inter[float(a)] = empirical_response(base.replace(driver="intermittent", alpha=float(a)), multisine,
                                             n_runs_frf, seed=child[1 + i])
        steps.update()
    steps.close()
    return FrequencyStudy(config, vehicles, sweep, cont, inter, seed, time.perf_counter() - t0)


def washout_margins(config: SteeringConfig | None = None, break_hz=(0.0, 0.02, 0.05, 0.1, 0.2, 0.5),
                    orders=(1, 2), alphas=(1.0, 0.6, 0.4), W_vis: float | None = None) -> list:
    """Continuous-loop crossover, phase margin and stability with a yaw washout (s/(s + 2πf_b))ⁿ in
    the vestibular channel (``config.cueing``), for each break frequency, order and α. f_b = 0 is
    linear scaling."""
    config = (config or SteeringConfig()).replace(driver="continuous")
    rows = []
    for n in orders:
        for f_b in break_hz:
            cue = {} if f_b == 0 else {"kind": "washout", "washout_break_hz": float(f_b), "washout_order": int(n)}
            for a in alphas:
                pt = lin.analyse_loop(lin.driver_loop(config.replace(cueing=cue), alpha=float(a), W_vis=W_vis))
                rows.append({"washout_order": int(n), "washout_break_hz": float(f_b), "alpha": float(a),
                             "crossover_rad_s": pt.margins["crossover_rad_s"],
                             "phase_margin_deg": pt.margins["phase_margin_deg"], "stable": pt.stable,
                             "slowest_pole_real_1_s": float(np.max(np.real(pt.poles)))})
    return rows


def intermittent_equivalents(config: SteeringConfig | None = None, name: str = "k", values=(100.0, 300.0, 1000.0),
                             multisine: Multisine | None = None, n_runs: int = 8, seed: int = 0) -> list:
    """The intermittent driver's equivalent continuous driver G e^{−τ s}/s and empirical loop crossover
    while one config field (``name``, e.g. "k", "alpha", "sigma_m") or the excitation amplitude
    (``name = "amplitude_m"``) is varied. Same seed for every value (common random numbers)."""
    config = (config or SteeringConfig()).replace(driver="intermittent")
    ms = multisine or Multisine()
    rows = []
    for v in values:
        if name == "amplitude_m":
            cfg, m = config, Multisine(**{**ms.to_dict(), "amplitude_m": float(v)})
        else:
            cfg, m = config.replace(**{name: v}), ms
        e = empirical_response(cfg, m, n_runs, seed)
        rows.append({name: v, "driver_gain_1_s": e.driver_fit["gain_1_s"], "driver_delay_s": e.driver_fit["delay_s"],
                     **e.crossover(), "diverged_runs": int(np.sum(e.diverged))})
    return rows


# ============================================================================ plotting


def _plt():
    import matplotlib.pyplot as plt  # matplotlib falls back to Agg without a display

    return plt


def _close(fig):
    _plt().close(fig)


def _bode_axes(axes_mag, axes_phase) -> np.ndarray:
    """A (2, 1) array of existing axes for ``ct.bode_plot(ax=...)`` (magnitude over phase)."""
    ax = np.empty((2, 1), dtype=object)
    ax[0, 0], ax[1, 0] = axes_mag, axes_phase
    return ax


def _loop_name(alpha: float) -> str:
    """A python-control system name for L at α ("." is not allowed in names)."""
    return f"L at α={alpha:g}".replace(".", "·")


def plot_vehicle_bode(vehicles: dict, omega_rad_s=None, fig=None):
    """Bode plots (``ct.bode_plot``) of r/δ, a_y/δ and Y/δ for each vehicle model, slalom frequency marked."""
    import control as ct  # the vehicles' named transfer functions (``linear.vehicle_transfer_functions``)

    plt = _plt()
    w = np.logspace(-1, 2, 600) if omega_rad_s is None else np.asarray(omega_rad_s)
    fig = fig or plt.figure(figsize=(10, 9))
    axes = fig.subplots(3, 2, sharex=True)
    labels = {"r": ("|r/δ| (1/s)", "r/δ"), "a_y": ("|a_y/δ| ((m/s²)/rad)", "a_y/δ"), "y": ("|Y/δ| (m/rad)", "Y/δ")}
    for name, va in vehicles.items():
        for row, key in enumerate(("r", "a_y", "y")):
            ct.bode_plot(va.tfs[key], w, ax=_bode_axes(axes[row, 0], axes[row, 1]), label=name, title="")
        axes[0, 0].axvline(va.yaw_bandwidth_rad_s, ls=":", lw=0.8, color=axes[0, 0].lines[-1].get_color())
    for row, key in enumerate(("r", "a_y", "y")):
        axes[row, 0].set_ylabel(labels[key][0])
        axes[row, 1].set_ylabel(f"∠{labels[key][1]} (deg)")
        for ax in axes[row]:
            ax.axvline(lin.SLALOM_OMEGA_RAD_S, color="0.5", lw=0.8, ls="--")
            ax.grid(True, which="both", alpha=0.3)
            ax.set_xlabel("")
        if axes[row, 1].get_legend():
            axes[row, 1].get_legend().remove()
    for ax in axes[1:, 0]:
        if ax.get_legend():
            ax.get_legend().remove()
    axes[0, 0].legend(title="dotted: −3 dB bandwidth; dashed: slalom 0.977 rad/s", fontsize=8, title_fontsize=8)
    for ax in axes[-1]:
        ax.set_xlabel("frequency ω (rad/s)")
    fig.suptitle("Vehicle responses to steering-wheel angle δ (both vehicle models)")
    fig.tight_layout()
    return fig


def plot_loop_bode(sweep: lin.LoopSweep, omega_rad_s=None, fig=None):
    """``ct.bode_plot`` of L(jω) (exact delay, named FRDs) for each α with the margins displayed; the
    Padé system of the last α dashed."""
    import control as ct

    plt = _plt()
    w = np.logspace(-1, 1.5, 800) if omega_rad_s is None else np.asarray(omega_rad_s)
    fig = fig or plt.figure(figsize=(9, 7))
    ax = _bode_axes(*fig.subplots(2, 1, sharex=True))
    cmap = plt.get_cmap("viridis")
    loops = sweep.loops()
    for i, (p, loop) in enumerate(zip(sweep.points, loops)):
        col = cmap(i / max(1, len(loops) - 1))
        frd = lin.loop_frd(loop, w, name=_loop_name(p.alpha))
        lab = (f"α={p.alpha:.1f} (c={p.c:.2f}): ω_c={p.margins['crossover_rad_s']:.2f}, "
               f"PM={p.margins['phase_margin_deg']:.0f}°" + ("" if p.stable else " UNSTABLE"))
        ct.bode_plot(frd, ax=ax, color=col, label=lab, display_margins=True, title="", initial_phase=-270.0)
    pade = lin.loop_system(loops[-1], sweep.pade_order)
    ct.bode_plot(pade, w, ax=ax, color="k", linestyle="--", linewidth=0.9, initial_phase=-270.0, title="",
                 label=f"α={sweep.points[-1].alpha:.1f}, Padé order {sweep.pade_order}")
    ax[0, 0].set_ylabel("|L(jω)| (rad/rad)")
    ax[1, 0].set_ylabel("∠L(jω) (deg)")
    ax[1, 0].set_xlabel("frequency ω (rad/s)")
    ax[1, 0].set_ylim(-400, 0)
    ax[0, 0].legend(fontsize=7)
    for a in ax[:, 0]:
        a.grid(True, which="both", alpha=0.3)
    fig.suptitle(f"Continuous driver loop L(s), exact e^(−{loops[0].delay_s:g}s), W_vis={sweep.config.W_vis:g}"
                 " (margins: ct.bode_plot)")
    fig.tight_layout()
    return fig


def plot_nyquist(sweep: lin.LoopSweep, fig=None):
    """``ct.nyquist_plot`` of L(jω), ω ∈ [0.3, 40] rad/s (exact delay, named FRDs), near −1, for each α."""
    import warnings

    import control as ct

    plt = _plt()
    w = np.logspace(-0.5, 1.6, 2000)
    fig = fig or plt.figure(figsize=(7, 6.5))
    ax = fig.subplots()
    cmap = plt.get_cmap("viridis")
    loops = sweep.loops()
    for i, (p, loop) in enumerate(zip(sweep.points, loops)):
        frd = lin.loop_frd(loop, w, name=_loop_name(p.alpha))
        with warnings.catch_warnings():  # a grid without ω = 0 is not a closed contour: no encirclement count
            warnings.simplefilter("ignore", UserWarning)
            ct.nyquist_plot(frd, ax=ax, color=cmap(i / max(1, len(loops) - 1)), mirror_style=False,
                            max_curve_magnitude=1e6, arrows=2, title="",
                            label=f"α={p.alpha:.1f}" + ("" if p.stable else " (unstable)"),
                            unit_circle=(i == 0))
    ax.set_xlim(-3, 1)
    ax.set_ylim(-2.5, 1.5)
    ax.set_aspect("equal")
    ax.axhline(0, color="0.7", lw=0.6)
    ax.axvline(0, color="0.7", lw=0.6)
    ax.set_xlabel("Re L(jω) (rad/rad)")
    ax.set_ylabel("Im L(jω) (rad/rad)")
    ax.legend(fontsize=8, loc="lower right")
    ax.set_title(f"Nyquist, ω ∈ [0.3, 40] rad/s, W_vis={sweep.config.W_vis:g} (+ = −1)")
    fig.tight_layout()
    return fig


def plot_frf(responses: list, fig=None):
    """Empirical driver (Δδ → δ), loop and closed-loop responses against the continuous analytic ones."""
    plt = _plt()
    fig = fig or plt.figure(figsize=(11, 10))
    ax = fig.subplots(3, 2, sharex=True)
    w_a = np.logspace(np.log10(0.25), np.log10(15), 300)
    markers = {"continuous": "s", "intermittent": "o"}
    # analytic continuous-driver curves, one per α among the responses (grey levels)
    alphas = sorted({float(r.config.alpha) for r in responses}, reverse=True)
    shades = {a: str(0.0 + 0.45 * i / max(1, len(alphas) - 1)) for i, a in enumerate(alphas)}
    first = {}
    for r in responses:
        first.setdefault(float(r.config.alpha), r)
    for a, r in first.items():
        loop = lin.driver_loop(r.config.replace(driver="continuous"))
        col = shades[a]
        C_a = loop.gain_1_s * np.exp(-1j * w_a * loop.delay_s) / (1j * w_a)
        if a == alphas[0]:
            ax[0, 0].loglog(w_a, np.abs(C_a), "-", color="k", lw=1,
                            label=f"continuous analytic {loop.gain_1_s:g} e^(−{loop.delay_s:g}s)/s")
            ax[0, 1].semilogx(w_a, np.degrees(np.unwrap(np.angle(C_a))), "-", color="k", lw=1)
        L_a = loop.response(w_a)
        phl = np.degrees(np.unwrap(np.angle(L_a)))
        phl -= 360.0 * np.round((phl[0] + 270.0) / 360.0)
        ax[1, 0].loglog(w_a, np.abs(L_a), "-", color=col, lw=1, label=f"continuous analytic, α={a:g}")
        ax[1, 1].semilogx(w_a, phl, "-", color=col, lw=1)
        ax[2, 0].loglog(w_a, np.abs(analytic_closed_loop(loop, w_a)), "-", color=col, lw=1,
                        label=f"continuous analytic, α={a:g}")
    for i, r in enumerate(responses):
        col = f"C{i}"
        mk = markers.get(r.config.driver, "o")
        lab = f"{r.config.driver}, α={r.config.alpha:g} (simulated)"
        w = r.omega_rad_s
        ax[0, 0].loglog(w, np.abs(r.driver), mk, ms=4, color=col, label=lab)
        ph = np.degrees(np.unwrap(np.angle(r.driver)))
        ph -= 360.0 * np.round((ph[0] + 90.0) / 360.0)
        ax[0, 1].semilogx(w, ph, mk, ms=4, color=col)
        if r.config.driver == "intermittent":
            G, tau = r.driver_fit["gain_1_s"], r.driver_fit["delay_s"]
            C_f = G * np.exp(-1j * w_a * tau) / (1j * w_a)
            ax[0, 0].loglog(w_a, np.abs(C_f), ":", color=col, label=f"   fit {G:.2f} e^(−{tau:.3f}s)/s")
            ax[0, 1].semilogx(w_a, np.degrees(np.unwrap(np.angle(C_f))), ":", color=col)
        ax[1, 0].loglog(w, np.abs(r.loop), mk, ms=4, color=col, label=lab)
        phe = np.degrees(np.unwrap(np.angle(r.loop)))
        phe -= 360.0 * np.round((phe[0] + 240.0) / 360.0)
        ax[1, 1].semilogx(w, phe, mk, ms=4, color=col)
        ax[2, 0].loglog(w, np.abs(r.closed_loop), mk, ms=4, color=col, label=lab)
        ax[2, 1].semilogx(w, r.coherence["dd"], mk, ms=4, color=col, label=lab)
    ax[1, 0].axhline(1.0, color="0.4", lw=0.6, ls="--")
    ax[1, 1].axhline(-180.0, color="0.4", lw=0.6, ls="--")
    ax[0, 0].set_ylabel("|Ĉ| = |δ/Δδ| (rad/rad)")
    ax[0, 1].set_ylabel("∠Ĉ (deg)")
    ax[1, 0].set_ylabel("|L̂| (rad/rad)")
    ax[1, 1].set_ylabel("∠L̂ (deg)")
    ax[2, 0].set_ylabel("|Y/y_t| (m/m)")
    ax[2, 1].set_ylabel("coherence γ²(y_t, Δδ) (–)")
    ax[2, 1].set_ylim(0, 1.05)
    for a in ax[-1]:
        a.set_xlabel("frequency ω (rad/s)")
    for a in ax.flat:
        a.grid(True, which="both", alpha=0.3)
    for a in (ax[0, 0], ax[1, 0], ax[2, 0]):
        a.legend(fontsize=7)
    fig.suptitle("Multisine target, cross-spectral estimates (markers) against the continuous driver's analytic"
                 " responses (lines)", fontsize=10)
    fig.tight_layout()
    return fig
