"""Recorded platform motion as the vestibular stimulus (instead of the built-in motion cueing).

A motion-cueing engineer records what the platform did: its yaw rate ω_p (rad/s) and the lateral
specific force felt in the cab f_y (m/s², translation plus g·sin of any tilt). ``simulate(config, ...,
motion=read_motion(FILE))`` (``vvsteer simulate --motion FILE``) then feeds that recording to the
driver's vestibular channel in place of the built-in cueing of ``config.cueing`` (docs/motion_cueing.md):

* yaw: ω̂_ves = S(ω_p) + ν_ves, with S the canal dynamics when ``kalman.scc`` is set (else 1); the
  recording already holds the motion gain, so α is not applied again, but mechanism (B)
  (``vestibular_rescaling``) still divides by the run's α, the gain the driver believes in;
* lateral (only read with the Kalman estimator's otolith channel): the otoliths sense the recorded
  f_y; the built-in translational washout and tilt coordination are not run (``tilt_rad`` is NaN in
  the time series where tilt coordination would have run).

**Open-loop semantics.** The recording is indexed by time from the start of the run: step i reads
the sample at t = iΔt, whatever the driver steers in this run (the platform does not respond to it).
A recording sampled at Δt from t = 0 is used sample by sample; any other is interpolated linearly onto
the grid iΔt. A recording shorter than a nominal run of the track is refused before any run, and a
run that goes on past the end of the recording makes the batch fail with an error naming the run:
nothing is extrapolated, padded or repeated.

Files are read like lab logs (``vvsteer.identification.logs``; docs/lab_logs.md): CSV, parquet or
MATLAB .mat, nothing executed; a column map ``target=source`` renames a column, the source name's
unit suffix (or ``units``) gives its unit (``yaw_rate_rad_s=platform_yaw_deg_s``, ``f_y_m_s2=ay_g``),
and every problem is a ``ValueError`` naming the column and the first offending row.
"""
from __future__ import annotations

import math
import os
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..identification.logs import (
    _check_limits,
    _unit_suffix,
    _without_unit,
    parse_target_map,
)

__all__ = ["MOTION_COLUMNS", "MOTION_LIMITS", "MOTION_UNITS", "RecordedMotion", "canal_channel", "cued_motion",
           "motion_from_columns", "read_motion"]

#: Columns of a recording: time (s from the run's start), platform yaw rate ω_p, felt lateral specific force f_y.
MOTION_COLUMNS = ("t_s", "yaw_rate_rad_s", "f_y_m_s2")
#: Standard gravity (m/s²), for specific forces recorded in g.
G0_M_S2 = 9.80665
#: Unit suffix -> (dimension, factor to SI): the lab-log units and accelerations.
MOTION_UNITS: dict = {}  # filled below from ``logs.UNITS``
#: |value| in SI beyond which a column is almost certainly in the wrong unit.
MOTION_LIMITS = {"yaw_rate_rad_s": (5.0, "deg/s passed as rad/s?"),
                 "f_y_m_s2": (50.0, "a unit mix-up (mm/s² or cm/s²)?")}
#: Relative deviation of a sample time from iΔt below which the recording is used sample by sample.
GRID_TOLERANCE = 1e-6


def _units() -> dict:
    from ..identification.logs import UNITS

    units = dict(UNITS)
    units.update({"m_s2": ("acceleration", 1.0), "g": ("acceleration", G0_M_S2)})
    return units


MOTION_UNITS.update(_units())
_SUFFIXES = sorted(MOTION_UNITS, key=len, reverse=True)


def _unit_of(name: str):
    return _unit_suffix(name, _SUFFIXES)


def _base_of(name: str) -> str:
    return _without_unit(name, _unit_of(name))


def _factor(unit, target: str) -> float:
    t_unit = _unit_of(target)
    if unit is None:
        return 1.0
    if unit not in MOTION_UNITS:
        raise ValueError(f"unknown unit {unit!r} for column {target!r}; expected one of {sorted(MOTION_UNITS)}")
    (dim_s, f_s), (dim_t, f_t) = MOTION_UNITS[unit], MOTION_UNITS[t_unit]
    if dim_s != dim_t:
        raise ValueError(f"column {target!r} needs a {dim_t} ({t_unit}) but the source unit {unit!r} is a {dim_s}")
    return f_s / f_t


