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


def test_first_passage_solver_equals_a_direct_convolution():
    """The FFT propagation of the density equals the same absorbing recursion written with np.convolve."""
    from scipy import stats

    from vvsteer.identification.onsets import first_passage_cdf

    dt, s, n_grid, lower = 0.01, 0.8, 512, -4.0
    mu = 150.0 * np.radians(1.0) * (1 - np.exp(-np.arange(60) * dt / 0.2))
    got = first_passage_cdf(mu, s, dt, n_grid=n_grid, lower=lower)
    sd = s * math.sqrt(dt)
    upper = 1.0 + max(1.0, 6 * sd + mu.max() * dt)
    da = (upper - lower) / (n_grid - 1)
    a = lower + da * np.arange(n_grid)
    half = int(math.ceil((upper - 1.0) / da)) + 1
    offs = da * np.arange(-half, half + 1)
    p = np.zeros(n_grid)
    p[np.argmin(np.abs(a))] = 1.0
    want, absorbed = [0.0], 0.0
    for m in mu:
        ker = stats.norm.pdf(offs, m * dt, sd)
        p = np.convolve(p, ker / ker.sum())[half:half + n_grid]
        absorbed += p[a >= 1.0 - 1e-12].sum()
        p[a >= 1.0 - 1e-12] = 0.0
        p = np.maximum(p, 0.0)
        want.append(absorbed)
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-13)
    assert 0.2 < got[-1] < 1.0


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


# ------------------------------------------------------------------ the model family (onset_models, vvsteer onsets)

def _t_in():
    return np.arange(240) / 60.0


def _ego_like():
    """Inputs shaped like TrackSimEgoVisAngle: heading offset plus a lateral-drift growth, rad."""
    t = _t_in()
    return {h: np.radians(h) * (1.0 + 0.8 * t) for h in (1.0, 2.0)}


def test_pyddm_first_passage_agrees_with_wald_and_the_discrete_reference():
    """Constant drift, no leak: PyDDM's Fokker–Planck solution, the exact Wald CDF and the project's discrete
    first-passage solver describe the same process. PyDDM has a second threshold at −1 (an onset in the other
    direction), whose mass 1/(1 + exp(2v/σ²)) is the whole of its gap to the one-threshold Wald; the discrete
    solver monitors at Δt and converges to both like √Δt."""
    from scipy import stats

    from vvsteer.identification.onset_models import _pyddm_G
    from vvsteer.identification.onsets import first_passage_cdf

    k, s, h = 120.0, 0.9, 1.0
    v = k * math.radians(h)
    G = _pyddm_G("plain", _t_in(), {h: np.full(240, math.radians(h))}, (h,))
    tau, Gp = G({"k_per_rad_s": k, "sigma_per_sqrt_s": s}, h)
    wald = stats.invgauss(mu=s**2 / v, scale=1 / s**2).cdf(tau)
    p_lower = 1 / (1 + math.exp(2 * v / s**2))
    assert np.max(np.abs(Gp - wald)) < p_lower + 0.002
    errs = []
    for dt in (0.01, 0.0025, 0.001):
        c = first_passage_cdf(np.full(int(2 / dt), v), s, dt)
        errs.append(np.max(np.abs(np.interp(tau, np.arange(c.size) * dt, c) - Gp)))
    assert errs[2] < errs[1] < errs[0] < 0.04
    assert errs[2] < 0.015


@pytest.mark.parametrize("kind", ["plain", "leaky", "gated", "collapsing"])
def test_vectorised_pyddm_inputs_give_model_solve_s_density(kind):
    """The drift and bound arrays computed vectorised and passed to PyDDM's compiled solver give the G of
    ``pyddm.Model.solve`` (which computes them per time step), for every model kind and a time-varying input."""
    from vvsteer.identification.onset_models import _pyddm_G

    t_in = _t_in()
    theta = {1.0: np.radians(1.0) * (1 - np.exp(-t_in / 0.3)), 2.0: np.radians(2.0) * (1 - np.exp(-t_in / 0.2))}
    fast, ref = _pyddm_G(kind, t_in, theta, (1.0, 2.0)), _pyddm_G(kind, t_in, theta, (1.0, 2.0), via_model=True)
    rng = np.random.default_rng(3)
    for _ in range(3):
        v = {"k_per_rad_s": rng.uniform(30, 300), "sigma_per_sqrt_s": rng.uniform(0.3, 2.0),
             "leak_per_s": rng.uniform(0.5, 5.0), "gate_rad": rng.uniform(0.001, 0.01),
             "bound_tau_s": rng.uniform(0.2, 3.0)}
        for h in (1.0, 2.0):
            (ta, a), (tb, b) = fast(v, h), ref(v, h)
            assert np.array_equal(ta, tb) and 0.01 < a[-1] <= 1.0
            np.testing.assert_allclose(a, b, rtol=0, atol=1e-12)


