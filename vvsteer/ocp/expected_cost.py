"""Exact expected cost of the continuous driver, built symbolically in casadi.

With small-angle kinematics (``kinematics="small_angle"``), the small-angle desired yaw rate
(``omega_star_mode="arc_small_angle"``), no sideslip and per-sample white cue noise, the closed
loop of the continuous driver (paper §2.2; ``vvsteer.model.linear.ContinuousLoop``, whose ``step``
is the transition used here) is a linear time-invariant discrete system with a deterministic
periodic input (the slalom) and white noise:

    z_i = A z_{i-1} + b·y*(X_i + v T_P) + e_P w_i ,        w_i ~ N(0, q) i.i.d.

    z_i = [Y_i, ψ_i, v_y,i, r_i, δ_i, Δδ_i, Δδ_{i-1}, …, Δδ_{i-L}]   (L = delay in samples, 20)

in the simulator's update order (docs/model.md): Euler from the states and
inputs at i−1, then Δδ_i = −K(ω̂_i − ω̂*_i) from the new states, and δ̇_i = Δδ_{i−L}/ΔT. With the
mean m_i and the impulse response h_l = A^l e_P, the expectations of the run's costs are exactly

    E[J_path]  = (1/N) Σ_i [(m_Y,i − y*_i)²      + q Σ_{l≤i} h_Y,l²]
    E[J_steer] = (1/(NΔt)) Σ_i [(m_L,i/ΔT)²      + q Σ_{l≤i} (h_L,l/ΔT)²]

and Σ_i Σ_{l≤i} h_l² = Σ_l (N − l) h_l², the trace form of the covariance recursion
Σ_i = A Σ_{i−1} Aᵀ + q e_P e_Pᵀ. Both recursions run in one casadi ``mapaccum`` over the N samples,
so the cost is differentiable (to any order) in K, W_vis, T_P, α and the noise levels.

For configs with exact kinematics or the exact arc, the same function is the small-angle
linearisation of the loop: a surrogate, not exact (see ``docs/optimisation.md``). Divergence
(|y − y*| > bound) is not modelled; it does not occur near the optima.
"""
from __future__ import annotations

import copy
import math
from dataclasses import dataclass

import casadi as ca
import numpy as np

from ..model.config import SteeringConfig
from ..model.linear import ContinuousLoop, continuous_loop, delta_error_noise_variance, small_angle_positions

__all__ = ["PARAMS", "LinearLoop", "linear_loop", "perceived_gain", "delta_error_noise_variance", "ExpectedCost",
           "expected_cost_for", "evaluate_expected_cost", "covariance_reference"]

#: The differentiable parameters, in the order of the parameter vector p.
PARAMS = ("K_s", "W_vis", "T_P_s", "alpha", "sigma_vis_rad_s", "sigma_ves_rad_s")


@dataclass(frozen=True)
class LinearLoop:
    """The constants of the expected-cost model of one config (everything but the parameters p):
    the closed loop ``model`` and the run (slalom samples, start state, cost weights)."""

    config: SteeringConfig
    model: ContinuousLoop  # the discrete closed loop (vehicle, delay chain, noise, cost factor)
    N: int  # samples in the run (the run ends when X ≥ n_cones·D)
    X: np.ndarray  # X_i (m), i = 0..N-1, as the simulator accumulates it
    amplitude: float  # slalom amplitude A (m)
    D: float  # cone spacing (m)
    psi0: float  # start heading (rad)
    k_path: float
    k_steer: float
    exact: bool  # True when the config is exactly the linear loop modelled here

    @property
    def F(self) -> np.ndarray:  # Euler vehicle transition q_i = F q_{i-1} + g δ_{i-1}
        return self.model.F

    @property
    def g(self) -> np.ndarray:
        return self.model.g

    @property
    def v(self) -> float:  # speed v (m/s)
        return self.model.speed_m_s

    @property
    def dt(self) -> float:  # Δt (s)
        return self.model.dt_s

    @property
    def delta_T(self) -> float:  # ΔT (s); δ̇ = Δδ(t − L Δt)/ΔT
        return self.model.delta_T_s

    @property
    def L(self) -> int:  # total delay in samples (ΔT/2 + sensory + motor delay)
        return self.model.delay_steps

    @property
    def noise_factor(self) -> float:  # per-sample std / σ (noise_mode)
        return self.model.noise_factor

    @property
    def sigma_star(self) -> float:  # per-sample std of ω̂* noise (0 unless omega_star_noise)
        return self.model.sigma_star

    @property
    def rescale(self) -> bool:  # mechanism (B) input side
        return self.model.rescale

    @property
    def steer_factor(self) -> float:  # unit/time-average factor of J_steer
        return self.model.steer_cost_factor


