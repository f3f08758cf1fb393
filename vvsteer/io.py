"""Safe file output: every result is written to a temporary file in the target folder and moved
into place with ``os.replace``, so an interrupted run never leaves a half-written file that looks
complete; :class:`OutputSet` does the same for a command's whole set of files (a temporary sibling
folder swapped into place when complete, ``manifest.json`` written last). Files and folders follow the
user's umask. Results carry the full config and seeds."""
from __future__ import annotations

__all__ = ["LARGE_RUNS", "MANIFEST", "OutputSet", "TIMESERIES_COLUMNS", "atomic_savefig", "atomic_write_bytes",
           "atomic_write_csv", "atomic_write_json", "atomic_write_text", "config_hash", "file_sha256", "json_ready",
           "save_simulation", "write_columnar"]

import csv
import datetime
import hashlib
import io
import json
import logging
import math
import os
import shutil
import signal
import sys
import tempfile
import threading
from contextlib import contextmanager
from pathlib import Path

import numpy as np

log = logging.getLogger(__name__)

#: File name of an output set's manifest (written last).
MANIFEST = "manifest.json"
#: Runs above which ``save_simulation`` writes the per-run numbers to a columnar file, not JSON lists.
LARGE_RUNS = 10_000

_UMASK_LOCK = threading.Lock()
#: Temporary folders of the output sets being written (removed by ``_remove_partial_sets`` on a hard stop).
_PARTIAL_SETS: set = set()


_SWAP_LOCK = threading.Lock()


def _remove_partial_sets() -> None:
    """Remove the temporary folders of output sets still being written (a command stopped hard); waits
    (up to 5 s) for a swap in progress to finish first."""
    got = _SWAP_LOCK.acquire(timeout=5.0)
    if got:
        _SWAP_LOCK.release()
    for path in list(_PARTIAL_SETS):
        shutil.rmtree(path, ignore_errors=True)
        _PARTIAL_SETS.discard(path)


def _umask() -> int:
    """The process's umask (read without changing it for longer than a call)."""
    with _UMASK_LOCK:
        mask = os.umask(0o022)
        os.umask(mask)
    return mask


def _follow_umask(path, directory: bool = False) -> None:
    """Give ``path`` the mode a plain ``open``/``mkdir`` would (``tempfile`` creates 0600/0700)."""
    os.chmod(path, (0o777 if directory else 0o666) & ~_umask())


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
        _follow_umask(tmp)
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
    try:
        text = json.dumps(obj, indent=2, default=_json_default, allow_nan=False)
    except ValueError as exc:
        where = _non_finite_at(json.loads(json.dumps(obj, default=_json_default)))
        raise ValueError(f"{Path(path).name}: {where} is not a finite number ({exc}); the run's numbers "
                         "overflowed — check the option values (units, magnitudes)") from None
    return atomic_write_text(path, text + "\n")


def _non_finite_at(obj, where: str = "value") -> str:
    """The first key path in ``obj`` holding NaN or ±inf (for the message of a refused JSON file)."""
    if isinstance(obj, dict):
        for k, v in obj.items():
            found = _non_finite_at(v, f"{where}[{k!r}]" if where != "value" else repr(k))
            if found:
                return found
    elif isinstance(obj, list):
        for i, v in enumerate(obj):
            found = _non_finite_at(v, f"{where}[{i}]")
            if found:
                return found
    elif isinstance(obj, float) and not math.isfinite(obj):
        return where
    return "" if where != "value" else "a value"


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


def _split_per_run(summary: dict) -> tuple:
    """(summary without per-run lists, {column: per-run array}) of ``SimulationResult.summary()``."""
    summary = dict(summary)
    columns = {"run": np.arange(summary["n_runs"])}
    for key in [k for k, v in summary.items() if k.endswith("_runs") and isinstance(v, list)]:
        columns[key[:-len("_runs")]] = np.asarray(summary.pop(key))
    for name, values in summary.pop("params", {}).items():
        columns[f"param_{name}"] = np.asarray(values, dtype=float)
    seeds = summary.get("seeds")
    if (isinstance(seeds, list) and seeds and all(isinstance(x, dict) for x in seeds)
            and len({json.dumps(x.get("entropy")) for x in seeds}) == 1
            and len({len(x.get("spawn_key", ())) for x in seeds}) == 1):
        for j in range(len(seeds[0].get("spawn_key", ()))):
            columns[f"seed_spawn_key_{j}"] = np.asarray([x["spawn_key"][j] for x in seeds], dtype=np.int64)
        summary["seeds"] = {"entropy": seeds[0].get("entropy"), "spawn_key": "per run, in the runs file"}
    return summary, columns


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
        ``{"results": path}``, plus ``"timeseries"`` and ``"figure"`` when time series were recorded. Above
        ``LARGE_RUNS`` runs the per-run numbers, parameters and seeds' spawn keys go to ``runs.parquet`` (or
        ``runs.csv`` without pyarrow; ``"runs"``), one row per run, and results.json holds the means and
        names that file in ``"runs_file"``.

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
    summary = result.summary()
    if result.n_runs > LARGE_RUNS:
        summary, columns = _split_per_run(summary)
        paths = {"runs": write_columnar(out / "runs.parquet", columns)}
        summary["runs_file"] = paths["runs"].name
        paths["results"] = atomic_write_json(out / "results.json", summary)
    else:
        paths = {"results": atomic_write_json(out / "results.json", summary)}
    if result.timeseries:
        ts = result.timeseries[csv_run]
        paths["timeseries"] = atomic_write_csv(out / "timeseries.csv", {c: ts[c] for c in TIMESERIES_COLUMNS})
        fig = result.plot(run=csv_run)
        paths["figure"] = atomic_savefig(fig, out / "simulation.png")
        plt.close(fig)
    return paths


