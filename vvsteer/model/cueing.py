"""Motion cueing between the vehicle's motion and the vestibular cue (python-control systems,
discretised for the simulator).

**Yaw channel (used by the engine).** The simulator's vestibular cue is
ω_ves = α·ω_body + ν_ves with ω_body = F(r), where r is the true yaw rate and F the *unit-gain*
filter returned by :func:`vestibular_channel`::

    F(s) = W(s)·S(s),   W(s) = (s/(s + ω_b))^n   (classical high-pass washout, order n = 1…3,
                                                 break frequency ω_b = 2π f_b; W = 1 for "scaling")
                        S(s) = semicircular-canal dynamics when ``config.kalman.scc`` is set
                               (``vvsteer.model.sensors.canal_dynamics``), else 1.

**Gain convention (one place):** the motion gain of the cueing algorithm — linear scaling's α and
the washout gain G alike — is ``config.alpha`` (or the per-run ``alpha`` of ``simulate``). The
filter in ``config.cueing`` only shapes the signal and always has unit high-frequency gain, so a
washout with f_b → 0 is exactly linear scaling by α, and mechanism (B) (``vestibular_rescaling``)
still divides by the platform gain α. ``config.cueing`` therefore never holds a gain::

    config.cueing = {"kind": "washout", "washout_break_hz": f_b, "washout_order": n}   # gain: config.alpha
    config.cueing = {"kind": "scaling"}                                                # today's behaviour

Each first-order section s/(s + ω_b) is discretised by zero-order hold with ``ct.c2d``, giving
(z − 1)/(z − a) with a = exp(−ω_b Δt), and the sections are put in series (``yaw_washout_discrete``);
the OCP model of the study (``vvsteer.model.linear.ContinuousLoop.step``) writes the same recursion
out for casadi symbols. A user-supplied python-control filter can replace W (``washout=`` of
``vestibular_system``, ``prepare`` and ``simulate``; ``washout_system``).

**Lateral channel** (library functions below; in the loop via :func:`lateral_channel` when the
Kalman estimator has its otolith measurement, ``kalman={"otolith": True}``, see
``vvsteer.model.sensors.otolith_model``). For the
lateral specific force a_y (m/s²) the classical algorithm splits the demand into a high-pass
translational part and a low-frequency part rendered by tilting the cab (tilt coordination)::

    a_platform = G_a·W_a(s)·a_y           (high-pass washout of order n_a, break f_a)
    θ_cmd      = asin(G_a·L(s)·a_y / g)   (L: 2nd-order critically damped low-pass, break f_t)
    θ          = θ_cmd rate-limited to |θ̇| ≤ θ̇_max (default 3 °/s, a common roll-rate
                 perception threshold used in tilt coordination, e.g. Reid & Nahon 1985)
    f_y        = a_platform + g sin θ     (lateral specific force felt in the cab)

and the otoliths' response to f_y uses the Nash, Cole & Bigler (2016, Table 3) transfer function
0.4(1 + 10s)/((1 + 5s)(1 + 0.016s)) (``vvsteer.model.sensors.otolith_ss``).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import control as ct
import numpy as np
from scipy.signal import lfilter

from .suboptions import SubOptions
from .sensors import canal_dynamics, otolith_discrete, otolith_model, otolith_noise_std, otolith_ss, scc_discrete

__all__ = ["CUEING_KINDS", "CueingOptions", "DEFAULT_TILT_RATE_LIMIT_DEG_S", "G_M_S2", "apply_discrete",
           "cued_yaw_rate", "cueing_options", "cueing_options_from_cli", "lateral_channel", "lateral_cue",
           "lateral_options", "lateral_washout_tf", "platform_yaw_rad", "rate_limit", "scc_discrete_system",
           "tilt_coordination", "tilt_lowpass_tf", "vestibular_channel", "vestibular_system",
           "washout_section_pole", "washout_system", "yaw_envelope_rad", "yaw_washout_discrete", "yaw_washout_tf"]

G_M_S2 = 9.81
CUEING_KINDS = ("scaling", "washout")
DEFAULT_TILT_RATE_LIMIT_DEG_S = 3.0


# ----------------------------------------------------------------------------- options
_DEFAULTS = {"kind": "scaling", "washout_break_hz": 0.0, "washout_order": 2, "lateral_gain": 1.0,
             "lateral_break_hz": 0.0, "lateral_order": 2, "tilt": True, "tilt_break_hz": 0.2,
             "tilt_rate_limit_deg_s": DEFAULT_TILT_RATE_LIMIT_DEG_S}
_HELP = {
    "kind": "'scaling' (linear scaling by alpha) or 'washout' (default 'washout' when washout_break_hz is given)",
    "washout_break_hz": "yaw washout break frequency f_b (Hz), >= 0; only with kind='washout'",
    "washout_order": "yaw washout order n, 1–3",
    "lateral_gain": "lateral specific-force gain G_a, >= 0",
    "lateral_break_hz": "lateral washout break frequency f_a (Hz), >= 0 (0: no washout, no tilt)",
    "lateral_order": "lateral washout order n_a, 1–3",
    "tilt": "tilt coordination on (with a lateral washout)",
    "tilt_break_hz": "tilt low-pass break frequency f_t (Hz), > 0 when tilt is on",
    "tilt_rate_limit_deg_s": "tilt rate limit θ̇_max (deg/s), > 0 when tilt is on",
}


@dataclass(frozen=True, eq=False)
class CueingOptions(SubOptions):
    """Options of the motion-cueing block (``SteeringConfig.cueing``); never a gain (module docstring).

    Validated on construction, hashable, JSON round-trip (``to_dict``/``from_dict``); the keys given and
    the dict compatibility as ``vvsteer.model.suboptions.SubOptions``.

    Parameters
    ----------
    kind : str
        "scaling" or "washout".
    washout_break_hz : float
        f_b (Hz), >= 0; must be 0 under "scaling".
    washout_order : int
        n ∈ {1, 2, 3}.
    lateral_gain, lateral_break_hz : float
        G_a >= 0 and f_a >= 0 (Hz) of the lateral channel.
    lateral_order : int
        n_a ∈ {1, 2, 3}.
    tilt : bool
        Tilt coordination.
    tilt_break_hz, tilt_rate_limit_deg_s : float
        f_t (Hz) and θ̇_max (deg/s), both > 0 when ``tilt``.
    given : tuple or None
        Names set explicitly (None: those that differ from the defaults).
    """

    kind: str = "scaling"
    washout_break_hz: float = 0.0
    washout_order: int = 2
    lateral_gain: float = 1.0
    lateral_break_hz: float = 0.0
    lateral_order: int = 2
    tilt: bool = True
    tilt_break_hz: float = 0.2
    tilt_rate_limit_deg_s: float = DEFAULT_TILT_RATE_LIMIT_DEG_S
    given: tuple | None = field(default=None, repr=False)

    _DEFAULTS = _DEFAULTS
    _HELP = _HELP
    _LABEL = "cueing"

    def __post_init__(self):
        self._set_given()
        self.resolved()  # validates

    def resolved(self) -> dict:
        """Every option with its effective value (floats and ints), validated (ValueError naming it)."""
        if self.kind not in CUEING_KINDS:
            raise ValueError(f"cueing kind={self.kind!r}; expected one of {CUEING_KINDS}")
        f_b = _nonneg(self.washout_break_hz, "washout_break_hz")
        order = _check_order(self.washout_order)
        if self.kind == "scaling" and f_b != 0.0:
            raise ValueError("washout_break_hz is only used with kind='washout' (got kind='scaling')")
        out = {"kind": self.kind, "washout_break_hz": f_b, "washout_order": order}
        out.update(self.lateral())
        return out

    def lateral(self) -> dict:
        """Lateral-channel options: lateral_gain G_a ≥ 0, lateral_break_hz f_a ≥ 0, lateral_order 1–3,
        tilt (bool), tilt_break_hz f_t > 0, tilt_rate_limit_deg_s θ̇_max > 0 (validated)."""
        g = _nonneg(self.lateral_gain, "lateral_gain")
        f_a = _nonneg(self.lateral_break_hz, "lateral_break_hz")
        n_a = _check_order(self.lateral_order, "lateral_order")
        if not isinstance(self.tilt, bool):
            raise ValueError(f"tilt must be True or False, got {self.tilt!r}")
        f_t = _nonneg(self.tilt_break_hz, "tilt_break_hz")
        rate = _nonneg(self.tilt_rate_limit_deg_s, "tilt_rate_limit_deg_s")
        if self.tilt and (f_t <= 0 or rate <= 0):
            raise ValueError("tilt_break_hz and tilt_rate_limit_deg_s must be > 0 when tilt is on")
        return {"lateral_gain": g, "lateral_break_hz": f_a, "lateral_order": n_a, "tilt": self.tilt,
                "tilt_break_hz": f_t, "tilt_rate_limit_deg_s": rate}

    @property
    def yaw_filter(self) -> bool:
        """Whether the yaw channel is filtered (a washout with f_b > 0); otherwise it is α·r exactly."""
        return self.kind == "washout" and self.washout_break_hz > 0

    @property
    def active(self) -> bool:
        """Whether the options differ in effect from no cueing (linear scaling, default lateral channel)."""
        return self.resolved() != CueingOptions().resolved()

    # ------------------------------------------------------------------ serialisation
    @classmethod
    def from_dict(cls, data: dict) -> "CueingOptions":
        """Options from a dict of given keys (unknown key: ValueError naming it and the known ones)."""
        if not isinstance(data, dict):
            raise ValueError(f"cueing must be a dict of options, got {type(data).__name__}")
        unknown = set(data) - set(_DEFAULTS)
        if "washout_gain" in unknown or "gain" in unknown or "alpha" in unknown:
            raise ValueError("cueing must not hold a gain: the washout gain is config.alpha "
                             "(use config.replace(**cueing_options_from_cli(...)))")
        if unknown:
            raise ValueError(f"unknown cueing option(s) {sorted(unknown)}; expected {sorted(_DEFAULTS)}")
        kw = dict(data)
        if "kind" not in kw and "washout_break_hz" in kw:
            kw["kind"] = "washout"
        return cls(**kw, given=tuple(data))


def cueing_options(cueing) -> dict:
    """Validated options of ``config.cueing`` with defaults filled in.

    Parameters
    ----------
    cueing : CueingOptions or dict

    Returns
    -------
    dict
        kind ∈ {"scaling", "washout"}, washout_break_hz f_b ≥ 0 (Hz), washout_order n ∈ {1, 2, 3}, and the
        lateral-channel options of ``lateral_options``.
    """
    return CueingOptions.coerce(cueing).resolved()


def lateral_options(cueing) -> dict:
    """Lateral-channel options of ``cueing`` (``CueingOptions`` or dict): lateral_gain G_a ≥ 0,
    lateral_break_hz f_a ≥ 0, lateral_order 1–3, tilt (bool), tilt_break_hz f_t > 0,
    tilt_rate_limit_deg_s θ̇_max > 0."""
    return CueingOptions.coerce(cueing).lateral()


def _check_order(order, name="washout_order"):
    if isinstance(order, bool) or order not in (1, 2, 3):
        raise ValueError(f"{name} must be 1, 2 or 3, got {order!r}")
    return int(order)


def _nonneg(value, name):
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or value < 0:
        raise ValueError(f"{name} must be a finite number >= 0, got {value!r}")
    return float(value)


def cueing_options_from_cli(kind: str, gain: float | None = None, break_hz: float | None = None,
                            order: int | None = None) -> dict:
    """SteeringConfig changes for ``--cueing KIND --washout-gain G --washout-break-hz F --washout-order N``.

    Returns ``{"alpha": G, "cueing": {...}}`` (``alpha`` only when G is given) for
    ``config.replace(**changes)``: the gain goes to ``alpha`` (the one gain convention, see the
    module docstring). ``kind="scaling"`` with a gain is plain linear scaling.
    """
    if kind not in CUEING_KINDS:
        raise ValueError(f"--cueing {kind!r}: expected one of {CUEING_KINDS}")
    cue = {"kind": kind}
    if kind == "washout":
        if break_hz is None:
            raise ValueError("--cueing washout needs --washout-break-hz")
        cue["washout_break_hz"] = break_hz
        cue["washout_order"] = 2 if order is None else order
    elif break_hz is not None or order is not None:
        raise ValueError("--washout-break-hz/--washout-order need --cueing washout")
    cueing_options(cue)  # validate
    changes = {"cueing": cue}
    if gain is not None:
        changes["alpha"] = _nonneg(gain, "washout gain (--washout-gain)")
    return changes


# ----------------------------------------------------------------------------- yaw channel
def yaw_washout_tf(break_hz: float, order: int = 2) -> ct.TransferFunction:
    """Classical yaw-rate washout W(s) = (s/(s + ω_b))^n, ω_b = 2π f_b (unit high-frequency gain).

    Parameters
    ----------
    break_hz : float
        Break frequency f_b (Hz), >= 0.
    order : int
        n ∈ {1, 2, 3}.

    Returns
    -------
    control.TransferFunction
        Named "yaw_washout", input "r" (vehicle yaw rate, rad/s), output "omega_body" (rad/s).
    """
    _nonneg(break_hz, "washout_break_hz")
    order = _check_order(order)
    out = ct.tf([1.0], [1.0])
    for _ in range(int(order)):
        out = out * _washout_section(break_hz)
    return ct.tf(out.num, out.den, name="yaw_washout", inputs="r", outputs="omega_body")


def _washout_section(break_hz: float) -> ct.TransferFunction:
    """One first-order section s/(s + ω_b)."""
    return ct.tf([1.0, 0.0], [1.0, 2.0 * math.pi * break_hz])


def washout_section_pole(break_hz: float, dt_s: float) -> float:
    """Discrete pole a = exp(−ω_b Δt) of one ZOH-discretised section s/(s + ω_b) → (z − 1)/(z − a)."""
    return math.exp(-2.0 * math.pi * break_hz * dt_s)


def yaw_washout_discrete(break_hz: float, order: int, dt_s: float) -> ct.StateSpace:
    """Series of ``order`` sections s/(s + ω_b), each discretised by ``ct.c2d`` (ZOH, sample time Δt).

    Each section becomes (z − 1)/(z − a), a = exp(−ω_b Δt) (``washout_section_pole``); the identity
    at f_b = 0.

    Parameters
    ----------
    break_hz : float
        f_b (Hz), >= 0.
    order : int
        n ∈ {1, 2, 3}.
    dt_s : float
        Δt (s), > 0.

    Returns
    -------
    control.StateSpace
        Discrete, named "yaw_washout_discrete", input "r", output "omega_body".
    """
    _nonneg(break_hz, "washout_break_hz")
    order = _check_order(order)
    if not dt_s > 0:
        raise ValueError(f"dt_s must be > 0, got {dt_s!r}")
    if break_hz == 0.0:
        return _named(ct.ss([], [], [], [[1.0]], dt_s), "yaw_washout_discrete")
    sec = ct.c2d(ct.ss(_washout_section(break_hz)), dt_s, method="zoh")
    # state scaled to the section's low-pass part x = u − y (x⁺ = a x + (1 − a) u), the state of
    # ``linear.ContinuousLoop.step``
    sec = ct.similarity_transform(sec, [[-float(np.squeeze(sec.C))]])
    out = sec
    for _ in range(int(order) - 1):
        out = ct.series(out, sec)
    return _named(out, "yaw_washout_discrete")


def _named(sys: ct.StateSpace, name: str, inputs="r", outputs="omega_body") -> ct.StateSpace:
    """``sys`` with a name and the yaw channel's signal names (r → ω_body)."""
    return ct.ss(sys.A, sys.B, sys.C, sys.D, sys.dt, name=name, inputs=inputs, outputs=outputs)


