"""Unit sanity of lab logs and steering signals: values that are valid numbers but almost certainly in
the wrong unit give a ``ValueError`` (or a ``UnitWarning``) naming the column and the likely unit.

Checks (``docs/lab_logs.md``; nominal values of the paper's task: v = 70 km/h, slalom amplitude 3 m):

- positions against the speed: the speed implied by (x, y) is compared with the speed column, or with
  road speeds, and with the desired path y* when logged, so x/y in cm or mm are named;
- the steering-wheel angle against the yaw rate: a car's steady yaw gain is r/δ_sw ≈ v/(L·i_s) with
  L·i_s ≈ 38 m (the paper's fitted vehicle: 0.51 s⁻¹ at 19.4 m/s), so degrees stored in a ``_rad``
  column (57× too large) are named; and in the reversal rate, where the steering alone is given,
  an angle beyond 1 rad whose reversal rate would change if it were in degrees;
- the time base against a declared sample rate (time in ms named), and sample rates below 1 Hz;
- readers: empty, header-only and unreadable files give a one-line error naming the file;
- constant steering: a warning that any fit's VAF would be undefined.
"""
from __future__ import annotations

import functools
import math
import warnings
from pathlib import Path

import numpy as np

__all__ = ["MIN_RATE_HZ", "STEER_YAW_LENGTH_M", "UnitWarning", "check_log", "check_positions", "check_rate_hz",
           "check_steering_vs_yaw", "check_time_base", "named_read_errors", "warn_if_degrees_as_radians"]

#: L·i_s [m]: wheelbase times steering ratio of the nominal car; r/δ_sw ≈ v/STEER_YAW_LENGTH_M (steady state).
STEER_YAW_LENGTH_M = 38.0
#: Lowest plausible sample rate of a steering log [Hz].
MIN_RATE_HZ = 1.0
#: Highest plausible road speed [m/s] (as in ``logs.SUSPICIOUS_LIMITS``).
MAX_SPEED_M_S = 100.0
#: Nominal speed when a log has none [m/s] (70 km/h, the paper's task).
NOMINAL_SPEED_M_S = 70.0 / 3.6


class UnitWarning(UserWarning):
    """A value that is probably in another unit than its column says (the message names the unit)."""


def _where(source: str) -> str:
    return f" in {source}" if source else ""


def _factor_name(ratio: float, names: dict) -> str | None:
    """The unit whose factor ``ratio`` is within a factor 3 of (``names``: factor → text)."""
    for factor, text in names.items():
        if factor / 3 <= ratio <= factor * 3:
            return text
    return None


def check_rate_hz(rate_hz, name: str = "rate_hz") -> float:
    """A declared sample rate, checked: positive, finite and at least ``MIN_RATE_HZ``.

    Parameters
    ----------
    rate_hz : float
        Sample rate f_s [Hz].
    name : str
        How the rate is named in the message (e.g. ``--rate-hz``).

    Returns
    -------
    float

    Raises
    ------
    ValueError
        Naming the rate; below 1 Hz the message suggests time in milliseconds.
    """
    if isinstance(rate_hz, (bool, np.bool_)) or not isinstance(rate_hz, (int, float, np.integer, np.floating)) \
            or not math.isfinite(rate_hz) or rate_hz <= 0:
        raise ValueError(f"{name} must be a positive finite number of samples per second, got {rate_hz!r}")
    if rate_hz < MIN_RATE_HZ:
        raise ValueError(f"{name}={float(rate_hz):g} Hz is implausibly low for a steering signal (at least "
                         f"{MIN_RATE_HZ:g} Hz); time in ms instead of s? That would be {1000 * rate_hz:g} Hz")
    return float(rate_hz)


