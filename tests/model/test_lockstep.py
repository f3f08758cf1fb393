"""The lock-step kernel gives the scalar kernel's numbers exactly, for every option it covers."""
import numpy as np
import pytest

from vvsteer.model import SteeringConfig, prepare, simulate
from vvsteer.model.simulator import CHUNK, LOCKSTEP_MIN_RUNS, MOTOR_BLOCK, MOTOR_FIRST, noise_block_tiers

CASES = [
    {},
    {"driver": "continuous"},
    {"omega_star_noise": True, "sigma_n": 0.8, "leak": 0.5, "gating": 0.05},
    {"tau_s_s": 0.05, "tau_m_s": 0.1, "refractory_s": 0.3},
    {"driver": "continuous", "tau_s_s": 0.03, "tau_m_s": 0.05},
    {"sideslip": True, "omega_star_mode": "bearing", "steer_cost_amplitude": "planned"},
    {"kinematics": "small_angle", "omega_star_mode": "arc_small_angle", "noise_mode": "density"},
    {"k_acts_on": "yaw_rate_error", "H_scaling": "scaled_K_Gss"},
    {"manoeuvre": "lane_change"},
    {"driver": "continuous", "manoeuvre": "double_lane_change"},
    {"speed_m_s": 30.0, "cone_spacing_m": 15.0},  # slalom phase step 0.063 rad: the exact rotation
]


def _config(kw):
    kw = dict(kw)
    for short, name in (("tau_s_s", "tau_s"), ("tau_m_s", "tau_m")):
        if short in kw:
            kw[name] = kw.pop(short)
    return SteeringConfig(**kw)


@pytest.mark.parametrize("kw", CASES, ids=[",".join(sorted(c)) or "defaults" for c in CASES])
def test_lockstep_equals_scalar_kernel(kw):
    c = _config(kw)
    assert prepare(c).lockstep
    n = 52  # more than one chunk, the second one partly filled (20 of 32 rows)
    per_run = {"alpha": np.linspace(0.0, 1.0, n), "W_vis": np.linspace(0.3, 1.0, n),
               "vestibular_rescaling": np.arange(n) % 3 == 0, "K_s": np.linspace(1.0, 3.0, n)}
    fast = simulate(c, n, seed=11, **per_run)
    scalar = simulate(c, n, seed=11, record=True, **per_run)  # time series: scalar kernel
    for name in ("J_path", "J_steer", "n_adjustments", "diverged", "n_samples", "ssq_vis", "ssq_ves",
                 "sum_r2", "peak_yaw_rate_rad_s"):
        np.testing.assert_array_equal(getattr(fast, name), getattr(scalar, name), err_msg=name)
    for (t1, a1), (t2, a2) in zip(fast.adjustments, scalar.adjustments):
        np.testing.assert_array_equal(t1, t2)
        np.testing.assert_array_equal(a1, a2)


def test_lockstep_handles_diverging_and_exhausted_runs():
    # continuous driver at alpha=0 with W_vis=0.5 is unstable; a huge k makes the intermittent driver
    # adjust every step and use up its motor block (the run is then repeated with larger blocks)
    for c, kw in ((SteeringConfig(driver="continuous", max_lateral_error_m=3.0), {"alpha": 0.0, "W_vis": 0.5}),
                  (SteeringConfig(), {"k": 5e4})):
        fast = simulate(c, LOCKSTEP_MIN_RUNS, seed=2, **kw)
        scalar = simulate(c, LOCKSTEP_MIN_RUNS, seed=2, record=True, **kw)
        np.testing.assert_array_equal(fast.J_tot, scalar.J_tot)
        np.testing.assert_array_equal(fast.diverged, scalar.diverged)
    assert fast.n_adjustments.max() > MOTOR_BLOCK


