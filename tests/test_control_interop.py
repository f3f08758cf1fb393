"""python-control in and out: named systems and FRDs of the vehicle, the driver loop and the cueing
filters; ct.margin against vvsteer's margins; user-supplied vehicles and washouts in the simulator."""
import json
import math

import control as ct
import numpy as np
import pytest

from vvsteer.model import SteeringConfig, simulate
from vvsteer.model import linear as lin
from vvsteer.model.cueing import (apply_discrete, vestibular_system, washout_section_pole, washout_system,
                                  yaw_washout_discrete, yaw_washout_tf)
from vvsteer.model.vehicle import fitted_2state, single_track, vehicle_from_system

CONT = SteeringConfig(driver="continuous")
WASH = {"kind": "washout", "washout_break_hz": 0.1, "washout_order": 2}
LOOPS = {"alpha_1": (CONT, 1.0), "alpha_0.6": (CONT, 0.6), "washout": (CONT.replace(cueing=WASH), 1.0),
         "single_track": (CONT.replace(vehicle_model="single_track", sideslip=True), 0.8)}


@pytest.mark.parametrize("name", sorted(LOOPS))
def test_ct_margin_of_the_loop_equals_vvsteer_margins(name):
    cfg, alpha = LOOPS[name]
    loop = lin.driver_loop(cfg, alpha=alpha)
    m = lin.loop_margins(loop)
    gm, pm, wpc, wgc = ct.margin(lin.loop_frd(loop))  # exact delay, on vvsteer's margin grid
    assert pm == pytest.approx(m["phase_margin_deg"], rel=1e-9)
    assert wgc == pytest.approx(m["crossover_rad_s"], rel=1e-9)
    # ct.margin reports the −180° crossing whose gain margin is nearest 0 dB: the loop is conditionally
    # stable, so that is vvsteer's gain-increase or gain-reduction margin
    gm_db = 20 * math.log10(gm)
    ours = min((m["gain_margin_db"], m["gain_reduction_margin_db"]), key=abs)
    assert gm_db == pytest.approx(ours, rel=1e-9)
    # the Padé system (order 6) gives the same margins to within the approximant's error at crossover
    gm_p, pm_p, _, wgc_p = ct.margin(lin.loop_system(loop, 6))
    assert pm_p == pytest.approx(m["phase_margin_deg"], abs=1e-4)
    assert wgc_p == pytest.approx(m["crossover_rad_s"], rel=1e-6)
    assert 20 * math.log10(gm_p) == pytest.approx(ours, abs=1e-4)


@pytest.mark.parametrize("name", sorted(LOOPS))
def test_exact_delay_frd_equals_pade_below_crossover(name):
    """Tolerance: |L_exact/L_Padé − 1| < 1e-8 for ω up to the crossover (order 6, ωτ ≲ 0.6)."""
    cfg, alpha = LOOPS[name]
    loop = lin.driver_loop(cfg, alpha=alpha)
    w_c = lin.loop_margins(loop)["crossover_rad_s"]
    w = np.logspace(-2, math.log10(w_c), 200)
    frd = lin.loop_frd(loop, w)
    pade = ct.frequency_response(lin.loop_system(loop, 6), w).complex.ravel()
    assert np.max(np.abs(frd.complex.ravel() / pade - 1.0)) < 1e-8
    # well above crossover the approximant departs from the delay (the comparison can fail)
    hi = np.array([40.0, 60.0])
    assert np.max(np.abs(lin.loop_frd(loop, hi).complex.ravel()
                         / ct.frequency_response(lin.loop_system(loop, 6), hi).complex.ravel() - 1.0)) > 1e-3
    # the closed loop target → Y, δ, r: interconnected Padé system against the exact-delay FRD
    cl = ct.frequency_response(lin.closed_loop_system(loop, 6), w).complex
    cf = lin.closed_loop_frd(loop, w).complex
    assert np.max(np.abs(cl / cf - 1.0)) < 1e-8


def test_systems_are_named():
    loop = lin.driver_loop(CONT.replace(cueing=WASH))
    L = lin.loop_system(loop)
    assert (L.name, L.input_labels, L.output_labels) == ("L_pade", [lin.LOOP_INPUT], [lin.LOOP_OUTPUT])
    F = lin.loop_frd(loop)
    assert isinstance(F, ct.FrequencyResponseData) and F.name == "L_exact" and F.input_labels == [lin.LOOP_INPUT]
    cl = lin.closed_loop_system(loop)
    assert cl.input_labels == ["y_target_m"] and tuple(cl.output_labels) == lin.CLOSED_LOOP_OUTPUTS
    assert tuple(lin.closed_loop_frd(loop, [1.0]).output_labels) == lin.CLOSED_LOOP_OUTPUTS
    veh = lin.vehicle_system(CONT)
    assert veh.input_labels == ["delta_rad"] and veh.state_labels == ["v_y", "r"]
    assert veh.output_labels == ["v_y_m_s", "yaw_rate_rad_s", "a_y_m_s2"]
    W = yaw_washout_tf(0.1, 2)
    assert (W.name, W.input_labels, W.output_labels) == ("yaw_washout", ["r"], ["omega_body"])
    Wd = vestibular_system(CONT.replace(cueing=WASH))
    assert Wd.input_labels == ["r"] and Wd.output_labels == ["omega_body"] and Wd.dt == CONT.dt_s
    ss = lin.continuous_loop(CONT).state_space()
    assert ss.input_labels == list(lin.LOOP_INPUTS) and ss.output_labels == list(lin.LOOP_OUTPUTS)
    # python-control's own tools take them as they are
    import matplotlib

    matplotlib.use("Agg")
    cp = ct.bode_plot([F, L], display_margins=True)
    texts = [cp.axes[0, 0].get_title()] + [t.get_text() for t in cp.figure.texts]
    assert any("L_exact: Gm" in t and "L_pade: Gm" in t for t in texts), texts
    assert ct.nyquist_response(L).count == 0  # stable loop, no open-loop RHP poles: no encirclement
    import matplotlib.pyplot as plt

    plt.close("all")


