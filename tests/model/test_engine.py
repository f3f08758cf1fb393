"""Core engine: equations against the paper/spec, the plain-loop reference, seeds, noise, bad input."""
import json
import math

import numpy as np
import pytest

from vvsteer.bench import plain_run
from vvsteer.model import DEG, SteeringConfig, prepare, run_seeds, simulate
from vvsteer.model.primitives import motor_primitive, motor_primitive_rate, prediction_primitive
from vvsteer.model.engine.dispatch import noise_block_sizes, run_chunk
from vvsteer.model.engine.streams import RunStreams
from vvsteer.model.simulator import per_run_values
from vvsteer.model.task import desired_yaw_rate, slalom_path
from vvsteer.model.vehicle import (discretise, fitted_2state, single_track, steady_state_yaw_gain)


# ----------------------------------------------------------------------------- vehicle
def test_fitted_vehicle_steady_state():
    veh = fitted_2state()
    q_ss = -np.linalg.solve(veh.A, veh.B)[:, 0]
    assert q_ss == pytest.approx([-1.808, 0.5103], abs=5e-4)
    assert steady_state_yaw_gain(veh) == pytest.approx(0.5103, abs=5e-5)
    assert sorted(np.linalg.eigvals(veh.A).real) == pytest.approx([-6.89, -5.76], abs=0.01)


@pytest.mark.parametrize("i_s", [10.0, 11.0, 12.0, 12.5])
def test_single_track_steady_state(i_s):
    assert steady_state_yaw_gain(single_track(steering_ratio=i_s)) == pytest.approx(0.510, abs=1e-9)


def test_single_track_baseline_matrix():
    A = np.asarray(single_track().A)
    assert A == pytest.approx(np.array([[-7.14154, -19.02354], [0.21647, -8.04488]]), abs=2e-5)


def test_single_track_rejects_implausible_ratio():
    with pytest.raises(ValueError, match="steering_ratio"):
        single_track(steering_ratio=5.0)


# ----------------------------------------------------------------------------- primitives
def test_motor_primitive_shape():
    Gd = motor_primitive_rate(0.4, 0.01)
    t = np.arange(Gd.size) * 0.01
    assert Gd.size == 41 and t[-1] == pytest.approx(0.4)
    assert np.trapezoid(Gd, t) == pytest.approx(1.0, abs=1e-12)
    assert Gd[0] == 0.0 and Gd[-1] == 0.0
    assert int(np.argmax(Gd)) == 20 and Gd[20] == pytest.approx(4.67, abs=0.01)
    G = motor_primitive(0.4, 0.01)
    assert G[0] == 0.0 and G[-1] == pytest.approx(1.0, abs=1e-12)


def test_prediction_primitive_pinned():
    F, g = discretise(fitted_2state(), 0.01)
    H = prediction_primitive(F, g)
    assert H.size == 201 and H[0] == 0.0 and H[-1] == 0.0 and H[1] == 1.0
    assert np.all(np.abs(H[180:]) < 1e-3)  # ≈ 0 by 2 s
    assert H.min() < 0  # the yaw-rate overshoot makes H negative for a while
    pinned = {10: 0.9757355443988607, 20: 0.7910539943577304, 40: 0.13512870082853523,
              60: -0.026548974633414657, 100: -0.011285175315727702}
    for i, v in pinned.items():
        assert H[i] == pytest.approx(v, rel=1e-9)


# ----------------------------------------------------------------------------- task
def test_slalom_path_and_start():
    path = slalom_path(3.0, 62.5, 10)
    assert path.length_m == 625.0
    assert path.y(62.5 * 0.5) == pytest.approx(3.0) and path.y(62.5 * 1.5) == pytest.approx(-3.0)
    X0, Y0, psi0 = path.start_state()
    assert (X0, Y0) == (0.0, 0.0) and psi0 == pytest.approx(0.1497, abs=1e-4)


def test_desired_yaw_rate_forms_agree_for_small_angles():
    v, T_P = 19.444, 1.8
    X, Y, psi, y_t = 0.0, 0.1, 0.01, 0.4
    arc = desired_yaw_rate(X, Y, psi, math.cos(psi), math.sin(psi), y_t, v, T_P, 0)
    small = desired_yaw_rate(X, Y, psi, math.cos(psi), math.sin(psi), y_t, v, T_P, 1)
    bearing = desired_yaw_rate(X, Y, psi, math.cos(psi), math.sin(psi), y_t, v, T_P, 2)
    assert arc == pytest.approx(small, rel=1e-3)
    assert bearing == pytest.approx(arc / 2, rel=1e-2)  # the bearing form is half as aggressive