def washout_system(sys, dt_s: float) -> ct.StateSpace:
    """A user-supplied yaw-washout filter W as the engine's discrete system (r → ω_body, sample time Δt).

    A continuous filter is discretised with ``ct.c2d`` (zero-order hold); a discrete one must have
    sample time Δt. The gain convention of the module docstring holds: the motion gain stays
    ``config.alpha``, so W should have unit high-frequency gain (it is not checked).

    Parameters
    ----------
    sys : control.StateSpace or control.TransferFunction
        SISO filter from the vehicle yaw rate r (rad/s) to ω_body (rad/s), proper.
    dt_s : float
        Δt (s).

    Returns
    -------
    control.StateSpace
        Discrete, named "user_washout", input "r", output "omega_body".
    """
    if not isinstance(sys, (ct.StateSpace, ct.TransferFunction)):
        raise TypeError(f"the washout must be a python-control StateSpace or TransferFunction, "
                        f"got {type(sys).__name__}")
    if sys.ninputs != 1 or sys.noutputs != 1:
        raise ValueError(f"the washout must be SISO (r → ω_body), got {sys.ninputs} inputs, {sys.noutputs} outputs")
    if isinstance(sys, ct.TransferFunction):
        num, den = (np.trim_zeros(np.atleast_1d(np.squeeze(np.asarray(x[0][0], float))), "f")
                    for x in (sys.num, sys.den))
        if num.size > den.size:
            raise ValueError("the washout must be proper (numerator degree <= denominator degree)")
    ss = ct.ss(sys)
    if ss.isctime(strict=True):
        ss = ct.c2d(ss, dt_s, method="zoh")
    elif ss.dt is True or abs(float(ss.dt) - dt_s) > 1e-12 * max(1.0, dt_s):
        raise ValueError(f"the discrete washout has sample time {ss.dt!r}, not the config's dt_s={dt_s}")
    return _named(ss, "user_washout")


