"""Adaptation mechanisms A–F (spec §9, §10) and the joblib/dask sweeps."""
import numpy as np
import pytest

from vvsteer.model import DEG, SteeringConfig, prepare, simulate
from vvsteer.model.adaptation import (MECHANISMS, initial_W_vis, reweighted_W_vis, reweighting_chains,
                                      run_mechanism)
from vvsteer.model.perception import optimal_weights
from vvsteer.model.sweep import grid_sweep, run_tasks, task_seeds

CFG = SteeringConfig()


def test_reweighting_is_eq4_then_eq3():
    res = simulate(CFG, 3, seed=5, alpha=0.4)
    N = res.n_samples
    r_vis = (N - 1) / res.ssq_vis
    r_ves = (N - 1) / res.ssq_ves
    np.testing.assert_allclose(reweighted_W_vis(res, 0.5), r_vis / (r_vis + r_ves))
    np.testing.assert_allclose(reweighted_W_vis(res, 0.5), optimal_weights(*res.reliabilities())[0])


def test_initial_weights_from_noise():
    assert initial_W_vis(CFG) == pytest.approx(0.5)
    assert initial_W_vis(CFG.replace(sigma_ves_rad_s=1.0 * DEG)) == pytest.approx(0.8)
    assert initial_W_vis(CFG.replace(sigma_ves_rad_s=1.5 * DEG)) == pytest.approx(0.9)


@pytest.mark.parametrize("alpha", [0.4, 1.0])
def test_A_weights_match_expected_reliabilities(alpha):
    """r_vis⁻¹ ≈ σ², r_ves⁻¹ ≈ σ² + (1−α)² mean(ω²) (spec §9)."""
    r = run_mechanism(CFG, "A", alpha, 5, seed=2)
    s2 = CFG.sigma_vis_rad_s ** 2
    mean_r2 = r.runs.sum_r2 / r.runs.n_samples
    expect = (s2 + (1 - alpha) ** 2 * mean_r2) / (2 * s2 + (1 - alpha) ** 2 * mean_r2)
    # the weight of run j comes from run j-1; compare run-averaged values
    assert np.mean(r.W_vis_runs) == pytest.approx(np.mean(expect), abs=0.02)
    assert r.W_vis_history.shape == (2 + 5 + 1,)
    assert r.W_vis_history[0] == 0.5


def test_B_rescaling_weights_and_alpha0():
    r = run_mechanism(CFG, "B", 0.4, 5, seed=2)
    assert r.W_vis == pytest.approx(1 / (1 + 0.4 ** 2), abs=0.03)  # r_ves⁻¹ ≈ σ²/α²
    r0 = run_mechanism(CFG, "B", 0.0, 3, seed=2)
    assert np.all(r0.W_vis_runs == 1.0)  # B_alpha0 = "vis_only"
    skipped = run_mechanism(CFG.replace(B_alpha0="skip"), "B", 0.0, 3, seed=2)
    assert skipped.runs is None and "alpha=0" in skipped.skipped


def test_single_point_grids_reduce_to_simpler_mechanisms():
    """C/D/F with the grid {start value} equal 'none'; E with the single point (k0, K0) equals A."""
    none = run_mechanism(CFG, "none", 0.6, 4, seed=9)
    for m, grid in (("C", {"K_s": [CFG.K_s]}), ("D", {"k": [CFG.k]}), ("F", {"W_vis": [0.5]})):
        r = run_mechanism(CFG, m, 0.6, 4, seed=9, grids=grid)
        np.testing.assert_array_equal(r.runs.J_tot, none.runs.J_tot)
    a = run_mechanism(CFG, "A", 0.6, 4, seed=9)
    e = run_mechanism(CFG, "E", 0.6, 4, seed=9, grids={"k": [CFG.k], "K_s": [CFG.K_s]})
    np.testing.assert_array_equal(e.runs.J_tot, a.runs.J_tot)
    np.testing.assert_array_equal(e.W_vis_runs, a.W_vis_runs)


