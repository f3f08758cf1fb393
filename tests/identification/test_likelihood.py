"""Likelihoods of the fits: the Gaussian profile likelihood, Hessian errors, intervals, recovery and coverage."""
from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats

from vvsteer.identification.continuous import fit_continuous
from vvsteer.identification.likelihood import (
    GaussianBlocks,
    akaike_weights,
    analyse,
    information_criteria,
    profile_loglik,
)
from vvsteer.identification.logs import validate
from vvsteer.model import SteeringConfig, simulate

TRUTH = {"K_s": 2.3, "T_P_s": 1.6, "c": 0.8}
COLS = ("t_s", "x_m", "y_m", "y_target_m", "psi_rad", "yaw_rate_rad_s", "steering_wheel_angle_rad")


def _line_model(n=400, seed=0, sigma=0.3):
    """y = a + b·x + N(0, σ²): a model whose MLE, covariance and intervals are known in closed form."""
    rng = np.random.default_rng(seed)
    x = np.linspace(-1, 1, n)
    y = 1.5 + 0.7 * x + rng.normal(0, sigma, n)
    X = np.column_stack([np.ones(n), x])
    return GaussianBlocks(names=("a", "b"), theta=np.zeros(2), lower=np.array([-10.0, -10.0]),
                          upper=np.array([10.0, 10.0]), predict=lambda th: [X @ th], observed=[y],
                          block_names=("y",), jacobian=lambda th: X), X, y


@pytest.mark.parametrize("ci", ["wald", "profile", "bootstrap"])
def test_linear_gaussian_model_matches_closed_form(ci):
    model, X, y = _line_model()
    lik = analyse(model, ci=ci, n_boot=150, seed=1)
    beta, *_ = np.linalg.lstsq(X, y, rcond=None)
    np.testing.assert_allclose(lik.theta, beta, atol=1e-8)
    n = y.size
    s2 = float(np.sum((y - X @ beta) ** 2)) / n  # MLE of σ²
    assert lik.loglik == pytest.approx(-0.5 * n * (math.log(2 * math.pi * s2) + 1))
    assert lik.n_params == 3 and lik.n_obs == n
    se = np.sqrt(np.diag(s2 * np.linalg.inv(X.T @ X)))  # the inverse observed information
    np.testing.assert_allclose(lik.stderr, se, rtol=1e-4)
    ic = lik.criteria
    assert ic["aic"] == pytest.approx(6 - 2 * lik.loglik) and ic["bic"] == pytest.approx(3 * math.log(n) - 2 * lik.loglik)
    # profile intervals of a linear model: beta ± sqrt(χ²₁)·se exactly (σ profiled); bootstrap within 15 %
    half = math.sqrt(stats.chi2.ppf(0.95, 1)) * se
    rtol = {"wald": 1e-4, "profile": 0.02, "bootstrap": 0.2}[ci]
    np.testing.assert_allclose(lik.ci[:, 1] - lik.ci[:, 0], 2 * half, rtol=rtol)
    assert np.all(lik.ci[:, 0] < lik.theta) and np.all(lik.theta < lik.ci[:, 1])
    assert lik.at_bound == () and lik.converged


def test_parameter_at_bound_is_flagged():
    model, _, _ = _line_model()
    model.upper = np.array([1.0, 10.0])  # the MLE of a (1.5) lies above: the estimate stops at the bound
    lik = analyse(model, ci="profile")
    assert lik.at_bound == ("a",) and math.isnan(lik.stderr[0])
    assert lik.ci[0, 1] == 1.0  # the interval reaches the bound
    assert any("a at its bound" in n for n in lik.notes)


def test_two_blocks_profile_both_variances():
    rng = np.random.default_rng(3)
    y1 = 2.0 + rng.normal(0, 0.1, 200)
    y2 = 2.0 + rng.normal(0, 1.0, 50)
    model = GaussianBlocks(names=("m",), theta=np.array([0.0]), lower=np.array([-5.0]), upper=np.array([5.0]),
                           predict=lambda th: [np.full(200, th[0]), np.full(50, th[0])], observed=[y1, y2],
                           block_names=("a", "b"))
    lik = analyse(model, ci="wald")
    # MLE with block variances: the weighted mean with weights n_b/RSS_b at the solution
    m = lik.theta[0]
    w1, w2 = 200 / np.sum((y1 - m) ** 2), 50 / np.sum((y2 - m) ** 2)
    assert m == pytest.approx((w1 * y1.sum() + w2 * y2.sum()) / (w1 * 200 + w2 * 50), rel=1e-6)
    assert lik.n_params == 3 and set(lik.sigma) == {"a", "b"}
    assert lik.sigma["a"] == pytest.approx(0.1, rel=0.15) and lik.sigma["b"] == pytest.approx(1.0, rel=0.25)
    assert profile_loglik(model, [m]) > profile_loglik(model, [m + 0.01])


