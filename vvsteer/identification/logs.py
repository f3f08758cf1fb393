"""Lab-log format: read, convert and validate driving-simulator logs (see ``docs/lab_logs.md``).

A log is a table of samples with units in the column names. Inside vvsteer every column is SI/radians::

    required : t_s, x_m, y_m, psi_rad, yaw_rate_rad_s, steering_wheel_angle_rad
    optional : y_target_m, speed_m_s, alpha,
               omega_vis_rad_s, omega_ves_rad_s, omega_hat_rad_s, omega_star_rad_s

Readers accept CSV, MATLAB ``.mat`` (v4–v7.2 through ``scipy.io.loadmat``, v7.3/HDF5 through ``mat73``;
vectors of equal length, struct fields as ``struct.field``) and parquet. Nothing is executed from a file (no
pickle, no eval). A column map can also come from a file (TOML or JSON, :func:`load_column_map`) or a
built-in preset (``preset:NAME``, :data:`COLUMN_MAP_PRESETS`). A column map ``target=source`` renames a source column and converts
its unit, taken from the suffix of the source name (``steering_wheel_angle_rad=SWA_deg`` multiplies by π/180);
``target=source:unit`` states the unit of a source column whose name carries none.

Every problem is a ``ValueError`` naming the column and the first offending row (rows count from 0, the first
data row). Nothing is silently dropped, clipped or reordered; irregular sampling is either a warning that says
by how much, or, only when ``resample=True``, linear interpolation onto a uniform grid recorded in the log.
"""
from __future__ import annotations

import io
import math
import os
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Mapping

import numpy as np

from ..io import atomic_write_bytes
from . import plausibility

__all__ = ["CANONICAL_COLUMNS", "COLUMN_MAP_PRESETS", "CUE_COLUMNS", "OPTIONAL_COLUMNS", "REQUIRED_COLUMNS", "UNITS",
           "LabLog", "conversion_factor", "load_column_map", "log_from_columns", "parse_column_map", "parse_target_map", "read_log", "read_mat_vectors", "unit_of",
           "validate", "write_log"]

#: Columns every log must have (SI units and radians).
REQUIRED_COLUMNS = ("t_s", "x_m", "y_m", "psi_rad", "yaw_rate_rad_s", "steering_wheel_angle_rad")
#: Optional cue columns: ω̂_vis, ω̂_ves, ω̂ (Eq. 2) and ω̂* [rad/s].
CUE_COLUMNS = ("omega_vis_rad_s", "omega_ves_rad_s", "omega_hat_rad_s", "omega_star_rad_s")
#: Optional columns: desired path y*, speed v, motion scaling α, and the cues.
OPTIONAL_COLUMNS = ("y_target_m", "speed_m_s", "alpha") + CUE_COLUMNS
#: Every column the format knows, in canonical order.
CANONICAL_COLUMNS = REQUIRED_COLUMNS + OPTIONAL_COLUMNS

#: Unit suffix -> (dimension, factor to SI). Longest suffixes are matched first, so "_deg_s" wins over "_s".
UNITS: dict[str, tuple[str, float]] = {
    "deg_s": ("angular_rate", math.pi / 180.0),
    "rad_s": ("angular_rate", 1.0),
    "km_h": ("speed", 1.0 / 3.6),
    "m_s": ("speed", 1.0),
    "deg": ("angle", math.pi / 180.0),
    "rad": ("angle", 1.0),
    "ms": ("time", 1e-3),
    "s": ("time", 1.0),
    "cm": ("length", 1e-2),
    "mm": ("length", 1e-3),
    "m": ("length", 1.0),
    "nd": ("dimensionless", 1.0),
}
_SUFFIXES = sorted(UNITS, key=len, reverse=True)