def test_first_motor_draw_does_not_change_results(monkeypatch):
    """Runs with more than MOTOR_FIRST adjustments are repeated with the whole motor block: the same
    numbers as when the whole block is drawn at once."""
    import vvsteer.model.engine.dispatch as S

    c = SteeringConfig()
    k = np.repeat([300.0, 1200.0, 3000.0], 6)  # about 120, 300 and 600 adjustments per run
    staged = simulate(c, k.size, seed=4, k=k)
    assert (staged.n_adjustments > MOTOR_FIRST).sum() >= 4 and (staged.n_adjustments > MOTOR_BLOCK).any()
    monkeypatch.setattr(S, "MOTOR_FIRST", MOTOR_BLOCK)
    assert len(S.noise_block_tiers(prepare(c))) == 2
    whole = simulate(c, k.size, seed=4, k=k)
    for name in ("J_tot", "n_adjustments", "n_samples", "ssq_vis"):
        np.testing.assert_array_equal(getattr(staged, name), getattr(whole, name), err_msg=name)


@pytest.mark.parametrize("changes, first_runs", [({"k": 1500.0}, 0), ({"threshold": 0.25}, CHUNK)])
def test_runs_that_need_the_whole_motor_block_skip_the_first_draw(monkeypatch, changes, first_runs):
    """Runs expected to need more than the first MOTOR_FIRST motor numbers (k = 1500: about 350 adjustments)
    take the whole block at once; so do a batch's other runs when most runs of its first chunks needed it
    (threshold 0.25 at k = 300: about 300). Fewer runs are simulated twice, and the numbers are the same."""
    import vvsteer.model.engine.dispatch as S

    c = SteeringConfig(**changes)
    tried = []
    run_chunk = S.run_chunk
    monkeypatch.setattr(S, "run_chunk", lambda *a: (tried.append((a[5][1], len(a[3]))), run_chunk(*a))[1])
    staged = simulate(c, 4 * CHUNK, seed=9)
    assert sum(n for m, n in tried if m == MOTOR_FIRST) == first_runs
    assert (staged.n_adjustments > MOTOR_FIRST).all()
    monkeypatch.setattr(S, "MOTOR_FIRST", MOTOR_BLOCK)
    whole = simulate(c, 4 * CHUNK, seed=9)
    for name in ("J_tot", "n_adjustments", "n_samples", "ssq_vis"):
        np.testing.assert_array_equal(getattr(staged, name), getattr(whole, name), err_msg=name)


def test_motor_block_grows_with_the_run_length():
    """A run n times as long gets n motor blocks (and n first draws), so a long run is simulated once."""
    from vvsteer.model.engine.dispatch import MOTOR_BLOCK_STEPS, motor_block_size

    assert motor_block_size(3290) == MOTOR_BLOCK and motor_block_size(MOTOR_BLOCK_STEPS + 1) == 2 * MOTOR_BLOCK
    tiers = noise_block_tiers(prepare(SteeringConfig(n_cones=40)))
    assert tiers[0][1] == 4 * MOTOR_FIRST and tiers[1][1] == 4 * MOTOR_BLOCK
    assert noise_block_tiers(prepare(SteeringConfig(driver="continuous")))[0][1] == 1  # no motor noise
    r = simulate(SteeringConfig(n_cones=60), 12, seed=5)  # about 730 adjustments per run
    assert (r.n_adjustments > MOTOR_BLOCK).any() and not r.diverged.any()


@pytest.mark.parametrize("driver", ["intermittent", "continuous"])
def test_long_runs_are_simulated_once(monkeypatch, driver):
    """A run longer than its nominal steps by the mean of 1 − cos ψ (83 steps over 80 cones, more than the
    old slack of 64) still fits its nominal blocks (slack 1.5 %), so it is not simulated a second time."""
    import vvsteer.model.engine.dispatch as S

    tried = []
    run_chunk = S.run_chunk
    monkeypatch.setattr(S, "run_chunk", lambda *a: (tried.append(len(a[3])), run_chunk(*a))[1])
    cfg = SteeringConfig(driver=driver, n_cones=80)
    r = simulate(cfg, LOCKSTEP_MIN_RUNS, seed=3)
    assert sum(tried) == LOCKSTEP_MIN_RUNS and not r.diverged.any()
    assert (r.n_samples > prepare(cfg).n_nominal + 64).all()
    assert S.block_steps(3215) == 3215 + 64 and S.block_steps(25715) == 25715 + 386