def _mapping(spec, what: str) -> dict:
    """``"a=b,c=d"`` or a mapping -> dict, targets checked against MOTION_COLUMNS."""
    if isinstance(spec, Mapping):
        spec = {str(k).strip(): str(v).strip() for k, v in spec.items()}
    example = "yaw_rate_rad_s=platform_yaw_deg_s" if what == "column map" else "f_y_m_s2=g"
    return parse_target_map(spec, MOTION_COLUMNS, what=what, kind="recorded-motion",
                            form=f"TARGET=VALUE, e.g. {example}", empty="is empty")


@dataclass(frozen=True, eq=False)
class RecordedMotion:
    """A validated recording of platform motion (SI units), the vestibular stimulus of a run.

    Parameters
    ----------
    t_s : array_like
        Sample times t (s from the start of the run), strictly increasing, the first at t ≤ 0.
    yaw_rate_rad_s : array_like
        Platform yaw rate ω_p (rad/s), the motion gain α included.
    f_y_m_s2 : array_like, optional
        Lateral specific force felt in the cab f_y (m/s²); None if not recorded (then only
        configurations without the otolith channel can use the recording).
    source : str, optional
        Where the recording came from (for messages).

    Raises
    ------
    ValueError
        For unequal lengths, fewer than 2 samples, non-finite values, time not strictly increasing,
        a first sample after t = 0 or implausible magnitudes, naming the column and first row.
    """

    t_s: np.ndarray
    yaw_rate_rad_s: np.ndarray
    f_y_m_s2: np.ndarray | None = None
    source: str = ""

    def __post_init__(self):
        where = self.where
        cols = {"t_s": self.t_s, "yaw_rate_rad_s": self.yaw_rate_rad_s}
        if self.f_y_m_s2 is not None:
            cols["f_y_m_s2"] = self.f_y_m_s2
        arrays = {}
        for name, v in cols.items():
            a = np.array(v, dtype=float)
            if a.ndim != 1:
                raise ValueError(f"column {name!r}{where}: expected a 1-D array, got shape {a.shape}")
            a.setflags(write=False)
            arrays[name] = a
        n = arrays["t_s"].size
        for name, a in arrays.items():
            if a.size != n:
                raise ValueError(f"column {name!r}{where} has {a.size} rows but t_s has {n}")
            bad = np.flatnonzero(~np.isfinite(a))
            if bad.size:
                raise ValueError(f"column {name!r}{where}, row {bad[0]}: value {a[bad[0]]} is not finite "
                                 f"({bad.size} non-finite rows)")
        if n < 2:
            raise ValueError(f"recorded motion{where} is too short: {n} samples, need at least 2")
        t = arrays["t_s"]
        bad = np.flatnonzero(np.diff(t) <= 0)
        if bad.size:
            i = bad[0] + 1
            raise ValueError(f"column 't_s'{where}, row {i}: time does not increase (t[{i - 1}] = {t[i - 1]!r}, "
                             f"t[{i}] = {t[i]!r}); time must increase strictly")
        if t[0] > GRID_TOLERANCE * float(np.median(np.diff(t))):
            raise ValueError(f"column 't_s'{where}, row 0: the recording starts at t = {t[0]:.6g} s, after the run's "
                             "start (t = 0); give times from the start of the run (read_motion shifts them)")
        _check_limits(arrays, MOTION_LIMITS, where, lambda name: "give the unit, e.g. "
                      f"{name}={_base_of(name)}_{'deg_s' if name.startswith('yaw') else 'g'}")
        for name, a in arrays.items():
            object.__setattr__(self, name, a)

    @property
    def where(self) -> str:
        """`` in SOURCE`` for messages (empty without a source)."""
        return f" in {self.source}" if self.source else ""

    @property
    def n_samples(self) -> int:
        """Number of samples N."""
        return int(self.t_s.size)

    @property
    def duration_s(self) -> float:
        """Last sample time t[N−1] (s from the start of the run)."""
        return float(self.t_s[-1])

    def on_grid(self, dt_s: float) -> tuple[np.ndarray, np.ndarray]:
        """The recording at the simulation's steps t = iΔt, i = 0 … up to its end.

        Parameters
        ----------
        dt_s : float
            Time step Δt (s).

        Returns
        -------
        yaw_rate_rad_s, f_y_m_s2 : ndarray
            ω_p and f_y at the steps (the samples themselves when the recording is sampled at Δt
            from t = 0, else linear interpolation; f_y is 0 when not recorded).
        """
        t = self.t_s
        k = np.arange(t.size)
        fy = self.f_y_m_s2 if self.f_y_m_s2 is not None else np.zeros(t.size)
        if np.all(np.abs(t - k * dt_s) <= GRID_TOLERANCE * dt_s):
            return self.yaw_rate_rad_s.copy(), np.array(fy, float)
        n = int(math.floor(t[-1] / dt_s + GRID_TOLERANCE)) + 1
        grid = np.arange(n) * dt_s
        return np.interp(grid, t, self.yaw_rate_rad_s), np.interp(grid, t, fy)

    def to_frame(self):
        """The recording as a pandas DataFrame (columns ``MOTION_COLUMNS``)."""
        import pandas as pd

        cols = {"t_s": self.t_s, "yaw_rate_rad_s": self.yaw_rate_rad_s}
        if self.f_y_m_s2 is not None:
            cols["f_y_m_s2"] = self.f_y_m_s2
        return pd.DataFrame(cols)