def scc_discrete_system(config):
    """Discrete semicircular-canal dynamics S(z) of ``config`` (``sensors.canal_dynamics``), or None."""
    kind = canal_dynamics(config)
    if kind is None:
        return None
    A, B, C, D = (np.atleast_2d(np.asarray(m, float)) for m in scc_discrete(config.dt_s, kind))
    return ct.ss(A, B.reshape(-1, 1), C.reshape(1, -1), D.reshape(1, 1), config.dt_s)


def vestibular_system(config, washout=None) -> ct.StateSpace:
    """The unit-gain discrete filter F(z) from true yaw rate r to ω_body (washout, then canals).

    Parameters
    ----------
    config : SteeringConfig
        ``config.cueing`` (yaw washout), ``config.kalman`` (canals) and Δt.
    washout : control.StateSpace or control.TransferFunction, optional
        A user-supplied yaw washout W (``washout_system``) instead of ``config.cueing``'s; the config
        must then not have a yaw washout of its own.

    Returns
    -------
    control.StateSpace
        Discrete (sample time Δt), input "r", output "omega_body".
    """
    opts = cueing_options(config.cueing)
    if washout is not None:
        if opts["kind"] == "washout" and opts["washout_break_hz"] > 0:
            raise ValueError("a user-supplied washout and config.cueing's yaw washout were both given; "
                             "use one (config.cueing={'kind': 'scaling'} with the user's filter)")
        sys = washout_system(washout, config.dt_s)
    elif opts["kind"] == "washout":
        sys = yaw_washout_discrete(opts["washout_break_hz"], opts["washout_order"], config.dt_s)
    else:
        sys = ct.ss([], [], [], [[1.0]], config.dt_s)
    scc = scc_discrete_system(config)
    if scc is not None:
        sys = ct.series(sys, scc)
    return _named(sys, "vestibular_channel")


