"""Linear lateral vehicle models as python-control ``StateSpace`` objects (paper §2.2).

State q = [v_y, r] (lateral velocity m/s, yaw rate rad/s), input δ = steering-wheel angle (rad),
outputs [v_y, r, a_y] with a_y = v̇_y + u r (lateral acceleration, m/s²).
"""
from __future__ import annotations


import control as ct
import numpy as np
from numba import njit

__all__ = ["A_FITTED", "B_FITTED", "FITTED_SPEED_M_S", "SINGLE_TRACK_BASELINE", "TARGET_YAW_GAIN_1_S", "discretise",
           "fitted_2state", "kinematics_step", "single_track", "solve_rear_stiffness", "steady_state_yaw_gain",
           "has_internal_state", "system_record", "VEHICLE_STATES", "vehicle_from_config", "vehicle_from_system", "vehicle_step"]

#: Fitted 2-state model (paper §2.2; steady-state yaw gain 0.5103 1/s).
A_FITTED = np.array([[-3.8986, -18.8082], [0.2965, -8.7535]])
B_FITTED = np.array([2.5504, 5.0029])
FITTED_SPEED_M_S = 70.0 / 3.6

#: Single-track baseline (docs/frequency_response.md): C_r is solved to hold r/δ_sw = 0.510 1/s (paper §2.2).
SINGLE_TRACK_BASELINE = dict(mass_kg=1800.0, Iz_kg_m2=3500.0, a_m=1.48, b_m=1.48, Cf_N_rad=120e3)
TARGET_YAW_GAIN_1_S = 0.510


def _with_outputs(A, b, u, name):
    A = np.asarray(A, float)
    b = np.asarray(b, float).reshape(2, 1)
    C = np.vstack([np.eye(2), A[0] + np.array([0.0, u])])  # v_y, r, a_y = v̇_y + u r
    D = np.vstack([np.zeros((2, 1)), b[:1]])
    return ct.ss(A, b, C, D, name=name, inputs=["delta_rad"],
                 outputs=["v_y_m_s", "yaw_rate_rad_s", "a_y_m_s2"], states=["v_y", "r"])


def fitted_2state() -> ct.StateSpace:
    """The fitted 2-state model (paper §2.2), valid at 70 km/h."""
    return _with_outputs(A_FITTED, B_FITTED, FITTED_SPEED_M_S, "fitted_2state")


def solve_rear_stiffness(speed_m_s, steering_ratio, mass_kg, a_m, b_m, Cf_N_rad,
                         yaw_gain_1_s=TARGET_YAW_GAIN_1_S, **_):
    """C_r (N/rad) such that r/δ_sw = (u/L)/(i_s(1 + K_us u²)) equals ``yaw_gain_1_s``."""
    L = a_m + b_m
    K_us = ((speed_m_s / L) / (yaw_gain_1_s * steering_ratio) - 1.0) / speed_m_s**2
    inv = (b_m / Cf_N_rad - K_us * L**2 / mass_kg) / a_m
    if inv <= 0:
        raise ValueError(f"steering_ratio={steering_ratio} needs a negative rear cornering stiffness "
                         f"to give r/δ = {yaw_gain_1_s} 1/s at {speed_m_s} m/s")
    return 1.0 / inv


def single_track(speed_m_s=FITTED_SPEED_M_S, steering_ratio=12.0, Cr_N_rad=None, **params) -> ct.StateSpace:
    """Parametric single-track ("bicycle") model; C_r solved for 0.510 1/s unless given."""
    p = dict(SINGLE_TRACK_BASELINE, **params)
    m, Iz, a, b, Cf = p["mass_kg"], p["Iz_kg_m2"], p["a_m"], p["b_m"], p["Cf_N_rad"]
    if speed_m_s <= 0:
        raise ValueError(f"speed_m_s must be > 0, got {speed_m_s}")
    Cr = Cr_N_rad if Cr_N_rad is not None else solve_rear_stiffness(speed_m_s, steering_ratio, m, a, b, Cf)
    u, i_s = speed_m_s, steering_ratio
    A = [[-(Cf + Cr) / (m * u), (b * Cr - a * Cf) / (m * u) - u],
         [(b * Cr - a * Cf) / (Iz * u), -(a * a * Cf + b * b * Cr) / (Iz * u)]]
    B = [Cf / (m * i_s), a * Cf / (Iz * i_s)]
    return _with_outputs(A, B, u, "single_track")