def test_washout_sections_are_c2d_and_equal_the_loop_recursion():
    f_b, dt = 0.1, 0.01
    a = washout_section_pole(f_b, dt)
    sec = ct.c2d(ct.tf([1.0, 0.0], [1.0, 2 * math.pi * f_b]), dt, "zoh")
    assert np.allclose(np.squeeze(sec.den[0][0]), [1.0, -a], rtol=1e-14)
    for n in (1, 2, 3):
        u = np.random.default_rng(n).standard_normal(500)
        y = apply_discrete(yaw_washout_discrete(f_b, n, dt), u)
        x, out = np.zeros(n), np.empty_like(u)
        for i, ui in enumerate(u):  # ``ContinuousLoop.step``'s recursion, x⁺ = a x + (1 − a) u, y = u − x
            v = ui
            for k in range(n):
                nxt = v - x[k]
                x[k] = a * x[k] + (1 - a) * v
                v = nxt
            out[i] = v
        assert np.max(np.abs(y - out)) < 1e-9  # apply_discrete filters the transfer function (rounding)


@pytest.mark.parametrize("driver", ["intermittent", "continuous"])
def test_user_vehicle_equal_to_builtin_gives_identical_results(driver):
    cfg = SteeringConfig(driver=driver)
    alphas = np.linspace(0.0, 1.2, 6)
    ref = simulate(cfg, 6, seed=5, alpha=alphas, record=2)
    user = simulate(cfg, 6, seed=5, alpha=alphas, record=2, vehicle=fitted_2state())
    for name in ("J_path", "J_steer", "J_tot", "n_adjustments", "n_samples", "peak_yaw_rate_rad_s"):
        assert np.array_equal(getattr(user, name), getattr(ref, name)), name
    for a, b in zip(user.timeseries, ref.timeseries):
        assert all(np.array_equal(a[k], b[k]) for k in a)
    assert not ref.systems
    rec = user.systems["vehicle"]
    assert np.array_equal(rec["A"], fitted_2state().A) and rec["inputs"] == ["delta_rad"]
    assert json.loads(json.dumps(user.summary()))["systems"]["vehicle"]["B"] == np.asarray(fitted_2state().B).tolist()
    # the Kalman estimator's internal model is the engine's plant: identical too
    kal = SteeringConfig(driver=driver, perception="kalman")
    assert np.array_equal(simulate(kal, 3, seed=4).J_tot, simulate(kal, 3, seed=4, vehicle=fitted_2state()).J_tot)
    # a second vehicle kind: the single-track model at the config's speed, with sideslip
    st = cfg.replace(vehicle_model="single_track", sideslip=True)
    r1 = simulate(st, 3, seed=1)
    r2 = simulate(st.replace(vehicle_model="fitted_2state"), 3, seed=1, vehicle=single_track(st.speed_m_s, 12.0))
    assert np.array_equal(r1.J_tot, r2.J_tot)


def test_siso_yaw_rate_vehicle():
    cfg = SteeringConfig(driver="continuous")
    tf = ct.ss2tf(fitted_2state()[1, 0])  # r/δ of the fitted model
    veh = vehicle_from_system(tf)
    assert veh.state_labels == ["x_internal", "r"]
    w = np.logspace(-1, 1.5, 20)
    assert np.allclose(lin.frequency_response(veh[1, 0], w), lin.frequency_response(tf, w), rtol=1e-12)
    ref = simulate(cfg, 4, seed=2)
    user = simulate(cfg, 4, seed=2, vehicle=tf)
    assert np.allclose(user.J_tot, ref.J_tot, rtol=1e-9)  # Euler is realisation-invariant up to rounding
    assert user.systems["vehicle"]["kind"] == "TransferFunction" and user.systems["vehicle"]["num"]
    # the analytic loop with the same vehicle has the same margins
    m_user = lin.loop_margins(lin.driver_loop(cfg, vehicle=tf))
    assert m_user["phase_margin_deg"] == pytest.approx(lin.loop_margins(lin.driver_loop(cfg))["phase_margin_deg"],
                                                       rel=1e-9)
    # a first-order r/δ fits too
    assert vehicle_from_system(ct.tf([2.0], [1.0, 4.0])).nstates == 2