def write_columnar(path, columns: dict) -> Path:
    """Write per-run columns as parquet (if ``pyarrow`` is installed) or CSV, atomically.

    Parameters
    ----------
    path : str or os.PathLike
        Target file; its suffix is replaced by ``.parquet`` or ``.csv`` according to what is written.
    columns : dict of str to array_like
        Column name -> 1-D array (numbers or booleans), all of the same length.

    Returns
    -------
    pathlib.Path
        The path written.
    """
    path = Path(path)
    arrays = {n: np.asarray(v).reshape(-1) for n, v in columns.items()}
    lengths = {a.size for a in arrays.values()}
    if len(lengths) > 1:
        raise ValueError(f"columns of different lengths: { {n: a.size for n, a in arrays.items()} }")
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        return atomic_write_csv(path.with_suffix(".csv"), {n: a.astype(float) for n, a in arrays.items()})
    buf = pa.BufferOutputStream()
    pq.write_table(pa.table(arrays), buf)
    return atomic_write_bytes(path.with_suffix(".parquet"), buf.getvalue().to_pybytes())


def file_sha256(path) -> str:
    """Hex SHA-256 of a file's bytes."""
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def config_hash(config) -> str | None:
    """Hex SHA-256 of a config's canonical JSON (sorted keys); None when there is no config.

    Parameters
    ----------
    config : SteeringConfig or dict or None
        Anything with ``to_dict()``, or a dict.

    Returns
    -------
    str or None
    """
    if config is None:
        return None
    doc = config.to_dict() if hasattr(config, "to_dict") else config
    text = json.dumps(json_ready(doc), sort_keys=True, default=_json_default, separators=(",", ":"))
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


@contextmanager
def _sigint_blocked():
    """Hold back SIGINT (Ctrl-C) while a few renames run, so they are not cut in the middle."""
    can = threading.current_thread() is threading.main_thread() and hasattr(signal, "pthread_sigmask")
    if can:
        old = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
    try:
        yield
    finally:
        if can:
            signal.pthread_sigmask(signal.SIG_SETMASK, old)


