"""Linear view of the vehicle and of the continuous driver loop (vvsteer.model.linear)."""
from __future__ import annotations

import math

import control as ct
import numpy as np
import pytest

from vvsteer.model import SteeringConfig
from vvsteer.model import linear as lin
from vvsteer.model.vehicle import A_FITTED, B_FITTED, FITTED_SPEED_M_S, fitted_2state, single_track

CONT = SteeringConfig(driver="continuous")


# ----------------------------------------------------------------------------- vehicle


def test_fitted_dc_gains_match_spec():
    va = lin.vehicle_analysis(fitted_2state())
    ss = -np.linalg.solve(A_FITTED, B_FITTED)  # spec §3.1: [−1.808 m/s, 0.5103 1/s] per rad
    assert va.dc_yaw_gain_1_s == pytest.approx(ss[1], rel=1e-12)
    assert va.dc_yaw_gain_1_s == pytest.approx(0.5103, abs=5e-5)
    # a_y = v̇ + u r → u · r_ss at DC
    assert va.dc_lat_acc_gain == pytest.approx(FITTED_SPEED_M_S * ss[1], rel=1e-9)
    # eigenvalues −5.76 and −6.89 1/s, real (ζ = 1); |r/δ| at 0.977 rad/s = 0.512, −4.1°
    assert sorted(va.natural_frequencies_rad_s) == pytest.approx([5.764, 6.888], abs=2e-3)
    assert np.allclose(va.damping, 1.0)
    assert va.yaw_gain_at_slalom == pytest.approx(0.512, abs=1e-3)
    assert va.yaw_phase_at_slalom_deg == pytest.approx(-4.1, abs=0.05)


@pytest.mark.parametrize("i_s", [10.0, 11.0, 12.0, 12.5])
def test_single_track_dc_gain_is_0510_for_every_ratio(i_s):
    va = lin.vehicle_analysis(single_track(steering_ratio=i_s))
    assert va.dc_yaw_gain_1_s == pytest.approx(0.510, abs=1e-9)
    assert va.dc_lat_acc_gain == pytest.approx(FITTED_SPEED_M_S * 0.510, rel=1e-9)  # 9.917 (m/s²)/rad


def test_single_track_baseline_modes_and_bandwidth():
    va = lin.vehicle_analysis(single_track())
    # kalman_and_vehicle.md §3: poles −7.593 ± 1.978j, ω_n 7.847, ζ 0.968, −3 dB ≈ 8.83 rad/s,
    # |r/δ| at 0.977 rad/s = 0.5075 (−6.3°)
    assert np.allclose(np.sort_complex(va.poles), [-7.593 - 1.978j, -7.593 + 1.978j], atol=2e-3)
    assert va.natural_frequencies_rad_s[0] == pytest.approx(7.847, abs=2e-3)
    assert va.damping[0] == pytest.approx(0.968, abs=1e-3)
    assert va.yaw_bandwidth_rad_s == pytest.approx(8.83, abs=0.01)
    assert va.yaw_gain_at_slalom == pytest.approx(0.5075, abs=2e-4)
    assert va.yaw_phase_at_slalom_deg == pytest.approx(-6.3, abs=0.05)


@pytest.mark.parametrize("sideslip", [False, True])
def test_lateral_position_tf_is_double_integral(sideslip):
    veh = fitted_2state()
    G_Y = lin.vehicle_transfer_functions(veh, FITTED_SPEED_M_S, sideslip)["y"]
    w = np.array([1e-3])
    G = lin.frequency_response(G_Y, w)[0]
    # ω → 0: Y/δ → −v G_ss/ω² (a double integrator of v·r) plus the v_y/s term with sideslip
    assert (G * (1j * w[0]) ** 2).real == pytest.approx(FITTED_SPEED_M_S * 0.51030, rel=2e-3)
    w2 = np.array([2.0])
    Gr = lin.frequency_response(veh[1, 0], w2)[0]
    Gv = lin.frequency_response(veh[0, 0], w2)[0]
    s = 1j * w2[0]
    expect = FITTED_SPEED_M_S * Gr / s**2 + (Gv / s if sideslip else 0.0)
    assert lin.frequency_response(G_Y, w2)[0] == pytest.approx(expect, rel=1e-9)


def test_bode_data_applies_exact_delay():
    G = ct.tf([1.0], [1.0, 1.0])
    w = np.array([0.5, 2.0, 8.0])
    mag, ph = lin.bode_data(G, w, delay_s=0.2)
    assert mag == pytest.approx(1 / np.sqrt(1 + w**2))
    assert ph == pytest.approx(np.degrees(-np.arctan(w) - 0.2 * w))