def test_a_compiled_solver_that_disagrees_falls_back_to_model_solve(monkeypatch):
    """If PyDDM's internal solver call ever changes, the models warn and solve through ``Model.solve``."""
    import types

    import pyddm

    from vvsteer.identification.onset_models import _pyddm_G

    real = pyddm.csolve.implicit_time  # Model.solve keeps its own reference to the real module
    monkeypatch.setattr(pyddm, "csolve", types.SimpleNamespace(implicit_time=lambda *a: [r * 1.01 for r in real(*a)]))
    t_in = _t_in()
    theta = {1.0: np.full(t_in.size, np.radians(1.0))}
    with pytest.warns(RuntimeWarning, match="does not match Model.solve"):
        G = _pyddm_G("plain", t_in, theta, (1.0,))
    v = {"k_per_rad_s": 100.0, "sigma_per_sqrt_s": 1.0}
    np.testing.assert_array_equal(G(v, 1.0)[1], _pyddm_G("plain", t_in, theta, (1.0,), via_model=True)(v, 1.0)[1])


def test_default_interval_method_per_model():
    from vvsteer.identification import onset_models as M

    assert set(M.PROFILE_CI_MODELS) <= set(M.MODEL_NAMES)
    names = ("wald", "leaky", "collapsing", "discrete_corrected", "collapsing_t0_spread")
    assert [M.default_ci(n) for n in names] == ["wald", "profile", "profile", "profile", "wald"]


def test_model_family_builds_and_rejects_unknown_names(tmp_path):
    from vvsteer.identification.onset_models import MODEL_NAMES, build_models

    with pytest.raises(ValueError, match="unknown onset model"):
        build_models(["nope"])
    with pytest.raises(ValueError, match="TrackSimEgoVisAngle"):
        build_models(["collapsing"], tmp_path)
    assert set(build_models(["wald", "discrete_constant"])) == {"wald", "discrete_constant"}
    assert len(MODEL_NAMES) == len(set(MODEL_NAMES))


def _with_inputs(tmp_path):
    arr = np.column_stack([np.degrees(np.radians(h) * (1.0 + 0.8 * _t_in())) for h in (0.5, 1.0, 1.5, 2.0)])
    np.savetxt(tmp_path / "TrackSimEgoVisAngle.csv", arr, delimiter=",")
    np.savetxt(tmp_path / "TrackSimVisAngleCorrected.csv", arr - arr[0], delimiter=",")
    return tmp_path


def _covers(fit, truth):
    return {p: fit.ci[p] is not None and fit.ci[p][0] <= truth[p] <= fit.ci[p][1] for p in truth}


def test_t0_spread_coordinates_make_the_earliest_non_decision_time_a_bound(tmp_path):
    """With a t0 spread the fit works in (…, t0 − s_t0/2, s_t0): the constraint t0 − s_t0/2 ≥ 0 is a plain bound,
    so an estimate on it is flagged; the coordinates round-trip and the delta-method Jacobian is exact."""
    from vvsteer.identification import onset_models as M

    m = M.build_models(["collapsing_t0_spread"], _with_inputs(tmp_path))["collapsing_t0_spread"]
    v = {"k_per_rad_s": 40.0, "sigma_per_sqrt_s": 0.5, "bound_tau_s": 0.3, "t0_s": 0.12, "st0_s": 0.19}
    x = M._x_of(m, v)
    assert x[m.names.index("t0_s")] == pytest.approx(0.12 - 0.095)
    assert M._values_of(m, x) == pytest.approx(v)
    J = M._jacobian(m, x)
    for j in range(x.size):
        e = np.zeros(x.size)
        e[j] = 1e-6
        num = (np.array(list(M._values_of(m, x + e).values())) - np.array(list(M._values_of(m, x - e).values())))
        np.testing.assert_allclose(J[:, j], num / 2e-6, rtol=1e-6, atol=1e-9)
    plain = M.build_models(["ddm_egocentric"], tmp_path)["ddm_egocentric"]
    w = {"k_per_rad_s": 40.0, "sigma_per_sqrt_s": 0.5, "t0_s": 0.12}
    assert M._values_of(plain, M._x_of(plain, w)) == pytest.approx(w)