def motion_from_columns(raw: Mapping, columns=None, units=None, *, source: str = "",
                        time_offset_s: float | None = None, rate_hz: float | None = None) -> RecordedMotion:
    """Map, convert and validate raw columns into a :class:`RecordedMotion`.

    Parameters
    ----------
    raw : Mapping of str to array_like
        Source columns ``{name: array}``.
    columns : str or Mapping, optional
        Column map ``"yaw_rate_rad_s=SOURCE,f_y_m_s2=SOURCE,t_s=SOURCE"``; columns named canonically,
        or with another unit of the same quantity (``yaw_rate_deg_s``, ``f_y_g``), are found without one.
    units : str or Mapping, optional
        Units of source columns whose names carry none, by target (``"yaw_rate_rad_s=deg_s,f_y_m_s2=g"``).
    source : str, optional
        Name of the source, used in messages.
    time_offset_s : float, optional
        Recording time of the run's start (s, in the time column's unit after conversion); default the
        first sample's time.
    rate_hz : float, optional
        Build t = i/rate_hz (s) when there is no time column (only when asked).

    Returns
    -------
    RecordedMotion
    """
    from ..identification.logs import _numeric

    cmap, umap = _mapping(columns, "column map"), _mapping(units, "units")
    where = f" in {source}" if source else ""
    out = {}
    for target in MOTION_COLUMNS:
        src = cmap.get(target)
        if src is None:
            if target in raw:
                src = target
            else:
                matches = [name for name in raw if _unit_of(name) is not None and _base_of(name) == _base_of(target)
                           and MOTION_UNITS[_unit_of(name)][0] == MOTION_UNITS[_unit_of(target)][0]]
                src = matches[0] if matches else None
        elif src not in raw:
            raise ValueError(f"column map {target}={src}: source column {src!r} not found{where}; "
                             f"available: {sorted(raw)}")
        if src is None:
            continue
        unit = umap.get(target, _unit_of(src))
        out[target] = _numeric(src, np.asarray(raw[src])).reshape(-1) * _factor(unit, target)
    if "t_s" not in out and rate_hz is not None:
        if not (rate_hz > 0 and math.isfinite(rate_hz)):
            raise ValueError(f"rate_hz must be a positive number, got {rate_hz!r}")
        if "yaw_rate_rad_s" in out:
            out["t_s"] = np.arange(out["yaw_rate_rad_s"].size) / float(rate_hz)
    for target in ("t_s", "yaw_rate_rad_s"):
        if target not in out:
            raise ValueError(f"missing recorded-motion column {target!r}{where}; available: {sorted(raw)}; map one "
                             f"with columns='{target}=SOURCE_unit'")
    t = out["t_s"]
    if t.size:
        t = t - (float(t[0]) if time_offset_s is None else float(time_offset_s))
    return RecordedMotion(t, out["yaw_rate_rad_s"], out.get("f_y_m_s2"), source=source)