def test_configurations_outside_lockstep_use_scalar_kernel():
    assert not prepare(SteeringConfig(perception="kalman")).lockstep
    assert not prepare(SteeringConfig(cueing={"washout_break_hz": 0.1, "washout_order": 1})).lockstep


def test_chunks_choose_the_kernel_by_their_number_of_runs(monkeypatch):
    """Chunks of at least LOCKSTEP_MIN_RUNS runs go through the lock-step kernel, smaller ones do not."""
    import vvsteer.model.engine.dispatch as S

    calls = []
    real = S.run_lockstep
    monkeypatch.setattr(S, "run_lockstep", lambda *a: calls.append(a[2]) or real(*a))
    simulate(SteeringConfig(), 32 + LOCKSTEP_MIN_RUNS, seed=1)
    simulate(SteeringConfig(), LOCKSTEP_MIN_RUNS - 1, seed=1)
    assert calls == [32, LOCKSTEP_MIN_RUNS]


def test_large_buffers_are_reused_only_after_release():
    import vvsteer.model.engine.dispatch as S

    prep = prepare(SteeringConfig())
    blocks = S.noise_block_tiers(prep)[0]
    b1, b2 = S.ChunkBuffers(prep, blocks), S.ChunkBuffers(prep, blocks)
    assert b1.noise_s is not b2.noise_s  # two batches at once never share
    b1.release()
    assert S.ChunkBuffers(prep, blocks).noise_s is b1.noise_s
    c = SteeringConfig()
    first = simulate(c, 40, seed=1, k=np.linspace(200.0, 2000.0, 40))  # some runs retried with larger blocks
    simulate(c, 5, seed=2)
    again = simulate(c, 40, seed=1, k=np.linspace(200.0, 2000.0, 40))
    np.testing.assert_array_equal(first.J_tot, again.J_tot)
    for (t1, a1), (t2, a2) in zip(first.adjustments, again.adjustments):
        np.testing.assert_array_equal(t1, t2)
        np.testing.assert_array_equal(a1, a2)


# ----------------------------------------------------------------------------- eligibility from the options
#: The value each option of the lock-step kernel takes in its case.
LOCKSTEP_VALUES = {
    "driver": "continuous",
    "dt_s": 0.005,
    "manoeuvre": "curve",
    "speed_m_s": 25.0,
    "path_amplitude_m": 2.0,
    "cone_spacing_m": 50.0,
    "n_cones": 6,
    "path_start": "lead_in",
    "lead_in_m": 30.0,
    "start_state": "straight",
    "T_P_s": 1.2,
    "omega_star_mode": "bearing",
    "omega_star_reference": "course",
    "omega_star_noise": True,
    "sigma_star_rad_s": 0.02,
    "vehicle_model": "single_track",
    "sideslip": True,
    "kinematics": "small_angle",
    "steering_ratio": 11.0,
    "perception": "cue_integration",
    "alpha": 0.6,
    "sigma_vis_rad_s": 0.02,
    "sigma_ves_rad_s": 0.02,
    "W_vis": 0.7,
    "vestibular_rescaling": True,
    "noise_mode": "density",
    "K_s": 1.5,
    "k": 600.0,
    "delta_T_s": 0.3,
    "threshold": 0.7,
    "k_acts_on": "yaw_rate_error",
    "H_scaling": "scaled_K_Gss_persist",
    "H_duration_s": 1.5,
    "sigma_m": 0.3,
    "sigma_n": 0.5,
    "leak": 0.5,
    "gating": 0.02,
    "refractory_s": 0.2,
    "tau_s": 0.05,
    "tau_m": 0.05,
    "k_path": 2.0,
    "k_steer": 5.0,
    "steer_cost_amplitude": "planned",
    "steer_cost_units": "deg",
    "steer_cost_cont_sum": "time_average",
    "max_lateral_error_m": 2.0,
    "reliability_inputs": "literal",
    "reweight_during_report": False,
    "n_convergence_runs": 3,
    "mechanism_labels": "literal",
    "B_alpha0": "skip",
    "K_continuous": "reuse_2.04",
    "E_search": "sequential",
    "kalman": {"sigma_u_deg": 2.0},  # options of a perception not in use
    "lqg": {"preview_s": 6.0},  # options of a driver not in use
}
#: What an option needs besides its value to take effect.
LOCKSTEP_NEEDS = {
    "lead_in_m": {"path_start": "lead_in"},
    "sigma_star_rad_s": {"omega_star_noise": True},
    "steering_ratio": {"vehicle_model": "single_track"},
    "vestibular_rescaling": {"alpha": 0.5},
    "k_acts_on": {"k": 600.0},
    "steer_cost_cont_sum": {"driver": "continuous"},
}
#: For every option the lock-step kernel supports, changes away from the defaults (the option, and what it
#: needs to take effect) under which both kernels must give the same numbers.
LOCKSTEP_CASES = {name: {**LOCKSTEP_NEEDS.get(name, {}), name: value} for name, value in LOCKSTEP_VALUES.items()}
#: Options with values the lock-step kernel does not implement: those values route to the scalar kernel
#: (or, for the driver, to the driver's own kernel).
SCALAR_ROUTED = {
    "driver": {"driver": "lqg"},
    "perception": {"perception": "kalman"},
    "kalman": {"kalman": {"scc": True}},
    "cueing": {"cueing": {"washout_break_hz": 0.1, "washout_order": 1}},
}


