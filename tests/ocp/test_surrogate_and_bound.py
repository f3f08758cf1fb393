"""Intermittent surrogate and the optimal-steering lower bound."""
import numpy as np
import pytest

from vvsteer.model import SteeringConfig, run_seeds, simulate
from vvsteer.ocp import OptimisationError, optimal_steering, optimise_mechanism, surrogate_optimise
from vvsteer.ocp.expected_cost import expected_cost_for
from vvsteer.ocp.surrogate import design_points, fit_quadratic

SHORT = SteeringConfig(n_cones=4)  # a shorter slalom keeps the searches fast


def test_quadratic_fit_recovers_a_known_quadratic():
    rng = np.random.default_rng(0)
    U = design_points(np.array([0.1, -0.2, 0.3]), 0.4)
    H = np.array([[2.0, 0.3, 0.0], [0.3, 1.0, -0.2], [0.0, -0.2, 3.0]])
    g = np.array([0.5, -1.0, 0.2])
    du = U - U[0]
    J = 1.5 + du @ g + 0.5 * np.einsum("ij,jk,ik->i", du, H, du)
    a, g2, H2 = fit_quadratic(du, J + 1e-12 * rng.standard_normal(J.size))
    assert a == pytest.approx(1.5) and np.allclose(g2, g) and np.allclose(H2, H)


def test_surrogate_improves_on_the_start_and_counts_its_runs():
    res = surrogate_optimise(SHORT, ("K_s", "W_vis"), alpha=0.4, n_runs_per_point=10, max_iter=4, seed=3)
    assert set(res.optimum) == {"K_s", "W_vis"}
    assert 1.0 <= res.optimum["K_s"] <= 3.0 and 0.0 <= res.optimum["W_vis"] <= 1.0
    assert res.n_simulated_runs == res.details["history"][-1]["n_runs_so_far"] > 0
    fresh = run_seeds(987, 100)
    start = res.details["start"]
    J_opt = simulate(SHORT.replace(alpha=0.4), seeds=fresh, **res.optimum).J_tot
    J_start = simulate(SHORT.replace(alpha=0.4), seeds=fresh, **start).J_tot
    assert J_opt.mean() < J_start.mean()


def test_surrogate_rejects_bad_input():
    with pytest.raises(ValueError, match="intermittent"):
        surrogate_optimise(SteeringConfig(driver="continuous"), ("K_s",))
    with pytest.raises(ValueError, match="params"):
        surrogate_optimise(SHORT, ("T_P_s",))
    with pytest.raises(ValueError, match="n_runs_per_point"):
        surrogate_optimise(SHORT, ("k",), n_runs_per_point=1)


def test_failing_ipopt_step_raises(monkeypatch):
    import vvsteer.ocp.surrogate as S

    real = S.solve_ipopt

    def failing(*args, **kw):
        kw["ipopt_options"] = {"max_iter": 0}
        return real(*args, **kw)

    monkeypatch.setattr(S, "solve_ipopt", failing)
    with pytest.raises(OptimisationError):
        surrogate_optimise(SHORT, ("K_s",), n_runs_per_point=4, max_iter=1)


def test_optimise_mechanism_intermittent_D_returns_k():
    params = optimise_mechanism(SHORT, "D", 0.6, n_runs_per_point=6, max_iter=2)
    assert set(params) == {"k"} and 50 <= params["k"] <= 2000


def test_lower_bound_is_below_the_continuous_driver_optimum():
    c = SteeringConfig(driver="continuous", kinematics="small_angle", omega_star_mode="arc_small_angle")
    bound = optimal_steering(c)
    assert bound.status == "Solve_Succeeded"
    ec = expected_cost_for(c)
    best = min(ec(alpha=a, K_s=K, W_vis=W)["J_tot"] for a in (1.0, 0.6) for K in (1.4, 1.63, 2.0)
               for W in (0.5, 0.8))
    assert bound.J_tot < best
    # the replayed trajectory reproduces the cost terms and the horizon is the simulator's run length
    assert bound.J_tot == pytest.approx(bound.J_path + 0.1 * bound.J_steer)
    assert bound.n_samples == ec.loop.N


def test_exact_kinematics_bound_solves_and_is_close_to_small_angle():
    a = optimal_steering(SteeringConfig(n_cones=4))
    b = optimal_steering(SteeringConfig(n_cones=4, kinematics="small_angle"))
    assert a.status == b.status == "Solve_Succeeded"
    assert a.J_tot == pytest.approx(b.J_tot, rel=0.05)
    with pytest.raises(ValueError, match="samples_per_interval"):
        optimal_steering(SteeringConfig(), samples_per_interval=0)


@pytest.mark.slow
def test_surrogate_optimum_is_within_2_percent_of_a_3d_grid_on_fresh_runs():
    from vvsteer.ocp import grid_search

    c = SteeringConfig()
    res = surrogate_optimise(c, ("k", "K_s", "W_vis"), alpha=1.0, seed=21)
    grid = grid_search(c, {"k": np.arange(300, 1001, 100), "K_s": np.round(np.arange(1.0, 2.01, 0.1), 2),
                           "W_vis": np.round(np.arange(0.3, 0.71, 0.1), 2)}, alpha=1.0, n_runs=10, progress=False)
    fresh = run_seeds(555, 200)
    J_s = simulate(c, seeds=fresh, **res.optimum).J_tot.mean()
    J_g = simulate(c, seeds=fresh, **grid.optimum).J_tot.mean()
    assert J_s <= 1.02 * J_g
    assert res.n_simulated_runs * 1.5 < grid.n_simulated_runs
