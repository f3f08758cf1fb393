"""Vestibular sensory dynamics as python-control systems (Nash, Cole & Bigler 2016, Table 3), and the
sensor options of a configuration.

The semicircular canals (SCC) sense angular velocity through a torsion pendulum (τ₁ = 5.73 s) times
an adaptation term (τ_a = 80 s); the otoliths sense specific force a_y. Two forms are given for each:
``"sensory_dynamics"`` (from the physiology) and ``"threshold_fit"`` (fitted to perception
thresholds). Nash et al.'s noise values are not used here (their units are unchecked); the paper's
σ_vis = σ_ves = 0.5 °/s is used instead, and the otolith noise defaults to u·σ_ves
(``otolith_noise_std``).

Which sensors a configuration has: ``canal_dynamics(config)`` (the canals in the vestibular yaw
channel, on the plant side and in the filter's internal model) and ``otolith_model(config)`` (the
otolith measurement of the Kalman estimator); both read ``config.kalman``.

Reference: Nash, Cole & Bigler (2016), Biol. Cybern. 110:91–116, doi:10.1007/s00422-016-0682-x.
"""
from __future__ import annotations

import control as ct
import numpy as np

from .perception import per_sample_std

__all__ = ["OTOLITH_KINDS", "SCC_KINDS", "TAU_ADAPT_S", "TAU_SCC_S", "canal_dynamics", "discretise_sensor",
           "frequency_response", "otolith_discrete", "otolith_model", "otolith_noise_std", "otolith_ss",
           "scc_discrete", "scc_ss"]

#: SCC torsion-pendulum and adaptation time constants τ₁, τ_a (s), sensory-dynamics form.
TAU_SCC_S = 5.73
TAU_ADAPT_S = 80.0
SCC_KINDS = ("sensory_dynamics", "threshold_fit")
OTOLITH_KINDS = ("sensory_dynamics", "threshold_fit")


def _check_kind(kind, kinds, name="kind"):
    if kind not in kinds:
        raise ValueError(f"{name}={kind!r} is not known; expected one of {kinds}")


def scc_ss(kind: str = "sensory_dynamics") -> ct.StateSpace:
    """SCC afferent response y_scc to angular velocity ω (rad/s → rad/s-equivalent), continuous time.

    ``sensory_dynamics``: H(s) = τ₁τ_a s² / ((1 + τ₁ s)(1 + τ_a s)), realised with named states so the
    filter's internal model can name them: ξ₁' = (ω − ξ₁)/τ₁, ξ₂' = (ω − ξ₁ − ξ₂)/τ_a,
    y_scc = ω − ξ₁ − ξ₂ (unit high-frequency gain, D = 1).
    ``threshold_fit``: H(s) = 2.2 s (1 + 0.014 s) / ((1 + 2.16 s)(1 + 0.005 s)).
    """
    _check_kind(kind, SCC_KINDS)
    if kind == "sensory_dynamics":
        t1, ta = TAU_SCC_S, TAU_ADAPT_S
        A = np.array([[-1.0 / t1, 0.0], [-1.0 / ta, -1.0 / ta]])
        B = np.array([[1.0 / t1], [1.0 / ta]])
        C = np.array([[-1.0, -1.0]])
        D = np.array([[1.0]])
        return ct.ss(A, B, C, D, name="scc", inputs=["omega_rad_s"], outputs=["y_scc"],
                     states=["xi1", "xi2"])
    num = np.polymul([2.2, 0.0], [0.014, 1.0])
    den = np.polymul([2.16, 1.0], [0.005, 1.0])
    return ct.ss(ct.tf(num, den), name="scc_threshold_fit", inputs=["omega_rad_s"], outputs=["y_scc"])


def otolith_ss(kind: str = "sensory_dynamics") -> ct.StateSpace:
    """Otolith afferent response to lateral specific force a_y (m/s²), continuous time.

    ``sensory_dynamics``: 0.4 (1 + 10 s) / ((1 + 5 s)(1 + 0.016 s)) (DC gain 0.4, mid-band 0.8);
    ``threshold_fit``: 0.0225 (1 + 22.05 s) / ((1 + 0.62 s)(1 + 0.016 s)).
    """
    _check_kind(kind, OTOLITH_KINDS)
    if kind == "sensory_dynamics":
        num, den = np.polymul([0.4], [10.0, 1.0]), np.polymul([5.0, 1.0], [0.016, 1.0])
    else:
        num, den = np.polymul([0.0225], [22.05, 1.0]), np.polymul([0.62, 1.0], [0.016, 1.0])
    return ct.ss(ct.tf(num, den), name=f"otolith_{kind}", inputs=["a_y_m_s2"], outputs=["y_oto"])


