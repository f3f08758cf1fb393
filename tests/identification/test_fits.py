"""Parameter recovery on logs simulated by vvsteer, the simulator round trip, and the fit CLI."""
from __future__ import annotations

import argparse
import json
import math

import numpy as np
import pytest

from vvsteer.cli import fit as fit_cli
from vvsteer.identification.continuous import fit_continuous, parse_free
from vvsteer.identification.intermittent import decompose_adjustments, fit_intermittent
from vvsteer.identification.logs import read_log, validate
from vvsteer.io import TIMESERIES_COLUMNS, atomic_write_csv
from vvsteer.model import SteeringConfig, simulate
from vvsteer.model.primitives import motor_primitive_rate

ALPHA = 0.6
CONT = dict(driver="continuous", K_s=2.3, T_P_s=1.6, W_vis=0.5, alpha=ALPHA)
INTER = dict(driver="intermittent", K_s=2.3, k=250.0, W_vis=0.5, alpha=ALPHA)


def _simulated_log(tmp_path_factory, params, seed):
    cfg = SteeringConfig(**params)
    res = simulate(cfg, n_runs=1, seed=seed, record=True)
    assert not res.diverged[0]
    out = tmp_path_factory.mktemp(params["driver"])
    # what `vvsteer simulate` writes (vvsteer.io.save_simulation): timeseries.csv is the lab log
    ts = res.timeseries[0]
    atomic_write_csv(out / "timeseries.csv", {c: ts[c] for c in TIMESERIES_COLUMNS})
    return cfg, res, out / "timeseries.csv"


@pytest.fixture(scope="module")
def continuous_log(tmp_path_factory):
    return _simulated_log(tmp_path_factory, CONT, seed=11)


@pytest.fixture(scope="module")
def intermittent_log(tmp_path_factory):
    return _simulated_log(tmp_path_factory, INTER, seed=12)


def test_simulator_timeseries_round_trip(continuous_log):
    cfg, res, path = continuous_log
    log = read_log(path)
    ts = res.timeseries[0]
    for c in ("t_s", "x_m", "y_m", "y_target_m", "psi_rad", "yaw_rate_rad_s", "omega_hat_rad_s",
              "steering_wheel_angle_rad"):
        np.testing.assert_array_equal(log[c], ts[c])
    assert log.warnings == () and log.dt_s == pytest.approx(cfg.dt_s)


def test_continuous_recovers_K_TP_c(continuous_log):
    _, _, path = continuous_log
    log = read_log(path)
    start = SteeringConfig(driver="continuous", alpha=ALPHA)  # fixed values: paper defaults, true alpha
    fit = fit_continuous(log, "K,T_P,c", config=start, initial={"K": 1.5, "T_P": 2.2, "c": 1.0}, ci="wald")
    truth = {"K_s": CONT["K_s"], "T_P_s": CONT["T_P_s"], "c": 0.5 + 0.5 * ALPHA}
    for name, value in truth.items():
        assert abs(fit.values[name] / value - 1) < 0.10, (name, fit.values[name])
        assert 0 < fit.stderr[name] < 0.05 * value
    assert fit.vaf > 0.9
    w, se = fit.derived["W_vis"]
    assert abs(w - 0.5) < 0.1 and se > 0
    doc = fit.to_json_dict()
    assert doc["parameters"]["delay_s"]["stderr"] is None and doc["parameters"]["K_s"]["free"]


def test_continuous_free_delay_and_rate_gain(continuous_log):
    _, _, path = continuous_log
    log = read_log(path)
    start = SteeringConfig(driver="continuous", alpha=ALPHA, K_s=CONT["K_s"])
    fit = fit_continuous(log, "T_P,c,delay,rate_gain", config=start, ci="none")
    assert abs(fit.values["delay_s"] - 0.2) < 0.03
    assert abs(fit.values["rate_gain_per_s"] / 2.5 - 1) < 0.1


def test_continuous_bad_free_parameters(continuous_log):
    log = read_log(continuous_log[2])
    with pytest.raises(ValueError, match="product"):
        fit_continuous(log, "K,rate_gain")
    with pytest.raises(ValueError, match="'W' is not known"):
        parse_free("K,W")
    with pytest.raises(ValueError, match="too short"):
        short = validate({c: log[c][:40] for c in log.columns})
        fit_continuous(short, "K")