# Plausibility limits, in SI, beyond which a column is almost certainly in the wrong unit.
SUSPICIOUS_LIMITS = {
    "steering_wheel_angle_rad": (20.0, "degrees passed as radians?"),
    "yaw_rate_rad_s": (5.0, "deg/s passed as rad/s?"),
    "omega_vis_rad_s": (5.0, "deg/s passed as rad/s?"),
    "omega_ves_rad_s": (5.0, "deg/s passed as rad/s?"),
    "omega_hat_rad_s": (5.0, "deg/s passed as rad/s?"),
    "omega_star_rad_s": (5.0, "deg/s passed as rad/s?"),
    "speed_m_s": (100.0, "km/h passed as m/s, or a unit mix-up?"),
}
MAX_SAMPLE_INTERVAL_S = 1.0      # a median interval above this suggests milliseconds passed as seconds
PSI_JUMP_RAD = math.pi           # heading jumps above this between samples suggest wrapping: unwrap first
DEFAULT_IRREGULAR_TOLERANCE = 0.01  # relative deviation of an interval from the median before it counts


def unit_of(name: str) -> str | None:
    """Unit suffix of a column name (``'SWA_deg'`` -> ``'deg'``).

    Parameters
    ----------
    name : str
        A column name.

    Returns
    -------
    str or None
        The longest known suffix of :data:`UNITS`, or None if the name carries no known unit.
    """
    return _unit_suffix(name, _SUFFIXES)


def _unit_suffix(name: str, suffixes) -> str | None:
    """The first of ``suffixes`` (longest first) that ``name`` ends in after an underscore, or None."""
    for suffix in suffixes:
        if name.endswith("_" + suffix) and len(name) > len(suffix) + 1:
            return suffix
    return None


def _without_unit(name: str, unit: str | None) -> str:
    """``name`` without its ``_unit`` suffix (as is when ``unit`` is None)."""
    return name[: -len(unit) - 1] if unit else name


def _base_of(name: str) -> str:
    return _without_unit(name, unit_of(name))


def _check_limits(cols, limits, where: str, advice) -> None:
    """Refuse the first sample of a column above its plausible magnitude (a unit given wrong).

    ``limits`` maps a column to (limit in SI units, hint); ``advice(column)`` ends the message.
    """
    for c, (limit, hint) in limits.items():
        if c in cols:
            bad = np.flatnonzero(np.abs(cols[c]) > limit)
            if bad.size:
                raise ValueError(f"column {c!r}{where}, row {bad[0]}: |{cols[c][bad[0]]:.6g}| exceeds "
                                 f"{limit:g} in SI units ({hint}); {advice(c)}")


def conversion_factor(source_unit: str | None, target: str) -> float:
    """Factor that converts values in ``source_unit`` to the SI unit of canonical column ``target``.

    Parameters
    ----------
    source_unit : str or None
        A key of :data:`UNITS`, or None (no conversion).
    target : str
        A canonical column name; its suffix gives the target unit.

    Returns
    -------
    float
        The factor (1.0 when either unit is unknown).

    Raises
    ------
    ValueError
        For an unknown unit, or units of different dimensions.
    """
    target_unit = unit_of(target)
    if source_unit is None or target_unit is None:
        return 1.0
    if source_unit not in UNITS:
        raise ValueError(f"unknown unit {source_unit!r} for column {target!r}; expected one of {sorted(UNITS)}")
    dim_s, f_s = UNITS[source_unit]
    dim_t, f_t = UNITS[target_unit]
    if dim_s != dim_t:
        raise ValueError(f"column {target!r} needs a {dim_t} ({target_unit}) but the source unit "
                         f"{source_unit!r} is a {dim_s}")
    return f_s / f_t


#: Built-in column maps (``--columns preset:NAME``): templates of common export conventions; the TOML file
#: format of :func:`load_column_map` holds the same entries (``docs/lab_logs.md``).
COLUMN_MAP_PRESETS: dict[str, dict] = {
    # canonical names, as vvsteer simulate writes them
    "vvsteer": {"description": "vvsteer's own timeseries.csv (canonical names, SI units)", "columns": {}},
    # a generic export in degrees, km/h and milliseconds with short signal names
    "generic_deg": {
        "description": "generic simulator export: time in ms, angles in deg, rates in deg/s, speed in km/h",
        "columns": {"t_s": "time:ms", "x_m": "pos_x:m", "y_m": "pos_y:m", "psi_rad": "heading:deg",
                    "yaw_rate_rad_s": "yaw_rate:deg_s", "steering_wheel_angle_rad": "steering_angle:deg",
                    "speed_m_s": "speed:km_h"}},
    # vehicle-dynamics style names (ISO 8855 axes), SI except angles in degrees
    "iso8855_deg": {
        "description": "ISO 8855-style names: X, Y [m], Yaw angle [deg], Yaw rate [deg/s], SWA [deg], vx [m/s]",
        "columns": {"t_s": "Time:s", "x_m": "X:m", "y_m": "Y:m", "psi_rad": "YawAngle:deg",
                    "yaw_rate_rad_s": "YawRate:deg_s", "steering_wheel_angle_rad": "SteeringWheelAngle:deg",
                    "speed_m_s": "vx:m_s"}},
}


