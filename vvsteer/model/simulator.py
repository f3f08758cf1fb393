"""Batched simulation front end: ``simulate(config, n_runs, seed, **per_run) -> SimulationResult``.

Each run draws its noise from the PCG64 stream of its own ``SeedSequence`` (a sensory block, then a
motor block), so a run gives the same numbers alone or in a batch of any size or order. Parameters
that may differ per run (``PER_RUN``) are passed as scalars or arrays of length ``n_runs``. The
work is done by the engine (``vvsteer.model.engine``); the driver named by ``config.driver`` comes
from the registry ``vvsteer.model.drivers``.
"""
from __future__ import annotations

from collections.abc import Mapping

import numpy as np
from numpy.random import SeedSequence

from .config import SteeringConfig
from .engine.dispatch import (CHUNK, LOCKSTEP_MIN_RUNS, MOTOR_BLOCK, MOTOR_FIRST, block_steps, expected_adjustments,
                              motor_block_size, noise_block_sizes, noise_block_tiers, run_prepared, seed_record)
from .engine.packing import PER_RUN, Prepared, batch_params, per_run_values, prepare
from .result import RUN_ARRAYS, SimulationResult, concat_results

__all__ = ["CHUNK", "LOCKSTEP_MIN_RUNS", "MOTOR_BLOCK", "MOTOR_FIRST", "PER_RUN", "Prepared", "SimulationResult",
           "batch_params", "concat_results", "estimate_memory_bytes", "noise_block_sizes", "noise_block_tiers", "per_run_values", "prepare",
           "run_prepared", "run_seeds", "seed_record", "simulate", "validate_record"]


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


#: Bytes a run holds whatever its driver (measured with tracemalloc, numpy 2, CPython 3.11): its
#: ``SeedSequence`` while the batch runs (~370) and its ``seed_record`` dict in the result (~260).
SEED_BYTES = 640
#: Bytes of a run's adjustment list entry (a tuple of two array views), without the numbers (16 each).
ADJ_ENTRY_BYTES = 280
#: Bytes of one run in the written results: the lists of ``summary()`` and their JSON text up to
#: ``vvsteer.io.LARGE_RUNS`` runs; above, the lists and the columns of the run table (no JSON lists).
JSON_RUN_BYTES = 1800
TABLE_RUN_BYTES = 1000


def _check_seed(seed) -> None:
    """ValueError naming ``seed`` unless it is a SeedSequence or a whole number >= 0."""
    if isinstance(seed, SeedSequence):
        return
    if isinstance(seed, (list, tuple)) and seed and all(isinstance(x, (int, np.integer)) and not isinstance(
            x, (bool, np.bool_)) and x >= 0 for x in seed):
        return  # SeedSequence entropy as a sequence of whole numbers
    if isinstance(seed, (bool, np.bool_)) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"seed must be a whole number >= 0 (or a SeedSequence), got {seed!r}")


def _steps(config: SteeringConfig) -> tuple[int, int]:
    """(nominal steps, step limit n_max) of a run of ``config`` (as ``prepare`` computes them)."""
    from .manoeuvres import path_from_config

    path = path_from_config(config)
    start = path.start_state(config.start_state)
    n_nominal = int(np.ceil((path.length_m - start[0]) / (config.speed_m_s * config.dt_s)))
    return n_nominal, int(1.5 * n_nominal) + 200


def validate_record(record, n_runs: int) -> int:
    """The number of recorded runs that ``record`` asks for, checked.

    Parameters
    ----------
    record : bool or int
        True (every run), False (none) or a whole number 0 … ``n_runs`` (the first ``record`` runs).
    n_runs : int
        Runs in the batch.

    Returns
    -------
    int
        Recorded runs, 0 … ``n_runs``.

    Raises
    ------
    ValueError
        Naming ``record`` and the allowed values.
    """
    if isinstance(record, (bool, np.bool_)):
        return n_runs if record else 0
    if isinstance(record, (int, np.integer)) and 0 <= record <= n_runs:
        return int(record)
    raise ValueError(f"record must be True, False or a whole number 0..n_runs={n_runs}, got {record!r}")