def linear_loop(config: SteeringConfig) -> LinearLoop:
    """Check that the config has a linear continuous-driver loop and collect its constants.

    Raises ValueError for settings this model cannot represent (intermittent driver, sideslip,
    Kalman perception, motion cueing, non-slalom manoeuvres, the bearing ω̂*).
    """
    c = config
    if c.driver != "continuous":
        raise ValueError(f"driver={c.driver!r}: the expected-cost model is for driver='continuous'")
    if c.manoeuvre != "slalom":
        raise ValueError(f"manoeuvre={c.manoeuvre!r}: the expected-cost model needs the slalom")
    if c.sideslip:
        raise ValueError("sideslip=True makes X depend on v_y (not linear); use sideslip=False")
    if c.perception != "cue_integration" or c.cueing:
        raise ValueError("the expected-cost model needs perception='cue_integration' and no cueing")
    if c.omega_star_mode == "bearing":
        raise ValueError("omega_star_mode='bearing' is not modelled; use 'arc_small_angle' (or 'arc')")
    if c.omega_star_reference != "heading" or c.start_state not in ("tangent", "straight"):
        raise ValueError(f"omega_star_reference={c.omega_star_reference!r}, start_state={c.start_state!r}: "
                         "the expected-cost model has the heading-referenced ω̂* and the tangent or straight start")
    model = continuous_loop(c)
    X = small_angle_positions(c.n_cones * c.cone_spacing_m, model.speed_m_s, model.dt_s)
    # start on the path at x = 0 (y* = 0), along its tangent or straight ahead
    psi0 = math.atan(c.path_amplitude_m * math.pi / c.cone_spacing_m) if c.start_state == "tangent" else 0.0
    return LinearLoop(
        config=c, model=model, N=len(X), X=X,
        amplitude=float(c.path_amplitude_m), D=float(c.cone_spacing_m), psi0=psi0, k_path=float(c.k_path),
        k_steer=float(c.k_steer_effective),
        exact=c.kinematics == "small_angle" and c.omega_star_mode == "arc_small_angle")


def perceived_gain(W_vis, alpha, rescale: bool):
    """Gain of ω̂ on the true yaw rate: W_vis + W_ves·α (Eq. 2), or W_vis + W_ves under rescaling (B)."""
    return W_vis + (1 - W_vis) * (1 if rescale else alpha)


def _transition(loop: LinearLoop, z, y_target, K, gain, T_P):
    """One sample of the closed loop (simulator order, ``ContinuousLoop.step``); z_i from z_{i-1}."""
    return ca.vertcat(*loop.model.step(z, y_target, K, gain, T_P))