def vehicle_from_config(config) -> ct.StateSpace:
    """The built-in vehicle named by ``config.vehicle_model`` (at ``config.speed_m_s``, ``steering_ratio``)."""
    if config.vehicle_model == "fitted_2state":
        return fitted_2state()
    return single_track(config.speed_m_s, config.steering_ratio)


#: States of a physical [v_y, r] vehicle model, in order.
VEHICLE_STATES = ("v_y", "r")
_INTERNAL_STATES = ("x_internal", "r")


def vehicle_from_system(sys, speed_m_s: float = FITTED_SPEED_M_S, name: str | None = None) -> ct.StateSpace:
    """A user-supplied python-control vehicle in the engine's 2-state form (states [v_y, r], input δ).

    Two kinds are accepted (continuous time only; the engine discretises with explicit Euler,
    docs/model.md):

    * a ``StateSpace`` with one input (δ, rad) and two states named ``v_y`` and ``r`` (as
      ``fitted_2state()``): a physical [v_y, r] model, used as is (its A, B are the vehicle of
      paper §2.2; outputs are rebuilt as v_y, r, a_y = v̇_y + u r);
    * any SISO δ → r system (``TransferFunction`` or ``StateSpace``, 1/s) whose minimal realisation
      is strictly proper of order 1 or 2. It is realised with r as the second state and an internal
      first state (observer form: ẋ₁ = −a₀ r + b₀ δ, ṙ = x₁ − a₁ r + b₁ δ for
      r/δ = (b₁ s + b₀)/(s² + a₁ s + a₀)); the first state is not a lateral velocity, so the model is
      marked ``internal_state`` in its name and sideslip or a_y-based options must be refused by
      the caller (``vvsteer.model.engine.packing.prepare`` does).

    Higher orders do not fit the engine's two vehicle slots and raise ``ValueError`` (realise such
    a vehicle as a linear filter of your own, or reduce it, e.g. with ``ct.balred``).

    Parameters
    ----------
    sys : control.StateSpace or control.TransferFunction
        The vehicle (δ in rad; r in rad/s).
    speed_m_s : float
        Forward speed u (m/s) for the a_y output row.
    name : str, optional
        Name of the returned system (default: the input's).

    Returns
    -------
    control.StateSpace
        States ["v_y", "r"] (or ["x_internal", "r"]), input "delta_rad", outputs
        ["v_y_m_s", "yaw_rate_rad_s", "a_y_m_s2"].
    """
    if not isinstance(sys, (ct.StateSpace, ct.TransferFunction)):
        raise TypeError(f"the vehicle must be a python-control StateSpace or TransferFunction, "
                        f"got {type(sys).__name__}")
    if not sys.isctime(strict=True):
        raise ValueError("the vehicle must be a continuous-time system (dt = 0); the engine discretises it "
                         "with explicit Euler at the config's dt_s")
    if sys.ninputs != 1:
        raise ValueError(f"the vehicle must have one input (steering-wheel angle δ), got {sys.ninputs}")
    label = name or (sys.name if "$" not in sys.name else "user_vehicle")
    if isinstance(sys, ct.StateSpace) and sys.nstates == 2 and tuple(sys.state_labels) in (VEHICLE_STATES,
                                                                                           _INTERNAL_STATES):
        out = _with_outputs(np.asarray(sys.A, float), np.asarray(sys.B, float)[:, 0], speed_m_s, label)
        out.set_states(list(sys.state_labels))  # an engine form of this function is accepted as is
        return out
    if sys.noutputs != 1:
        raise ValueError("a vehicle with several outputs must be a 2-state StateSpace with states named "
                         f"{list(VEHICLE_STATES)}; otherwise pass the SISO δ → r system")
    tf = ct.tf(ct.minreal(ct.ss(sys), verbose=False)) if isinstance(sys, ct.StateSpace) \
        else ct.minreal(sys, verbose=False)
    num = np.trim_zeros(np.atleast_1d(np.squeeze(np.asarray(tf.num[0][0], float))), "f")
    den = np.trim_zeros(np.atleast_1d(np.squeeze(np.asarray(tf.den[0][0], float))), "f")
    order = den.size - 1
    if order > 2:
        raise ValueError(f"a SISO δ → r vehicle of order {order} does not fit the engine's 2-state [v_y, r] "
                         "vehicle; pass a model of order <= 2 (e.g. reduced with ct.balred) or a 2-state "
                         "StateSpace with states named ['v_y', 'r']")
    if order < 1 or num.size > order:
        raise ValueError("a SISO δ → r vehicle must be strictly proper of order 1 or 2 (no direct feedthrough)")
    num, den = num / den[0], den / den[0]
    num = np.concatenate([np.zeros(order - num.size), num])
    if order == 2:  # r/δ = (b1 s + b0)/(s² + a1 s + a0), observer form with r the second state
        (a1, a0), (b1, b0) = den[1:], num
        A = np.array([[0.0, -a0], [1.0, -a1]])
        b = np.array([b0, b1])
    else:  # r/δ = b0/(s + a0): an unexcited, unobserved first state with the same pole
        a0, b0 = den[1], num[0]
        A = np.array([[-a0, 0.0], [0.0, -a0]])
        b = np.array([0.0, b0])
    out = _with_outputs(A, b, speed_m_s, f"{label}_internal_state")
    out.set_states(list(_INTERNAL_STATES))
    return out


