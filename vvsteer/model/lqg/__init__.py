"""The optimal-control (LQG) driver: preview LQR with the Kalman (or static) yaw-rate estimator.

``options`` holds ``LQGOptions`` (imported by the configuration); ``driver`` holds the driver itself and is
loaded on first use, so importing the options does not import the engine.
"""
from __future__ import annotations

import importlib

from .options import LQGOptions

__all__ = ["LQGDriver", "LQGOptions", "LQGResult", "LQG_SIGNALS", "PreviewModel", "lqr_gain", "preview_gains_recursive",
           "preview_model", "simulate_config", "static_estimator"]


def __getattr__(name):
    if name in __all__:
        return getattr(importlib.import_module(".driver", __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