def test_decomposition_recovers_known_adjustments():
    G = motor_primitive_rate(0.4, 0.01)
    rng = np.random.default_rng(5)
    onsets = np.cumsum(rng.integers(8, 40, size=40))  # heavily overlapping primitives (41 samples long)
    amps = rng.normal(0, 0.05, size=onsets.size)
    x = np.zeros(onsets[-1] + 100)
    for i, a in zip(onsets, amps):
        x[i:i + G.size] += a * G
    on, am, rec = decompose_adjustments(x, 0.01, G)
    np.testing.assert_array_equal(on, onsets)
    np.testing.assert_allclose(am, amps, atol=1e-9)
    np.testing.assert_allclose(rec, x, atol=1e-9)


def test_intermittent_recovers_K_and_k(intermittent_log):
    _, res, path = intermittent_log
    log = read_log(path)
    start = SteeringConfig(driver="intermittent", alpha=ALPHA)
    fit = fit_intermittent(log, "K,c", config=start, ci="none")
    assert abs(fit.values["K_s"] / INTER["K_s"] - 1) < 0.15
    assert abs(fit.values["k"] / INTER["k"] - 1) < 0.25
    assert abs(fit.values["c"] / (0.5 + 0.5 * ALPHA) - 1) < 0.1
    assert fit.quality["n_adjustments"] == res.n_adjustments[0]
    np.testing.assert_allclose(fit.onsets_s, res.adjustments[0][0], atol=1e-9)
    assert np.isfinite(fit.stderr["K_s"]) and np.isfinite(fit.stderr["k"])


def _run_cli(argv):
    p = argparse.ArgumentParser()
    fit_cli.register(p.add_subparsers())
    a = p.parse_args(["fit", *argv])
    return a.func(a)


def test_fit_cli_writes_json_and_png(continuous_log, tmp_path, capsys):
    path = continuous_log[2]
    cfg = tmp_path / "cfg.json"
    cfg.write_text(json.dumps({"alpha": ALPHA}))
    out = tmp_path / "out"
    assert _run_cli([str(path), "--model", "continuous", "--free", "K,T_P,c", "--config", str(cfg),
                     "--out", str(out), "--json", "--ci", "wald"]) == 0
    doc = json.loads((out / "fit.json").read_text())
    assert json.loads(capsys.readouterr().out) == doc
    assert {"parameters", "vaf", "n_samples", "config"} <= set(doc)
    assert set(doc["parameters"]["K_s"]) >= {"value", "stderr"}
    assert abs(doc["parameters"]["T_P_s"]["value"] / CONT["T_P_s"] - 1) < 0.1
    assert (out / "fit.png").stat().st_size > 1000
    assert not list(out.glob(".*"))  # no temporary files left behind


def test_fit_cli_column_map_and_errors(continuous_log, tmp_path):
    import pandas as pd

    frame = pd.read_csv(continuous_log[2])
    frame["SWA_deg"] = np.degrees(frame.pop("steering_wheel_angle_rad"))
    p = tmp_path / "deg.csv"
    frame.to_csv(p, index=False)
    with pytest.raises(ValueError, match="steering_wheel_angle_rad"):
        _run_cli([str(p), "--out", str(tmp_path / "o1")])
    assert _run_cli([str(p), "--columns", "steering_wheel_angle_rad=SWA_deg", "--free", "K", "--ci", "none",
                     "--out", str(tmp_path / "o2")]) == 0
    with pytest.raises(ValueError, match="not known"):
        _run_cli([str(p), "--columns", "steering_wheel_angle_rad=SWA_deg", "--free", "bogus"])