def load_column_map(path: str | os.PathLike) -> dict:
    """Read a column-map file (TOML or JSON), or a built-in preset ``preset:NAME``.

    The file holds a ``columns`` table of ``target = "source"`` or ``target = "source:unit"`` entries (as
    in ``--columns``) and optionally ``description`` and ``rate_hz`` (sample rate for logs without time)::

        description = "lab A's simulator export"
        rate_hz = 60
        [columns]
        t_s = "time:ms"
        steering_wheel_angle_rad = "SWA:deg"

    Parameters
    ----------
    path : str or os.PathLike
        A ``.toml`` or ``.json`` file, or ``preset:NAME`` (see :data:`COLUMN_MAP_PRESETS`).

    Returns
    -------
    dict
        ``columns`` (validated by :func:`parse_column_map`), ``description``, ``rate_hz`` (or None).

    Raises
    ------
    ValueError
        For a missing or unparsable file, an unknown preset, or bad entries.
    """
    spec = str(path)
    if spec.startswith("preset:"):
        name = spec.split(":", 1)[1]
        if name not in COLUMN_MAP_PRESETS:
            raise ValueError(f"column map preset {name!r} is not known; expected one of {sorted(COLUMN_MAP_PRESETS)}")
        raw = COLUMN_MAP_PRESETS[name]
    else:
        p = Path(path)
        if not p.is_file():
            raise ValueError(f"column-map file {spec!r} does not exist")
        text = p.read_bytes()
        try:
            if p.suffix.lower() == ".toml":
                try:
                    import tomllib
                except ModuleNotFoundError:  # Python 3.10
                    import tomli as tomllib
                raw = tomllib.loads(text.decode("utf-8"))
            elif p.suffix.lower() == ".json":
                import json

                raw = json.loads(text.decode("utf-8"))
            else:
                raise ValueError(f"column-map file {spec!r}: expected a .toml or .json file")
        except ValueError as exc:
            raise ValueError(f"column-map file {spec!r} cannot be parsed: {exc}") from None
    if not isinstance(raw, Mapping) or not isinstance(raw.get("columns", None), Mapping):
        raise ValueError(f"column map {spec!r}: expected a 'columns' table of target = \"source[:unit]\" entries")
    unknown = set(raw) - {"columns", "description", "rate_hz", "name"}
    if unknown:
        raise ValueError(f"column map {spec!r}: unknown keys {sorted(unknown)}; expected columns, description, rate_hz")
    for target, source in raw["columns"].items():
        if not isinstance(source, str):
            raise ValueError(f"column map {spec!r}: entry {target!r} must be a string \"source[:unit]\"")
    rate = raw.get("rate_hz")
    if rate is not None and not (isinstance(rate, (int, float)) and rate > 0):
        raise ValueError(f"column map {spec!r}: rate_hz must be a positive number, got {rate!r}")
    return {"columns": parse_column_map(dict(raw["columns"])), "description": str(raw.get("description", "")),
            "rate_hz": None if rate is None else float(rate)}


def _is_map_file(spec) -> bool:
    if not isinstance(spec, (str, os.PathLike)):
        return False
    s = str(spec)
    return s.startswith("preset:") or (s.lower().endswith((".toml", ".json")) and "=" not in s)


def parse_column_map(spec: str | Mapping[str, str] | None) -> dict[str, str]:
    """Parse a column map ``"target=source,target2=source2:unit"`` (or a dict).

    Parameters
    ----------
    spec : str or Mapping or None
        Comma-separated ``TARGET=SOURCE`` entries, or ``{target: source}``; None or "" for none.

    Returns
    -------
    dict of str to str
        ``{target: source[:unit]}``, targets checked against :data:`CANONICAL_COLUMNS`.

    Raises
    ------
    ValueError
        For an entry without ``=``, an unknown target or an empty source.
    """
    return parse_target_map(spec, CANONICAL_COLUMNS)