def test_compiled_divisions_follow_numpy_semantics():
    """The kernels' helpers never raise on 0/0, whichever caller compiled them first.

    numba's default error model raises ZeroDivisionError; a helper first compiled from Python and
    cached that way once made the lock-step kernel fail on its unused rows.
    """
    from vvsteer.model.controllers import continuous_rate
    from vvsteer.model.perception import vestibular_cue
    from vvsteer.model.task import arc_yaw_rate

    with np.errstate(all="ignore"):
        assert math.isnan(arc_yaw_rate(0.0, 0.0, 19.4))
        assert math.isnan(desired_yaw_rate(0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 19.4, 0.0, 1))
        assert math.isinf(continuous_rate(1.0, 0.0))
        assert vestibular_cue(1.0, 0.0, 0.0, True) == 0.0
    few = simulate(SteeringConfig(), n_runs=17, seed=3)  # lock-step kernel with 15 unused rows
    assert np.isfinite(few.J_tot).all()


# ----------------------------------------------------------------------------- closed loop
def test_noise_free_run_tracks_path():
    cfg = SteeringConfig(sigma_vis_rad_s=0.0, sigma_ves_rad_s=0.0, sigma_m=0.0)
    r = simulate(cfg, record=True)
    ts = r.timeseries[0]
    err = ts["y_m"] - ts["y_target_m"]
    assert not r.diverged[0]
    assert np.abs(err).max() < 1.5  # bounded error on a ±3 m slalom
    assert 20 <= r.n_adjustments[0] <= 400  # 0.6–12 adjustments per second
    assert r.n_samples[0] == pytest.approx(625 / (70 / 3.6) / 0.01, rel=0.01)
    # peak yaw rate below the path's 8.44 °/s (the model cuts corners)
    assert 4.0 < math.degrees(r.peak_yaw_rate_rad_s[0]) < 8.44


def test_continuous_delay_is_exactly_0_2_s():
    """An impulse in the visual cue at step j changes δ̇ first at step j + 20 (0.2 s)."""
    cfg = SteeringConfig(driver="continuous", sigma_vis_rad_s=1.0, sigma_ves_rad_s=0.0)
    prep = prepare(cfg)
    vals = per_run_values(cfg, 1, {})
    j = 300
    n_s, n_m = noise_block_sizes(prep)
    ddots = []
    for impulse in (0.0, 1e-3):
        ns = np.zeros(n_s)
        ns[2 * j] = impulse  # ν_vis of step j (sensory numbers are drawn vis, ves per step)
        orig = RunStreams.fill

        def fake_fill(self, seeds, a, b, ns=ns):
            a[0] = ns
            b[0] = 0.0
        RunStreams.fill = fake_fill
        try:
            out, adj, ts = run_chunk(prep, run_seeds(0, 1), vals, [0], 1, (n_s, n_m))
        finally:
            RunStreams.fill = orig
        ddots.append(ts[0]["steering_rate_rad_s"])
    diff = np.flatnonzero(np.abs(ddots[1] - ddots[0]) > 0)
    assert diff[0] == j + 20
    assert (ddots[1] - ddots[0])[j + 20] == pytest.approx(-2.04 * 0.5 * 1e-3 / 0.4, rel=1e-12)


@pytest.mark.parametrize("driver", ["intermittent", "continuous"])
def test_engine_equals_plain_loop(driver):
    cfg = SteeringConfig(driver=driver)
    seeds = run_seeds(2024, 3)
    r = simulate(cfg, seeds=seeds, record=True)
    for i, ss in enumerate(seeds):
        p = plain_run(cfg, ss)
        assert r.n_samples[i] == p["n_samples"]
        assert r.J_path[i] == pytest.approx(p["J_path"], rel=1e-10)
        assert r.J_steer[i] == pytest.approx(p["J_steer"], rel=1e-10)
        np.testing.assert_allclose(r.timeseries[i]["steering_wheel_angle_rad"], p["delta"], atol=1e-12)
        if driver == "intermittent":
            t, amp = r.adjustments[i]
            assert len(t) == len(p["adjustments"])
            np.testing.assert_allclose(amp, [a for _, a in p["adjustments"]], rtol=1e-9)


