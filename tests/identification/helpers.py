"""Helpers for identification tests: real-data location and synthetic logs."""
from __future__ import annotations

import os
from pathlib import Path

import numpy as np

REPO_ROOT = Path(__file__).resolve().parents[2]


def data_dir() -> Path | None:
    """The shared real-data folder: $VVSTEER_DATA first, else ../shared/data beside the repo root."""
    env = os.environ.get("VVSTEER_DATA")
    candidates = [Path(env)] if env else []
    candidates.append(REPO_ROOT.parent / "shared" / "data")
    for c in candidates:
        if c.is_dir():
            return c
    return None


def synthetic_columns(n: int = 500, dt: float = 0.01) -> dict[str, np.ndarray]:
    """A smooth, physically plausible slalom-like log in SI units (not a model simulation)."""
    t = np.arange(n) * dt
    v = 19.44
    w = 2 * np.pi * 0.156
    return {
        "t_s": t,
        "x_m": v * t,
        "y_m": 3.0 * np.sin(w * t),
        "psi_rad": 0.15 * np.cos(w * t),
        "yaw_rate_rad_s": -0.15 * w * np.sin(w * t),
        "steering_wheel_angle_rad": -0.3 * np.sin(w * t + 0.2),
    }
