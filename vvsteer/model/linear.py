"""Linear (frequency-domain) view of the vehicle and of the continuous driver loop (paper §2.2,
docs/frequency_response.md), with python-control.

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

python-control in and out (docs/frequency_response.md): ``vehicle_system``, ``loop_system`` (Padé),
``loop_frd`` (exact delay, a named ``FrequencyResponseData``), ``closed_loop_system`` /
``closed_loop_frd`` (target → Y, δ, r), ``ContinuousLoop.state_space`` (the discrete loop) and
``time_response`` (a simulated run as ``ct.TimeResponseData``) return named python-control objects;
``driver_loop``/``continuous_loop`` accept a user-supplied vehicle (``vehicle.vehicle_from_system``) and
``driver_loop`` a user-supplied continuous yaw washout.

Closed loop in discrete time (``ContinuousLoop``, built by ``continuous_loop``): the one model of the
continuous driver and the vehicle that the frequency analysis (``discrete_plant``), the casadi expected
cost (``vvsteer.ocp.expected_cost``) and the motion-cueing study (``vvsteer.comparisons.cueing_loop``)
derive from. Small angles, explicit Euler at Δt, the simulator's update order (docs/model.md):

    z_i = [Y, ψ, v_y, r, δ, (x_1 … x_n, ω_body,i, ψ_p,)  Δδ_i, Δδ_{i−1}, …, Δδ_{i−L}]
    u_i = [y*(X_i + v T_P), w_i]            (preview target; white noise on Δδ_i, variance q)

    Y_i = Y_{i−1} + vΔt ψ_{i−1} (+ Δt v_y with sideslip),  ψ_i = ψ_{i−1} + Δt r_{i−1},
    [v_y, r]_i = F [v_y, r]_{i−1} + g δ_{i−1},          δ_i = δ_{i−1} + Δt Δδ_{i−1−L}/ΔT,
    Δδ_i = −K(ω̂_i − ω̂*_i) + w_i (Eq. 1),  ω̂_i = c r_i (Eq. 2),  ω̂*_i = g[(y*_i − Y_i) − vT_P ψ_i]/(vT_P²)

with L = ΔT/2 + τ_s + τ_m in samples. The bracketed states are present with a yaw washout (order n,
section pole a): x_k,i = a x_k,i−1 + (1 − a) u_k, ω_body,i = W(r_i) (the washout's output, u_1 = r_i,
u_{k+1} = u_k − x_k,i−1), ω̂_i = W_vis r_i + W_ves G ω_body,i with G = α, and the platform yaw
ψ_p,i = ψ_p,i−1 + Δt G ω_body,i−1.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import control as ct
import numpy as np

from .config import SteeringConfig
from .vehicle import (FITTED_SPEED_M_S, fitted_2state, has_internal_state, single_track, vehicle_from_config,
                      vehicle_from_system)

__all__ = ["ALPHAS", "SLALOM_OMEGA_RAD_S", "OMEGA_GRID_RAD_S", "MARGIN_GRID_RAD_S", "LOOP_INPUTS", "LOOP_OUTPUTS",
           "vehicle_models", "lateral_position_tf", "vehicle_transfer_functions", "bode_data", "frequency_response",
           "VehicleResponse", "vehicle_analysis", "perceived_yaw_gain", "preview_gain", "DriverLoop", "driver_loop",
           "loop_frequency_response", "pade_delay", "pade_loop", "closed_loop_poles", "poles_stable",
           "nyquist_stable", "loop_margins", "crossover_model_fit", "discrete_loop_response", "discrete_plant",
           "ContinuousLoop", "continuous_loop", "delta_error_noise_variance", "small_angle_positions",
           "steer_cost_factor", "LoopPoint", "LoopSweep", "analyse_loop", "loop_sweep", "vehicle_system",
           "loop_system", "loop_frd", "closed_loop_system", "closed_loop_frd", "time_response", "LOOP_INPUT",
           "LOOP_OUTPUT", "CLOSED_LOOP_OUTPUTS"]

#: α values of the motion-scaling sweep (paper §2.2).
ALPHAS = (0.0, 0.2, 0.4, 0.6, 0.8, 1.0)
#: Slalom frequency π v/D for D = 62.5 m at 70 km/h (the paper's slalom task), rad/s.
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
    return _named_tf(ct.ss2tf(ct.ss(A, b.reshape(-1, 1), [[0.0, 0.0, 0.0, 1.0]], 0.0)),
                     f"{_base_name(vehicle)}_Y", "Y_m")


def _base_name(sys) -> str:
    """The system's name without python-control's generated suffixes ("$indexed", "$converted")."""
    return str(sys.name).split("$")[0]


def _named_tf(tf, name: str, output: str, input_: str = "delta_rad") -> ct.TransferFunction:
    return ct.tf(tf.num, tf.den, name=name, inputs=input_, outputs=output)


def vehicle_transfer_functions(vehicle: ct.StateSpace, speed_m_s: float = FITTED_SPEED_M_S,
                               sideslip: bool = False) -> dict:
    """{"r": r/δ [1/s], "a_y": a_y/δ [(m/s²)/rad], "y": Y/δ [m/rad]} of a ``vehicle`` StateSpace.

    δ is the steering-wheel angle; a_y = v̇_y + u·r (the otolith input). The transfer functions are
    named "<vehicle>_r", "<vehicle>_a_y", "<vehicle>_Y" with input "delta_rad".
    """
    base = _base_name(vehicle)
    return {"r": _named_tf(ct.ss2tf(vehicle[1, 0]), f"{base}_r", "yaw_rate_rad_s"),
            "a_y": _named_tf(ct.ss2tf(vehicle[2, 0]), f"{base}_a_y", "a_y_m_s2"),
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
    config: SteeringConfig | None = None  # the configuration the loop was built from
    vestibular_rescaling: bool = False
    vehicle: ct.StateSpace | None = None  # the continuous [v_y, r] vehicle (a user's, or the config's)
    user_washout: bool = False  # the washout is a user-supplied system (no ContinuousLoop sections)

    def discrete(self, dt_s: float | None = None) -> "ContinuousLoop":
        """The simulator's discrete closed loop (``continuous_loop``) at this loop's α, W_vis, K, T_P.

        Parameters
        ----------
        dt_s : float, optional
            Time step Δt (s); default the config's.

        Returns
        -------
        ContinuousLoop
        """
        if self.user_washout:
            raise ValueError("ContinuousLoop has the built-in washout sections only, not a user-supplied washout")
        return continuous_loop(self.config or SteeringConfig(driver="continuous"), self.alpha, self.W_vis,
                               self.vestibular_rescaling, self.K_s, self.T_P_s, dt_s, vehicle=self.vehicle)

    def response(self, omega_rad_s) -> np.ndarray:
        """L(jω) with the exact delay."""
        return loop_frequency_response(self, omega_rad_s)

    def yaw_response(self, omega_rad_s) -> np.ndarray:
        """L_r(jω) = (K/ΔT)·c·G_r(jω)·e^{−jωτ}/(jω), the yaw-rate loop alone."""
        omega = np.asarray(omega_rad_s, float)
        return frequency_response(self.yaw_only, omega) * np.exp(-1j * omega * self.delay_s)


#: Signal names of the open loop L broken at the steering-wheel angle δ (rad): L maps δ to the δ
#: the driver would command back (closed loop δ = −L δ, i.e. 1/(1 + L)).
LOOP_INPUT, LOOP_OUTPUT = "delta_rad", "delta_fed_back_rad"
#: Outputs of ``closed_loop_system``/``closed_loop_frd``: Y (m), δ (rad), r (rad/s); input y_target (m).
CLOSED_LOOP_OUTPUTS = ("Y_m", "delta_rad", "yaw_rate_rad_s")


def vehicle_system(config: SteeringConfig | None = None, vehicle=None) -> ct.StateSpace:
    """The continuous vehicle of ``config`` (or a user's) as a named python-control ``StateSpace``.

    Parameters
    ----------
    config : SteeringConfig, optional
        ``vehicle_model``, ``speed_m_s`` and ``steering_ratio`` (default ``SteeringConfig()``).
    vehicle : control.StateSpace or control.TransferFunction, optional
        A user-supplied vehicle, returned in the engine's [v_y, r] form (``vehicle.vehicle_from_system``).

    Returns
    -------
    control.StateSpace
        Input "delta_rad" (δ, rad), outputs "v_y_m_s", "yaw_rate_rad_s", "a_y_m_s2", states [v_y, r].
    """
    return _vehicle_of(config or SteeringConfig(), vehicle)


def loop_system(loop: DriverLoop, pade_order: int = 6) -> ct.StateSpace:
    """L(s) with a Padé delay as a named python-control ``StateSpace`` (``pade_loop``).

    Parameters
    ----------
    loop : DriverLoop
        ``driver_loop(config)``.
    pade_order : int
        Order of the Padé approximant of e^{−τ s}.

    Returns
    -------
    control.StateSpace
        Named "L_pade", input ``LOOP_INPUT`` (δ, rad), output ``LOOP_OUTPUT`` (rad); ``ct.margin``,
        ``ct.bode_plot``, ``ct.feedback(L, 1)`` apply directly.
    """
    P = pade_loop(loop, pade_order)
    return ct.ss(P.A, P.B, P.C, P.D, name="L_pade", inputs=LOOP_INPUT, outputs=LOOP_OUTPUT)


def loop_frd(loop: DriverLoop, omega_rad_s=MARGIN_GRID_RAD_S, name: str = "L_exact") -> ct.FrequencyResponseData:
    """L(jω) with the exact delay e^{−jωτ} as a named ``FrequencyResponseData``.

    python-control has no delay element; the rational part times e^{−jωτ} on ``omega_rad_s`` is the
    exact loop. It is named (``ct.bode_plot`` of python-control 0.10 needs named FRDs).

    Parameters
    ----------
    loop : DriverLoop
    omega_rad_s : array_like
        Frequencies ω (rad/s); ``ct.margin`` interpolates between them (default ``MARGIN_GRID_RAD_S``).
    name : str
        System name (python-control forbids "." in names).

    Returns
    -------
    control.FrequencyResponseData
        Named ``name``, input ``LOOP_INPUT``, output ``LOOP_OUTPUT``.
    """
    omega = np.asarray(omega_rad_s, float)
    return ct.frd(loop_frequency_response(loop, omega), omega, name=name, inputs=LOOP_INPUT,
                  outputs=LOOP_OUTPUT)


def _closed_loop_plant(loop: DriverLoop) -> ct.StateSpace:
    """The plant with kinematics (and washout) from δ to [q, Y, r]: q the driver's feedback row."""
    A, B = np.asarray(loop.plant_state.A, float), np.asarray(loop.plant_state.B, float)
    C = np.zeros((3, A.shape[0]))
    C[0] = np.asarray(loop.plant_state.C, float)[0]
    C[1, 3] = 1.0  # Y (states v_y, r, ψ, Y, [washout])
    C[2, 1] = 1.0  # r
    return ct.ss(A, B, C, np.zeros((3, 1)), name="plant", inputs="delta_rad",
                 outputs=["q", "Y_m", "yaw_rate_rad_s"])


def closed_loop_system(loop: DriverLoop, pade_order: int = 6) -> ct.StateSpace:
    """The closed loop from the previewed target y*(X + vT_P) to Y, δ and r, with a Padé delay.

    Built with ``ct.interconnect`` from named blocks: the driver Δδ = K[g y_t/(v T_P²) − q] (Eq. 1,
    small angles), δ = (1/ΔT)·e^{−τ s}/s · Δδ (paper §2.2), and the plant δ → q, Y, r.

    Parameters
    ----------
    loop : DriverLoop
    pade_order : int
        Order of the Padé approximant of e^{−τ s}.

    Returns
    -------
    control.StateSpace
        Named "closed_loop_pade", input "y_target_m", outputs ``CLOSED_LOOP_OUTPUTS``.
    """
    plant = _closed_loop_plant(loop)
    ref = loop.K_s * loop.preview_gain / (loop.speed_m_s * loop.T_P_s**2)
    error = ct.ss([], [], [], [[ref, -loop.K_s]], name="delta_error", inputs=["y_target_m", "q"],
                  outputs="delta_error_rad")
    integ = ct.series(ct.ss(pade_delay(loop.delay_s, pade_order)), ct.ss(ct.tf([loop.gain_1_s], [1.0, 0.0])))
    driver = ct.ss(integ.A, integ.B, integ.C, integ.D, name="driver", inputs="delta_error_rad", outputs="delta_rad")
    cl = ct.interconnect([error, driver, plant], inputs="y_target_m", outputs=["Y_m", "delta_rad", "yaw_rate_rad_s"],
                         name="closed_loop_pade")
    return ct.ss(cl.A, cl.B, cl.C, cl.D, name="closed_loop_pade", inputs="y_target_m",
                 outputs=list(CLOSED_LOOP_OUTPUTS))


def closed_loop_frd(loop: DriverLoop, omega_rad_s=OMEGA_GRID_RAD_S) -> ct.FrequencyResponseData:
    """The closed loop y_t → [Y, δ, r] with the exact delay, as a named ``FrequencyResponseData``.

    δ/y_t = ref·C(jω)/(1 + L(jω)) with C = (1/ΔT) e^{−jωτ}/(jω) and ref = K g/(v T_P²); Y/y_t and
    r/y_t multiply it by the plant's G_Y and G_r.

    Parameters
    ----------
    loop : DriverLoop
    omega_rad_s : array_like
        Frequencies ω (rad/s).

    Returns
    -------
    control.FrequencyResponseData
        Named "closed_loop_exact", input "y_target_m", outputs ``CLOSED_LOOP_OUTPUTS``.
    """
    w = np.asarray(omega_rad_s, float)
    plant = _closed_loop_plant(loop)
    ref = loop.K_s * loop.preview_gain / (loop.speed_m_s * loop.T_P_s**2)
    C = loop.gain_1_s * np.exp(-1j * w * loop.delay_s) / (1j * w)
    d = ref * C / (1.0 + loop_frequency_response(loop, w))
    G = [frequency_response(plant[k, 0], w) for k in (1, 2)]
    data = np.stack([G[0] * d, d, G[1] * d])[:, None, :]
    return ct.frd(data, w, name="closed_loop_exact", inputs="y_target_m", outputs=list(CLOSED_LOOP_OUTPUTS))


def time_response(result, run: int = 0, outputs=None, inputs=("y_target_m",)) -> ct.TimeResponseData:
    """A recorded run of a ``SimulationResult`` as a python-control ``TimeResponseData``.

    Parameters
    ----------
    result : SimulationResult
        Simulated with ``record`` covering ``run``.
    run : int
        Index among the recorded runs.
    outputs : sequence of str, optional
        Signals (``engine.slots.SIGNALS`` names) to return as outputs; default every recorded signal
        except the time, the inputs and those that are identically zero.
    inputs : sequence of str
        Signals to return as inputs (default the target y*(X), m).

    Returns
    -------
    control.TimeResponseData
        Time t (s); outputs and inputs labelled with the signal names (units in the names), ``sysname``
        the config's driver; ``.to_pandas()``, ``.plot()`` and ``ct.time_response_plot`` apply.
    """
    if not result.timeseries:
        raise ValueError("the result has no time series: simulate with record=True (or record=n)")
    if not 0 <= run < len(result.timeseries):
        raise ValueError(f"run={run} is not a recorded run (0 … {len(result.timeseries) - 1})")
    ts = result.timeseries[run]
    inputs = [k for k in (inputs or ()) if k in ts]
    if outputs is None:
        outputs = [k for k in ts if k != "t_s" and k not in inputs and np.any(np.asarray(ts[k]) != 0)]
    missing = [k for k in list(outputs) + inputs if k not in ts]
    if missing:
        raise ValueError(f"signal(s) {missing} not in the time series; recorded: {sorted(ts)}")
    y = np.vstack([np.asarray(ts[k], float) for k in outputs])
    u = np.vstack([np.asarray(ts[k], float) for k in inputs]) if inputs else None
    return ct.TimeResponseData(np.asarray(ts["t_s"], float), y, inputs=u, output_labels=list(outputs),
                               issiso=len(outputs) == 1 and len(inputs) == 1,
                               input_labels=inputs or None, sysname=f"vvsteer_{result.config.driver}",
                               title=f"vvsteer {result.config.driver} driver, run {run}")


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
                K_s: float | None = None, T_P_s: float | None = None, vehicle=None, washout=None) -> DriverLoop:
    """The continuous driver's loop L(s) (paper §2.2; docs/frequency_response.md) for one configuration.

    α, W_vis, rescaling, K and T_P default to the config's values. Only the static cue-integration
    estimator (``perception = "cue_integration"``) is linearised; a yaw washout in ``config.cueing``
    is included (canal dynamics are not).

    Parameters
    ----------
    config : SteeringConfig, optional
        The model (default: the continuous driver's defaults).
    alpha, W_vis, vestibular_rescaling, K_s, T_P_s : optional
        Override α, W_vis, mechanism (B), K (s) and T_P (s).
    vehicle : control.StateSpace or control.TransferFunction, optional
        A user-supplied continuous vehicle (``vehicle.vehicle_from_system``) instead of the config's.
    washout : control.StateSpace or control.TransferFunction, optional
        A user-supplied continuous yaw washout W(s) (r → ω_body) instead of ``config.cueing``'s.

    Returns
    -------
    DriverLoop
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
    user_washout = washout is not None
    washout, washout_d = _user_washout_of(c0, washout) if user_washout else _washout_of(c0)
    g = preview_gain(c0.omega_star_mode)
    v = c0.speed_m_s
    veh = _vehicle_of(c0, vehicle)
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
                      washout_d, (A4, b4), c0, resc, veh, user_washout)


def _vehicle_of(config, vehicle):
    """The config's vehicle, or the user's in the [v_y, r] form (refusing sideslip without v_y)."""
    if vehicle is None:
        return vehicle_from_config(config)
    veh = vehicle_from_system(vehicle, config.speed_m_s)
    if has_internal_state(veh) and config.sideslip:
        raise ValueError("sideslip=True needs the lateral velocity v_y: a SISO δ → r vehicle has none "
                         "(pass a 2-state StateSpace with states named ['v_y', 'r'])")
    return veh


def _user_washout_of(config, washout):
    """(continuous W(s), discrete engine filter) of a user-supplied continuous washout."""
    from .cueing import vestibular_system

    if not isinstance(washout, (ct.StateSpace, ct.TransferFunction)) or not washout.isctime(strict=True):
        raise ValueError("driver_loop needs a continuous-time python-control washout W(s) (the loop is continuous)")
    if config.kalman and config.kalman.get("scc"):
        raise ValueError("kalman['scc']: canal dynamics in the vestibular channel are not in the linear loop")
    w = ct.ss(washout)
    return (ct.ss(w.A, w.B, w.C, w.D, name="user_washout", inputs="r", outputs="omega_body"),
            vestibular_system(config, washout))


def _washout_of(config):
    """(continuous W(s), discrete engine filter) of ``config.cueing``'s yaw washout, or (None, None)."""
    if not config.cueing:
        return None, None
    from .cueing import cueing_options, vestibular_system, yaw_washout_tf

    if config.kalman and config.kalman.get("scc"):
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

    Parameters
    ----------
    loop : DriverLoop
        The loop broken at the steering angle δ (``driver_loop``).
    omega_rad_s : array_like
        Frequencies ω [rad/s] at which L(jω) is evaluated (default ``MARGIN_GRID_RAD_S``, 10⁻² to 10² rad/s).

    Returns
    -------
    dict
        ``crossover_rad_s`` ω_c [rad/s], ``phase_margin_deg`` [°], ``gain_margin_db`` and
        ``gain_reduction_margin_db`` [dB], ``stable_margins`` (bool), ``stability_margin`` (the smallest
        distance of L(jω) from −1), and every crossing found: ``all_gain_crossovers_rad_s``,
        ``all_phase_margins_deg``, ``all_phase_crossovers_rad_s`` and ``all_gain_margins_db`` (those below
        30 rad/s). NaN margins (``stable_margins`` False) when |L| never crosses 1.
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
    """L(e^{jωΔt}) of the loop the simulator implements (``ContinuousLoop``; docs/model.md).

    x_i = (I + AΔt) x_{i−1} + bΔt δ_{i−1}; Δδ_i = −K q(x_i); δ̇_i = Δδ_{i−d}/ΔT;
    δ_i = δ_{i−1} + δ̇_{i−1}Δt. So L(z) = K q (zI − F)⁻¹ g · z^{−d} (Δt/ΔT)/(z − 1).
    """
    n = round(loop.delay_s / dt_s)
    if abs(n * dt_s - loop.delay_s) > 1e-9:
        raise ValueError(f"delay {loop.delay_s} s is not a whole number of dt_s={dt_s} steps")
    n = _plant_loop(loop, dt_s).delay_steps  # the simulator's: ΔT/2, τ_s and τ_m each in samples
    F, g, q = discrete_plant(loop, dt_s)
    plant_d = ct.ss(F, g.reshape(-1, 1), q.reshape(1, -1), 0.0, dt_s)
    omega = np.asarray(omega_rad_s, float)
    z = np.exp(1j * omega * dt_s)
    Gq = np.asarray(ct.frequency_response(plant_d, omega).complex).reshape(omega.shape)
    return loop.K_s * Gq * z ** (-n) * (dt_s * loop.gain_1_s) / (z - 1.0)


