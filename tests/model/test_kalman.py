"""Kalman perception (vvsteer.model.kalman), sensors and the LQG driver: relations to the static model."""
import math

import numpy as np
import pytest

from vvsteer.model import DEG, SteeringConfig, simulate
from vvsteer.model import kalman as KM
from vvsteer.model.adaptation import adapt_R, simulate_R_adapted
from vvsteer.model.sensors import (frequency_response, otolith_ss, scc_discrete, scc_ss)

SIG = 0.5 * DEG
W_SLALOM = math.pi * (70 / 3.6) / 62.5  # 0.977 rad/s


def kcfg(**kalman):
    return SteeringConfig(perception="kalman", kalman=kalman)


def model_and_gain(config, alpha=1.0):
    opts = KM.kalman_options(config)
    m = KM.internal_model(config, alpha, None, opts)
    return m, KM.estimator_gain(m, opts)


def open_loop_data(n=3000, alpha=1.0, seed=1, sig_vis=SIG, sig_ves=SIG):
    """Open-loop sinusoidal steering through the simulator's Euler plant, noisy cues."""
    from vvsteer.model.vehicle import discretise, fitted_2state

    F, g = discretise(fitted_2state(), 0.01, "euler")
    t = np.arange(n) * 0.01
    delta = 0.29 * np.sin(W_SLALOM * t)
    q = np.zeros(2)
    r = np.zeros(n)
    for i in range(1, n):
        q = F @ q + g * delta[i - 1]
        r[i] = q[1]
    rng = np.random.default_rng(seed)
    z_vis = r + sig_vis * rng.standard_normal(n)
    z_ves = alpha * r + sig_ves * rng.standard_normal(n)
    return delta, r, z_vis, z_ves


def engine_form_run(est, delta, z_vis, z_ves):
    """The engine's estimator recursion in plain numpy."""
    F, G, H, Kf, x = (np.array(a, float) for a in est)
    out = np.empty(z_vis.size)
    for i in range(z_vis.size):
        if i > 0:
            x = F @ x + G * delta[i - 1]
        x = x + Kf @ (np.array([z_vis[i], z_ves[i]]) - H @ x)
        out[i] = x[1]
    return out


# ------------------------------------------------------------------ limits and equivalences
def test_flat_prior_reproduces_equal_weights():
    _, K_inf = model_and_gain(kcfg(sigma_u_deg=math.inf))
    assert K_inf[1, 0] == 0.5 and K_inf[1, 1] == 0.5  # exactly W = 0.5/0.5
    _, K_big = model_and_gain(kcfg(sigma_u_deg=1e4))  # DARE with a very large Q
    np.testing.assert_allclose(K_big[1], [0.5, 0.5], atol=1e-6)
    np.testing.assert_allclose(K_big, K_inf, atol=1e-5)
    _, K_small = model_and_gain(kcfg(sigma_u_deg=1.0))
    assert np.all(K_small[1] < 0.1)  # a real prior moves the weights far from 0.5


@pytest.mark.parametrize("driver", ["intermittent", "continuous"])
def test_flat_prior_closed_loop_equals_static_model(driver):
    base = SteeringConfig(driver=driver)
    for a in (0.4, 1.0):
        s = simulate(base, 4, seed=3, alpha=a)
        k = simulate(base.replace(perception="kalman", kalman={"sigma_u_deg": math.inf}), 4, seed=3, alpha=a)
        np.testing.assert_allclose(k.J_path, s.J_path, rtol=1e-9)
        np.testing.assert_allclose(k.J_steer, s.J_steer, rtol=1e-9)