def _build(loop: LinearLoop):
    nz = 6 + loop.L
    p = ca.SX.sym("p", len(PARAMS))
    K, W_vis, T_P, alpha, s_vis, s_ves = (p[j] for j in range(len(PARAMS)))
    gain = perceived_gain(W_vis, alpha, loop.rescale)
    phi = math.pi * loop.v * T_P / loop.D  # y*(X + vT_P) = A sin(πX/D + φ)
    cphi, sphi = ca.cos(phi), ca.sin(phi)
    s = ca.SX.sym("s", 2 * nz + 6)
    d = ca.SX.sym("d", 4)  # [y*(X_i), sin(πX_i/D), cos(πX_i/D), N − i]
    m, h = s[:nz], s[nz:2 * nz]
    y_t = loop.amplitude * (d[1] * cphi + d[2] * sphi)
    mn = _transition(loop, m, y_t, K, gain, T_P)
    hn = _transition(loop, h, 0.0, K, gain, T_P)
    ddm = mn[5 + loop.L] / loop.delta_T
    ddh = hn[5 + loop.L] / loop.delta_T
    acc = s[2 * nz:] + ca.vertcat((mn[0] - d[0]) ** 2, ddm ** 2, d[3] * hn[0] ** 2, d[3] * ddh ** 2,
                                  mn[3] ** 2, d[3] * hn[3] ** 2)
    step = ca.Function("closed_loop_step", [s, d, p], [ca.vertcat(mn, hn, acc)])

    # step 0 (i = 0): start state, Δδ_0 from the noise-free start, buffer empty
    X = loop.X
    N = loop.N
    kx = math.pi / loop.D
    y0t = loop.amplitude * (math.sin(kx * X[0]) * cphi + math.cos(kx * X[0]) * sphi)
    Y0 = loop.amplitude * math.sin(kx * X[0])
    omega_star0 = 2.0 * ((y0t - Y0) - loop.v * T_P * loop.psi0) / (loop.v * T_P ** 2)
    m0 = ca.vertcat(Y0, loop.psi0, 0, 0, 0, -K * (0 - omega_star0), ca.DM.zeros(loop.L))
    h0 = ca.DM.zeros(nz)
    h0[5] = 1.0  # e_P: a unit noise sample enters Δδ_i
    acc0 = ca.vertcat(0.0, (m0[5 + loop.L] / loop.delta_T) ** 2, 0.0, 0.0, 0.0, 0.0)  # e_0 = r_0 = 0
    s0 = ca.vertcat(m0, h0, acc0)
    data = np.vstack([loop.amplitude * np.sin(kx * X[1:]), np.sin(kx * X[1:]), np.cos(kx * X[1:]),
                      N - np.arange(1, N)])
    run = step.mapaccum("closed_loop_run", N - 1)
    pp = ca.MX.sym("p", len(PARAMS))
    s0f = ca.Function("s0", [p], [s0])
    traj = run(s0f(pp), ca.DM(data), ca.repmat(pp, 1, N - 1))
    final = traj[:, -1]
    a = final[2 * nz:]
    q = loop.model.noise_variance(pp[0], pp[1], pp[3], loop.noise_factor * pp[4], loop.noise_factor * pp[5])
    # the start sample's own noise enters through h_0; its Y- and δ̇-components are zero
    Jp = (a[0] + q * a[2]) / N
    Js = (a[1] + q * a[3]) / (N * loop.dt) * loop.steer_factor
    Jt = loop.k_path * Jp + loop.k_steer * Js
    sum_r2 = a[4] + q * a[5]  # E[Σ_i r_i²] (for the expected reliabilities, Eq. 4)
    return ca.Function("expected_cost", [pp], [Jp, Js, Jt, sum_r2], ["p"],
                       ["J_path", "J_steer", "J_tot", "sum_r2"]), \
        ca.Function("expected_trajectory", [pp], [traj[:nz, :], traj[nz:2 * nz, :], q], ["p"],
                    ["mean", "impulse", "q"])


def _transition_nonlinear(loop: LinearLoop, z, K, gain, T_P, exact_kinematics: bool, exact_arc: bool):
    """Noise-free step of the simulator's loop with X as a state: z = [X, Y, ψ, v_y, r, δ, Δδ buffer]."""
    v, dt = loop.v, loop.dt
    X, Y, psi, vy, r, delta = (z[j] for j in range(6))
    buf = z[6:]
    c, sn = (ca.cos(psi), ca.sin(psi)) if exact_kinematics else (1.0, psi)
    Xn = X + v * c * dt
    Yn = Y + v * sn * dt
    psin = psi + dt * r
    vyn, rn, deltan = loop.model.vehicle_step(vy, r, delta, buf[loop.L])
    y_t = loop.amplitude * ca.sin(math.pi * (Xn + v * T_P) / loop.D)
    dxw, dyw = v * T_P, y_t - Yn
    if exact_arc:
        cn, snn = ca.cos(psin), ca.sin(psin)
        dx = cn * dxw + snn * dyw
        dy = -snn * dxw + cn * dyw
        omega_star = 2.0 * v * dy / (dx ** 2 + dy ** 2)
    else:
        omega_star = 2.0 * (dyw - dxw * psin) / (v * T_P ** 2)
    P = -K * (gain * rn - omega_star)
    return ca.vertcat(Xn, Yn, psin, vyn, rn, deltan, P, buf[:loop.L])


