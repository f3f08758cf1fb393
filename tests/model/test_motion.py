"""Recorded platform motion as the vestibular stimulus (``vvsteer.model.motion``, ``simulate(..., motion=)``)."""
import numpy as np
import pytest

from vvsteer.model import SteeringConfig, simulate
from vvsteer.model.motion import RecordedMotion, cued_motion, motion_from_columns, read_motion

WASHOUT = {"kind": "washout", "washout_break_hz": 0.2, "washout_order": 2}
OTOLITH = dict(perception="kalman", kalman={"otolith": True},
               cueing={**WASHOUT, "lateral_break_hz": 0.3, "tilt": False})

CASES = {
    "intermittent_scaling": dict(alpha=0.6),
    "intermittent_washout": dict(cueing=WASHOUT, alpha=0.8),
    "continuous_washout": dict(driver="continuous", cueing=WASHOUT, alpha=0.5),
    "rescaling": dict(cueing=WASHOUT, alpha=0.5, vestibular_rescaling=True),
    "kalman_otolith": OTOLITH,
}


def _same_runs(a, b, nan_columns=()):
    for name in ("J_path", "J_steer", "J_tot", "n_adjustments", "n_samples", "diverged", "ssq_vis", "ssq_ves",
                 "sum_r2", "peak_yaw_rate_rad_s"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
    for (ta, aa), (tb, ab) in zip(a.adjustments, b.adjustments):
        np.testing.assert_array_equal(ta, tb)
        np.testing.assert_array_equal(aa, ab)
    assert len(a.timeseries) == len(b.timeseries) > 0
    for sa, sb in zip(a.timeseries, b.timeseries):
        assert sorted(sa) == sorted(sb)
        for k in sa:
            if k in nan_columns:
                assert np.isnan(sb[k]).all(), k
            else:
                np.testing.assert_array_equal(sa[k], sb[k], err_msg=k)


@pytest.mark.parametrize("name", sorted(CASES))
def test_recorded_builtin_cueing_equals_the_builtin_run(name):
    """The built-in cueing's own output, recorded and fed back, gives the built-in run bit for bit."""
    cfg = SteeringConfig(**CASES[name])
    built_in = simulate(cfg, 1, seed=5, record=1)
    motion = cued_motion(built_in.timeseries[0], cfg)
    assert motion.f_y_m_s2.any() == (name == "kalman_otolith")
    replay = simulate(cfg, 1, seed=5, record=1, motion=motion)
    _same_runs(built_in, replay)


def test_recording_is_open_loop_and_differs_from_the_builtin_cueing():
    """Another seed steers differently but reads the same recording, so it is not the built-in run;
    a recording of zero motion gives the α = 0 vestibular cue (noise only)."""
    cfg = SteeringConfig(cueing=WASHOUT, alpha=0.8)
    first = simulate(cfg, 1, seed=5, record=1)
    motion = cued_motion(first.timeseries[0], cfg)
    other = simulate(cfg, 1, seed=6, record=1, motion=motion)
    own = simulate(cfg, 1, seed=6, record=1)
    assert other.J_tot[0] != own.J_tot[0]
    still = RecordedMotion(motion.t_s, np.zeros(motion.n_samples), np.zeros(motion.n_samples))
    zero = simulate(cfg.replace(cueing=None), 1, seed=6, record=1, motion=still)
    at_zero = simulate(cfg.replace(cueing=None), 1, seed=6, record=1, alpha=0.0)
    np.testing.assert_array_equal(zero.timeseries[0]["omega_ves_rad_s"], at_zero.timeseries[0]["omega_ves_rad_s"])


def test_tilt_is_not_simulated_under_a_recording():
    cfg = SteeringConfig(**{**OTOLITH, "cueing": {**OTOLITH["cueing"], "tilt": True}})
    built_in = simulate(cfg, 1, seed=2, record=1)
    assert np.abs(built_in.timeseries[0]["tilt_rad"]).max() > 0
    replay = simulate(cfg, 1, seed=2, record=1, motion=cued_motion(built_in.timeseries[0], cfg))
    _same_runs(built_in, replay, nan_columns=("tilt_rad",))


def test_canal_dynamics_act_on_the_recording():
    """With canal dynamics S the recording goes through S (S(α W r) instead of α S(W r): equal to rounding)."""
    cfg = SteeringConfig(cueing=WASHOUT, alpha=0.8, kalman={"scc": True})
    built_in = simulate(cfg, 1, seed=5, record=1)
    replay = simulate(cfg, 1, seed=5, record=1, motion=cued_motion(built_in.timeseries[0], cfg))
    np.testing.assert_allclose(replay.timeseries[0]["omega_ves_rad_s"], built_in.timeseries[0]["omega_ves_rad_s"],
                               rtol=0, atol=1e-9)


def test_recorded_runs_use_the_scalar_kernel(monkeypatch):
    """The lock-step kernel does not read the recording (``slots.SCALAR_ONLY``): such batches go to the
    scalar kernel even when large; the normal path keeps the lock-step kernel."""
    import vvsteer.model.engine.dispatch as D
    from vvsteer.model.engine import slots

    assert "I_MOTION" in slots.SCALAR_ONLY and "O_MOTION_ENDED" in slots.SCALAR_ONLY
    from pathlib import Path

    src = Path(D.run_lockstep.py_func.__code__.co_filename).read_text()
    assert not any(name in src for name in slots.SCALAR_ONLY)
    calls = []
    real = D.run_lockstep
    monkeypatch.setattr(D, "run_lockstep", lambda *a: calls.append(a[2]) or real(*a))
    cfg = SteeringConfig()
    base = simulate(cfg, 1, seed=1, record=1)
    motion = cued_motion(base.timeseries[0], cfg)
    n = D.LOCKSTEP_MIN_RUNS
    with_motion = simulate(cfg, n, seed=1, motion=motion)
    assert calls == []
    plain = simulate(cfg, n, seed=1)
    assert calls == [n]
    assert with_motion.J_tot[0] == plain.J_tot[0]  # run 0 replays its own recording
    assert not np.array_equal(with_motion.J_tot, plain.J_tot)


def test_short_recordings_are_refused():
    cfg = SteeringConfig()
    base = simulate(cfg, 1, seed=1, record=1)
    m = cued_motion(base.timeseries[0], cfg)
    half = RecordedMotion(m.t_s[: m.n_samples // 2], m.yaw_rate_rad_s[: m.n_samples // 2])
    with pytest.raises(ValueError, match="at least .* steps"):
        simulate(cfg, 1, seed=1, motion=half)
    # long enough for a nominal run, but a slower (weaving) run goes on past its end
    cut = m.n_samples - 3
    short = RecordedMotion(m.t_s[:cut], m.yaw_rate_rad_s[:cut], m.f_y_m_s2[:cut])
    assert cut >= _nominal(cfg)
    with pytest.raises(ValueError, match="run 0 .* past the end of the recording"):
        simulate(cfg, 1, seed=1, motion=short)


def _nominal(cfg):
    from vvsteer.model import prepare

    return prepare(cfg).n_nominal


def test_otolith_channel_needs_the_lateral_force():
    cfg = SteeringConfig(**OTOLITH)
    m = RecordedMotion(np.arange(5000) * cfg.dt_s, np.zeros(5000))
    with pytest.raises(ValueError, match="f_y_m_s2"):
        simulate(cfg, 1, seed=1, motion=m)


def test_lqg_refuses_recorded_motion():
    m = RecordedMotion(np.arange(5000) * 0.01, np.zeros(5000))
    with pytest.raises(ValueError, match="driver='lqg'"):
        simulate(SteeringConfig(driver="lqg"), 1, motion=m)


def test_irregular_recordings_are_interpolated_onto_the_steps():
    t = np.array([0.0, 0.013, 0.021, 0.05])
    m = RecordedMotion(t, 2.0 * t, -t)
    yaw, fy = m.on_grid(0.01)
    np.testing.assert_allclose(yaw, 2.0 * np.arange(6) * 0.01)
    np.testing.assert_allclose(fy, -np.arange(6) * 0.01)
    regular = RecordedMotion(np.arange(4) * 0.01, [1.0, 2.0, 3.0, 4.0])
    np.testing.assert_array_equal(regular.on_grid(0.01)[0], [1.0, 2.0, 3.0, 4.0])


@pytest.mark.parametrize("suffix", [".csv", ".parquet", ".mat"])
def test_read_motion_maps_columns_and_converts_units(tmp_path, suffix):
    t = 10.0 + np.arange(50) * 0.01
    yaw_deg = 5.0 * np.sin(t)
    ay_g = 0.1 * np.cos(t)
    raw = {"time_ms": t * 1e3, "plat_yaw_deg_s": yaw_deg, "ay": ay_g}
    path = tmp_path / f"platform{suffix}"
    if suffix == ".mat":
        import scipy.io

        scipy.io.savemat(path, raw)
    else:
        import pandas as pd

        frame = pd.DataFrame(raw)
        frame.to_csv(path, index=False) if suffix == ".csv" else frame.to_parquet(path)
    m = read_motion(path, "t_s=time_ms,yaw_rate_rad_s=plat_yaw_deg_s,f_y_m_s2=ay:g")
    np.testing.assert_allclose(m.t_s, np.arange(50) * 0.01, atol=1e-9)  # from the first sample
    np.testing.assert_allclose(m.yaw_rate_rad_s, np.radians(yaw_deg))
    np.testing.assert_allclose(m.f_y_m_s2, ay_g * 9.80665)
    m2 = read_motion(path, {"t_s": "time_ms", "yaw_rate_rad_s": "plat_yaw_deg_s", "f_y_m_s2": "ay"},
                     units={"f_y_m_s2": "g"}, time_offset_s=10.01)
    np.testing.assert_allclose(m2.t_s, m.t_s - 0.01, atol=1e-9)  # the run starts at the second sample
    np.testing.assert_allclose(m2.on_grid(0.01)[0], m.yaw_rate_rad_s[1:], atol=1e-12)
    np.testing.assert_allclose(m2.f_y_m_s2, m.f_y_m_s2)


def test_canonical_and_suffixed_names_need_no_map():
    m = motion_from_columns({"t_s": [0.0, 0.01, 0.02], "yaw_rate_deg_s": [0.0, 1.0, 2.0], "f_y_g": [0, 0.1, 0.2]})
    np.testing.assert_allclose(m.yaw_rate_rad_s, np.radians([0.0, 1.0, 2.0]))
    np.testing.assert_allclose(m.f_y_m_s2, [0.0, 0.980665, 1.96133])
    m = motion_from_columns({"yaw_rate_rad_s": [0.0, 0.1, 0.2]}, rate_hz=100.0)
    np.testing.assert_allclose(m.t_s, [0.0, 0.01, 0.02])
    assert m.f_y_m_s2 is None


@pytest.mark.parametrize("raw, kw, message", [
    ({"t_s": [0, 0.01], "f_y_m_s2": [0, 0]}, {}, "missing recorded-motion column 'yaw_rate_rad_s'"),
    ({"t_s": [0, 0.01, 0.01], "yaw_rate_rad_s": [0, 0, 0]}, {}, r"'t_s'.*row 2: time does not increase"),
    ({"t_s": [0, 0.01, 0.02], "yaw_rate_rad_s": [0, np.nan, 0]}, {}, "'yaw_rate_rad_s'.*row 1.*not finite"),
    ({"t_s": [0, 0.01, 0.02], "yaw_rate_rad_s": [0, 10.0, 0]}, {}, r"row 1.*deg/s passed as rad/s"),
    ({"t_s": [0, 0.01, 0.02], "yaw_rate_rad_s": [0, 0, 0], "f_y_m_s2": [0, 0, 500.0]}, {}, "'f_y_m_s2', row 2"),
    ({"t_s": [0, 0.01], "yaw": [0, 0]}, {"columns": "yaw_rate_rad_s=nope"}, "source column 'nope' not found"),
    ({"t_s": [0, 0.01], "yaw": [0, 0]}, {"columns": "psi=yaw"}, "not a recorded-motion column"),
    ({"t_s": [0, 0.01], "yaw": [0, 0]}, {"columns": "yaw_rate_rad_s=yaw", "units": "yaw_rate_rad_s=m"},
     "needs a angular_rate"),
    ({"t_s": [0, 0.01], "yaw": [0, "x"]}, {"columns": "yaw_rate_rad_s=yaw"}, "row 1: value 'x' is not a number"),
    ({"t_s": [0.0], "yaw_rate_rad_s": [0.0]}, {}, "too short"),
])
def test_bad_recordings_name_the_column_and_row(raw, kw, message):
    with pytest.raises(ValueError, match=message):
        motion_from_columns({k: np.asarray(v, dtype=object if "x" in v else float) for k, v in raw.items()}, **kw)


def test_recording_after_the_start_is_refused():
    with pytest.raises(ValueError, match="starts at t = 0.5"):
        RecordedMotion([0.5, 0.6], [0.0, 0.0])


def test_missing_file():
    with pytest.raises(ValueError, match="does not exist"):
        read_motion("/nonexistent/platform.csv")


def test_simulate_cli_motion_flag(tmp_path, capsys):
    """``vvsteer simulate --motion FILE`` with a column map and units gives the API's recorded-motion run."""
    import json

    import pandas as pd

    from vvsteer.cli import main

    cfg = SteeringConfig(alpha=0.7)
    m = cued_motion(simulate(cfg, 1, seed=3, record=1).timeseries[0], cfg)
    m = RecordedMotion(m.t_s, m.yaw_rate_rad_s * 0.5, m.f_y_m_s2)  # not the built-in cueing any more
    path = tmp_path / "platform.csv"
    pd.DataFrame({"time_s": 100.0 + m.t_s, "yaw_deg_s": np.degrees(m.yaw_rate_rad_s)}).to_csv(path, index=False)
    out = tmp_path / "out"
    assert main(["simulate", "--alpha", "0.7", "--seed", "3", "--motion", str(path), "--motion-columns",
                 "t_s=time_s,yaw_rate_rad_s=yaw_deg_s", "--out", str(out)]) == 0
    got = json.loads((out / "results.json").read_text())["J_tot"]
    want = simulate(cfg, 1, seed=3, motion=read_motion(path, "t_s=time_s,yaw_rate_rad_s=yaw_deg_s")).J_tot[0]
    assert got == pytest.approx(want, rel=1e-12)
    assert got != pytest.approx(simulate(cfg, 1, seed=3).J_tot[0], rel=1e-6)
    assert main(["simulate", "--motion", str(path), "--out", str(tmp_path / "o2")]) == 2  # no time column
    assert "t_s" in capsys.readouterr().err
    assert main(["simulate", "--motion-units", "f_y_m_s2=g", "--out", str(tmp_path / "o3")]) == 2
    assert main(["simulate", "--motion", str(path), "--motion-columns", "t_s=time_s,yaw_rate_rad_s=yaw_deg_s",
                 "--mechanism", "A", "--out", str(tmp_path / "o4")]) == 2