# ----------------------------------------------------------------------------- driver loop


def test_loop_matches_spec_formula():
    """L(s) = (K/ΔT) e^{−0.2s}/s · [c G_r + (2/T_P) G_r/s + (2/(v T_P²)) v G_r/s²] (spec §4)."""
    loop = lin.driver_loop(CONT, alpha=0.4, W_vis=0.5)
    assert loop.c == pytest.approx(0.7)
    w = np.array([0.3, 1.0, 2.6, 7.0])
    s = 1j * w
    Gr = lin.frequency_response(fitted_2state()[1, 0], w)
    K, T_P, v = 2.04, 1.8, FITTED_SPEED_M_S
    expect = 2.5 * K * np.exp(-0.2 * s) / s * (0.7 * Gr + (2 / T_P) * Gr / s + (2 / (v * T_P**2)) * v * Gr / s**2)
    assert loop.response(w) == pytest.approx(expect, rel=1e-9)
    assert loop.delay_s == pytest.approx(0.2)


def test_yaw_loop_crossover_is_mcruer_like():
    """ω_c ≈ 2.5·K·0.510·c (spec §4) and τ_e ≈ 0.2 s plus a small yaw lag."""
    for a in (0.0, 0.4, 1.0):
        pt = lin.analyse_loop(lin.driver_loop(CONT, alpha=a, W_vis=0.5))
        c = 0.5 + 0.5 * a
        fit = pt.yaw_crossover_fit
        assert fit["omega_c_rad_s"] == pytest.approx(2.5 * 2.04 * 0.5103 * c, rel=0.03)
        assert 0.2 < fit["tau_e_s"] < 0.35


def test_crossover_model_fit_recovers_parameters():
    w = np.linspace(1.0, 6.0, 40)
    L = 2.7 * np.exp(-1j * w * 0.31) / (1j * w)
    fit = lin.crossover_model_fit(w, L)
    assert fit["omega_c_rad_s"] == pytest.approx(2.7, rel=1e-12)
    assert fit["tau_e_s"] == pytest.approx(0.31, rel=1e-12)
    assert fit["rms_phase_error_deg"] < 1e-9
    with pytest.raises(ValueError, match="at least 2"):
        lin.crossover_model_fit(w, L, band=(10.0, 20.0))


@pytest.mark.parametrize("alpha", lin.ALPHAS)
def test_pade_matches_exact_phase_below_crossover(alpha):
    loop = lin.driver_loop(CONT, alpha=alpha, W_vis=0.5)
    w_c = lin.loop_margins(loop)["crossover_rad_s"]
    w = np.logspace(-2, math.log10(w_c), 200)
    exact = loop.response(w)
    pade = lin.frequency_response(lin.pade_loop(loop, 6), w)
    dphase = np.degrees(np.angle(pade / exact))
    assert np.max(np.abs(dphase)) < 0.01
    assert np.abs(pade) == pytest.approx(np.abs(exact), rel=1e-9)  # Padé is all-pass
    # a first-order Padé is visibly wrong near crossover (the test can tell them apart)
    p1 = lin.frequency_response(lin.pade_loop(loop, 1), w[-1:])
    assert abs(np.degrees(np.angle(p1[0] / exact[-1]))) > 0.05


def _grid_loops():
    for K in (1.0, 2.04, 3.5, 5.0):
        for W in (0.0, 0.5, 1.0):
            for a in (0.0, 0.4, 1.0):
                for T_P in (1.0, 1.8):
                    yield lin.driver_loop(CONT, alpha=a, W_vis=W, K_s=K, T_P_s=T_P)


def test_margins_verdict_agrees_with_closed_loop_poles():
    verdicts = []
    for loop in _grid_loops():
        pt = lin.analyse_loop(loop)
        verdicts.append((pt.stable_poles, pt.margins["stable_margins"], pt.stable_nyquist))
    v = np.array(verdicts)
    assert v[:, 0].any() and not v[:, 0].all(), "grid must contain stable and unstable loops"
    assert np.array_equal(v[:, 0], v[:, 1]), "margins' verdict disagrees with the Padé closed-loop poles"
    assert np.array_equal(v[:, 0], v[:, 2]), "Nyquist (exact delay) disagrees with the Padé closed-loop poles"