def check_time_base(t_s: np.ndarray, rate_hz=None, source: str = "") -> None:
    """The time column against a declared sample rate.

    Parameters
    ----------
    t_s : numpy.ndarray
        Time [s], strictly increasing.
    rate_hz : float, optional
        Declared sample rate [Hz] (``--rate-hz``); None: nothing to compare.
    source : str
        Name of the log, for messages.

    Raises
    ------
    ValueError
        For a bad rate, or a time column whose rate differs from it (1000×: time in ms).
    """
    if rate_hz is None:
        return
    rate = check_rate_hz(rate_hz)
    dt = np.diff(np.asarray(t_s, float))
    if dt.size == 0 or not np.all(dt > 0):
        return  # the log's own checks name this
    t_rate = 1.0 / float(np.median(dt))
    if abs(t_rate / rate - 1.0) <= 0.05:
        return
    unit = _factor_name(rate / t_rate, {1000.0: "milliseconds (map t_s=SOURCE_ms)"})
    hint = f"; the time column is probably in {unit}" if unit else ""
    raise ValueError(f"column 't_s'{_where(source)}: samples at {t_rate:.6g} Hz, but the declared rate is "
                     f"{rate:g} Hz{hint}")


def check_positions(cols: dict, source: str = "", path_amplitude_m: float | None = None) -> None:
    """Positions against the speed and the desired path: x/y in cm or mm are an error naming the unit.

    Parameters
    ----------
    cols : dict
        Canonical SI columns (``t_s``, ``x_m``, ``y_m``; ``speed_m_s``, ``y_target_m`` if logged).
    source : str
        Name of the log.
    path_amplitude_m : float, optional
        The manoeuvre's lateral amplitude A [m] (e.g. ``SteeringConfig.path_amplitude_m``).

    Raises
    ------
    ValueError
        Naming the columns and the likely unit.
    """
    t, x, y = (np.asarray(cols[c], float) for c in ("t_s", "x_m", "y_m"))
    dt = np.diff(t)
    if dt.size < 2 or not np.all(dt > 0):
        return
    v_pos = float(np.median(np.hypot(np.diff(x), np.diff(y)) / dt))
    units = {100.0: "cm (map x_m=SOURCE_cm, y_m=SOURCE_cm)", 1000.0: "mm (map x_m=SOURCE_mm, y_m=SOURCE_mm)",
             1e-3: "km, or time in ms (map t_s=SOURCE_ms)"}
    if "speed_m_s" in cols:
        v_col = float(np.median(np.abs(np.asarray(cols["speed_m_s"], float))))
        if v_col > 1.0 and v_pos > 0:
            ratio = v_pos / v_col
            unit = _factor_name(ratio, units)
            if unit is not None and not 0.5 <= ratio <= 2.0:
                raise ValueError(f"columns 'x_m'/'y_m'{_where(source)}: the positions move at {v_pos:.4g} m/s but "
                                 f"speed_m_s is {v_col:.4g} m/s ({ratio:.3g}x); positions in {unit}?")
    elif v_pos > MAX_SPEED_M_S:
        unit = _factor_name(v_pos / NOMINAL_SPEED_M_S, units) or "cm or mm"
        raise ValueError(f"columns 'x_m'/'y_m'{_where(source)}: the positions move at {v_pos:.4g} m/s, beyond "
                         f"any road speed (<= {MAX_SPEED_M_S:g} m/s); positions in {unit}?")
    if "y_target_m" in cols:  # y follows y* closely: its scale against y* names the unit
        yt = np.asarray(cols["y_target_m"], float)
        if np.ptp(yt) > 0.5 and np.std(y) > 0 and np.corrcoef(y, yt)[0, 1] > 0.9:
            scale = float(np.dot(y - y.mean(), yt - yt.mean()) / np.dot(yt - yt.mean(), yt - yt.mean()))
            unit = _factor_name(scale, {100.0: "cm (map y_m=SOURCE_cm)", 1000.0: "mm (map y_m=SOURCE_mm)"})
            if unit is not None:
                raise ValueError(f"column 'y_m'{_where(source)}: y follows y_target_m at {scale:.3g}x its scale; "
                                 f"y in {unit}?")
    if path_amplitude_m:
        ratio = float(np.ptp(y)) / (2 * path_amplitude_m)
        unit = _factor_name(ratio, {100.0: "cm (map y_m=SOURCE_cm)", 1000.0: "mm (map y_m=SOURCE_mm)"})
        if unit is not None:
            raise ValueError(f"column 'y_m'{_where(source)}: lateral range {np.ptp(y):.4g} m is {ratio:.3g}x the "
                             f"manoeuvre's 2A = {2 * path_amplitude_m:g} m; y in {unit}?")