def estimate_memory_bytes(config: SteeringConfig | None, n_runs: int, record: bool | int = False,
                          output: bool = True) -> int:
    """Memory a ``simulate(config, n_runs, record=record)`` call needs, estimated before running it.

    Counts the seeds (one ``SeedSequence`` and its record per run), the per-run arrays (parameter rows,
    kernel outputs, ``RUN_ARRAYS``, per-run values), the adjustments (about one per 26 steps for the
    intermittent driver, more at a larger accumulator gain k), the chunk's noise blocks and buffers,
    the recorded time series (``slots.SIGNALS`` per step of each recorded run) and, with ``output``,
    what ``SimulationResult.save`` builds (JSON lists, or the columnar run table above
    ``vvsteer.io.LARGE_RUNS`` runs). The interpreter and imported libraries (~200 MB) are not included.
    Measured against tracemalloc it is within a factor of 2 (``tests/test_bad_input.py``).

    Parameters
    ----------
    config : SteeringConfig or None
        The model (default ``SteeringConfig()``).
    n_runs : int
        Runs in the batch.
    record : bool or int
        As for ``simulate``.
    output : bool
        Include the written results.

    Returns
    -------
    int
        Estimated peak bytes.
    """
    from .. import io as _io
    from .engine import slots as E

    config = SteeringConfig() if config is None else config
    n_runs = int(n_runs)
    n_rec = validate_record(record, n_runs)
    n_steps, n_max = _steps(config)
    if config.driver == "intermittent":
        n_adj = min(n_max, float(expected_adjustments(n_steps, config.k)))
    else:
        n_adj = 0.0
    row = 8 * (E.N_OUT + E.N_PRM + E.N_IPRM + len(PER_RUN) + len(RUN_ARRAYS) + 8)
    per_run = SEED_BYTES + ADJ_ENTRY_BYTES + 16 * n_adj + row
    if output:
        per_run += JSON_RUN_BYTES if n_runs <= getattr(_io, "LARGE_RUNS", 10_000) else TABLE_RUN_BYTES
    chunk = min(n_runs, CHUNK)
    # sensory numbers per step: two cues, ω̂* noise, accumulator noise, one for a lateral channel
    per_step = 3 + int(config.omega_star_noise) + int(config.sigma_n > 0)
    blocks = block_steps(n_steps)
    buffers = 8 * chunk * (per_step * blocks + motor_block_size(blocks) + 2 * n_max + E.N_PRM + E.N_IPRM + n_max)
    # a chunk that records any run holds the series of all its rows while it runs
    series = 8 * E.N_SIG * (n_rec * n_steps + (min(n_runs, CHUNK) * n_max if n_rec else 0))
    setup = 0
    if config.driver == "lqg":  # the preview model's (n × n) matrices, n = plant + delay + preview states
        from .lqg.driver import LQG_SIGNALS

        o = config.lqg.resolve(config)
        setup = 4 * 8 * (6 + o["n_delay"] + o["n_preview"]) ** 2
        series = 8 * len(LQG_SIGNALS) * (n_rec * n_steps + (n_max if n_rec else 0))  # one run at a time
    return int(per_run * n_runs + buffers + series + setup)


def simulate(config: SteeringConfig | None = None, n_runs: int | None = None, seed=0, seeds=None,
             record: bool | int = False, path=None, motion=None, vehicle=None, washout=None,
             **per_run) -> SimulationResult:
    """Simulate ``n_runs`` independent runs of the driver–vehicle model.

    Parameters
    ----------
    config : SteeringConfig or mapping, optional
        The model (default ``SteeringConfig()``); ``config.driver`` names the driver (``drivers.DRIVER_NAMES``).
        A mapping is read with ``SteeringConfig.from_dict``.
    n_runs : int, optional
        Number of runs (default 1, or ``len(seeds)``).
    seed : int or SeedSequence
        Root of the experiment: run i uses ``run_seeds(seed, n_runs)[i]``.
    seeds : sequence of SeedSequence or int, optional
        Explicit seeds, one per run (instead of ``seed``).
    record : bool or int
        Keep the time series of all runs (True) or of the first ``record`` runs (0 … n_runs).
    path : task.DesiredPath, optional
        Used instead of the config's manoeuvre (e.g. ``task.table_path``).
    motion : vvsteer.model.motion.RecordedMotion, optional
        Recorded platform yaw rate and lateral specific force as the vestibular stimulus, instead of
        the built-in cueing (``vvsteer.model.motion``; not for drivers without an engine kernel).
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

    if config is None:
        config = SteeringConfig()
    elif isinstance(config, Mapping):
        config = SteeringConfig.from_dict(config)
    elif not isinstance(config, SteeringConfig):
        raise ValueError(f"config must be a SteeringConfig or a mapping of its options, got {type(config).__name__}")
    if seeds is None:
        _check_seed(seed)
        n_runs = 1 if n_runs is None else n_runs
        if isinstance(n_runs, (bool, np.bool_)) or not isinstance(n_runs, (int, np.integer)) or n_runs < 1:
            raise ValueError(f"n_runs must be a whole number >= 1, got {n_runs!r}")
        seeds = run_seeds(seed, int(n_runs))
    else:
        seeds = [s if isinstance(s, SeedSequence) else SeedSequence(s) for s in seeds]
        if n_runs is not None and n_runs != len(seeds):
            raise ValueError(f"n_runs={n_runs} disagrees with len(seeds)={len(seeds)}")
        n_runs = len(seeds)
    validate_record(record, n_runs)
    values = per_run_values(config, n_runs, per_run)
    driver = get_driver(config.driver)
    if driver.kernel_code is None:  # a driver with a simulation of its own (e.g. lqg)
        if motion is not None:
            raise ValueError(f"recorded motion needs a driver of the engine's kernels, not driver={config.driver!r}")
        if vehicle is not None or washout is not None:
            raise ValueError(f"a user-supplied vehicle or washout needs a driver of the engine's kernels, "
                             f"not driver={config.driver!r}")
        return driver.simulation()(config, seeds, values, record, path)
    prep = prepare(config, path, vehicle=vehicle, washout=washout)
    result = run_prepared(prep, seeds, values, record, motion=motion)
    if prep.systems:
        result.systems = prep.systems
    return result
