"""Reproduction of the paper's whole simulation study and its claims C1–C16 (docs/reproduction.md).

Modules: ``protocol`` (settings, seeds, ``reproduce``), ``claims`` (the claims as statistical
sub-tests, one rule function each in ``claims.CLAIMS``), ``figures`` (``FIGURES``: name → figure
builder), ``report`` (``report.md``), ``result`` (``Reproduction``), ``calibration`` (stability over
seeds and grid offsets, the search over the model's readings), ``analysis`` (per-run statistics) and
``rows`` (access to the results' condition rows).

Examples
--------
>>> from vvsteer.comparisons.reproduce import ReproduceSettings, reproduce
>>> rep = reproduce(settings=ReproduceSettings.quick())  # doctest: +SKIP
>>> rep.save("out/quick")  # doctest: +SKIP
"""
from .analysis import path_phase, yaw_estimation_stats
from .calibration import Stability, calibration_report, calibration_search, screen_settings, stability
from .claims import CLAIMS, evaluate_claims, rules_table
from .figures import FIG_CONDITIONS, FIGURES
from .protocol import (ALPHAS, DEFAULT_OPTIONS, HELD_OUT, REPRO_GRID_k, STUDIES, ReproduceSettings, default_config,
                       reproduce, shift_grid)
from .result import Reproduction
from .rows import curve, row

__all__ = ["ALPHAS", "CLAIMS", "DEFAULT_OPTIONS", "FIGURES", "FIG_CONDITIONS", "HELD_OUT", "REPRO_GRID_k", "STUDIES",
           "ReproduceSettings", "Reproduction", "Stability", "calibration_report", "calibration_search", "curve",
           "default_config", "evaluate_claims", "path_phase", "reproduce", "row", "rules_table", "screen_settings",
           "shift_grid", "stability", "yaw_estimation_stats"]
