"""Safe file output: every result is written to a temporary file in the target folder and moved
into place with ``os.replace``, so an interrupted run never leaves a half-written file that looks
complete. Results carry the full config and seeds."""
from __future__ import annotations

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
    """A copy of ``obj`` with numpy types converted and non-finite floats replaced by None
    (result files hold finite numbers or null, never NaN)."""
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
    return atomic_write_bytes(path, text.encode("utf-8"))


def atomic_write_json(path, obj) -> Path:
    """JSON with numpy types converted; NaN/inf are refused (results must be finite or null)."""
    return atomic_write_text(path, json.dumps(obj, indent=2, default=_json_default, allow_nan=False) + "\n")


def atomic_write_csv(path, columns: dict) -> Path:
    """CSV from {name: 1-D array}, columns in the given order."""
    names = list(columns)
    arrays = [np.asarray(columns[n]) for n in names]
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(names)
    for row in zip(*arrays):
        w.writerow([repr(float(x)) for x in row])
    return atomic_write_text(path, buf.getvalue())


def atomic_savefig(fig, path, **kw) -> Path:
    buf = io.BytesIO()
    fmt = Path(path).suffix.lstrip(".") or "png"
    fig.savefig(buf, format=fmt, dpi=kw.pop("dpi", 120), bbox_inches="tight", **kw)
    return atomic_write_bytes(path, buf.getvalue())


TIMESERIES_COLUMNS = ("t_s", "x_m", "y_m", "y_target_m", "psi_rad", "yaw_rate_rad_s", "omega_vis_rad_s",
                      "omega_ves_rad_s", "omega_hat_rad_s", "omega_star_rad_s", "steering_wheel_angle_rad")


def save_simulation(result, out_dir, csv_run: int = 0) -> dict:
    """results.json, timeseries.csv (run ``csv_run``, when recorded) and simulation.png."""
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