@pytest.mark.parametrize("mech,name", [("C", "K_s"), ("D", "k"), ("F", "W_vis")])
def test_grid_mechanisms_pick_the_minimum(mech, name):
    grid = {"K_s": [1.2, 1.6, 2.0, 2.4], "k": [100, 300, 900], "W_vis": [0.2, 0.5, 0.8, 1.0]}[name]
    r = run_mechanism(CFG, mech, 0.4, 4, seed=3, grids={name: grid}, n_select_runs=6)
    J = np.array(r.grid["J_tot_mean"])
    assert np.array(r.grid["J_tot_runs"]).shape == (len(grid), 6)
    np.testing.assert_allclose(np.array(r.grid["J_tot_runs"]).mean(axis=1), J)
    chosen = {"K_s": r.K_s, "k": r.k, "W_vis": r.W_vis}[name]
    assert chosen == grid[int(np.argmin(J))]
    # the reported runs are fresh runs at the optimum on the report seeds (those of 'none'), not the grid's
    again = run_mechanism(CFG, "none", 0.4, 4, seed=3, **{"k0": r.k, "K0": r.K_s, "W0": r.W_vis_runs[0]})
    np.testing.assert_array_equal(again.runs.J_tot, r.runs.J_tot)
    assert r.runs.J_tot.mean() != pytest.approx(J.min())


def test_selection_and_report_seeds_are_disjoint():
    """Held-out evaluation: a search selects on seeds that no reported run uses."""
    r = run_mechanism(CFG, "C", 0.4, 4, seed=3, grids={"K_s": [1.6, 2.0]})
    sel = tuple(r.grid["select_seed"]["spawn_key"])
    reported = {tuple(s["spawn_key"]) for s in r.runs.seeds}
    assert all(k[:len(sel)] != sel for k in reported)
    e = run_mechanism(CFG, "E", 0.4, 3, seed=3, grids={"k": [200, 400], "K_s": [1.6, 2.4]})
    a = run_mechanism(CFG, "A", 0.4, 3, seed=3)
    assert [s["spawn_key"] for s in e.runs.seeds] == [s["spawn_key"] for s in a.runs.seeds]
    assert sel[-1] == 3 and all(k[-2] == 1 for k in reported)


def test_reweight_during_report_off_freezes_the_weights():
    on = run_mechanism(CFG, "A", 0.4, 4, seed=5)
    off = run_mechanism(CFG.replace(reweight_during_report=False), "A", 0.4, 4, seed=5)
    assert off.W_vis_runs[0] == on.W_vis_runs[0]  # same convergence runs
    assert np.all(off.W_vis_runs == off.W_vis_runs[0]) and np.ptp(on.W_vis_runs) > 0


def test_E_nested_and_sequential():
    grids = {"k": [200, 400], "K_s": [1.6, 2.4]}
    nested = run_mechanism(CFG, "E", 0.4, 3, seed=4, grids=grids)
    seq = run_mechanism(CFG.replace(E_search="sequential"), "E", 0.4, 3, seed=4, grids=grids)
    J = np.array(nested.grid["J_tot_mean"])
    assert J.shape == (2, 2)
    best = np.unravel_index(int(np.argmin(J)), J.shape)
    assert (nested.k, nested.K_s) == (grids["k"][best[0]], grids["K_s"][best[1]])
    # reported: a fresh (A) chain at the optimum on the report seeds
    a = run_mechanism(CFG, "A", 0.4, 3, seed=4, k0=nested.k, K0=nested.K_s)
    np.testing.assert_array_equal(a.runs.J_tot, nested.runs.J_tot)
    assert nested.W_vis > 0.9 and seq.W_vis > 0.9  # reweighting active
    assert seq.grid["E_search"] == "sequential"
    rec = run_mechanism(CFG, "E", 0.4, 3, seed=4, grids=grids, record=1)  # re-run with time series
    np.testing.assert_array_equal(rec.runs.J_tot, nested.runs.J_tot)
    assert len(rec.runs.timeseries) == 1


def test_chains_in_lock_step_equal_single_chains():
    prep = prepare(CFG)
    both = reweighting_chains(prep, 0.5, 2, 3, seed=11, alpha=0.4, K_s=np.array([1.5, 2.5]))
    for p, K in enumerate((1.5, 2.5)):
        one = reweighting_chains(prep, 0.5, 2, 3, seed=11, alpha=0.4, K_s=K)
        np.testing.assert_array_equal(both.chain(p).J_tot, one.chain(0).J_tot)
        np.testing.assert_array_equal(both.history[p], one.history[0])


def test_continuous_driver_mechanisms():
    cont = CFG.replace(driver="continuous")
    with pytest.raises(ValueError, match="not applicable"):
        run_mechanism(cont, "D", 0.4, 2)
    e = run_mechanism(cont, "E", 0.4, 2, seed=1, grids={"K_s": [1.5, 2.0]})
    assert e.grid["names"] == ["K_s"]


