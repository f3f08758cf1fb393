"""The vectorised-numpy peers (vvsteer/numpy_peers.py) against the engine, run by run, on the same noise.

Both sides draw each run's numbers from the run's own stream (the engine with its compiled filler,
the peers with numpy's public ``Generator``), so each run must come out the same. They differ only in
rounding (the engine keeps cos/sin by recurrences, the peers call sin and √(1 − sin²); a few sums
are grouped differently): costs agree to RTOL (largest difference seen 1.3e-13), step counts,
adjustment counts and divergence flags exactly.
"""
import numpy as np
import pytest

from vvsteer.model import SteeringConfig, prepare, run_seeds, simulate
from vvsteer.model.simulator import noise_block_tiers
from vvsteer.model.engine.streams import RunStreams
from vvsteer.numpy_peers import (
    draw_noise_numpy,
    simulate_continuous_numpy,
    simulate_intermittent_numpy,
    simulate_numpy,
)

RTOL = 1e-11
SMALL_ANGLE = {"kinematics": "small_angle", "omega_star_mode": "arc_small_angle"}
OPTIONS = {"default": {}, "small_angle": SMALL_ANGLE}


def assert_same_runs(cfg, seeds, **per_run):
    """Engine and numpy peer on the same seeds: the same runs, to RTOL in the costs."""
    eng = simulate(cfg, seeds=seeds, **per_run)
    peer = simulate_numpy(cfg, seeds, **per_run)
    np.testing.assert_array_equal(peer.n_samples, eng.n_samples)
    np.testing.assert_array_equal(peer.diverged, eng.diverged)
    np.testing.assert_array_equal(peer.n_adjustments, eng.n_adjustments)
    for name in ("J_path", "J_steer", "J_tot"):
        np.testing.assert_allclose(getattr(peer, name), getattr(eng, name), rtol=RTOL, atol=0, err_msg=name)
    return eng


@pytest.mark.parametrize("options", OPTIONS)
@pytest.mark.parametrize("driver", ["intermittent", "continuous"])
def test_numpy_peer_equals_engine(driver, options):
    cfg = SteeringConfig(driver=driver, **OPTIONS[options])
    eng = assert_same_runs(cfg, run_seeds(2024, 40))
    assert not eng.diverged.any()
    if driver == "intermittent":
        assert eng.n_adjustments.min() > 50


@pytest.mark.parametrize("options", OPTIONS)
@pytest.mark.parametrize("driver", ["intermittent", "continuous"])
def test_numpy_peer_equals_engine_with_diverging_runs(driver, options):
    """K from 1 to 8: the high gains diverge at various steps, the rest finish (and, past half the rows
    ended, the peer drops the ended rows)."""
    cfg = SteeringConfig(driver=driver, **OPTIONS[options])
    eng = assert_same_runs(cfg, run_seeds(7, 72), K_s=np.linspace(1.0, 8.0, 72))
    assert 10 < eng.diverged.sum() < 62
    assert len(np.unique(eng.n_samples[eng.diverged])) > 5


def test_numpy_peer_repeats_runs_with_larger_blocks_like_the_engine():
    """Runs that use up their motor block (many adjustments) or their sensory block (a longer run)."""
    eng = assert_same_runs(SteeringConfig(), run_seeds(11, 24), k=np.geomspace(300.0, 20000.0, 24))
    assert eng.n_adjustments.max() > 512 and eng.n_adjustments.min() < 256
    for driver in ("intermittent", "continuous"):
        cfg = SteeringConfig(driver=driver, path_amplitude_m=8.0)
        eng = assert_same_runs(cfg, run_seeds(12, 20))
        assert eng.n_samples.min() > prepare(cfg).n_nominal + 62  # past the first sensory block


@pytest.mark.parametrize("changes", [
    {"omega_star_mode": "bearing"}, {"vehicle_model": "single_track"}, {"noise_mode": "density"},
    {"k_acts_on": "yaw_rate_error", "K_s": 1.0, "k": 600.0}, {"steer_cost_amplitude": "planned"},
    {"steer_cost_units": "deg"}, {"kinematics": "small_angle"}, {"omega_star_mode": "arc_small_angle"},
    {"driver": "continuous", "steer_cost_cont_sum": "time_average"}, {"driver": "continuous", "speed_m_s": 15.0}])
