"""Bad and edge-case inputs of the Python API, the lab-log readers and the command line: each gives a
clean ValueError (API) or exit code (CLI) with a message naming the problem (``docs/robustness.md``)."""
from __future__ import annotations

import json
import tracemalloc

import numpy as np
import pytest

from vvsteer.model import SteeringConfig, simulate
from vvsteer.model.simulator import estimate_memory_bytes, validate_record


# ---------------------------------------------------------------- memory estimate (size guard)
@pytest.mark.parametrize("driver, n_runs, record", [
    ("intermittent", 1, 0), ("intermittent", 300, 0), ("intermittent", 2000, 0), ("intermittent", 50, 5),
    ("continuous", 300, 0), ("continuous", 40, 40), ("lqg", 100, 0), ("lqg", 20, 20)])
def test_memory_estimate_within_factor_2(driver, n_runs, record):
    """estimate_memory_bytes against the traced peak of simulate + summary + JSON text."""
    from vvsteer.model.engine import dispatch

    config = SteeringConfig(driver=driver)
    simulate(config, n_runs=2, seed=1, record=1)  # compile the kernels and fill the caches first
    dispatch._spare_buffers().clear()  # the reused chunk buffers count as new, as in a fresh process
    tracemalloc.start()
    try:
        res = simulate(config, n_runs=n_runs, seed=1, record=record)
        text = json.dumps(res.summary())
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    del res, text
    est = estimate_memory_bytes(config, n_runs, record)
    assert peak / 2 <= est <= 2 * peak, (est, peak)


def test_memory_estimate_grows_with_runs_and_records():
    base = estimate_memory_bytes(SteeringConfig(), 1000)
    assert estimate_memory_bytes(SteeringConfig(), 100_000) > 30 * base
    assert estimate_memory_bytes(SteeringConfig(), 1000, record=1000) > 20 * base
    # the case: ten million runs need tens of GB, more than this machine has
    assert estimate_memory_bytes(SteeringConfig(), 10_000_000) > 20e9


# ---------------------------------------------------------------- simulate(): config, record, seed
def test_simulate_accepts_a_mapping():
    r = simulate({"alpha": 0.5, "driver": "continuous"}, n_runs=2, seed=1)
    assert r.config == SteeringConfig(alpha=0.5, driver="continuous")
    a = simulate(SteeringConfig(alpha=0.5, driver="continuous"), n_runs=2, seed=1)
    np.testing.assert_array_equal(r.J_tot, a.J_tot)


@pytest.mark.parametrize("config, match", [
    ({"alpha": -1}, "alpha"), ({"nope": 1}, "nope"), ("oops", "config must be"), (3, "config must be")])
def test_simulate_bad_config(config, match):
    with pytest.raises(ValueError, match=match):
        simulate(config, n_runs=1)


@pytest.mark.parametrize("record", [-1, 6, 1.5, "yes", None, [1]])
def test_simulate_bad_record(record):
    with pytest.raises(ValueError, match="record"):
        simulate(SteeringConfig(), n_runs=5, record=record)


@pytest.mark.parametrize("record, n", [(True, 5), (False, 0), (np.bool_(True), 5), (0, 0), (np.int64(3), 3), (5, 5)])
def test_validate_record(record, n):
    assert validate_record(record, 5) == n


@pytest.mark.parametrize("seed", [-1, 1.5, "1", True, None])
def test_simulate_bad_seed(seed):
    with pytest.raises(ValueError, match="seed"):
        simulate(SteeringConfig(), n_runs=1, seed=seed)


@pytest.mark.parametrize("n_runs", [0, -3, 2.0, True, "5"])
def test_simulate_bad_n_runs(n_runs):
    with pytest.raises(ValueError, match="n_runs"):
        simulate(SteeringConfig(), n_runs=n_runs)


# ---------------------------------------------------------------- SteeringConfig: types, shapes, magnitudes
@pytest.mark.parametrize("changes, field_type", [
    ({"alpha": np.float32(0.5)}, float), ({"alpha": np.float64(0.5)}, float), ({"n_cones": np.int64(5)}, int),
    ({"K_s": np.int32(2)}, int), ({"sideslip": np.bool_(True)}, bool), ({"manoeuvre": np.str_("curve")}, str),
    ({"dt_s": np.asarray(0.01)}, float)])
