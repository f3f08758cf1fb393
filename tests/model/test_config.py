"""SteeringConfig: options declared once (validation, per-run values, CLI, lock-step support), typed sub-options."""
import argparse
import dataclasses
import json
import math

import numpy as np
import pytest

from vvsteer.model import config as C
from vvsteer.model.config import OPTIONS, PER_RUN, SteeringConfig, lockstep_supported, lockstep_unsupported
from vvsteer.model.cueing import CueingOptions
from vvsteer.model.kalman import KalmanOptions


def test_every_field_has_its_option():
    names = [f.name for f in dataclasses.fields(SteeringConfig)]
    assert list(OPTIONS) == names
    for o in OPTIONS.values():
        assert o.help and o.section and o.kind in ("number", "bool", "choice", "sub")
        if o.kind == "choice":
            assert getattr(SteeringConfig(), o.name) in o.choices


def test_per_run_order_and_bounds():
    assert PER_RUN == ("alpha", "W_vis", "K_s", "k", "T_P_s", "sigma_vis_rad_s", "sigma_ves_rad_s",
                       "vestibular_rescaling")
    v = C.per_run_values(SteeringConfig(), 3, {"alpha": [0.0, 0.5, 1.0], "vestibular_rescaling": True})
    assert list(v) == list(PER_RUN) and v["vestibular_rescaling"].dtype == bool
    np.testing.assert_array_equal(v["alpha"], [0.0, 0.5, 1.0])
    for name, bad, want in (("K_s", [1.0, 0.0], "> 0; run 1"), ("W_vis", [0.5, 1.5], "in [0, 1]; run 1"),
                            ("alpha", [-1.0, 1.0], ">= 0; run 0"), ("k", [np.inf, 1.0], "finite; run 0")):
        with pytest.raises(ValueError, match=rf"{name} must be {re_escape(want)}"):
            C.per_run_values(SteeringConfig(), 2, {name: bad})
    with pytest.raises(ValueError, match="unknown per-run parameter"):
        C.per_run_values(SteeringConfig(), 2, {"dt_s": 0.1})
    with pytest.raises(ValueError, match=re_escape("alpha has shape (3,); expected a scalar, shape (1,) or (n_runs,)=(2,)")):
        C.per_run_values(SteeringConfig(), 2, {"alpha": [1.0, 1.0, 1.0]})


def re_escape(text):
    import re

    return re.escape(text)


@pytest.mark.parametrize("changes, words", [
    ({"driver": "bus"}, ["driver='bus'", "expected one of"]),
    ({"sideslip": 1}, ["sideslip must be True or False", "got 1"]),
    ({"dt_s": 0.0}, ["dt_s must be > 0", "got 0.0"]),
    ({"alpha": -0.5}, ["alpha must be >= 0", "got -0.5"]),
    ({"W_vis": 1.5}, ["W_vis must be in [0, 1]", "got 1.5"]),
    ({"k": math.nan}, ["k must be finite"]),
    ({"K_s": "2"}, ["K_s must be a number", "'2'"]),
    ({"n_cones": 2.5}, ["n_cones must be a whole number", "2.5"]),
    ({"tau_s": 0.015}, ["dt_s=0.01 must divide tau_s=0.015"]),
    ({"start_state": "apex", "manoeuvre": "curve"}, ["start_state='apex'"]),
])
def test_validation_names_field_expected_and_given(changes, words):
    with pytest.raises(ValueError) as err:
        SteeringConfig(**changes)
    for w in words:
        assert w in str(err.value)


def test_k_steer_none_and_defaults_valid():
    assert SteeringConfig(k_steer=None).k_steer_effective == 10.0
    assert SteeringConfig(k_steer=0.5).k_steer_effective == 0.5
    with pytest.raises(ValueError, match="k_steer must be >= 0"):
        SteeringConfig(k_steer=-1.0)


def test_frozen_hashable_and_sub_options_typed():
    c = SteeringConfig(kalman={"sigma_u_deg": 0.3, "delays": {"vis_s": 0.1}}, cueing={"washout_break_hz": 0.1})
    assert isinstance(c.kalman, KalmanOptions) and isinstance(c.cueing, CueingOptions)
    assert c.kalman.sigma_u_deg == 0.3 and c.kalman.delay_s == {"vis_s": 0.1, "ves_s": 0.0}
    assert c.cueing.kind == "washout" and c.cueing.yaw_filter
    assert hash(SteeringConfig()) == hash(SteeringConfig())
    assert {c, c.replace()} == {c}
    with pytest.raises(dataclasses.FrozenInstanceError):
        c.kalman.sigma_u_deg = 2.0
    with pytest.raises(TypeError):
        c.kalman["sigma_u_deg"] = 2.0
    with pytest.raises(ValueError, match=r"unknown kalman option\(s\) \['bogus'\]; known: \["):
        SteeringConfig(kalman={"bogus": 1})
    with pytest.raises(ValueError, match="cueing kind='nope'"):
        SteeringConfig(cueing={"kind": "nope"})
    with pytest.raises(ValueError, match="kalman backend must be"):
        KalmanOptions(backend="torch")
    with pytest.raises(ValueError, match="washout_order must be 1, 2 or 3"):
        CueingOptions(kind="washout", washout_order=4)


