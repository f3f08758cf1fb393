"""Lab-log reading, unit conversion and validation."""
from __future__ import annotations

import math
import warnings

import numpy as np
import pandas as pd
import pytest
import scipy.io

from vvsteer.identification import logs as L

from .helpers import synthetic_columns

SIM_COLUMNS = ["t_s", "x_m", "y_m", "y_target_m", "psi_rad", "yaw_rate_rad_s", "omega_vis_rad_s",
               "omega_ves_rad_s", "omega_hat_rad_s", "omega_star_rad_s", "steering_wheel_angle_rad"]


def _csv(tmp_path, cols, name="log.csv"):
    p = tmp_path / name
    pd.DataFrame(cols).to_csv(p, index=False)
    return p


def test_canonical_csv_reads_unchanged(tmp_path, columns):
    log = L.read_log(_csv(tmp_path, columns))
    assert log.n_samples == columns["t_s"].size
    for c, v in columns.items():
        np.testing.assert_allclose(log[c], v, rtol=1e-15, atol=1e-15)
    assert log.dt_s == pytest.approx(0.01)
    assert log.warnings == ()


def test_simulator_timeseries_layout_is_a_valid_log(tmp_path, columns):
    cols = dict(columns)
    for extra in SIM_COLUMNS:
        cols.setdefault(extra, 0.01 * np.cos(cols["t_s"]))
    frame = pd.DataFrame(cols)[SIM_COLUMNS]
    p = tmp_path / "timeseries.csv"
    frame.to_csv(p, index=False)
    log = L.read_log(p)
    assert set(SIM_COLUMNS) <= set(log.columns)
    for c in SIM_COLUMNS:
        np.testing.assert_array_equal(log[c], frame[c].to_numpy())


def test_write_read_round_trip(tmp_path, columns):
    log = L.validate(columns)
    for name in ("out.csv", "out.parquet"):
        back = L.read_log(L.write_log(log, tmp_path / name))
        for c in columns:
            np.testing.assert_array_equal(back[c], log[c])


