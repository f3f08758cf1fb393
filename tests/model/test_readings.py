"""Readings of the model: runs past the step limit, course-referenced ω*, start states, persisting H."""
import math

import numpy as np
import pytest

from vvsteer.bench import plain_run
from vvsteer.model import SteeringConfig, prepare, run_seeds, simulate
from vvsteer.model import engine as E
from vvsteer.model.primitives import prediction_primitive
from vvsteer.model.simulator import LOCKSTEP_MIN_RUNS
from vvsteer.model.task import OMEGA_STAR_MODES, course_angle, course_direction, desired_yaw_rate, table_path

# ----------------------------------------------------------------------------- runs past the step limit
#: configurations whose runs oscillate (heading swinging towards ±90°) without leaving the 10 m band, so
#: that they reach the step limit n_max = 1.5·n_nominal + 200 before the end of the track
PAST_LIMIT = [SteeringConfig(driver="continuous", alpha=0.0, K_s=5.84),
              SteeringConfig(alpha=0.0, W_vis=0.2, K_s=10.0, k=5.0)]


@pytest.mark.parametrize("cfg", PAST_LIMIT, ids=["continuous", "intermittent"])
def test_run_past_step_limit_ends_as_diverged(cfg):
    """Such a run ends at n_max as diverged with finite costs (both kernels), never raising."""
    n_max = int(prepare(cfg).iprm[E.I_NMAX])
    one = simulate(cfg, 1, seed=0)  # scalar kernel
    many = simulate(cfg, LOCKSTEP_MIN_RUNS, seed=0)  # lock-step kernel
    scalar = simulate(cfg, LOCKSTEP_MIN_RUNS, seed=0, record=True)  # time series: scalar kernel
    for r in (one, many, scalar):
        assert r.diverged.all() and (r.n_samples == n_max).all()
        assert np.isfinite(r.J_path).all() and np.isfinite(r.J_steer).all() and np.isfinite(r.J_tot).all()
        assert (r.J_path <= cfg.max_lateral_error_m ** 2).all()
    assert one.J_tot[0] == many.J_tot[0]
    for name in ("J_path", "J_steer", "n_adjustments", "ssq_vis", "peak_yaw_rate_rad_s"):
        np.testing.assert_array_equal(getattr(many, name), getattr(scalar, name), err_msg=name)
    assert scalar.timeseries[0]["x_m"][-1] < cfg.track_length_m


# ----------------------------------------------------------------------------- both kernels, the plain loop
NEW_OPTIONS = [dict(omega_star_reference="course", sideslip=True),
               dict(omega_star_reference="course", sideslip=True, driver="continuous"),
               dict(omega_star_reference="course", sideslip=True, omega_star_mode="bearing"),
               dict(omega_star_reference="course", omega_star_mode="arc_small_angle"),
               dict(start_state="straight"), dict(start_state="apex"), dict(start_state="apex", driver="continuous"),
               dict(H_scaling="scaled_K_Gss_persist"), dict(H_scaling="scaled_K_Gss_persist", tau_s=0.02, K_s=1.5)]
_IDS = [",".join(f"{k}={v}" for k, v in kw.items()) for kw in NEW_OPTIONS]


@pytest.mark.parametrize("kw", NEW_OPTIONS, ids=_IDS)
def test_new_options_lockstep_equals_scalar_kernel(kw):
    c = SteeringConfig(**kw)
    assert prepare(c).lockstep
    n = 40
    per_run = {"alpha": np.linspace(0.2, 1.0, n), "K_s": np.linspace(1.5, 2.5, n)}
    fast = simulate(c, n, seed=11, **per_run)
    scalar = simulate(c, n, seed=11, record=True, **per_run)
    for name in ("J_path", "J_steer", "n_adjustments", "diverged", "n_samples", "ssq_vis", "peak_yaw_rate_rad_s"):
        np.testing.assert_array_equal(getattr(fast, name), getattr(scalar, name), err_msg=name)
    for (t1, a1), (t2, a2) in zip(fast.adjustments, scalar.adjustments):
        np.testing.assert_array_equal(a1, a2)