def _plant_loop(loop: DriverLoop, dt_s: float) -> "ContinuousLoop":
    """``loop.discrete(dt_s)``, or for a user-supplied washout the same loop without washout states
    (only its plant rows and delay are used)."""
    if not loop.user_washout:
        return loop.discrete(dt_s)
    return continuous_loop(loop.config or SteeringConfig(driver="continuous"), loop.alpha, loop.W_vis,
                           loop.vestibular_rescaling, loop.K_s, loop.T_P_s, dt_s, washout_order=0,
                           vehicle=loop.vehicle)


def discrete_plant(loop: DriverLoop, dt_s: float):
    """(F, g, q) of the simulator's plant: Euler vehicle and kinematics, the engine's discrete washout.

    x_i = F x_{i−1} + g δ_{i−1}; the feedback is q·x_i (states v_y, r, ψ, Y, washout). F and g are
    the plant rows of ``loop.discrete(dt_s)`` (``ContinuousLoop.plant_matrices``).
    """
    F4, g4 = _plant_loop(loop, dt_s).plant_matrices()
    q_rows = np.asarray(loop.plant_state.C, float)[0]
    q4 = q_rows[:4].copy()
    washout = loop.washout_discrete if loop.washout is not None else None
    if washout is not None and abs(washout.dt - dt_s) > 1e-12:
        raise ValueError(f"the washout was discretised at dt={washout.dt}, not dt_s={dt_s}")
    if washout is None:
        return F4, g4, q4
    q4[1] -= loop.vestibular_coefficient * float(np.asarray(loop.washout.D)[0, 0])  # visual part only
    return _with_vestibular_channel(F4, g4, q4, 1, loop.vestibular_coefficient, washout)


