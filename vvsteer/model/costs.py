"""Costs (paper Eq. 5 and Eq. 6)."""
from __future__ import annotations

import numpy as np

__all__ = ["J_tot"]


def J_tot(J_path_m2, J_steer, k_path, k_steer):
    """Total cost J_tot = k_path J_path + k_steer J_steer (paper Eq. 5).

    Parameters
    ----------
    J_path_m2 : float or array
        Path cost J_path (m²): mean of (y − y*)² over the run.
    J_steer : float or array
        Steering cost J_steer (rad²/s intermittent, Eq. 5; rad²/s³ continuous, Eq. 6).
    k_path, k_steer : float
        Weights.

    Returns
    -------
    ndarray
        J_tot, elementwise.
    """
    return k_path * np.asarray(J_path_m2) + k_steer * np.asarray(J_steer)