def check_steering_vs_yaw(cols: dict, source: str = "") -> str | None:
    """The steering-wheel angle against the yaw rate (r/δ_sw ≈ v/(L·i_s), ``STEER_YAW_LENGTH_M``).

    Parameters
    ----------
    cols : dict
        Canonical SI columns (``steering_wheel_angle_rad``, ``yaw_rate_rad_s``; speed from ``speed_m_s``
        or the positions).
    source : str
        Name of the log.

    Returns
    -------
    str or None
        A warning (a road-wheel angle, or a vehicle far from the nominal one), or None.

    Raises
    ------
    ValueError
        When the gain is 57× off: degrees stored in a ``_rad`` column, or radians converted twice.
    """
    d = np.asarray(cols["steering_wheel_angle_rad"], float)
    r = np.asarray(cols["yaw_rate_rad_s"], float)
    d_rms, r_rms = float(np.sqrt(np.mean((d - d.mean()) ** 2))), float(np.sqrt(np.mean((r - r.mean()) ** 2)))
    if d_rms < 1e-4 or r_rms < 5e-3:  # a straight drive: the gain is not measurable
        return None
    if "speed_m_s" in cols:
        v = float(np.median(np.abs(np.asarray(cols["speed_m_s"], float))))
    else:
        dt = np.diff(np.asarray(cols["t_s"], float))
        v = float(np.median(np.hypot(np.diff(cols["x_m"]), np.diff(cols["y_m"])) / dt)) if dt.size else 0.0
    if not 1.0 < v <= MAX_SPEED_M_S:
        v = NOMINAL_SPEED_M_S
    ratio = (r_rms / d_rms) / (v / STEER_YAW_LENGTH_M)
    where = _where(source)
    if ratio < 1 / 15:
        raise ValueError(f"column 'steering_wheel_angle_rad'{where}: the steering is {1 / ratio:.3g}x larger than "
                         f"the yaw rate implies (r/δ ≈ v/{STEER_YAW_LENGTH_M:g} m); degrees stored as radians? "
                         f"name the source column *_deg (e.g. steering_wheel_angle_rad=SWA_deg)")
    if ratio > 30:
        raise ValueError(f"column 'steering_wheel_angle_rad'{where}: the steering is {ratio:.3g}x smaller than the "
                         f"yaw rate implies (r/δ ≈ v/{STEER_YAW_LENGTH_M:g} m); radians converted as degrees (a "
                         f"*_deg name on a radian column)?")
    if ratio > 6:
        return (f"column 'steering_wheel_angle_rad'{where}: the steering is {ratio:.3g}x smaller than a car's "
                f"steering wheel would be for this yaw rate; a road-wheel angle instead of the steering-wheel angle?")
    return None


