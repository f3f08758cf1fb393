"""Optimal-steering lower bound: direct multiple shooting in casadi.

With perfect knowledge (no perception noise, no delay, no intermittency) the best any driver can
do on the slalom under the continuous-rate cost (paper Eq. 5 with Eq. 6) is

    min_{δ̇_0..δ̇_{N−1}}  k_path (1/N) Σ_i (Y_i − y*(X_i))²  +  k_steer (1/(NΔt)) Σ_i δ̇_i²

subject to the simulator's own Euler vehicle and kinematics (``vvsteer.model.vehicle``, ``docs/model.md``) from the start state
(X₀, Y₀, ψ₀, v_y = r = δ = 0): q_i = q_{i−1} + (A q_{i−1} + bδ_{i−1})Δt, δ_i = δ_{i−1} + δ̇_{i−1}Δt,
and X, Y, ψ as in ``vvsteer.model.vehicle.kinematics_step`` (``kinematics="exact"`` or
``"small_angle"``). The horizon is split into shooting intervals of ``samples_per_interval``
samples; the interval start states are decision variables joined by continuity constraints
(direct multiple shooting); ipopt solves the NLP (a convex QP for small-angle kinematics).
α does not enter (perfect knowledge), so the bound is one number per cone spacing; the gap of a
driver at α is its mean cost under the same cost minus this floor.
"""
from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass

import casadi as ca
import numpy as np

from ..model import SteeringConfig
from ..model.manoeuvres import path_from_config
from ..model.vehicle import discretise, vehicle_from_config
from .optimise import solve_ipopt

__all__ = ["OptimalSteering", "optimal_steering"]


@dataclass
class OptimalSteering:
    """The optimal steering trajectory and its cost terms (J_steer in the continuous-rate form).

    Parameters
    ----------
    J_tot, J_path, J_steer : float
        k_path·J_path + k_steer·J_steer, and its terms (Eqs. 5-6).
    n_samples : int
        Horizon N.
    kinematics : str
        ``"exact"`` or ``"small_angle"``.
    cone_spacing_m : float
        Cone spacing D [m].
    k_path, k_steer : float
        Cost weights.
    n_intervals : int
        Shooting intervals.
    n_iterations : int
        ipopt iterations.
    wall_s : float
        Wall time [s].
    status : str
        ipopt's return status.
    t_s, x_m, y_m : numpy.ndarray
        Times [s] and positions [m] of the optimal trajectory.
    steering_wheel_angle_rad : numpy.ndarray
        δ [rad].
    steering_rate_rad_s : numpy.ndarray
        δ̇ [rad/s], the controls.
    config : dict
        The ``SteeringConfig``, as a dict.
    """

    J_tot: float
    J_path: float
    J_steer: float
    n_samples: int
    kinematics: str
    cone_spacing_m: float
    k_path: float
    k_steer: float
    n_intervals: int
    n_iterations: int
    wall_s: float
    status: str
    t_s: np.ndarray
    x_m: np.ndarray
    y_m: np.ndarray
    steering_wheel_angle_rad: np.ndarray
    steering_rate_rad_s: np.ndarray
    config: dict

    def to_dict(self, trajectories: bool = False) -> dict:
        """The result as JSON-ready data; the trajectories (as lists) only with ``trajectories=True``."""
        d = asdict(self)
        for k in ("t_s", "x_m", "y_m", "steering_wheel_angle_rad", "steering_rate_rad_s"):
            if trajectories:
                d[k] = np.asarray(d[k]).tolist()
            else:
                d.pop(k)
        return d


def _euler_step(s, u, F, g, v, dt, small_angle):
    """One simulator step: s = [X, Y, ψ, v_y, r, δ] → next state under δ̇ = u."""
    X, Y, psi, vy, r, delta = (s[j] for j in range(6))
    c, sn = (1.0, psi) if small_angle else (ca.cos(psi), ca.sin(psi))
    return ca.vertcat(X + v * c * dt, Y + v * sn * dt, psi + r * dt,
                      F[0, 0] * vy + F[0, 1] * r + g[0] * delta,
                      F[1, 0] * vy + F[1, 1] * r + g[1] * delta, delta + u * dt)


