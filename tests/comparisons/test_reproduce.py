"""The reproduction protocol, its claim rules, outputs and CLI (docs/reproduction.md)."""
import json
import math

import numpy as np
import pytest

from vvsteer.io import json_ready
from vvsteer.comparisons.reproduce import (FIGURES, ReproduceSettings, default_config, path_phase, reproduce,
                                           shift_grid, yaw_estimation_stats)
from vvsteer.comparisons.reproduce.claims import evaluate_claims
from vvsteer.comparisons.reproduce.rows import row
from vvsteer.model.adaptation import MECHANISMS

TINY = ReproduceSettings(name="tiny", n_runs=3, n_grid_runs=3, grid_k=(200.0, 300.0, 600.0),
                         grid_K=(1.2, 1.6, 2.04, 2.4), grid_W=(0.0, 0.5, 0.8, 1.0),
                         sigma_both_deg_s=(0.25, 0.5, 1.0))
IDS = [f"C{i}" for i in range(1, 17)]


@pytest.fixture(scope="module")
def tiny():
    return reproduce(default_config(), TINY, n_jobs=1, progress=False)


def test_tiny_protocol_structure(tiny):
    res = tiny.results
    assert [c["id"] for c in tiny.claims] == IDS
    for c in tiny.claims:
        assert isinstance(c["holds"], bool) and c["statement"] and c["rule"] and c["measured"] is not None
        assert "error" not in c["measured"], c
        assert c["verdict"] in ("holds", "fails", "undecided") and c["holds"] == (c["verdict"] == "holds")
        assert c["n_runs"] == TINY.n_runs and "margin" in c and c["subtests"]
        for t in c["subtests"]:
            assert set(t) >= {"effect", "ci_low", "ci_high", "verdict"} and t["ci_low"] <= t["ci_high"]
    main = res["studies"]["main"]["-"]
    assert set(main) == set(MECHANISMS)
    assert all(len(rows) == 6 for rows in main.values())
    assert set(res["studies"]["continuous"]["-"]) == {"none", "A", "B", "C", "E"}
    assert set(res["studies"]["cone_spacing"]) == {"42.5", "52.5", "62.5"}
    assert set(res["studies"]["sigma_ves"]) == {"0.5", "1", "1.5"}
    assert res["initial"]["k"] in TINY.grid_k and res["initial"]["K_s"] in TINY.grid_K
    # σ_ves study starts from the r = σ⁻² weights
    w = {k: v["none"][0]["W_vis"] for k, v in res["studies"]["sigma_ves"].items()}
    assert w["0.5"] == pytest.approx(0.5) and w["1"] == pytest.approx(0.8) and w["1.5"] == pytest.approx(0.9)
    # claims recomputed from the stored results give the same verdicts (rules depend on numbers only)
    again = evaluate_claims(json.loads(json.dumps(json_ready(res))))
    assert [c["verdict"] for c in again] == [c["verdict"] for c in tiny.claims]


def test_save_writes_every_output(tiny, tmp_path):
    paths = tiny.save(tmp_path)
    for name in FIGURES:
        assert (tmp_path / f"{name}.png").stat().st_size > 1000
    claims = json.loads((tmp_path / "claims.json").read_text())
    assert [c["id"] for c in claims] == IDS
    assert all(set(c) >= {"id", "statement", "measured", "holds", "verdict", "subtests", "n_runs", "margin"}
               for c in claims)
    results = json.loads((tmp_path / "results.json").read_text())
    assert results["config"]["noise_mode"] and results["seed"]["entropy"] == TINY.seed
    assert "figure_timeseries" in results and "none@0.4" in results["figure_timeseries"]
    report = (tmp_path / "report.md").read_text()
    assert "Claims holding" in report and "| C16 |" in report and "Sub-tests" in report
    assert set(paths) >= {"results", "claims", "report"}