def vestibular_channel(config, washout=None):
    """Engine hook: discrete (A, B, C, D) of F(z), shapes (nv,nv), (nv,), (nv,), (1,).

    The engine applies it to r each step (y = C x + D r, then x⁺ = A x + B r) and forms
    ω_ves = α·y + ν_ves: the gain is ``config.alpha`` (module docstring). ``washout``: a
    user-supplied yaw washout (``vestibular_system``).
    """
    sys = vestibular_system(config, washout)
    A = np.ascontiguousarray(np.asarray(sys.A, float).reshape(sys.nstates, sys.nstates))
    B = np.ascontiguousarray(np.asarray(sys.B, float).reshape(sys.nstates))
    C = np.ascontiguousarray(np.asarray(sys.C, float).reshape(sys.nstates))
    D = np.asarray(sys.D, float).reshape(1).copy()
    return A, B, C, D


def apply_discrete(sys: ct.StateSpace, u, axis: int = -1) -> np.ndarray:
    """Output of a discrete SISO system from rest for the input samples u (along ``axis``).

    Same convention as the engine (y_i = C x_i + D u_i, x_{i+1} = A x_i + B u_i); evaluated through
    the system's transfer function with ``scipy.signal.lfilter`` so a batch of runs is one call.
    """
    u = np.asarray(u, float)
    if sys.nstates == 0:
        return float(np.squeeze(sys.D)) * u
    num, den = ct.tfdata(ct.ss2tf(sys))
    num, den = np.asarray(num[0][0], float), np.asarray(den[0][0], float)
    num = np.concatenate([np.zeros(den.size - num.size), num])  # align powers of z⁻¹
    return lfilter(num / den[0], den / den[0], u, axis=axis)


