"""The slot table: constants generated from it, packing written from it, numba's cache keyed on it."""
import numpy as np
import pytest

from vvsteer.model import SteeringConfig, per_run_values, prepare
from vvsteer.model.config import PER_RUN
from vvsteer.model.engine import packing, slots


def test_constants_follow_the_table():
    assert [getattr(slots, c) for c, _ in slots.FLOAT_SLOTS] == list(range(slots.N_PRM))
    assert [getattr(slots, c) for c, _ in slots.INT_SLOTS] == list(range(slots.N_IPRM))
    assert [getattr(slots, c) for c in slots.OUTPUTS] == list(range(slots.N_OUT))
    assert [getattr(slots, c) for c in slots.LATERAL_SLOTS] == list(range(slots.N_LAT))
    assert slots.N_SIG == len(slots.SIGNALS)


def test_every_slot_source_is_known():
    """Each source is a per-run parameter, a derived quantity or a config field (None: the dispatcher's)."""
    c = SteeringConfig()
    for _, source in slots.FLOAT_SLOTS + slots.INT_SLOTS:
        assert (source is None or source in PER_RUN or source in packing.SHARED or source in packing.PER_RUN_DERIVED
                or source == "W_vis_used" or hasattr(c, source)), source


def test_packing_writes_the_per_run_values():
    c = SteeringConfig(noise_mode="density")
    prep = prepare(c)
    values = per_run_values(c, 3, {"alpha": [0.0, 0.5, 1.0], "T_P_s": [1.0, 1.5, 2.0], "vestibular_rescaling": True})
    prm, iprm, W_vis = packing.batch_params(prep, values)
    np.testing.assert_array_equal(prm[:, slots.P_ALPHA], [0.0, 0.5, 1.0])
    np.testing.assert_array_equal(prm[:, slots.P_TP], [1.0, 1.5, 2.0])
    np.testing.assert_array_equal(W_vis, [1.0, 0.5, 0.5])  # α = 0 under rescaling: vision only
    np.testing.assert_array_equal(prm[:, slots.P_WVES], 1.0 - W_vis)
    assert prm[0, slots.P_SIGVIS] == pytest.approx(c.sigma_vis_rad_s / np.sqrt(c.dt_s))
    np.testing.assert_array_equal(iprm[:, slots.I_RESCALE], 1)
    assert (prm[:, slots.P_DT] == c.dt_s).all() and (iprm[:, slots.I_NMAX] == prep.iprm[slots.I_NMAX]).all()
    assert prep.prm[slots.P_ALPHA] == 0.0  # the shared row leaves the per-run columns to batch_params


def test_numba_cache_of_the_kernels_is_keyed_on_the_table(monkeypatch):
    """The kernels' cache stamp holds the table's digest, so a changed table recompiles them."""
    from vvsteer.model.engine.lockstep import run_lockstep
    from vvsteer.model.engine.scalar import run_kernel

    assert slots.KERNEL_CACHE
    for kernel in (run_kernel, run_lockstep):
        locator = kernel._cache._impl.locator
        stamp = locator.get_source_stamp()
        assert stamp[1] == slots.TABLE_DIGEST
        monkeypatch.setattr(slots, "TABLE_DIGEST", "changed")
        assert locator.get_source_stamp() != stamp
        monkeypatch.undo()


def test_digest_covers_the_layout():
    import hashlib

    tables = (slots.FLOAT_SLOTS, slots.INT_SLOTS, slots.LATERAL_SLOTS, slots.OUTPUTS, slots.SIGNALS, slots.N_STEP_MAX)
    assert slots.TABLE_DIGEST == hashlib.sha256(repr(tables).encode()).hexdigest()[:16]
    swapped = (slots.FLOAT_SLOTS[1:2] + slots.FLOAT_SLOTS[:1] + slots.FLOAT_SLOTS[2:],) + tables[1:]
    assert hashlib.sha256(repr(swapped).encode()).hexdigest()[:16] != slots.TABLE_DIGEST
