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
