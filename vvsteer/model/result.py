"""The result of a batch of runs: ``SimulationResult`` (costs, diagnostics, time series) and ``concat_results``.

Plotting lives in ``plotting``, files in ``vvsteer.io``; both are imported when used.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from .perception import reliabilities

if TYPE_CHECKING:  # the config imports the drivers' options, which import this module
    from .config import SteeringConfig

__all__ = ["RUN_ARRAYS", "RunCosts", "SimulationResult", "concat_results"]

#: The per-run arrays of a ``SimulationResult``, in order.
RUN_ARRAYS = ("J_path", "J_steer", "J_tot", "n_adjustments", "diverged", "n_samples", "peak_yaw_rate_rad_s",
              "ssq_vis", "ssq_ves", "sum_r2")


@dataclass
class RunCosts:
    """The per-run costs every simulator reports (``SimulationResult``, ``vvsteer.numpy_peers``).

    Attributes
    ----------
    J_path, J_steer, J_tot : ndarray of float, shape (n_runs,)
        Path cost [m²], steering cost and their weighted sum, a diverged run charged for its
        remaining nominal samples at the divergence bound (``docs/model.md``).
    n_adjustments : ndarray of int
        Adjustments made (0 for the continuous driver).
    diverged : ndarray of bool
        The run left the divergence bound, turned back, had non-finite steering or reached n_max.
    n_samples : ndarray of int
        Time steps simulated.
    """

    J_path: np.ndarray
    J_steer: np.ndarray
    J_tot: np.ndarray
    n_adjustments: np.ndarray
    diverged: np.ndarray
    n_samples: np.ndarray

    @property
    def n_runs(self) -> int:
        """Number of runs."""
        return int(self.J_tot.size)


@dataclass
class SimulationResult(RunCosts):
    """Per-run costs and diagnostics of a batch; optional time series; the config and seeds.

    J_path [m²], J_steer [rad²/s intermittent, rad²/s³ continuous], J_tot; ``diverged`` runs are
    stopped when |y − y*| > ``max_lateral_error_m`` (or the heading turns back, or the steering is
    non-finite), and the rest of the nominal run is charged at the bound (see ``docs/model.md``).
    """

    config: SteeringConfig
    seeds: list
    params: dict
    peak_yaw_rate_rad_s: np.ndarray
    ssq_vis: np.ndarray
    ssq_ves: np.ndarray
    sum_r2: np.ndarray
    adjustments: list = field(default_factory=list)  # per run: (t_s, amplitude_rad) arrays
    timeseries: list = field(default_factory=list)  # per recorded run: {signal: array}
    systems: dict = field(default_factory=dict)  # user-supplied python-control systems used (their matrices)

    def reliabilities(self):
        """Eq. 4 reliabilities (r_vis, r_ves) per run from the perceived cues (or literal, per config)."""
        if self.config.reliability_inputs == "literal":
            alpha = self.params["alpha"]
            ssq_ves = (1.0 - alpha) ** 2 * self.sum_r2
            with np.errstate(divide="ignore"):
                return np.full(self.n_runs, np.inf), (self.n_samples - 1.0) / ssq_ves
        return reliabilities(self.ssq_vis, self.ssq_ves, self.n_samples)

    def summary(self) -> dict:
        """Means plus per-run lists, the config and seeds (JSON-ready)."""
        out = {"n_runs": self.n_runs}
        for name in ("J_path", "J_steer", "J_tot", "n_adjustments"):
            arr = getattr(self, name)
            out[name] = float(np.mean(arr))
            out[f"{name}_runs"] = [float(x) for x in arr]
        out["diverged"] = bool(np.any(self.diverged))
        out["diverged_runs"] = [bool(x) for x in self.diverged]
        out["peak_yaw_rate_deg_s"] = float(np.degrees(np.mean(self.peak_yaw_rate_rad_s)))
        out["params"] = {k: [float(x) for x in v] for k, v in self.params.items()}
        out["config"] = self.config.to_dict()
        out["seeds"] = self.seeds
        if self.systems:
            out["systems"] = self.systems
        return out

    def plot(self, kind: str = "both", run: int = 0, t_max_s: float | None = None, fig=None):
        """Fig. 3 style (yaw-rate estimates) and/or Fig. 4 style (path, steering) panels."""
        from .plotting import plot_simulation

        return plot_simulation(self, kind=kind, run=run, t_max_s=t_max_s, fig=fig)

    def save(self, out_dir, csv_run: int = 0):
        """Write results.json, timeseries.csv (first recorded run) and simulation.png atomically."""
        from ..io import save_simulation

        return save_simulation(self, out_dir, csv_run=csv_run)


def concat_results(results: list) -> SimulationResult:
    """One result holding the runs of several, in order.

    Parameters
    ----------
    results : list of SimulationResult
        Results of consecutive runs (e.g. an adaptation protocol's, where the config changes from run to
        run, or batches of one config).

    Returns
    -------
    SimulationResult
        The per-run arrays (``RUN_ARRAYS``), seeds, per-run ``params``, adjustments and time series joined
        in order; everything else (the config, the class and any field of a subclass) is the last
        result's.
    """
    if not results:
        raise ValueError("concat_results needs at least one result")
    last = results[-1]
    kw = {name: np.concatenate([getattr(r, name) for r in results]) for name in RUN_ARRAYS}
    kw["seeds"] = [s for r in results for s in r.seeds]
    kw["params"] = {k: np.concatenate([r.params[k] for r in results]) for k in last.params}
    kw["adjustments"] = [a for r in results for a in r.adjustments]
    kw["timeseries"] = [t for r in results for t in r.timeseries]
    return dataclasses.replace(last, **kw)