# ============================================================================ discrete closed loop


def small_angle_positions(length_m: float, speed_m_s: float, dt_s: float) -> np.ndarray:
    """X_i (m) of a run as the simulator accumulates it with small-angle kinematics (X += vΔt).

    Parameters
    ----------
    length_m : float
        Run length; the run ends at the first sample with X ≥ length.
    speed_m_s, dt_s : float
        Speed v (m/s) and time step Δt (s).

    Returns
    -------
    numpy.ndarray
        X_0 = 0, X_1, …, X_{N−1} (m), N samples.
    """
    n_max = int(1.5 * math.ceil(length_m / (speed_m_s * dt_s))) + 200
    xs, x = [], 0.0
    for _ in range(n_max):
        if x >= length_m:
            break
        xs.append(x)
        x = x + speed_m_s * 1.0 * dt_s
    return np.array(xs)


def steer_cost_factor(config: SteeringConfig, dt_s: float | None = None) -> float:
    """Unit and time-average factor of J_steer: ((180/π)² for degrees) × (Δt for the time average).

    Parameters
    ----------
    config : SteeringConfig
        Uses ``steer_cost_units``, ``steer_cost_cont_sum`` and ``dt_s``.
    dt_s : float, optional
        Δt (s) overriding the config's.

    Returns
    -------
    float
        The factor multiplying Σ δ̇²/(NΔt).
    """
    unit = (180.0 / math.pi) ** 2 if config.steer_cost_units == "deg" else 1.0
    dt = float(config.dt_s if dt_s is None else dt_s)
    return unit * (dt if config.steer_cost_cont_sum == "time_average" else 1.0)


