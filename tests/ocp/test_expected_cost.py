"""Exact expected cost of the continuous driver: against Monte Carlo, a numpy covariance recursion,
and finite differences."""
import numpy as np
import pytest

from vvsteer.model import DEG, SteeringConfig, simulate
from vvsteer.ocp.expected_cost import PARAMS, ExpectedCost, covariance_reference

EXACT = SteeringConfig(driver="continuous", kinematics="small_angle", omega_star_mode="arc_small_angle")


@pytest.fixture(scope="module")
def ec():
    return ExpectedCost(EXACT)


def _z(x, expected):
    x = np.asarray(x, float)
    return (x.mean() - expected) / (x.std(ddof=1) / np.sqrt(x.size))


@pytest.mark.parametrize("alpha", [1.0, 0.6, 0.2])
def test_expected_cost_matches_monte_carlo_within_3_se(ec, alpha):
    e = ec(alpha=alpha)
    r = simulate(EXACT, 1000, seed=11, alpha=alpha)
    assert not r.diverged.any()
    for name in ("J_path", "J_steer", "J_tot"):
        assert abs(_z(getattr(r, name), e[name])) < 3.0, name
    assert abs(_z(r.sum_r2, e["sum_r2"])) < 3.0


def test_expected_cost_other_parameters_and_rescaling_match_monte_carlo():
    c = EXACT.replace(vestibular_rescaling=True, sigma_ves_rad_s=1.0 * DEG, T_P_s=1.5, K_s=1.8, W_vis=0.7)
    e = ExpectedCost(c)(alpha=0.5)
    r = simulate(c, 1000, seed=5, alpha=0.5)
    for name in ("J_path", "J_steer", "J_tot"):
        assert abs(_z(getattr(r, name), e[name])) < 3.0, name


def test_straight_start_matches_monte_carlo():
    """start_state="straight" (ψ0 = 0 at the inflection) is modelled: the expected cost agrees with Monte Carlo
    and differs from the tangent start."""
    c = EXACT.replace(start_state="straight")
    e = ExpectedCost(c)(alpha=0.6)
    r = simulate(c, 1000, seed=7, alpha=0.6)
    for name in ("J_path", "J_steer", "J_tot"):
        assert abs(_z(getattr(r, name), e[name])) < 3.0, name
    assert e["J_path"] != pytest.approx(ExpectedCost(EXACT)(alpha=0.6)["J_path"], rel=1e-6)


def test_run_length_matches_simulator(ec):
    r = simulate(EXACT, 2, seed=0)
    assert ec.loop.N == int(r.n_samples[0])


def test_casadi_trace_form_equals_full_covariance_recursion(ec):
    values = dict(K_s=1.7, W_vis=0.7, T_P_s=1.6, alpha=0.5, sigma_vis_rad_s=0.6 * DEG, sigma_ves_rad_s=1.1 * DEG)
    got = ec(**values)
    ref = covariance_reference(EXACT, **values)
    for name in ("J_path", "J_steer", "J_tot", "sum_r2"):
        assert got[name] == pytest.approx(ref[name], rel=1e-9), name


def test_gradient_matches_central_finite_differences(ec):
    import casadi as ca

    x = ca.MX.sym("x", len(PARAMS))
    J = ec.function(x)[2]
    grad = ca.Function("g", [x], [ca.gradient(J, x)])
    p = ec.p(K_s=1.8, W_vis=0.65, alpha=0.6)
    g = np.array(grad(p)).ravel()
    for j, name in enumerate(PARAMS):
        h = 1e-6 * max(abs(p[j]), 1e-2)
        up, dn = p.copy(), p.copy()
        up[j] += h
        dn[j] -= h
        fd = (float(ec.function(up)[2]) - float(ec.function(dn)[2])) / (2 * h)
        assert g[j] == pytest.approx(fd, rel=1e-5, abs=1e-9), name
    assert np.all(np.abs(g[[0, 1, 2, 3]]) > 0)  # K, W_vis, T_P and α all move the cost