def test_t0_spread_fit_is_not_trapped_at_the_earliest_onset(real_data):
    """The earliest non-decision time has t0's own bounds, not one at the data's earliest onset, where the search was
    trapped (the clipped likelihood is flat beyond a bound): on this data set, simulated at t0_spread's real-data
    estimate, the fit from the default start stopped there, 27 log-L units below the optimum a fit from the truth
    finds."""
    from vvsteer.identification import onset_models as M

    m = M.build_models(["t0_spread"], real_data / "steering_onsets")["t0_spread"]
    truth = {"k_per_rad_s": 221.0672, "sigma_per_sqrt_s": 2.0458, "t0_s": 0.2705, "st0_s": 0.253}
    d = M._simulate_design(m, truth, REAL_COUNTS, [2026, 5])
    fit = M.fit_model(m, d, ci="none")
    ref = M.fit_model(m, d, ci="none", start=truth)
    assert not fit.at_bound["t0_s"] and fit.loglik == pytest.approx(ref.loglik, abs=0.5)
    assert fit.values["t0_s"] - fit.values["st0_s"] / 2 < float(d.onset_s.min()) - M.FRAME_S / 2 - 0.005


def test_simulated_onsets_include_the_likelihoods_lapses():
    """simulate_onsets draws from the stated observation model: a fraction ε of lapses uniform on (c, 2 s]."""
    from vvsteer.identification import onset_models as M

    m = M.build_models(["wald"])["wald"]
    truth = {"k_per_rad_s": 120.0, "sigma_per_sqrt_s": 0.9, "t0_s": 0.12}
    pure = M.simulate_onsets(m, truth, 20000, seed=1, lapse=0.0)
    mixed = M.simulate_onsets(m, truth, 20000, seed=1, lapse=0.3)
    c = 0.150 + M.FRAME_S / 2
    # above 1.2 s: 70 % of the model's share there, plus the lapses' 0.3·(2 − 1.2)/(2 − c)
    expect = 0.7 * np.mean(pure.onset_s > 1.2) + 0.3 * 0.8 / (2.0 - c)
    assert np.mean(mixed.onset_s > 1.2) == pytest.approx(expect, abs=0.006)
    assert np.mean(mixed.onset_s > 1.2) > np.mean(pure.onset_s > 1.2) + 0.1
    assert M.simulate_onsets(m, truth, 300, seed=2).onset_s.size > 0
    with pytest.raises(ValueError, match="lapse"):
        M.simulate_onsets(m, truth, 10, lapse=1.0)


@pytest.mark.slow  # about two minutes: four fits of a five-parameter PyDDM model
def test_fits_from_different_starts_reach_the_same_optimum(tmp_path):
    """The whitened Nelder–Mead restarts follow the long k–σ–τ_b–t0 ridge of the best model's likelihood: fits from
    the truth and from the default start end within 0.05 in log L."""
    from vvsteer.identification import onset_models as M

    name = "collapsing_t0_spread"
    m = M.build_models([name], _with_inputs(tmp_path))[name]
    truth = {"k_per_rad_s": 90.0, "sigma_per_sqrt_s": 1.0, "bound_tau_s": 1.0, "t0_s": 0.15, "st0_s": 0.06}
    d = M.simulate_onsets(m, truth, 3000, seed=5)
    a = M.fit_model(m, d, start=truth, _hessian=False)
    b = M.fit_model(m, d, _hessian=False)
    assert abs(a.loglik - b.loglik) < 0.05, (a.loglik, b.loglik, a.values, b.values)
    # without the restarts the same two fits stop 0.6 apart (k 94.4 and 91.2 against 102.1–102.2 with them)
    a0 = M.fit_model(m, d, start=truth, _hessian=False, polish=0)
    b0 = M.fit_model(m, d, _hessian=False, polish=0)
    assert abs(a0.loglik - b0.loglik) > 0.1 and max(a0.loglik, b0.loglik) < min(a.loglik, b.loglik)