def parse_target_map(spec, targets, *, what: str = "column map", kind: str = "lab-log",
                     form: str = "TARGET=SOURCE, e.g. steering_wheel_angle_rad=SWA_deg",
                     empty: str = "has an empty source column name") -> dict[str, str]:
    """Parse ``TARGET=VALUE`` entries whose targets must be names in ``targets`` (a column or unit map).

    Parameters
    ----------
    spec : str or Mapping or None
        Comma-separated ``TARGET=VALUE`` entries (blanks around each part ignored), or ``{target: value}``;
        None or "" for none.
    targets : collection of str
        The allowed targets (e.g. :data:`CANONICAL_COLUMNS`).
    what, kind, form, empty : str
        Words of the error messages: the map's name, what a target is a column of, the expected form
        of an entry, and what is said of an empty value.

    Returns
    -------
    dict of str to str
        ``{target: value}`` in the order given (a repeated target keeps its last value).

    Raises
    ------
    ValueError
        For an entry without ``=``, an unknown target or an empty value.
    """
    if spec is None or spec == "":
        return {}
    if isinstance(spec, Mapping):
        items = list(spec.items())
    else:
        items = []
        for part in str(spec).split(","):
            part = part.strip()
            if not part:
                continue
            if "=" not in part:
                raise ValueError(f"{what} entry {part!r}: expected {form}")
            target, value = (s.strip() for s in part.split("=", 1))
            items.append((target, value))
    out = {}
    for target, value in items:
        if target not in targets:
            raise ValueError(f"{what} target {target!r} is not a {kind} column; expected one of {list(targets)}")
        if not value:
            raise ValueError(f"{what} entry for {target!r} {empty}")
        out[target] = value
    return out


@dataclass(frozen=True)
class LabLog:
    """A validated lab log: SI arrays keyed by canonical column name, plus provenance.

    Built by :func:`read_log`, :func:`log_from_columns` or :func:`validate`; ``log["x_m"]`` gives a
    column (a missing one raises ``ValueError`` naming the columns there are).

    Parameters
    ----------
    columns : dict of str to numpy.ndarray
        Float arrays of equal length N, keyed by canonical column name.
    source : str, optional
        Where the log came from (file name).
    sources : dict of str to str, optional
        Canonical column -> the source column and conversion factor it came from.
    dt_s : float, optional
        Median sample interval Δt [s].
    resampled : bool, optional
        Whether the samples were interpolated onto a uniform grid.
    warnings : tuple of str, optional
        Everything reported while reading (irregular sampling, resampling).
    """

    columns: dict[str, np.ndarray]
    source: str = ""
    sources: dict[str, str] = field(default_factory=dict)
    dt_s: float = float("nan")
    resampled: bool = False
    warnings: tuple[str, ...] = ()

    def __getitem__(self, name: str) -> np.ndarray:
        try:
            return self.columns[name]
        except KeyError:
            raise ValueError(f"log {self.source or '<memory>'} has no column {name!r}; it has "
                             f"{sorted(self.columns)}") from None

    def has(self, name: str) -> bool:
        """Whether the log has column ``name``."""
        return name in self.columns

    @property
    def t_s(self) -> np.ndarray:
        """Sample times t [s]."""
        return self.columns["t_s"]

    @property
    def n_samples(self) -> int:
        """Number of samples N."""
        return int(self.columns["t_s"].size)

    @property
    def duration_s(self) -> float:
        """Duration t[N−1] − t[0] [s]."""
        t = self.columns["t_s"]
        return float(t[-1] - t[0])

    @property
    def rate_hz(self) -> float:
        """Sample rate 1/Δt [Hz]."""
        return 1.0 / self.dt_s

    def to_frame(self):
        """The log as a pandas DataFrame with canonical columns in canonical order."""
        import pandas as pd

        names = [c for c in CANONICAL_COLUMNS if c in self.columns]
        names += sorted(c for c in self.columns if c not in CANONICAL_COLUMNS)
        return pd.DataFrame({c: self.columns[c] for c in names})


