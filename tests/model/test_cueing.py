"""Motion-cueing block: yaw washout in the vestibular channel, lateral washout and tilt coordination."""
import math

import numpy as np
import pytest

from vvsteer.model import SteeringConfig, simulate
from vvsteer.model.cueing import (apply_discrete, cueing_options, cueing_options_from_cli, cued_yaw_rate,
                                  lateral_cue, platform_yaw_rad, rate_limit, tilt_coordination,
                                  vestibular_channel, vestibular_system, yaw_envelope_rad, yaw_washout_discrete,
                                  yaw_washout_tf)

DT = 0.01


def washout(f_b, order=2):
    return {"kind": "washout", "washout_break_hz": f_b, "washout_order": order}


@pytest.mark.parametrize("order", [1, 2, 3])
def test_washout_with_vanishing_break_frequency_is_unit_filter(order):
    u = np.random.default_rng(1).standard_normal(4000)
    y = apply_discrete(yaw_washout_discrete(1e-9, order, DT), u)
    assert np.max(np.abs(y - u)) < 1e-6
    assert yaw_washout_discrete(0.0, order, DT).nstates == 0


@pytest.mark.parametrize("driver", ["intermittent", "continuous"])
def test_washout_break_to_zero_equals_linear_scaling_by_its_gain(driver):
    G = 0.6
    scaling = simulate(SteeringConfig(driver=driver, alpha=G), n_runs=4, seed=3)
    # the continuous driver is smooth in its input; the intermittent one switches at a threshold,
    # so a tiny input change can move an adjustment: only the near-limit value is compared there
    limits = ((1e-7, 1e-4), (1e-5, 1e-2)) if driver == "continuous" else ((1e-8, 1e-4),)
    for f_b, tol in limits:
        wash = simulate(SteeringConfig(driver=driver, alpha=G, cueing=washout(f_b, 3)), n_runs=4, seed=3)
        assert np.allclose(wash.J_path, scaling.J_path, rtol=tol)
        assert np.allclose(wash.J_steer, scaling.J_steer, rtol=tol)
    # and a real washout is not the same as scaling (the test can fail)
    wash = simulate(SteeringConfig(driver=driver, alpha=G, cueing=washout(0.1)), n_runs=4, seed=3)
    assert not np.allclose(wash.J_path, scaling.J_path, rtol=1e-2)


def test_scaling_kind_is_todays_behaviour():
    a = simulate(SteeringConfig(alpha=0.4), n_runs=3, seed=5)
    b = simulate(SteeringConfig(alpha=0.4, cueing={"kind": "scaling"}), n_runs=3, seed=5)
    assert np.array_equal(a.J_path, b.J_path)


def test_engine_applies_filter_to_yaw_rate_then_alpha():
    cfg = SteeringConfig(driver="continuous", alpha=0.7, cueing=washout(0.2, 2), sigma_vis_rad_s=0.0,
                         sigma_ves_rad_s=0.0)
    ts = simulate(cfg, n_runs=1, record=True).timeseries[0]
    expected = cued_yaw_rate(ts["yaw_rate_rad_s"], cfg)
    assert np.max(np.abs(ts["omega_ves_rad_s"] - expected)) < 1e-12
    assert np.max(np.abs(expected)) > 0.01


def test_discrete_washout_matches_continuous_tf():
    f = 0.156
    w = 2 * math.pi * f
    for f_b in (0.02, 0.1, 0.5):
        for n in (1, 2, 3):
            hc = complex(np.squeeze(yaw_washout_tf(f_b, n)(1j * w)))
            hd = complex(np.squeeze(yaw_washout_discrete(f_b, n, DT)(np.exp(1j * w * DT))))
            # ZOH of each section errs by about ω_b Δt/2 relative (the hold's half-sample shift)
            assert abs(hd - hc) < 1.1 * n * math.pi * f_b * DT * abs(hc) + 1e-9
            assert abs(hc - ((1j * w) / (1j * w + 2 * math.pi * f_b)) ** n) < 1e-9
    # a washout forgets a sustained yaw rate: the step response decays to zero
    y = apply_discrete(yaw_washout_discrete(0.1, 2, DT), np.ones(20000))
    assert y[0] == pytest.approx(1.0) and abs(y[-1]) < 1e-3


def test_vestibular_channel_shapes_and_canals():
    A, B, C, D = vestibular_channel(SteeringConfig(cueing=washout(0.1, 3)))
    assert A.shape == (3, 3) and B.shape == (3,) and C.shape == (3,) and D.shape == (1,)
    A, B, C, D = vestibular_channel(SteeringConfig(cueing={"kind": "scaling"}))
    assert A.shape == (0, 0) and D[0] == 1.0
    pytest.importorskip("vvsteer.model.sensors")
    cfg = SteeringConfig(cueing=washout(0.1, 2), kalman={"scc": True})
    sys = vestibular_system(cfg)
    assert sys.nstates == 4
    from vvsteer.model.sensors import scc_ss

    w = 2 * math.pi * 0.156
    expect = complex(np.squeeze(yaw_washout_tf(0.1, 2)(1j * w))) * complex(np.squeeze(scc_ss()(1j * w)))
    assert abs(complex(np.squeeze(sys(np.exp(1j * w * DT)))) - expect) < 0.01 * abs(expect)


