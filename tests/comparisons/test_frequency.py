"""Empirical (multisine, cross-spectral) frequency responses and the ``vvsteer freq`` study."""
from __future__ import annotations

import argparse
import json

import numpy as np
import pytest

from vvsteer.comparisons import frequency as fr
from vvsteer.model import SteeringConfig
from vvsteer.model import linear as lin

SMALL = fr.Multisine(period_samples=2048, n_periods=4, n_lines=16)
LINEAR = SteeringConfig(driver="continuous", kinematics="small_angle", omega_star_mode="arc_small_angle")


def test_multisine_lines_and_path():
    cfg = SteeringConfig()
    ks, w, amp, ph = SMALL.lines(cfg.dt_s)
    assert np.all(np.diff(ks) > 0) and ks[0] >= 1 and 0.25 < w[0] < 0.35 and w[-1] <= 12.0 * 1.05
    assert np.allclose(w, ks * 2 * np.pi / (2048 * cfg.dt_s))
    path = SMALL.path(cfg)
    assert path.length_m == pytest.approx(4 * 2048 * cfg.dt_s * cfg.speed_m_s)
    # periodic in x with one period of the excitation
    x = np.linspace(0, 200, 50)
    period_x = 2048 * cfg.dt_s * cfg.speed_m_s
    assert path.y(x + period_x) == pytest.approx(path.y(x), abs=1e-3)


def test_multisine_bad_input():
    with pytest.raises(ValueError, match="n_periods"):
        fr.Multisine(n_periods=1)
    with pytest.raises(ValueError, match="omega_min_rad_s"):
        fr.Multisine(omega_min_rad_s=5.0, omega_max_rad_s=1.0)
    with pytest.raises(ValueError, match="Nyquist"):
        fr.Multisine(omega_max_rad_s=400.0).lines(0.01)
    with pytest.raises(ValueError, match="base frequency"):
        fr.Multisine(period_samples=256, omega_min_rad_s=0.3).lines(0.01)


def test_noise_free_linear_simulation_equals_discrete_analytic_loop():
    """The cross-spectral estimate of the simulator equals the exact discrete loop (Euler, delay buffer)."""
    cfg = LINEAR.replace(sigma_vis_rad_s=0.0, sigma_ves_rad_s=0.0)
    emp = fr.empirical_response(cfg, SMALL, n_runs=1)
    Ld = emp.analytic["loop_discrete"]
    assert np.max(np.abs(emp.loop / Ld - 1.0)) < 1e-4
    assert np.max(np.abs(emp.closed_loop / emp.analytic["closed_loop_discrete"] - 1.0)) < 1e-4


def test_continuous_analytic_response_agrees_with_empirical_estimate():
    """Default (exact-kinematics, noisy) simulator against the continuous L(s) with the exact delay."""
    emp = fr.empirical_response(SteeringConfig(driver="continuous"), SMALL, n_runs=8, seed=3)
    assert not emp.diverged.any()
    # below ~0.4 rad/s |L| > 20, so Δδ is small against the sensory noise: the estimate is poor there
    band = (emp.omega_rad_s >= 0.4) & (emp.omega_rad_s <= 6.0)
    # against the simulator's own discrete loop: only the sensory noise separates them
    rd = emp.loop[band] / emp.analytic["loop_discrete"][band]
    assert np.max(np.abs(rd - 1.0)) < 0.04
    assert np.max(np.abs(np.degrees(np.angle(rd)))) < 1.5
    # against the continuous L(s) with the exact delay: the Euler steps add ≲ 2.1° of lag below 6 rad/s
    gap = np.degrees(np.angle(emp.analytic["loop_discrete"][band] / emp.analytic["loop_continuous"][band]))
    assert np.all((gap < 0) & (gap > -2.5))
    ratio = emp.loop[band] / emp.analytic["loop_continuous"][band]
    assert np.max(np.abs(np.abs(ratio) - 1.0)) < 0.05
    assert np.max(np.abs(np.degrees(np.angle(ratio)))) < 4.0
    # the driver block Δδ → δ is (1/ΔT) e^{−0.2 s}/s; Euler integration adds Δt/2 of delay
    assert emp.driver_fit["gain_1_s"] == pytest.approx(2.5, rel=0.01)
    assert emp.driver_fit["delay_s"] == pytest.approx(0.205, abs=0.003)
    # crossover and phase margin of the estimate match the analytic margins
    m = lin.loop_margins(lin.driver_loop(SteeringConfig(driver="continuous")))
    cr = emp.crossover()
    assert cr["crossover_rad_s"] == pytest.approx(m["crossover_rad_s"], rel=0.05)
    assert cr["phase_margin_deg"] == pytest.approx(m["phase_margin_deg"], abs=3.0)
    # closed loop target → lateral position: against the simulator's discrete loop (noise only), and
    # against the continuous one up to the Euler lag (≈ Δt per integrator in the Y path)
    Td = emp.analytic["closed_loop_discrete"][band]
    assert np.max(np.abs(emp.closed_loop[band] / Td - 1.0)) < 0.05
    Tc = emp.analytic["closed_loop_continuous"][band]
    low = emp.omega_rad_s[band] <= 2.0
    assert np.max(np.abs(emp.closed_loop[band][low] / Tc[low] - 1.0)) < 0.08


def _driver_relative_error(r):
    """Normalised random error of Ĉ = Ĝ(y_t, δ)/Ĝ(y_t, Δδ) per line: each H1 estimate's
    √(1 − γ²)/(|γ|√(2 n_d)) (Bendat & Piersol, Random Data), combined as independent."""
    n_d = r.n_used_runs * (int(r.multisine.n_periods) - 1)  # segments averaged (the first period is dropped)
    eps = lambda g2: np.sqrt((1.0 - g2) / (2.0 * n_d * g2))
    return np.hypot(eps(r.coherence["d"]), eps(r.coherence["dd"]))