# ----------------------------------------------------------------------------------------------- readers

@plausibility.named_read_errors  # empty, header-only and unreadable files: one error naming the file
def _read_table(path: Path) -> dict[str, np.ndarray]:
    """Raw columns of a CSV, parquet or .mat file, as arrays (not yet numeric-checked)."""
    suffix = path.suffix.lower()
    if suffix in (".csv", ".txt"):
        import pandas as pd

        frame = pd.read_csv(path)
        return {str(c): frame[c].to_numpy() for c in frame.columns}
    if suffix in (".parquet", ".pq"):
        import pandas as pd

        frame = pd.read_parquet(path)
        return {str(c): frame[c].to_numpy() for c in frame.columns}
    if suffix == ".mat":
        return read_mat_vectors(path)
    raise ValueError(f"log file {str(path)!r}: unsupported extension {suffix!r}; expected .csv, .parquet or .mat")


def read_mat_vectors(path: str | os.PathLike) -> dict[str, np.ndarray]:
    """Numeric variables of a MATLAB file: vectors become 1-D arrays, scalars 0-d arrays.

    Non-numeric variables (cells, strings; v5 structs) are not read; fields of a v7.3 struct are
    named ``struct.field``.

    Parameters
    ----------
    path : str or os.PathLike
        A ``.mat`` file (v4–v7.2 through scipy, v7.3/HDF5 through ``mat73``).

    Returns
    -------
    dict of str to numpy.ndarray
        Variable name -> 1-D array (vectors) or 0-d array (scalars).

    Raises
    ------
    ValueError
        For an unreadable file or a numeric matrix that is not a vector.
    """
    import scipy.io

    try:
        raw = scipy.io.loadmat(str(path), squeeze_me=False, struct_as_record=True)
    except NotImplementedError:  # v7.3 (HDF5) files
        raw = _read_mat73(path)
    except ValueError as exc:
        raise ValueError(f"{str(path)!r} is not a readable MATLAB file: {exc}") from None
    out = {}
    for name, value in raw.items():
        if name.startswith("__"):
            continue
        if isinstance(value, (list, tuple, str, bytes)):  # cells and strings of a v7.3 file
            continue
        arr = np.asarray(value)
        if arr.dtype.kind not in "biuf":
            continue
        if arr.size == 1:
            out[name] = arr.reshape(())
        elif arr.ndim == 2 and 1 in arr.shape or arr.ndim == 1:
            out[name] = arr.reshape(-1)
        else:
            raise ValueError(f"{str(path)!r}: variable {name!r} has shape {arr.shape}; expected a vector")
    return out


def _read_mat73(path) -> dict:
    """Variables of a MATLAB v7.3 (HDF5) file through ``mat73``; struct fields flattened to ``struct.field``."""
    try:
        import mat73
    except ModuleNotFoundError:  # pragma: no cover - a dependency
        raise ValueError(f"{str(path)!r} is a MATLAB v7.3 file; install mat73 to read it") from None
    try:
        data = mat73.loadmat(str(path), verbose=False)
    except Exception as exc:  # noqa: BLE001 - h5py/mat73 raise many kinds
        raise ValueError(f"{str(path)!r}: cannot read the MATLAB v7.3 file ({type(exc).__name__}: {exc})") from None
    out = {}

    def walk(prefix, obj):
        for k, v in obj.items():
            name = f"{prefix}{k}"
            if isinstance(v, dict):
                walk(name + ".", v)
            else:
                out[name] = v

    walk("", data)
    return out


def _numeric(name: str, values: np.ndarray) -> np.ndarray:
    arr = np.asarray(values)
    if arr.dtype.kind in "biuf":
        return arr.astype(float)
    out = np.empty(arr.size)
    for i, v in enumerate(arr.reshape(-1)):
        try:
            out[i] = float(v)
        except (TypeError, ValueError):
            raise ValueError(f"column {name!r}, row {i}: value {v!r} is not a number") from None
    return out