def test_motion_downscaling_lowers_crossover_and_phase_margin():
    pts = [lin.analyse_loop(lin.driver_loop(CONT, alpha=a, W_vis=0.5)) for a in lin.ALPHAS]
    wc = [p.margins["crossover_rad_s"] for p in pts]
    pm = [p.margins["phase_margin_deg"] for p in pts]
    assert np.all(np.diff(wc) > 0) and np.all(np.diff(pm) > 0)
    # with B (rescaling) c = 1 for every α: no change
    pb = lin.analyse_loop(lin.driver_loop(CONT, alpha=0.2, W_vis=0.5, vestibular_rescaling=True))
    assert pb.margins["phase_margin_deg"] == pytest.approx(pm[-1], abs=1e-6)


def test_discrete_loop_converges_to_continuous():
    loop = lin.driver_loop(CONT)
    w = np.array([0.5, 2.0, 5.0])
    L = loop.response(w)
    err = [np.max(np.abs(lin.discrete_loop_response(loop, dt, w) / L - 1)) for dt in (0.01, 0.001)]
    assert err[1] < err[0] / 5 and err[1] < 5e-3
    with pytest.raises(ValueError, match="whole number"):
        lin.discrete_loop_response(loop, 0.03, w)


def test_stability_cross_checked_against_simulator():
    sweep = lin.loop_sweep(CONT, alphas=(0.0, 0.4, 1.0), W_vis=0.3, n_runs=3, check_n_cones=30)
    stable = [p.stable for p in sweep.points]
    assert stable == [False, True, True]
    assert all(sweep.simulator_agrees("linearised"))
    rows = sweep.to_list()
    assert [r["sim_diverged_fraction_linearised"] for r in rows] == [1.0, 0.0, 0.0]


def test_bad_input_is_reported():
    with pytest.raises(ValueError, match="W_vis"):
        lin.perceived_yaw_gain(0.5, 1.5)
    with pytest.raises(ValueError, match="alpha"):
        lin.perceived_yaw_gain(-0.1, 0.5)
    with pytest.raises(ValueError, match="perception"):
        lin.driver_loop(CONT.replace(perception="kalman"))
    with pytest.raises(ValueError, match="cueing"):
        lin.driver_loop(CONT.replace(cueing={"washout": "yaw_hp1"}))
    with pytest.raises(ValueError, match="K_s"):
        lin.driver_loop(CONT, K_s=0.0)
    with pytest.raises(ValueError, match="Padé order"):
        lin.pade_delay(0.2, 0)
    with pytest.raises(ValueError, match="omega_star_mode"):
        lin.preview_gain("nope")


def test_washout_enters_the_vestibular_term_only():
    wash = CONT.replace(cueing={"kind": "washout", "washout_break_hz": 0.1, "washout_order": 2})
    w = np.array([0.2, 1.0, 3.0])
    s = 1j * w
    W = (s / (s + 2 * np.pi * 0.1)) ** 2
    base = lin.driver_loop(CONT, alpha=1.0, W_vis=0.5)
    loop = lin.driver_loop(wash, alpha=1.0, W_vis=0.5)
    Gr = lin.frequency_response(fitted_2state()[1, 0], w)
    dL = 2.5 * 2.04 * np.exp(-0.2 * s) / s * 0.5 * (W - 1.0) * Gr  # W_ves·α·(W − 1)·G_r term
    assert loop.response(w) == pytest.approx(base.response(w) + dL, rel=1e-9)
    # a vanishing break frequency is linear scaling; with α = 0 the washout does not matter
    tiny = lin.driver_loop(CONT.replace(cueing={"kind": "washout", "washout_break_hz": 1e-9}), alpha=0.7)
    assert tiny.response(w) == pytest.approx(lin.driver_loop(CONT, alpha=0.7).response(w), rel=1e-6)
    assert lin.driver_loop(wash, alpha=0.0).response(w) == pytest.approx(
        lin.driver_loop(CONT, alpha=0.0).response(w), rel=1e-9)
    with pytest.raises(ValueError, match="scc"):
        lin.driver_loop(wash.replace(kalman={"scc": "sensory_dynamics"}))


# ----------------------------------------------------------------------------- one discrete closed loop
# Reference numbers below were computed by the code before the closed loop was one model
# (``discrete_plant``/``discrete_loop_response``, ``ocp.expected_cost._transition`` and
# ``comparisons.cueing_loop.CueingLoop`` as they were); the users must still produce them.