def test_column_map_converts_degrees_and_other_units(tmp_path, columns):
    raw = {
        "time_ms": columns["t_s"] * 1e3,
        "x_m": columns["x_m"],
        "lat_cm": columns["y_m"] * 100,
        "heading_deg": np.degrees(columns["psi_rad"]),
        "yawrate_deg_s": np.degrees(columns["yaw_rate_rad_s"]),
        "SWA_deg": np.degrees(columns["steering_wheel_angle_rad"]),
        "v_km_h": np.full(columns["t_s"].size, 70.0),
    }
    cmap = ("t_s=time_ms, y_m=lat_cm, psi_rad=heading_deg, yaw_rate_rad_s=yawrate_deg_s, "
            "steering_wheel_angle_rad=SWA_deg, speed_m_s=v_km_h")
    log = L.read_log(_csv(tmp_path, raw), cmap)
    for c in L.REQUIRED_COLUMNS:
        np.testing.assert_allclose(log[c], columns[c], rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(log["speed_m_s"], 70 / 3.6)
    assert "SWA_deg" in log.sources["steering_wheel_angle_rad"]


def test_explicit_unit_for_unsuffixed_source(tmp_path, columns):
    raw = dict(columns)
    raw["SWA"] = np.degrees(raw.pop("steering_wheel_angle_rad"))
    log = L.read_log(_csv(tmp_path, raw), {"steering_wheel_angle_rad": "SWA:deg"})
    np.testing.assert_allclose(log["steering_wheel_angle_rad"], columns["steering_wheel_angle_rad"])


def test_same_quantity_in_other_unit_is_found_and_recorded(tmp_path, columns):
    raw = dict(columns)
    raw["steering_wheel_angle_deg"] = np.degrees(raw.pop("steering_wheel_angle_rad"))
    log = L.read_log(_csv(tmp_path, raw))
    np.testing.assert_allclose(log["steering_wheel_angle_rad"], columns["steering_wheel_angle_rad"])
    assert log.sources["steering_wheel_angle_rad"].startswith("steering_wheel_angle_deg")


def test_unit_dimension_mismatch(tmp_path, columns):
    raw = dict(columns)
    raw["SWA_m"] = raw.pop("steering_wheel_angle_rad")
    with pytest.raises(ValueError, match="steering_wheel_angle_rad.*angle"):
        L.read_log(_csv(tmp_path, raw), "steering_wheel_angle_rad=SWA_m")


@pytest.mark.parametrize("spec, match", [("nonsense", "TARGET=SOURCE"), ("foo_m=x_m", "not a lab-log column"),
                                         ("x_m=nope_m", "'nope_m' not found")])
def test_bad_column_map(tmp_path, columns, spec, match):
    with pytest.raises(ValueError, match=match):
        L.read_log(_csv(tmp_path, columns), spec)


def test_missing_required_column_is_named(tmp_path, columns):
    raw = dict(columns)
    del raw["psi_rad"]
    with pytest.raises(ValueError, match="missing required column 'psi_rad'"):
        L.read_log(_csv(tmp_path, raw))


@pytest.mark.parametrize("value", [np.nan, np.inf, -np.inf])
def test_non_finite_value_names_column_and_row(tmp_path, columns, value):
    raw = dict(columns)
    raw["yaw_rate_rad_s"] = raw["yaw_rate_rad_s"].copy()
    raw["yaw_rate_rad_s"][[37, 80]] = value
    with pytest.raises(ValueError, match=r"'yaw_rate_rad_s'.*row 37\b"):
        L.read_log(_csv(tmp_path, raw))


def test_non_numeric_value_names_row(tmp_path, columns):
    frame = pd.DataFrame(columns).astype({"x_m": object})
    frame.loc[12, "x_m"] = "oops"
    p = tmp_path / "bad.csv"
    frame.to_csv(p, index=False)
    with pytest.raises(ValueError, match=r"'x_m', row 12\b"):
        L.read_log(p)


def test_duplicated_time(columns):
    columns["t_s"][21] = columns["t_s"][20]
    with pytest.raises(ValueError, match=r"'t_s'.*row 21\b.*duplicated"):
        L.validate(columns)


def test_decreasing_time(columns):
    columns["t_s"][300] = columns["t_s"][298]
    with pytest.raises(ValueError, match=r"'t_s'.*row 300\b.*decreases"):
        L.validate(columns)


def test_irregular_sampling_warns_with_amount_and_keeps_samples(columns):
    columns["t_s"] = columns["t_s"].copy()
    columns["t_s"][200:] += 0.004  # one interval of 14 ms instead of 10 ms
    with pytest.warns(UserWarning, match=r"irregular sampling.*row 200.*14 ms.*40\.0% off"):
        log = L.validate(columns)
    assert log.n_samples == 500 and not log.resampled
    np.testing.assert_array_equal(log["t_s"], columns["t_s"])


def test_resample_only_when_asked(columns):
    columns["t_s"] = columns["t_s"] * (1 + 0.3 * (np.arange(500) % 2) / 500)  # jittered
    with pytest.warns(UserWarning, match="resampled"):
        log = L.validate(columns, resample=True)
    assert log.resampled
    np.testing.assert_allclose(np.diff(log["t_s"]), log.dt_s, rtol=1e-9)
    assert log["t_s"][-1] <= columns["t_s"][-1] + 1e-12


def test_regular_float_jitter_does_not_warn(columns):
    columns["t_s"] = np.round(columns["t_s"], 6)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        L.validate(columns)


def test_too_short(columns):
    short = {k: v[:5] for k, v in columns.items()}
    with pytest.raises(ValueError, match="too short: 5 samples"):
        L.validate(short, min_samples=10)
    with pytest.raises(ValueError, match=r"too short: 4\.990 s"):
        L.validate(columns, min_duration_s=10.0)


def test_steering_in_degrees_passed_as_radians(columns):
    columns["steering_wheel_angle_rad"] = np.degrees(columns["steering_wheel_angle_rad"]) * 5
    first = int(np.flatnonzero(np.abs(columns["steering_wheel_angle_rad"]) > 20)[0])
    with pytest.raises(ValueError, match=rf"'steering_wheel_angle_rad', row {first}\b.*degrees"):
        L.validate(columns)


def test_yaw_rate_in_deg_s_passed_as_rad_s(columns):
    columns["yaw_rate_rad_s"] = np.degrees(columns["yaw_rate_rad_s"]) * 10
    with pytest.raises(ValueError, match="'yaw_rate_rad_s', row"):
        L.validate(columns)


def test_time_in_ms_passed_as_s(columns):
    columns["t_s"] = columns["t_s"] * 1e3
    with pytest.raises(ValueError, match="milliseconds"):
        L.validate(columns)


def test_wrapped_heading(columns):
    columns["psi_rad"] = columns["psi_rad"] + np.where(np.arange(500) >= 250, 2 * math.pi, 0)
    with pytest.raises(ValueError, match=r"'psi_rad', row 250\b.*unwrap"):
        L.validate(columns)


def test_mat_reader(tmp_path, columns):
    p = tmp_path / "log.mat"
    raw = dict(columns)
    raw["SWA_deg"] = np.degrees(raw.pop("steering_wheel_angle_rad"))[:, None]  # column vector
    scipy.io.savemat(p, raw)
    log = L.read_log(p, "steering_wheel_angle_rad=SWA_deg")
    np.testing.assert_allclose(log["steering_wheel_angle_rad"], columns["steering_wheel_angle_rad"])


def test_mat_matrix_variable_is_rejected(tmp_path, columns):
    p = tmp_path / "log.mat"
    scipy.io.savemat(p, {**columns, "M": np.ones((3, 4))})
    with pytest.raises(ValueError, match="'M' has shape"):
        L.read_log(p)


def test_parquet_reader(tmp_path, columns):
    p = tmp_path / "log.parquet"
    pd.DataFrame(columns).to_parquet(p)
    log = L.read_log(p)
    np.testing.assert_array_equal(log["x_m"], columns["x_m"])


def test_rate_hz_builds_time_only_when_asked(tmp_path, columns):
    raw = dict(columns)
    del raw["t_s"]
    with pytest.raises(ValueError, match="'t_s'"):
        L.read_log(_csv(tmp_path, raw))
    log = L.read_log(_csv(tmp_path, raw), rate_hz=100.0)
    np.testing.assert_allclose(log["t_s"], columns["t_s"])


def test_unknown_extension(tmp_path):
    p = tmp_path / "log.pkl"
    p.write_bytes(b"\x80\x04")
    with pytest.raises(ValueError, match="unsupported extension"):
        L.read_log(p)


def test_unit_parsing():
    assert L.unit_of("yaw_rate_deg_s") == "deg_s"
    assert L.unit_of("speed_m_s") == "m_s"
    assert L.unit_of("t_ms") == "ms"
    assert L.unit_of("alpha") is None
    assert L.conversion_factor("km_h", "speed_m_s") == pytest.approx(1 / 3.6)
    assert L.conversion_factor("deg_s", "yaw_rate_rad_s") == pytest.approx(math.pi / 180)


def test_synthetic_helper_is_consistent():
    c = synthetic_columns()
    assert np.allclose(np.gradient(c["psi_rad"], c["t_s"]), c["yaw_rate_rad_s"], atol=1e-3)


# ------------------------------------------------------------------ v7.3 .mat files and column-map files

def _write_mat73(path, variables, struct=None):
    """A MATLAB v7.3 file (HDF5 with MATLAB's 512-byte header) as MATLAB writes it: row vectors of doubles."""
    import h5py

    header = b"MATLAB 7.3 MAT-file, Platform: GLNXA64, Created on: Thu Jan  1 00:00:00 2026 HDF5 schema 1.00 ."
    header = header.ljust(116, b" ") + b"\x00" * 8 + b"\x00\x02" + b"IM"
    with h5py.File(path, "w", userblock_size=512) as h:
        grp = h if struct is None else h.create_group(struct)
        if struct is not None:
            grp.attrs["MATLAB_class"] = np.bytes_("struct")
        for k, v in variables.items():
            ds = grp.create_dataset(k, data=np.asarray(v, float).reshape(1, -1))
            ds.attrs["MATLAB_class"] = np.bytes_("double")
    with open(path, "r+b") as f:
        f.write(header.ljust(512, b"\x00"))


def _export_deg(columns):
    """The synthetic log as a simulator export in ms, degrees and deg/s with short names."""
    return {"time": columns["t_s"] * 1e3, "pos_x": columns["x_m"], "pos_y": columns["y_m"],
            "heading": np.degrees(columns["psi_rad"]), "yaw_rate": np.degrees(columns["yaw_rate_rad_s"]),
            "steering_angle": np.degrees(columns["steering_wheel_angle_rad"])}


def test_mat73_file_is_read(tmp_path, columns):
    p = tmp_path / "drive73.mat"
    _write_mat73(p, _export_deg(columns))
    with pytest.raises(NotImplementedError):  # scipy refuses it: this really is a v7.3 file
        scipy.io.loadmat(p)
    log = L.read_log(p, "preset:generic_deg")
    for c in ("t_s", "psi_rad", "steering_wheel_angle_rad", "yaw_rate_rad_s"):
        np.testing.assert_allclose(log[c], columns[c], rtol=1e-12, atol=1e-15)
    assert "x 0.001" in log.sources["t_s"]


def test_mat73_struct_fields(tmp_path, columns):
    p = tmp_path / "struct73.mat"
    _write_mat73(p, {k: v for k, v in columns.items()}, struct="run")
    cmap = {c: f"run.{c}" for c in columns}
    log = L.read_log(p, cmap)
    np.testing.assert_array_equal(log["x_m"], columns["x_m"])


def test_corrupt_mat_file_is_a_clear_error(tmp_path):
    p = tmp_path / "bad.mat"
    p.write_bytes(b"MATLAB 7.3 MAT-file".ljust(128, b" ") + b"not hdf5")
    with pytest.raises(ValueError, match="bad.mat"):
        L.read_log(p)


def test_column_map_file_toml_and_json(tmp_path, columns):
    import json

    raw = _export_deg(columns)
    raw.pop("time")
    csv = tmp_path / "export.csv"
    pd.DataFrame(raw).to_csv(csv, index=False)
    toml = tmp_path / "lab.toml"
    toml.write_text('description = "lab A"\nrate_hz = 100\n[columns]\nx_m = "pos_x:m"\ny_m = "pos_y"\n'
                    'psi_rad = "heading:deg"\nyaw_rate_rad_s = "yaw_rate:deg_s"\n'
                    'steering_wheel_angle_rad = "steering_angle:deg"\nspeed_m_s = "speed:km_h"\n')
    log = L.read_log(csv, str(toml))  # speed is optional: absent from this export, so not required
    np.testing.assert_allclose(log["psi_rad"], columns["psi_rad"], rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(log["t_s"], np.arange(log.n_samples) / 100)
    js = tmp_path / "lab.json"
    js.write_text(json.dumps({"columns": {"t_s": "pos_x:m"}}))
    with pytest.raises(ValueError, match="t_s"):  # a length as a time
        L.read_log(csv, str(js))


@pytest.mark.parametrize("text, match", [
    ("[columns]\nbogus = 'x'\n", "not a lab-log column"),
    ("colums = 1\n", "'columns' table"),
    ("rate_hz = -1\n[columns]\n", "rate_hz"),
    ("[columns\n", "cannot be parsed"),
    ("extra = 1\n[columns]\n", "unknown keys"),
])
def test_bad_column_map_file(tmp_path, text, match):
    f = tmp_path / "m.toml"
    f.write_text(text)
    with pytest.raises(ValueError, match=match):
        L.load_column_map(f)


def test_column_map_preset_unknown_and_wrong_units(tmp_path, columns):
    with pytest.raises(ValueError, match="preset 'nope'"):
        L.load_column_map("preset:nope")
    csv = tmp_path / "export.csv"
    pd.DataFrame(_export_deg(columns)).to_csv(csv, index=False)
    assert L.read_log(csv, "preset:generic_deg").n_samples == columns["t_s"].size
    wrong = tmp_path / "wrong.toml"  # the yaw rate is in deg/s but the map says radians: caught
    wrong.write_text('[columns]\nt_s = "time:ms"\nx_m = "pos_x"\ny_m = "pos_y"\npsi_rad = "heading:deg"\n'
                     'yaw_rate_rad_s = "yaw_rate:rad_s"\nsteering_wheel_angle_rad = "steering_angle:deg"\n')
    with pytest.raises(ValueError, match="yaw_rate_rad_s.*deg/s passed as rad/s"):
        L.read_log(csv, str(wrong))