def optimal_steering(config: SteeringConfig | None = None, n_samples: int | None = None,
                     samples_per_interval: int = 10, k_steer: float = 0.1, verbose: bool = False
                     ) -> OptimalSteering:
    """Solve the perfect-knowledge optimal steering problem on the config's slalom.

    Parameters
    ----------
    config : SteeringConfig, optional
        Task, vehicle, kinematics (``exact`` or ``small_angle``), k_path (default ``SteeringConfig()``);
        slalom, no sideslip, ``start_state="tangent"``.
    n_samples : int, optional
        Horizon N (default the samples a run takes at constant X speed v, ceil(n_cones·D/(vΔt)); pass
        the simulated runs' count for exact kinematics).
    samples_per_interval : int, optional
        Samples per shooting interval (default 10).
    k_steer : float, optional
        Weight of the continuous-rate J_steer (default 0.1, the continuous driver's).
    verbose : bool, optional
        Print ipopt's progress.

    Returns
    -------
    OptimalSteering
        The floor J_tot, its terms and the optimal trajectory.

    Raises
    ------
    ValueError
        For a task or option the bound does not model.
    OptimisationError
        If ipopt fails.

    Examples
    --------
    >>> from vvsteer import SteeringConfig
    >>> from vvsteer.ocp import optimal_steering
    >>> floor = optimal_steering(SteeringConfig(driver="continuous", n_cones=2))
    >>> floor.n_samples, round(floor.J_tot, 3)
    (643, 0.281)
    """
    c = config or SteeringConfig()
    if c.manoeuvre != "slalom":
        raise ValueError(f"manoeuvre={c.manoeuvre!r}; the lower bound is built for the slalom")
    if c.sideslip:
        raise ValueError("sideslip=True is not modelled in the lower bound; use sideslip=False")
    if c.start_state != "tangent":
        raise ValueError(f"start_state={c.start_state!r} is not modelled in the lower bound; use 'tangent'")
    if samples_per_interval < 1:
        raise ValueError(f"samples_per_interval must be >= 1, got {samples_per_interval}")
    t0 = time.perf_counter()
    path = path_from_config(c)
    F, g = discretise(vehicle_from_config(c), c.dt_s, "euler")
    v, dt = float(c.speed_m_s), float(c.dt_s)
    N = int(n_samples) if n_samples is not None else int(math.ceil(path.length_m / (v * dt)))
    if N < 2:
        raise ValueError(f"n_samples must be >= 2, got {N}")
    small = c.kinematics == "small_angle"
    A, D = path.amplitude_m, path.half_wavelength_m
    M = samples_per_interval
    bounds = list(range(0, N, M)) + [N]
    X0, Y0, psi0 = path.start_state()
    # one shooting interval of m samples: accumulates Σ e² over its samples and returns the end state
    s = ca.SX.sym("s", 6)
    u = ca.SX.sym("u")
    e2 = (s[1] - A * ca.sin(math.pi * s[0] / D)) ** 2
    step = ca.Function("step", [s, u], [_euler_step(s, u, F, g, v, dt, small), e2])
    interval_fns = {}

    def interval(m):
        if m not in interval_fns:
            s0 = ca.SX.sym("s0", 6)
            U = ca.SX.sym("U", m)
            si, cost = s0, 0
            for j in range(m):
                sn, ej = step(si, U[j])
                cost += ej
                si = sn
            interval_fns[m] = ca.Function(f"interval{m}", [s0, U], [si, cost])
        return interval_fns[m]

    n_int = len(bounds) - 1
    S = ca.MX.sym("S", 6, n_int)  # interval start states
    U = ca.MX.sym("U", N)
    cont, e2_sum = [], 0
    start = ca.DM([X0, Y0, psi0, 0, 0, 0])
    cont.append(S[:, 0] - start)
    for k in range(n_int):
        a, b = bounds[k], bounds[k + 1]
        s_end, ek = interval(b - a)(S[:, k], U[a:b])
        e2_sum += ek
        if k + 1 < n_int:
            cont.append(S[:, k + 1] - s_end)
    unit = (180.0 / math.pi) ** 2 if c.steer_cost_units == "deg" else 1.0
    factor = unit * (dt if c.steer_cost_cont_sum == "time_average" else 1.0)
    Jp = e2_sum / N
    Js = ca.sumsqr(U) / (N * dt) * factor
    J = c.k_path * Jp + k_steer * Js
    x = ca.vertcat(ca.vec(S), U)
    gcon = ca.vertcat(*cont)
    # initial guess: the start state propagated with zero steering at each interval start
    S0 = np.zeros((6, n_int))
    X_start = X0 + v * dt * np.array(bounds[:-1], float)
    S0[0] = X_start
    S0[1] = A * np.sin(math.pi * X_start / D)
    x0 = np.concatenate([S0.T.ravel(), np.zeros(N)])
    x_opt, f_opt, stats, solve_s = solve_ipopt(J, x, x0, -np.inf, np.inf, gcon, 0.0, 0.0, verbose,
                                               {"max_iter": 500, "tol": 1e-10})
    Uo = x_opt[6 * n_int:]
    # replay the optimal controls through the step function (also checks continuity)
    st = np.array([X0, Y0, psi0, 0, 0, 0], float)
    xs, ys, ds, e2s = np.zeros(N), np.zeros(N), np.zeros(N), 0.0
    for i in range(N):
        xs[i], ys[i], ds[i] = st[0], st[1], st[5]
        sn, ei = step(st, Uo[i])
        e2s += float(ei)
        st = np.array(sn).ravel()
    J_path = e2s / N
    J_steer = float(np.sum(Uo ** 2)) / (N * dt) * factor
    return OptimalSteering(
        J_tot=c.k_path * J_path + k_steer * J_steer, J_path=J_path, J_steer=J_steer, n_samples=N,
        kinematics=c.kinematics, cone_spacing_m=float(c.cone_spacing_m), k_path=float(c.k_path),
        k_steer=float(k_steer), n_intervals=n_int, n_iterations=int(stats["iter_count"]),
        wall_s=time.perf_counter() - t0, status=stats["return_status"], t_s=np.arange(N) * dt, x_m=xs,
        y_m=ys, steering_wheel_angle_rad=ds, steering_rate_rad_s=Uo, config=c.to_dict())