def _build_nonlinear(loop: LinearLoop):
    """Surrogate for exact kinematics and/or the exact arc: the mean is the noise-free nonlinear run
    (first-order mean), the noise part is the small-angle LTI covariance; the run length is a smooth
    count of the samples with X < n_cones·D."""
    c = loop.config
    exact_kin = c.kinematics == "exact"
    exact_arc = c.omega_star_mode == "arc"
    nz = 6 + loop.L
    length = c.n_cones * c.cone_spacing_m
    n_steps = int(loop.N * 1.04) + 40
    eps = 0.25 * loop.v * loop.dt
    p = ca.SX.sym("p", len(PARAMS))
    K, W_vis, T_P, alpha = p[0], p[1], p[2], p[3]
    gain = perceived_gain(W_vis, alpha, loop.rescale)
    s = ca.SX.sym("s", (nz + 1) + nz + 10)
    l = ca.SX.sym("l")
    m, h, acc = s[:nz + 1], s[nz + 1:2 * nz + 1], s[2 * nz + 1:]
    mn = _transition_nonlinear(loop, m, K, gain, T_P, exact_kin, exact_arc)
    hn = _transition(loop, h, 0.0, K, gain, T_P)
    w = 0.5 * (1 + ca.tanh((length - mn[0]) / eps))  # sample counted while X < length
    e = mn[1] - loop.amplitude * ca.sin(math.pi * mn[0] / loop.D)
    ddm = mn[6 + loop.L] / loop.delta_T
    ddh = hn[5 + loop.L] / loop.delta_T
    accn = acc + ca.vertcat(w * e ** 2, w * ddm ** 2, w, w * mn[4] ** 2, hn[0] ** 2, l * hn[0] ** 2,
                            ddh ** 2, l * ddh ** 2, hn[3] ** 2, l * hn[3] ** 2)
    step = ca.Function("closed_loop_step_nl", [s, l, p], [ca.vertcat(mn, hn, accn)])
    X0, Y0 = 0.0, 0.0
    y0t = loop.amplitude * ca.sin(math.pi * loop.v * T_P / loop.D)
    if exact_arc:
        cp, sp = math.cos(loop.psi0), math.sin(loop.psi0)
        dx = cp * loop.v * T_P + sp * (y0t - Y0)
        dy = -sp * loop.v * T_P + cp * (y0t - Y0)
        om0 = 2.0 * loop.v * dy / (dx ** 2 + dy ** 2)
    else:
        om0 = 2.0 * ((y0t - Y0) - loop.v * T_P * loop.psi0) / (loop.v * T_P ** 2)
    m0 = ca.vertcat(X0, Y0, loop.psi0, 0, 0, 0, K * om0, ca.DM.zeros(loop.L))
    h0 = ca.DM.zeros(nz)
    h0[5] = 1.0
    acc0 = ca.vertcat(0.0, 0.0, 1.0, 0.0, ca.DM.zeros(6))  # step 0: e = δ̇ = r = 0, counted
    s0f = ca.Function("s0", [p], [ca.vertcat(m0, h0, acc0)])
    run = step.mapaccum("closed_loop_run_nl", n_steps - 1)
    pp = ca.MX.sym("p", len(PARAMS))
    traj = run(s0f(pp), ca.DM(np.arange(1, n_steps)).T, ca.repmat(pp, 1, n_steps - 1))
    a = traj[2 * nz + 1:, -1]
    q = loop.model.noise_variance(pp[0], pp[1], pp[3], loop.noise_factor * pp[4], loop.noise_factor * pp[5])
    N = a[2]
    # Σ_i Σ_{l≤i} h_l² = Σ_l (N − l) h_l² = N Σh² − Σ l h²  (h has decayed long before l ≈ N)
    Jp = (a[0] + q * (N * a[4] - a[5])) / N
    Js = (a[1] + q * (N * a[6] - a[7])) / (N * loop.dt) * loop.steer_factor
    Jt = loop.k_path * Jp + loop.k_steer * Js
    sum_r2 = a[3] + q * (N * a[8] - a[9])
    return ca.Function("expected_cost", [pp], [Jp, Js, Jt, sum_r2], ["p"],
                       ["J_path", "J_steer", "J_tot", "sum_r2"]), \
        ca.Function("expected_trajectory", [pp], [traj[:nz + 1, :], traj[nz + 1:2 * nz + 1, :], q], ["p"],
                    ["mean", "impulse", "q"])


