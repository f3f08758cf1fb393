"""Grids and parameter sweeps over joblib, one ``SeedSequence`` per task.

A *task* is a call ``fn(**kwargs, seed=SeedSequence)`` of a module-level function. Its randomness
comes only from its own seed, so results do not depend on the number of workers, the joblib backend
(``loky``, ``threading``, or ``dask`` inside ``joblib.parallel_backend("dask")``) or the order in which
tasks finish; results are returned in task order. A tqdm bar counts finished tasks.

``grid_sweep`` runs a cartesian grid of model parameters: per-run parameters (``PER_RUN``) are batched
into one compiled call per chunk; other ``SteeringConfig`` fields (e.g. ``cone_spacing_m``) give one
prepared model per combination.
"""
from __future__ import annotations

import itertools
import logging
import os
from dataclasses import dataclass, field

import numpy as np
from numpy.random import SeedSequence

from .config import SteeringConfig
from .simulator import PER_RUN, per_run_values, prepare, run_prepared, run_seeds

__all__ = ["SweepResult", "grid_sweep", "resolve_jobs", "run_tasks", "task_seeds", "usable_cpu_count"]

log = logging.getLogger(__name__)
_WARNED_JOBS: set = set()


def usable_cpu_count() -> int:
    """CPUs this process may run on (its affinity mask where the OS has one, else ``os.cpu_count()``)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):
        return max(1, os.cpu_count() or 1)


def resolve_jobs(n_jobs, name: str = "n_jobs"):
    """The number of joblib workers to start for ``n_jobs``: at most the usable CPUs.

    Parameters
    ----------
    n_jobs : int or None
        Whole number >= 1, or -1 for every usable CPU; None: the active joblib backend's default.
    name : str
        How to name the value in messages (e.g. ``--jobs``).

    Returns
    -------
    int or None
        ``n_jobs`` capped at :func:`usable_cpu_count` (a larger value is logged once as a warning);
        -1 becomes the usable count.
    """
    if n_jobs is None:
        return None
    if isinstance(n_jobs, bool) or not isinstance(n_jobs, (int, np.integer)) or n_jobs == 0 or n_jobs < -1:
        raise ValueError(f"{name} must be a whole number >= 1 or -1 (all cores), got {n_jobs!r}")
    usable = usable_cpu_count()
    if n_jobs == -1:
        return usable
    if n_jobs > usable:
        if int(n_jobs) not in _WARNED_JOBS:
            _WARNED_JOBS.add(int(n_jobs))
            log.warning("%s=%d is more than the %d usable CPU(s); using %d", name, n_jobs, usable, usable)
        return usable
    return int(n_jobs)


def _stop_workers() -> None:
    """Kill joblib's reusable loky workers (after Ctrl-C, so no worker keeps running); starts none.

    The shutdown waits (at most 2 s) for loky to release its queues and locks, so that its resource
    tracker has nothing left to clean up (and to warn about) when the program ends."""
    import threading

    try:
        from joblib.externals.loky import get_reusable_executor, reusable_executor

        if getattr(reusable_executor, "_executor", True) is None:
            return  # no executor was ever started
        executor = get_reusable_executor()
        stopper = threading.Thread(target=executor.shutdown, kwargs={"wait": True, "kill_workers": True},
                                   daemon=True)
        stopper.start()
        stopper.join(2.0)
    except Exception:  # noqa: BLE001 - best effort while already handling an interrupt
        pass


def task_seeds(seed, n_tasks: int) -> list[SeedSequence]:
    """One independent ``SeedSequence`` per task: children 0 … n_tasks−1 of ``seed``."""
    return run_seeds(seed, n_tasks)


def run_tasks(fn, tasks: list[dict], n_jobs: int | None = 1, progress: bool = True, desc: str | None = None,
              backend: str | None = None) -> list:
    """``[fn(**task) for task in tasks]`` through joblib, in task order, with a tqdm bar.

    n_jobs: joblib workers (1: a plain loop in this process unless a non-default backend such as
    dask is active; -1: all usable cores; None: the active backend's default), capped at the usable
    CPUs (``resolve_jobs``). On Ctrl-C the loky workers are killed before the interrupt propagates. backend: a joblib backend
    name, or None for the active one (``with joblib.parallel_backend("dask"): …``).
    """
    from joblib import Parallel, delayed
    from joblib.parallel import get_active_backend
    from tqdm.auto import tqdm

    n_jobs = resolve_jobs(n_jobs)
    bar = tqdm(total=len(tasks), desc=desc, disable=not progress, leave=False)
    active, _ = get_active_backend()
    context_backend = type(active).__name__ not in ("LokyBackend", "SequentialBackend")
    if backend is None and not context_backend and (n_jobs == 1 or len(tasks) <= 1):
        out = []
        for t in tasks:
            out.append(fn(**t))
            bar.update()
        bar.close()
        return out
    kw = {"return_as": "generator"}
    if backend is not None:
        kw["backend"] = backend
    if n_jobs is not None and not (context_backend and n_jobs == 1):
        kw["n_jobs"] = n_jobs
    out = []
    try:
        for r in Parallel(**kw)(delayed(fn)(**t) for t in tasks):
            out.append(r)
            bar.update()
    except KeyboardInterrupt:
        _stop_workers()
        raise
    finally:
        bar.close()
    return out


def _chunks(n: int, n_chunks: int) -> list[np.ndarray]:
    return [c for c in np.array_split(np.arange(n), max(1, min(n, n_chunks))) if c.size]


def _sweep_task(config: SteeringConfig, points: list[dict], n_runs: int, seed, crn: bool) -> dict:
    """Simulate ``n_runs`` runs at each of ``points`` (dicts of per-run parameters) for one config."""
    prep = prepare(config)
    seed = seed if isinstance(seed, SeedSequence) else SeedSequence(seed)
    if crn:
        seeds = run_seeds(seed, n_runs) * len(points)
    else:
        seeds = [s for p in points for s in run_seeds(SeedSequence(seed.entropy, spawn_key=tuple(
            seed.spawn_key) + (p["_index"],)), n_runs)]
    over = {}
    for name in {n for p in points for n in p if n != "_index"}:
        over[name] = np.repeat([p[name] for p in points], n_runs)
    res = run_prepared(prep, seeds, per_run_values(config, len(seeds), over))
    shape = (len(points), n_runs)
    return {m: getattr(res, m).reshape(shape) for m in ("J_path", "J_steer", "J_tot", "n_adjustments",
                                                        "diverged", "peak_yaw_rate_rad_s")}


@dataclass
class SweepResult:
    """Per-point, per-run metrics of a grid sweep; arrays shaped ``grid shape + (n_runs,)``."""

    config: SteeringConfig
    names: list
    values: dict
    n_runs: int
    seed: dict
    metrics: dict = field(default_factory=dict)
    common_random_numbers: bool = True

    @property
    def shape(self) -> tuple:
        return tuple(len(self.values[n]) for n in self.names)

    def mean(self, metric: str = "J_tot") -> np.ndarray:
        """Mean over runs at every grid point."""
        return np.asarray(self.metrics[metric], float).mean(axis=-1)

    def argmin(self, metric: str = "J_tot") -> dict:
        """The grid point with the lowest mean ``metric``: {name: value}."""
        idx = np.unravel_index(int(np.argmin(self.mean(metric))), self.shape)
        return {n: self.values[n][i] for n, i in zip(self.names, idx)}

    def to_dict(self) -> dict:
        return {"names": self.names, "values": self.values, "n_runs": self.n_runs, "seed": self.seed,
                "common_random_numbers": self.common_random_numbers,
                "mean": {m: self.mean(m).tolist() for m in ("J_path", "J_steer", "J_tot", "n_adjustments")},
                "n_diverged": np.asarray(self.metrics["diverged"]).sum(axis=-1).tolist(),
                "argmin_J_tot": self.argmin(), "config": self.config.to_dict()}

    def plot(self, metric: str = "J_tot", ax=None):
        """Mean ``metric`` over the grid: a line for 1-D grids, an image for 2-D grids."""
        import matplotlib.pyplot as plt

        fig, ax = (ax.figure, ax) if ax is not None else plt.subplots(figsize=(6, 4))
        m = self.mean(metric)
        if len(self.names) == 1:
            ax.plot(self.values[self.names[0]], m, "o-")
            ax.set_xlabel(_label(self.names[0]))
            ax.set_ylabel(_label(metric))
        elif len(self.names) == 2:
            x, y = self.values[self.names[1]], self.values[self.names[0]]
            im = ax.pcolormesh(x, y, m, shading="nearest")
            fig.colorbar(im, ax=ax, label=_label(metric))
            best = self.argmin(metric)
            ax.plot(best[self.names[1]], best[self.names[0]], "r+", ms=12)
            ax.set_xlabel(_label(self.names[1]))
            ax.set_ylabel(_label(self.names[0]))
        else:
            raise ValueError("plot supports 1-D and 2-D grids only")
        return fig


_LABELS = {"k": "accumulator gain k (a.u.)", "K_s": "steering gain K (s)", "W_vis": "visual weight W_vis (-)",
           "alpha": "motion scaling α (-)", "J_tot": "J_tot (-)", "J_path": "J_path (m²)",
           "J_steer": "J_steer (rad²/s)", "cone_spacing_m": "cone spacing (m)"}


def _label(name: str) -> str:
    return _LABELS.get(name, name)


def grid_sweep(config: SteeringConfig, grid: dict, n_runs: int = 10, seed=0, n_jobs: int | None = 1,
               n_chunks: int | None = None, common_random_numbers: bool = True, progress: bool = True,
               desc: str | None = "sweep") -> SweepResult:
    """Simulate ``n_runs`` runs at every point of the cartesian ``grid`` {name: values}.

    Names are per-run parameters (``PER_RUN``) or other ``SteeringConfig`` fields. With
    ``common_random_numbers`` every point uses runs ``run_seeds(seed, n_runs)``; otherwise point i
    uses the runs of child i of ``seed``. Tasks are chunks of points; each task gets its own
    ``SeedSequence`` built from ``seed``, so the numbers are the same for any ``n_jobs``/backend.

    Parameters
    ----------
    config : SteeringConfig
        The model at every point, apart from the grid's names.
    grid : dict
        ``{name: values}``; the points are the cartesian product.
    n_runs : int
        Runs per point.
    seed : int or SeedSequence
        Root of the experiment.
    n_jobs : int or None
        joblib workers (1: in this process).
    n_chunks : int or None
        Tasks the points are split into (default: about four per worker).
    common_random_numbers : bool
        Every point uses the same runs' seeds.
    progress : bool
        Show a progress bar.
    desc : str or None
        Label of the progress bar.

    Returns
    -------
    SweepResult
        Mean J_path (m²), J_steer, J_tot (paper Eqs. 5–6) and the runs' numbers per point.
    """
    if not grid:
        raise ValueError("grid must name at least one parameter")
    if not isinstance(n_runs, (int, np.integer)) or n_runs < 1:
        raise ValueError(f"n_runs must be a whole number >= 1, got {n_runs!r}")
    fields = set(config.to_dict())
    names = list(grid)
    values = {}
    for n in names:
        if n not in PER_RUN and n not in fields:
            raise ValueError(f"grid parameter {n!r} is neither a per-run parameter {PER_RUN} nor a config field")
        vals = list(np.atleast_1d(grid[n]).tolist())
        if not vals:
            raise ValueError(f"grid {n!r} is empty")
        values[n] = vals
    root = seed if isinstance(seed, SeedSequence) else SeedSequence(seed)
    cfg_names = [n for n in names if n not in PER_RUN]
    run_names = [n for n in names if n in PER_RUN]
    all_points = list(itertools.product(*[values[n] for n in names]))
    groups: dict = {}
    for i, p in enumerate(all_points):
        d = dict(zip(names, p))
        key = tuple(d[n] for n in cfg_names)
        groups.setdefault(key, []).append((i, {n: d[n] for n in run_names} | {"_index": i}))
    n_jobs = resolve_jobs(n_jobs)
    n_chunks = n_chunks or max(1, min(len(all_points), 4 * (2 if n_jobs is None else n_jobs)))
    tasks, where = [], []
    for key, members in groups.items():
        cfg = config.replace(**dict(zip(cfg_names, key))) if cfg_names else config
        for ch in _chunks(len(members), max(1, n_chunks // len(groups))):
            pts = [members[j][1] for j in ch]
            tasks.append(dict(config=cfg, points=pts, n_runs=int(n_runs), seed=root, crn=common_random_numbers))
            where.append([members[j][0] for j in ch])
    outs = run_tasks(_sweep_task, tasks, n_jobs=n_jobs, progress=progress, desc=desc)
    shape = tuple(len(values[n]) for n in names) + (int(n_runs),)
    metrics = {}
    for m in outs[0]:
        arr = np.zeros((len(all_points), int(n_runs)), dtype=outs[0][m].dtype)
        for idx, o in zip(where, outs):
            arr[idx] = o[m]
        metrics[m] = arr.reshape(shape)
    seed_rec = {"entropy": int(root.entropy) if isinstance(root.entropy, int) else list(root.entropy),
                "spawn_key": list(root.spawn_key)}
    return SweepResult(config, names, values, int(n_runs), seed_rec, metrics, common_random_numbers)