EXACT = SteeringConfig(driver="continuous", kinematics="small_angle", omega_star_mode="arc_small_angle")
WASH = CONT.replace(cueing={"kind": "washout", "washout_break_hz": 0.1, "washout_order": 2})
#: name: (config, driver_loop arguments, Δt) of the recorded discrete plants
DISCRETE_CASES = {
    "plain": (CONT, dict(alpha=0.4, W_vis=0.5), 0.01),
    "washout": (WASH, dict(alpha=1.0, W_vis=0.5), 0.01),
    "sideslip_bearing": (CONT.replace(sideslip=True, omega_star_mode="bearing"), dict(alpha=0.6), 0.001),
    "single_track": (CONT.replace(sideslip=True, vehicle_model="single_track", tau_s=0.05), dict(alpha=0.3), 0.005),
}
#: name: (F, g, q of ``discrete_plant``, ``discrete_loop_response`` at ω = 0.5, 2, 5 rad/s), old code
DISCRETE_REF = {
    'plain': ([[0.961014, -0.188082, 0.0, 0.0], [0.0029649999999999998, 0.912465, 0.0, 0.0], [0.0, 0.01, 1.0, 0.0], [0.0, 0.0, 0.19444444444444442, 1.0]], [0.025504, 0.050029000000000004, 0.0, 0.0], [0.0, 0.7, 1.1111111111111112, 0.031746031746031744], [(-10.128564510977316+10.752021412951859j), (-0.9975696369354048-0.20888948553266762j), (-0.35151627810491165+0.08206854525718152j)]),
    'washout': ([[0.961014, -0.188082, 0.0, 0.0, 0.0, 0.0], [0.0029649999999999998, 0.912465, 0.0, 0.0, 0.0, 0.0], [0.0, 0.01, 1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 0.19444444444444442, 1.0, 0.0, 0.0], [0.0, 0.006263487375221755, 0.0, 0.0, 0.9937365126247782, 0.0], [0.0, 0.006263487375221755, 0.0, 0.0, -0.006263487375221755, 0.9937365126247782]], [0.025504, 0.050029000000000004, 0.0, 0.0, 0.0, 0.0], [0.0, 1.0, 1.1111111111111112, 0.031746031746031744, -0.5, -0.5], [(-8.9717020743332+11.873553882786453j), (-0.8309170450711905-0.5900401917608384j), (-0.48862793058222376+0.006833447351434668j)]),
    'sideslip_bearing': ([[0.9961014, -0.0188082, 0.0, 0.0], [0.0002965, 0.9912465, 0.0, 0.0], [0.0, 0.001, 1.0, 0.0], [0.001, 0.0, 0.019444444444444445, 1.0]], [0.0025504, 0.0050029, 0.0, 0.0], [0.0, 0.8, 0.5555555555555556, 0.015873015873015872], [(-4.865716339896554+2.872734561870316j), (-0.7991250541181167-0.6424936467511847j), (-0.4053378063414317+0.007814769882595681j)]),
    'single_track': ([[0.9642923101625137, -0.09511769840559968, 0.0, 0.0], [0.0010823265342630208, 0.9597755934639846, 0.0, 0.0], [0.0, 0.005, 1.0, 0.0], [0.005, 0.0, 0.09722222222222221, 1.0]], [0.027777777777777776, 0.021142857142857144, 0.0, 0.0], [0.0, 0.65, 1.1111111111111112, 0.031746031746031744], [(-9.25207228667937+11.274725974826424j), (-0.9394364086013433-0.02204188995306951j), (-0.2605533161571551+0.1630197568181367j)]),
}
#: nonzero (i, j, A_ij) of the old expected cost's transition (casadi Jacobian) for EXACT at
#: K = 1.7, W_vis = 0.7, T_P = 1.6, α = 0.5; its y*-input column; q for σ_vis = 0.6°/s, σ_ves = 1.1°/s
TRANSITION_NONZERO = [(0, 0, 1.0), (0, 1, 0.19444444444444442), (1, 1, 1.0), (1, 3, 0.01), (2, 2, 0.961014), (2, 3, -0.188082), (2, 4, 0.025504), (3, 2, 0.0029649999999999998), (3, 3, 0.912465), (3, 4, 0.050029000000000004), (4, 4, 1.0), (4, 25, 0.025), (5, 0, -0.06830357142857142), (5, 1, -2.1382812499999995), (5, 2, -0.004284425), (5, 3, -1.339761925), (5, 4, -0.072291905), (6, 5, 1.0), (7, 6, 1.0), (8, 7, 1.0), (9, 8, 1.0), (10, 9, 1.0), (11, 10, 1.0), (12, 11, 1.0), (13, 12, 1.0), (14, 13, 1.0), (15, 14, 1.0), (16, 15, 1.0), (17, 16, 1.0), (18, 17, 1.0), (19, 18, 1.0), (20, 19, 1.0), (21, 20, 1.0), (22, 21, 1.0), (23, 22, 1.0), (24, 23, 1.0), (25, 24, 1.0)]
TRANSITION_INPUT = [(5, 0.06830357142857142)]
NOISE_VAR = 0.00025116224111027755
#: (manoeuvre, order, G, f_b): (J_path, J_steer, sha256[:16] of the δ and ψ_p traces, δ_100), old CueingLoop
CUEING_REF = {
    ('slalom', 2, 0.6, 0.1): (1.0049301365291605, 5.584457035042941, '5a1aba8aea8d137a', -0.3609352061421898),
    ('lane_change', 1, 0.8, 0.3): (0.1695836833771293, 13896.21012346467, '515079e047a054a2', 0.0),
    ('double_lane_change', 3, 0.5, 0.05): (0.18768972138392692, 5.4465731120507845, 'e85ad1648e4bb7c4', 0.0),
}