@pytest.mark.parametrize("alpha", [0.2, 0.5, 0.8])
def test_H_ves_alpha_is_mechanism_B(alpha):
    """Flat prior with H_ves = α: weights [1, α]/(1 + α²), an unbiased estimate."""
    want = np.array([1.0, alpha]) / (1 + alpha ** 2)
    _, K_inf = model_and_gain(kcfg(sigma_u_deg=math.inf, alpha_hat="alpha"), alpha)
    np.testing.assert_allclose(K_inf[1], want, rtol=1e-12)
    _, K_big = model_and_gain(kcfg(sigma_u_deg=1e4, alpha_hat="alpha"), alpha)
    np.testing.assert_allclose(K_big[1], want, atol=1e-5)
    # unbiased for a finite prior too, at the slalom frequency and in an open-loop simulation
    c = kcfg(sigma_u_deg=1.0, alpha_hat="alpha")
    assert abs(KM.perceived_gain(c, alpha) - 1.0) < 1e-9
    delta, r, zv, zb = open_loop_data(alpha=alpha)
    r_hat = engine_form_run(KM.estimator_matrices(c, alpha), delta, zv, zb)
    gain = np.dot(r_hat, r) / np.dot(r, r)
    assert abs(gain - 1.0) < 0.01
    r_hat_na = engine_form_run(KM.estimator_matrices(kcfg(sigma_u_deg=1.0), alpha), delta, zv, zb)
    assert np.dot(r_hat_na, r) / np.dot(r, r) < 1 - 0.02 * (1 - alpha) / 0.8  # α̂ = 1 is biased low


@pytest.mark.parametrize("sig_ves_deg", [0.5, 1.0])
def test_fused_variance_below_each_cue(sig_ves_deg):
    sv = sig_ves_deg * DEG
    cfg = SteeringConfig(perception="kalman", kalman={"sigma_u_deg": 3.0}, sigma_ves_rad_s=sv)
    m, Kf = model_and_gain(cfg)
    _, P_prior = KM.steady_state_gain(m.F, m.H, m.Q, m.R)
    P_post = (np.eye(2) - Kf @ m.H) @ P_prior
    assert P_post[1, 1] < SIG ** 2 and P_post[1, 1] < sv ** 2
    delta, r, zv, zb = open_loop_data(n=4000, sig_ves=sv, seed=5)
    r_hat = KM.KalmanYawRateEstimator(m).run(delta, zv, zb)
    err = np.std(r_hat[100:] - r[100:])
    assert err < np.std(zv - r) and err < np.std(zb - r)
    # the truth has no process noise, so the error is the noise part alone (below the filter's P)
    assert err == pytest.approx(KM.estimate_noise_sd(cfg, 1.0), rel=0.1)
    assert err ** 2 < P_post[1, 1]


def test_steady_state_gain_is_the_dare_solution():
    for cfg in (kcfg(), kcfg(sigma_u_deg=0.3), kcfg(sigma_u_deg=3.0, alpha_hat=0.5)):
        m = KM.internal_model(cfg, 0.6)
        K, P = KM.steady_state_gain(m.F, m.H, m.Q, m.R)
        S = m.H @ P @ m.H.T + m.R
        resid = m.F @ (P - P @ m.H.T @ np.linalg.solve(S, m.H @ P)) @ m.F.T + m.Q - P
        assert np.max(np.abs(resid)) < 1e-12 * max(1.0, np.max(np.abs(P))) + 1e-16
        K_fp, _, n = KM.filterpy_gain(m)  # time-varying filterpy gain from P0 = Q converges to it
        np.testing.assert_allclose(K_fp, K, atol=1e-10)
        assert n > 10
    # the engine hook by the filterpy backend equals the DARE backend
    F1, G1, H1, K1, _ = KM.estimator_matrices(kcfg(backend="filterpy"), 1.0)
    F2, G2, H2, K2, _ = KM.estimator_matrices(kcfg(), 1.0)
    np.testing.assert_allclose(K1, K2, atol=1e-10)
    assert KM.gain_convergence_time_s(kcfg(), 1.0) < 1.0


