"""
Adapt with mechanism A: reweighting the cues
============================================

Mechanism (A) of the paper (§2.1.5) lets the driver re-estimate the reliability of each cue after
every run from how far it strayed from the (predicted) true yaw rate (Eq. 4), and set the cue weights
by optimal cue integration (Eq. 3). With scaled-down motion (α < 1) the vestibular cue α ω is biased,
its estimated reliability drops, and vision is weighted up: W_vis rises towards 1 as α falls.

:func:`vvsteer.run_mechanism` runs the adaptation runs first, then reports fresh runs with the
adapted weights.
"""
import os

import matplotlib.pyplot as plt
import numpy as np

from vvsteer import SteeringConfig, run_mechanism

config = SteeringConfig(driver="intermittent")
alphas = [0.2, 0.4, 0.6, 0.8, 1.0]

# %%
# For each α: no adaptation ("none") and mechanism A, 10 reported runs each.
rows = []
for alpha in alphas:
    none = run_mechanism(config, "none", alpha=alpha, n_runs=10, seed=3)
    adapted = run_mechanism(config, "A", alpha=alpha, n_runs=10, seed=3)
    rows.append((none.W_vis, adapted.W_vis, none.mean("J_path"), adapted.mean("J_path")))
    print(f"alpha={alpha:.1f}: W_vis {none.W_vis:.2f} -> {adapted.W_vis:.2f}, "
          f"J_path {none.mean('J_path'):.3f} -> {adapted.mean('J_path'):.3f} m^2")
W_none, W_A, J_none, J_A = np.array(rows).T

# %%
# The adapted visual weight, and what it does to path tracking.
fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(9, 3.8))
ax1.plot(alphas, W_none, "o--", label="none (pre-exposure weight)")
ax1.plot(alphas, W_A, "o-", label="mechanism A")
ax1.set_xlabel("motion scaling α")
ax1.set_ylabel("visual weight W_vis")
ax1.legend()
ax2.plot(alphas, J_none, "o--", label="none")
ax2.plot(alphas, J_A, "o-", label="mechanism A")
ax2.set_xlabel("motion scaling α")
ax2.set_ylabel("mean J_path (m²)")
ax2.legend()
fig.tight_layout()
fig.savefig(os.path.join(os.environ.get("VVSTEER_EXAMPLES_OUT", "."), "plot_mechanism_a.png"), dpi=90)
