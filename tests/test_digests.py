"""Bit-identity guard: digests of simulated batches and of two studies' results, recorded before the
redesign of the package layout. A refactoring that changes any number changes a digest."""
import hashlib
import json

import numpy as np
import pytest

from vvsteer import model
from vvsteer.model import SteeringConfig

N = 64
ALPHAS = np.linspace(0.0, 1.5, N)

#: sha256 (first 16 hex digits) of each 64-run batch; see ``batch_digest``.
BATCHES = {
    "intermittent": "51248c60593ba78c",
    "continuous": "0fc24cc958eceba1",
    "intermittent_kalman": "b9ac063116f46a7a",
    "continuous_kalman": "e2e474c00ad4458a",
    "lqg": "6951886c4c024b5f",
    # recorded 2026-12-18, when arc_small_angle took ψ itself instead of atan2(sin ψ, cos ψ) of the
    # kernel's rotated cos/sin (docs/benchmarks.md, fifth session)
    "intermittent_small_angle": "1ee1276130523a97",
    "continuous_small_angle": "2ac2869aed4d6049",
}
#: sha256 of the numeric content of the quick reproduction's results.json and claims.
REPRODUCE_QUICK = "1d2144c29ae331cb"
#: sha256 of the rows of the quick Kalman study's results.json.
KALMAN_QUICK = "3848edb7b2085d39"


def _h(*parts) -> str:
    h = hashlib.sha256()
    for p in parts:
        h.update(np.ascontiguousarray(p).tobytes() if isinstance(p, np.ndarray) else p)
    return h.hexdigest()[:16]


def result_digest(r) -> str:
    arrays = [np.asarray(getattr(r, n), float) for n in (
        "J_path", "J_steer", "J_tot", "n_adjustments", "diverged", "n_samples", "peak_yaw_rate_rad_s",
        "ssq_vis", "ssq_ves", "sum_r2")]
    for ts in r.timeseries:
        arrays += [np.asarray(ts[k], float) for k in sorted(ts)]
    return _h(*arrays)


def batch(name):
    if name == "lqg":
        from vvsteer.model.lqg import LQGDriver

        return LQGDriver(SteeringConfig(perception="kalman")).simulate(N, seed=11, alpha=ALPHAS, record=2)
    driver, _, rest = name.partition("_")
    if rest == "small_angle":
        cfg = SteeringConfig(driver=driver, kinematics="small_angle", omega_star_mode="arc_small_angle")
    else:
        cfg = SteeringConfig(driver=driver, perception=rest or "cue_integration")
    return model.simulate(cfg, N, seed=11, alpha=ALPHAS, record=2)


def json_digest(obj) -> str:
    from vvsteer.io import json_ready

    return _h(json.dumps(json_ready(obj), sort_keys=True, allow_nan=True).encode())


def reproduce_digest() -> str:
    from vvsteer.comparisons.reproduce import ReproduceSettings, reproduce

    rep = reproduce(settings=ReproduceSettings.quick(), progress=False)
    keep = {k: v for k, v in rep.results.items() if k in ("initial", "continuous_initial", "studies", "casadi")}
    claims = [{k: c[k] for k in ("id", "verdict", "subtests", "measured") if k in c} for c in rep.claims]
    return json_digest({"results": keep, "claims": claims})


def kalman_digest() -> str:
    from vvsteer.comparisons.kalman_vs_cue import run_study

    rows = run_study(quick=True, progress=False).to_dict()["rows"]
    return json_digest([{k: v for k, v in r.items() if k != "time_s"} for r in rows])  # wall clock out


@pytest.mark.parametrize("name", sorted(BATCHES))
def test_batch_digest(name):
    assert result_digest(batch(name)) == BATCHES[name]


@pytest.mark.slow
def test_reproduce_quick_digest():
    assert reproduce_digest() == REPRODUCE_QUICK


@pytest.mark.slow
def test_kalman_study_digest():
    assert kalman_digest() == KALMAN_QUICK