#: Names of the closed loop's inputs, in the order of the columns of ``ContinuousLoop.matrices`` B.
LOOP_INPUTS = ("y_target", "w")
#: Names of the closed loop's outputs: lateral position Y (m), steering rate δ̇ (rad/s), yaw rate r (rad/s).
LOOP_OUTPUTS = ("Y", "delta_dot", "r")


@dataclass(frozen=True)
class ContinuousLoop:
    """The discrete small-angle closed loop of the continuous driver and the vehicle.

    State vector and update in the module docstring (``states()`` names it). ``step`` is the one
    transition, written for floats, numpy and casadi SX alike (the parameters K, c, T_P, G and the
    washout pole a can be symbols); ``matrices``/``state_space`` are its numbers.
    """

    F: np.ndarray  # Euler vehicle [v_y, r]_i = F [v_y, r]_{i−1} + g δ_{i−1}
    g: np.ndarray
    speed_m_s: float  # v
    dt_s: float  # Δt
    delta_T_s: float  # ΔT: δ̇ = Δδ_{i−L}/ΔT
    delay_steps: int  # L = ΔT/2 + τ_s + τ_m in samples
    K_s: float
    W_vis: float
    T_P_s: float
    alpha: float  # α, also the washout gain G
    rescale: bool  # mechanism (B): the vestibular cue divided by α
    c: float  # ω̂/r without washout (``perceived_yaw_gain``)
    preview_gain: float  # g of ω̂* (2 arc, 1 bearing)
    sideslip: bool
    washout_order: int  # n; 0: no washout states
    washout_pole: float  # a = exp(−2π f_b Δt) (nan when not set)
    steer_cost_factor: float  # ``steer_cost_factor(config)``
    noise_factor: float  # per-sample std of the cue noise per unit σ (``noise_mode``)
    sigma_star: float  # per-sample std of the ω̂* noise (0 without ``omega_star_noise``)

    @property
    def n_filter(self) -> int:
        """Number of cueing states (x_1..x_n, ω_body, ψ_p): n + 2 with a washout, else 0."""
        return self.washout_order + 2 if self.washout_order else 0

    @property
    def index_delta_error(self) -> int:
        """Index of Δδ_i in z; the delay chain Δδ_{i−1}..Δδ_{i−L} follows it."""
        return 5 + self.n_filter

    @property
    def n_states(self) -> int:
        """Length of z: 5 vehicle and steering states, the cueing states, Δδ_i and L delayed values."""
        return 6 + self.n_filter + self.delay_steps

    def states(self) -> tuple:
        """Names of the state vector z, in order.

        Returns
        -------
        tuple of str
            "Y", "psi", "v_y", "r", "delta", ["washout_1".."washout_n", "omega_body", "psi_platform"],
            "delta_error" (Δδ_i), "delta_error_lag_1".."delta_error_lag_L".
        """
        wash = ()
        if self.washout_order:
            wash = tuple(f"washout_{k + 1}" for k in range(self.washout_order)) + ("omega_body", "psi_platform")
        return ("Y", "psi", "v_y", "r", "delta") + wash + ("delta_error",) + tuple(
            f"delta_error_lag_{k}" for k in range(1, self.delay_steps + 1))

    def step(self, z, y_target, K=None, c=None, T_P=None, G=None, a=None) -> list:
        """z_i from z_{i−1} without noise (add w_i to the Δδ_i component).

        Parameters
        ----------
        z : sequence
            z_{i−1} (floats, numpy array or casadi SX column), ordered as ``states()``.
        y_target : float or casadi SX
            y*(X_i + v T_P) (m).
        K, c, T_P, G, a : float or casadi SX, optional
            Gain K (s), perceived yaw gain c = W_vis + W_ves α (used without a washout), preview
            time T_P (s), washout gain G and section pole a; default: the model's values.

        Returns
        -------
        list
            [Y, ψ, v_y, r, δ, (x_1..x_n, ω_body, ψ_p,) Δδ_i, z's delay chain without its last entry]:
            scalars, and the last entry a slice of ``z`` (``ca.vertcat(*parts)`` or ``np.hstack``).
        """
        K = self.K_s if K is None else K
        c = self.c if c is None else c
        T_P = self.T_P_s if T_P is None else T_P
        v, dt, L, n = self.speed_m_s, self.dt_s, self.delay_steps, self.washout_order
        Y, psi, vy, r, delta = z[0], z[1], z[2], z[3], z[4]
        buf = z[self.index_delta_error:]
        Yn = Y + v * dt * psi  # small angle: sin ψ → ψ
        if self.sideslip:
            Yn = Yn + dt * vy
        psin = psi + dt * r
        vyn, rn, deltan = self.vehicle_step(vy, r, delta, buf[L])
        omega_star = self.preview_gain * ((y_target - Yn) - v * T_P * psin) / (v * T_P ** 2)
        if not n:
            P = -K * (c * rn - omega_star)  # Eq. 1 (mean part of ω̂ = c r, Eq. 2)
            return [Yn, psin, vyn, rn, deltan, P, buf[:L]]
        G = self.alpha if G is None else G
        a = self.washout_pole if a is None else a
        xf = [z[5 + k] for k in range(n)]
        ob_prev, psi_p = z[5 + n], z[6 + n]
        u = rn
        xn = []
        for k in range(n):  # ZOH sections (z − 1)/(z − a) in series (docs/model.md, motion cueing)
            y = u - xf[k]
            xn.append(a * xf[k] + (1 - a) * u)
            u = y
        psi_pn = psi_p + G * ob_prev * dt
        W_vis = self.W_vis
        if not self.rescale:
            P = -K * (W_vis * rn + (1 - W_vis) * G * u - omega_star)  # Eq. 1 with ω_ves = G ω_body
        elif self.alpha == 0.0:
            P = -K * (rn - omega_star)  # mechanism (B) at α = 0: vision only (``perceived_yaw_gain``)
        else:
            P = -K * (W_vis * rn + (1 - W_vis) * u - omega_star)  # (B): ω_ves/G = ω_body
        return [Yn, psin, vyn, rn, deltan, *xn, u, psi_pn, P, buf[:L]]

    def vehicle_step(self, vy, r, delta, delayed_error):
        """(v_y, r, δ)_i from (v_y, r, δ)_{i−1} and Δδ_{i−1−L}: Euler vehicle and δ̇ = Δδ/ΔT (paper §2.2).

        Parameters
        ----------
        vy, r, delta, delayed_error : float or casadi SX
            v_y (m/s), r (rad/s), δ (rad) at i−1 and the delayed steering error Δδ_{i−1−L} (rad).

        Returns
        -------
        tuple
            (v_y, r, δ) at i.
        """
        F, g, dt = self.F, self.g, self.dt_s
        vyn = F[0, 0] * vy + F[0, 1] * r + g[0] * delta
        rn = F[1, 0] * vy + F[1, 1] * r + g[1] * delta
        deltan = delta + dt * delayed_error / self.delta_T_s  # δ_i = δ_{i−1} + δ̇_{i−1}Δt
        return vyn, rn, deltan

    def noise_variance(self, K, W_vis, alpha, sigma_vis, sigma_ves):
        """q = Var(w) of the noise on Δδ = −K(ω̂ − ω̂*): K²(W_vis²σ_vis² + W_ves²σ_ves²[/α²] + σ*²).

        Parameters
        ----------
        K, W_vis, alpha : float or casadi SX
            Gain K (s), visual weight, motion gain α (divides the vestibular noise under mechanism B).
        sigma_vis, sigma_ves : float or casadi SX
            Per-sample noise std of the visual and vestibular cues (rad/s), i.e. σ × ``noise_factor``.

        Returns
        -------
        float or casadi SX
            q (rad²).
        """
        return delta_error_noise_variance(K, W_vis, alpha, sigma_vis, sigma_ves, self.sigma_star, self.rescale)

    def matrices(self):
        """The closed loop's numbers at the model's values (K, c, T_P, G = α and the washout pole).

        Returns
        -------
        tuple of numpy.ndarray
            (A, B, C, D) of z_i = A z_{i−1} + B u_i, y_i = C z_i + D u_i; inputs u = ``LOOP_INPUTS``
            (y*(X_i + vT_P) in m, w_i in rad), outputs ``LOOP_OUTPUTS`` (Y in m, δ̇ in rad/s, r in rad/s).
        """
        if self.washout_order and not math.isfinite(self.washout_pole):
            raise ValueError("the washout pole is not set: pass washout_break_hz to continuous_loop")
        nz = self.n_states

        def col(z, y_t):
            return np.hstack([np.atleast_1d(np.asarray(x, float)) for x in self.step(z, y_t)])

        A = np.column_stack([col(np.eye(nz)[j], 0.0) for j in range(nz)])
        B = np.zeros((nz, 2))
        B[:, 0] = col(np.zeros(nz), 1.0)
        B[self.index_delta_error, 1] = 1.0
        C = np.zeros((3, nz))
        C[0, 0] = 1.0
        C[1, self.index_delta_error + self.delay_steps] = 1.0 / self.delta_T_s
        C[2, 3] = 1.0
        return A, B, C, np.zeros((3, 2))

    def state_space(self) -> ct.StateSpace:
        """The closed loop as a discrete python-control ``StateSpace`` (sample time Δt) with named signals.

        In python-control's form x_{i+1} = A x_i + B u_i, y_i = C' x_i + D' u_i the state is x_i = z_{i−1}
        (named as ``states()``), so C' = C A and D' = C B + D with (A, B, C, D) = ``matrices()``.

        Returns
        -------
        control.StateSpace
            Inputs ``LOOP_INPUTS``, outputs ``LOOP_OUTPUTS``.
        """
        A, B, C, D = self.matrices()
        return ct.ss(A, B, C @ A, C @ B + D, self.dt_s, states=list(self.states()), inputs=list(LOOP_INPUTS),
                     outputs=list(LOOP_OUTPUTS), name="continuous_loop")

    def plant_matrices(self):
        """The plant alone (Euler vehicle and small-angle kinematics), in the frequency analysis' state order.

        Returns
        -------
        tuple of numpy.ndarray
            (F, g) of x_i = F x_{i−1} + g δ_{i−1} for x = [v_y, r, ψ, Y] (δ in rad).
        """
        F = np.eye(4)
        F[:2, :2] = self.F
        F[2, 1] = self.dt_s
        F[3, 2] = self.speed_m_s * self.dt_s
        if self.sideslip:
            F[3, 0] = self.dt_s
        g = np.zeros(4)
        g[:2] = self.g
        return F, g


