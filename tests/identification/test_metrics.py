"""Steering-wheel reversal rate and other steering metrics on signals with known answers."""
from __future__ import annotations

import argparse
import json
import math

import numpy as np
import pandas as pd
import pytest
import scipy.io
from scipy import signal

from vvsteer.cli import srr as srr_cli
from vvsteer.identification.metrics import (adjustment_rate, high_frequency_fraction, lowpass, reversal_rate,
                                            stationary_points)


def _cosine(n_periods=12, f_hz=0.3, fs=30.0, amp=2.0):
    t = np.arange(int(round(n_periods * fs / f_hz)) + 1) / fs
    return amp * np.cos(2 * np.pi * f_hz * t)


def test_unfiltered_cosine_counts_every_half_period():
    # The first sample (a peak) is a stationary point; the last (also a peak) is not: n troughs, n-1 inner peaks,
    # so n downward and n-1 upward reversals.
    n, f, fs = 12, 0.3, 30.0
    x = _cosine(n, f, fs, amp=2.0)
    r = reversal_rate(x, fs, gap_rad=1.0, cutoff_hz=None)
    assert (r.n_upward, r.n_downward, r.n_reversals) == (n - 1, n, 2 * n - 1)
    duration_min = (x.size - 1) / fs / 60
    assert r.duration_min == pytest.approx(duration_min)
    assert r.reversal_rate_per_min == pytest.approx((2 * n - 1) / duration_min)


def test_gap_above_peak_to_peak_gives_no_reversals():
    r = reversal_rate(_cosine(amp=2.0), 30.0, gap_rad=4.01, cutoff_hz=None)
    assert r.n_reversals == 0 and r.reversal_rate_per_min == 0


@pytest.mark.parametrize("cutoff_hz", [0.6, 2.0])
def test_filtered_amplitude_threshold_matches_butterworth_gain(cutoff_hz):
    # filtfilt applies |H(f)|^2, so a sinusoid of amplitude A has filtered peak-to-peak 2 A |H(f)|^2. Away from
    # the edges (filter transients), every half period is a reversal just below that gap and none just above.
    f, fs, amp, n = 0.5, 30.0, 2.0, 12
    x = _cosine(n, f, fs, amp)
    half = int(fs / f / 2)
    b, a = signal.butter(2, cutoff_hz, fs=fs)
    _, h = signal.freqz(b, a, worN=[f], fs=fs)
    p2p = 2 * amp * abs(h[0]) ** 2

    def interior(r):
        return sorted((i, j) for i, j in r.reversals if i >= 2 * half and j <= x.size - 1 - 2 * half)

    expected = [(m * half, (m + 1) * half) for m in range(2, 2 * n - 2)]
    assert interior(reversal_rate(x, fs, 0.97 * p2p, cutoff_hz)) == expected
    assert interior(reversal_rate(x, fs, 1.03 * p2p, cutoff_hz)) == []


def test_hand_worked_sequence():
    # stationary points 0 (first), 1 (max 2), 2 (min 1), 3 (max 3); the last sample is not one.
    r = reversal_rate(np.array([0.0, 2.0, 1.0, 3.0, 0.0]), 1.0, gap_rad=1.5, cutoff_hz=None)
    assert r.reversals == ((0, 1), (2, 3)) and r.n_upward == 2 and r.n_downward == 0
    assert r.reversal_rate_per_min == pytest.approx(2 / (4 / 60))


def test_reference_moves_to_lower_point_before_counting():
    # 0 -> 1 (not enough) -> -1 (new reference) -> 1.2: the rise of 2.2 from -1 counts; 1.2 from 0 would not
    x = np.array([0.0, 1.0, -1.0, 1.2, 0.5])
    r = reversal_rate(x, 1.0, gap_rad=2.1, cutoff_hz=None)
    assert r.reversals == ((2, 3),) and r.n_upward == 1 and r.n_downward == 0


def test_upward_and_downward_are_mirror_images():
    rng = np.random.default_rng(3)
    x = np.cumsum(rng.normal(size=3000)) * 0.01
    a = reversal_rate(x, 50.0, math.radians(0.5), 2.0)
    b = reversal_rate(-x, 50.0, math.radians(0.5), 2.0)
    assert (a.n_upward, a.n_downward) == (b.n_downward, b.n_upward)
    assert a.n_reversals == a.n_upward + a.n_downward > 0


def test_monotonic_signal_has_no_reversals():
    assert reversal_rate(np.linspace(0, 1, 300), 30.0, 0.01, 0.6).n_reversals == 0


def test_stationary_points_include_plateaus():
    assert list(stationary_points([0.0, 1.0, 1.0, 0.0, 2.0])) == [0, 2, 3]


def test_lowpass_is_zero_phase():
    fs, f = 100.0, 0.2
    t = np.arange(2000) / fs
    x = np.sin(2 * np.pi * f * t)
    y = lowpass(x, fs, 1.0)
    mid = slice(500, 1500)
    lag = np.argmax(np.correlate(y[mid], x[mid], "full")) - (1000 - 1)
    assert lag == 0


@pytest.mark.parametrize("kwargs, match", [
    (dict(rate_hz=-1.0), "rate_hz"), (dict(cutoff_hz=20.0), "cutoff_hz"), (dict(gap_rad=0.0), "gap_rad")])
def test_bad_arguments(kwargs, match):
    args = dict(angle_rad=_cosine(), rate_hz=30.0, gap_rad=0.05, cutoff_hz=0.6)
    args.update(kwargs)
    with pytest.raises(ValueError, match=match):
        reversal_rate(**args)


def test_non_finite_signal_names_row():
    x = _cosine()
    x[17] = np.nan
    with pytest.raises(ValueError, match="row 17"):
        reversal_rate(x, 30.0, 0.05, 0.6)