def test_figure_table(tiny):
    """Every figure comes from its own builder in the table; an unknown name is a clear error."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    assert len(set(FIGURES.values())) == len(FIGURES) == 10
    for name in ("fig05_adaptation_costs", "fig08_cone_spacing"):
        fig = tiny.plot(name)
        assert fig.axes and fig._suptitle.get_text().startswith("Fig. " + name[3:5].lstrip("0") + ":")
        plt.close(fig)
    with pytest.raises(ValueError, match="fig11"):
        tiny.plot("fig11")


def test_jobs_1_and_2_identical(tiny):
    two = reproduce(default_config(), TINY, n_jobs=2, progress=False)
    a, b = tiny.results, two.results
    assert a["initial"] == b["initial"]
    assert a["studies"] == b["studies"]
    assert [c["holds"] for c in tiny.claims] == [c["holds"] for c in two.claims]


def test_golden_numbers(tiny):
    """Fixed-seed numbers of the tiny protocol with the reproduction default; change = model changed."""
    res = tiny.results
    got = (res["initial"]["k"], res["initial"]["K_s"], row(res, "main", "none", 1.0)["J_tot"],
           row(res, "main", "A", 0.4)["W_vis"])
    assert got[:2] == GOLDEN[:2]
    np.testing.assert_allclose(got[2:], GOLDEN[2:], rtol=1e-6)


# recorded 2026-12-17 with DEFAULT_OPTIONS = {"H_scaling": "scaled_K_Gss_persist", "start_state": "straight"}:
# (k0, K0, J_tot(none, 1), W_vis(A, 0.4))
GOLDEN = (200.0, 2.04, 0.5399346496835452, 0.9693238731775509)


# ------------------------------------------------------------------------------------- rule helpers
def test_path_phase_recovers_known_lead():
    D, v = 62.5, 70 / 3.6
    x = np.linspace(0, 10 * D, 3000)
    phi = 0.3
    ts = {"x_m": x, "y_m": 2.0 * np.sin(np.pi * x / D + phi)}
    p = path_phase(ts, D, v)
    assert p["phase_rad"] == pytest.approx(phi, abs=1e-9)
    assert p["lead_s"] == pytest.approx(phi * D / (np.pi * v))
    assert p["amplitude_m"] == pytest.approx(2.0)


def test_yaw_estimation_gain():
    t = np.arange(0, 12, 0.01)
    r = 0.1 * np.sin(t)
    rng = np.random.default_rng(0)
    ts = {"t_s": t, "yaw_rate_rad_s": r, "omega_hat_rad_s": 0.7 * r, "omega_vis_rad_s": r,
          "omega_ves_rad_s": 0.4 * r + rng.normal(0, 0.01, t.size)}
    s = yaw_estimation_stats(ts)
    assert s["gain"] == pytest.approx(0.7)
    assert s["ves_noise_deg_s"] == pytest.approx(math.degrees(0.01), rel=0.1)


def test_held_out_seeds_in_the_protocol(tiny):
    """Every search selected on seeds that no reported run of the study uses."""
    res = tiny.results
    reported = {tuple(k) for rows in res["studies"]["main"]["-"].values() for r in rows for k in
                (s["spawn_key"] for s in r["seeds"])}
    for m in ("C", "D", "F"):
        for r in res["studies"]["main"]["-"][m]:
            sel = tuple(r["grid"]["select_seed"]["spawn_key"])
            assert not any(k[:len(sel)] == sel for k in reported)
    assert tuple(res["initial"]["grid"]["seed"]["spawn_key"]) not in {k[:1] for k in reported}
    assert "held_out" in res["seed"]


def test_shift_grid():
    assert shift_grid((1.0, 1.04, 1.08)) == (1.02, 1.06, 1.1)
    assert shift_grid((5.0, 10.0, 20.0, 50.0)) == (7.5, 15.0, 35.0, 65.0)


def test_settings_validation():
    with pytest.raises(ValueError, match="n_runs"):
        ReproduceSettings(n_runs=1)
    with pytest.raises(ValueError, match="optimiser"):
        ReproduceSettings(optimiser="newton")
    with pytest.raises(ValueError, match="alphas"):
        ReproduceSettings(alphas=(0.0, 0.5))
    with pytest.raises(ValueError, match="intermittent"):
        reproduce(default_config().replace(driver="continuous"), TINY)


def test_cli_registered_and_errors(tmp_path, capsys):
    from vvsteer.cli import main

    assert main(["reproduce", "--jobs", "0", "--out", str(tmp_path)]) == 2
    assert "--jobs" in capsys.readouterr().err
    assert main(["reproduce", "--runs", "1", "--out", str(tmp_path)]) == 2
    assert "--runs" in capsys.readouterr().err
    assert main(["reproduce", "--grid-runs", "0", "--out", str(tmp_path)]) == 2
    assert "--grid-runs" in capsys.readouterr().err
    assert main(["reproduce", "--stability", "--seeds", "a,b", "--out", str(tmp_path)]) == 2
    assert "--seeds" in capsys.readouterr().err


# ------------------------------------------------------------------------------------- claims
@pytest.fixture(scope="module")
def quick():
    return reproduce(default_config(), ReproduceSettings.quick(), n_jobs=1, progress=False)


@pytest.fixture(scope="module")
def full():
    return reproduce(default_config(), ReproduceSettings.full(), n_jobs=2, progress=False)


#: Verdicts of the default reading, seed 2018 (docs/reproduction.md explains each; recorded 2026-12-17).
#: A change means the model or a rule changed: update the docs with it.
EXPECTED_FULL = {'C1': 'fails', 'C2': 'holds', 'C3': 'holds', 'C4': 'fails', 'C5': 'holds', 'C6': 'fails', 'C7': 'holds', 'C8': 'fails', 'C9': 'holds', 'C10': 'holds', 'C11': 'fails', 'C12': 'holds', 'C13': 'fails', 'C14': 'fails', 'C15': 'fails', 'C16': 'holds'}
EXPECTED_QUICK = {'C1': 'fails', 'C2': 'holds', 'C3': 'holds', 'C4': 'undecided', 'C5': 'holds', 'C6': 'fails', 'C7': 'holds', 'C8': 'fails', 'C9': 'holds', 'C10': 'holds', 'C11': 'fails', 'C12': 'holds', 'C13': 'fails', 'C14': 'fails', 'C15': 'fails', 'C16': 'holds'}


def _check(rep, cid, expected):
    c = next(c for c in rep.claims if c["id"] == cid)
    shown = [(t["name"], t["verdict"], round(t["effect"], 4)) for t in c["subtests"] if t["verdict"] != "holds"]
    assert c["verdict"] == expected[cid], f"{cid} is now {c['verdict']}: update EXPECTED_* and docs ({shown})"


@pytest.mark.slow
@pytest.mark.parametrize("cid", IDS)
def test_claims_at_quick_size(quick, cid):
    """Each claim's verdict at reduced size, against the recorded one."""
    _check(quick, cid, EXPECTED_QUICK)