def test_numpy_peer_equals_engine_other_options(changes):
    assert_same_runs(SteeringConfig(**changes), run_seeds(3, 12))


def test_numpy_peer_per_run_values_and_rescaling():
    n = 20
    assert_same_runs(SteeringConfig(), run_seeds(5, n), alpha=np.linspace(0.0, 1.0, n),
                     vestibular_rescaling=np.arange(n) % 2 == 0, W_vis=np.linspace(0.2, 0.9, n),
                     T_P_s=np.linspace(1.2, 2.2, n), sigma_vis_rad_s=np.linspace(0.002, 0.02, n))
    assert_same_runs(SteeringConfig(**SMALL_ANGLE), run_seeds(6, n), T_P_s=np.linspace(1.2, 2.2, n))


def test_draw_noise_numpy_gives_the_engines_numbers():
    prep = prepare(SteeringConfig())
    seeds = run_seeds(99, 5)
    for s_len, m_len in noise_block_tiers(prep):
        sense, motor = draw_noise_numpy(seeds, s_len, m_len)
        ref_s, ref_m = np.zeros((5, s_len)), np.zeros((5, m_len))
        RunStreams().fill(seeds, ref_s, ref_m)
        np.testing.assert_array_equal(sense, ref_s)
        np.testing.assert_array_equal(motor, ref_m)


@pytest.mark.parametrize("changes,name", [
    ({"sideslip": True}, "sideslip"), ({"omega_star_noise": True}, "omega_star_noise"),
    ({"sigma_n": 0.1}, "sigma_n"), ({"leak": 0.5}, "leak"), ({"gating": 0.01}, "gating"),
    ({"refractory_s": 0.1}, "refractory_s"), ({"tau_s": 0.1}, "tau_s"), ({"tau_m": 0.1}, "tau_m"),
    ({"H_scaling": "scaled_K_Gss"}, "H_scaling"), ({"manoeuvre": "lane_change"}, "manoeuvre"),
    ({"path_start": "lead_in"}, "path_start"), ({"perception": "kalman"}, "perception"),
    ({"cueing": {"kind": "washout", "washout_break_hz": 0.1}}, "cueing")])
def test_numpy_peer_names_the_option_it_lacks(changes, name):
    with pytest.raises(NotImplementedError, match=name):
        simulate_numpy(SteeringConfig(**changes), run_seeds(1, 2))


def test_driver_functions():
    seeds = run_seeds(8, 3)
    a = simulate_intermittent_numpy(seeds)
    b = simulate_continuous_numpy(seeds)
    assert a.n_adjustments.min() > 0 and b.n_adjustments.max() == 0 and a.n_runs == b.n_runs == 3
    with pytest.raises(ValueError, match="intermittent"):
        simulate_intermittent_numpy(seeds, SteeringConfig(driver="continuous"))
    with pytest.raises(ValueError, match="continuous"):
        simulate_continuous_numpy(seeds, SteeringConfig())


def test_python_control_peer_equals_engine():
    """The benchmark's python-control peer (``forced_response`` of the discrete closed loop) is the engine's
    small-angle continuous driver, run by run on the same noise."""
    from vvsteer.bench import SMALL_ANGLE, control_run

    cfg = SteeringConfig(driver="continuous", alpha=0.7, **SMALL_ANGLE)
    r = simulate(cfg, n_runs=6, seed=21)
    got = [control_run(cfg, s) for s in run_seeds(21, 6)]
    assert [g["n_samples"] for g in got] == list(r.n_samples)
    for key in ("J_path", "J_steer", "J_tot"):
        np.testing.assert_allclose([g[key] for g in got], getattr(r, key), rtol=1e-12)
    for bad in ({"kinematics": "exact"}, {"start_state": "apex"}, {"vestibular_rescaling": True}):
        with pytest.raises(ValueError, match=next(iter(bad))):
            control_run(cfg.replace(**bad), run_seeds(21, 1)[0])
