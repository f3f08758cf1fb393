"""
Tune a yaw washout
==================

A motion platform cannot yaw without limit, so the cueing algorithm passes the vehicle's yaw rate
through a high-pass *washout* W(s) = (s/(s + ω_b))², ω_b = 2π f_b, before the platform renders it
(docs/motion_cueing.md). A high break frequency f_b keeps the platform close to its centre, but
removes the low-frequency yaw the driver's vestibular system would sense; a low one also changes the
phase of the cue, which the driver's path tracking feels too.

Here the break frequency is swept at full gain (α = 1): the driver's path-tracking cost J_path
against the yaw excursion the platform needs for the run (half the range of the platform's yaw
angle). To drive the model with the motion a real platform made instead, record it and pass it
as ``simulate(config, ..., motion=read_motion("platform.csv"))`` (``vvsteer.model.motion``).
"""
import os

import matplotlib.pyplot as plt
import numpy as np

from vvsteer import SteeringConfig, simulate
from vvsteer.model.cueing import platform_yaw_rad, yaw_envelope_rad

# %%
# Ten break frequencies, 20 runs each with the same seeds (common random numbers).
breaks_hz = [0.0, 0.02, 0.05, 0.1, 0.15, 0.2, 0.3, 0.4, 0.6, 0.8]
J_path, envelope_deg = [], []
for f_b in breaks_hz:
    cueing = {"kind": "washout", "washout_break_hz": f_b, "washout_order": 2} if f_b > 0 else None
    config = SteeringConfig(driver="intermittent", alpha=1.0, cueing=cueing)
    result = simulate(config, n_runs=20, seed=5, record=1)
    J_path.append(result.J_path.mean())
    psi_p = platform_yaw_rad(result.timeseries[0]["yaw_rate_rad_s"], config)
    envelope_deg.append(np.degrees(yaw_envelope_rad(psi_p)))
    print(f"f_b = {f_b:.2f} Hz: J_path = {J_path[-1]:.3f} m^2, platform yaw envelope = ±{envelope_deg[-1]:.1f} deg")

# %%
# The trade-off: each point is one break frequency.
fig, ax = plt.subplots(figsize=(6, 4.2))
ax.plot(envelope_deg, J_path, "o-")
for f_b, x, y in zip(breaks_hz, envelope_deg, J_path):
    ax.annotate(f"{f_b:g} Hz", (x, y), textcoords="offset points", xytext=(4, 4), fontsize=8)
ax.set_xlabel("platform yaw envelope (± deg)")
ax.set_ylabel("mean J_path (m²)")
ax.set_title("yaw washout: platform excursion against path tracking")
fig.tight_layout()
fig.savefig(os.path.join(os.environ.get("VVSTEER_EXAMPLES_OUT", "."), "plot_tune_washout.png"), dpi=90)