def test_user_vehicle_refusals():
    tf = ct.ss2tf(fitted_2state()[1, 0])
    with pytest.raises(ValueError, match="order 3"):
        simulate(SteeringConfig(), vehicle=ct.tf([1.0], [1.0, 3.0, 3.0, 1.0]))
    with pytest.raises(ValueError, match="sideslip"):
        simulate(SteeringConfig(sideslip=True), vehicle=tf)
    with pytest.raises(ValueError, match="continuous-time"):
        simulate(SteeringConfig(), vehicle=ct.c2d(tf, 0.01))
    with pytest.raises(ValueError, match="strictly proper"):
        simulate(SteeringConfig(), vehicle=ct.tf([1.0, 0.0, 1.0], [1.0, 2.0, 1.0]))
    with pytest.raises(ValueError, match="engine's kernels"):
        simulate(SteeringConfig(driver="lqg"), vehicle=fitted_2state())
    with pytest.raises(TypeError, match="python-control"):
        simulate(SteeringConfig(), vehicle=np.eye(2))


def test_user_washout():
    cfg = SteeringConfig(driver="continuous")
    wash = cfg.replace(cueing=WASH)
    ref = simulate(wash, 4, seed=3, alpha=0.8)
    # the engine's own discrete washout handed in as a user system: identical
    same = simulate(cfg, 4, seed=3, alpha=0.8, washout=yaw_washout_discrete(0.1, 2, cfg.dt_s))
    assert np.array_equal(same.J_tot, ref.J_tot)
    assert same.systems["washout"]["dt"] == cfg.dt_s
    # a continuous W(s) is discretised whole by ct.c2d (ZOH of the cascade, not per section): close
    cont = simulate(cfg, 4, seed=3, alpha=0.8, washout=yaw_washout_tf(0.1, 2))
    assert np.allclose(cont.J_tot, ref.J_tot, rtol=0.02) and not np.array_equal(cont.J_tot, ref.J_tot)
    with pytest.raises(ValueError, match="both given"):
        simulate(wash, washout=yaw_washout_tf(0.1, 2))
    with pytest.raises(ValueError, match="sample time"):
        washout_system(yaw_washout_discrete(0.1, 2, 0.02), cfg.dt_s)
    with pytest.raises(ValueError, match="SISO"):
        washout_system(fitted_2state(), cfg.dt_s)
    # the analytic loop with the user's continuous washout equals the config's washout loop
    a = lin.loop_margins(lin.driver_loop(wash))
    b = lin.loop_margins(lin.driver_loop(cfg, washout=yaw_washout_tf(0.1, 2)))
    assert b["phase_margin_deg"] == pytest.approx(a["phase_margin_deg"], rel=1e-9)


def test_time_response_data():
    res = simulate(SteeringConfig(), 2, seed=1, record=1)
    tr = lin.time_response(res)
    assert isinstance(tr, ct.TimeResponseData)
    ts = res.timeseries[0]
    assert np.array_equal(tr.time, ts["t_s"])
    i = tr.output_labels.index("yaw_rate_rad_s")
    assert np.array_equal(tr.outputs[i], ts["yaw_rate_rad_s"])
    assert tr.input_labels == ["y_target_m"] and np.array_equal(np.squeeze(tr.inputs), ts["y_target_m"])
    df = tr.to_pandas()
    assert "yaw_rate_rad_s" in df.columns and len(df) == ts["t_s"].size
    sel = lin.time_response(res, outputs=["y_m", "steering_wheel_angle_rad"], inputs=())
    assert sel.outputs.shape == (2, ts["t_s"].size) and sel.ninputs == 0
    with pytest.raises(ValueError, match="not a recorded run"):
        lin.time_response(res, run=1)
    with pytest.raises(ValueError, match="no time series"):
        lin.time_response(simulate(SteeringConfig(), 1))


def test_freq_figures_are_drawn_by_python_control():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from vvsteer.comparisons import frequency as fr

    sweep = lin.loop_sweep(CONT, alphas=(0.6, 1.0), check_simulator=False)
    fig = fr.plot_loop_bode(sweep)
    titles = " ".join([a.get_title() for a in fig.axes] + [t.get_text() for t in fig.texts])
    assert "Gm = " in titles and "Pm = " in titles and "L at α=0·6" in titles  # ct.bode_plot's margins
    # the exact-delay curve drawn is the FRD's magnitude
    line = fig.axes[0].get_lines()[0]
    w, mag = line.get_data()
    loop = lin.driver_loop(CONT, alpha=0.6)
    assert np.allclose(mag, np.abs(loop.response(w)), rtol=1e-12)
    fig2 = fr.plot_nyquist(sweep)
    re_im = [ln.get_data() for ln in fig2.axes[0].get_lines() if len(ln.get_xdata()) == 2000]
    assert re_im and np.allclose(re_im[0][0] + 1j * re_im[0][1], loop.response(np.logspace(-0.5, 1.6, 2000)),
                                 rtol=1e-9, atol=1e-12)
    plt.close("all")