def test_filterpy_matches_numpy_reference_and_needs_B():
    from filterpy.kalman import KalmanFilter

    m = KM.internal_model(kcfg(sigma_u_deg=1.0), 1.0)
    delta, r, zv, zb = open_loop_data(n=600)
    est = KM.KalmanYawRateEstimator(m, P0=m.Q.copy())  # time-varying from a known start
    r_fp = est.run(delta, zv, zb)
    x, P = np.zeros(2), m.Q.copy()
    r_np = np.empty(zv.size)
    for i in range(zv.size):
        if i > 0:
            x, P, _ = KM.kalman_step_numpy(x, P, m.F, m.G, m.H, m.Q, m.R, delta[i - 1], np.array([zv[i], zb[i]]))
        else:  # first sample: update only
            S = m.H @ P @ m.H.T + m.R
            K = np.linalg.solve(S, m.H @ P).T
            x = x + K @ (np.array([zv[0], zb[0]]) - m.H @ x)
            P = (np.eye(2) - K @ m.H) @ P @ (np.eye(2) - K @ m.H).T + K @ m.R @ K.T
        r_np[i] = x[1]
    np.testing.assert_allclose(r_fp, r_np, rtol=1e-10, atol=1e-14)
    # the trap: without kf.B, filterpy's predict(u) ignores u
    kf = KalmanFilter(dim_x=2, dim_z=2, dim_u=1)
    kf.F = m.F
    kf.predict(u=np.array([[1.0]]))
    np.testing.assert_array_equal(kf.x, np.zeros((2, 1)))
    kf.B = m.G.reshape(2, 1)
    kf.predict(u=np.array([[1.0]]))
    np.testing.assert_allclose(kf.x[:, 0], m.G)


@pytest.mark.parametrize("kalman", [{}, {"scc": True}, {"delays": {"vis_s": 0.1, "ves_s": 0.03}},
                                    {"scc": "threshold_fit", "delays": {"ves_s": 0.05}}])
def test_engine_form_equals_filterpy_at_steady_state(kalman):
    """The hook's matrices (incl. the H = 0 realisation with delays) reproduce filterpy step by step."""
    cfg = kcfg(sigma_u_deg=1.0, **kalman)
    delta, r, zv, zb = open_loop_data(n=800, alpha=0.6)
    est = KM.estimator_matrices(cfg, 0.6)
    assert est[0].shape[0] == est[1].size == est[2].shape[1] == est[3].shape[0] == est[4].size
    r_engine = engine_form_run(est, delta, zv, zb)
    r_fp = KM.KalmanYawRateEstimator.from_config(cfg, 0.6).run(delta, zv, zb)
    np.testing.assert_allclose(r_engine, r_fp, rtol=1e-8, atol=1e-12)


def test_simulator_uses_the_estimator():
    """ω̂ recorded by the compiled engine equals the filterpy filter run on the recorded signals."""
    cfg = SteeringConfig(driver="continuous", perception="kalman", kalman={"sigma_u_deg": 1.0})
    res = simulate(cfg, 1, seed=2, alpha=0.5, record=True)
    ts = res.timeseries[0]
    r_fp = KM.KalmanYawRateEstimator.from_config(cfg, 0.5).run(
        ts["steering_wheel_angle_rad"], ts["omega_vis_rad_s"], ts["omega_ves_rad_s"])
    np.testing.assert_allclose(ts["omega_hat_rad_s"], r_fp, rtol=1e-7, atol=1e-10)


@pytest.mark.parametrize("sigma_u", [0.3, 1.0, 3.0])
def test_perceived_gain_between_static_and_one(sigma_u):
    c = kcfg(sigma_u_deg=sigma_u)
    for a in (0.0, 0.2, 0.4, 0.6, 0.8):
        g = abs(KM.perceived_gain(c, a))
        assert (1 + a) / 2 < g < 1.0
    assert abs(KM.perceived_gain(c, 1.0) - 1.0) < 1e-9
    # more trust in the forward model (smaller σ_u) → gain nearer 1
    assert abs(KM.perceived_gain(kcfg(sigma_u_deg=0.3), 0.4)) > abs(KM.perceived_gain(kcfg(sigma_u_deg=3.0), 0.4))
    static = SteeringConfig()
    assert KM.perceived_gain(static, 0.4) == pytest.approx(0.7)