@pytest.mark.parametrize("kw", [kw for kw in NEW_OPTIONS if "tau_s" not in kw],
                         ids=[i for i, kw in zip(_IDS, NEW_OPTIONS) if "tau_s" not in kw])
def test_new_options_engine_equals_plain_loop(kw):
    c = SteeringConfig(**kw)
    seeds = run_seeds(2024, 2)
    r = simulate(c, seeds=seeds, record=True)
    for i, ss in enumerate(seeds):
        p = plain_run(c, ss)
        assert not r.diverged[i] and r.n_samples[i] == p["n_samples"]
        assert r.J_path[i] == pytest.approx(p["J_path"], rel=1e-10)
        assert r.J_steer[i] == pytest.approx(p["J_steer"], rel=1e-10)
        ts = r.timeseries[i]
        np.testing.assert_allclose(ts["steering_wheel_angle_rad"], p["delta"], atol=1e-12)
        np.testing.assert_allclose(ts["predicted_delta_rad"], p["predicted"], atol=1e-12)
        if c.driver == "intermittent":
            assert len(r.adjustments[i][0]) == len(p["adjustments"])


# ----------------------------------------------------------------------------- course-referenced ω*
@pytest.mark.parametrize("mode", sorted(OMEGA_STAR_MODES))
def test_course_omega_star_is_heading_omega_star_at_course_angle(mode):
    """χ = ψ + atan2(v_y, v) in place of ψ, in every ω* form; at v_y = 0 exactly the heading's ω*."""
    v, T_P, X, Y, y_t, m = 19.444, 1.8, 10.0, 0.4, 1.5, OMEGA_STAR_MODES[mode]
    for psi in (0.0, 0.12, -0.3):
        c, s = math.cos(psi), math.sin(psi)
        assert course_direction(c, s, v, 0.0) == (c, s)
        for v_y in (-0.8, 0.5):
            chi = psi + math.atan2(v_y, v)
            cc, sc = course_direction(c, s, v, v_y)
            assert (cc, sc) == pytest.approx((math.cos(chi), math.sin(chi)), abs=1e-15)
            assert course_angle(psi, v, v_y) == chi
            assert desired_yaw_rate(X, Y, course_angle(psi, v, v_y), cc, sc, y_t, v, T_P, m) == pytest.approx(
                desired_yaw_rate(X, Y, chi, math.cos(chi), math.sin(chi), y_t, v, T_P, m), rel=1e-12)


def test_course_reference_in_a_run():
    """With sideslip the course ω* is the arc tangent to the velocity; it equals the heading's while v_y = 0."""
    base = SteeringConfig(sideslip=True)
    heading = simulate(base, 1, seed=3, record=True)
    course = simulate(base.replace(omega_star_reference="course"), 1, seed=3, record=True)
    th, tc = heading.timeseries[0], course.timeseries[0]
    assert tc["v_y_m_s"][0] == 0.0 and tc["omega_star_rad_s"][0] == th["omega_star_rad_s"][0]  # same start state
    assert course.J_tot[0] != heading.J_tot[0]
    n = min(th["t_s"].size, tc["t_s"].size)
    assert np.abs(tc["omega_star_rad_s"][:n] - th["omega_star_rad_s"][:n]).max() > 1e-3
    # the recorded ω* is the arc through the preview point, tangent to χ = ψ + atan2(v_y, v)
    c = base
    v, T_P = c.speed_m_s, c.T_P_s
    chi = tc["psi_rad"] + np.arctan2(tc["v_y_m_s"], v)
    dxw = v * T_P
    dyw = c.path_amplitude_m * np.sin(np.pi * (tc["x_m"] + dxw) / c.cone_spacing_m) - tc["y_m"]
    dx, dy = np.cos(chi) * dxw + np.sin(chi) * dyw, -np.sin(chi) * dxw + np.cos(chi) * dyw
    np.testing.assert_allclose(tc["omega_star_rad_s"], 2 * v * dy / (dx ** 2 + dy ** 2), rtol=1e-9, atol=1e-12)
    # without sideslip v_y still evolves in the vehicle model, and course still differs from heading
    no_slip = simulate(SteeringConfig(omega_star_reference="course"), 1, seed=3)
    assert no_slip.J_tot[0] != simulate(SteeringConfig(), 1, seed=3).J_tot[0]