class ExpectedCost:
    """Symbolic expected cost of the continuous driver for one config.

    ``ec = ExpectedCost(config)``; ``ec.function`` is a casadi ``Function`` p ↦ (E[J_path],
    E[J_steer], E[J_tot], E[Σ r²]) with p = (K_s, W_vis, T_P_s, alpha, sigma_vis_rad_s, sigma_ves_rad_s)
    (``PARAMS``; σ as in the config, converted per ``noise_mode``). ``ec(**values)`` evaluates it
    with any parameter overridden (the rest from the config) and returns a dict of floats.
    """

    def __init__(self, config: SteeringConfig):
        self.loop = linear_loop(config)
        self.config = config
        self.function, self.trajectory = (_build if self.loop.exact else _build_nonlinear)(self.loop)
        self._shared = {"sx": None}
        self._solvers = {}

    @property
    def sx_function(self) -> ca.Function:
        """The same function expanded to casadi SX (slower to build, much faster derivatives)."""
        if self._shared["sx"] is None:
            self._shared["sx"] = self.function.expand()
        return self._shared["sx"]

    @property
    def exact(self) -> bool:
        """True when the simulated loop is exactly the modelled linear loop."""
        return self.loop.exact

    def p(self, **values) -> np.ndarray:
        """The parameter vector (config values with ``values`` overriding them)."""
        unknown = set(values) - set(PARAMS)
        if unknown:
            raise ValueError(f"unknown parameter(s) {sorted(unknown)}; expected some of {PARAMS}")
        p = np.array([float(values.get(name, getattr(self.config, name))) for name in PARAMS])
        if self.loop.rescale and p[PARAMS.index("alpha")] == 0.0:
            raise ValueError("alpha=0 with vestibular_rescaling: the rescaled cue is undefined (the simulator "
                             "switches to W_vis=1, B_alpha0); give alpha > 0 or W_vis=1 without rescaling")
        return p

    def __call__(self, **values) -> dict:
        out = self.function(p=self.p(**values))
        return {k: float(out[k]) for k in ("J_path", "J_steer", "J_tot", "sum_r2")}


_CACHE: dict = {}


def expected_cost_for(config: SteeringConfig) -> "ExpectedCost":
    """An ``ExpectedCost`` for the config from a cache: configs differing only in ``PARAMS`` (which are
    inputs) share one symbolic model and its ipopt solvers; the returned object's defaults are the
    given config's values."""
    key = SteeringConfig(**{**config.to_dict(), **{n: getattr(SteeringConfig, n) for n in PARAMS}}).to_json(
        sort_keys=True)
    ec = _CACHE.get(key)
    if ec is None:
        if len(_CACHE) >= 16:
            _CACHE.pop(next(iter(_CACHE)))
        ec = _CACHE[key] = ExpectedCost(config)
    if ec.config is config:
        return ec
    view = copy.copy(ec)  # shares the casadi functions, the SX expansion holder and the solver cache
    view.config = config
    return view