@pytest.mark.parametrize("name", sorted(DISCRETE_CASES))
def test_discrete_plant_and_loop_unchanged(name):
    cfg, kw, dt = DISCRETE_CASES[name]
    F_ref, g_ref, q_ref, L_ref = DISCRETE_REF[name]
    loop = lin.driver_loop(cfg, **kw)
    F, g, q = lin.discrete_plant(loop, dt)
    if cfg.cueing:  # the washout sections come from ct.c2d: equal to the old hand-written ZOH at rounding level
        np.testing.assert_allclose(F, F_ref, rtol=1e-13, atol=0)
        np.testing.assert_array_equal(F[:4], np.asarray(F_ref)[:4])
    else:
        np.testing.assert_array_equal(F, F_ref)
    np.testing.assert_array_equal(g, g_ref)
    np.testing.assert_array_equal(q, q_ref)
    assert lin.discrete_loop_response(loop, dt, np.array([0.5, 2.0, 5.0])) == pytest.approx(L_ref, rel=1e-13)
    # the plant rows are the closed-loop model's
    F4, g4 = loop.discrete(dt).plant_matrices()
    np.testing.assert_array_equal(F[:4, :4], F4)
    np.testing.assert_array_equal(g[:4], g4)


def test_continuous_loop_states_and_matrices_match_the_old_expected_cost():
    m = lin.continuous_loop(EXACT, alpha=0.5, W_vis=0.7, K_s=1.7, T_P_s=1.6)
    assert m.delay_steps == 20 and m.n_states == 26 and m.index_delta_error == 5
    names = m.states()
    assert names[:6] == ("Y", "psi", "v_y", "r", "delta", "delta_error") and names[-1] == "delta_error_lag_20"
    A, B, C, D = m.matrices()
    A_ref = np.zeros((26, 26))
    for i, j, v in TRANSITION_NONZERO:
        A_ref[i, j] = v
    np.testing.assert_allclose(A, A_ref, rtol=1e-14, atol=1e-15)
    assert np.count_nonzero(A) == len(TRANSITION_NONZERO)
    b_ref = np.zeros(26)
    for i, v in TRANSITION_INPUT:
        b_ref[i] = v
    np.testing.assert_allclose(B[:, 0], b_ref, rtol=1e-14)
    assert B[:, 1].tolist() == [1.0 if k == 5 else 0.0 for k in range(26)]  # w_i enters Δδ_i
    assert C[1, 25] == 1.0 / m.delta_T_s and C[0, 0] == 1.0 and C[2, 3] == 1.0 and not D.any()
    s_vis, s_ves = 0.6 * math.pi / 180, 1.1 * math.pi / 180
    assert m.noise_variance(1.7, 0.7, 0.5, m.noise_factor * s_vis, m.noise_factor * s_ves) == NOISE_VAR
    assert m.steer_cost_factor == 1.0
    assert lin.continuous_loop(EXACT.replace(steer_cost_units="deg", steer_cost_cont_sum="time_average")
                               ).steer_cost_factor == (180 / math.pi) ** 2 * 0.01