class OutputSet:
    """Write a command's whole set of files so that ``out_dir`` holds either the previous complete set
    or the new complete set, never a mix.

    Files are written into a temporary sibling folder (``.NAME.partial-XXXX``, the ``path``
    attribute). On a clean exit of the ``with`` block ``manifest.json`` (files, sizes, SHA-256, command
    line, vvsteer version, config hash) is written last and the folder is swapped into place: the old
    ``out_dir`` is renamed aside (``.NAME.previous-XXXX``), the new one renamed to ``out_dir``, and the
    old one removed. On an exception (Ctrl-C included) the temporary folder is removed and ``out_dir``
    is untouched.

    Entries of an existing ``out_dir`` that are not part of a vvsteer set (not listed in its
    ``manifest.json``, or, without a manifest, not written by the new set) are moved into the new
    folder, so user files are never lost. The swap's two renames run with SIGINT held back; only a
    hard kill between them leaves ``out_dir`` missing, with the previous set in
    ``.NAME.previous-XXXX``, which the next ``OutputSet`` on that folder renames back.

    Parameters
    ----------
    out_dir : str or os.PathLike
        The set's folder.
    command : str, optional
        The command line recorded in the manifest (default ``sys.argv`` joined).
    config : SteeringConfig or dict, optional
        Recorded in the manifest as its hash (:func:`config_hash`).
    extra : dict, optional
        Further JSON-ready entries of the manifest.
    commit_on : tuple of exception types, optional
        Exceptions after which the set is still put in place (e.g. a fit that failed its quality
        checks: its files are complete and meant to be inspected); the exception then propagates.

    Examples
    --------
    >>> with OutputSet("out/run") as tmp:  # doctest: +SKIP
    ...     result.save(tmp.path)
    >>> tmp.final(tmp.path / "results.json")  # doctest: +SKIP
    PosixPath('out/run/results.json')
    """

    def __init__(self, out_dir, command: str | None = None, config=None, extra: dict | None = None,
                 commit_on: tuple = ()):
        self.out_dir = Path(out_dir)
        self.commit_on = tuple(commit_on)
        self.command = command if command is not None else " ".join(sys.argv)
        self.config = config
        self.extra = dict(extra or {})
        self.path: Path | None = None
        self.manifest: dict | None = None

    def final(self, path) -> Path:
        """Where a file written under ``self.path`` ends up once the set is in place."""
        return self.out_dir / Path(path).relative_to(self.path)

    def finals(self, paths: dict) -> dict:
        """:meth:`final` of every value of ``paths`` (a save function's ``{name: path}``), as strings."""
        return {k: str(self.final(v)) for k, v in paths.items()}

    def __enter__(self) -> "OutputSet":
        if self.out_dir.is_symlink():  # replace the folder the link points to, keep the link
            self.out_dir = self.out_dir.resolve()
        out = self.out_dir
        if out.exists() and not out.is_dir():
            raise FileExistsError(f"--out {str(out)!r} exists and is not a folder")
        here = Path.cwd().resolve()
        if out.resolve() == here or out.resolve() in here.parents:
            raise ValueError(f"--out {str(out)!r} is the current folder or contains it; name a folder of its own")
        parent = out.absolute().parent
        parent.mkdir(parents=True, exist_ok=True)
        if not out.exists():
            self._recover()
        self.path = Path(tempfile.mkdtemp(prefix=f".{out.name}.partial-", dir=parent))
        _PARTIAL_SETS.add(self.path)
        _follow_umask(self.path, directory=True)
        return self

    def __exit__(self, exc_type, exc, tb) -> bool:
        try:
            if exc_type is not None and not (self.commit_on and issubclass(exc_type, self.commit_on)):
                shutil.rmtree(self.path, ignore_errors=True)
                return False
            try:
                self._write_manifest()
                self._swap()
            except BaseException:
                shutil.rmtree(self.path, ignore_errors=True)
                raise
            return False
        finally:
            _PARTIAL_SETS.discard(self.path)

    def _recover(self) -> None:
        """Rename back a previous set left aside by a hard kill in the middle of a swap."""
        aside = sorted(self.out_dir.absolute().parent.glob(f".{self.out_dir.name}.previous-*"))
        if len(aside) == 1 and (aside[0] / MANIFEST).is_file():
            os.rename(aside[0], self.out_dir)
            log.warning("restored %s from %s (an earlier run was killed while replacing it)", self.out_dir, aside[0])

    def _files(self) -> list:
        return sorted(p for p in self.path.rglob("*") if p.is_file() and p.name != MANIFEST)

    def _write_manifest(self) -> None:
        from . import __version__

        files = [{"path": p.relative_to(self.path).as_posix(), "size": p.stat().st_size, "sha256": file_sha256(p)}
                 for p in self._files()]
        self.manifest = {"files": files, "command": self.command, "vvsteer_version": __version__,
                         "config_sha256": config_hash(self.config),
                         "created_utc": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
                         **self.extra}
        atomic_write_json(self.path / MANIFEST, self.manifest)

    def _swap(self) -> None:
        out = self.out_dir
        new_names = {p.relative_to(self.path).parts[0] for p in self.path.iterdir()}
        with _sigint_blocked(), _SWAP_LOCK:
            if out.is_dir():
                old_set = set()
                manifest = out / MANIFEST
                if manifest.is_file():
                    try:
                        old_set = {f["path"].split("/")[0] for f in json.loads(manifest.read_text())["files"]}
                    except (ValueError, KeyError, TypeError):
                        old_set = set()
                    old_set.add(MANIFEST)
                for entry in out.iterdir():  # user files stay: carried over into the new folder
                    if entry.name not in new_names and entry.name not in old_set:
                        os.rename(entry, self.path / entry.name)
                aside = Path(tempfile.mkdtemp(prefix=f".{out.name}.previous-", dir=out.absolute().parent))
                os.rmdir(aside)
                os.rename(out, aside)
                os.rename(self.path, out)
                shutil.rmtree(aside, ignore_errors=True)
            else:
                os.rename(self.path, out)