@pytest.mark.slow
@pytest.mark.parametrize("cid", IDS)
def test_claims_full_protocol(full, cid):
    """Each claim's verdict in the full default protocol (about 2 min on 2 cores)."""
    _check(full, cid, EXPECTED_FULL)


@pytest.mark.slow
def test_quick_cli_within_time_budget(tmp_path):
    import time

    from vvsteer.cli import main

    t = time.perf_counter()
    assert main(["reproduce", "--quick", "--jobs", "2", "--out", str(tmp_path), "--no-progress"]) == 0
    assert (tmp_path / "fig10_continuous_model.png").exists()
    assert time.perf_counter() - t < 120  # target 60 s on 2 idle cores; slack for a shared machine


def test_casadi_optimiser_missing_is_a_clear_error(monkeypatch, tmp_path, capsys):
    import sys

    from vvsteer.cli import main

    monkeypatch.setitem(sys.modules, "vvsteer.ocp.optimise", None)  # import now fails
    assert main(["reproduce", "--quick", "--optimiser", "casadi", "--out", str(tmp_path)]) == 2
    assert "optimise_continuous" in capsys.readouterr().err


@pytest.mark.slow
def test_casadi_optimiser_searches():
    """--optimiser casadi: continuous K searches by ipopt, intermittent C, D, E, F by the surrogate."""
    from dataclasses import replace

    rep = reproduce(default_config(), replace(TINY, optimiser="casadi"), progress=False)
    cas = rep.results["casadi"]
    assert cas["alpha1_K"]["status"] in ("Solve_Succeeded", "Solved_To_Acceptable_Level")
    cont = rep.results["studies"]["continuous"]["-"]
    K_C = {r["alpha"]: r["K_s"] for r in cont["C"]}
    assert K_C[1.0] == pytest.approx(rep.results["continuous_initial"]["K_s"])
    assert K_C[0.0] > K_C[1.0]  # (C) compensates the underestimation by a larger K
    assert all(r["W_vis"] > 0.9 for r in cont["E"] if r["alpha"] <= 0.4)  # reweighting inside E
    # intermittent C, D, E, F by the ocp surrogate: reported with the optimum it found
    main = rep.results["studies"]["main"]["-"]
    for m, key in (("C", "K_s"), ("D", "k"), ("F", "W_vis")):
        for r in main[m]:
            opt = cas[f"intermittent {m}@{r['alpha']:g}"]["optimum"]
            assert r[key] == pytest.approx(opt[key]) and r["mechanism"] == m
    assert main["D"][0]["k"] > main["D"][-1]["k"]  # more frequent adjustments when alpha = 0 than at 1
    assert all(r["W_vis"] > 0.9 for r in main["E"] if r["alpha"] <= 0.4)


