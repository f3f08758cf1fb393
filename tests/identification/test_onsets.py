"""Accumulator (shifted-Wald) fit to steering-onset times: recovery on synthetic data and the real data set."""
from __future__ import annotations

import math

import numpy as np
import pytest

from vvsteer.identification.onsets import PARAMS, fit_wald, load_onsets, wald_distribution


def _synthetic(k=120.0, sigma=0.9, t0=0.15, n_per=1500, seed=1, frame_s=1 / 60):
    rng = np.random.default_rng(seed)
    h = np.repeat(np.radians([1.0, 2.0]), n_per)
    t = wald_distribution(k, sigma, t0, h).rvs(random_state=rng)
    t = np.round(t / frame_s) * frame_s  # quantised like the 60 Hz data
    return h, t


def test_wald_parametrisation_matches_first_passage_moments():
    k, sigma, h = 100.0, 0.8, math.radians(1.5)
    d = wald_distribution(k, sigma, 0.0, h)
    v = k * h
    assert d.mean() == pytest.approx(1 / v)
    assert d.var() == pytest.approx(sigma**2 / v**3)


def test_recovers_known_parameters_with_honest_stderr():
    true = {"k_per_rad_s": 120.0, "sigma_per_sqrt_s": 0.9, "t0_s": 0.15}
    h, t = _synthetic(*true.values())
    fit = fit_wald(h, t)
    assert fit.converged and not fit.t0_at_bound
    for p in PARAMS:
        assert np.isfinite(fit.stderr[p]) and fit.stderr[p] > 0
        assert abs(fit.values[p] - true[p]) < 4 * fit.stderr[p], p
        assert abs(fit.values[p] / true[p] - 1) < 0.1, p


def test_bad_input():
    with pytest.raises(ValueError, match="heading_rad"):
        fit_wald(np.full(10, -0.01), np.full(10, 0.4))
    with pytest.raises(ValueError, match="at least 5"):
        fit_wald([0.02], [0.4])


def test_real_onsets_units_and_pooled_fit(real_data):
    data = load_onsets(real_data / "steering_onsets" / "magnitudedata.csv")
    assert set(np.round(np.degrees(data.heading_rad), 6)) == {1.0, 2.0}
    assert data.n_excluded_early > 0 and data.onset_s.min() > 0.15
    fit = fit_wald(data.heading_rad, data.onset_s)
    assert fit.converged and fit.values["k_per_rad_s"] > 0
    assert 0 < fit.values["t0_s"] < data.onset_s.min()
    # larger heading offsets are steered for sooner, in the data and in the fitted model
    means = [data.onset_s[np.isclose(data.heading_rad, math.radians(x))].mean() for x in (1.0, 2.0)]
    assert means[1] < means[0]
    pred = [wald_distribution(*fit.values.values(), math.radians(x)).mean() for x in (1.0, 2.0)]
    assert pred[1] < pred[0]


def test_discrete_accumulator_first_passage_approaches_wald():
    from vvsteer.identification.onsets import first_passage_cdf

    k, sigma, h = 120.0, 0.9, math.radians(1.0)
    wald = wald_distribution(k, sigma, 0.0, h)
    errs = []
    for dt in (0.01, 0.0025):
        cdf = first_passage_cdf(np.full(int(round(2.0 / dt)), k * h), sigma, dt)
        tg = np.arange(cdf.size) * dt
        errs.append(np.max(np.abs(cdf - wald.cdf(tg))))
    # discrete monitoring crosses later than the continuous process; the gap shrinks like sqrt(dt)
    assert errs[1] < errs[0] < 0.05 and errs[1] < 0.6 * errs[0]
    # and the process itself: a Monte Carlo of the same discrete accumulator agrees
    rng = np.random.default_rng(0)
    dt = 0.01
    A = np.zeros(20000)
    t_cross = np.full(A.size, np.inf)
    for i in range(1, 200):
        A += k * h * dt + sigma * math.sqrt(dt) * rng.standard_normal(A.size)
        hit = (A >= 1.0) & ~np.isfinite(t_cross)
        t_cross[hit] = i * dt
    cdf = first_passage_cdf(np.full(199, k * h), sigma, dt)
    for i in (30, 60, 100):
        assert np.mean(t_cross <= i * dt + 1e-12) == pytest.approx(cdf[i], abs=0.015)


@pytest.mark.slow  # about half a minute: ~200 likelihood evaluations of the numerical first-passage model
def test_time_varying_accumulator_recovers_parameters():
    from vvsteer.identification.onsets import OnsetData, fit_accumulator

    rng = np.random.default_rng(2)
    t_in = np.arange(240) / 60.0
    inputs = {h: np.radians(h) * (1.0 + 0.8 * t_in) for h in (1.0, 2.0)}  # growing egocentric angle
    k, sigma, t0, dt = 110.0, 1.0, 0.13, 0.01
    onsets, heads = [], []
    for h in (1.0, 2.0):
        A = np.zeros(1500)
        tc = np.full(A.size, np.nan)
        for i in range(1, 170):
            A += k * np.interp(i * dt, t_in, inputs[h]) * dt + sigma * math.sqrt(dt) * rng.standard_normal(A.size)
            hit = (A >= 1.0) & np.isnan(tc)
            tc[hit] = i * dt
        tc = tc[np.isfinite(tc)] + t0
        onsets.append(np.round(tc * 60) / 60)
        heads.append(np.full(tc.size, math.radians(h)))
    data = OnsetData(heading_rad=np.concatenate(heads), onset_s=np.concatenate(onsets),
                     participant=np.zeros(sum(map(len, onsets))))
    fit = fit_accumulator(data, t_in, inputs)
    assert abs(fit.values["k_per_rad_s"] / k - 1) < 0.15
    assert abs(fit.values["sigma_per_sqrt_s"] / sigma - 1) < 0.15
    assert abs(fit.values["t0_s"] - t0) < 0.02