@pytest.mark.parametrize("ci", ["wald", "profile"])
def test_wald_recovery_with_truncation_and_intervals(ci):
    from vvsteer.identification import onset_models as M

    m = M.build_models(["wald"])["wald"]
    truth = {"k_per_rad_s": 120.0, "sigma_per_sqrt_s": 0.9, "t0_s": 0.08}  # early t0: some onsets <= 0.150 s
    d = M.simulate_onsets(m, truth, 1500, seed=3)
    assert d.n_excluded_early > 0 and d.onset_s.min() > 0.15
    fit = M.fit_model(m, d, ci=ci)
    assert fit.ci_method == ci
    assert fit.n_params == 3 and fit.bic > fit.aic and fit.converged and not any(fit.at_bound.values())
    for p in truth:
        lo, hi = fit.ci[p]
        assert lo < fit.values[p] < hi
        # profile and Wald intervals agree when the likelihood is nearly quadratic (about a minute under load)
        assert (hi - lo) == pytest.approx(2 * 1.96 * fit.stderr[p], rel=0.25)
        # the truth within the interval widened by half (t0 and σ of the shifted Wald are biased low by about
        # one standard error at 3,000 trials; test_wald_interval_coverage measures what that does to coverage)
        half = (hi - lo) / 2
        assert lo - half / 2 <= truth[p] <= hi + half / 2, (p, fit.values, fit.ci)
    if ci == "profile":  # the profile deviance at each end is the 95 % level, and 0 at the estimate
        for k in (0, 1):
            ends = M.fit_model(m, d, profile_at={p: fit.ci[p][k] for p in truth}).profile_deviance
            assert all(abs(v - 3.8415) < 0.05 for v in ends.values()), ends
        at_hat = M.fit_model(m, d, profile_at=fit.values).profile_deviance
        assert all(abs(v) < 0.01 for v in at_hat.values()), at_hat


def test_profile_interval_at_a_lower_bound_is_one_sided():
    """t0 estimated on its bound 0: its profile interval runs from the bound to where the deviance reaches 3.84 (the
    other parameters profiled over the likelihood extended below the bound do not apply: it is the real one)."""
    from vvsteer.identification import onset_models as M

    m = M.build_models(["wald"])["wald"]
    d = M.simulate_onsets(m, {"k_per_rad_s": 120.0, "sigma_per_sqrt_s": 0.9, "t0_s": 0.0}, 1500, seed=2)
    f = M.fit_model(m, d, ci="profile")
    assert f.at_bound["t0_s"] and f.ci["t0_s"][0] == 0.0 and 0.005 < f.ci["t0_s"][1] < 0.05
    end = M.fit_model(m, d, profile_at={"t0_s": f.ci["t0_s"][1]}).profile_deviance["t0_s"]
    assert abs(end - 3.8415) < 0.05
    assert all(f.ci[p][0] < f.values[p] < f.ci[p][1] for p in ("k_per_rad_s", "sigma_per_sqrt_s"))


@pytest.mark.slow  # about a minute per model: PyDDM solves ~300 likelihoods per fit
@pytest.mark.parametrize("name,truth", [
    ("collapsing", {"k_per_rad_s": 90.0, "sigma_per_sqrt_s": 1.0, "bound_tau_s": 1.0, "t0_s": 0.13}),
    ("t0_spread", {"k_per_rad_s": 110.0, "sigma_per_sqrt_s": 1.0, "t0_s": 0.13, "st0_s": 0.06}),
    ("leaky", {"k_per_rad_s": 110.0, "sigma_per_sqrt_s": 1.0, "leak_per_s": 2.0, "t0_s": 0.13}),
    ("gated", {"k_per_rad_s": 110.0, "sigma_per_sqrt_s": 1.0, "gate_rad": 0.005, "t0_s": 0.13}),
    ("ddm_egocentric", {"k_per_rad_s": 110.0, "sigma_per_sqrt_s": 1.0, "t0_s": 0.13}),
    ("collapsing_t0_spread", {"k_per_rad_s": 90.0, "sigma_per_sqrt_s": 1.0, "bound_tau_s": 1.0, "t0_s": 0.15,
                              "st0_s": 0.06}),
])
def test_new_models_recover_parameters(tmp_path, name, truth):
    from vvsteer.identification import onset_models as M

    m = M.build_models([name], _with_inputs(tmp_path))[name]
    d = M.simulate_onsets(m, truth, 3000, seed=5)
    fit = M.fit_model(m, d, start={p: v * 1.1 for p, v in truth.items()})
    for p, v in truth.items():
        assert abs(fit.values[p] - v) <= max(4 * (fit.stderr[p] if np.isfinite(fit.stderr[p]) else 0),
                                             0.15 * abs(v)), (p, fit.values, fit.stderr)