def test_batch_equals_single_runs():
    cfg = SteeringConfig()
    alphas = np.linspace(0, 1, 40)
    batch = simulate(cfg, n_runs=40, seed=5, alpha=alphas)
    seeds = run_seeds(5, 40)
    for i in (0, 17, 31, 32, 39):  # includes runs on both sides of a kernel chunk boundary
        single = simulate(cfg, seeds=[seeds[i]], alpha=alphas[i])
        assert single.J_tot[0] == batch.J_tot[i]
        assert single.n_adjustments[0] == batch.n_adjustments[i]
    # reversed order gives the same per-run numbers
    rev = simulate(cfg, seeds=seeds[::-1], alpha=alphas[::-1])
    np.testing.assert_array_equal(rev.J_tot[::-1], batch.J_tot)


def test_same_seed_same_numbers_and_different_seeds_differ():
    a = simulate(n_runs=3, seed=1)
    b = simulate(n_runs=3, seed=1)
    c = simulate(n_runs=3, seed=2)
    np.testing.assert_array_equal(a.J_tot, b.J_tot)
    assert not np.any(a.J_tot == c.J_tot)
    assert a.seeds[2] == {"entropy": 1, "spawn_key": [2]}


@pytest.mark.parametrize("mode,scale", [("per_sample", 1.0), ("density", 10.0), ("evidence_step", 100.0)])
def test_noise_statistics_per_mode(mode, scale):
    """Per-sample std: σ (per_sample), σ/√Δt (density), σ·1 s/Δt (evidence_step), at Δt = 0.01 s.

    The stronger modes make the loop diverge within seconds; the statistics use the samples run.
    """
    sigma = 0.5 * DEG
    cfg = SteeringConfig(driver="continuous", noise_mode=mode, sigma_vis_rad_s=sigma, sigma_ves_rad_s=2 * sigma)
    r = simulate(cfg, n_runs=2, seed=3, record=True)
    for ts in r.timeseries:
        nu_vis = ts["omega_vis_rad_s"] - ts["yaw_rate_rad_s"]
        nu_ves = ts["omega_ves_rad_s"] - ts["yaw_rate_rad_s"]
        tol = 4 / np.sqrt(2 * nu_vis.size)  # 4 standard errors of a sample std
        assert np.std(nu_vis) == pytest.approx(sigma * scale, rel=tol)
        assert np.std(nu_ves) == pytest.approx(2 * sigma * scale, rel=tol)
        assert abs(np.corrcoef(nu_vis, nu_ves)[0, 1]) < 4 / np.sqrt(nu_vis.size)
    if mode == "per_sample":  # Eq. 4 recovers r ≈ σ⁻² at α = 1
        assert not r.diverged.any()
        r_vis, r_ves = r.reliabilities()
        tol = 4 * np.sqrt(2 / r.n_samples.min())
        assert r_vis == pytest.approx(np.full(2, sigma ** -2), rel=tol)
        assert r_ves == pytest.approx(np.full(2, (2 * sigma) ** -2), rel=tol)


def test_cue_integration_bias_and_rescaling():
    """α = 0.4: ω̂ ≈ (W_vis + α W_ves) ω; with rescaling (B) unbiased, vestibular noise σ/α."""
    cfg = SteeringConfig(driver="continuous", alpha=0.4)
    r = simulate(cfg, n_runs=1, seed=4, record=True)
    ts = r.timeseries[0]
    gain = np.polyfit(ts["yaw_rate_rad_s"], ts["omega_hat_rad_s"], 1)[0]
    assert gain == pytest.approx(0.7, abs=0.02)
    rb = simulate(cfg.replace(vestibular_rescaling=True), n_runs=1, seed=4, record=True).timeseries[0]
    assert np.polyfit(rb["yaw_rate_rad_s"], rb["omega_hat_rad_s"], 1)[0] == pytest.approx(1.0, abs=0.02)
    assert np.std(rb["omega_ves_rad_s"] - rb["yaw_rate_rad_s"]) == pytest.approx(0.5 * DEG / 0.4, rel=0.05)