def test_intermittent_with_measurement_noise(intermittent_log):
    """Steering-angle noise (0.0057° rms) with the noisy-data decomposition settings still recovers K and k."""
    _, _, path = intermittent_log
    log = read_log(path)
    cols = dict(log.columns)
    noise_rad = 1e-4
    cols["steering_wheel_angle_rad"] = cols["steering_wheel_angle_rad"] + \
        np.random.default_rng(0).normal(0, noise_rad, log.n_samples)
    noisy = validate(cols)
    rate_noise = noise_rad * math.sqrt(2) / noisy.dt_s
    fit = fit_intermittent(noisy, "K,c", config=SteeringConfig(driver="intermittent", alpha=ALPHA),
                           tol_rad_s=5 * rate_noise, window=10, min_amplitude_rad=1e-3, ci="none")
    assert abs(fit.values["K_s"] / INTER["K_s"] - 1) < 0.15
    assert abs(fit.values["k"] / INTER["k"] - 1) < 0.25


def test_continuous_small_angle_mode_and_slalom_path():
    """ω* from the small-angle formula and the desired path from the config's slalom (no y_target_m column)."""
    params = dict(CONT, omega_star_mode="arc_small_angle")
    res = simulate(SteeringConfig(**params), n_runs=1, seed=5, record=True)
    ts = res.timeseries[0]
    log = validate({c: ts[c] for c in ("t_s", "x_m", "y_m", "psi_rad", "yaw_rate_rad_s",
                                       "steering_wheel_angle_rad")})
    cfg = SteeringConfig(driver="continuous", alpha=ALPHA, omega_star_mode="arc_small_angle")
    fit = fit_continuous(log, "K,T_P,c", config=cfg, path="auto", ci="none")
    assert fit.quality["path_source"] == "slalom"
    assert abs(fit.values["K_s"] / CONT["K_s"] - 1) < 0.10
    assert abs(fit.values["T_P_s"] / CONT["T_P_s"] - 1) < 0.10
    # the wrong ω* formula fits worse on the same data
    wrong = fit_continuous(log, "K,T_P,c", config=cfg.replace(omega_star_mode="arc"), path="auto", ci="none")
    assert wrong.quality["residual_std_rad_s"] >= fit.quality["residual_std_rad_s"]


@pytest.mark.parametrize("sigma_n", [0.5, 2.0])
def test_intermittent_recovers_accumulator_noise(tmp_path_factory, sigma_n):
    """With accumulator noise enabled, the moment estimate of σ_n from the timing recovers it (25 %)."""
    cfg, _, path = _simulated_log(tmp_path_factory, dict(INTER, sigma_n=sigma_n), seed=3)
    fit = fit_intermittent(read_log(path), ("K", "c"), config=cfg, ci="none")
    assert fit.values["sigma_n"] == pytest.approx(sigma_n, rel=0.25)
    assert 0 < fit.stderr["sigma_n"] < 0.3 * sigma_n


def test_intermittent_without_accumulator_noise_reports_none(intermittent_log):
    cfg, _, path = intermittent_log
    assert "sigma_n" not in fit_intermittent(read_log(path), ("K", "c"), config=cfg, ci="none").values


def test_fit_cli_two_models_compared(intermittent_log, tmp_path, capsys):
    """--model continuous,intermittent: loglik/AIC/BIC and intervals for both, and the comparison table."""
    from vvsteer.cli import main

    path = intermittent_log[2]
    cfg = tmp_path / "cfg.json"
    cfg.write_text(json.dumps({"alpha": ALPHA, "T_P_s": 1.8}))
    out = tmp_path / "cmp"
    code = main(["fit", str(path), "--model", "continuous,intermittent", "--config", str(cfg), "--ci", "wald",
                 "--out", str(out), "--json"])
    doc = json.loads(capsys.readouterr().out)
    assert code == 0, doc
    assert [m["model"] for m in doc["models"]] == ["continuous", "intermittent"]
    for m in doc["models"]:
        assert {"loglik", "aic", "bic", "n_params", "observation_model", "ci_method"} <= set(m)
        assert m["aic"] == pytest.approx(2 * m["n_params"] - 2 * m["loglik"])
        free = [p for p in m["parameters"].values() if p["free"]]
        assert free and all(p["ci"][0] < p["value"] < p["ci"][1] for p in free)
    rows = {r["model"]: r for r in doc["comparison"]["rows"]}
    assert rows["intermittent"]["delta_aic"] == 0.0 and rows["continuous"]["delta_aic"] > 10  # intermittent data
    assert sum(r["akaike_weight"] for r in rows.values()) == pytest.approx(1.0)
    assert doc["comparison"]["best_bic"] == "intermittent"
    assert json.loads((out / "comparison.json").read_text()) == doc["comparison"]
    assert "ΔAIC" in (out / "comparison.md").read_text()
    assert (out / "comparison.png").stat().st_size > 1000 and (out / "intermittent" / "fit.png").exists()