@pytest.mark.parametrize("kw,match", [
    (dict(mechanism="G"), "mechanism"), (dict(n_runs=0), "n_runs"), (dict(alpha=-0.1), "alpha"),
    (dict(grids={"T_P": [1]}), "unknown grid"), (dict(grids={"k": []}), "empty"),
])
def test_bad_input(kw, match):
    args = dict(config=CFG, mechanism="A", alpha=0.4, n_runs=2) | kw
    with pytest.raises(ValueError, match=match):
        run_mechanism(**args)
    with pytest.raises(ValueError, match="literal"):
        run_mechanism(CFG.replace(mechanism_labels="literal"), "A", 0.4, 2)


def test_every_mechanism_runs_and_summarises():
    small = {"k": [300], "K_s": [2.04], "W_vis": [0.5]}
    for m in MECHANISMS:
        s = run_mechanism(CFG, m, 0.8, 2, seed=0, grids=small).summary()
        assert s["mechanism"] == m and np.isfinite(s["J_tot"]) and len(s["J_tot_runs"]) == 2


def test_golden_numbers():
    """Fixed-seed results of the default model; a change means the model's numbers changed."""
    a = run_mechanism(CFG, "A", 0.4, 3, seed=2018)
    np.testing.assert_allclose(a.runs.J_tot, GOLDEN_A, rtol=1e-6)
    np.testing.assert_allclose(a.W_vis_runs, GOLDEN_A_W, rtol=1e-6)


# run_mechanism(SteeringConfig(), "A", 0.4, 3, seed=2018), recorded 2026-12-14 (engine of commit 1f44cc1)
GOLDEN_A = [0.4223213256374682, 0.4056358551496526, 0.4235862633386329]
GOLDEN_A_W = [0.9683382777197533, 0.9688519027336697, 0.9689240183241947]


# ------------------------------------------------------------------------------------- sweeps
def _noise_task(x, seed):
    return float(np.random.default_rng(seed).normal() + x)


def test_run_tasks_order_and_seeds():
    seeds = task_seeds(1, 5)
    tasks = [dict(x=i, seed=s) for i, s in enumerate(seeds)]
    a = run_tasks(_noise_task, tasks, n_jobs=1, progress=False)
    b = run_tasks(_noise_task, tasks, n_jobs=2, progress=False, backend="threading")
    assert a == b
    with pytest.raises(ValueError, match="n_jobs"):
        run_tasks(_noise_task, tasks, n_jobs=0)


GRID = {"k": [200.0, 400.0], "K_s": [1.6, 2.2], "cone_spacing_m": [52.5, 62.5]}


def test_grid_sweep_jobs_1_and_2_identical():
    a = grid_sweep(CFG, GRID, 3, seed=3, n_jobs=1, progress=False)
    b = grid_sweep(CFG, GRID, 3, seed=3, n_jobs=2, progress=False)
    for m in a.metrics:
        np.testing.assert_array_equal(a.metrics[m], b.metrics[m])
    assert a.metrics["J_tot"].shape == (2, 2, 2, 3)
    # a point of the sweep equals a direct simulation with the same seeds (common random numbers)
    direct = simulate(CFG.replace(cone_spacing_m=52.5), 3, seed=3, k=400.0, K_s=1.6)
    np.testing.assert_array_equal(a.metrics["J_tot"][1, 0, 0], direct.J_tot)
    best = a.argmin()
    assert set(best) == set(GRID)
    d = a.to_dict()
    assert d["argmin_J_tot"] == best and len(d["mean"]["J_tot"]) == 2


def test_grid_sweep_without_crn_and_errors():
    a = grid_sweep(CFG, {"K_s": [1.6, 1.6]}, 2, seed=1, common_random_numbers=False, progress=False)
    assert not np.array_equal(a.metrics["J_tot"][0], a.metrics["J_tot"][1])
    with pytest.raises(ValueError, match="neither"):
        grid_sweep(CFG, {"nope": [1]}, 2)
    with pytest.raises(ValueError, match="empty"):
        grid_sweep(CFG, {"k": []}, 2)


def test_grid_sweep_on_dask_cluster():
    joblib = pytest.importorskip("joblib")
    distributed = pytest.importorskip("dask.distributed")
    ref = grid_sweep(CFG, GRID, 3, seed=3, n_jobs=1, progress=False)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=False,
                                  dashboard_address=None) as cluster, distributed.Client(cluster) as client:
        with joblib.parallel_backend("dask"):
            out = grid_sweep(CFG, GRID, 3, seed=3, n_jobs=None, progress=False)
        assert client.scheduler_info()["workers"]
    for m in ref.metrics:
        np.testing.assert_array_equal(ref.metrics[m], out.metrics[m])