def evaluate_expected_cost(config: SteeringConfig, **values) -> dict:
    """E[J_path], E[J_steer], E[J_tot] of the continuous driver (config values, ``values`` overriding).

    Exact for small-angle kinematics and ω̂* (this module's docstring), the small-angle linearisation
    otherwise; Eqs. 5–6 of the paper in expectation over the cue noise.

    Parameters
    ----------
    config : SteeringConfig
        The continuous driver's task and parameters (the symbolic model is cached per config, ``PARAMS`` aside).
    **values
        Values of some of ``PARAMS`` (K_s [s], W_vis, T_P_s [s], alpha, sigma_vis_rad_s, sigma_ves_rad_s
        [rad/s]) in place of the config's.

    Returns
    -------
    dict
        ``J_path`` [m²] (Eq. 5), ``J_steer`` (Eq. 6, angles in ``config.steer_cost_units``) and ``J_tot``
        (expected costs, floats), and ``sum_r2`` (E[Σ r²] [rad²/s²], for the expected reliabilities of Eq. 4).

    Examples
    --------
    >>> from vvsteer import SteeringConfig
    >>> from vvsteer.ocp.expected_cost import evaluate_expected_cost
    >>> cfg = SteeringConfig(driver="continuous", kinematics="small_angle", omega_star_mode="arc_small_angle")
    >>> E = evaluate_expected_cost(cfg.replace(n_cones=4), K_s=1.5)
    >>> sorted(E), E["J_tot"] > 0
    (['J_path', 'J_steer', 'J_tot', 'sum_r2'], True)
    """
    return expected_cost_for(config)(**values)


def covariance_reference(config: SteeringConfig, **values) -> dict:
    """Plain numpy reference: mean recursion plus full covariance recursion Σ_i = AΣAᵀ + q e_P e_Pᵀ.

    Independent of the casadi build (uses the dense transition matrix); for tests only (slow-ish).
    """
    ec = ExpectedCost(config)
    loop = ec.loop
    p = ec.p(**values)
    K, W_vis, T_P, alpha, s_vis, s_ves = p
    gain = float(perceived_gain(W_vis, alpha, loop.rescale))
    nz = 6 + loop.L
    z = ca.SX.sym("z", nz)
    yt = ca.SX.sym("yt")
    fz = ca.Function("f", [z, yt], [_transition(loop, z, yt, K, gain, T_P)])
    A = np.array(ca.Function("A", [z, yt], [ca.jacobian(fz(z, yt), z)])(np.zeros(nz), 0.0))
    b = np.array(fz(np.zeros(nz), 1.0)).ravel()
    q = float(loop.model.noise_variance(K, W_vis, alpha, loop.noise_factor * s_vis, loop.noise_factor * s_ves))
    kx = math.pi / loop.D
    ystar = loop.amplitude * np.sin(kx * loop.X)
    ytar = loop.amplitude * np.sin(kx * (loop.X + loop.v * T_P))
    m = np.zeros(nz)
    m[0], m[1] = ystar[0], loop.psi0
    m[5] = 2.0 * ((ytar[0] - m[0]) - loop.v * T_P * loop.psi0) * K / (loop.v * T_P ** 2)
    S = np.zeros((nz, nz))
    S[5, 5] = q
    e2 = dd2 = r2 = 0.0
    iL = 5 + loop.L
    for i in range(loop.N):
        if i > 0:
            m = A @ m + b * ytar[i]
            S = A @ S @ A.T
            S[5, 5] += q
        e2 += (m[0] - ystar[i]) ** 2 + S[0, 0]
        dd2 += (m[iL] ** 2 + S[iL, iL]) / loop.delta_T ** 2
        r2 += m[3] ** 2 + S[3, 3]
    Jp = e2 / loop.N
    Js = dd2 / (loop.N * loop.dt) * loop.steer_factor
    return {"J_path": Jp, "J_steer": Js, "J_tot": loop.k_path * Jp + loop.k_steer * Js, "sum_r2": r2}