def test_independent_noise_option(tiny):
    from dataclasses import replace

    indep = reproduce(default_config(), replace(TINY, common_random_numbers=False), progress=False)
    a = row(tiny.results, "main", "A", 0.4)["J_tot_runs"]
    b = row(indep.results, "main", "A", 0.4)["J_tot_runs"]
    assert a != b and indep.results["seed"]["common_random_numbers"] is False


def test_stability_and_calibration_search(tmp_path):
    from vvsteer.comparisons.reproduce.calibration import calibration_report, calibration_search, stability

    st = stability(default_config(), TINY, seeds=(1,), offsets=(0.0, 0.5), progress=False)
    assert len(st.repetitions) == 2 and {r["offset"] for r in st.repetitions} == {0.0, 0.5}
    frac = st.fraction_holding
    assert set(frac) == set(IDS) and all(0 <= f <= 1 for f in frac.values())
    assert st.reproduced == [c for c in IDS if frac[c] == 1.0]
    paths = st.save(tmp_path / "st")
    assert json.loads(open(paths["json"]).read())["robust_count"] == st.robust_count
    res = calibration_search(start={}, settings=TINY, readings={"H_scaling": ("normalised", "scaled_K_Gss")}, ambiguities={},
                             leads=({"H_scaling": "scaled_K_Gss"},),
                             n_random=1, n_confirm=1, confirm_seeds=(3,), progress=False,
                             out_path=tmp_path / "cal.json")
    opts = [r["options"] for r in res["candidates"]]
    assert {"H_scaling": "scaled_K_Gss"} in opts and {} in opts
    assert res["confirmed"][0]["robust_count"] == len(res["confirmed"][0]["reproduced"])
    assert res["pareto"] and set(res["incompatible"]["times_held"]) == set(IDS)
    assert "Pareto" in calibration_report(res)


def test_docs_state_the_rules_in_force():
    """docs/reproduction.md lists exactly the rules the code applies."""
    from pathlib import Path

    from vvsteer.comparisons.reproduce.claims import rules_table

    doc = Path(__file__).resolve().parents[2] / "docs" / "reproduction.md"
    assert rules_table() in doc.read_text()
