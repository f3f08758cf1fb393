"""
Bode plot of the driver–vehicle loop with python-control
========================================================

The continuous driver closes a loop around the vehicle (paper §2.2; docs/frequency_response.md).
Broken at the steering angle δ, its open-loop response L(s) contains a pure delay τ, which
python-control cannot represent as a state-space element. vvsteer hands the loop over in two
forms, both named python-control objects:

* :func:`vvsteer.model.linear.loop_system`: a ``StateSpace`` with a Padé approximant of the delay
  (``ct.margin``, ``ct.feedback``, ``ct.step_response`` apply);
* :func:`vvsteer.model.linear.loop_frd`: a ``FrequencyResponseData`` with the exact delay e^{−jωτ}.

Around the crossover frequency the two agree; far above it the phase of a low-order Padé
approximant (order 2 here, to make it visible) departs from the exact one.
"""
import os

import control as ct
import matplotlib.pyplot as plt
import numpy as np

from vvsteer import SteeringConfig
from vvsteer.model.linear import driver_loop, loop_frd, loop_margins, loop_system

# %%
# The loop of the continuous driver at α = 0.5, and its two python-control forms.
loop = driver_loop(SteeringConfig(driver="continuous", alpha=0.5))
omega = np.logspace(-1, 1.5, 300)
L_pade = loop_system(loop, pade_order=2)
L_exact = loop_frd(loop, omega)

# %%
# python-control's margins of the Padé system against vvsteer's margins of the exact loop.
gm, pm, wg, wc = ct.margin(L_pade)
ours = loop_margins(loop)
print(f"python-control (Padé): phase margin {pm:.1f} deg at {wc:.2f} rad/s")
print(f"vvsteer (exact delay): phase margin {ours['phase_margin_deg']:.1f} deg at "
      f"{ours['crossover_rad_s']:.2f} rad/s")

# %%
# Both on one Bode plot, drawn by python-control.
plt.figure(figsize=(7, 5.5))
ct.bode_plot([L_pade, L_exact], omega, dB=True, label=["Padé (order 2)", "exact delay"])
fig = plt.gcf()
fig.savefig(os.path.join(os.environ.get("VVSTEER_EXAMPLES_OUT", "."), "plot_bode_control.png"), dpi=90)