def test_information_criteria_and_weights():
    ic = information_criteria(-100.0, 3, 50)
    assert ic["aic"] == 206.0 and ic["bic"] == pytest.approx(3 * math.log(50) + 200)
    w = akaike_weights([10.0, 12.0, 30.0])
    assert w.sum() == pytest.approx(1.0) and w[0] / w[1] == pytest.approx(math.e)


def _continuous_logs(n, seed, n_cones=10):
    cfg = SteeringConfig(driver="continuous", K_s=TRUTH["K_s"], T_P_s=TRUTH["T_P_s"], W_vis=0.5, alpha=0.6,
                         n_cones=n_cones)
    res = simulate(cfg, n_runs=n, seed=seed, record=True)
    return [validate({c: res.timeseries[i][c] for c in COLS}) for i in range(n) if not res.diverged[i]]


def _coverage(logs, ci):
    start = SteeringConfig(driver="continuous", alpha=0.6)
    hits = {k: 0 for k in TRUTH}
    fits = []
    for log in logs:
        f = fit_continuous(log, "K,T_P,c", config=start, ci=ci)
        fits.append(f)
        for k, v in TRUTH.items():
            hits[k] += f.ci[k][0] <= v <= f.ci[k][1]
    return hits, fits


def test_continuous_recovery_within_intervals():
    """~10 simulated logs (short slaloms): the Wald 95 % intervals cover the truth in at least 8 of 10."""
    logs = _continuous_logs(10, seed=77, n_cones=4)
    hits, fits = _coverage(logs, "wald")
    assert all(h >= len(logs) - 2 for h in hits.values()), hits
    for f in fits:
        assert f.likelihood.hessian == "exact" and f.converged and f.at_bound == ()
        assert np.isfinite(f.loglik) and f.n_params == 4
        for k in TRUTH:
            assert f.ci[k][0] < f.values[k] < f.ci[k][1]
    # one profile interval agrees with the Wald one (the likelihood is near quadratic)
    g = fit_continuous(logs[0], "K,T_P,c", config=SteeringConfig(driver="continuous", alpha=0.6), ci="profile")
    for k in TRUTH:
        np.testing.assert_allclose(g.ci[k], fits[0].ci[k], atol=0.3 * fits[0].stderr[k])


@pytest.mark.slow
def test_continuous_interval_coverage_100_fits():
    """Coverage of the 95 % profile and Wald intervals over 100 simulated fits (docs/lab_logs.md)."""
    logs = _continuous_logs(100, seed=2024)
    hits, fits = _coverage(logs, "profile")
    n = len(logs)
    wald = {k: sum(abs(f.values[k] - v) <= 1.959964 * f.stderr[k] for f in fits) for k, v in TRUTH.items()}
    print("profile coverage", {k: h / n for k, h in hits.items()}, "wald", {k: h / n for k, h in wald.items()})
    for h in list(hits.values()) + list(wald.values()):
        assert 0.88 * n <= h <= n


@pytest.mark.xfail(strict=True, reason="known bias of timing='threshold': the sensory noise scatters the evidence "
                   "|S_j| at the crossings, and the threshold-unit timing residuals k|S_j| - 1 dilute k and pull K "
                   "up, so k comes out ~15 % (4 s.e.) low and its interval misses the truth (1 of 100 covered); the "
                   "default timing='evidence' covers it (docs/lab_logs.md §8)")