def cued_yaw_rate(r_rad_s, config, alpha=None) -> np.ndarray:
    """Platform yaw rate α·W(z) r (rad/s) that the cueing commands for the vehicle yaw rate r
    (time along the last axis; ``alpha`` overrides ``config.alpha``, e.g. per run)."""
    alpha = config.alpha if alpha is None else alpha
    opts = cueing_options(config.cueing) if config.cueing else {"kind": "scaling"}
    if opts["kind"] == "washout":
        w = yaw_washout_discrete(opts["washout_break_hz"], opts["washout_order"], config.dt_s)
        return alpha * apply_discrete(w, r_rad_s)
    return alpha * np.asarray(r_rad_s, float)


def platform_yaw_rad(r_rad_s, config, alpha=None) -> np.ndarray:
    """Platform yaw angle ψ_p (rad): ψ_p,i = ψ_p,i−1 + Δt·(cued yaw rate)_{i−1}, ψ_p,0 = 0."""
    rate = cued_yaw_rate(r_rad_s, config, alpha)
    out = np.zeros_like(rate)
    out[..., 1:] = np.cumsum(rate[..., :-1], axis=-1) * config.dt_s
    return out


def yaw_envelope_rad(psi_platform_rad) -> float:
    """Yaw envelope a run needs, (max ψ_p − min ψ_p)/2: the half-range about the best centre."""
    psi = np.asarray(psi_platform_rad, float)
    return float((np.max(psi) - np.min(psi)) / 2.0) if psi.size else 0.0