def delta_error_noise_variance(K, W_vis, alpha, sigma_vis, sigma_ves, sigma_star, rescale: bool):
    """q = Var(w) of the noise on Δδ = −K(ω̂ − ω̂*): K²(W_vis²σ_vis² + W_ves²σ_ves²[/α²] + σ*²) (Eqs. 1–2).

    Parameters
    ----------
    K, W_vis, alpha, sigma_vis, sigma_ves, sigma_star : float or casadi SX
        Gain (s), visual weight, motion gain, per-sample noise std of the cues and of ω̂* (rad/s).
    rescale : bool
        Mechanism (B): the vestibular noise is divided by α.

    Returns
    -------
    float or casadi SX
        q (rad²).
    """
    ves = (1 - W_vis) ** 2 * sigma_ves ** 2
    if rescale:
        ves = ves / alpha ** 2
    return K ** 2 * (W_vis ** 2 * sigma_vis ** 2 + ves + sigma_star ** 2)


def continuous_loop(config: SteeringConfig, alpha: float | None = None, W_vis: float | None = None,
                    vestibular_rescaling: bool | None = None, K_s: float | None = None,
                    T_P_s: float | None = None, dt_s: float | None = None, washout_order: int | None = None,
                    washout_break_hz: float | None = None, vehicle=None) -> ContinuousLoop:
    """The discrete closed loop of the continuous driver for one configuration.

    Parameters
    ----------
    config : SteeringConfig
        Vehicle, speed v, Δt, ΔT, delays τ_s and τ_m, ω̂* form, noise mode and cost settings.
        Needs ``perception="cue_integration"``, the heading-referenced ω̂* and no canal dynamics.
    alpha, W_vis, vestibular_rescaling, K_s, T_P_s, dt_s : optional
        Override the config's α, W_vis, mechanism (B), K (s), T_P (s) and Δt (s).
    washout_order, washout_break_hz : optional
        Yaw-washout order n and break frequency f_b (Hz). Default: ``config.cueing``'s washout, if
        any. An order without a break frequency leaves the pole a to be given to ``step``.
    vehicle : control.StateSpace or control.TransferFunction, optional
        A user-supplied continuous vehicle (``vehicle.vehicle_from_system``) instead of the config's.

    Returns
    -------
    ContinuousLoop
    """
    from .perception import per_sample_std
    from .vehicle import discretise

    c0 = config
    if c0.perception != "cue_integration":
        raise ValueError(f"perception={c0.perception!r}: the linear loop covers only 'cue_integration'")
    if c0.omega_star_reference != "heading":
        raise ValueError(f"omega_star_reference={c0.omega_star_reference!r}: the linear loop has the heading's ω̂*")
    if c0.kalman and c0.kalman.get("scc"):
        raise ValueError("kalman['scc']: canal dynamics in the vestibular channel are not in the linear loop")
    alpha = float(c0.alpha if alpha is None else alpha)
    W_vis = float(c0.W_vis if W_vis is None else W_vis)
    resc = bool(c0.vestibular_rescaling if vestibular_rescaling is None else vestibular_rescaling)
    K = float(c0.K_s if K_s is None else K_s)
    T_P = float(c0.T_P_s if T_P_s is None else T_P_s)
    dt = float(c0.dt_s if dt_s is None else dt_s)
    if washout_order is None:
        opts = _yaw_washout_options(c0)
        if opts is not None:
            washout_order, washout_break_hz = opts
    n = int(washout_order or 0)
    if n not in (0, 1, 2, 3):
        raise ValueError(f"washout_order must be 1, 2 or 3, got {washout_order!r}")
    pole = float("nan")
    if n and washout_break_hz is not None:
        from .cueing import washout_section_pole

        pole = washout_section_pole(float(washout_break_hz), dt)
    F, g = discretise(_vehicle_of(c0, vehicle), dt, "euler")
    # ΔT/2 (``SteeringConfig.n_delay_steps``), τ_s and τ_m in samples
    L = round(c0.delta_T_s / 2 / dt) + round(c0.tau_s / dt) + round(c0.tau_m / dt)
    return ContinuousLoop(
        F=F, g=g, speed_m_s=float(c0.speed_m_s), dt_s=dt, delta_T_s=float(c0.delta_T_s), delay_steps=L,
        K_s=K, W_vis=W_vis, T_P_s=T_P, alpha=alpha, rescale=resc, c=perceived_yaw_gain(alpha, W_vis, resc),
        preview_gain=preview_gain(c0.omega_star_mode), sideslip=bool(c0.sideslip), washout_order=n,
        washout_pole=pole, steer_cost_factor=steer_cost_factor(c0, dt), noise_factor=per_sample_std(1.0, dt, c0.noise_mode),
        sigma_star=per_sample_std(c0.sigma_star_rad_s, dt, c0.noise_mode) if c0.omega_star_noise else 0.0)


def _yaw_washout_options(config):
    """(order, f_b) of ``config.cueing``'s yaw washout, or None (linear scaling or f_b = 0)."""
    if not config.cueing:
        return None
    from .cueing import cueing_options

    opts = cueing_options(config.cueing)
    if opts["kind"] != "washout" or opts["washout_break_hz"] == 0.0:
        return None
    return opts["washout_order"], opts["washout_break_hz"]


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