def has_internal_state(vehicle: ct.StateSpace) -> bool:
    """Whether the vehicle's first state is an internal state rather than the lateral velocity v_y.

    Parameters
    ----------
    vehicle : control.StateSpace
        A vehicle in the engine's form (``vehicle_from_system``).

    Returns
    -------
    bool
        True for a SISO δ → r vehicle realised with an internal first state.
    """
    return tuple(vehicle.state_labels)[0] != VEHICLE_STATES[0]


def system_record(sys) -> dict:
    """JSON-ready description of a python-control system: kind, name, signals and matrices (A, B, C, D, dt).

    Parameters
    ----------
    sys : control.StateSpace or control.TransferFunction

    Returns
    -------
    dict
        {"name", "kind", "dt", "inputs", "outputs", "states", "A", "B", "C", "D"} (a transfer function is
        recorded as its state-space realisation together with "num"/"den").
    """
    ss = ct.ss(sys)
    out = {"name": sys.name, "kind": type(sys).__name__, "dt": float(ss.dt) if ss.dt not in (None, True) else ss.dt,
           "inputs": list(ss.input_labels), "outputs": list(ss.output_labels), "states": list(ss.state_labels)}
    for key in ("A", "B", "C", "D"):
        out[key] = np.asarray(getattr(ss, key), float).tolist()
    if isinstance(sys, ct.TransferFunction):
        out["num"] = [float(x) for x in np.squeeze(sys.num[0][0])] if sys.ninputs == sys.noutputs == 1 else None
        out["den"] = [float(x) for x in np.squeeze(sys.den[0][0])] if sys.ninputs == sys.noutputs == 1 else None
    return out


def steady_state_yaw_gain(vehicle: ct.StateSpace) -> float:
    """G_ss = r/δ at DC (1/s)."""
    return float(np.squeeze(ct.dcgain(vehicle[1, 0])))


def discretise(vehicle: ct.StateSpace, dt_s: float, method: str = "euler"):
    """Discrete (F, g) of q_{i} = F q_{i-1} + g δ_{i-1}: ``euler`` as the simulator (docs/model.md), or ``zoh``."""
    A, b = np.asarray(vehicle.A), np.asarray(vehicle.B)[:, 0]
    if method == "euler":
        return np.eye(A.shape[0]) + A * dt_s, b * dt_s
    if method == "zoh":
        d = ct.c2d(ct.ss(A, b.reshape(-1, 1), np.eye(A.shape[0]), 0), dt_s, method="zoh")
        return np.asarray(d.A), np.asarray(d.B)[:, 0]
    raise ValueError(f"method={method!r}; expected 'euler' or 'zoh'")


@njit(cache=True)
def kinematics_step(X, Y, psi, cos_psi, sin_psi, v, v_y, r, dt, sideslip, small_angle):
    """Explicit-Euler position and heading update (docs/model.md); v_y enters only with sideslip.

    ``cos_psi``, ``sin_psi`` are those of ψ_{i−1} (the engine keeps them up to date).
    ``small_angle``: cos ψ → 1, sin ψ → ψ (the linearised kinematics of the frequency and OCP views).
    """
    if small_angle:
        c, s = 1.0, psi
    else:
        c, s = cos_psi, sin_psi
    if sideslip:
        return X + (v * c - v_y * s) * dt, Y + (v * s + v_y * c) * dt, psi + r * dt
    return X + v * c * dt, Y + v * s * dt, psi + r * dt


@njit(cache=True)
def vehicle_step(vy, r, delta, a11, a12, a21, a22, b1, b2, dt):
    """q_i = q_{i-1} + (A q_{i-1} + b δ_{i-1}) Δt."""
    return vy + (a11 * vy + a12 * r + b1 * delta) * dt, r + (a21 * vy + a22 * r + b2 * delta) * dt