def test_config_accepts_numpy_scalars(changes, field_type):
    (name, value), = changes.items()
    c = SteeringConfig(**changes)
    assert type(getattr(c, name)) is field_type and getattr(c, name) == value
    assert SteeringConfig.from_json(c.to_json()) == c and hash(c) == hash(SteeringConfig.from_json(c.to_json()))


@pytest.mark.parametrize("changes, words", [
    ({"alpha": 1 + 2j}, ["alpha must be a real number", "complex"]),
    ({"alpha": np.complex128(1)}, ["alpha must be a real number", "complex"]),
    ({"alpha": True}, ["alpha must be a number, not a bool"]),
    ({"K_s": np.bool_(False)}, ["K_s must be a number, not a bool"]),
    ({"alpha": float("nan")}, ["alpha must be finite"]),
    ({"k": -np.inf}, ["k must be finite"]),
    ({"alpha": np.ones((2, 2))}, ["alpha has shape (2, 2); expected a scalar"]),
    ({"alpha": [0.5, 0.6]}, ["alpha has shape (2,); expected a scalar"]),
    ({"alpha": 1e100}, ["alpha=1e+100 is implausibly large", "at most 100"]),
    ({"K_s": 1e308}, ["K_s=1e+308 is implausibly large", "at most 1000 s"]),
    ({"speed_m_s": 1e6}, ["speed_m_s", "at most 200 m/s"]),
    ({"sideslip": np.int64(1)}, ["sideslip must be True or False"]),
    ({"driver": np.float64(1)}, ["driver=1.0 is not a known option"]),
    ({"alpha": None}, ["alpha must be a number", "None"]),
    ({"alpha": "0.5"}, ["alpha must be a number", "'0.5'"]),
])
def test_config_refuses_by_name(changes, words):
    with pytest.raises(ValueError) as err:
        SteeringConfig(**changes)
    for w in words:
        assert w in str(err.value)


def test_per_run_length_one_broadcasts():
    a = simulate(SteeringConfig(), n_runs=3, seed=2, alpha=np.array([0.5]))
    b = simulate(SteeringConfig(), n_runs=3, seed=2, alpha=0.5)
    np.testing.assert_array_equal(a.J_tot, b.J_tot)
    np.testing.assert_array_equal(a.params["alpha"], [0.5] * 3)


@pytest.mark.parametrize("per_run, words", [
    ({"alpha": np.ones((2, 2))}, "alpha has shape (2, 2); expected a scalar, shape (1,) or (n_runs,)=(5,)"),
    ({"alpha": np.ones(3)}, "alpha has shape (3,); expected a scalar, shape (1,) or (n_runs,)=(5,)"),
    ({"alpha": np.full(5, 0.5 + 1j)}, "alpha must be real, got complex values"),
    ({"alpha": 0.5 + 0j}, "alpha must be real, got complex values"),
    ({"K_s": np.ones(5, bool)}, "K_s must be numbers, not booleans"),
    ({"W_vis": ["a"] * 5}, "W_vis must be numbers"),
    ({"k": [1.0, [2.0]]}, "k must be a scalar or an array of shape (n_runs,)=(5,)"),
    ({"alpha": [0.5, 0.5, np.nan, 0.5, 0.5]}, "alpha must be finite; run 2"),
    ({"alpha": 1e100}, "alpha is implausibly large in run 0"),
    ({"vestibular_rescaling": np.ones(5)}, "vestibular_rescaling must be True or False"),
    ({"nope": 1.0}, "unknown per-run parameter"),
])
def test_per_run_refused_by_name(per_run, words):
    with pytest.raises(ValueError) as err:
        simulate(SteeringConfig(), n_runs=5, **per_run)
    assert words in str(err.value)


# ---------------------------------------------------------------- lab logs: units, time base, files
import math  # noqa: E402
import warnings  # noqa: E402