def read_log(path: str | os.PathLike, columns: str | Mapping[str, str] | None = None, *,
             resample: bool = False, rate_hz: float | None = None, min_samples: int = 3,
             min_duration_s: float = 0.0, irregular_tolerance: float = DEFAULT_IRREGULAR_TOLERANCE) -> LabLog:
    """Read and validate a lab log from CSV, parquet or MATLAB .mat.

    Parameters
    ----------
    path : str or os.PathLike
        A ``.csv``/``.txt``, ``.parquet``/``.pq`` or ``.mat`` file.
    columns : str or Mapping, optional
        Column map (see :func:`parse_column_map`), or a column-map file ``.toml``/``.json`` or
        ``preset:NAME`` (see :func:`load_column_map`); columns already named canonically, or in another
        unit of the same quantity (``steering_wheel_angle_deg``), are found without one.
    resample : bool, optional
        Interpolate irregular samples linearly onto a uniform grid at the median interval.
    rate_hz : float, optional
        Build ``t_s = i/rate_hz`` [s] when the file has no time column (only when asked).
    min_samples : int, optional
        Fewest samples the log must have (default 3).
    min_duration_s : float, optional
        Shortest duration the log must have [s] (default 0).
    irregular_tolerance : float, optional
        Relative deviation of an interval from the median before it counts as irregular (default 0.01).

    Returns
    -------
    LabLog
        The validated log in SI units.

    Raises
    ------
    ValueError
        On the first problem, naming the column and row.

    Examples
    --------
    A simulated drive written as a CSV file whose steering column is in degrees, under a name of its own:

    >>> import tempfile
    >>> from pathlib import Path
    >>> import numpy as np
    >>> from vvsteer import SteeringConfig, simulate
    >>> from vvsteer.io import TIMESERIES_COLUMNS, atomic_write_csv
    >>> from vvsteer.identification.logs import read_log
    >>> ts = simulate(SteeringConfig(n_cones=2), n_runs=1, seed=1, record=True).timeseries[0]
    >>> cols = {c: ts[c] for c in TIMESERIES_COLUMNS if c != "steering_wheel_angle_rad"}
    >>> cols["SWA_deg"] = np.degrees(ts["steering_wheel_angle_rad"])
    >>> tmp = tempfile.TemporaryDirectory()
    >>> path = atomic_write_csv(Path(tmp.name) / "drive.csv", cols)
    >>> log = read_log(path, "steering_wheel_angle_rad=SWA_deg")
    >>> log.n_samples, round(log.dt_s, 3), np.allclose(log["steering_wheel_angle_rad"], ts["steering_wheel_angle_rad"])
    (646, 0.01, True)
    >>> tmp.cleanup()
    """
    path = Path(path)
    if not path.exists():
        raise ValueError(f"log file {str(path)!r} does not exist")
    if _is_map_file(columns):
        cmap = load_column_map(columns)
        columns = cmap["columns"]
        if rate_hz is None:
            rate_hz = cmap["rate_hz"]
        raw = _read_table(path)
        # a map file names the optional columns of its format too; a log without one is fine
        columns = {t: src for t, src in columns.items()
                   if t in REQUIRED_COLUMNS or src in raw or src.rsplit(":", 1)[0] in raw}
    else:
        raw = _read_table(path)
    return log_from_columns(raw, columns, source=str(path), resample=resample, rate_hz=rate_hz,
                            min_samples=min_samples, min_duration_s=min_duration_s,
                            irregular_tolerance=irregular_tolerance)