@pytest.mark.slow  # about 3 minutes: 100 simulated data sets, each fitted
def test_wald_interval_coverage():
    """95 % Wald intervals of the onset model cover the truth at about their nominal rate (100 fits)."""
    from vvsteer.identification import onset_models as M

    m = M.build_models(["wald"])["wald"]
    truth = {"k_per_rad_s": 120.0, "sigma_per_sqrt_s": 0.9, "t0_s": 0.12}
    hits = {p: 0 for p in truth}
    n = 100
    for seed in range(n):
        fit = M.fit_model(m, M.simulate_onsets(m, truth, 300, seed=100 + seed), start=truth)
        for p, ok in _covers(fit, truth).items():
            hits[p] += ok
    rates = {p: h / n for p, h in hits.items()}
    print("coverage", rates)
    assert all(0.88 <= r <= 0.99 for r in rates.values()), rates


def test_onsets_observed_equals_independent_computation(real_data, tmp_path):
    """The command's `observed` block is the plain per-heading statistics of the CSV after dropping the rows flagged
    EarlyResponses (all of them, and only them, are the onsets <= 0.150 s)."""
    import pandas as pd

    from vvsteer.cli.onsets import run_onsets

    csv = real_data / "steering_onsets" / "magnitudedata.csv"
    res = run_onsets(csv, models=("wald",), per_participant="none", jobs=1, out=tmp_path)
    frame = pd.read_csv(csv)
    early = frame["EarlyResponses"].astype(str).str.upper() == "TRUE"
    assert (frame.loc[early, "FirstSteeringTime"] <= 0.150 + 1e-9).all()
    assert (frame.loc[~early, "FirstSteeringTime"] > 0.150 + 1e-9).all()
    kept = frame.loc[~early]
    assert res["n_excluded_early"] == int(early.sum()) and res["n_trials"] == len(kept)
    for h, g in kept.groupby(kept["heading"].abs()):
        t = g["FirstSteeringTime"].to_numpy()
        o = res["observed"][f"{h:g}"]
        assert o["n"] == t.size
        assert o["mean"] == pytest.approx(t.mean(), abs=1e-12)
        for q, key in ((0.1, "q10"), (0.5, "q50"), (0.9, "q90")):
            assert o[key] == pytest.approx(float(np.quantile(t, q)), abs=1e-12)
    assert res["best"] == "wald" and res["models"][0]["name"] == "wald"
    assert res["config"]["ci"] == "auto" and res["models"][0]["ci_method"] == "wald"  # default_ci("wald")
    entry = res["models"][0]
    assert {"name", "n_params", "loglik", "aic", "bic", "parameters", "predicted"} <= set(entry)
    assert set(entry["predicted"]) == set(res["observed"])
    for f in ("onsets.json", "comparison.json", "comparison.md", "per_participant.md", "onset_comparison.png",
              "onset_models_best3.png"):
        assert (tmp_path / f).is_file(), f