# ----------------------------------------------------------------------------- lateral channel
def lateral_washout_tf(gain: float, break_hz: float, order: int = 2) -> ct.TransferFunction:
    """Translational washout of lateral specific force: G_a (s/(s + ω_a))^n.

    Named "lateral_washout", input "a_y_m_s2" (vehicle specific force), output "a_platform_m_s2".
    """
    tf = _nonneg(gain, "lateral_gain") * yaw_washout_tf(break_hz, order)
    return ct.tf(tf.num, tf.den, name="lateral_washout", inputs="a_y_m_s2", outputs="a_platform_m_s2")


def tilt_lowpass_tf(break_hz: float) -> ct.TransferFunction:
    """Tilt-coordination low-pass L(s) = ω_t²/(s + ω_t)² (critically damped, unit DC gain); named
    "tilt_lowpass", a_y → the low-passed a_y that tilt renders."""
    if not break_hz > 0:
        raise ValueError(f"tilt_break_hz must be > 0, got {break_hz!r}")
    w = 2.0 * math.pi * break_hz
    return ct.tf([w * w], [1.0, 2.0 * w, w * w], name="tilt_lowpass", inputs="a_y_m_s2", outputs="a_tilt_m_s2")


def rate_limit(x, dt_s: float, max_rate: float) -> np.ndarray:
    """y_i = y_{i−1} + clip(x_i − y_{i−1}, ±max_rate·Δt), y_0 = clip(x_0, ±max_rate·Δt): |ẏ| ≤ max_rate."""
    if not max_rate > 0:
        raise ValueError(f"max_rate must be > 0, got {max_rate!r}")
    x = np.asarray(x, float)
    y = np.empty_like(x)
    step = max_rate * dt_s
    prev = 0.0
    for i, xi in enumerate(x):
        prev = prev + min(step, max(-step, xi - prev))
        y[i] = prev
    return y


def tilt_coordination(a_y_m_s2, dt_s: float, break_hz: float = 0.2,
                      rate_limit_deg_s: float = DEFAULT_TILT_RATE_LIMIT_DEG_S, gain: float = 1.0,
                      g_m_s2: float = G_M_S2) -> np.ndarray:
    """Cab tilt θ (rad): asin(clip(G_a·L(s)a_y/g, ±1)) rate-limited to θ̇_max; θ contributes g sin θ to f_y."""
    if not rate_limit_deg_s > 0:
        raise ValueError(f"tilt_rate_limit_deg_s must be > 0, got {rate_limit_deg_s!r}")
    lp = ct.c2d(ct.ss(tilt_lowpass_tf(break_hz)), dt_s, method="zoh")
    a_lp = _nonneg(gain, "lateral_gain") * apply_discrete(lp, a_y_m_s2)
    theta_cmd = np.arcsin(np.clip(a_lp / g_m_s2, -1.0, 1.0))
    return rate_limit(theta_cmd, dt_s, math.radians(rate_limit_deg_s))


