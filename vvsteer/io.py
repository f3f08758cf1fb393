"""Safe file output: every result is written to a temporary file in the target folder and moved
into place with ``os.replace``, so an interrupted run never leaves a half-written file that looks
complete. Results carry the full config and seeds."""
from __future__ import annotations

__all__ = ["TIMESERIES_COLUMNS", "atomic_savefig", "atomic_write_bytes", "atomic_write_csv", "atomic_write_json",
           "atomic_write_text", "json_ready", "save_simulation"]

import csv
import io
import json
import math
import os
import tempfile
from pathlib import Path

import numpy as np


def _json_default(obj):
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, (np.floating,)):
        return float(obj)
    if isinstance(obj, np.bool_):
        return bool(obj)
    if hasattr(obj, "to_dict"):
        return obj.to_dict()
    raise TypeError(f"cannot serialise {type(obj).__name__} to JSON")


def json_ready(obj):
    """A JSON-ready copy of ``obj``: numpy types converted, non-finite floats replaced by None.

    Result files hold finite numbers or null, never NaN.

    Parameters
    ----------
    obj : object
        Nested dicts, lists and tuples of numbers, numpy scalars and arrays, strings.

    Returns
    -------
    object
        The same structure with lists in place of tuples and arrays, Python numbers in place of
        numpy scalars, and None in place of NaN and ±inf.
    """
    if isinstance(obj, dict):
        return {k: json_ready(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [json_ready(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return json_ready(obj.tolist())
    if isinstance(obj, np.bool_):
        return bool(obj)
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        return float(obj) if math.isfinite(obj) else None
    return obj


def atomic_write_bytes(path, data: bytes) -> Path:
    """Write bytes to ``path`` atomically (temporary file in the same folder, then ``os.replace``).

    Parameters
    ----------
    path : str or os.PathLike
        Target file; its folder is created if needed.
    data : bytes
        The whole content.

    Returns
    -------
    pathlib.Path
        The path written.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".part", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return path


def atomic_write_text(path, text: str) -> Path:
    """Write UTF-8 text to ``path`` atomically (see :func:`atomic_write_bytes`).

    Parameters
    ----------
    path : str or os.PathLike
        Target file.
    text : str
        The whole content.

    Returns
    -------
    pathlib.Path
        The path written.
    """
    return atomic_write_bytes(path, text.encode("utf-8"))


def atomic_write_json(path, obj) -> Path:
    """Write ``obj`` as indented JSON atomically, numpy types converted.

    NaN and ±inf are refused (results must be finite or null; see :func:`json_ready`).

    Parameters
    ----------
    path : str or os.PathLike
        Target file.
    obj : object
        JSON-serialisable data; numpy arrays and scalars and objects with ``to_dict()`` are converted.

    Returns
    -------
    pathlib.Path
        The path written.

    Raises
    ------
    ValueError
        If ``obj`` holds a non-finite float.

    Examples
    --------
    >>> from vvsteer.io import atomic_write_json, json_ready
    >>> atomic_write_json("out/result.json", json_ready({"J_tot": float("nan")}))  # doctest: +SKIP
    PosixPath('out/result.json')
    """
    return atomic_write_text(path, json.dumps(obj, indent=2, default=_json_default, allow_nan=False) + "\n")


def atomic_write_csv(path, columns: dict) -> Path:
    """Write columns of numbers as CSV atomically, in the given order, with full float precision.

    Parameters
    ----------
    path : str or os.PathLike
        Target file.
    columns : dict of str to array_like
        Column name -> 1-D array; all of the same length.

    Returns
    -------
    pathlib.Path
        The path written.
    """
    names = list(columns)
    arrays = [np.asarray(columns[n]) for n in names]
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(names)
    for row in zip(*arrays):
        w.writerow([repr(float(x)) for x in row])
    return atomic_write_text(path, buf.getvalue())


def atomic_savefig(fig, path, **kw) -> Path:
    """Save a matplotlib figure atomically, in the format of the file's suffix (default png).

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        The figure.
    path : str or os.PathLike
        Target file, e.g. ``fig.png`` or ``fig.pdf``.
    **kw
        Passed to ``Figure.savefig`` (``dpi`` defaults to 120; ``bbox_inches="tight"``).

    Returns
    -------
    pathlib.Path
        The path written.
    """
    buf = io.BytesIO()
    fmt = Path(path).suffix.lstrip(".") or "png"
    fig.savefig(buf, format=fmt, dpi=kw.pop("dpi", 120), bbox_inches="tight", **kw)
    return atomic_write_bytes(path, buf.getvalue())


#: Columns of ``timeseries.csv``, in order (canonical lab-log columns, ``docs/lab_logs.md``).
TIMESERIES_COLUMNS = ("t_s", "x_m", "y_m", "y_target_m", "psi_rad", "yaw_rate_rad_s", "omega_vis_rad_s",
                      "omega_ves_rad_s", "omega_hat_rad_s", "omega_star_rad_s", "steering_wheel_angle_rad")


def save_simulation(result, out_dir, csv_run: int = 0) -> dict:
    """Write a simulation's results.json, and timeseries.csv and simulation.png of one recorded run.

    Parameters
    ----------
    result : SimulationResult
        What :func:`vvsteer.model.simulate` returned; time series only if it ran with ``record=True``.
    out_dir : str or os.PathLike
        Output folder (created if needed).
    csv_run : int, optional
        Index of the recorded run written to timeseries.csv and plotted (default 0).

    Returns
    -------
    dict
        ``{"results": path}``, plus ``"timeseries"`` and ``"figure"`` when time series were recorded.

    Examples
    --------
    >>> from vvsteer import SteeringConfig, simulate
    >>> from vvsteer.io import save_simulation
    >>> paths = save_simulation(simulate(SteeringConfig(), record=True), "out/run")  # doctest: +SKIP
    >>> sorted(paths)  # doctest: +SKIP
    ['figure', 'results', 'timeseries']
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = Path(out_dir)
    paths = {"results": atomic_write_json(out / "results.json", result.summary())}
    if result.timeseries:
        ts = result.timeseries[csv_run]
        paths["timeseries"] = atomic_write_csv(out / "timeseries.csv", {c: ts[c] for c in TIMESERIES_COLUMNS})
        fig = result.plot(run=csv_run)
        paths["figure"] = atomic_savefig(fig, out / "simulation.png")
        plt.close(fig)
    return paths