def test_fit_cli_many_logs_per_participant(continuous_log, tmp_path, capsys):
    """A folder of logs: every fit in the per-participant table, a broken log listed as failed (exit 3)."""
    import shutil

    import pandas as pd

    from vvsteer.cli import main

    d = tmp_path / "logs"
    d.mkdir()
    for p in ("P01", "P02"):
        shutil.copy(continuous_log[2], d / f"{p}_drive.csv")
    (d / "P03_drive.csv").write_text("t_s,x_m\n0,1\n")
    cfg = tmp_path / "cfg.json"
    cfg.write_text(json.dumps({"alpha": ALPHA}))
    out = tmp_path / "many"
    code = main(["fit", str(d), "--group-by", "participant", "--participant-regex", r"(P\d+)_", "--ci", "wald",
                 "--config", str(cfg), "--out", str(out), "--json", "--free", "K,c"])
    doc = json.loads(capsys.readouterr().out)
    assert code == 3  # a failed log is not a plain success
    assert doc["n_logs"] == 3 and doc["n_failed"] == 1 and doc["failed"][0]["path"].endswith("P03_drive.csv")
    assert "missing required column" in doc["failed"][0]["error"]
    table = pd.read_csv(out / "participants.csv")
    assert list(table["participant"]) == ["P01", "P02"]
    pq = pd.read_parquet(out / "participants.parquet")
    assert list(pq["participant"]) == ["P01", "P02"]
    np.testing.assert_allclose(pq["K_s"], table["K_s"], rtol=1e-9)
    assert table["K_s"].iloc[0] == pytest.approx(table["K_s"].iloc[1])
    pooled = json.loads((out / "pooled.json").read_text())["pooled"]["continuous"]
    assert pooled["K_s"]["n"] == 2 and pooled["K_s"]["sd"] == pytest.approx(0.0, abs=1e-9)
    assert (out / "participants.png").stat().st_size > 1000


def test_fit_at_bound_is_flagged_for_exit_3(continuous_log):
    from vvsteer.cli.common import fit_problems

    fit = fit_continuous(read_log(continuous_log[2]), "c", config=SteeringConfig(driver="continuous", alpha=ALPHA),
                         bounds={"c": (0.0, 0.5)}, ci="none")  # the true c = 0.8 is outside: the fit stops at 0.5
    assert fit.at_bound == ("c",) and fit.to_json_dict()["at_bound"] == ["c"]
    assert fit.values["c"] == pytest.approx(0.5) and math.isnan(fit.stderr["c"])
    assert any("c at its bound" in p for p in fit_problems(fit))  # what makes `vvsteer fit` exit 3


def test_fit_cli_intermittent_timing_evidence(intermittent_log, tmp_path, capsys):
    """--timing reaches the intermittent fit; the default is evidence: the timing block in evidence units, k
    above the threshold block's (docs/lab_logs.md §6)."""
    from vvsteer.cli import main

    path = intermittent_log[2]
    cfg = tmp_path / "cfg.json"
    cfg.write_text(json.dumps({"alpha": ALPHA}))
    ks = {}
    for timing in ("threshold", "evidence", None):
        flag = [] if timing is None else ["--timing", timing]
        code = main(["fit", str(path), "--model", "intermittent", "--config", str(cfg), "--ci", "wald", "--json",
                     *flag, "--out", str(tmp_path / str(timing))])
        doc = json.loads(capsys.readouterr().out)
        assert code in (0, 3), doc
        m = doc["models"][0] if "models" in doc else doc
        assert ("evidence" in json.dumps(m["observation_model"])) == (timing != "threshold")
        ks[timing] = m["parameters"]["k"]["value"]
    assert ks["evidence"] > ks["threshold"]
    assert ks[None] == ks["evidence"]