def test_perceived_gain_matches_open_loop_simulation():
    c = kcfg(sigma_u_deg=1.0)
    delta, r, zv, zb = open_loop_data(n=6000, alpha=0.4, sig_vis=1e-9, sig_ves=1e-9)
    r_hat = engine_form_run(KM.estimator_matrices(c, 0.4), delta, zv, zb)
    keep = slice(2000, None)
    amp = np.sqrt(2 * np.mean(r_hat[keep] ** 2)) / np.sqrt(2 * np.mean(r[keep] ** 2))
    assert amp == pytest.approx(abs(KM.perceived_gain(c, 0.4)), rel=2e-3)


def test_noise_sd_limits():
    assert KM.estimate_noise_sd(SteeringConfig(), 1.0) == pytest.approx(SIG / math.sqrt(2))
    assert KM.estimate_noise_sd(kcfg(sigma_u_deg=1e4), 1.0) == pytest.approx(SIG / math.sqrt(2), rel=1e-3)
    assert KM.estimate_noise_sd(kcfg(sigma_u_deg=1.0), 1.0) < 0.2 * SIG


def test_R_adaptation_is_mechanism_A_analogue():
    cfg = SteeringConfig(perception="kalman", kalman={"sigma_u_deg": 1.0})
    res = simulate(cfg, 3, seed=4, alpha=0.4)
    new = adapt_R(cfg, res)
    dof = res.n_samples - 1.0
    want = np.sqrt(np.mean(res.ssq_ves / dof))
    assert new.kalman["sigma_ves_hat_rad_s"] == pytest.approx(want)
    # expected value σ² + (1 − α)² mean(r²) (spec model.md §9)
    expect = np.sqrt(np.mean(SIG ** 2 + 0.36 * res.sum_r2 / res.n_samples))
    assert new.kalman["sigma_ves_hat_rad_s"] == pytest.approx(expect, rel=0.05)
    assert new.kalman["sigma_ves_hat_rad_s"] > 2 * SIG  # vestibular cue down-weighted
    kept, used = simulate_R_adapted(cfg, n_runs=2, seed=4, alpha=0.4)
    assert kept.n_runs == 2 and len(used) == 2 and used[0][1] > 2 * SIG
    from vvsteer.model import run_seeds

    plain = simulate(cfg, seeds=run_seeds(4, 4)[2:], alpha=0.4)  # the same seeds without adaptation
    assert np.all(np.abs(kept.J_path - plain.J_path) > 1e-3 * plain.J_path)
    g = abs(KM.perceived_gain(new, 0.4))
    assert g > abs(KM.perceived_gain(cfg, 0.4))  # R adaptation removes much of the bias


@pytest.mark.parametrize("kalman, match", [
    ({"sigma_u": 1}, "unknown kalman option"), ({"sigma_u_deg": 0}, "sigma_u_deg"),
    ({"sigma_u_deg": -1}, "sigma_u_deg"), ({"alpha_hat": "beta"}, "alpha_hat"), ({"alpha_hat": -0.1}, "alpha_hat"),
    ({"scc": "x"}, "scc"), ({"delays": {"vis_s": 0.105}}, "whole number"), ({"delays": {"eye": 0.1}}, "delays"),
    ({"R_adaptation": "innovation"}, "R_adaptation"), ({"backend": "torch"}, "backend"),
    ({"sigma_u_deg": math.inf, "scc": True}, "flat prior"), ({"sigma_ves_hat_rad_s": 0.0}, "sigma_ves_hat")])
def test_bad_options(kalman, match):
    with pytest.raises(ValueError, match=match):
        KM.estimator_matrices(kcfg(**kalman), 1.0)


def test_bad_combinations():
    with pytest.raises(ValueError, match="vestibular_rescaling"):
        KM.estimator_matrices(SteeringConfig(perception="kalman", vestibular_rescaling=True), 0.5)
    with pytest.raises(ValueError, match="sigma_vis_rad_s > 0"):
        KM.estimator_matrices(SteeringConfig(perception="kalman", sigma_vis_rad_s=0.0), 1.0)