def lateral_cue(a_y_m_s2, dt_s: float, cueing: dict | None = None, g_m_s2: float = G_M_S2,
                otolith_kind: str = "sensory_dynamics") -> dict:
    """The lateral cueing chain for a vehicle specific-force trace a_y (m/s², sampled at Δt).

    Returns arrays ``a_platform_m_s2`` (high-pass part), ``tilt_rad`` (θ), ``f_y_m_s2`` (felt lateral
    specific force a_platform + g sin θ) and ``otolith`` / ``otolith_vehicle`` (otolith responses to
    f_y and to the vehicle's own a_y: their difference is the cueing error the driver could sense).
    """
    o = lateral_options(cueing or {})
    a = np.asarray(a_y_m_s2, float)
    wash = ct.c2d(ct.ss(lateral_washout_tf(1.0, o["lateral_break_hz"], o["lateral_order"])), dt_s, "zoh") \
        if o["lateral_break_hz"] > 0 else ct.ss([], [], [], [[1.0]], dt_s)
    a_p = o["lateral_gain"] * apply_discrete(wash, a)
    if o["tilt"] and o["lateral_break_hz"] > 0:
        theta = tilt_coordination(a, dt_s, o["tilt_break_hz"], o["tilt_rate_limit_deg_s"], o["lateral_gain"], g_m_s2)
    else:
        theta = np.zeros_like(a)
    f_y = a_p + g_m_s2 * np.sin(theta)
    oto = ct.c2d(otolith_ss(otolith_kind), dt_s, method="zoh")
    return {"a_platform_m_s2": a_p, "tilt_rad": theta, "f_y_m_s2": f_y,
            "otolith": apply_discrete(oto, f_y), "otolith_vehicle": apply_discrete(oto, a)}


def _ss_arrays(sys: ct.StateSpace):
    """(A, B, C, D) of a discrete SISO python-control system as the kernel takes them (also ``motion``)."""
    n = sys.nstates
    return (np.ascontiguousarray(np.asarray(sys.A, float).reshape(n, n)),
            np.ascontiguousarray(np.asarray(sys.B, float).reshape(n)),
            np.ascontiguousarray(np.asarray(sys.C, float).reshape(n)),
            np.asarray(sys.D, float).reshape(1).copy())


_IDENTITY = (np.zeros((0, 0)), np.zeros(0), np.zeros(0), np.ones(1))  # no filter: y = u


def lateral_channel(config, speed_m_s: float):
    """Engine inputs of the lateral (otolith) channel, used when ``sensors.otolith_model(config)`` is set.

    Returns ``(systems, lat_prm)``: ``systems`` the discrete (A, B, C, D) of the translational washout
    W_a, the tilt low-pass L (both unit gain; G_a is applied by the engine) and the otolith organ
    (Nash, Cole & Bigler 2016), concatenated as one 12-tuple; ``lat_prm`` = [on, G_a, tilt on,
    θ̇_max Δt, g, σ_oto]. The chain is the same as :func:`lateral_cue`: tilt coordination is used
    only together with a translational washout (lateral_break_hz > 0). Without the otolith channel
    the arrays are empty and ``on`` = 0.
    """
    dt = config.dt_s
    lat_prm = np.zeros(6)
    kind = otolith_model(config) if config.perception == "kalman" else None
    if kind is None:
        return _IDENTITY * 3, lat_prm
    o = lateral_options(config.cueing)
    if o["lateral_break_hz"] > 0:
        hp = _ss_arrays(ct.c2d(ct.ss(lateral_washout_tf(1.0, o["lateral_break_hz"], o["lateral_order"])), dt, "zoh"))
    else:
        hp = _IDENTITY
    tilt = o["tilt"] and o["lateral_break_hz"] > 0
    lp = _ss_arrays(ct.c2d(ct.ss(tilt_lowpass_tf(o["tilt_break_hz"])), dt, "zoh")) if tilt else _IDENTITY
    oto = otolith_discrete(dt, kind)
    lat_prm[:] = [1.0, o["lateral_gain"], float(tilt), math.radians(o["tilt_rate_limit_deg_s"]) * dt, G_M_S2,
                  otolith_noise_std(config, config.kalman, speed_m_s)]
    return hp + lp + tuple(np.ascontiguousarray(a, float) for a in oto), lat_prm
