"""ipopt optimisers of the continuous driver: against fine 1-D grids of the exact cost, failure
handling, the reweighting fixed point, optimise_mechanism and the CLI."""
import json

import numpy as np
import pytest

from vvsteer.model import SteeringConfig, simulate
from vvsteer.model.perception import optimal_weights
from vvsteer.ocp import (OptimisationError, grid_search, optimise_continuous,
                         optimise_mechanism)
from vvsteer.ocp.expected_cost import expected_cost_for
from vvsteer.ocp.optimise import GRID_K, expected_reweighted_W_vis

EXACT = SteeringConfig(driver="continuous", kinematics="small_angle", omega_star_mode="arc_small_angle")


@pytest.fixture(scope="module")
def ec():
    return expected_cost_for(EXACT)


@pytest.mark.parametrize("alpha", [1.0, 0.4])
def test_K_optimum_beats_a_fine_grid_of_the_exact_cost(ec, alpha):
    res = optimise_continuous(EXACT, ("K_s",), alpha=alpha, expected_cost=ec)
    Ks = np.arange(1.0, 3.0 + 1e-9, 0.005)
    J = np.array([ec(alpha=alpha, K_s=K)["J_tot"] for K in Ks])
    assert res.J_tot <= J.min() + 1e-12
    assert abs(res.optimum["K_s"] - Ks[np.argmin(J)]) <= 0.005
    assert res.n_cost_evaluations < 40 and res.n_simulated_runs == 0


def test_W_vis_optimum_beats_a_fine_grid_and_rises_as_alpha_falls(ec):
    Ws = np.arange(0.0, 1.0 + 1e-9, 0.0025)
    opts = []
    for alpha in (1.0, 0.4):
        res = optimise_continuous(EXACT, ("W_vis",), alpha=alpha, expected_cost=ec)
        J = np.array([ec(alpha=alpha, W_vis=w)["J_tot"] for w in Ws])
        assert res.J_tot <= J.min() + 1e-12
        assert abs(res.optimum["W_vis"] - Ws[np.argmin(J)]) <= 0.0025
        opts.append(res.optimum["W_vis"])
    assert opts[0] == pytest.approx(0.5, abs=1e-4)  # equal noise, unbiased vestibular cue
    assert opts[1] > 0.7


def test_joint_optimum_is_no_worse_than_either_single_mechanism(ec):
    joint = optimise_continuous(EXACT, ("K_s", "W_vis"), alpha=0.4, expected_cost=ec)
    for params in (("K_s",), ("W_vis",)):
        single = optimise_continuous(EXACT, params, alpha=0.4, expected_cost=ec)
        assert joint.J_tot <= single.J_tot + 1e-12


def test_ipopt_optimum_beats_the_simulated_grid(ec):
    res = optimise_continuous(EXACT, ("K_s",), alpha=0.6, expected_cost=ec)
    grid = grid_search(EXACT, {"K_s": GRID_K}, alpha=0.6, n_runs=10, seed=0, progress=False)
    assert res.J_tot <= ec(alpha=0.6, **grid.optimum)["J_tot"]
    assert grid.n_simulated_runs == 10 * len(GRID_K)
    assert grid.n_simulated_runs / res.n_cost_evaluations >= 20


def test_ipopt_failure_raises_not_a_silent_optimum(ec):
    with pytest.raises(OptimisationError, match="did not converge"):
        optimise_continuous(EXACT, ("K_s", "W_vis"), alpha=0.4, expected_cost=ec,
                            ipopt_options={"max_iter": 1})


def test_bad_inputs_raise_value_error(ec):
    with pytest.raises(ValueError, match="cannot be optimised"):
        optimise_continuous(EXACT, ("k",), expected_cost=ec)
    with pytest.raises(ValueError, match="continuous"):
        optimise_continuous(SteeringConfig(), ("K_s",))
    with pytest.raises(ValueError, match="x0"):
        optimise_continuous(EXACT, ("K_s",), x0=[1.0, 2.0], expected_cost=ec)
    with pytest.raises(ValueError, match="reweighting"):
        optimise_continuous(EXACT, ("W_vis",), reweighting=True, expected_cost=ec)


def test_reweighting_fixed_point_matches_simulated_reliabilities(ec):
    res = optimise_continuous(EXACT, ("K_s",), alpha=0.4, reweighting=True, expected_cost=ec)
    W = res.optimum["W_vis"]
    p = ec.p(alpha=0.4, **res.optimum)
    assert float(expected_reweighted_W_vis(ec, p, ec(alpha=0.4, **res.optimum)["sum_r2"])) == pytest.approx(W, abs=1e-7)
    r = simulate(EXACT, 100, seed=8, alpha=0.4, **res.optimum)
    W_sim = optimal_weights(*r.reliabilities())[0]
    assert np.mean(W_sim) == pytest.approx(W, abs=0.01)


def test_optimise_mechanism_continuous():
    c = EXACT
    assert set(optimise_mechanism(c, "C", 0.4)) == {"K_s"}
    assert set(optimise_mechanism(c, "F", 0.4)) == {"W_vis"}
    params, res = optimise_mechanism(c, "E", 0.4, return_result=True)
    assert set(params) == {"K_s", "W_vis"} and res.n_simulated_runs == 0
    with pytest.raises(ValueError, match="not applicable"):
        optimise_mechanism(c, "D", 0.4)
    with pytest.raises(ValueError, match="mechanism"):
        optimise_mechanism(c, "Z", 0.4)


def test_cli_writes_the_documented_keys(tmp_path, capsys):
    from vvsteer.cli import main

    out = tmp_path / "opt.json"
    rc = main(["optimise", "--model", "continuous", "--params", "K", "--alpha", "0.5", "--small-angle",
               "--eval-runs", "20", "--out", str(out), "--json"])
    assert rc == 0
    data = json.loads(out.read_text())
    for key in ("optimum", "J_tot", "n_cost_evaluations", "n_simulated_runs", "wall_s", "grid_J_tot",
                "grid_n_simulated_runs"):
        assert key in data, key
    assert set(data["optimum"]) == {"K_s"} and data["grid_n_simulated_runs"] == 510
    assert json.loads(capsys.readouterr().out)["optimum"] == data["optimum"]
    assert main(["optimise", "--model", "continuous", "--params", "k", "--alpha", "1"]) == 2
    assert main(["optimise", "--model", "intermittent", "--params", "K,K", "--alpha", "1"]) == 2
