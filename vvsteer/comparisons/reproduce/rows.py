"""Access to the condition rows of a reproduction's ``results`` (``Reproduction.results`` or its JSON).

``results["studies"][study][key][mechanism]`` is a list of rows, one per motion scaling α; ``key`` is
``"-"`` for the main and continuous studies and the varied value (e.g. ``"52.5"``) for the sensitivity
studies.
"""
from __future__ import annotations

import numpy as np

__all__ = ["curve", "row"]


def curve(results: dict, study: str, mech: str, metric: str, key: str = "-"):
    """One metric of a mechanism against α.

    Parameters
    ----------
    results : dict
        A reproduction's results.
    study, mech, metric, key : str
        Study name, mechanism (``"none"``, ``"A"`` … ``"F"``), row field (e.g. ``"J_path"``) and study key.

    Returns
    -------
    alphas : ndarray
        Motion scalings α (-), ascending.
    values : ndarray
        The metric at each α (NaN for a skipped condition).
    rows : list of dict
        The rows in the same order.
    """
    rows = results["studies"][study][key].get(mech, [])
    al = np.array([r["alpha"] for r in rows])
    vals = np.array([r.get(metric, np.nan) if r.get("skipped") is None else np.nan for r in rows], float)
    order = np.argsort(al)
    return al[order], vals[order], [rows[i] for i in order]


def row(results: dict, study: str, mech: str, alpha: float, key: str = "-") -> dict:
    """The row of one (study, key, mechanism, α) condition.

    Parameters
    ----------
    results : dict
        A reproduction's results.
    study, mech : str
        Study name and mechanism.
    alpha : float
        Motion scaling α (-).
    key : str
        Study key (``"-"`` or the varied value).

    Returns
    -------
    dict
        The condition's summary row; KeyError if it was not run.
    """
    for r in results["studies"][study][key].get(mech, []):
        if abs(r["alpha"] - alpha) < 1e-9:
            return r
    raise KeyError(f"{study}/{key}/{mech}@{alpha}")
