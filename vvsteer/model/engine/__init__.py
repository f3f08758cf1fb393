"""The compiled engine: slot table, packing, scalar and lock-step kernels, noise streams, dispatch.

* ``slots``: the one table of the kernels' parameter slots, outputs and recorded signals;
* ``packing``: ``prepare`` and the per-run parameter rows, written from the slot table;
* ``scalar``: ``run_kernel``, every option, run after run;
* ``lockstep``: ``run_lockstep``, the runs of a chunk step by step together (the bulk configurations);
* ``streams``: each run's standard normals, those of ``Generator(PCG64(its SeedSequence))``;
* ``dispatch``: noise tiers and retries, buffers, chunks, the choice of kernel, ``run_prepared``.

The slot constants (``P_*``, ``I_*``, ``L_*``, ``O_*``, ``SIGNALS``) are re-exported here.
"""
from .slots import *  # noqa: F401,F403
from .slots import __all__ as _slot_names
from .dispatch import (CHUNK, LOCKSTEP_MIN_RUNS, MOTOR_BLOCK, MOTOR_FIRST, noise_block_sizes, noise_block_tiers,
                       run_prepared, seed_record)
from .packing import PER_RUN, Prepared, batch_params, per_run_values, prepare
from .scalar import accumulate_run_sums, row_prefixes, run_kernel
from .lockstep import run_lockstep

__all__ = list(_slot_names) + ["CHUNK", "LOCKSTEP_MIN_RUNS", "MOTOR_BLOCK", "MOTOR_FIRST", "PER_RUN", "Prepared",
                               "accumulate_run_sums", "batch_params", "noise_block_sizes", "noise_block_tiers",
                               "per_run_values", "prepare", "row_prefixes", "run_kernel", "run_lockstep",
                               "run_prepared", "seed_record"]
