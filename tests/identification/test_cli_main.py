"""`vvsteer srr` and `vvsteer fit` through the real entry point: exit codes and clean errors."""
from __future__ import annotations

import json

import numpy as np
import pandas as pd
import scipy.io

from vvsteer.cli import main


def test_srr_registered_and_json(tmp_path, capsys):
    t = np.arange(601) / 30.0
    p = tmp_path / "s.mat"
    scipy.io.savemat(p, {"SWA_deg": 5 * np.cos(2 * np.pi * 0.25 * t), "SampleRate_Hz": 30.0})
    assert main(["srr", str(p), "--json", "--cutoff-hz", "0"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out[0]["name"] == "SWA_deg" and out[0]["n_reversals"] == 2 * 5 - 1  # 5 periods, see test_metrics


def test_srr_bad_input_is_a_clean_error(tmp_path, capsys):
    assert main(["srr", str(tmp_path / "missing.mat")]) == 2
    assert "does not exist" in capsys.readouterr().err


def test_fit_bad_log_is_a_clean_error(tmp_path, capsys):
    p = tmp_path / "log.csv"
    pd.DataFrame({"t_s": np.arange(100) * 0.01, "x_m": np.arange(100) * 0.2}).to_csv(p, index=False)
    assert main(["fit", str(p), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "vvsteer fit: error:" in err and "missing required column 'y_m'" in err