def test_surrogate_for_default_config_is_close_to_monte_carlo():
    c = SteeringConfig(driver="continuous")  # exact kinematics and arc: the nonlinear-mean surrogate
    ec = ExpectedCost(c)
    assert not ec.exact
    e = ec(alpha=0.6)
    r = simulate(c, 500, seed=3, alpha=0.6)
    assert r.J_tot.mean() == pytest.approx(e["J_tot"], rel=5e-3)
    assert r.J_path.mean() == pytest.approx(e["J_path"], rel=1e-2)


def test_bad_configs_and_parameters_are_rejected(ec):
    with pytest.raises(ValueError, match="continuous"):
        ExpectedCost(SteeringConfig())
    with pytest.raises(ValueError, match="sideslip"):
        ExpectedCost(EXACT.replace(sideslip=True))
    with pytest.raises(ValueError, match="unknown parameter"):
        ec(gain=3.0)


@pytest.mark.parametrize("options", [dict(tau_s=0.1, tau_m=0.05),
                                     dict(noise_mode="density", sigma_vis_rad_s=0.05 * DEG,
                                          sigma_ves_rad_s=0.05 * DEG),
                                     dict(omega_star_noise=True)])
def test_delays_noise_modes_and_target_noise_are_modelled(options):
    c = EXACT.replace(**options)
    e = ExpectedCost(c)(alpha=0.6)
    r = simulate(c, 1000, seed=4, alpha=0.6)
    for name in ("J_path", "J_steer", "J_tot"):
        assert abs(_z(getattr(r, name), e[name])) < 3.0, name


#: E[J_path], E[J_steer], E[J_tot], E[Σr²] computed by the expected-cost code before the closed loop became
#: ``vvsteer.model.linear.ContinuousLoop``; the casadi graph is unchanged, so the numbers are bit-identical.
EXPECTED_COST_REF = {
    'exact': {'J_path': 0.047424149081781775, 'J_steer': 4.314345205304271, 'J_tot': 0.47885866961220885, 'sum_r2': 34.157930637615976},
    'delays_density_deg': {'J_path': 2.6856902583438624, 'J_steer': 874821.0963652978, 'J_tot': 87484.79532678814, 'sum_r2': 494.1652776897826},
    'rescale_star_noise': {'J_path': 0.4115548297347907, 'J_steer': 3.8601764428314245, 'J_tot': 0.7975724740179331, 'sum_r2': 23.404661185890586},
    'surrogate_default': {'J_path': 0.16336716183884878, 'J_steer': 3.3593719281971297, 'J_tot': 0.4993043546585618, 'sum_r2': 25.848021014703956},
}
EXPECTED_COST_CASES = {
    "exact": (EXACT, dict(K_s=1.7, W_vis=0.7, T_P_s=1.6, alpha=0.5, sigma_vis_rad_s=0.6 * DEG,
                          sigma_ves_rad_s=1.1 * DEG)),
    "delays_density_deg": (EXACT.replace(tau_s=0.1, tau_m=0.05, noise_mode="density", steer_cost_units="deg"),
                           dict(alpha=0.6)),
    "rescale_star_noise": (EXACT.replace(vestibular_rescaling=True, omega_star_noise=True, start_state="straight"),
                           dict(alpha=0.4, K_s=1.9)),
    "surrogate_default": (SteeringConfig(driver="continuous"), dict(alpha=0.6)),
}


@pytest.mark.parametrize("name", sorted(EXPECTED_COST_CASES))
def test_expected_cost_bit_identical_to_the_recorded_values(name):
    cfg, values = EXPECTED_COST_CASES[name]
    assert ExpectedCost(cfg)(**values) == EXPECTED_COST_REF[name]


def test_expected_cost_constants_come_from_the_closed_loop_model(ec):
    from vvsteer.model.linear import continuous_loop

    m = continuous_loop(EXACT)
    loop = ec.loop
    np.testing.assert_array_equal(loop.F, m.F)
    np.testing.assert_array_equal(loop.g, m.g)
    assert (loop.L, loop.dt, loop.v, loop.delta_T) == (m.delay_steps, m.dt_s, m.speed_m_s, m.delta_T_s)
    assert (loop.steer_factor, loop.noise_factor, loop.sigma_star) == (m.steer_cost_factor, m.noise_factor, 0.0)