import pandas as pd  # noqa: E402
import scipy.io  # noqa: E402

from vvsteer.cli import main  # noqa: E402
from vvsteer.identification import plausibility  # noqa: E402
from vvsteer.identification.logs import log_from_columns, read_log  # noqa: E402
from vvsteer.identification.metrics import reversal_rate  # noqa: E402


def _log_columns(n=1500, dt=0.01):
    """A slalom-like drive in SI units: the steering-wheel angle and the yaw rate of the paper's car."""
    t = np.arange(n) * dt
    v, w = 19.44, 2 * np.pi * 0.156
    delta = 0.3 * np.sin(w * t)
    return {"t_s": t, "x_m": v * t, "y_m": -3.0 * np.cos(w * t) * 0.95, "y_target_m": -3.0 * np.cos(w * t),
            "psi_rad": 0.15 * np.sin(w * t), "yaw_rate_rad_s": delta * v / plausibility.STEER_YAW_LENGTH_M,
            "steering_wheel_angle_rad": delta, "speed_m_s": np.full(n, v)}


def _write(tmp_path, cols, name="log.csv"):
    p = tmp_path / name
    pd.DataFrame(cols).to_csv(p, index=False)
    return p


def test_plausible_log_passes_without_warnings():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        log = log_from_columns(_log_columns())
    assert log.warnings == ()


def _scaled(**factors):
    cols = _log_columns()
    for name, f in factors.items():
        cols[name] = cols[name] * f
    return cols


@pytest.mark.parametrize("cols, words", [
    (_scaled(x_m=100, y_m=100), ["x_m", "cm"]),  # positions in cm, speed column in m/s
    (_scaled(x_m=1000, y_m=1000), ["x_m", "mm"]),
    ({k: v for k, v in _scaled(x_m=100, y_m=100).items() if k not in ("speed_m_s", "y_target_m")}, ["x_m", "cm"]),
    ({k: v for k, v in _scaled(y_m=100).items() if k != "speed_m_s"}, ["y_m", "cm"]),  # only y in cm
    (_scaled(steering_wheel_angle_rad=180 / math.pi), ["steering_wheel_angle_rad", "degrees"]),  # deg in _rad
    (_scaled(steering_wheel_angle_rad=(math.pi / 180) ** 1), ["steering_wheel_angle_rad", "radians converted"]),
])
def test_wrong_units_are_named(cols, words):
    with pytest.raises(ValueError) as err:
        log_from_columns(cols, source="drive.csv")
    for w in words:
        assert w in str(err.value)
    assert "drive.csv" in str(err.value)


def test_path_amplitude_against_the_manoeuvre():
    cols = {k: v for k, v in _scaled(y_m=100).items() if k not in ("y_target_m",)}
    cols["x_m"] = cols["x_m"]  # moving at 19.4 m/s along x: only the amplitude gives y away
    log = log_from_columns(_log_columns())
    plausibility.check_positions(log.columns, "drive.csv", path_amplitude_m=3.0)  # fine
    with pytest.raises(ValueError, match="manoeuvre's 2A"):
        plausibility.check_positions({k: np.asarray(v) for k, v in cols.items()}, "drive.csv", path_amplitude_m=3.0)


def test_time_in_ms_is_named():
    cols = _scaled(t_s=1000)
    with pytest.raises(ValueError, match="milliseconds"):
        log_from_columns(cols)
    with pytest.raises(ValueError, match="milliseconds"):
        plausibility.check_time_base(np.arange(100) * 10.0, rate_hz=100)  # 10 ms steps stored as 10 "s"
    with pytest.raises(ValueError, match="declared rate is 50 Hz"):
        log_from_columns(_log_columns(), rate_hz=50.0)
    assert log_from_columns(_log_columns(), rate_hz=100.0).n_samples == 1500


@pytest.mark.parametrize("rate", [-5.0, 0.0, math.nan, math.inf, 0.1])
def test_bad_rate_hz_is_refused(rate):
    with pytest.raises(ValueError, match="rate_hz"):
        log_from_columns(_log_columns(), rate_hz=rate)
    with pytest.raises(ValueError, match="rate_hz"):
        reversal_rate(np.zeros(100), rate)