# ----------------------------------------------------------------------------- start states
@pytest.mark.parametrize("mode,state", [("tangent", (0.0, 0.0, math.atan(3.0 * math.pi / 62.5))),
                                        ("straight", (0.0, 0.0, 0.0)), ("apex", (31.25, 3.0, 0.0))])
def test_start_state_in_a_recorded_run(mode, state):
    """X0, Y0, ψ0 as stated, from rest (v_y = r = δ = 0); the run ends at the same X = n_cones·D."""
    c = SteeringConfig(start_state=mode)
    r = simulate(c, 1, seed=2, record=True)
    ts = r.timeseries[0]
    assert (ts["x_m"][0], ts["y_m"][0], ts["psi_rad"][0]) == pytest.approx(state, abs=1e-15)
    assert ts["v_y_m_s"][0] == ts["yaw_rate_rad_s"][0] == ts["steering_wheel_angle_rad"][0] == 0.0
    assert not r.diverged[0]
    step = c.speed_m_s * c.dt_s
    assert ts["x_m"][-1] < c.track_length_m <= ts["x_m"][-1] + step
    assert prepare(c).n_nominal == math.ceil((c.track_length_m - state[0]) / step)


def test_start_state_combinations():
    """"apex" needs the analytic slalom from x = 0; "straight" equals "tangent" where the path starts straight."""
    for kw in (dict(manoeuvre="lane_change"), dict(manoeuvre="curve"), dict(path_start="lead_in")):
        with pytest.raises(ValueError, match="start_state"):
            SteeringConfig(start_state="apex", **kw)
    x = np.linspace(0.0, 700.0, 200)
    with pytest.raises(ValueError, match="start_state"):
        simulate(SteeringConfig(start_state="apex"), 1, path=table_path(x, np.sin(x / 40.0), 600.0, "wavy"))
    for kw in (dict(manoeuvre="lane_change"), dict(path_start="lead_in")):
        a = simulate(SteeringConfig(**kw), 2, seed=1)
        b = simulate(SteeringConfig(start_state="straight", **kw), 2, seed=1)
        np.testing.assert_array_equal(a.J_tot, b.J_tot)
    with pytest.raises(ValueError, match="omega_star_reference"):
        SteeringConfig(omega_star_reference="velocity")
    with pytest.raises(ValueError, match="start_state"):
        SteeringConfig(start_state="apexes")


