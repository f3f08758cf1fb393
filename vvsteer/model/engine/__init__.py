"""The compiled engine: slot table, packing, scalar and lock-step kernels, noise streams, dispatch.

* ``slots``: the one table of the kernels' parameter slots, outputs and recorded signals;
* ``packing``: ``prepare`` and the per-run parameter rows, written from the slot table;
* ``scalar``: ``run_kernel``, every option, run after run;
* ``lockstep``: ``run_lockstep``, the runs of a chunk step by step together (the bulk configurations);
* ``lqg``: the LQG driver's loop (``vvsteer.model.lqg``);
* ``streams``: each run's standard normals, those of ``Generator(PCG64(its SeedSequence))``;
* ``dispatch``: noise tiers and retries, buffers, chunks, the choice of kernel, ``run_prepared``.

The slot constants (``P_*``, ``I_*``, ``L_*``, ``O_*``, ``SIGNALS``) are re-exported here; so are the
names below, imported when first used (so that the options' modules can import kernels' parts without
importing the config).
"""
import importlib

from .slots import *  # noqa: F401,F403
from .slots import __all__ as _slot_names

_LAZY = {"CHUNK": "dispatch", "LOCKSTEP_MIN_RUNS": "dispatch", "MOTOR_BLOCK": "dispatch", "MOTOR_FIRST": "dispatch",
         "noise_block_sizes": "dispatch", "noise_block_tiers": "dispatch", "run_prepared": "dispatch",
         "seed_record": "dispatch", "PER_RUN": "packing", "Prepared": "packing", "batch_params": "packing",
         "per_run_values": "packing", "prepare": "packing", "accumulate_run_sums": "scalar",
         "row_prefixes": "scalar", "run_kernel": "scalar", "run_lockstep": "lockstep"}

__all__ = list(_slot_names) + sorted(_LAZY)


def __getattr__(name):
    if name in _LAZY:
        return getattr(importlib.import_module(f".{_LAZY[name]}", __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