# ------------------------------------------------------------------ sensors
def test_sensor_frequency_responses_match_spec():
    g, ph = frequency_response(scc_ss(), [0.05, 0.156, 0.5, 1.0])
    np.testing.assert_allclose(g, [0.873, 0.984, 0.998, 1.000], atol=1.5e-3)
    np.testing.assert_allclose(ph, [31, 11, 3, 2], atol=1.0)
    g, ph = frequency_response(scc_ss("threshold_fit"), [0.05, 0.156, 0.5, 1.0])
    np.testing.assert_allclose(g, [0.572, 0.921, 1.008, 1.019], atol=1.5e-3)
    g, _ = frequency_response(otolith_ss(), [0.05, 0.156, 0.5, 1.0])
    np.testing.assert_allclose(g, [0.708, 0.788, 0.798, 0.796], atol=1.5e-3)
    g, _ = frequency_response(otolith_ss("threshold_fit"), [0.156])
    assert g[0] == pytest.approx(0.416, abs=1.5e-3)


def test_sensor_options_read_on_the_sensors_side():
    from vvsteer.model.sensors import canal_dynamics, otolith_model, otolith_noise_std

    assert canal_dynamics(SteeringConfig()) is None and otolith_model(SteeringConfig()) is None
    assert canal_dynamics(kcfg(scc=True)) == "sensory_dynamics"
    assert canal_dynamics(kcfg(scc="threshold_fit")) == "threshold_fit"
    assert otolith_model(kcfg(otolith=True)) == "sensory_dynamics"
    c = kcfg()
    assert otolith_noise_std(c, c.kalman, 20.0) == pytest.approx(20.0 * c.sigma_ves_rad_s)  # u·σ_ves
    assert otolith_noise_std(c, {"sigma_oto_m_s2": 0.05}, 20.0) == pytest.approx(0.05)


def test_scc_discrete_realisation():
    A, B, C, D = scc_discrete(0.01)
    assert A.shape == (2, 2) and B.shape == (2,) and C.shape == (2,) and D.shape == (1,)
    np.testing.assert_array_equal(C, [-1.0, -1.0])
    np.testing.assert_array_equal(D, [1.0])
    # high-pass: DC gain 0
    dc = C @ np.linalg.solve(np.eye(2) - A, B) + D[0]
    assert abs(dc) < 1e-9
    with pytest.raises(ValueError, match="kind"):
        scc_discrete(0.01, "fast")
    with pytest.raises(ValueError, match="dt_s"):
        scc_discrete(0.0)


# ------------------------------------------------------------------ LQG driver
@pytest.fixture(scope="module")
def lqg_small():
    from vvsteer.model.lqg import LQGDriver

    cfg = SteeringConfig(perception="kalman", kinematics="small_angle",
                         kalman={"sigma_u_deg": 1.0, "alpha_hat": "alpha"})
    return LQGDriver(cfg)  # default 12 s preview; much shorter previews are measurably suboptimal


def test_lqg_is_optimal_for_its_cost(lqg_small):
    """Scaling the LQR gain either way raises the realised J_tot (the loop matches the LQR model)."""
    d = lqg_small
    base = d.simulate(3, seed=7, alpha=1.0)
    K0 = d.K.copy()
    try:
        for f in (0.9, 1.1):
            d.K = K0 * f
            assert d.simulate(3, seed=7, alpha=1.0).J_tot.mean() > base.J_tot.mean()
            d.K = K0.copy()
            d.K[5 + d.options["n_delay"]:] *= f  # the preview gains alone
            assert d.simulate(3, seed=7, alpha=1.0).J_tot.mean() > base.J_tot.mean()
    finally:
        d.K = K0
    assert not base.diverged.any()
    assert base.J_tot == pytest.approx(base.J_path + 0.1 * base.J_steer)