def discretise_sensor(sys: ct.StateSpace, dt_s: float, method: str = "zoh"):
    """Discrete (A, B, C, D) of a single-input single-output sensor, shapes (n,n), (n,), (n,), (1,).

    The convention is the engine's vestibular channel: y_i = C x_i + D u_i, x_{i+1} = A x_i + B u_i.
    """
    if not (isinstance(dt_s, (int, float)) and dt_s > 0):
        raise ValueError(f"dt_s must be a number > 0, got {dt_s!r}")
    d = ct.c2d(sys, dt_s, method=method)
    A = np.asarray(d.A, float)
    return (A, np.asarray(d.B, float)[:, 0].copy(), np.asarray(d.C, float)[0].copy(),
            np.asarray(d.D, float)[0].copy())


def scc_discrete(dt_s: float, kind: str = "sensory_dynamics"):
    """The SCC filter discretised by zero-order hold at Δt: (A, B, C, D) as ``discretise_sensor``.

    For ``sensory_dynamics`` the state is [ξ₁, ξ₂] and C = [−1, −1], D = [1] (ZOH keeps C and D).
    """
    return discretise_sensor(scc_ss(kind), dt_s)


def otolith_discrete(dt_s: float, kind: str = "sensory_dynamics"):
    """The otolith filter discretised by zero-order hold at Δt: (A, B, C, D)."""
    return discretise_sensor(otolith_ss(kind), dt_s)


def frequency_response(sys: ct.StateSpace, f_hz):
    """(gain, phase_deg) of a continuous sensor at frequencies ``f_hz`` (Hz)."""
    w = 2 * np.pi * np.atleast_1d(np.asarray(f_hz, float))
    h = np.array([complex(np.squeeze(sys(1j * wi))) for wi in w])
    return np.abs(h), np.degrees(np.angle(h))


def canal_dynamics(config):
    """The semicircular-canal model of ``config``'s vestibular channel, or None.

    Parameters
    ----------
    config : SteeringConfig
        Reads ``config.kalman.scc`` (True means "sensory_dynamics").

    Returns
    -------
    str or None
        "sensory_dynamics" or "threshold_fit" (``scc_discrete``'s ``kind``), None without canal dynamics.
    """
    scc = config.kalman.get("scc")
    return "sensory_dynamics" if scc is True else (scc or None)


def otolith_model(config):
    """The otolith model of the Kalman estimator's lateral measurement, or None.

    Parameters
    ----------
    config : SteeringConfig
        Reads ``config.kalman.otolith`` (True means "sensory_dynamics"); only used with
        ``perception="kalman"``.

    Returns
    -------
    str or None
        "sensory_dynamics" or "threshold_fit" (``otolith_discrete``'s ``kind``), or None.
    """
    oto = config.kalman.get("otolith")
    return "sensory_dynamics" if oto is True else (oto or None)


def otolith_noise_std(config, opts, speed_m_s: float) -> float:
    """Per-sample otolith noise σ_oto (m/s²).

    Parameters
    ----------
    config : SteeringConfig
        ``sigma_ves_rad_s``, ``dt_s`` and ``noise_mode`` (the otolith noise is drawn as the cues').
    opts : KalmanOptions or dict
        Its ``sigma_oto_m_s2``; None means u·σ_ves (the same reliability as the vestibular yaw cue in
        yaw-rate terms, since a_y ≈ u r).
    speed_m_s : float
        Forward speed u (m/s).

    Returns
    -------
    float
        σ_oto per sample (m/s²).
    """
    s = opts.get("sigma_oto_m_s2")
    if s is None:
        s = speed_m_s * config.sigma_ves_rad_s
    return per_sample_std(s, config.dt_s, config.noise_mode)
