"""Motion-cueing study: the casadi loop model, the distance measure, the optimum and the verdict."""
import json

import numpy as np
import pytest

from vvsteer.comparisons.cueing_loop import CueingLoop
from vvsteer.comparisons.motion_cueing import (distance_components, linear_config, optimise_cueing, run_study)
from vvsteer.model import SteeringConfig, simulate


@pytest.mark.parametrize("manoeuvre", ["slalom", "double_lane_change"])
def test_linear_loop_model_reproduces_the_engine(manoeuvre):
    lin = linear_config(SteeringConfig(), manoeuvre)
    loop = CueingLoop(lin, order=2)
    G, f_b = 0.6, 0.1
    e = loop.evaluate(G, f_b)
    cfg = lin.replace(alpha=G, cueing={"kind": "washout", "washout_break_hz": f_b, "washout_order": 2})
    quiet = simulate(cfg.replace(sigma_vis_rad_s=0.0, sigma_ves_rad_s=0.0), n_runs=1, record=True)
    d = quiet.timeseries[0]["steering_wheel_angle_rad"]
    assert len(d) == len(e["delta"])
    assert np.max(np.abs(d - e["delta"])) < 1e-10
    noisy = simulate(cfg, n_runs=100, seed=4)
    se = noisy.J_path.std() / 10
    assert abs(noisy.J_path.mean() - e["J_path"]) < 4 * se + 1e-4
    assert abs(noisy.J_steer.mean() - e["J_steer"]) < 0.03 * e["J_steer"]


def test_distance_components():
    ref = {"J_path": 2.0, "J_steer": 4.0, "trace": np.array([1.0, -1.0, 1.0, -1.0])}
    d = distance_components(3.0, 2.0, np.array([0.5, -0.5, 0.5, -0.5]), ref)
    assert d["dJ_path"] == pytest.approx(0.5) and d["dJ_steer"] == pytest.approx(-0.5)
    assert d["trace"] == pytest.approx(0.5)
    assert d["D"] == pytest.approx(np.sqrt(0.75))
    assert distance_components(2.0, 4.0, ref["trace"], ref)["D"] == 0.0


def test_unconstrained_optimum_is_full_motion():
    loop = CueingLoop(linear_config(SteeringConfig(), "lane_change"), order=2)
    opt = optimise_cueing(loop, yaw_limit_deg=90.0, starts=[(0.5, 0.1)])
    assert opt["found"]
    assert opt["gain"] == pytest.approx(1.0, abs=1e-3) and opt["break_hz"] < 1e-3
    assert opt["D"] < 1e-3


def test_small_study_and_its_verdict(tmp_path):
    res = run_study(manoeuvres=("double_lane_change",), gains=(0.4, 0.7, 1.0), breaks_hz=(0.0, 0.05, 0.3),
                    order=2, yaw_limit_deg=3.0, n_runs=3, n_confirm=4, seed=7,
                    front_limits_deg=(2.0,))
    m = "double_lane_change"
    for d in ("continuous", "intermittent"):
        g = res.grids[(m, d, "simulation")]
        assert g.D[-1, 0] == 0.0  # full motion against itself, same seeds
        assert np.all(np.isfinite(g.D))
    opt = res.optima[m]
    assert opt["washout"]["found"] and opt["pure_scaling"]["found"]
    assert opt["washout"]["envelope_deg"] <= 3.0 * (1 + 1e-4)
    # the washout search includes pure scaling, so it is never worse than the best pure scaling
    assert opt["washout"]["D"] <= opt["pure_scaling"]["D"] + 1e-6
    # the study's best setting beats pure scaling with the same gain, or the report says why not
    for d, v in res.verdicts[m].items():
        assert v["beats_same_gain_scaling"] or (v["why_not"] and len(v["why_not"]) > 40)
        if v["beats_same_gain_scaling"]:
            assert v["D_best"] < v["D_same_gain_scaling"]
    paths = res.save(tmp_path)
    data = json.loads(paths["results"].read_text())
    assert data["options"]["yaw_limit_deg"] == 3.0 and data["config"]["manoeuvre"] == "slalom"
    assert data["seeds"]["grid"]["root"] == 7
    table = paths["table"].read_text()
    assert "double_lane_change" in table and "Does the best setting beat" in table
    assert paths["heatmap_double_lane_change"].stat().st_size > 10000


def test_bad_study_input():
    with pytest.raises(ValueError, match="yaw_limit_deg"):
        run_study(manoeuvres=("lane_change",), yaw_limit_deg=0.0)
    with pytest.raises(ValueError, match="manoeuvre"):
        run_study(manoeuvres=("figure_eight",))
    with pytest.raises(ValueError, match="continuous"):
        CueingLoop(SteeringConfig(driver="intermittent"))


def test_washout_beats_envelope_matched_scaling_on_a_curve_but_not_on_the_double_lane_change():
    """Claim of docs/motion_cueing.md: washout pays off where the heading changes for good."""
    limit = 3.0
    curve = CueingLoop(linear_config(SteeringConfig(), "curve"), order=2)
    w = optimise_cueing(curve, limit, starts=[(0.3, 0.004)])
    s = optimise_cueing(curve, limit, starts=[(0.27, 0.0)], pure_scaling=True)
    assert w["found"] and s["found"] and w["break_hz"] > 1e-3
    assert w["D"] < 0.95 * s["D"]
    dlc = CueingLoop(linear_config(SteeringConfig(), "double_lane_change"), order=2)
    w = optimise_cueing(dlc, limit, starts=[(0.4, 0.02)])
    s = optimise_cueing(dlc, limit, starts=[(0.4, 0.0)], pure_scaling=True)
    assert w["D"] >= s["D"] - 0.02  # no washout does better than pure scaling here
