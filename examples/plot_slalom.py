"""
Simulate and plot one slalom
============================

The intermittent driver model of the paper (§2.1) steers a car through a 10-cone slalom at
19.4 m/s. One call of :func:`vvsteer.simulate` runs it; ``record=1`` keeps the time series of
the run, and the result carries the costs J_path (mean squared lateral error, m²), J_steer and
J_tot = J_path + k_steer·J_steer (paper Eqs. 5–6).
"""
import os

import matplotlib.pyplot as plt

from vvsteer import SteeringConfig, simulate

# %%
# One run at full motion (α = 1: the platform yaws as the car does). The seed fixes the
# sensory and motor noise of the run, so the same call gives the same numbers.
config = SteeringConfig(driver="intermittent", alpha=1.0)
result = simulate(config, n_runs=1, seed=1, record=1)
print(f"J_path = {result.J_path[0]:.3f} m^2, J_steer = {result.J_steer[0]:.4f}, "
      f"{result.n_adjustments[0]} steering adjustments")

# %%
# The time series has one column per signal (``vvsteer.model.engine.SIGNALS``): the car's path
# against the desired one, and the steering wheel angle, built from discrete adjustments.
ts = result.timeseries[0]
fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(7, 5), sharex=True)
ax1.plot(ts["x_m"], ts["y_target_m"], "k--", lw=1, label="desired path y*")
ax1.plot(ts["x_m"], ts["y_m"], label="car y")
ax1.set_ylabel("lateral position (m)")
ax1.legend(loc="upper right")
ax2.plot(ts["x_m"], ts["steering_wheel_angle_rad"])
ax2.set_xlabel("distance along the track x (m)")
ax2.set_ylabel("steering angle δ (rad)")
fig.tight_layout()
fig.savefig(os.path.join(os.environ.get("VVSTEER_EXAMPLES_OUT", "."), "plot_slalom.png"), dpi=90)