def check_log(log, rate_hz=None, path_amplitude_m: float | None = None):
    """Unit sanity of a validated lab log (called by ``logs.log_from_columns``).

    Parameters
    ----------
    log : LabLog
        A log that passed ``logs.validate``.
    rate_hz : float, optional
        The declared sample rate (``--rate-hz``), checked against the time column.
    path_amplitude_m : float, optional
        The manoeuvre's lateral amplitude A [m].

    Returns
    -------
    LabLog
        ``log`` itself; doubtful but possible values are issued as a ``UnitWarning`` (``log.warnings``
        keeps the sampling's own messages, which the fits read).

    Raises
    ------
    ValueError
        Naming the column and the likely unit (positions, steering, time base).
    """
    cols, source = log.columns, log.source
    if rate_hz is not None:
        check_rate_hz(rate_hz)
        if not str(log.sources.get("t_s", "")).startswith("row index"):
            check_time_base(cols["t_s"], rate_hz, source)
    check_positions(cols, source, path_amplitude_m)
    messages = [check_steering_vs_yaw(cols, source)]
    d = np.asarray(cols["steering_wheel_angle_rad"], float)
    if d.size and np.ptp(d) == 0:
        messages.append(f"column 'steering_wheel_angle_rad'{_where(source)} is constant ({d[0]:g} rad): a fit's "
                        f"VAF is undefined (no steering variance to explain)")
    for m in messages:
        if m:
            warnings.warn(m, UnitWarning, stacklevel=3)
    return log


def warn_if_degrees_as_radians(angle_rad: np.ndarray, rate_per_min: float, recompute) -> None:
    """In the reversal rate: warn when an angle beyond 1 rad (57°) would give another rate if in degrees.

    Parameters
    ----------
    angle_rad : numpy.ndarray
        The steering-wheel angle as given [rad].
    rate_per_min : float
        Its reversal rate [1/min].
    recompute : callable
        ``recompute(angle)`` → the reversal rate of another angle signal with the same settings.
    """
    peak = float(np.max(np.abs(angle_rad))) if angle_rad.size else 0.0
    if not 1.0 < peak <= 20.0:
        return
    alt = float(recompute(np.radians(angle_rad)))
    if alt != rate_per_min:
        warnings.warn(f"steering angle reaches {peak:.3g} rad ({math.degrees(peak):.0f} deg): if the values are "
                      f"degrees ({peak:.3g} deg), the reversal rate is {alt:.2f}/min, not {rate_per_min:.2f}/min; "
                      f"name the column *_deg (or pass --unit deg)", UnitWarning, stacklevel=3)


def named_read_errors(reader):
    """Decorate a table reader ``reader(path) -> {column: array}``: any failure, an empty file, no columns
    or no data rows become one ``ValueError`` naming the file and what was expected."""

    @functools.wraps(reader)
    def wrapped(path):
        path = Path(path)
        kind = {".csv": "CSV", ".txt": "CSV", ".mat": "MATLAB .mat", ".parquet": "parquet", ".pq": "parquet"}.get(
            path.suffix.lower(), path.suffix)
        expected = ("a table with a header row of column names and numeric data rows" if kind == "CSV" else
                    "equal-length numeric vectors" if kind == "MATLAB .mat" else "a table of numeric columns")
        if path.is_dir():
            raise ValueError(f"log file {str(path)!r} is a directory; expected a {kind} file")
        try:
            size = path.stat().st_size
        except OSError as exc:
            raise ValueError(f"log file {str(path)!r} cannot be read ({exc.strerror or exc})") from None
        if size == 0:
            raise ValueError(f"log file {str(path)!r} is empty; expected {expected}")
        try:
            raw = reader(path)
        except ValueError as exc:
            if str(path) in str(exc):
                raise
            raise ValueError(f"log file {str(path)!r} is not a readable {kind} file ({_one_line(exc)}); "
                             f"expected {expected}") from None
        except Exception as exc:  # parser, decoding, permission and format errors of the readers
            raise ValueError(f"log file {str(path)!r} is not a readable {kind} file ({type(exc).__name__}: "
                             f"{_one_line(exc)}); expected {expected}") from None
        if not raw:
            raise ValueError(f"log file {str(path)!r} has no columns; expected {expected}")
        if all(np.size(v) == 0 for v in raw.values()):
            raise ValueError(f"log file {str(path)!r} has a header ({len(raw)} columns) but no data rows")
        return raw

    return wrapped


def _one_line(exc: BaseException) -> str:
    text = " ".join(str(exc).split())
    return text[:200] + ("…" if len(text) > 200 else "")