def log_from_columns(raw: Mapping[str, np.ndarray], columns: str | Mapping[str, str] | None = None, *,
                     source: str = "", resample: bool = False, rate_hz: float | None = None,
                     min_samples: int = 3, min_duration_s: float = 0.0,
                     irregular_tolerance: float = DEFAULT_IRREGULAR_TOLERANCE) -> LabLog:
    """Map, convert and validate raw columns into a :class:`LabLog`.

    Parameters
    ----------
    raw : Mapping of str to array_like
        Source columns ``{name: array}``, e.g. a file's table.
    columns : str or Mapping, optional
        Column map (see :func:`parse_column_map`).
    source : str, optional
        Name of the source, used in messages.
    resample, rate_hz, min_samples, min_duration_s, irregular_tolerance
        As in :func:`read_log`.

    Returns
    -------
    LabLog
        The validated log in SI units.

    Raises
    ------
    ValueError
        For a missing required column or any problem :func:`validate` finds.
    """
    cmap = parse_column_map(columns)
    where = f" in {source}" if source else ""
    selected: dict[str, np.ndarray] = {}
    provenance: dict[str, str] = {}

    def take(target: str, src_spec: str) -> None:
        src, unit = src_spec, None
        if ":" in src_spec and src_spec not in raw:
            src, unit = src_spec.rsplit(":", 1)
            if unit not in UNITS:
                raise ValueError(f"column map {target}={src_spec}: unknown unit {unit!r}; expected one of "
                                 f"{sorted(UNITS)}")
        if src not in raw:
            raise ValueError(f"column map {target}={src_spec}: source column {src!r} not found{where}; "
                             f"available: {sorted(raw)}")
        if unit is None:
            unit = unit_of(src)
        factor = conversion_factor(unit, target)
        selected[target] = _numeric(src, raw[src]).reshape(-1) * factor
        provenance[target] = src if factor == 1.0 else f"{src} x {factor:.12g}"

    for target, src_spec in cmap.items():
        take(target, src_spec)
    for target in CANONICAL_COLUMNS:
        if target in selected:
            continue
        if target in raw:
            take(target, target)
            continue
        # same quantity in another unit of the same dimension, e.g. steering_wheel_angle_deg
        base, t_unit = _base_of(target), unit_of(target)
        for name in raw:
            u = unit_of(name)
            if u is not None and t_unit is not None and _base_of(name) == base and \
                    UNITS[u][0] == UNITS[t_unit][0]:
                take(target, name)
                break

    if "t_s" not in selected and rate_hz is not None:
        if not (rate_hz > 0 and math.isfinite(rate_hz)):
            raise ValueError(f"rate_hz must be a positive number, got {rate_hz!r}")
        lengths = {v.size for v in selected.values()}
        if lengths:
            selected["t_s"] = np.arange(max(lengths)) / float(rate_hz)
            provenance["t_s"] = f"row index / {rate_hz:g} Hz"

    missing = [c for c in REQUIRED_COLUMNS if c not in selected]
    if missing:
        raise ValueError(f"missing required column {missing[0]!r}{where} (all missing: {missing}); available: "
                         f"{sorted(raw)}; map one with --columns {missing[0]}=SOURCE_unit")
    return plausibility.check_log(validate(selected, source=source, sources=provenance, resample=resample,  # units
                                           min_samples=min_samples, min_duration_s=min_duration_s,
                                           irregular_tolerance=irregular_tolerance), rate_hz=rate_hz)