def test_intermittent_intervals_cover_k():
    from vvsteer.identification.intermittent import fit_intermittent

    cfg = SteeringConfig(driver="intermittent", K_s=2.3, k=250.0, W_vis=0.5, alpha=0.6)
    res = simulate(cfg, n_runs=4, seed=99, record=True)
    covered = 0
    for i in range(4):
        log = validate({c: res.timeseries[i][c] for c in COLS})
        f = fit_intermittent(log, "K,c", config=SteeringConfig(driver="intermittent", alpha=0.6), ci="wald",
                             timing="threshold")
        assert f.converged and np.isfinite(f.loglik) and f.n_params == 5
        covered += f.ci["k"][0] <= 250.0 <= f.ci["k"][1]
    assert covered >= 3


def test_intermittent_evidence_residuals_cover_k():
    """With the default timing residuals in evidence units (where the sensory noise enters) the k intervals of the
    same four logs as the expected failure above cover the truth in at least 3 of 4 (docs/lab_logs.md §8)."""
    from vvsteer.identification.intermittent import fit_intermittent

    cfg = SteeringConfig(driver="intermittent", K_s=2.3, k=250.0, W_vis=0.5, alpha=0.6)
    res = simulate(cfg, n_runs=4, seed=99, record=True)
    covered = 0
    for i in range(4):
        log = validate({c: res.timeseries[i][c] for c in COLS})
        start = SteeringConfig(driver="intermittent", alpha=0.6)
        f = fit_intermittent(log, "K,c", config=start, ci="wald")
        g = fit_intermittent(log, "K,c", config=start, ci="wald", timing="threshold")
        assert f.converged and np.isfinite(f.loglik) and f.n_params == 5
        assert set(f.likelihood.sigma) == {"amplitude_rad", "evidence"}
        assert set(g.likelihood.sigma) == {"amplitude_rad", "threshold"}
        assert f.values["k"] > g.values["k"]  # the threshold-unit residuals dilute k
        covered += f.ci["k"][0] <= 250.0 <= f.ci["k"][1]
    assert covered >= 3
    with pytest.raises(ValueError, match="timing"):
        fit_intermittent(log, "K,c", config=start, timing="nope")


@pytest.mark.slow  # about 2.5 minutes: 100 simulated intermittent logs, each fitted with profile and Wald intervals
def test_intermittent_interval_coverage_100_fits():
    """Coverage of the 95 % intervals of K, c and k over 100 simulated intermittent logs (docs/lab_logs.md §8):
    nominal for the default fit (timing="evidence"), profile and Wald intervals, for every parameter; near zero
    for k with the threshold residuals."""
    from vvsteer.identification.intermittent import fit_intermittent

    cfg = SteeringConfig(driver="intermittent", K_s=2.3, k=250.0, W_vis=0.5, alpha=0.6)
    truth = {"K_s": 2.3, "c": 0.8, "k": 250.0}
    z = float(stats.norm.ppf(0.975))
    res = simulate(cfg, n_runs=100, seed=2024, record=True)
    profile = dict.fromkeys(truth, 0)
    wald = dict.fromkeys(truth, 0)
    threshold_k = 0
    n = 0
    for i in range(100):
        if res.diverged[i]:
            continue
        n += 1
        log = validate({c: res.timeseries[i][c] for c in COLS})
        start = SteeringConfig(driver="intermittent", alpha=0.6)
        f = fit_intermittent(log, "K,c", config=start)  # the defaults: timing="evidence", ci="profile"
        assert f.likelihood.ci_method == "profile" and set(f.likelihood.sigma) == {"amplitude_rad", "evidence"}
        for name, v in truth.items():
            profile[name] += f.ci[name][0] <= v <= f.ci[name][1]
            est, se = f.values[name], f.stderr[name]
            if name == "k":  # the Wald interval of log k, transformed
                lo, hi = est * math.exp(-z * se / est), est * math.exp(z * se / est)
            else:
                lo, hi = est - z * se, est + z * se
            wald[name] += lo <= v <= hi
        g = fit_intermittent(log, "K,c", config=start, ci="wald", timing="threshold")
        threshold_k += g.ci["k"][0] <= 250.0 <= g.ci["k"][1]
    print("coverage: profile", {k: h / n for k, h in profile.items()}, "wald", {k: h / n for k, h in wald.items()},
          "threshold k (wald)", threshold_k / n)
    assert n >= 90
    for h in list(profile.values()) + list(wald.values()):
        assert 0.88 * n <= h <= n
    assert threshold_k <= 0.2 * n
