"""Figures of a simulation: Fig. 3 style yaw-rate estimation and Fig. 4 style time series."""
from __future__ import annotations

import numpy as np

__all__ = ["describe", "plot_path_and_steering", "plot_simulation", "plot_yaw_rate_estimation"]


def plot_yaw_rate_estimation(ts: dict, ax, t_max_s: float | None = 10.0, title: str | None = None):
    """Paper Fig. 3: visual, vestibular and combined yaw-rate estimates against the true yaw rate."""
    t = ts["t_s"]
    sel = t <= t_max_s if t_max_s else slice(None)
    ax.plot(t[sel], np.degrees(ts["omega_vis_rad_s"][sel]), color="tab:blue", lw=0.6, alpha=0.7, label=r"$\hat\omega_{vis}$")
    ax.plot(t[sel], np.degrees(ts["omega_ves_rad_s"][sel]), color="tab:red", lw=0.6, alpha=0.7, label=r"$\hat\omega_{ves}$")
    ax.plot(t[sel], np.degrees(ts["yaw_rate_rad_s"][sel]), color="0.75", lw=3, label=r"true $\omega$")
    ax.plot(t[sel], np.degrees(ts["omega_hat_rad_s"][sel]), color="k", lw=1.0, label=r"combined $\hat\omega$")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("yaw rate (°/s)")
    if title:
        ax.set_title(title, fontsize=9)
    return ax


def plot_path_and_steering(ts: dict, ax_path, ax_steer, title: str | None = None):
    """Paper Fig. 4: lateral position against the desired path, and steering-wheel angle, over x."""
    x = ts["x_m"]
    ax_path.plot(x, ts["y_target_m"], color="0.6", lw=2.5, label="desired path $y^*$")
    ax_path.plot(x, ts["y_m"], color="k", lw=1.0, label="vehicle $y$")
    ax_path.set_ylabel("y (m)")
    ax_steer.plot(x, np.degrees(ts["steering_wheel_angle_rad"]), color="tab:purple", lw=1.0)
    ax_steer.set_ylabel(r"steering angle $\delta$ (°)")
    ax_steer.set_xlabel("x (m)")
    if title:
        ax_path.set_title(title, fontsize=9)
    return ax_path, ax_steer


def describe(result, run: int = 0) -> str:
    p = {k: v[run] for k, v in result.params.items()}
    c = result.config
    return (f"{c.driver}, α = {p['alpha']:.2f}, W_vis = {p['W_vis']:.2f}, K = {p['K_s']:.2f} s"
            + (f", k = {p['k']:.0f}" if c.driver == "intermittent" else "")
            + f"  |  J_path = {result.J_path[run]:.3f} m², J_steer = {result.J_steer[run]:.4g}"
            + ("  DIVERGED" if result.diverged[run] else ""))


def plot_simulation(result, kind: str = "both", run: int = 0, t_max_s: float | None = None, fig=None):
    """Fig. 3 (``estimation``), Fig. 4 (``timeseries``) or both panels for one recorded run."""
    import matplotlib.pyplot as plt

    if kind not in ("both", "estimation", "timeseries"):
        raise ValueError(f"kind={kind!r}; expected 'both', 'estimation' or 'timeseries'")
    if not result.timeseries or run >= len(result.timeseries):
        raise ValueError(f"run {run} has no time series: simulate with record=True (or record > {run})")
    ts = result.timeseries[run]
    n = {"both": 3, "estimation": 1, "timeseries": 2}[kind]
    fig = fig or plt.figure(figsize=(9, 2.4 * n + 0.4))
    axes = fig.subplots(n, 1, squeeze=False)[:, 0]
    title = describe(result, run)
    if kind in ("both", "estimation"):
        plot_yaw_rate_estimation(ts, axes[0], 10.0 if t_max_s is None else t_max_s, title)
        axes[0].legend(fontsize=7, ncol=4, loc="upper right")
    if kind in ("both", "timeseries"):
        a, b = axes[-2], axes[-1]
        plot_path_and_steering(ts, a, b, None if kind == "both" else title)
        a.legend(fontsize=7, loc="upper right")
    fig.tight_layout()
    return fig