def test_continuous_loop_step_is_the_same_for_floats_and_casadi():
    import casadi as ca

    m = lin.continuous_loop(WASH, alpha=0.8)
    rng = np.random.default_rng(1)
    z0 = rng.normal(size=m.n_states)
    z = ca.SX.sym("z", m.n_states)
    K, G, a = ca.SX.sym("K"), ca.SX.sym("G"), ca.SX.sym("a")
    f = ca.Function("f", [z, K, G, a], [ca.vertcat(*m.step(z, 0.3, K, G=G, a=a))])
    got = np.array(f(z0, m.K_s, m.alpha, m.washout_pole)).ravel()
    want = np.hstack([np.atleast_1d(x) for x in m.step(z0, 0.3)])
    np.testing.assert_array_equal(got, want)
    A, B, _, _ = m.matrices()
    np.testing.assert_allclose(A @ z0 + 0.3 * B[:, 0], want, rtol=1e-12, atol=1e-15)
    assert m.states()[5:9] == ("washout_1", "washout_2", "omega_body", "psi_platform")


@pytest.mark.parametrize("cfg, kw", [(CONT, dict(alpha=0.4, W_vis=0.5)), (WASH, dict(alpha=1.0, W_vis=0.5)),
                                     (CONT.replace(tau_s=0.05, sideslip=True), dict(alpha=0.7)),
                                     (WASH, dict(alpha=0.5, vestibular_rescaling=True)),
                                     (WASH, dict(alpha=0.0, vestibular_rescaling=True))])
def test_state_space_closed_loop_equals_the_frequency_analysis(cfg, kw):
    from vvsteer.comparisons.frequency import discrete_closed_loop

    loop = lin.driver_loop(cfg, **kw)
    sys = loop.discrete().state_space()
    assert sys.input_labels == ["y_target", "w"] and sys.output_labels == ["Y", "delta_dot", "r"]
    assert sys.state_labels[0] == "Y" and sys.dt == cfg.dt_s
    w = np.array([0.3, 1.0, 3.0])
    T = np.asarray(ct.frequency_response(sys[0, 0], w).complex).ravel()
    assert T == pytest.approx(discrete_closed_loop(loop, cfg.dt_s, w), rel=1e-11)
    # the loop broken at Δδ: the sensitivity from the noise w_i to Δδ_i is 1/(1 + L)
    i = loop.discrete().index_delta_error
    A, B = np.asarray(sys.A), np.asarray(sys.B)
    S = ct.ss(A, B[:, 1:], A[i:i + 1], B[i:i + 1, 1:], cfg.dt_s)
    sens = np.asarray(ct.frequency_response(S, w).complex).ravel()
    assert 1.0 / sens - 1.0 == pytest.approx(lin.discrete_loop_response(loop, cfg.dt_s, w), rel=1e-9)


@pytest.mark.parametrize("key", [("slalom", 2, 0.6, 0.1), ("lane_change", 1, 0.8, 0.3),
                                 ("double_lane_change", 3, 0.5, 0.05)])
def test_cueing_loop_unchanged_and_equal_to_the_model_matrices(key):
    import hashlib

    from vvsteer.comparisons.cueing_loop import CueingLoop
    from vvsteer.comparisons.motion_cueing import linear_config

    man, order, G, f_b = key
    cfg = linear_config(SteeringConfig(), man)
    if man == "lane_change":
        cfg = cfg.replace(steer_cost_units="deg", tau_s=0.05)
    loop = CueingLoop(cfg, order)
    e = loop.evaluate(G, f_b)
    J_path, J_steer, digest, d100 = CUEING_REF[key]
    assert (e["J_path"], e["J_steer"]) == (J_path, J_steer)
    assert hashlib.sha256(np.concatenate([e["delta"], e["psi_platform"]]).tobytes()).hexdigest()[:16] == digest
    assert e["delta"][100] == d100
    # the mean δ trace is the model's numeric closed loop driven by the path
    m = lin.continuous_loop(cfg, alpha=G, washout_order=order, washout_break_hz=f_b)
    A, B, _, _ = m.matrices()
    d = loop.data
    z = np.zeros(m.n_states)
    z[0], z[1] = d.start
    z[m.index_delta_error] = m.K_s * m.preview_gain * ((d.y_target[0] - z[0]) - m.speed_m_s * m.T_P_s * z[1]) / (
        m.speed_m_s * m.T_P_s ** 2)
    delta = [0.0]
    for yt in d.y_target[1:]:
        z = A @ z + B[:, 0] * yt
        delta.append(z[4])
    assert np.max(np.abs(np.array(delta) - e["delta"])) < 1e-10
