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