def test_to_dict_keeps_the_options_as_given_and_round_trips():
    given = {"kalman": {"sigma_u_deg": 1.0, "scc": True, "delays": {"ves_s": 0.05}},
             "cueing": {"washout_break_hz": 0.1, "washout_order": 1}}
    c = SteeringConfig(perception="kalman", **given)
    d = c.to_dict()
    assert d["kalman"] == given["kalman"] and d["cueing"] == given["cueing"]  # not filled with defaults
    assert SteeringConfig().to_dict()["kalman"] == {} and SteeringConfig().to_dict()["cueing"] == {}
    back = SteeringConfig.from_json(c.to_json())
    assert back == c and hash(back) == hash(c)
    assert json.loads(c.to_json())["kalman"]["delays"] == {"ves_s": 0.05}
    assert c.kalman.canal_dynamics == "sensory_dynamics" and c.kalman["scc"] is True


def test_dict_compatibility_of_sub_options():
    c = SteeringConfig(kalman={"sigma_u_deg": 3.0}, cueing={"kind": "scaling"})
    assert c.kalman == {"sigma_u_deg": 3.0} and dict(c.kalman) == {"sigma_u_deg": 3.0}
    assert {**c.kalman, "otolith": True} == {"sigma_u_deg": 3.0, "otolith": True}
    assert "sigma_u_deg" in c.kalman and "scc" not in c.kalman and not c.kalman.get("scc")
    assert c.kalman["backend"] == "numpy"  # item access gives defaults too
    assert bool(c.cueing) and not c.cueing.active and not bool(SteeringConfig().cueing)
    assert SteeringConfig(cueing={"lateral_gain": 0.5}).cueing.active
    with pytest.raises(KeyError, match="unknown kalman option"):
        c.kalman["nope"]


def _structural_lockstep(c):
    """The lock-step kernel's former eligibility: cue integration, no vestibular filter, engine driver."""
    from vvsteer.model.cueing import vestibular_channel

    has_filter = (c.cueing or c.kalman.get("scc")) and vestibular_channel(c)[0].shape[0] > 0
    return c.perception == "cue_integration" and not has_filter and c.driver in ("intermittent", "continuous")


@pytest.mark.parametrize("changes", [
    {}, {"driver": "continuous"}, {"perception": "kalman"}, {"cueing": {"kind": "scaling"}},
    {"cueing": {"kind": "washout", "washout_break_hz": 0.0}}, {"cueing": {"washout_break_hz": 0.1}},
    {"kalman": {"scc": True}}, {"kalman": {"sigma_u_deg": 2.0}}, {"cueing": {"lateral_gain": 0.5}},
    {"driver": "lqg", "perception": "kalman"}, {"tau_s": 0.1, "sigma_n": 0.1, "omega_star_noise": True}])
def test_lockstep_support_from_the_metadata(changes):
    c = SteeringConfig(**changes)
    assert lockstep_supported(c) == _structural_lockstep(c)
    assert lockstep_supported(c) == (lockstep_unsupported(c) == [])


def test_lockstep_unsupported_names_the_options():
    c = SteeringConfig(perception="kalman", cueing={"washout_break_hz": 0.1})
    assert lockstep_unsupported(c) == ["perception='kalman'", "cueing={'washout_break_hz': 0.1}"]


def test_cli_arguments_from_the_options():
    from vvsteer.cli.options import add_config_arguments, config_changes

    p = argparse.ArgumentParser()
    added = add_config_arguments(p)
    assert "kalman" not in added and "cueing" not in added
    assert set(added) == {o.name for o in OPTIONS.values() if o.flags}
    args = p.parse_args(["--model", "continuous", "--sigma-ves-deg-s", "2", "--K", "1.5", "--k", "400",
                         "--w-vis", "0.3", "--sideslip", "--n-cones", "4", "--manoeuvre", "curve"])
    ch = config_changes(args)
    assert ch == {"driver": "continuous", "sigma_ves_rad_s": 2 * C.DEG, "K_s": 1.5, "k": 400.0, "W_vis": 0.3,
                  "sideslip": True, "n_cones": 4, "manoeuvre": "curve"}
    assert config_changes(p.parse_args([])) == {}
    with pytest.raises(SystemExit):
        p.parse_args(["--perception", "bayes"])
