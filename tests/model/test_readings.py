"""Readings of the model: runs past the step limit, course-referenced ω*, start states, persisting H."""
import math

import numpy as np
import pytest

from vvsteer.model import SteeringConfig, prepare, simulate
from vvsteer.model import engine as E
from vvsteer.model.simulator import LOCKSTEP_MIN_RUNS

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