def test_onsets_per_participant_fits_do_not_depend_on_jobs(real_data, tmp_path):
    """Each participant's fit of the best model, in parallel or not, gives the same rows in participant order."""
    import pandas as pd

    from vvsteer.cli.onsets import run_onsets

    frame = pd.read_csv(real_data / "steering_onsets" / "magnitudedata.csv")
    csv = tmp_path / "three.csv"
    frame[frame["pNum"].isin([3, 1, 2])].to_csv(csv, index=False)
    one = run_onsets(csv, models=("wald",), per_participant="best", jobs=1)
    two = run_onsets(csv, models=("wald",), per_participant="best", jobs=2)
    rows = one["per_participant"]["wald"]
    assert [r["group"] for r in rows] == ["participant 1", "participant 2", "participant 3"]
    assert rows == two["per_participant"]["wald"]
    assert one["goal"]["per_participant"]["wald"]["n_participants"] == 3
    for r in rows:
        assert r["n_trials"] == sum(r["observed"][h]["n"] for h in r["observed"])
        assert isinstance(r["meets_goal"], bool)
    prof = run_onsets(csv, models=("wald",), per_participant="best", jobs=2, participant_ci="profile")
    assert prof["config"]["participant_ci"] == "profile" and one["config"]["participant_ci"] == "wald"
    for r, w in zip(prof["per_participant"]["wald"], rows):
        assert r["ci_method"] == "profile" and r["loglik"] == w["loglik"]
        for p, v in r["parameters"].items():
            assert v["ci"][0] < v["value"] < v["ci"][1], (r["group"], p, v)
    with pytest.raises(ValueError, match="participant_ci"):
        run_onsets(csv, models=("wald",), participant_ci="bootstrap")


# the real design: trials per heading before the early-response exclusion, as in magnitudedata.csv
REAL_COUNTS = {1.0: 3547, 2.0: 3496}
# truths: the best model at its pooled real-data estimate (docs/real_data.md §2c); the others at interior values
# near their real-data fits (leak and gate away from their bound 0, where a Wald interval cannot cover)
COVERAGE_TRUTHS = {
    "collapsing_t0_spread": {"k_per_rad_s": 104.3, "sigma_per_sqrt_s": 1.189, "bound_tau_s": 0.5141, "t0_s": 0.2146,
                             "st0_s": 0.2126},
    "t0_spread": {"k_per_rad_s": 110.0, "sigma_per_sqrt_s": 1.0, "t0_s": 0.13, "st0_s": 0.06},
    "collapsing": {"k_per_rad_s": 90.0, "sigma_per_sqrt_s": 1.0, "bound_tau_s": 1.0, "t0_s": 0.13},
    "ddm_egocentric": {"k_per_rad_s": 110.0, "sigma_per_sqrt_s": 1.0, "t0_s": 0.13},
    "leaky": {"k_per_rad_s": 110.0, "sigma_per_sqrt_s": 1.0, "leak_per_s": 2.0, "t0_s": 0.13},
    "gated": {"k_per_rad_s": 110.0, "sigma_per_sqrt_s": 1.0, "gate_rad": 0.005, "t0_s": 0.13},
    "discrete_egocentric": {"k_per_rad_s": 115.5981, "sigma_per_sqrt_s": 1.0009, "t0_s": 0.1294},
}


# t0_spread: 150 data sets at two truths, the one above and its real-data estimate (where fits used to be trapped at a
# bound: docs/real_data.md §2c). Its first 50 sets at k = 110 (the seeds [2026, i] every model uses) covered 82–92 %,
# the next 100 90–98 %; 150 measure the rate to about ±4 %.
COVERAGE_CASES = [pytest.param(n, t, 150 if n == "t0_spread" else 50, id=n) for n, t in COVERAGE_TRUTHS.items()] + [
    pytest.param("t0_spread", {"k_per_rad_s": 221.0672, "sigma_per_sqrt_s": 2.0458, "t0_s": 0.2705, "st0_s": 0.253},
                 150, id="t0_spread-real_data_estimate")]


@pytest.mark.study  # 50 fits per model (150 for t0_spread), Wald and profile, 2–8 min each on 2 cores
@pytest.mark.parametrize("name, truth, n_fits", COVERAGE_CASES)
def test_onset_model_interval_coverage(real_data, name, truth, n_fits):
    """95 % intervals of each onset model over 50 data sets (150 for t0_spread) simulated with the real design, each
    fitted from the model's default start like real data (docs/real_data.md §2c reports the measurement): the
    intervals of the method ``vvsteer onsets`` reports by default (``default_ci``: profile for leaky, collapsing and
    discrete_corrected, Wald otherwise)
    must cover each parameter at a rate compatible with 0.95 (a fit without an interval counts as a miss; two-sided
    binomial test, p ≥ 0.01)."""
    from vvsteer.identification import onset_models as M

    m = M.build_models([name], real_data / "steering_onsets")[name]
    res = M.interval_coverage(m, truth, REAL_COUNTS, n_fits=n_fits, n_jobs=2, progress=False, profile=True)
    rates, pvals = ((res["profile"], res["profile_binom_p"]) if M.default_ci(name) == "profile"
                    else (res["per_parameter"], res["binom_p"]))
    print(name, M.default_ci(name), {p: f"{v['covered']}/{res['n_fits']}" for p, v in rates.items()})
    for p, pval in pvals.items():
        assert pval >= 0.01, (p, rates[p])


