"""The driver registry: one list of drivers, each reachable as ``simulate(SteeringConfig(driver=...))``."""
import json

import numpy as np
import pytest

from vvsteer.model import SteeringConfig, simulate
from vvsteer.model.config import OPTIONS
from vvsteer.model.drivers import DRIVER_NAMES, DRIVERS, ENGINE_DRIVERS, get_driver, kernel_code
from vvsteer.model.lqg import LQGDriver, LQGOptions


def test_registry_is_the_config_choice_list():
    assert DRIVER_NAMES == ("intermittent", "continuous", "lqg")
    assert OPTIONS["driver"].choices == DRIVER_NAMES
    assert [kernel_code(n) for n in DRIVER_NAMES] == [0, 1, -1]
    assert ENGINE_DRIVERS == ("intermittent", "continuous")
    with pytest.raises(ValueError, match="human"):
        get_driver("human")
    for d in DRIVERS.values():
        assert (d.kernel_code is None) == (d.simulate is not None)


def test_lqg_reachable_as_driver_lqg_with_the_drivers_numbers():
    c = SteeringConfig(driver="lqg", perception="kalman")
    alphas = np.linspace(0.2, 1.2, 4)
    via_simulate = simulate(c, 4, seed=3, alpha=alphas, record=1)
    direct = LQGDriver(SteeringConfig(perception="kalman")).simulate(4, seed=3, alpha=alphas, record=1)
    assert via_simulate.config == c
    for name in ("J_path", "J_steer", "J_tot", "n_samples", "ssq_vis", "peak_yaw_rate_rad_s"):
        np.testing.assert_array_equal(getattr(via_simulate, name), getattr(direct, name), err_msg=name)
    np.testing.assert_array_equal(via_simulate.timeseries[0]["y_m"], direct.timeseries[0]["y_m"])
    # the options travel in the config
    short = simulate(c.replace(lqg=LQGOptions(preview_s=0.8)), 2, seed=3)
    assert not np.array_equal(short.J_path, via_simulate.J_path[:2])
    np.testing.assert_array_equal(short.J_path, LQGDriver(c, preview_s=0.8).simulate(2, seed=3).J_path)


def test_lqg_runs_are_batch_independent():
    """On the per-run streams, a run's numbers do not depend on the batch (here: across noise chunks)."""
    from vvsteer.model import run_seeds

    c = SteeringConfig(driver="lqg")
    batch = simulate(c, 40, seed=9)
    seeds = run_seeds(9, 40)
    for i in (0, 31, 32, 39):
        assert simulate(c, seeds=[seeds[i]]).J_tot[0] == batch.J_tot[i]


def test_lqg_refuses_what_it_does_not_model():
    with pytest.raises(ValueError, match="K_s"):
        simulate(SteeringConfig(driver="lqg"), 2, K_s=[1.0, 2.0])
    with pytest.raises(ValueError, match="path"):
        from vvsteer.model.task import slalom_path

        simulate(SteeringConfig(driver="lqg"), 1, path=slalom_path(3.0, 62.5, 4))
    from vvsteer.model import prepare, run_prepared, run_seeds, per_run_values

    c = SteeringConfig(driver="lqg")
    with pytest.raises(ValueError, match="no engine kernel"):
        run_prepared(prepare(c), run_seeds(0, 1), per_run_values(c, 1, {}))


def test_lqg_options_frozen_validated_hashable_json():
    o = LQGOptions(preview_s=6.0, delay_s=0.1)
    assert hash(o) == hash(LQGOptions(preview_s=6.0, delay_s=0.1))
    assert LQGOptions.from_json(o.to_json()) == o
    assert LQGOptions.from_dict(json.loads(json.dumps(o.to_dict()))) == o
    with pytest.raises(AttributeError):
        o.preview_s = 3.0  # type: ignore[misc]
    for bad, name in (({"preview_s": 0.0}, "preview_s"), ({"delay_s": -0.1}, "delay_s"),
                      ({"k_steer": float("nan")}, "k_steer"), ({"preview_s": True}, "preview_s")):
        with pytest.raises(ValueError, match=name):
            LQGOptions(**bad)
    with pytest.raises(ValueError, match="unknown LQG option"):
        LQGOptions.from_dict({"horizon": 3})
    with pytest.raises(ValueError, match="whole number"):
        LQGOptions(delay_s=0.015).resolve(SteeringConfig())
    r = LQGOptions().resolve(SteeringConfig())
    assert (r["delay_s"], r["k_steer"], r["n_delay"], r["n_preview"]) == (0.2, 0.1, 20, 1200)
    c = SteeringConfig(driver="lqg", lqg={"preview_s": 6.0})
    assert isinstance(c.lqg, LQGOptions) and SteeringConfig.from_json(c.to_json()) == c
    assert "lqg" not in SteeringConfig().to_dict()  # at its defaults the result files keep their old form
