"""Linear (frequency-domain) view of the vehicle and of the continuous driver loop (spec
kalman_and_vehicle.md §3–4), with python-control.

Vehicle: r/δ, a_y/δ and y/δ transfer functions, DC gains, −3 dB bandwidth, natural frequencies and
damping of the lateral modes.

Driver loop: the continuous driver of paper §2.2 (δ̇(t) = (1/ΔT)·Δδ(t − ΔT/2), Δδ = −K(ω̂ − ω̂*),
ω̂ = c·r with c = W_vis + W_ves·α) linearised for small angles and broken at the steering-wheel
angle δ:

    L(s) = (K/ΔT)·e^{−τ s}/s · [c·G_r + (g/T_P)·G_r/s + (g/(v T_P²))·G_Y],   τ = ΔT/2 + τ_s + τ_m

(g = 2 for the arc forms of ω̂*, 1 for the bearing form; G_Y = v G_r/s² without sideslip and
(G_vy + v G_r/s)/s with it). python-control 0.10.2 has no exact delay: frequency responses multiply
the rational part by e^{−jωτ} analytically; a Padé approximant is used only for time simulation and
closed-loop poles. ``discrete_loop_response`` gives the loop the simulator actually implements
(explicit Euler at Δt, delay buffer), for checking empirical estimates.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import control as ct
import numpy as np

from .config import SteeringConfig
from .vehicle import FITTED_SPEED_M_S, fitted_2state, single_track, vehicle_from_config

#: α values of the motion-scaling sweep (paper §2.2).
ALPHAS = (0.0, 0.2, 0.4, 0.6, 0.8, 1.0)
#: Slalom frequency for D = 62.5 m at 70 km/h (spec model.md §2), rad/s.
SLALOM_OMEGA_RAD_S = math.pi * FITTED_SPEED_M_S / 62.5
#: Default frequency grid (rad/s) for loop analysis (Nyquist winding, crossover-model fits).
OMEGA_GRID_RAD_S = np.logspace(-2.5, 2.5, 4001)
#: Grid of the margins' FRD (``ct.stability_margins`` interpolates it with splines).
MARGIN_GRID_RAD_S = np.logspace(-2, 2, 1000)


# ============================================================================ vehicle


def vehicle_models(speed_m_s: float = FITTED_SPEED_M_S, steering_ratio: float = 12.0) -> dict:
    """The two vehicle models of ``vvsteer.model.vehicle``, by name."""
    return {"fitted_2state": fitted_2state(), "single_track": single_track(speed_m_s, steering_ratio)}


def lateral_position_tf(vehicle: ct.StateSpace, speed_m_s: float, sideslip: bool = False) -> ct.TransferFunction:
    """G_Y = Y/δ (m/rad) for small angles: Ẏ = vψ (+ v_y with sideslip), ψ̇ = r.

    Without sideslip G_Y = v·G_r/s²; with it G_Y = (G_vy + v·G_r/s)/s.
    """
    A, b = _plant_with_kinematics(vehicle, speed_m_s, sideslip)
    return ct.ss2tf(ct.ss(A, b.reshape(-1, 1), [[0.0, 0.0, 0.0, 1.0]], 0.0))


def vehicle_transfer_functions(vehicle: ct.StateSpace, speed_m_s: float = FITTED_SPEED_M_S,
                               sideslip: bool = False) -> dict:
    """{"r": r/δ [1/s], "a_y": a_y/δ [(m/s²)/rad], "y": Y/δ [m/rad]} of a ``vehicle`` StateSpace.

    δ is the steering-wheel angle; a_y = v̇_y + u·r (the otolith input).
    """
    return {"r": ct.ss2tf(vehicle[1, 0]), "a_y": ct.ss2tf(vehicle[2, 0]),
            "y": lateral_position_tf(vehicle, speed_m_s, sideslip)}


def bode_data(sys, omega_rad_s, delay_s: float = 0.0):
    """(|G(jω)|, ∠G(jω) in degrees, unwrapped) of an LTI system times e^{−jωτ} (exact delay τ)."""
    omega = np.asarray(omega_rad_s, float)
    resp = frequency_response(sys, omega) * np.exp(-1j * omega * delay_s)
    return np.abs(resp), np.degrees(np.unwrap(np.angle(resp)))


def frequency_response(sys, omega_rad_s) -> np.ndarray:
    """Complex G(jω) of a SISO python-control system on a grid (rad/s).

    Continuous state-space systems are evaluated as C (jωI − A)⁻¹ B + D with one batched linear
    solve (numerically as safe as python-control's per-frequency solve, and much faster).
    """
    omega = np.asarray(omega_rad_s, float)
    if isinstance(sys, ct.StateSpace) and sys.isctime() and sys.ninputs == 1 and sys.noutputs == 1:
        A, B, C, D = (np.asarray(m, float) for m in (sys.A, sys.B, sys.C, sys.D))
        n = A.shape[0]
        if n == 0:
            return np.full(omega.shape, complex(D[0, 0]))
        w = omega.reshape(-1)
        M = 1j * w[:, None, None] * np.eye(n) - A
        x = np.linalg.solve(M, np.broadcast_to(B.astype(complex), (w.size, n, 1)))
        return ((C @ x)[:, 0, 0] + D[0, 0]).reshape(omega.shape)
    return np.asarray(ct.frequency_response(sys, omega).complex).reshape(omega.shape)


@dataclass
class VehicleResponse:
    """Frequency-domain facts of one vehicle model (δ = steering-wheel angle, rad)."""

    name: str
    tfs: dict
    dc_yaw_gain_1_s: float  # r/δ at DC
    dc_lat_acc_gain: float  # a_y/δ at DC, (m/s²)/rad
    yaw_bandwidth_rad_s: float  # −3 dB of r/δ
    lat_acc_bandwidth_rad_s: float
    natural_frequencies_rad_s: np.ndarray
    damping: np.ndarray
    poles: np.ndarray
    yaw_gain_at_slalom: float  # |r/δ| at 0.977 rad/s
    yaw_phase_at_slalom_deg: float

    def to_dict(self) -> dict:
        return {"name": self.name, "dc_yaw_gain_1_s": self.dc_yaw_gain_1_s,
                "dc_lat_acc_gain_m_s2_rad": self.dc_lat_acc_gain,
                "yaw_bandwidth_rad_s": self.yaw_bandwidth_rad_s,
                "lat_acc_bandwidth_rad_s": self.lat_acc_bandwidth_rad_s,
                "natural_frequencies_rad_s": [float(x) for x in self.natural_frequencies_rad_s],
                "damping": [float(x) for x in self.damping],
                "poles": [[float(p.real), float(p.imag)] for p in self.poles],
                "slalom_omega_rad_s": SLALOM_OMEGA_RAD_S,
                "yaw_gain_at_slalom_1_s": self.yaw_gain_at_slalom,
                "yaw_phase_at_slalom_deg": self.yaw_phase_at_slalom_deg,
                "tfs": {k: str(v) for k, v in self.tfs.items()}}


def vehicle_analysis(vehicle: ct.StateSpace, name: str | None = None, speed_m_s: float = FITTED_SPEED_M_S,
                     sideslip: bool = False) -> VehicleResponse:
    """DC gains, −3 dB bandwidths (``ct.bandwidth``), modes (``ct.damp``) and the slalom-frequency gain."""
    tfs = vehicle_transfer_functions(vehicle, speed_m_s, sideslip)
    wn, zeta, poles = ct.damp(vehicle, doprint=False)
    g = complex(frequency_response(tfs["r"], [SLALOM_OMEGA_RAD_S])[0])
    return VehicleResponse(
        name=name or vehicle.name, tfs=tfs,
        dc_yaw_gain_1_s=float(np.squeeze(ct.dcgain(tfs["r"]))),
        dc_lat_acc_gain=float(np.squeeze(ct.dcgain(tfs["a_y"]))),
        yaw_bandwidth_rad_s=float(ct.bandwidth(tfs["r"])),
        lat_acc_bandwidth_rad_s=float(ct.bandwidth(tfs["a_y"])),
        natural_frequencies_rad_s=np.asarray(wn), damping=np.asarray(zeta), poles=np.asarray(poles),
        yaw_gain_at_slalom=abs(g), yaw_phase_at_slalom_deg=math.degrees(np.angle(g)))


# ============================================================================ driver loop


def perceived_yaw_gain(alpha: float, W_vis: float, vestibular_rescaling: bool = False) -> float:
    """c = ω̂/r of Eq. 2 without noise: W_vis + W_ves·α; with rescaling (mechanism B) c = 1.

    At α = 0 with rescaling, the vestibular cue is dropped (``B_alpha0 = "vis_only"``): c = 1.
    """
    if not (0.0 <= W_vis <= 1.0):
        raise ValueError(f"W_vis must be in [0, 1], got {W_vis!r}")
    if alpha < 0 or not math.isfinite(alpha):
        raise ValueError(f"alpha must be finite and >= 0, got {alpha!r}")
    if vestibular_rescaling:
        return 1.0
    return W_vis + (1.0 - W_vis) * alpha


def preview_gain(omega_star_mode: str) -> float:
    """g in the small-angle ω̂* = g·[(y*(X + vT_P) − Y) − vT_P ψ]/(v T_P²): 2 (arc forms), 1 (bearing)."""
    if omega_star_mode in ("arc", "arc_small_angle"):
        return 2.0
    if omega_star_mode == "bearing":
        return 1.0
    raise ValueError(f"omega_star_mode={omega_star_mode!r}; expected 'arc', 'arc_small_angle' or 'bearing'")


@dataclass(frozen=True)
class DriverLoop:
    """L(s) = rational(s)·e^{−delay_s·s}: the continuous driver–vehicle loop broken at δ.

    ``rational`` includes the driver's integrator (δ̇ → δ); ``plant_state`` is the vehicle with
    kinematics (states v_y, r, ψ, Y, then any washout states), with output row
    q = c r + (g/T_P) ψ + g Y/(v T_P²) such that Δδ = −K·q + K g y*(X + vT_P)/(v T_P²). With a yaw
    washout W(s) in ``config.cueing`` the yaw-rate term is (W_vis + W_ves α W(s))·r.
    """

    rational: ct.StateSpace
    delay_s: float
    alpha: float
    W_vis: float
    c: float
    K_s: float
    T_P_s: float
    gain_1_s: float  # 1/ΔT
    preview_gain: float
    speed_m_s: float
    plant_state: ct.StateSpace
    yaw_only: ct.StateSpace  # L_r rational part: (K/ΔT) c G_r / s
    vestibular_coefficient: float = 0.0  # k_v in ω̂ = W_vis,eff r + k_v ω_body (W_ves α, or W_ves under B)
    washout: ct.StateSpace | None = None  # continuous yaw washout W(s) on the vestibular channel
    washout_discrete: ct.StateSpace | None = None  # the engine's discrete filter F(z)
    vehicle_kinematics: tuple = ()  # (A, b) of [v_y, r, ψ, Y], without the washout states

    def response(self, omega_rad_s) -> np.ndarray:
        """L(jω) with the exact delay."""
        return loop_frequency_response(self, omega_rad_s)

    def yaw_response(self, omega_rad_s) -> np.ndarray:
        """L_r(jω) = (K/ΔT)·c·G_r(jω)·e^{−jωτ}/(jω), the yaw-rate loop alone."""
        omega = np.asarray(omega_rad_s, float)
        return frequency_response(self.yaw_only, omega) * np.exp(-1j * omega * self.delay_s)


def _plant_with_kinematics(vehicle: ct.StateSpace, speed_m_s: float, sideslip: bool):
    """(A, b) of x = [v_y, r, ψ, Y] with ψ̇ = r, Ẏ = vψ (+ v_y): the small-angle plant."""
    A2, b2 = np.asarray(vehicle.A), np.asarray(vehicle.B)[:, 0]
    A = np.zeros((4, 4))
    A[:2, :2] = A2
    A[2, 1] = 1.0
    A[3, 2] = speed_m_s
    if sideslip:
        A[3, 0] = 1.0
    b = np.zeros(4)
    b[:2] = b2
    return A, b


def _with_driver_integrator(A, b, q, k) -> ct.StateSpace:
    """ẋ = A x + b δ, ż = k·q x, output z: the plant's feedback q integrated by the driver (k = K/ΔT)."""
    n = A.shape[0]
    AL = np.zeros((n + 1, n + 1))
    AL[:n, :n] = A
    AL[n, :n] = k * np.asarray(q, float)
    BL = np.zeros((n + 1, 1))
    BL[:n, 0] = b
    CL = np.zeros((1, n + 1))
    CL[0, n] = 1.0
    return ct.ss(AL, BL, CL, 0.0)


def driver_loop(config: SteeringConfig | None = None, alpha: float | None = None,
                W_vis: float | None = None, vestibular_rescaling: bool | None = None,
                K_s: float | None = None, T_P_s: float | None = None) -> DriverLoop:
    """The continuous driver's loop L(s) (spec kalman_and_vehicle.md §4) for one configuration.

    α, W_vis, rescaling, K and T_P default to the config's values. Only the static cue-integration
    estimator (``perception = "cue_integration"``) is linearised; a yaw washout in ``config.cueing``
    is included (canal dynamics are not).
    """
    c0 = config or SteeringConfig(driver="continuous")
    if c0.perception != "cue_integration":
        raise ValueError(f"perception={c0.perception!r}: the linear loop covers only 'cue_integration'")
    if c0.omega_star_reference != "heading":
        raise ValueError(f"omega_star_reference={c0.omega_star_reference!r}: the linear loop has the heading's ω̂*")
    alpha = c0.alpha if alpha is None else float(alpha)
    W_vis = c0.W_vis if W_vis is None else float(W_vis)
    resc = c0.vestibular_rescaling if vestibular_rescaling is None else bool(vestibular_rescaling)
    K = c0.K_s if K_s is None else float(K_s)
    T_P = c0.T_P_s if T_P_s is None else float(T_P_s)
    if not (K > 0 and math.isfinite(K)):
        raise ValueError(f"K_s must be > 0, got {K!r}")
    if not (T_P > 0 and math.isfinite(T_P)):
        raise ValueError(f"T_P_s must be > 0, got {T_P!r}")
    c = perceived_yaw_gain(alpha, W_vis, resc)
    W_eff = 1.0 if (resc and alpha == 0.0) else W_vis
    k_v = c - W_eff  # W_ves·α, or W_ves with rescaling (B), 0 at α = 0 under B
    washout, washout_d = _washout_of(c0)
    g = preview_gain(c0.omega_star_mode)
    v = c0.speed_m_s
    veh = vehicle_from_config(c0)
    A4, b4 = _plant_with_kinematics(veh, v, c0.sideslip)
    q4 = np.array([0.0, W_eff, g / T_P, g / (v * T_P**2)])
    A, b, q = _with_vestibular_channel(A4, b4, q4, 1, k_v, washout)
    plant = ct.ss(A, b.reshape(-1, 1), q.reshape(1, -1), 0.0, name="plant_q")
    gain = 1.0 / c0.delta_T_s
    rational = _with_driver_integrator(A, b, q, K * gain)
    Ay, by, qy = _with_vestibular_channel(np.asarray(veh.A), np.asarray(veh.B)[:, 0], np.array([0.0, W_eff]), 1,
                                          k_v, washout)
    yaw_only = _with_driver_integrator(Ay, by, qy, K * gain)
    delay = c0.delta_T_s / 2.0 + c0.tau_s + c0.tau_m
    return DriverLoop(rational, delay, alpha, W_vis, c, K, T_P, gain, g, v, plant, yaw_only, k_v, washout,
                      washout_d, (A4, b4))


def _washout_of(config):
    """(continuous W(s), discrete engine filter) of ``config.cueing``'s yaw washout, or (None, None)."""
    if not config.cueing:
        return None, None
    from .cueing import cueing_options, vestibular_system, yaw_washout_tf

    if isinstance(config.kalman, dict) and config.kalman.get("scc"):
        raise ValueError("kalman['scc']: canal dynamics in the vestibular channel are not in the linear loop")
    opts = cueing_options(config.cueing)
    if opts["kind"] != "washout" or opts["washout_break_hz"] == 0.0:
        return None, None
    return (ct.ss(yaw_washout_tf(opts["washout_break_hz"], opts["washout_order"])),
            vestibular_system(config))


def _with_vestibular_channel(A, b, q, r_index, k_v, washout):
    """Add the vestibular yaw channel k_v·W(s)·r to the feedback row q (W = 1 without a washout).

    Washout states w: ẇ = A_w w + B_w r, ω_body = C_w w + D_w r (continuous or discrete alike).
    """
    A, b, q = np.asarray(A, float), np.asarray(b, float), np.asarray(q, float).copy()
    if washout is None:
        q[r_index] += k_v
        return A, b, q
    Aw, Bw, Cw, Dw = (np.asarray(m, float) for m in (washout.A, washout.B, washout.C, washout.D))
    n, nw = A.shape[0], Aw.shape[0]
    AA = np.zeros((n + nw, n + nw))
    AA[:n, :n] = A
    AA[n:, n:] = Aw
    AA[n:, r_index] = Bw[:, 0]
    bb = np.concatenate([b, np.zeros(nw)])
    qq = np.concatenate([q, k_v * Cw[0]])
    qq[r_index] += k_v * Dw[0, 0]
    return AA, bb, qq


def loop_frequency_response(loop: DriverLoop, omega_rad_s) -> np.ndarray:
    """L(jω) = rational(jω)·e^{−jωτ}: the exact delay applied analytically."""
    omega = np.asarray(omega_rad_s, float)
    return frequency_response(loop.rational, omega) * np.exp(-1j * omega * loop.delay_s)


def pade_delay(delay_s: float, order: int = 6) -> ct.TransferFunction:
    """Padé approximant of e^{−τ s} (``ct.pade``), for time simulation and closed-loop poles only."""
    if order < 1:
        raise ValueError(f"Padé order must be >= 1, got {order}")
    num, den = ct.pade(delay_s, order)
    return ct.tf(num, den)


def pade_loop(loop: DriverLoop, order: int = 6) -> ct.StateSpace:
    """The rational part in series with the Padé delay."""
    return ct.series(ct.ss(pade_delay(loop.delay_s, order)), loop.rational)


def closed_loop_poles(loop: DriverLoop, order: int = 6) -> np.ndarray:
    """Poles of 1/(1 + L) with a Padé delay of ``order`` (``ct.poles(ct.feedback(L, 1))``)."""
    return np.asarray(ct.poles(ct.feedback(pade_loop(loop, order), 1)))


def poles_stable(poles, tol: float = 1e-9) -> bool:
    """All closed-loop poles strictly in the left half plane."""
    return bool(np.all(np.real(poles) < -tol))


def nyquist_stable(loop: DriverLoop, omega_rad_s=OMEGA_GRID_RAD_S) -> bool:
    """Nyquist criterion with the exact delay: closed-loop RHP poles Z = N_cw + P, P = 0.

    The contour is indented to the right of the n poles at s = 0; L → 0 as |s| → ∞. The winding of
    1 + L is 2·Δarg(1 + L(jω)) over ω ∈ (0, ∞) minus nπ from the indentation.
    """
    ol_poles = np.asarray(ct.poles(loop.rational))
    n0 = int(np.sum(np.abs(ol_poles) < 1e-8))
    if np.any(np.real(ol_poles[np.abs(ol_poles) >= 1e-8]) > 0):
        raise ValueError("open-loop poles in the right half plane: the P = 0 Nyquist count does not apply")
    omega = np.asarray(omega_rad_s, float)
    ph = np.unwrap(np.angle(1.0 + loop_frequency_response(loop, omega)))
    d_arg = 2.0 * (ph[-1] - ph[0]) - n0 * math.pi
    n_cw = -d_arg / (2.0 * math.pi)
    return bool(abs(n_cw) < 0.25)


def loop_margins(loop: DriverLoop, omega_rad_s=MARGIN_GRID_RAD_S) -> dict:
    """Crossover frequency, phase and gain margins of L(jω) with the exact delay.

    All crossings come from ``ct.stability_margins(ct.frd(L(jω), ω), returnall=True)``. The loop
    is conditionally stable (phase starts near −270° at low frequency): ``gain_margin_db`` is the
    gain increase margin at the first −180° crossing above the gain crossover, and
    ``gain_reduction_margin_db`` (≤ 0 dB) is at the last −180° crossing below it. ``phase_margin_deg``
    is at the (highest) gain crossover. ``stable_margins`` is the margins' verdict: PM > 0, GM > 0
    and |L| > 1 at every −180° crossing below crossover.
    """
    omega = np.asarray(omega_rad_s, float)
    L = loop_frequency_response(loop, omega)
    gm, pm, sm, wpc, wgc, wms = ct.stability_margins(ct.frd(L, omega), returnall=True)
    gm, pm, wpc, wgc = (np.atleast_1d(np.asarray(x, float)) for x in (gm, pm, wpc, wgc))
    ok = np.isfinite(wgc) & (wgc > 0)
    wgc, pm = wgc[ok], pm[ok]
    ok = np.isfinite(wpc) & (wpc > 0)
    wpc, gm = wpc[ok], gm[ok]
    listed = wpc < 30.0  # the delay adds a −180° crossing every 2π/τ; list the low ones
    out = {"all_gain_crossovers_rad_s": wgc.tolist(), "all_phase_margins_deg": pm.tolist(),
           "all_phase_crossovers_rad_s": wpc[listed].tolist(),
           "all_gain_margins_db": (20 * np.log10(gm[listed])).tolist(),
           "stability_margin": float(np.min(np.atleast_1d(sm))) if np.size(sm) else float("nan")}
    if wgc.size == 0:
        out.update(crossover_rad_s=float("nan"), phase_margin_deg=float("nan"), gain_margin_db=float("nan"),
                   gain_reduction_margin_db=float("nan"), stable_margins=False)
        return out
    i = int(np.argmax(wgc))
    w_c = float(wgc[i])
    # phase margin from the exact phase (mod 360 into (−180, 180]) at the crossover
    pm_c = float(pm[i])
    above = wpc > w_c
    below = wpc < w_c
    gm_up = float(20 * np.log10(np.min(gm[above]))) if np.any(above) else float("inf")
    gm_low = float(20 * np.log10(np.max(gm[below]))) if np.any(below) else float("-inf")
    stable = bool(np.all(pm > 0) and gm_up > 0 and np.all(gm[below] < 1.0))
    out.update(crossover_rad_s=w_c, phase_margin_deg=pm_c, gain_margin_db=gm_up,
               gain_reduction_margin_db=gm_low, stable_margins=stable)
    return out


def crossover_model_fit(omega_rad_s, L, band=None) -> dict:
    """Least-squares fit of McRuer's crossover model L ≈ ω_c e^{−τ_e s}/s.

    log L(jω) − log(ω_c/(jω)) + jωτ_e = 0 is linear in (log ω_c, τ_e): the real part gives log ω_c
    (log-magnitude fit), the imaginary part τ_e (phase fit, with the phase unwrapped near −90°).
    ``band`` = (ω_lo, ω_hi) restricts the fit. Returns ω_c (rad/s), τ_e (s) and the rms errors.
    """
    omega = np.asarray(omega_rad_s, float)
    L = np.asarray(L, complex)
    if band is not None:
        sel = (omega >= band[0]) & (omega <= band[1])
        omega, L = omega[sel], L[sel]
    if omega.size < 2:
        raise ValueError("crossover_model_fit needs at least 2 frequencies in the band")
    lnmag = np.log(np.abs(L) * omega)
    ph = np.unwrap(np.angle(L * 1j))  # ∠L + 90°, should be −ωτ_e
    ph -= 2 * math.pi * np.round(ph[0] / (2 * math.pi))
    log_wc = float(np.mean(lnmag))
    tau = float(-np.sum(omega * ph) / np.sum(omega**2))
    return {"omega_c_rad_s": math.exp(log_wc), "tau_e_s": tau,
            "rms_log_mag_error_db": float(20 / math.log(10) * np.sqrt(np.mean((lnmag - log_wc) ** 2))),
            "rms_phase_error_deg": float(np.degrees(np.sqrt(np.mean((ph + omega * tau) ** 2)))),
            "band_rad_s": [float(omega[0]), float(omega[-1])]}


def discrete_loop_response(loop: DriverLoop, dt_s: float, omega_rad_s) -> np.ndarray:
    """L(e^{jωΔt}) of the loop the simulator implements (spec model.md §3.2, §7).

    x_i = (I + AΔt) x_{i−1} + bΔt δ_{i−1}; Δδ_i = −K q(x_i); δ̇_i = Δδ_{i−d}/ΔT;
    δ_i = δ_{i−1} + δ̇_{i−1}Δt. So L(z) = K q (zI − F)⁻¹ g · z^{−d} (Δt/ΔT)/(z − 1).
    """
    n = round(loop.delay_s / dt_s)
    if abs(n * dt_s - loop.delay_s) > 1e-9:
        raise ValueError(f"delay {loop.delay_s} s is not a whole number of dt_s={dt_s} steps")
    F, g, q = discrete_plant(loop, dt_s)
    plant_d = ct.ss(F, g.reshape(-1, 1), q.reshape(1, -1), 0.0, dt_s)
    omega = np.asarray(omega_rad_s, float)
    z = np.exp(1j * omega * dt_s)
    Gq = np.asarray(ct.frequency_response(plant_d, omega).complex).reshape(omega.shape)
    return loop.K_s * Gq * z ** (-n) * (dt_s * loop.gain_1_s) / (z - 1.0)


def discrete_plant(loop: DriverLoop, dt_s: float):
    """(F, g, q) of the simulator's plant: Euler vehicle and kinematics, the engine's discrete washout.

    x_i = F x_{i−1} + g δ_{i−1}; the feedback is q·x_i (states v_y, r, ψ, Y, washout).
    """
    A4, b4 = loop.vehicle_kinematics
    q_rows = np.asarray(loop.plant_state.C, float)[0]
    q4 = q_rows[:4].copy()
    washout = loop.washout_discrete if loop.washout is not None else None
    if washout is not None and abs(washout.dt - dt_s) > 1e-12:
        raise ValueError(f"the washout was discretised at dt={washout.dt}, not dt_s={dt_s}")
    if washout is None:
        return np.eye(4) + A4 * dt_s, b4 * dt_s, q4
    q4[1] -= loop.vestibular_coefficient * float(np.asarray(loop.washout.D)[0, 0])  # visual part only
    return _with_vestibular_channel(np.eye(4) + A4 * dt_s, b4 * dt_s, q4, 1, loop.vestibular_coefficient, washout)


# ============================================================================ α sweep


@dataclass
class LoopPoint:
    """Analytic loop results at one α (and W_vis)."""

    alpha: float
    W_vis: float
    c: float
    margins: dict
    poles: np.ndarray
    stable_poles: bool
    stable_nyquist: bool
    crossover_fit: dict  # full loop L
    yaw_crossover_fit: dict  # yaw-rate loop L_r
    sim_diverged_fraction: float | None = None  # simulator, the config's track
    sim_diverged_fraction_long: float | None = None  # simulator, the long check track
    sim_diverged_fraction_linearised: float | None = None  # small-angle simulator, long track
    sim_late_max_error_m: float | None = None  # max |y − y*| over the last half of the long runs

    @property
    def stable(self) -> bool:
        return self.stable_poles

    def dominant_poles(self, n: int = 4) -> np.ndarray:
        p = self.poles[np.argsort(-np.real(self.poles))]
        return p[:n]

    def to_dict(self) -> dict:
        m = self.margins
        return {"alpha": self.alpha, "W_vis": self.W_vis, "c": self.c,
                "crossover_rad_s": _finite_or_none(m["crossover_rad_s"]),
                "phase_margin_deg": _finite_or_none(m["phase_margin_deg"]),
                "gain_margin_db": _finite_or_none(m["gain_margin_db"]),
                "gain_reduction_margin_db": _finite_or_none(m["gain_reduction_margin_db"]),
                "stable": self.stable, "stable_margins": m["stable_margins"],
                "stable_nyquist": self.stable_nyquist,
                "sim_diverged_fraction": self.sim_diverged_fraction,
                "sim_diverged_fraction_long": self.sim_diverged_fraction_long,
                "sim_diverged_fraction_linearised": self.sim_diverged_fraction_linearised,
                "sim_late_max_error_m": self.sim_late_max_error_m,
                "dominant_poles": [[float(p.real), float(p.imag)] for p in self.dominant_poles()],
                "crossover_model": {k: self.crossover_fit[k] for k in ("omega_c_rad_s", "tau_e_s",
                                                                       "rms_log_mag_error_db",
                                                                       "rms_phase_error_deg", "band_rad_s")},
                "yaw_crossover_model": dict(self.yaw_crossover_fit),
                "margins_all": {k: v for k, v in m.items() if k.startswith("all_")}}


def _late_max_error(ts) -> float:
    e = np.abs(ts["y_m"] - ts["y_target_m"])
    return float(np.max(e[e.size // 2:])) if e.size else float("nan")


def _finite_or_none(x):
    x = float(x)
    return x if math.isfinite(x) else None


@dataclass
class LoopSweep:
    """Analytic loop results for α ∈ ``alphas`` at one W_vis, with the simulator cross-check."""

    config: SteeringConfig
    points: list
    pade_order: int
    seed: int | None = None
    n_runs: int = 0
    check_n_cones: int = 0
    omega_rad_s: np.ndarray = field(default_factory=lambda: OMEGA_GRID_RAD_S)

    def loops(self):
        return [driver_loop(self.config, p.alpha, p.W_vis) for p in self.points]

    def to_list(self) -> list:
        return [p.to_dict() for p in self.points]

    def simulator_agrees(self, which: str = "linearised") -> list:
        """Per α: does the poles' verdict match the simulator (stable ⇔ no run diverged)?

        ``which``: "linearised" (small-angle simulator, long track), "long" or "task" (the config).
        """
        attr = {"linearised": "sim_diverged_fraction_linearised", "long": "sim_diverged_fraction_long",
                "task": "sim_diverged_fraction"}[which]
        return [None if getattr(p, attr) is None else (p.stable == (getattr(p, attr) == 0.0))
                for p in self.points]


def analyse_loop(loop: DriverLoop, pade_order: int = 6, omega_rad_s=OMEGA_GRID_RAD_S,
                 fit_band=(0.5, 2.0)) -> LoopPoint:
    """Margins, closed-loop poles (Padé), Nyquist verdict and crossover-model fits of one loop.

    ``fit_band`` is relative to the loop's own crossover (× ω_c).
    """
    omega = np.asarray(omega_rad_s, float)
    m = loop_margins(loop)
    poles = closed_loop_poles(loop, pade_order)
    w_c = m["crossover_rad_s"]
    if math.isfinite(w_c):
        fit = crossover_model_fit(omega, loop_frequency_response(loop, omega),
                                  (fit_band[0] * w_c, fit_band[1] * w_c))
    else:
        fit = {"omega_c_rad_s": float("nan"), "tau_e_s": float("nan"), "rms_log_mag_error_db": float("nan"),
               "rms_phase_error_deg": float("nan"), "band_rad_s": [float("nan")] * 2}
    Lr = loop.yaw_response(omega)
    mag = np.abs(Lr)
    if loop.c > 0 and np.any(mag < 1) and mag[0] > 1:
        w_r = float(omega[np.argmax(mag < 1)])
        yfit = crossover_model_fit(omega, Lr, (fit_band[0] * w_r, fit_band[1] * w_r))
    else:
        yfit = {"omega_c_rad_s": 0.0, "tau_e_s": float("nan"), "rms_log_mag_error_db": float("nan"),
                "rms_phase_error_deg": float("nan"), "band_rad_s": [float("nan")] * 2}
    return LoopPoint(loop.alpha, loop.W_vis, loop.c, m, poles, poles_stable(poles),
                     nyquist_stable(loop, omega), fit, {k: _finite_or_none(v) if not isinstance(v, list) else v
                                                        for k, v in yfit.items()})


def loop_sweep(config: SteeringConfig | None = None, alphas=ALPHAS, W_vis: float | None = None,
               pade_order: int = 6, check_simulator: bool = True, n_runs: int = 10, seed: int = 0,
               check_n_cones: int = 40, omega_rad_s=OMEGA_GRID_RAD_S) -> LoopSweep:
    """Analyse L(s) at each α (W_vis fixed: c = W_vis + W_ves·α) and cross-check stability.

    With ``check_simulator`` the continuous driver is simulated (``n_runs`` runs per α, seeds
    ``run_seeds(seed, n_runs)``, common random numbers across α) on the config's slalom and on a
    ``check_n_cones`` slalom (long enough for a slowly growing oscillation to reach the divergence
    bound) and on the same long slalom with the small-angle (linearised) kinematics and ω̂*; the
    fractions of runs flagged ``diverged`` are stored with each α. The exact-kinematics simulator can
    turn a weak linear instability into a bounded limit cycle (ω̂* of the arc saturates), which the
    divergence bound does not flag: ``sim_late_max_error_m`` shows it.
    """
    from .simulator import simulate  # late: the simulator imports the engine

    config = (config or SteeringConfig()).replace(driver="continuous")
    W = config.W_vis if W_vis is None else float(W_vis)
    if not (0 <= W <= 1):
        raise ValueError(f"W_vis must be in [0, 1], got {W!r}")
    if check_simulator and (n_runs < 1 or check_n_cones < 1):
        raise ValueError(f"n_runs and check_n_cones must be >= 1, got {n_runs}, {check_n_cones}")
    points = []
    for a in alphas:
        loop = driver_loop(config, alpha=float(a), W_vis=W)
        pt = analyse_loop(loop, pade_order, omega_rad_s)
        if check_simulator:
            cfg = config.replace(alpha=float(a), W_vis=W)
            pt.sim_diverged_fraction = float(np.mean(simulate(cfg, n_runs=n_runs, seed=seed).diverged))
            long = simulate(cfg.replace(n_cones=int(check_n_cones)), n_runs=n_runs, seed=seed, record=True)
            pt.sim_diverged_fraction_long = float(np.mean(long.diverged))
            pt.sim_late_max_error_m = float(np.mean([_late_max_error(ts) for ts in long.timeseries]))
            lin_cfg = cfg.replace(n_cones=int(check_n_cones), kinematics="small_angle",
                                  omega_star_mode="bearing" if cfg.omega_star_mode == "bearing"
                                  else "arc_small_angle")
            pt.sim_diverged_fraction_linearised = float(np.mean(
                simulate(lin_cfg, n_runs=n_runs, seed=seed).diverged))
        points.append(pt)
    return LoopSweep(config.replace(W_vis=W), points, pade_order, seed if check_simulator else None,
                     n_runs if check_simulator else 0, check_n_cones if check_simulator else 0,
                     np.asarray(omega_rad_s, float))
