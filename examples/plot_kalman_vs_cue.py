"""
The Kalman estimator against the paper's cue integration
========================================================

The paper's driver integrates the two yaw-rate cues statically, ω̂ = W_vis ω̂_vis + W_ves ω̂_ves
(Eq. 2), with weights from the cues' noise (Eq. 3). ``perception="kalman"`` replaces this by a
steady-state Kalman filter over a model of the vehicle driven by the driver's own steering
(efference copy), which knows the motion scaling α of the platform (docs/kalman_vs_cue.md).

At scaled-down motion the static integration is biased towards zero (the vestibular cue reports
α ω, paper §3); the Kalman filter, whose measurement model includes α and which predicts the yaw
rate from the steering, is less biased and far less noisy, and the driver tracks the path better.
"""
import os

import matplotlib.pyplot as plt
import numpy as np

from vvsteer import SteeringConfig, simulate

alpha = 0.4
runs = {}
for perception in ("cue_integration", "kalman"):
    config = SteeringConfig(driver="intermittent", perception=perception, alpha=alpha)
    runs[perception] = simulate(config, n_runs=20, seed=6, record=1)
    print(f"{perception:>15}: mean J_path = {runs[perception].J_path.mean():.3f} m^2 at alpha = {alpha}")

# %%
# The yaw-rate estimate ω̂ of the first run of each, against the true yaw rate.
fig, ax = plt.subplots(figsize=(7, 3.8))
ts = runs["cue_integration"].timeseries[0]
ax.plot(ts["t_s"], np.degrees(ts["yaw_rate_rad_s"]), "k", lw=1.5, label="true yaw rate ω (cue-integration run)")
for perception, style in (("cue_integration", "C0"), ("kalman", "C1")):
    ts = runs[perception].timeseries[0]
    ax.plot(ts["t_s"], np.degrees(ts["omega_hat_rad_s"]), style, lw=0.8, label=f"ω̂, {perception}")
ax.set_xlim(10, 30)
ax.set_xlabel("time (s)")
ax.set_ylabel("yaw rate (deg/s)")
ax.set_title(f"yaw-rate estimates at α = {alpha}")
ax.legend(loc="upper right", fontsize=8)
fig.tight_layout()
fig.savefig(os.path.join(os.environ.get("VVSTEER_EXAMPLES_OUT", "."), "plot_kalman_vs_cue.png"), dpi=90)