def test_divergence_is_flagged_with_finite_costs():
    cfg = SteeringConfig(driver="continuous", alpha=0.0, W_vis=0.2)
    r = simulate(cfg, n_runs=3, seed=0)
    assert r.diverged.all()
    assert np.all(np.isfinite(r.J_path)) and np.all(np.isfinite(r.J_steer)) and np.all(np.isfinite(r.J_tot))
    assert np.all(r.n_samples < prepare(cfg).n_nominal)
    # the rest of a diverged run is charged at the bound, so J_path lies between the path error and e_max²
    assert np.all(r.J_path > 1.0) and np.all(r.J_path <= cfg.max_lateral_error_m ** 2)
    json.dumps(r.summary(), allow_nan=False)


def test_k_acts_on_forms_identical_when_k_psi_equals_kK():
    base = SteeringConfig()
    a = simulate(base, n_runs=2, seed=8)
    b = simulate(base.replace(k_acts_on="yaw_rate_error", k=base.k * base.K_s), n_runs=2, seed=8)
    np.testing.assert_allclose(a.J_tot, b.J_tot, rtol=1e-9)


def test_options_run():
    """Every option of the spec's table runs and gives finite costs."""
    variants = [dict(sideslip=True), dict(omega_star_mode="arc_small_angle"), dict(omega_star_mode="bearing"),
                dict(omega_star_noise=True), dict(H_scaling="scaled_K_Gss"), dict(steer_cost_amplitude="planned"),
                dict(steer_cost_units="deg"), dict(vehicle_model="single_track"), dict(kinematics="small_angle"),
                dict(sigma_n=0.5, leak=0.5, gating=0.01, refractory_s=0.2), dict(tau_s=0.1, tau_m=0.05),
                dict(driver="continuous", steer_cost_cont_sum="time_average"), dict(path_amplitude_m=1.5),
                dict(k_acts_on="yaw_rate_error", k=600.0), dict(path_start="lead_in", lead_in_m=40.0)]
    for v in variants:
        r = simulate(SteeringConfig(**v), n_runs=2, seed=1)
        assert np.all(np.isfinite(r.J_tot)), v


def test_steer_cost_units_scale():
    a = simulate(n_runs=2, seed=1)
    b = simulate(SteeringConfig(steer_cost_units="deg"), n_runs=2, seed=1)
    np.testing.assert_allclose(b.J_steer, a.J_steer * (180 / np.pi) ** 2, rtol=1e-12)


# ----------------------------------------------------------------------------- config and bad input
def test_config_json_round_trip():
    cfg = SteeringConfig(alpha=0.4, driver="continuous", kalman={"sigma_u_deg": 1.0})
    assert SteeringConfig.from_json(cfg.to_json()) == cfg


@pytest.mark.parametrize("kw,name", [
    (dict(speed_m_s=0.0), "speed_m_s"), (dict(speed_m_s=-3.0), "speed_m_s"), (dict(alpha=-0.1), "alpha"),
    (dict(T_P_s=0.0), "T_P_s"), (dict(sigma_vis_rad_s=-1e-3), "sigma_vis_rad_s"),
    (dict(sigma_ves_rad_s=-1e-3), "sigma_ves_rad_s"), (dict(k=0.0), "k"), (dict(K_s=-1.0), "K_s"),
    (dict(dt_s=0.03), "dt_s"), (dict(K_s=float("nan")), "K_s"), (dict(alpha=float("inf")), "alpha"),
    (dict(noise_mode="white"), "noise_mode"), (dict(driver="human"), "driver"), (dict(W_vis=1.5), "W_vis"),
    (dict(sideslip="yes"), "sideslip"),
])
def test_bad_config_raises_naming_parameter(kw, name):
    with pytest.raises(ValueError, match=name):
        SteeringConfig(**kw)


def test_unknown_option_names_raise():
    with pytest.raises(ValueError, match="colour"):
        SteeringConfig().replace(colour="red")
    with pytest.raises(ValueError, match="colour"):
        SteeringConfig.from_dict({"colour": "red"})
    with pytest.raises(ValueError, match="colour"):
        simulate(n_runs=1, colour=np.ones(1))


@pytest.mark.parametrize("kw,name", [(dict(alpha=[0.5, -1.0]), "alpha"), (dict(K_s=[1.0, np.nan]), "K_s"),
                                     (dict(k=[0.0, 1.0]), "k"), (dict(W_vis=[0.2, 0.3, 0.4]), "W_vis")])
def test_bad_per_run_values(kw, name):
    with pytest.raises(ValueError, match=name):
        simulate(n_runs=2, **kw)


def test_bad_n_runs():
    with pytest.raises(ValueError, match="n_runs"):
        simulate(n_runs=0)