def test_intermittent_describing_function_is_reproducible_across_seeds():
    """Two independent seed sets give the same describing function (a consistent estimate): at every line
    of the band the two estimates differ by less than 4 of their combined standard errors.

    (A fixed 15 % bound, used before, is about one standard error at 0.6 rad/s with 4 runs: 8 of 16 other
    seed pairs exceeded it, the largest difference among them 3.2 standard errors.)"""
    cfg = SteeringConfig(driver="intermittent")
    a = fr.empirical_response(cfg, SMALL, n_runs=4, seed=11)
    b = fr.empirical_response(cfg, SMALL, n_runs=4, seed=12)
    band = (a.omega_rad_s >= 0.6) & (a.omega_rad_s <= 6.0)
    assert np.all(a.coherence["dd"][band] > 0.8)
    se = np.hypot(_driver_relative_error(a), _driver_relative_error(b))[band]
    assert np.all(se < 0.15)  # a precise enough estimate for the comparison to mean something
    assert np.max(np.abs(a.driver[band] / b.driver[band] - 1.0) / se) < 4.0
    assert a.driver_fit["delay_s"] == pytest.approx(b.driver_fit["delay_s"], abs=0.03)
    assert a.driver_fit["gain_1_s"] == pytest.approx(b.driver_fit["gain_1_s"], rel=0.08)
    # the same seed reproduces the estimate exactly
    c = fr.empirical_response(cfg, SMALL, n_runs=4, seed=11)
    assert np.array_equal(a.driver, c.driver)


def test_study_saves_required_files(tmp_path):
    st = fr.frequency_study(alphas=(0.0, 0.5, 1.0), n_runs=2, n_runs_frf=2, multisine=SMALL,
                            intermittent_alphas=(1.0,), progress=False)
    paths = st.save(tmp_path)
    for name in ("bode_vehicle.png", "loop_bode.png", "nyquist.png", "frf_intermittent.png", "margins.json",
                 "frequency.json"):
        assert (tmp_path / name).stat().st_size > 0
    rows = json.loads((tmp_path / "margins.json").read_text())
    assert [r["alpha"] for r in rows] == [0.0, 0.5, 1.0]
    for r in rows:
        assert {"alpha", "crossover_rad_s", "phase_margin_deg", "gain_margin_db", "stable"} <= set(r)
        assert "config" in r and "seed" in r
        assert isinstance(r["stable"], bool)
    assert rows[-1]["stable"] and rows[-1]["intermittent_empirical"]["crossover_rad_s"] > 0
    assert paths["margins"].name == "margins.json"
    json.loads((tmp_path / "frequency.json").read_text())


def test_cli_freq_json(tmp_path, capsys):
    from vvsteer.cli import freq

    parser = argparse.ArgumentParser()
    freq.register(parser.add_subparsers(dest="command"))
    args = parser.parse_args(["freq", "--out", str(tmp_path), "--json", "--alphas", "0.4,1", "--n-runs", "2",
                              "--n-runs-frf", "2", "--intermittent-alphas", "", "--no-progress"])
    assert args.func(args) == 0
    rows = json.loads(capsys.readouterr().out)
    assert [r["alpha"] for r in rows] == [0.4, 1.0]
    assert (tmp_path / "margins.json").exists() and (tmp_path / "frf_intermittent.png").exists()
    bad = parser.parse_args(["freq", "--out", str(tmp_path), "--alphas", "x"])
    with pytest.raises(ValueError, match="--alphas"):
        bad.func(bad)
    bad = parser.parse_args(["freq", "--out", str(tmp_path), "--W-vis", "2"])
    with pytest.raises(ValueError, match="--W-vis"):
        bad.func(bad)


def test_washout_loop_matches_noise_free_simulation():
    """With a yaw washout (engine's discrete filter) the simulator still equals the discrete analytic loop."""
    cfg = LINEAR.replace(sigma_vis_rad_s=0.0, sigma_ves_rad_s=0.0,
                         cueing={"kind": "washout", "washout_break_hz": 0.05, "washout_order": 2})
    emp = fr.empirical_response(cfg, SMALL, n_runs=1)
    # slowest closed-loop pole ≈ −0.26 1/s: the start transient leaves ~0.5 % after one period
    assert np.max(np.abs(emp.loop / emp.analytic["loop_discrete"] - 1.0)) < 5e-3
    no_wash = fr.empirical_response(LINEAR.replace(sigma_vis_rad_s=0.0, sigma_ves_rad_s=0.0), SMALL, n_runs=1)
    assert np.max(np.abs(emp.loop / no_wash.loop - 1.0)) > 0.05  # the washout changes the loop


def test_washout_margins_and_intermittent_equivalents_tables():
    rows = fr.washout_margins(break_hz=(0.0, 0.5), orders=(2,), alphas=(1.0,))
    assert [r["washout_break_hz"] for r in rows] == [0.0, 0.5]
    assert rows[0]["stable"] and not rows[1]["stable"]  # 2nd-order 0.5 Hz yaw washout destabilises the loop
    assert rows[1]["slowest_pole_real_1_s"] > 0
    eq = fr.intermittent_equivalents(name="k", values=(100.0, 1000.0), multisine=SMALL, n_runs=2, seed=2)
    assert [r["k"] for r in eq] == [100.0, 1000.0]
    # a larger accumulator gain gives a faster (shorter-delay) equivalent driver
    assert eq[1]["driver_delay_s"] < eq[0]["driver_delay_s"]
