"""Statistics of one recorded run used by the reproduction's claims: the path phase against the slalom
(claim C16, Fig. 4) and the yaw-rate estimate's bias and noise (claim C3, Fig. 3)."""
from __future__ import annotations

import math

import numpy as np

__all__ = ["path_phase", "yaw_estimation_stats"]


def path_phase(ts: dict, cone_spacing_m: float, speed_m_s: float) -> dict:
    """Phase of the vehicle's lateral path relative to the slalom y*(x) = A sin(πx/D).

    Least-squares fit y(x) ≈ a sin(πx/D) + b cos(πx/D) + c over x ≥ D (after the first cone);
    phase φ = atan2(b, a) rad (> 0: the vehicle's apexes come early), lead = φ D/(π v) s,
    amplitude ratio √(a² + b²)/A is returned relative to the path's amplitude by the caller.

    Parameters
    ----------
    ts : dict
        A recorded run's signals (``x_m``, ``y_m``).
    cone_spacing_m : float
        Cone spacing D (m).
    speed_m_s : float
        Speed v (m/s).

    Returns
    -------
    dict
        ``phase_rad`` φ (rad), ``lead_s`` (s) and ``amplitude_m`` √(a² + b²) (m); NaN with fewer than 10 samples.
    """
    x, y = np.asarray(ts["x_m"]), np.asarray(ts["y_m"])
    m = (x >= cone_spacing_m) & np.isfinite(x) & np.isfinite(y)
    if m.sum() < 10:
        return {"phase_rad": float("nan"), "lead_s": float("nan"), "amplitude_m": float("nan")}
    th = math.pi * x[m] / cone_spacing_m
    X = np.column_stack([np.sin(th), np.cos(th), np.ones_like(th)])
    (a, b, _c), *_ = np.linalg.lstsq(X, y[m], rcond=None)
    phi = math.atan2(b, a)
    return {"phase_rad": phi, "lead_s": phi * cone_spacing_m / (math.pi * speed_m_s),
            "amplitude_m": math.hypot(a, b)}


def yaw_estimation_stats(ts: dict, t_max_s: float = 10.0) -> dict:
    """Bias gain Σω̂ω/Σω² of the integrated estimate and noise std of ω̂_vis − ω, ω̂_ves − ω (°/s), over the
    first ``t_max_s`` of a run (finite samples only; NaN when fewer than 10).

    Parameters
    ----------
    ts : dict
        A recorded run's signals (``t_s``, ``yaw_rate_rad_s``, ``omega_hat_rad_s``, ``omega_vis_rad_s``,
        ``omega_ves_rad_s``).
    t_max_s : float
        End of the analysed span (s).

    Returns
    -------
    dict
        ``gain`` (-), ``vis_noise_deg_s``, ``ves_dev_deg_s`` and ``ves_noise_deg_s`` (°/s).
    """
    t = np.asarray(ts["t_s"])
    r, oh, vis, ves = (np.asarray(ts[k]) for k in ("yaw_rate_rad_s", "omega_hat_rad_s", "omega_vis_rad_s",
                                                    "omega_ves_rad_s"))
    m = (t <= t_max_s) & np.isfinite(r) & np.isfinite(oh) & np.isfinite(vis) & np.isfinite(ves)
    if m.sum() < 10 or np.abs(r[m]).max() > 1e3:  # fewer than 10 samples, or a run diverged beyond any yaw rate
        return dict.fromkeys(("gain", "vis_noise_deg_s", "ves_dev_deg_s", "ves_noise_deg_s"), float("nan"))
    r, oh, vis, ves = r[m], oh[m], vis[m], ves[m]
    with np.errstate(all="ignore"):
        try:  # the vestibular cue's spread about its best linear fit in ω (a diverging run can defeat the fit)
            ves_noise = float(np.degrees(np.std(ves - np.polyval(np.polyfit(r, ves, 1), r))))
        except np.linalg.LinAlgError:
            ves_noise = float("nan")
        return {"gain": float(np.sum(oh * r) / np.sum(r * r)),
                "vis_noise_deg_s": float(np.degrees(np.std(vis - r))),
                "ves_dev_deg_s": float(np.degrees(np.std(ves - r))), "ves_noise_deg_s": ves_noise}