def validate(columns: Mapping[str, np.ndarray], *, source: str = "", sources: Mapping[str, str] | None = None,
             resample: bool = False, min_samples: int = 3, min_duration_s: float = 0.0,
             irregular_tolerance: float = DEFAULT_IRREGULAR_TOLERANCE) -> LabLog:
    """Check canonical SI columns and return a :class:`LabLog`.

    Checks lengths, finite values, strictly increasing time, plausible units (e.g. degrees passed as
    radians), heading jumps, α ≥ 0, and reports (or, with ``resample``, removes) irregular sampling.

    Parameters
    ----------
    columns : Mapping of str to array_like
        Canonical columns in SI units.
    source : str, optional
        Name of the source, used in messages.
    sources : Mapping of str to str, optional
        Provenance of each column (kept in the log).
    resample, min_samples, min_duration_s, irregular_tolerance
        As in :func:`read_log`.

    Returns
    -------
    LabLog
        The validated log.

    Raises
    ------
    ValueError
        On the first problem, naming the column and row.
    """
    where = f" in {source}" if source else ""
    cols = {k: np.asarray(v, dtype=float).reshape(-1) for k, v in columns.items()}
    for c in REQUIRED_COLUMNS:
        if c not in cols:
            raise ValueError(f"missing required column {c!r}{where}")
    n = cols["t_s"].size
    for c, v in cols.items():
        if v.size != n:
            raise ValueError(f"column {c!r}{where} has {v.size} rows but t_s has {n}")
    for c in CANONICAL_COLUMNS:
        if c not in cols:
            continue
        bad = np.flatnonzero(~np.isfinite(cols[c]))
        if bad.size:
            raise ValueError(f"column {c!r}{where}, row {bad[0]}: value {cols[c][bad[0]]} is not finite "
                             f"({bad.size} non-finite rows); fill or cut the log first")
    if n < max(min_samples, 2):
        raise ValueError(f"log{where} is too short: {n} samples, need at least {max(min_samples, 2)}")
    t = cols["t_s"]
    dt = np.diff(t)
    bad = np.flatnonzero(dt <= 0)
    if bad.size:
        i = bad[0] + 1
        kind = "duplicated" if dt[bad[0]] == 0 else "decreases"
        raise ValueError(f"column 't_s'{where}, row {i}: time {kind} (t[{i - 1}] = {t[i - 1]!r}, t[{i}] = "
                         f"{t[i]!r}); time must increase strictly")
    duration = float(t[-1] - t[0])
    if duration < min_duration_s:
        raise ValueError(f"log{where} is too short: {duration:.3f} s, need at least {min_duration_s:.3f} s")
    dt_med = float(np.median(dt))
    if dt_med > MAX_SAMPLE_INTERVAL_S:
        raise ValueError(f"column 't_s'{where}: median sample interval {dt_med:g} s is implausible for a driving "
                         f"log (milliseconds passed as seconds? map t_s=SOURCE_ms)")
    _check_limits(cols, SUSPICIOUS_LIMITS, where, lambda c: f"map it with the unit suffix, e.g. {c}={_base_of(c)}_deg")
    jumps = np.flatnonzero(np.abs(np.diff(cols["psi_rad"])) > PSI_JUMP_RAD)
    if jumps.size:
        i = jumps[0] + 1
        raise ValueError(f"column 'psi_rad'{where}, row {i}: heading jumps by "
                         f"{cols['psi_rad'][i] - cols['psi_rad'][i - 1]:.3f} rad in one sample (wrapped "
                         f"angle? unwrap it first, or degrees passed as radians)")
    if "alpha" in cols:
        bad = np.flatnonzero(cols["alpha"] < 0)
        if bad.size:
            raise ValueError(f"column 'alpha'{where}, row {bad[0]}: motion scaling {cols['alpha'][bad[0]]} < 0")

    messages: list[str] = []
    dev = np.abs(dt - dt_med) / dt_med
    irregular = np.flatnonzero(dev > irregular_tolerance)
    resampled = False
    if irregular.size:
        j = irregular[np.argmax(dev[irregular])]
        msg = (f"irregular sampling{where}: {irregular.size} of {dt.size} intervals differ from the median "
               f"{dt_med * 1e3:.4g} ms by more than {irregular_tolerance:.0%}; largest at row {j + 1}: "
               f"{dt[j] * 1e3:.4g} ms ({dev[j]:.1%} off)")
        if resample:
            t_new = t[0] + dt_med * np.arange(int(math.floor(duration / dt_med + 1e-9)) + 1)
            cols = {c: np.interp(t_new, t, v) for c, v in cols.items()}
            cols["t_s"] = t_new
            msg += f"; resampled linearly to {t_new.size} samples at {1 / dt_med:.6g} Hz (resample=True)"
            resampled = True
        else:
            msg += "; pass resample=True (--resample) to interpolate onto a uniform grid"
        warnings.warn(msg, stacklevel=3)
        messages.append(msg)
    return LabLog(columns=cols, source=source, sources=dict(sources or {}), dt_s=dt_med, resampled=resampled,
                  warnings=tuple(messages))


def write_log(log: LabLog, path: str | os.PathLike) -> Path:
    """Write a log as CSV or parquet (by extension), atomically (temporary file + ``os.replace``).

    Parameters
    ----------
    log : LabLog
        The log.
    path : str or os.PathLike
        A ``.csv``, ``.parquet`` or ``.pq`` file name.

    Returns
    -------
    pathlib.Path
        The path written.
    """
    path = Path(path)
    frame = log.to_frame()
    suffix = path.suffix.lower()
    if suffix not in (".csv", ".parquet", ".pq"):
        raise ValueError(f"output {str(path)!r}: expected a .csv or .parquet file name")
    if suffix == ".csv":
        data = frame.to_csv(index=False, float_format="%.17g").encode("utf-8")
    else:
        buf = io.BytesIO()
        frame.to_parquet(buf, index=False)
        data = buf.getvalue()
    return atomic_write_bytes(path, data)