def test_rate_below_1_hz_suggests_ms():
    with pytest.raises(ValueError, match="time in ms"):
        plausibility.check_rate_hz(0.03)


def test_degrees_in_a_rad_column_warn_in_the_reversal_rate():
    t = np.arange(0, 60, 1 / 30)
    x = 1.4 * np.sin(2 * np.pi * 0.2 * t)  # a 1.4 deg sine, stored as if radians
    with pytest.warns(plausibility.UnitWarning, match="deg"):
        r = reversal_rate(x, 30.0)
    assert r.reversal_rate_per_min > 20  # the number itself is kept; the warning names the other reading
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert reversal_rate(np.radians(x), 30.0).n_reversals == 0


def test_constant_steering_flags_an_undefined_vaf():
    cols = _log_columns()
    cols["steering_wheel_angle_rad"] = np.full(cols["t_s"].size, 0.01)
    with pytest.warns(plausibility.UnitWarning, match="VAF is undefined"):
        log_from_columns(cols)


def test_fit_of_constant_steering_is_not_a_plain_success(tmp_path, capsys):
    cols = _log_columns()
    cols["steering_wheel_angle_rad"] = np.full(cols["t_s"].size, 0.01)
    code = main(["fit", str(_write(tmp_path, cols)), "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert code == 3 and "VAF" in err


# files: empty, header-only, junk; .mat the same
def _junk(tmp_path, name, data):
    p = tmp_path / name
    p.write_bytes(data)
    return p


@pytest.mark.parametrize("name, data, words", [
    ("empty.csv", b"", ["empty.csv", "is empty"]),
    ("header.csv", b"t_s,x_m,y_m,psi_rad,yaw_rate_rad_s,steering_wheel_angle_rad\n", ["header.csv", "no data rows"]),
    ("junk.csv", bytes(range(256)) * 4, ["junk.csv"]),
    ("text.csv", b"hello world\nthis is not, a log\n", ["text.csv"]),
    ("empty.mat", b"", ["empty.mat", "is empty"]),
    ("junk.mat", b"MATLAB junk" + bytes(range(200)), ["junk.mat", "MATLAB"]),
    ("junk.parquet", b"PAR1 nope", ["junk.parquet"]),
])
def test_bad_files_are_one_line_errors_naming_the_file(tmp_path, name, data, words):
    p = _junk(tmp_path, name, data)
    with pytest.raises(ValueError) as err:
        read_log(p)
    msg = str(err.value)
    assert "\n" not in msg
    for w in words:
        assert w in msg


def test_header_only_mat(tmp_path):
    p = tmp_path / "h.mat"
    scipy.io.savemat(p, {k: np.zeros(0) for k in ("t_s", "x_m", "y_m")})
    with pytest.raises(ValueError, match="h.mat"):
        read_log(p)


def test_folder_named_like_a_log(tmp_path):
    d = tmp_path / "x.csv"
    d.mkdir()
    with pytest.raises(ValueError, match="is a directory"):
        read_log(d)


# ---------------------------------------------------------------- command line: the same cases end with exit 2
@pytest.mark.parametrize("argv_tail, word", [
    (["--rate-hz", "-5"], "rate"),
])
def test_fit_bad_rate_exit_2(tmp_path, capsys, argv_tail, word):
    p = _write(tmp_path, _log_columns())
    assert main(["fit", str(p), "--out", str(tmp_path / "o")] + argv_tail) == 2
    assert word in capsys.readouterr().err


@pytest.mark.parametrize("factors, word", [({"x_m": 100, "y_m": 100}, "cm"),
                                           ({"steering_wheel_angle_rad": 180 / math.pi}, "degrees"),
                                           ({"t_s": 1000}, "milliseconds")])
def test_fit_wrong_units_exit_2(tmp_path, capsys, factors, word):
    p = _write(tmp_path, _scaled(**factors))
    assert main(["fit", str(p), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert word in err and len(err.strip().splitlines()) == 1


@pytest.mark.parametrize("name, data", [("empty.csv", b""), ("junk.csv", bytes(range(256)) * 4),
                                        ("header.csv", b"t_s,steering_wheel_angle_rad\n")])
def test_fit_and_srr_bad_files_exit_2(tmp_path, capsys, name, data):
    p = _junk(tmp_path, name, data)
    assert main(["fit", str(p), "--out", str(tmp_path / "o")]) == 2
    assert name in capsys.readouterr().err
    assert main(["srr", str(p)]) == 2
    assert capsys.readouterr().err.strip()


def test_srr_time_in_ms_exit_2(tmp_path, capsys):
    t = np.arange(0, 20, 1 / 30)
    p = _write(tmp_path, {"t_s": t * 1000, "steering_wheel_angle_deg": 5 * np.sin(2 * np.pi * 0.2 * t)})
    assert main(["srr", str(p)]) == 2
    assert "ms" in capsys.readouterr().err


@pytest.mark.parametrize("flag, value", [("--alpha", "1e100"), ("--K", "1e308"), ("--alpha", "nan"),
                                         ("--seed", "-1"), ("--runs", "0")])
def test_simulate_bad_values_exit_2_before_the_run(tmp_path, capsys, flag, value):
    assert main(["simulate", flag, value, "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert flag.lstrip("-").lower()[:3] in err.lower() and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "o").exists()


# ---------------------------------------------------------------- already handled: kept handled
def _edit(fn):
    cols = _log_columns()
    fn(cols)
    return cols


def _set(name, row, value):
    def f(cols):
        cols[name] = cols[name].copy()
        cols[name][row] = value
    return f


@pytest.mark.parametrize("cols, words", [
    (_edit(lambda c: c.pop("y_m")), ["missing required column 'y_m'"]),
    (_edit(_set("yaw_rate_rad_s", 7, np.nan)), ["yaw_rate_rad_s", "row 7", "not finite"]),
    (_edit(_set("t_s", 5, 0.03)), ["t_s", "row 5", "decreases"]),
    (_edit(_set("t_s", 5, 0.04)), ["t_s", "row 5", "duplicated"]),
    (_edit(lambda c: c.update(steering_wheel_angle_rad=c["steering_wheel_angle_rad"] * 100)),
     ["steering_wheel_angle_rad", "degrees passed as radians"]),
    (_edit(lambda c: c.update(yaw_rate_rad_s=c["yaw_rate_rad_s"] * 100)), ["yaw_rate_rad_s", "deg/s"]),
    (_edit(lambda c: c.update(psi_rad=np.where(np.arange(c["t_s"].size) > 700, c["psi_rad"] + 2 * np.pi,
                                              c["psi_rad"]))), ["psi_rad", "row 701", "unwrap"]),
    (_edit(lambda c: c.update(speed_m_s=c["speed_m_s"] * 3.6 * 2)), ["speed_m_s", "km/h"]),
    (_edit(lambda c: c.update(alpha=np.full(c["t_s"].size, -0.5))), ["alpha", "< 0"]),
    ({k: v[:2] for k, v in _log_columns().items()}, ["too short"]),
])
def test_log_errors_already_handled(cols, words):
    with pytest.raises(ValueError) as err:
        log_from_columns(cols)
    for w in words:
        assert w in str(err.value)


@pytest.mark.parametrize("spec, word", [("steering_wheel_angle_rad=nope", "not found"),
                                        ("bogus=SWA_deg", "not a lab-log column"),
                                        ("steering_wheel_angle_rad=SWA:furlong", "unknown unit")])
def test_bad_column_maps_already_handled(spec, word):
    cols = _log_columns()
    cols["SWA"] = cols.pop("steering_wheel_angle_rad")
    with pytest.raises(ValueError, match=word):
        log_from_columns(cols, spec)


def test_unknown_extension_already_handled(tmp_path):
    p = tmp_path / "log.xlsx"
    p.write_bytes(b"x")
    with pytest.raises(ValueError, match="unsupported extension"):
        read_log(p)
