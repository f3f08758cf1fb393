"""
Fit the driver model to a lab log
=================================

A lab log is a table of samples (time, position, heading, yaw rate, steering angle, in SI units;
docs/lab_logs.md). :func:`vvsteer.fit` estimates the continuous driver's gain K (s), preview time
T_P (s) and perceived-yaw-rate gain c = W_vis + W_ves·α from it, by the prediction error of the
steering rate (paper §2.2), with standard errors.

Here the log is simulated, so the true values are known: a run of the continuous driver with
K = 1.8 s and T_P = 1.5 s, written as a log the way a driving simulator would record it. For a
real log, pass its file name: ``fit("drive.csv", "continuous")`` or ``vvsteer fit drive.csv``.
"""
import os


from vvsteer import SteeringConfig, fit, simulate
from vvsteer.identification.logs import CANONICAL_COLUMNS, log_from_columns

# %%
# Simulate one run of the continuous driver and keep the lab-log columns of its time series.
truth = SteeringConfig(driver="continuous", K_s=1.8, T_P_s=1.5, alpha=1.0)
ts = simulate(truth, n_runs=1, seed=4, record=1).timeseries[0]
log = log_from_columns({name: ts[name] for name in CANONICAL_COLUMNS if name in ts}, source="simulated run")
print(f"{log.n_samples} samples at {log.rate_hz:g} Hz")

# %%
# Fit K, T_P and c; the other parameters are taken from ``config``.
result = fit(log, "continuous", free="K,T_P,c", config=SteeringConfig(driver="continuous"))
for name, true in (("K_s", 1.8), ("T_P_s", 1.5), ("c", 1.0)):
    print(f"{name}: {result.values[name]:.3f} ± {result.stderr[name]:.3f} (true {true})")
print(f"variance accounted for: {result.vaf:.3f}")

# %%
# Measured against predicted steering rate.
fig = result.plot()
fig.savefig(os.path.join(os.environ.get("VVSTEER_EXAMPLES_OUT", "."), "plot_fit_lab_log.png"), dpi=90)
