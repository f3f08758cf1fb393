"""
Sweep the motion scaling α: the optimum is below 1
===================================================

Without adaptation, the model's path-tracking cost J_path (mean squared lateral error, m²) has a
local minimum at a motion scaling α between 0.6 and 0.8 (paper §3): the sub-unity optimum of
motion scaling reported in the empirical literature. At α < 1 the vestibular cue ω̂_ves = α ω
under-reports the yaw rate, which biases the integrated estimate (Eq. 2) towards zero.

:func:`vvsteer.model.sweep.grid_sweep` runs ``n_runs`` seeded runs at every point of a grid, with
the same noise at every point (common random numbers), so the curve is smooth even with few runs.
"""
import os

import matplotlib.pyplot as plt
import numpy as np

from vvsteer import SteeringConfig
from vvsteer.model.sweep import grid_sweep

# %%
# α from 0 (no platform motion) to 1.5 (more yaw than the car), 40 runs per point.
alphas = np.linspace(0.0, 1.5, 16)
sweep = grid_sweep(SteeringConfig(driver="intermittent"), {"alpha": alphas}, n_runs=40, seed=2,
                   progress=False)
J = sweep.mean("J_path")
best = sweep.argmin("J_path")
print(f"lowest mean J_path = {J.min():.3f} m^2 at alpha = {best['alpha']:.2f}")

# %%
# The mean path-tracking cost against α, and its minimum.
fig, ax = plt.subplots(figsize=(6, 4))
ax.plot(alphas, J, "o-")
ax.axvline(best["alpha"], color="C1", ls="--", label=f"optimum α = {best['alpha']:.2f}")
ax.axvline(1.0, color="k", lw=0.8, label="α = 1 (full motion)")
ax.set_xlabel("motion scaling α")
ax.set_ylabel("mean J_path (m²)")
ax.legend()
fig.tight_layout()
fig.savefig(os.path.join(os.environ.get("VVSTEER_EXAMPLES_OUT", "."), "plot_alpha_sweep.png"), dpi=90)