def _options():
    from vvsteer.model.config import OPTIONS

    return OPTIONS


def test_every_option_is_checked_in_the_lockstep_kernel_or_routed_to_the_scalar_kernel():
    """A new SteeringConfig field must be listed: with a value under which both kernels are compared
    (``LOCKSTEP_CASES``), or with the values that route to the scalar kernel (``SCALAR_ROUTED``)."""
    from dataclasses import fields

    options = _options()
    names = {f.name for f in fields(SteeringConfig)}
    assert set(options) == names
    missing = sorted(n for n in names if n not in LOCKSTEP_CASES and n not in SCALAR_ROUTED)
    assert not missing, f"options neither compared in the lock-step kernel nor routed to the scalar kernel: {missing}"
    for name in names:
        if options[name].lockstep is not True:  # restricted in the metadata: the test must know where to
            assert name in SCALAR_ROUTED, name
    for name, changes in SCALAR_ROUTED.items():
        assert options[name].lockstep is not True, name
        assert not options[name].lockstep_supports(getattr(SteeringConfig(**changes), name)), name
        if changes.get("driver") != "lqg":
            assert not prepare(SteeringConfig(**changes)).lockstep, name
    stale = sorted(set(LOCKSTEP_CASES) - names)
    assert not stale, f"LOCKSTEP_CASES lists options that do not exist: {stale}"


@pytest.mark.parametrize("name", sorted(LOCKSTEP_CASES))
def test_option_in_the_lockstep_kernel_gives_the_scalar_numbers(name):
    changes = LOCKSTEP_CASES[name]
    try:
        c = SteeringConfig(**changes)
    except TypeError:  # an option this config does not have (yet): the guard test above reports it
        pytest.skip(f"SteeringConfig has no {name}")
    assert prepare(c).lockstep, changes
    n = LOCKSTEP_MIN_RUNS + 1
    fast = simulate(c, n, seed=5, K_s=np.linspace(1.5, 2.5, n) * c.K_s / 2.04)
    scalar = simulate(c, n, seed=5, record=True, K_s=np.linspace(1.5, 2.5, n) * c.K_s / 2.04)
    for field in ("J_path", "J_steer", "J_tot", "n_adjustments", "diverged", "n_samples", "ssq_vis", "ssq_ves",
                  "sum_r2", "peak_yaw_rate_rad_s"):
        np.testing.assert_array_equal(getattr(fast, field), getattr(scalar, field), err_msg=f"{name}: {field}")
