"""The lateral (otolith) channel in the loop: washout, tilt coordination, otolith organ, Kalman row."""
import numpy as np
import pytest

from vvsteer.model import DEG, SteeringConfig, simulate
from vvsteer.model.cueing import lateral_cue

BASE = SteeringConfig(driver="continuous", perception="kalman", kalman={"sigma_u_deg": 1.0, "otolith": True})


def _run(cfg, seed=3):
    return simulate(cfg, n_runs=1, seed=seed, record=True).timeseries[0]


@pytest.mark.parametrize("cueing", [{}, {"lateral_break_hz": 0.3, "lateral_gain": 0.6, "tilt_rate_limit_deg_s": 2.0}])
def test_in_loop_chain_equals_library_chain(cueing):
    """The engine's cued specific force, tilt and otolith output equal cueing.lateral_cue on its a_y."""
    cfg = BASE.replace(cueing=cueing, kalman={**BASE.kalman, "sigma_oto_m_s2": 1e-12})
    ts = _run(cfg)
    ref = lateral_cue(ts["a_y_m_s2"], cfg.dt_s, cueing)
    np.testing.assert_allclose(ts["tilt_rad"], ref["tilt_rad"], atol=1e-10)
    np.testing.assert_allclose(ts["f_y_cued_m_s2"], ref["f_y_m_s2"], atol=1e-9)
    np.testing.assert_allclose(ts["otolith_m_s2"], ref["otolith"], atol=1e-8)


def test_tilt_rate_never_exceeds_its_limit_in_the_loop():
    cfg = BASE.replace(cueing={"lateral_break_hz": 0.5, "lateral_gain": 1.0, "tilt_rate_limit_deg_s": 1.5})
    ts = _run(cfg)
    rate = np.abs(np.diff(ts["tilt_rad"])) / cfg.dt_s
    assert rate.max() <= np.radians(1.5) * (1 + 1e-12)
    assert rate.max() > 0.9 * np.radians(1.5)  # the limit is reached on the slalom


def test_internal_otolith_model_matches_the_plant():
    """With poor yaw cues and a precise otolith, r̂ leans on the otolith row: unbiased when the cab
    reproduces a_y (the filter's model matches the plant), biased when lateral motion is scaled down."""
    cfg = BASE.replace(sigma_vis_rad_s=20 * DEG, sigma_ves_rad_s=20 * DEG,
                       kalman={"sigma_u_deg": 3.0, "otolith": True, "sigma_oto_m_s2": 1e-3})

    def gain(c):
        ts = _run(c)
        return np.polyfit(ts["yaw_rate_rad_s"], ts["omega_hat_rad_s"], 1)[0]

    assert gain(cfg) == pytest.approx(1.0, abs=0.01)
    assert gain(cfg.replace(cueing={"lateral_gain": 0.5})) < 0.75


def test_otolith_noise_per_sample():
    ts = _run(BASE.replace(kalman={**BASE.kalman, "sigma_oto_m_s2": 0.05}))
    ts0 = _run(BASE.replace(kalman={**BASE.kalman, "sigma_oto_m_s2": 1e-12}))
    # same seed, same sensory numbers: the difference of the two runs' first samples is the noise alone
    noise = ts["otolith_m_s2"][:1] - ts0["otolith_m_s2"][:1]
    assert abs(noise[0]) > 0
    assert np.std(ts["otolith_m_s2"] - lateral_cue(ts["a_y_m_s2"], 0.01, {})["otolith"]) == \
        pytest.approx(0.05, rel=0.08)


@pytest.mark.parametrize("bad,word", [({"otolith": "ears"}, "otolith"), ({"otolith": True, "sigma_oto_m_s2": -1.0},
                                       "sigma_oto_m_s2"),
                                      ({"otolith": True, "delays": {"vis_s": 0.1}}, "delays")])
def test_bad_otolith_options(bad, word):
    with pytest.raises(ValueError, match=word):
        simulate(BASE.replace(kalman={"sigma_u_deg": 1.0, **bad}), n_runs=1)


def test_lateral_closed_loop_rows():
    from vvsteer.comparisons.motion_cueing import lateral_closed_loop

    rows = lateral_closed_loop(n_runs=2, settings=((0.5, 0.3),))
    assert rows[0]["dJ_path"] == 0.0 and rows[1]["G_a"] == 0.5
    assert rows[1]["dJ_path"] != 0.0 and all(r["J_path"] > 0 for r in rows)