def test_gain_convention_and_cli_options():
    ch = cueing_options_from_cli("washout", 0.6, 0.05, 3)
    assert ch == {"alpha": 0.6, "cueing": {"kind": "washout", "washout_break_hz": 0.05, "washout_order": 3}}
    cfg = SteeringConfig().replace(**ch)
    assert cfg.alpha == 0.6
    assert cueing_options_from_cli("scaling", 0.5) == {"alpha": 0.5, "cueing": {"kind": "scaling"}}
    assert cueing_options_from_cli("washout", None, 0.1) == {
        "cueing": {"kind": "washout", "washout_break_hz": 0.1, "washout_order": 2}}
    with pytest.raises(ValueError, match="config.alpha"):
        cueing_options({"kind": "washout", "washout_gain": 0.5})
    with pytest.raises(ValueError, match="washout-break-hz"):
        cueing_options_from_cli("washout", 0.5)
    with pytest.raises(ValueError, match="--cueing"):
        cueing_options_from_cli("tilt", 0.5)
    with pytest.raises(ValueError, match="need --cueing washout"):
        cueing_options_from_cli("scaling", 0.5, 0.1)


@pytest.mark.parametrize("bad, match", [({"kind": "washout", "washout_order": 4}, "washout_order"),
                                        ({"kind": "washout", "washout_break_hz": -1}, "washout_break_hz"),
                                        ({"kind": "bogus"}, "kind"), ({"colour": 1}, "unknown"),
                                        ({"kind": "scaling", "washout_break_hz": 0.1}, "only used"),
                                        ({"tilt_rate_limit_deg_s": 0.0}, "tilt")])
def test_bad_cueing_options(bad, match):
    with pytest.raises(ValueError, match=match):
        cueing_options(bad)
    with pytest.raises(ValueError, match=match):
        simulate(SteeringConfig(cueing=bad), n_runs=1)


def test_platform_yaw_and_envelope():
    cfg = SteeringConfig(alpha=0.5)
    r = np.full(101, 0.1)
    psi = platform_yaw_rad(r, cfg)
    assert psi[0] == 0.0 and psi[-1] == pytest.approx(0.5 * 0.1 * 100 * DT)
    assert yaw_envelope_rad(psi) == pytest.approx(psi[-1] / 2)
    # a washout bounds the platform yaw of a sustained turn; scaling does not
    wash = SteeringConfig(alpha=0.5, cueing=washout(0.1, 2))
    r = np.full(6000, 0.1)
    assert abs(platform_yaw_rad(r, wash)[-1]) < 1e-3 < abs(platform_yaw_rad(r, cfg)[-1])


def test_tilt_coordination_never_exceeds_rate_limit():
    rng = np.random.default_rng(0)
    a = np.concatenate([np.zeros(100), 4 * np.ones(800), -6 * np.ones(600), rng.standard_normal(2000) * 3])
    for limit in (1.0, 3.0, 10.0):
        theta = tilt_coordination(a, DT, break_hz=0.5, rate_limit_deg_s=limit)
        rate = np.abs(np.diff(np.concatenate([[0.0], theta]))) / DT
        assert rate.max() <= math.radians(limit) * (1 + 1e-12)
        assert rate.max() > 0.9 * math.radians(limit)  # the limit is actually active
    x = np.linspace(-1, 1, 50)
    assert np.all(np.abs(np.diff(np.concatenate([[0], rate_limit(x, DT, 2.0)]))) <= 2.0 * DT * (1 + 1e-12))


def test_tilt_reaches_steady_tilt_and_lateral_chain_renders_sustained_force():
    a = np.ones(8000)  # 1 m/s² sustained
    theta = tilt_coordination(a, DT, break_hz=0.2, rate_limit_deg_s=3.0, gain=0.8)
    assert theta[-1] == pytest.approx(math.asin(0.8 / 9.81), rel=1e-4)
    cue = lateral_cue(a, DT, {"lateral_gain": 0.8, "lateral_break_hz": 0.3})
    assert abs(cue["a_platform_m_s2"][-1]) < 1e-3          # the washout forgets it ...
    assert cue["f_y_m_s2"][-1] == pytest.approx(0.8, rel=1e-3)  # ... the tilt renders it
    assert cue["a_platform_m_s2"][0] == pytest.approx(0.8)  # onset from translation
    assert np.max(np.abs(np.diff(cue["tilt_rad"]))) <= math.radians(3.0) * DT * (1 + 1e-12)
    no_tilt = lateral_cue(a, DT, {"lateral_gain": 0.8, "lateral_break_hz": 0.3, "tilt": False})
    assert abs(no_tilt["f_y_m_s2"][-1]) < 1e-3


def test_lateral_washout_break_to_zero_is_scaling_and_otolith_gain():
    a = np.sin(np.arange(3000) * DT)
    cue = lateral_cue(a, DT, {"lateral_gain": 0.5, "lateral_break_hz": 0.0})
    assert np.allclose(cue["f_y_m_s2"], 0.5 * a)
    # otolith step response of 0.4(1+10s)/((1+5s)(1+0.016s)): ≈ 0.4(1 + e^(−t/5 s)) after the 16 ms lag
    oto = lateral_cue(np.ones(20000), DT, {"lateral_break_hz": 0.0})["otolith"]
    t = np.arange(oto.size) * DT
    late = t > 0.2
    assert np.allclose(oto[late], 0.4 * (1 + np.exp(-t[late] / 5.0)), rtol=0.01)


def test_washout_functions_check_order_and_dt():
    with pytest.raises(ValueError, match="washout_order"):
        yaw_washout_tf(0.1, 4)
    with pytest.raises(ValueError, match="washout_order"):
        yaw_washout_discrete(0.1, 0, DT)
    with pytest.raises(ValueError, match="dt_s"):
        yaw_washout_discrete(0.1, 2, 0.0)
    with pytest.raises(ValueError, match="max_rate"):
        rate_limit([0.0, 1.0], DT, 0.0)
