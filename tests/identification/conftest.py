"""Fixtures for identification tests."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from .helpers import data_dir, synthetic_columns


@pytest.fixture
def real_data() -> Path:
    d = data_dir()
    if d is None:
        pytest.skip("real data folder not found: set VVSTEER_DATA or place it at ../shared/data")
    return d


@pytest.fixture
def columns() -> dict[str, np.ndarray]:
    return synthetic_columns()
