"""``vvsteer simulate`` and ``vvsteer bench`` end to end (in-process)."""
import csv
import json

import pytest

from vvsteer.cli import main
from vvsteer.io import TIMESERIES_COLUMNS


def test_simulate_writes_results(tmp_path):
    assert main(["simulate", "--model", "intermittent", "--alpha", "0.6", "--runs", "3", "--seed", "4",
                 "--out", str(tmp_path)]) == 0
    res = json.loads((tmp_path / "results.json").read_text())
    for key in ("J_path", "J_steer", "J_tot", "n_adjustments", "diverged", "config", "seeds"):
        assert key in res
    assert len(res["J_tot_runs"]) == 3 and res["config"]["alpha"] == 0.6
    assert res["J_tot"] == pytest.approx(sum(res["J_tot_runs"]) / 3)
    with open(tmp_path / "timeseries.csv") as fh:
        rows = list(csv.reader(fh))
    assert tuple(rows[0]) == TIMESERIES_COLUMNS and len(rows) > 3000
    assert (tmp_path / "simulation.png").stat().st_size > 10_000
    assert not list(tmp_path.glob("*.part"))  # atomic writes leave no temporary files


def test_simulate_continuous_options(tmp_path):
    assert main(["simulate", "--model", "continuous", "--alpha", "0.4", "--w-vis", "0.7", "--K", "1.8",
                 "--out", str(tmp_path)]) == 0
    cfg = json.loads((tmp_path / "results.json").read_text())["config"]
    assert cfg["driver"] == "continuous" and cfg["W_vis"] == 0.7 and cfg["K_s"] == 1.8


@pytest.mark.parametrize("args,word", [(["--alpha", "-1"], "alpha"), (["--K", "0"], "K_s"),
                                       (["--runs", "0"], "runs"), (["--w-vis", "2"], "W_vis")])
def test_simulate_bad_input_is_a_clear_error(tmp_path, capsys, args, word):
    assert main(["simulate", "--out", str(tmp_path)] + args) == 2
    assert word in capsys.readouterr().err


def test_bench_smoke(capsys):
    """The benchmark runs and reports every key (a smoke test, not a timing test)."""
    assert main(["bench", "--runs", "8", "--plain-runs", "1", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    for key in ("intermittent_runs_per_s", "continuous_runs_per_s", "plain_intermittent_runs_per_s",
                "plain_continuous_runs_per_s", "speedup_intermittent", "speedup_continuous",
                "intermittent_noise_us_per_run", "intermittent_loop_us_per_run",
                "continuous_noise_us_per_run", "continuous_loop_us_per_run", "numpy_intermittent_runs_per_s",
                "numpy_continuous_runs_per_s", "speedup_vs_numpy_intermittent", "speedup_vs_numpy_continuous",
                "intermittent_small_angle_runs_per_s", "numpy_continuous_small_angle_runs_per_s",
                "speedup_vs_numpy_intermittent_small_angle", "speedup_vs_numpy_continuous_small_angle",
                "control_continuous_small_angle_runs_per_s", "speedup_vs_control_continuous_small_angle"):
        assert out[key] > 0
    for drv in ("intermittent", "continuous"):  # steps per run 1×, 4×, 16×
        steps = out[f"{drv}_step_scaling_steps"]
        assert list(steps) == ["1", "4", "16"] and 15 < steps["16"] / steps["1"] < 17
        assert all(t > 0 for t in out[f"{drv}_step_scaling_wall_s"].values())
    assert len(out["load_average_1min"]) == 2
    assert out["n_numpy_runs"] == 8 and isinstance(out["cpu_model"], str) and out["cpu_model"]


def test_simulate_washout_and_manoeuvre(tmp_path):
    assert main(["simulate", "--cueing", "washout", "--washout-gain", "0.6", "--washout-break-hz", "0.1",
                 "--washout-order", "1", "--manoeuvre", "double_lane_change", "--out", str(tmp_path)]) == 0
    cfg = json.loads((tmp_path / "results.json").read_text())["config"]
    assert cfg["alpha"] == 0.6 and cfg["manoeuvre"] == "double_lane_change"
    assert cfg["cueing"] == {"kind": "washout", "washout_break_hz": 0.1, "washout_order": 1}


@pytest.mark.parametrize("args", [["--cueing", "washout"],  # no break frequency
                                  ["--washout-break-hz", "0.1"],  # no --cueing washout
                                  ["--cueing", "washout", "--washout-break-hz", "0.1", "--washout-order", "5"],
                                  ["--cueing", "washout", "--washout-break-hz", "0.1", "--washout-gain", "0.5",
                                   "--alpha", "0.5"]])
def test_simulate_bad_cueing_is_a_clear_error(tmp_path, capsys, args):
    assert main(["simulate", "--out", str(tmp_path)] + args) == 2
    assert "washout" in capsys.readouterr().err


def test_simulate_then_fit_recovers_the_cue_weight(tmp_path):
    """Round trip: a simulated log fitted with its known α gives back W_vis (derived from c)."""
    assert main(["simulate", "--model", "continuous", "--alpha", "0.6", "--seed", "3",
                 "--out", str(tmp_path / "sim")]) == 0
    assert main(["fit", str(tmp_path / "sim" / "timeseries.csv"), "--model", "continuous", "--alpha", "0.6",
                 "--out", str(tmp_path / "fit")]) == 0
    fit = json.loads((tmp_path / "fit" / "fit.json").read_text())
    assert fit["parameters"]["c"]["value"] == pytest.approx(0.8, rel=0.02)
    assert fit["config"]["alpha"] == 0.6


def test_simulate_flags_from_the_options_and_config_file(tmp_path, capsys):
    """Every option has a flag; --driver and its alias --model set ``driver``; a --config file's values stay
    unless a flag is given; a bad sub-option in the file is an error naming --config."""
    cfg_file = tmp_path / "c.json"
    cfg_file.write_text(json.dumps({"driver": "continuous", "kalman": {"sigma_u_deg": 2.0}}))
    assert main(["simulate", "--config", str(cfg_file), "--sigma-vis-deg-s", "1", "--n-cones", "2",
                 "--out", str(tmp_path / "a")]) == 0
    cfg = json.loads((tmp_path / "a" / "results.json").read_text())["config"]
    assert cfg["driver"] == "continuous" and cfg["kalman"] == {"sigma_u_deg": 2.0} and cfg["n_cones"] == 2
    assert cfg["sigma_vis_rad_s"] == pytest.approx(0.017453292519943295)
    assert main(["simulate", "--driver", "continuous", "--n-cones", "2", "--out", str(tmp_path / "b")]) == 0
    assert json.loads((tmp_path / "b" / "results.json").read_text())["config"]["driver"] == "continuous"
    cfg_file.write_text(json.dumps({"kalman": {"bogus": 1}}))
    assert main(["simulate", "--config", str(cfg_file), "--out", str(tmp_path / "c")]) == 2
    err = capsys.readouterr().err
    assert "--config" in err and "bogus" in err
