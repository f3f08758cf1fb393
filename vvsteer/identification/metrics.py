"""Steering metrics: reversal rate (Markkula & Engström 2006; SAE J2944), adjustment rate, high-frequency content.

Reversal rate, as defined by Markkula & Engström (2006) and standardised in SAE J2944_201506:

1. low-pass the steering-wheel angle δ with a 2nd-order Butterworth filter applied forwards and backwards
   (zero phase; ``scipy.signal.butter`` + ``filtfilt``);
2. find the stationary points of the filtered signal θ: samples where the sign of the backward difference
   θ_i − θ_{i−1} flips between +1 and −1, or where that difference is exactly zero (this includes the first
   sample, whose difference is defined as 0, as in the authors' reference implementation);
3. upward reversals: walk the stationary points keeping a reference point; a point at least ``gap`` above the
   reference is a reversal and becomes the reference; a point at or below the reference becomes the reference.
   Downward reversals: the same on −θ. The two counts are added;
4. divide by the duration (N − 1)/f_s, in minutes.

Note: the reference MATLAB implementation counts a difference strictly greater than the gap; J2944 and this
module use "at least the gap". With real (continuous-valued) data the two agree.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import signal

__all__ = ["ReversalResult", "adjustment_rate", "high_frequency_fraction", "lowpass", "reversal_rate",
           "stationary_points"]


@dataclass(frozen=True)
class ReversalResult:
    """Outcome of :func:`reversal_rate`. Indices refer to samples of the input signal.

    Parameters
    ----------
    reversal_rate_per_min : float
        Upward plus downward reversals per minute.
    n_reversals, n_upward, n_downward : int
        Counts of all, upward and downward reversals.
    duration_min : float
        Duration (N − 1)/f_s [min].
    reversals : tuple of (int, int)
        (reference index, reversal index) pairs, upward then downward.
    filtered : numpy.ndarray
        The low-pass filtered signal θ (same unit as the input).
    """

    reversal_rate_per_min: float
    n_reversals: int
    n_upward: int
    n_downward: int
    duration_min: float
    reversals: tuple[tuple[int, int], ...]   # (reference index, reversal index) pairs, upward then downward
    filtered: np.ndarray                     # the low-pass filtered signal θ (same unit as the input)


def _check_signal(name: str, x) -> np.ndarray:
    x = np.asarray(x, dtype=float)
    if x.ndim != 1:
        x = x.reshape(-1) if x.ndim == 2 and 1 in x.shape else x
    if x.ndim != 1:
        raise ValueError(f"{name} must be a 1-D signal, got shape {x.shape}")
    bad = np.flatnonzero(~np.isfinite(x))
    if bad.size:
        raise ValueError(f"{name}, row {bad[0]}: value {x[bad[0]]} is not finite")
    return x


def _plausibility():
    from . import plausibility

    return plausibility


def _check_rate(rate_hz: float) -> float:
    if not (isinstance(rate_hz, (int, float, np.floating, np.integer)) and math.isfinite(rate_hz) and rate_hz > 0):
        raise ValueError(f"rate_hz must be a positive finite number, got {rate_hz!r}")
    return _plausibility().check_rate_hz(rate_hz)  # below 1 Hz: time in ms?


def lowpass(x, rate_hz: float, cutoff_hz: float | None, order: int = 2) -> np.ndarray:
    """Zero-phase Butterworth low-pass (``scipy.signal.butter`` + ``filtfilt``).

    The edge padding is 3·(filter length − 1) samples with odd reflection, the convention of MATLAB's filtfilt.

    Parameters
    ----------
    x : array_like
        A 1-D signal sampled uniformly.
    rate_hz : float
        Sample rate f_s [Hz].
    cutoff_hz : float or None
        Cut-off frequency [Hz] in (0, f_s/2); None returns a copy of ``x`` unfiltered.
    order : int, optional
        Filter order (default 2; applied twice, forwards and backwards).

    Returns
    -------
    numpy.ndarray
        The filtered signal, same length as ``x``.
    """
    x = _check_signal("signal", x)
    rate_hz = _check_rate(rate_hz)
    if cutoff_hz is None:
        return x.copy()
    if not (math.isfinite(cutoff_hz) and 0 < cutoff_hz < rate_hz / 2):
        raise ValueError(f"cutoff_hz must lie in (0, rate_hz/2 = {rate_hz / 2:g}) Hz, got {cutoff_hz!r}")
    b, a = signal.butter(order, cutoff_hz, btype="low", fs=rate_hz)
    padlen = 3 * (max(len(a), len(b)) - 1)
    if x.size <= padlen:
        raise ValueError(f"signal has {x.size} samples; the filter needs more than {padlen}")
    return signal.filtfilt(b, a, x, padlen=padlen)


def stationary_points(theta) -> np.ndarray:
    """Indices of the stationary points of θ: sign flips of the backward difference, or zero difference.

    Parameters
    ----------
    theta : array_like
        A 1-D (filtered) signal.

    Returns
    -------
    numpy.ndarray
        Sample indices, ascending (the first sample counts, its difference being 0).
    """
    theta = np.asarray(theta, dtype=float)
    d = np.concatenate(([0.0], np.diff(theta)))
    s = np.sign(d)
    flips = np.abs(s[:-1] - s[1:]) == 2
    zero = d[:-1] == 0
    return np.flatnonzero(flips | zero)


def _upward(theta: np.ndarray, points: np.ndarray, gap: float) -> list[tuple[int, int]]:
    out = []
    if points.size == 0:
        return out
    ref = points[0]
    for p in points[1:]:
        if theta[p] - theta[ref] >= gap:
            out.append((int(ref), int(p)))
            ref = p
        elif theta[p] <= theta[ref]:
            ref = p
    return out


def reversal_rate(angle_rad, rate_hz: float, gap_rad: float = math.radians(3.0),
                  cutoff_hz: float | None = 0.6, order: int = 2) -> ReversalResult:
    """Steering-wheel reversal rate (reversals/min) of δ sampled uniformly at ``rate_hz``.

    Standard settings (Markkula & Engström 2006): gap 3° with a 0.6 Hz low-pass (large reversals, visual load);
    gap 0.1° with 2 Hz (small reversals, cognitive load).

    Parameters
    ----------
    angle_rad : array_like
        Steering-wheel angle δ, 1-D, uniformly sampled [rad].
    rate_hz : float
        Sample rate f_s [Hz].
    gap_rad : float, optional
        Reversal gap, in the unit of ``angle_rad`` (default 3° in radians).
    cutoff_hz : float or None, optional
        Low-pass cut-off [Hz] (default 0.6); None for no filter.
    order : int, optional
        Butterworth order (default 2).

    Returns
    -------
    ReversalResult
        Rate, counts, reversal indices and the filtered signal.

    Raises
    ------
    ValueError
        For a signal that is not 1-D and finite, or a bad rate, gap or cut-off.

    Examples
    --------
    >>> import numpy as np
    >>> from vvsteer.identification.metrics import reversal_rate
    >>> t = np.arange(0, 60, 0.01)
    >>> r = reversal_rate(np.radians(10 * np.sin(2 * np.pi * 0.2 * t)), 100.0)
    >>> r.n_reversals, round(r.reversal_rate_per_min)
    (24, 24)
    """
    x = _check_signal("angle_rad", angle_rad)
    rate_hz = _check_rate(rate_hz)
    if not (math.isfinite(gap_rad) and gap_rad > 0):
        raise ValueError(f"gap_rad must be a positive finite angle, got {gap_rad!r}")
    if x.size < 2:
        raise ValueError(f"angle_rad has {x.size} samples; need at least 2")
    theta = lowpass(x, rate_hz, cutoff_hz, order)
    points = stationary_points(theta)
    up = _upward(theta, points, gap_rad)
    down = _upward(-theta, points, gap_rad)
    duration_min = (x.size - 1) / rate_hz / 60.0
    n = len(up) + len(down)
    _plausibility().warn_if_degrees_as_radians(x, n / duration_min, lambda a: reversal_rate(  # deg in a _rad column?
        a, rate_hz, gap_rad, cutoff_hz, order).reversal_rate_per_min)
    return ReversalResult(reversal_rate_per_min=n / duration_min, n_reversals=n, n_upward=len(up),
                          n_downward=len(down), duration_min=duration_min, reversals=tuple(up + down),
                          filtered=theta)


def adjustment_rate(onsets_s, duration_s: float) -> float:
    """Steering adjustments per minute.

    Parameters
    ----------
    onsets_s : array_like
        Adjustment onset times [s] (only their number is used).
    duration_s : float
        Duration of the log [s].

    Returns
    -------
    float
        Adjustments per minute.
    """
    if not (math.isfinite(duration_s) and duration_s > 0):
        raise ValueError(f"duration_s must be positive, got {duration_s!r}")
    return float(np.asarray(onsets_s).size) / (duration_s / 60.0)


def high_frequency_fraction(angle_rad, rate_hz: float, above_hz: float = 0.6,
                            nperseg: int | None = None) -> float:
    """Fraction of steering-angle power above ``above_hz`` (Welch PSD, mean removed).

    The high-frequency steering content of the slalom literature (e.g. Feenstra et al. 2010).

    Parameters
    ----------
    angle_rad : array_like
        Steering-wheel angle δ, 1-D, uniformly sampled [rad].
    rate_hz : float
        Sample rate f_s [Hz].
    above_hz : float, optional
        Lower edge of the high band [Hz] (default 0.6).
    nperseg : int, optional
        Welch segment length (default about 8 periods of ``above_hz``).

    Returns
    -------
    float
        Power fraction in [0, 1].
    """
    x = _check_signal("angle_rad", angle_rad)
    rate_hz = _check_rate(rate_hz)
    if not (0 < above_hz < rate_hz / 2):
        raise ValueError(f"above_hz must lie in (0, {rate_hz / 2:g}) Hz, got {above_hz!r}")
    if nperseg is None:
        nperseg = min(x.size, max(16, int(round(8 * rate_hz / above_hz))))
    f, p = signal.welch(x, fs=rate_hz, nperseg=nperseg, detrend="constant")
    total = float(np.sum(p))  # uniform bins: power fractions are ratios of bin sums (Parseval)
    if total <= 0:
        return 0.0
    part = float(np.sum(p[f >= above_hz]))
    return part / total