def test_high_frequency_fraction_of_two_sines():
    fs = 100.0
    t = np.arange(20000) / fs
    a, b = 1.0, 0.5
    x = a * np.sin(2 * np.pi * 0.25 * t) + b * np.sin(2 * np.pi * 2.0 * t)
    assert high_frequency_fraction(x, fs, above_hz=1.0) == pytest.approx(b**2 / (a**2 + b**2), rel=0.03)


def test_adjustment_rate():
    assert adjustment_rate([1.0, 2.0, 3.5], 30.0) == pytest.approx(6.0)
    with pytest.raises(ValueError, match="duration_s"):
        adjustment_rate([1.0], 0.0)


# ------------------------------------------------------------------------------------------------ CLI

def _run(argv):
    p = argparse.ArgumentParser()
    srr_cli.register(p.add_subparsers())
    a = p.parse_args(["srr", *argv])
    return a.func(a)


def test_cli_mat_every_variable_json(tmp_path, capsys):
    x = _cosine(amp=2.0)
    p = tmp_path / "seq.mat"
    scipy.io.savemat(p, {"A_deg": x[:, None], "B_deg": 0.5 * x[:, None], "SampleRate_Hz": 30.0})
    assert _run([str(p), "--gap-deg", "3", "--cutoff-hz", "0", "--json"]) == 0
    out = {r["name"]: r for r in json.loads(capsys.readouterr().out)}
    expect_a = reversal_rate(np.radians(x), 30.0, math.radians(3), None)
    assert out["A_deg"]["n_reversals"] == expect_a.n_reversals == 23
    assert out["A_deg"]["reversal_rate_per_min"] == pytest.approx(expect_a.reversal_rate_per_min)
    assert out["B_deg"]["n_reversals"] == 0  # peak-to-peak 2 deg < 3 deg gap


def test_cli_mat_named_variable_and_rate(tmp_path, capsys):
    p = tmp_path / "seq.mat"
    scipy.io.savemat(p, {"A_deg": _cosine(amp=2.0), "B_deg": _cosine(amp=2.0)})
    with pytest.raises(ValueError, match="--rate-hz"):
        _run([str(p)])
    assert _run([str(p), "--variable", "B_deg", "--rate-hz", "30", "--json", "--cutoff-hz", "0"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert [r["name"] for r in out] == ["B_deg"] and out[0]["n_reversals"] == 23
    with pytest.raises(ValueError, match="'C_deg' not found"):
        _run([str(p), "--variable", "C_deg", "--rate-hz", "30"])


def test_cli_csv_uses_time_column(tmp_path, capsys):
    x = np.radians(_cosine(fs=50.0, amp=2.0))
    p = tmp_path / "log.csv"
    pd.DataFrame({"t_s": np.arange(x.size) / 50.0, "steering_wheel_angle_rad": x}).to_csv(p, index=False)
    assert _run([str(p), "--json", "--cutoff-hz", "0"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out[0]["n_reversals"] == 23 and out[0]["rate_hz"] == pytest.approx(50.0)


def test_cli_unitless_name_needs_unit(tmp_path):
    p = tmp_path / "seq.mat"
    scipy.io.savemat(p, {"swa": _cosine(), "SampleRate_Hz": 30.0})
    with pytest.raises(ValueError, match="--unit"):
        _run([str(p)])
    assert _run([str(p), "--unit", "deg"]) == 0


# ------------------------------------------------------------------------------------------------ real data

SEQ = "TestSequence_CurvedRoad{}_deg"


def test_real_sequences_show_published_effects(real_data):
    """Markkula & Engström (2006): visual load raises large-gap reversals, cognitive load small-gap reversals."""
    m = scipy.io.loadmat(real_data / "steering_reversal" / "TestSequences.mat")
    fs = float(m["SampleRate_Hz"].squeeze())
    rate = {(k, g): reversal_rate(np.radians(m[SEQ.format(k)].ravel()), fs, math.radians(g), c).reversal_rate_per_min
            for k in ("Baseline", "VisualTask", "CognitiveTask") for g, c in ((3.0, 0.6), (0.1, 2.0))}
    assert rate[("VisualTask", 3.0)] > rate[("Baseline", 3.0)]
    assert rate[("CognitiveTask", 0.1)] > rate[("Baseline", 0.1)]
    for k in ("Baseline", "VisualTask", "CognitiveTask"):
        assert rate[(k, 0.1)] > rate[(k, 3.0)]  # a smaller gap never finds fewer reversals here


def test_real_mat_through_cli(real_data, capsys):
    path = real_data / "steering_reversal" / "TestSequences.mat"
    assert _run([str(path), "--gap-deg", "0.1", "--cutoff-hz", "2", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert sorted(r["name"] for r in out) == sorted(SEQ.format(k) for k in ("Baseline", "VisualTask",
                                                                              "CognitiveTask"))
    m = scipy.io.loadmat(path)
    for r in out:
        x = m[r["name"]].ravel()
        assert r["n_reversals"] == reversal_rate(np.radians(x), 30.0, math.radians(0.1), 2.0).n_reversals
        assert r["reversal_rate_per_min"] == pytest.approx(r["n_reversals"] / ((x.size - 1) / 30.0 / 60.0))


def test_real_data_script_reversal_rates(real_data):
    from vvsteer.identification.real_data import SEQUENCES, reversal_rates

    rows = reversal_rates(real_data)
    assert len(rows) == 2 * len(SEQUENCES)
    for r in rows:
        assert r["n_reversals"] == r["n_upward"] + r["n_downward"]
        assert r["reversal_rate_per_min"] == pytest.approx(r["n_reversals"] / (750 / 30 / 60))
