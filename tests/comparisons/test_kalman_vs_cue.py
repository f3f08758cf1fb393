"""The Kalman-vs-cue-integration study: outputs, seeds, the headline relations at small size."""
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from vvsteer.comparisons import kalman_vs_cue as kvc

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def small():
    return kvc.run_study(quick=True, n_runs=3, alphas=(0.4, 1.0), progress=False, lqg=False)


def test_rows_and_relations(small):
    assert len(small.rows) == 2 * len(kvc.PERCEPTIONS)
    for r in small.rows:
        assert [c["alpha"] for c in r["cells"]] == [0.4, 1.0]
        assert r["K_s"] in kvc.K_GRID_QUICK
        for c in r["cells"]:
            assert len(c["J_path_runs"]) == 3 and np.isfinite(c["J_path"])
    for drv in ("intermittent", "continuous"):
        # perceived gain at the slalom frequency: static (1+α)/2, KF between that and 1, α̂=α unbiased
        g = {p: small.row(drv, p)["cells"][0]["perceived_gain_abs"] for p in kvc.PERCEPTIONS}
        assert g["static"] == pytest.approx(0.7)
        for p in ("kf_su0.3", "kf_su1", "kf_su3"):
            assert 0.7 < g[p] < 1.0
        assert g["kf_su0.3"] > g["kf_su1"] > g["kf_su3"]
        assert g["kf_ahat"] == pytest.approx(1.0, abs=1e-9)
        # closed-loop regression gain of ω̂ on r follows the same order
        cl = {p: small.row(drv, p)["cells"][0]["closed_loop_gain"] for p in ("static", "kf_su1", "kf_ahat")}
        assert cl["static"] < cl["kf_su1"] < 1.02 and abs(cl["kf_ahat"] - 1) < 0.02
        # the KF estimate is much less noisy than the static one
        sd = {p: small.row(drv, p)["cells"][1]["estimate_noise_sd_deg_s"] for p in ("static", "kf_su1")}
        assert sd["static"] == pytest.approx(0.5 / np.sqrt(2)) and sd["kf_su1"] < 0.2 * sd["static"]


def test_common_random_numbers_and_alpha_hat(small):
    # α̂ = α makes the estimate unbiased: J_path nearly independent of α (same seeds in every cell)
    for drv in ("intermittent", "continuous"):
        c = small.row(drv, "kf_ahat")["cells"]
        assert c[0]["J_path"] == pytest.approx(c[1]["J_path"], rel=0.1)
    # the KF with and without R adaptation are different rows with the same K at α = 1
    assert small.row("continuous", "kf_Radapt")["K_s"] == small.row("continuous", "kf_su1")["K_s"]


def test_save_outputs_with_config_and_seeds(small, tmp_path):
    paths = small.save(tmp_path)
    for name in ("kalman_vs_cue.png", "results.json", "table.md"):
        assert (tmp_path / name).stat().st_size > 0
    data = json.loads((tmp_path / "results.json").read_text())
    assert data["seed"] == 2018 and len(data["seeds"]) == 3
    row = data["rows"][0]
    assert "config" in row and row["config"]["driver"] in ("intermittent", "continuous")
    assert "sub_unity" in row and "alpha_best" in row["sub_unity"]
    table = (tmp_path / "table.md").read_text()
    assert table.count("\n") == 2 + len(small.rows)
    assert "static cue integration" in table and "KF σ_u=1°" in table
    assert set(paths) == {"figure", "results", "table"}


def test_sub_unity_test_detects_an_optimum():
    rng = np.random.default_rng(0)
    row = {"cells": [{"alpha": a, "J_path": float(np.mean(v)), "J_path_runs": list(v)} for a, v in
                     ((0.0, 0.5 + rng.normal(0, 0.01, 5)), (0.6, 0.1 + rng.normal(0, 0.01, 5)),
                      (1.0, 0.3 + rng.normal(0, 0.01, 5)))]}
    base = rng.normal(0, 0.01, 5)
    t = kvc.sub_unity_test(row)
    assert t["alpha_best"] == 0.6 and t["sub_unity_optimum"] and t["interior"]
    row["cells"][1]["J_path_runs"] = list(0.35 + base)
    row["cells"][1]["J_path"] = 0.35
    t = kvc.sub_unity_test(row)
    assert t["alpha_best"] == 1.0 and not t["sub_unity_optimum"]


def test_bad_arguments():
    with pytest.raises(ValueError, match="jobs"):
        kvc.run_study(jobs=0)
    with pytest.raises(ValueError, match="n_runs"):
        kvc.run_study(n_runs=1)
    with pytest.raises(ValueError, match="alphas"):
        kvc.run_study(alphas=(-0.1,))
    with pytest.raises(ValueError, match="K_s"):
        kvc.run_study(K_s=0.0)


def test_script_help():
    """The script (on this checkout) is ``vvsteer kalman-vs-cue``; tests/cli/test_front_ends.py compares all options."""
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(filter(None, [str(ROOT), os.environ.get("PYTHONPATH")])))
    out = subprocess.run([sys.executable, str(ROOT / "comparisons" / "kalman_vs_cue.py"), "--help"],
                         capture_output=True, text=True, timeout=120, env=env)
    assert out.returncode == 0 and "--quick" in out.stdout and "--jobs" in out.stdout
    assert "vvsteer kalman-vs-cue" in out.stdout


@pytest.mark.slow
def test_lqg_rows_and_jobs_independence(tmp_path):
    a = kvc.run_study(quick=True, n_runs=2, alphas=(0.6, 1.0), progress=False, jobs=1)
    b = kvc.run_study(quick=True, n_runs=2, alphas=(0.6, 1.0), progress=False, jobs=2)
    for ra, rb in zip(a.rows, b.rows):
        assert ra["label"] == rb["label"]
        # equal up to BLAS summation order (joblib workers run with other thread limits)
        np.testing.assert_allclose([c["J_path_runs"] for c in ra["cells"]], [c["J_path_runs"] for c in rb["cells"]],
                                   rtol=1e-9)
    lqg = a.row("lqg", "kf_ahat")["cells"]
    assert lqg[0]["J_path"] == pytest.approx(lqg[1]["J_path"], rel=0.05)