def read_motion(path: str | os.PathLike, columns=None, units=None, *, time_offset_s: float | None = None,
                rate_hz: float | None = None) -> RecordedMotion:
    """Read and validate recorded platform motion from CSV, parquet or MATLAB .mat.

    Parameters
    ----------
    path : str or os.PathLike
        A ``.csv``/``.txt``, ``.parquet``/``.pq`` or ``.mat`` file (read as lab logs are).
    columns, units, time_offset_s, rate_hz
        As in :func:`motion_from_columns`.

    Returns
    -------
    RecordedMotion
        ω_p (rad/s), f_y (m/s²) against t (s from the run's start).

    Examples
    --------
    >>> from vvsteer.model.motion import read_motion
    >>> m = read_motion("platform.csv", "yaw_rate_rad_s=yaw_deg_s,f_y_m_s2=ay:g")  # doctest: +SKIP
    """
    from ..identification.logs import _read_table

    path = Path(path)
    if not path.exists():
        raise ValueError(f"recorded-motion file {str(path)!r} does not exist")
    cmap = _mapping(columns, "column map")
    umap = dict(_mapping(units, "units"))
    for target, src in list(cmap.items()):  # "source:unit" as in the lab logs' column maps
        if ":" in src:
            cmap[target], umap[target] = src.rsplit(":", 1)
    return motion_from_columns(_read_table(path), cmap, umap, source=str(path), time_offset_s=time_offset_s,
                               rate_hz=rate_hz)


def canal_channel(config):
    """The yaw filter of a recorded-motion run: the canal dynamics S(z) alone (no washout).

    Parameters
    ----------
    config : SteeringConfig

    Returns
    -------
    tuple of ndarray
        (A, B, C, D) as ``cueing.vestibular_channel`` returns them (empty for S = 1).
    """
    from .cueing import _IDENTITY, _ss_arrays, scc_discrete_system

    scc = scc_discrete_system(config)
    return _IDENTITY if scc is None else _ss_arrays(scc)


def _washout_channel(config):
    """(A, B, C, D) of the built-in yaw washout W(z) alone (unit gain), as the engine applies it."""
    from .cueing import (
        _IDENTITY,
        _ss_arrays,
        cueing_options,
        scc_discrete_system,
        vestibular_channel,
        yaw_washout_discrete,
    )

    if not config.cueing:
        return _IDENTITY
    if scc_discrete_system(config) is None:
        return vestibular_channel(config)  # the engine's own filter (the washout, or scaling)
    opts = cueing_options(config.cueing)
    if opts["kind"] != "washout":
        return _IDENTITY
    return _ss_arrays(yaw_washout_discrete(opts["washout_break_hz"], opts["washout_order"], config.dt_s))


def cued_motion(timeseries: Mapping, config, alpha: float | None = None, source: str = "") -> RecordedMotion:
    """The built-in cueing's platform motion in a simulated run: α·W(r) and the cued f_y.

    Feeding it back (``simulate(config, ..., motion=cued_motion(ts, config))``) reproduces the run
    (bit for bit without canal dynamics), which checks the recorded-motion path against the built-in
    cueing; it also gives the motion a platform would have to make.

    Parameters
    ----------
    timeseries : Mapping
        A recorded run (``SimulationResult.timeseries[j]``): ``t_s``, ``yaw_rate_rad_s`` (r) and
        ``f_y_cued_m_s2``.
    config : SteeringConfig
        The run's model (its ``cueing``, ``dt_s``).
    alpha : float, optional
        The run's motion gain α (default ``config.alpha``).
    source : str, optional
        Name for messages.

    Returns
    -------
    RecordedMotion
    """
    from .engine.scalar import filter_series

    alpha = config.alpha if alpha is None else float(alpha)
    r = np.ascontiguousarray(timeseries["yaw_rate_rad_s"], float)
    A, B, C, D = _washout_channel(config)
    yaw = alpha * filter_series(r, A, B, C, D[0])
    return RecordedMotion(np.asarray(timeseries["t_s"], float), yaw,
                          np.asarray(timeseries["f_y_cued_m_s2"], float), source=source or "cued_motion")