def test_interval_coverage_is_reproducible_and_independent_of_jobs():
    from vvsteer.identification import onset_models as M

    m = M.build_models(["wald"])["wald"]
    truth = {"k_per_rad_s": 120.0, "sigma_per_sqrt_s": 0.9, "t0_s": 0.12}
    one = M.interval_coverage(m, truth, {1.0: 300, 2.0: 300}, n_fits=3, progress=False)
    two = M.interval_coverage(m, truth, {1.0: 300, 2.0: 300}, n_fits=3, progress=False, n_jobs=2)
    assert [f["values"] for f in one["fits"]] == [f["values"] for f in two["fits"]]
    assert one["per_parameter"]["k_per_rad_s"]["covered"] <= 3 and one["n_fits"] == 3
    lo, hi = one["per_parameter"]["t0_s"]["rate_ci95"]
    assert 0.0 <= lo <= one["per_parameter"]["t0_s"]["rate"] <= hi <= 1.0
    with pytest.raises(ValueError, match="truth lacks"):
        M.interval_coverage(m, {"k_per_rad_s": 1.0}, {1.0: 10}, n_fits=1)
    with pytest.raises(ValueError, match="n_fits"):
        M.interval_coverage(m, truth, {1.0: 10}, n_fits=0)


def test_bootstrap_intervals_of_the_wald_model():
    """Nonparametric bootstrap (trials resampled within heading): percentile intervals near the Wald intervals
    for a nearly quadratic likelihood, reproducible from the seed, and the Hessian errors kept."""
    from vvsteer.identification import onset_models as M

    m = M.build_models(["wald"])["wald"]
    truth = {"k_per_rad_s": 120.0, "sigma_per_sqrt_s": 0.9, "t0_s": 0.12}
    d = M.simulate_onsets(m, truth, 400, seed=11)
    wald = M.fit_model(m, d, start=truth)
    boot = M.fit_model(m, d, ci="bootstrap", start=truth, n_boot=40, seed=4)
    assert boot.ci_method == "bootstrap" and boot.to_dict()["ci_method"] == "bootstrap"
    assert boot.values == wald.values and boot.stderr == wald.stderr
    for p in truth:
        lo, hi = boot.ci[p]
        assert lo < boot.values[p] < hi
        assert (hi - lo) == pytest.approx(wald.ci[p][1] - wald.ci[p][0], rel=0.35), (p, boot.ci, wald.ci)
    few = M.bootstrap_ci(m, d, wald.values, n_boot=3, seed=4)
    assert M.bootstrap_ci(m, d, wald.values, n_boot=3, seed=4, n_jobs=2) == few  # seeds do not depend on jobs
    assert M.bootstrap_ci(m, d, wald.values, n_boot=3, seed=5) != few
    with pytest.raises(ValueError, match="n_boot"):
        M.bootstrap_ci(m, d, wald.values, n_boot=1)
    with pytest.raises(ValueError, match="bootstrap"):
        M.fit_model(m, d, ci="jackknife")


def test_onsets_command_bootstrap_intervals(real_data):
    """``vvsteer onsets --ci bootstrap``: percentile intervals of the pooled fit, B and the seed in the config."""
    from vvsteer.cli.onsets import run_onsets

    csv = real_data / "steering_onsets" / "magnitudedata.csv"
    res = run_onsets(csv, models=("wald",), ci="bootstrap", per_participant="none", jobs=1, n_boot=4, seed=7)
    entry = res["models"][0]
    assert entry["ci_method"] == "bootstrap" and res["config"]["seed"] == 7 and res["config"]["n_boot"] == 4
    for p, v in entry["parameters"].items():
        lo, hi = v["ci"]
        assert lo <= hi and np.isfinite(v["stderr"]), p
