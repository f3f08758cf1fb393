"""Run streams: every run's numbers are those of Generator(PCG64(its SeedSequence)), however drawn."""
import numpy as np
import pytest
from numpy.random import MT19937, PCG64, Philox, SFC64, SeedSequence

from vvsteer.model import run_seeds
from vvsteer.model.engine.streams import (RunStreams, _pcg64_state_views, _pcg64_words, draw_noise, pcg64_seeded_state,
                                   run_generator)


def test_numba_fill_matches_numpy_generator():
    ss = SeedSequence(99)
    a, b = draw_noise(ss, 1000, 50)
    ref = run_generator(ss).standard_normal(1050)
    np.testing.assert_array_equal(np.concatenate([a, b]), ref)


def test_seeding_equals_numpy_pcg64():
    """PCG64's seeding from generate_state words, for 2000 SeedSequences (about half carry in each add)."""
    out = np.empty(4, np.uint64)
    seeds = (SeedSequence(7).spawn(1000) + run_seeds(2**100 + 3, 500, offset=10**6)
             + [SeedSequence(i) for i in range(500)])
    for ss in seeds:
        pcg64_seeded_state(ss.generate_state(8), out)
        assert tuple(int(w) for w in out) == _pcg64_words(PCG64(ss).state)


@pytest.mark.parametrize("fast", [True, False])
def test_run_streams_give_each_run_its_own_generator_numbers(fast):
    """A chunk's rows equal Generator(PCG64(ss)) for each run, whatever the container drew before."""
    streams = RunStreams()
    assert streams.fast  # numpy's PCG64 seeding and layout are recognised with the numpy tested here
    streams.fast = fast
    streams.rng.standard_normal(7)
    streams.rng.integers(0, 2, dtype=np.uint32)  # a pending 32-bit half in the container
    seeds = run_seeds(11, 5) + [SeedSequence(99)]
    a, b = np.full((8, 300), np.nan), np.full((8, 20), np.nan)
    streams.fill(seeds, a, b)
    for j, ss in enumerate(seeds):
        ref = run_generator(ss).standard_normal(320)
        np.testing.assert_array_equal(np.concatenate([a[j], b[j]]), ref)
    assert np.isnan(a[6:]).all() and np.isnan(b[6:]).all()  # rows beyond the runs are left alone


def test_run_streams_more_runs_than_preallocated():
    streams = RunStreams(max_runs=2)
    seeds = run_seeds(3, 5)
    a, b = np.empty((5, 10)), np.empty((5, 3))
    streams.fill(seeds, a, b)
    for j, ss in enumerate(seeds):
        np.testing.assert_array_equal(np.concatenate([a[j], b[j]]), run_generator(ss).standard_normal(13))


@pytest.mark.parametrize("bit_generator", [MT19937, Philox, SFC64])
def test_state_views_refuse_other_layouts(bit_generator):
    assert _pcg64_state_views(bit_generator(1)) is None


def test_seed_words_from_pool_equal_generate_state():
    """The compiled SeedSequence.generate_state(8), from the pool, for 2000 SeedSequences."""
    from vvsteer.model.engine.streams import seed_words_from_pool

    out = np.empty(8, np.uint32)
    seeds = (SeedSequence(8).spawn(1000) + run_seeds(2**100 + 5, 500, offset=10**6)
             + [SeedSequence(i) for i in range(500)])
    for ss in seeds:
        seed_words_from_pool(ss.pool, out)
        np.testing.assert_array_equal(out, ss.generate_state(8))


def test_inline_generator_equals_numpy_generator():
    """The compiled PCG64 and ziggurat: 64 runs' first 20 000 numbers each, among them about 2500 through the
    ziggurat's wedges and 90 through its tail, equal numpy's Generator(PCG64(ss)).standard_normal."""
    from vvsteer.model.engine.streams import _fill_runs_inline, _inline_matches_numpy

    assert _inline_matches_numpy()
    seeds = run_seeds(20261217, 48) + [SeedSequence(i) for i in range(16)]
    a, b = np.empty((64, 19_000)), np.empty((64, 1000))
    _fill_runs_inline(np.array([ss.pool for ss in seeds]), a, b, 64)
    for j, ss in enumerate(seeds):
        np.testing.assert_array_equal(np.concatenate([a[j], b[j]]), run_generator(ss).standard_normal(20_000))
    assert (np.abs(a) > 3.6541528853610087).sum() > 20  # numbers from the tail were among them


@pytest.mark.parametrize("path", ["inline", "container"])
def test_run_streams_paths_give_the_same_numbers(path):
    streams = RunStreams()
    assert streams.inline
    streams.inline = path == "inline"
    assert streams.path == path
    seeds = run_seeds(12, 40)
    a, b = np.empty((40, 700)), np.empty((40, 30))
    streams.fill(seeds, a, b)
    for j, ss in enumerate(seeds):
        np.testing.assert_array_equal(np.concatenate([a[j], b[j]]), run_generator(ss).standard_normal(730))
