"""
Run a sweep on a Dask cluster
=============================

:func:`vvsteer.model.sweep.grid_sweep` splits a grid into tasks and runs them with joblib
(``vvsteer.model.sweep.run_tasks``). Any joblib backend can execute them; with Dask's joblib
backend the tasks go to the workers of a Dask cluster — here a ``LocalCluster`` on this machine;
on a compute cluster the same code runs with, e.g., a ``dask_jobqueue.SLURMCluster`` (install
``vvsteer[dask]``).

Every task draws its noise from its own seed, derived from the sweep's seed, so the numbers are
the same whichever backend, number of workers or order of completion.
"""
import os

import joblib
import numpy as np
from dask.distributed import Client, LocalCluster

from vvsteer import SteeringConfig
from vvsteer.model.sweep import grid_sweep

config = SteeringConfig(driver="intermittent")
grid = {"alpha": np.linspace(0.2, 1.2, 6), "K_s": np.linspace(0.8, 2.4, 5)}

# %%
# A cluster of two single-threaded workers. ``processes=False`` keeps them in this process (quick to
# start; a script run as ``python`` can drop it to get worker processes), and the dashboard is off.
with (LocalCluster(n_workers=2, threads_per_worker=1, processes=False, dashboard_address=None) as cluster,
      Client(cluster), joblib.parallel_backend("dask")):
    sweep = grid_sweep(config, grid, n_runs=10, seed=7, n_chunks=6, progress=False)
print(f"{sweep.mean().size} grid points; lowest mean J_tot at {sweep.argmin()}")

# %%
# The same sweep in this process gives the same numbers.
local = grid_sweep(config, grid, n_runs=10, seed=7, n_chunks=6, progress=False)
assert np.array_equal(local.mean(), sweep.mean())

# %%
# Mean J_tot over the grid (the cross marks its minimum).
fig = sweep.plot("J_tot")
fig.tight_layout()
fig.savefig(os.path.join(os.environ.get("VVSTEER_EXAMPLES_OUT", "."), "plot_dask_sweep.png"), dpi=90)
