"""Batched simulation front end: ``simulate(config, n_runs, seed, **per_run) -> SimulationResult``.

Each run draws its noise from the PCG64 stream of its own ``SeedSequence`` (a sensory block, then a
motor block), so a run gives the same numbers alone or in a batch of any size or order. Parameters
that may differ per run (``PER_RUN``) are passed as scalars or arrays of length ``n_runs``. The
work is done by the engine (``vvsteer.model.engine``); the driver named by ``config.driver`` comes
from the registry ``vvsteer.model.drivers``.
"""
from __future__ import annotations

import numpy as np
from numpy.random import SeedSequence

from .config import SteeringConfig
from .engine.dispatch import (CHUNK, LOCKSTEP_MIN_RUNS, MOTOR_BLOCK, MOTOR_FIRST, noise_block_sizes,
                              noise_block_tiers, run_prepared, seed_record)
from .engine.packing import PER_RUN, Prepared, batch_params, per_run_values, prepare
from .result import SimulationResult, concat_results

__all__ = ["CHUNK", "LOCKSTEP_MIN_RUNS", "MOTOR_BLOCK", "MOTOR_FIRST", "PER_RUN", "Prepared", "SimulationResult",
           "batch_params", "concat_results", "noise_block_sizes", "noise_block_tiers", "per_run_values", "prepare",
           "run_prepared", "run_seeds", "seed_record", "simulate"]


def run_seeds(seed: int | SeedSequence, n_runs: int, offset: int = 0) -> list[SeedSequence]:
    """The SeedSequences of runs ``offset … offset+n_runs−1`` of an experiment with root ``seed``.

    Run i is ``SeedSequence(entropy, spawn_key=root_key + (i,))``, i.e. the i-th child of ``spawn()``,
    whatever the batch it is simulated in.

    Parameters
    ----------
    seed : int or SeedSequence
        Root of the experiment.
    n_runs : int
        Number of runs.
    offset : int
        Index of the first run.

    Returns
    -------
    list of SeedSequence
    """
    root = seed if isinstance(seed, SeedSequence) else SeedSequence(seed)
    return [SeedSequence(root.entropy, spawn_key=tuple(root.spawn_key) + (offset + i,))
            for i in range(n_runs)]


def simulate(config: SteeringConfig | None = None, n_runs: int | None = None, seed=0, seeds=None,
             record: bool | int = False, path=None, vehicle=None, washout=None, **per_run) -> SimulationResult:
    """Simulate ``n_runs`` independent runs of the driver–vehicle model.

    Parameters
    ----------
    config : SteeringConfig, optional
        The model (default ``SteeringConfig()``); ``config.driver`` names the driver (``drivers.DRIVER_NAMES``).
    n_runs : int, optional
        Number of runs (default 1, or ``len(seeds)``).
    seed : int or SeedSequence
        Root of the experiment: run i uses ``run_seeds(seed, n_runs)[i]``.
    seeds : sequence of SeedSequence or int, optional
        Explicit seeds, one per run (instead of ``seed``).
    record : bool or int
        Keep the time series of all runs (True) or of the first ``record`` runs.
    path : task.DesiredPath, optional
        Used instead of the config's manoeuvre (e.g. ``task.table_path``).
    vehicle, washout : control.StateSpace or control.TransferFunction, optional
        A user-supplied python-control vehicle (2-state [v_y, r] or SISO δ → r of order <= 2) and yaw
        washout W (r → ω_body) instead of the config's (``engine.packing.prepare``); recorded in the
        result's ``systems``.
    **per_run
        Any of ``PER_RUN`` as a scalar or an array of length ``n_runs``.

    Returns
    -------
    SimulationResult
        Per-run J_path (m²), J_steer, J_tot and diagnostics (Eqs. 5–6 of the paper).

    Examples
    --------
    >>> import numpy as np
    >>> from vvsteer.model import SteeringConfig, simulate
    >>> r = simulate(SteeringConfig(), n_runs=4, seed=1, alpha=np.linspace(0.4, 1.0, 4))
    >>> r.J_tot.shape, bool(r.diverged.any())
    ((4,), False)
    >>> simulate(SteeringConfig(driver="lqg"), n_runs=2, seed=1).n_runs
    2
    """
    from .drivers import get_driver

    config = config or SteeringConfig()
    if seeds is None:
        n_runs = 1 if n_runs is None else n_runs
        if not isinstance(n_runs, (int, np.integer)) or n_runs < 1:
            raise ValueError(f"n_runs must be a whole number >= 1, got {n_runs!r}")
        seeds = run_seeds(seed, int(n_runs))
    else:
        seeds = [s if isinstance(s, SeedSequence) else SeedSequence(s) for s in seeds]
        if n_runs is not None and n_runs != len(seeds):
            raise ValueError(f"n_runs={n_runs} disagrees with len(seeds)={len(seeds)}")
        n_runs = len(seeds)
    values = per_run_values(config, n_runs, per_run)
    driver = get_driver(config.driver)
    if driver.kernel_code is None:  # a driver with a simulation of its own (e.g. lqg)
        if vehicle is not None or washout is not None:
            raise ValueError(f"a user-supplied vehicle or washout needs a driver of the engine's kernels, "
                             f"not driver={config.driver!r}")
        return driver.simulation()(config, seeds, values, record, path)
    prep = prepare(config, path, vehicle=vehicle, washout=washout)
    result = run_prepared(prep, seeds, values, record)
    if prep.systems:
        result.systems = prep.systems
    return result