def test_lqg_unbiased_filter_makes_alpha_irrelevant_and_runs_are_batch_independent(lqg_small):
    d = lqg_small
    a = d.simulate(3, seed=8, alpha=0.2)
    b = d.simulate(3, seed=8, alpha=1.0)
    np.testing.assert_allclose(a.J_path, b.J_path, rtol=0.05)
    one = d.simulate(seeds=[__import__("vvsteer.model", fromlist=["run_seeds"]).run_seeds(8, 3)[2]], alpha=0.2)
    assert one.J_path[0] == a.J_path[2]


def test_lqg_preview_recursion_equals_augmented_dlqr():
    from vvsteer.model.lqg import LQGDriver, lqr_gain

    d = LQGDriver(SteeringConfig(perception="kalman", sideslip=True), preview_s=0.8, delay_s=0.1)
    Ka, Kr = lqr_gain(d.model, "augmented"), lqr_gain(d.model, "recursive")
    np.testing.assert_allclose(Kr, Ka, atol=1e-8 * np.max(np.abs(Ka)))
    with pytest.raises(ValueError, match="method"):
        lqr_gain(d.model, "newton")


def test_lqg_default_preview_gains_have_decayed(lqg_small):
    Kp = lqg_small.K[5 + lqg_small.options["n_delay"]:]
    assert Kp[0] == 0.0
    assert np.max(np.abs(Kp[-100:])) < 1e-3 * np.max(np.abs(Kp))


def test_lqg_bad_options():
    from vvsteer.model.lqg import LQGDriver

    with pytest.raises(ValueError, match="preview_s"):
        LQGDriver(SteeringConfig(perception="kalman"), preview_s=0.0)
    with pytest.raises(ValueError, match="whole number"):
        LQGDriver(SteeringConfig(perception="kalman"), delay_s=0.015)
    with pytest.raises(ValueError, match="unknown LQG option"):
        LQGDriver(SteeringConfig(perception="kalman"), horizon=3)


def test_scc_in_filter_puts_canals_in_the_plant():
    """kalman scc without any cueing still gives the simulated vestibular cue the canal dynamics."""
    from vvsteer.model import prepare

    ves = prepare(SteeringConfig(perception="kalman", kalman={"scc": True})).ves_filter
    assert ves[0].shape == (2, 2)


def test_scc_internal_model_matches_the_cueing_channel():
    """With the plant's canal filter (cueing + kalman scc) and α̂ = α, the estimate is exactly unbiased."""
    from vvsteer.model import prepare

    c = SteeringConfig(driver="continuous", perception="kalman", cueing={"kind": "scaling"},
                       kalman={"scc": True, "alpha_hat": "alpha"})
    prep = prepare(c)
    assert prep.ves_filter[0].shape == (2, 2)
    assert abs(KM.perceived_gain(c, 0.5, prep=prep) - 1.0) < 1e-9
    # without the SCC states in the filter, the canal's phase lead leaves a bias
    assert abs(KM.perceived_gain(c.replace(kalman={"alpha_hat": "alpha"}), 0.5, prep=prep) - 1.0) > 1e-3
    ts = simulate(c, 1, seed=1, alpha=0.5, record=True).timeseries[0]
    r, w = ts["yaw_rate_rad_s"], ts["omega_hat_rad_s"]
    assert abs(np.dot(w, r) / np.dot(r, r) - 1.0) < 0.01


def test_lqg_with_perception(lqg_small):
    d2 = lqg_small.with_perception(lqg_small.config.replace(kalman={"sigma_u_deg": 3.0}))
    assert d2.K is lqg_small.K and d2.config.kalman == {"sigma_u_deg": 3.0}
    assert d2.simulate(1, seed=1, alpha=0.5).J_path[0] != lqg_small.simulate(1, seed=1, alpha=0.5).J_path[0]
    with pytest.raises(ValueError, match="speed_m_s"):
        lqg_small.with_perception(lqg_small.config.replace(speed_m_s=10.0))