# ----------------------------------------------------------------------------- persisting prediction residual
def test_persisting_H_adds_the_residual_after_T_H():
    """"scaled_K_Gss_persist": the same run as "scaled_K_Gss" until T_H after the first adjustment, where
    P̂ gains ε̃₁·(1 − K·G_ss); over the whole run P̂ = Σ_j ε̃_j H(t − t_j) with H = 1 − K·G_ss after T_H."""
    K = 1.5
    base = SteeringConfig(H_scaling="scaled_K_Gss", K_s=K)
    persist = base.replace(H_scaling="scaled_K_Gss_persist")
    a, b = simulate(base, 1, seed=5, record=True), simulate(persist, 1, seed=5, record=True)
    ta, tb = a.timeseries[0], b.timeseries[0]
    G_ss = prepare(base).G_ss
    res = 1.0 - K * G_ss
    n_H = round(base.H_duration_s / base.dt_s)
    steps = [np.rint(t / base.dt_s).astype(int) for t, _ in (a.adjustments[0], b.adjustments[0])]
    first = steps[0][0] + n_H  # T_H after the first adjustment
    n = min(ta["t_s"].size, tb["t_s"].size)
    differ = np.flatnonzero(ta["predicted_delta_rad"][:n] != tb["predicted_delta_rad"][:n])
    assert differ[0] == first
    for name in E.SIGNALS:
        np.testing.assert_array_equal(ta[name][:first], tb[name][:first], err_msg=name)
    eps1 = a.adjustments[0][1][0]  # K_code = 1: the amplitude is ε̃
    assert tb["predicted_delta_rad"][first] - ta["predicted_delta_rad"][first] == pytest.approx(eps1 * res, rel=1e-9)
    # P̂ of each run from its adjustments: H on [0, T_H], then 0 (scaled_K_Gss) or 1 − K·G_ss (persist)
    for run, ts, idx, tail in ((a, ta, steps[0], 0.0), (b, tb, steps[1], res)):
        H = prediction_primitive(prepare(base).F, prepare(base).g, base.delta_T_s, base.dt_s, base.H_duration_s,
                                 scale=K * G_ss)
        H[-1] = tail
        n = ts["t_s"].size
        pred = np.zeros(n)
        for i0, amp in zip(idx, run.adjustments[0][1]):
            q = np.arange(n - i0)
            pred[i0:] += amp * np.where(q < H.size, H[np.minimum(q, H.size - 1)], tail)
        np.testing.assert_allclose(ts["predicted_delta_rad"], pred, atol=1e-12)
    assert abs(tb["predicted_delta_rad"][-1] - ta["predicted_delta_rad"][-1]) > 1e-3


def test_persisting_H_with_K_Gss_one_is_scaled_K_Gss():
    """At K·G_ss = 1 nothing persists: the same numbers as "scaled_K_Gss", in both kernels."""
    K = 1.0 / prepare(SteeringConfig()).G_ss
    base = SteeringConfig(H_scaling="scaled_K_Gss", K_s=K)
    assert K * prepare(base).G_ss == 1.0
    for record in (False, True):  # lock-step, scalar kernel
        a = simulate(base, LOCKSTEP_MIN_RUNS, seed=6, record=record)
        b = simulate(base.replace(H_scaling="scaled_K_Gss_persist"), LOCKSTEP_MIN_RUNS, seed=6, record=record)
        np.testing.assert_array_equal(a.J_tot, b.J_tot)
        np.testing.assert_array_equal(a.n_adjustments, b.n_adjustments)
    np.testing.assert_array_equal(a.timeseries[0]["predicted_delta_rad"], b.timeseries[0]["predicted_delta_rad"])


def test_persisting_H_primitive():
    prep = prepare(SteeringConfig())
    scaled = prediction_primitive(prep.F, prep.g, scale=1.3)
    kept = prediction_primitive(prep.F, prep.g, scale=1.3, persist=True)
    np.testing.assert_array_equal(scaled[:-1], kept[:-1])
    assert scaled[-1] == 0.0 and kept[-1] == pytest.approx(1.0 - 1.3, abs=1e-15)


def test_other_loops_follow_or_refuse_the_new_options():
    """The LQG driver starts at ``start_state``; the linear analyses refuse what they do not model."""
    from vvsteer.model.linear import driver_loop
    from vvsteer.model.lqg import LQGDriver
    from vvsteer.ocp.expected_cost import ExpectedCost
    from vvsteer.ocp.optimal_steering import optimal_steering

    ts = LQGDriver(SteeringConfig(start_state="apex")).simulate(n_runs=1, seed=1, record=True).timeseries[0]
    assert (ts["x_m"][0], ts["y_m"][0], ts["psi_rad"][0]) == (31.25, 3.0, 0.0)
    course = SteeringConfig(driver="continuous", omega_star_reference="course")
    for build in (lambda: driver_loop(course), lambda: ExpectedCost(course)):
        with pytest.raises(ValueError, match="omega_star_reference"):
            build()
    for build in (lambda: ExpectedCost(SteeringConfig(driver="continuous", start_state="apex")),
                  lambda: optimal_steering(SteeringConfig(start_state="straight"))):
        with pytest.raises(ValueError, match="start_state"):
            build()
