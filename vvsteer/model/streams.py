"""Each run's random numbers: the standard normals of ``Generator(PCG64(SeedSequence))``, run by run.

A run draws one stream: its sensory block, then its motor block (``draw_noise``). ``RunStreams``
draws the same numbers for all runs of a chunk in one compiled call. It keeps one container
``Generator`` and writes each run's PCG64 state into it, which spares building and unboxing a
``Generator`` per run (about 13 µs of a run's 75, docs/benchmarks.md). The state is PCG64's own
seeding of the run's ``SeedSequence.generate_state`` words. Both the seeding and the state's memory
layout are checked against numpy's ``PCG64`` when a ``RunStreams`` is built. If either differs (another
numpy build or version), every run gets numpy's public path: the same numbers, drawn more slowly.
"""
from __future__ import annotations

import ctypes
from functools import lru_cache

import numpy as np
from numba import njit
from numpy.random import Generator, PCG64, SeedSequence

#: PCG's default 128-bit multiplier (O'Neill 2014), as numpy's PCG64 uses it: high and low 64 bits.
_MULT_HI, _MULT_LO = 0x2360ED051FC65DA4, 0x4385DF649FCCF645
_M64 = (1 << 64) - 1


def run_generator(ss: SeedSequence) -> Generator:
    """The run's numpy Generator (PCG64 seeded by the run's SeedSequence)."""
    return Generator(PCG64(ss))


@njit(cache=True)
def fill_standard_normal(rng, out_a, out_b):
    """Fill ``out_a`` then ``out_b`` with ``rng.standard_normal()`` draws, in order.

    numba's Generator reproduces numpy's numbers exactly (checked in the tests) and fills about
    three times as fast as ``Generator.standard_normal(out=…)`` here.
    """
    for i in range(out_a.size):
        out_a[i] = rng.standard_normal()
    for i in range(out_b.size):
        out_b[i] = rng.standard_normal()


def draw_noise(ss: SeedSequence, n_sense: int, n_motor: int, out_sense=None, out_motor=None):
    """The run's standard-normal numbers: first the sensory block, then the motor block, from one stream."""
    out_sense = np.empty(n_sense) if out_sense is None else out_sense
    out_motor = np.empty(n_motor) if out_motor is None else out_motor
    fill_standard_normal(run_generator(ss), out_sense, out_motor)
    return out_sense, out_motor


@njit(cache=True, inline="always")
def _mul_64(a, b):
    """(high, low) 64-bit words of the 128-bit product of the uint64s a and b."""
    m, s = np.uint64(0xFFFFFFFF), np.uint64(32)
    a0, a1, b0, b1 = a & m, a >> s, b & m, b >> s
    p00, p01, p10, p11 = a0 * b0, a0 * b1, a1 * b0, a1 * b1
    mid = (p00 >> s) + (p01 & m) + (p10 & m)
    return p11 + (p01 >> s) + (p10 >> s) + (mid >> s), (mid << s) | (p00 & m)


@njit(cache=True, inline="always")
def _lcg_step(s_hi, s_lo, inc_hi, inc_lo):
    """One step of PCG's 128-bit LCG, state·MULT + inc mod 2¹²⁸, on (high, low) words."""
    hi, lo = _mul_64(s_lo, np.uint64(_MULT_LO))
    hi = hi + s_lo * np.uint64(_MULT_HI) + s_hi * np.uint64(_MULT_LO)
    lo_sum = lo + inc_lo
    return hi + inc_hi + (np.uint64(1) if lo_sum < lo else np.uint64(0)), lo_sum


@njit(cache=True)
def pcg64_seeded_state(seed_words, out):
    """PCG64's state seeded from ``SeedSequence.generate_state(8)`` (uint32): (state lo, hi, inc lo, hi).

    The words pair up little-endian into four uint64 (``generate_state(4, np.uint64)``): initial
    state s = w0·2⁶⁴ + w1, stream i = w2·2⁶⁴ + w3. PCG's seeding sets inc = 2i + 1, steps from
    state 0, adds s and steps again.
    """
    s32 = np.uint64(32)
    w = np.empty(4, np.uint64)
    for q in range(4):
        w[q] = np.uint64(seed_words[2 * q]) | (np.uint64(seed_words[2 * q + 1]) << s32)
    inc_hi = (w[2] << np.uint64(1)) | (w[3] >> np.uint64(63))
    inc_lo = (w[3] << np.uint64(1)) | np.uint64(1)
    lo = inc_lo + w[1]  # state after the first step (= inc), plus s
    hi = inc_hi + w[0] + (np.uint64(1) if lo < inc_lo else np.uint64(0))
    hi, lo = _lcg_step(hi, lo, inc_hi, inc_lo)
    out[0], out[1], out[2], out[3] = lo, hi, inc_lo, inc_hi


@njit(cache=True)
def _fill_runs(rng, pcg_words, pcg_flags, seed_words, out_a, out_b, m):
    """Rows 0 … m−1 of ``out_a``/``out_b``: run r's numbers, PCG64 seeded from ``seed_words[r]``.

    ``pcg_words`` (state, increment) and ``pcg_flags`` (has_uint32, uinteger) alias the state
    memory of the container ``rng``'s PCG64.
    """
    for r in range(m):
        pcg64_seeded_state(seed_words[r], pcg_words)
        pcg_flags[:] = 0
        fill_standard_normal(rng, out_a[r], out_b[r])


def _pcg64_words(state: dict) -> tuple[int, int, int, int]:
    """A ``PCG64.state`` dict as four 64-bit words: state (low, high), increment (low, high)."""
    s, inc = state["state"]["state"], state["state"]["inc"]
    return s & _M64, s >> 64, inc & _M64, inc >> 64


def _pcg64_state_views(bit_generator: PCG64):
    """(words, flags): uint64[4] and uint32[2] arrays aliasing ``bit_generator``'s state memory.

    numpy's PCG64 keeps a struct {pointer to (state, increment) as 128-bit integers, has_uint32,
    uinteger} inside the Python object, at its ``ctypes.state_address``. Every address is checked to
    lie inside the object before it is read, and the contents must equal the public ``.state``;
    otherwise (another numpy build or version, another bit generator) None.
    """
    try:
        bit_generator.random_raw()  # nonzero state words
        Generator(bit_generator).integers(0, 2, dtype=np.uint32)  # leaves has_uint32 = 1, uinteger ≠ 0
        addr = int(bit_generator.ctypes.state_address)
        lo, hi = id(bit_generator), id(bit_generator) + type(bit_generator).__basicsize__
        if not (lo <= addr and addr + 16 <= hi):
            return None
        ptr = ctypes.c_void_p.from_address(addr).value
        if ptr is None or not (lo <= ptr and ptr + 32 <= hi):
            return None
        words = np.ctypeslib.as_array((ctypes.c_uint64 * 4).from_address(ptr))
        flags = np.ctypeslib.as_array((ctypes.c_uint32 * 2).from_address(addr + 8))
        st = bit_generator.state
        if (tuple(int(w) for w in words) != _pcg64_words(st)
                or (int(flags[0]), int(flags[1])) != (st["has_uint32"], st["uinteger"])):
            return None
        return words, flags
    except (AttributeError, KeyError, TypeError, ValueError):
        return None


@lru_cache(maxsize=1)
def _seeding_matches_numpy(n: int = 16) -> bool:
    """``pcg64_seeded_state`` equals numpy's PCG64 seeding for n test SeedSequences."""
    out = np.empty(4, np.uint64)
    for ss in SeedSequence(20261215).spawn(n):
        pcg64_seeded_state(ss.generate_state(8), out)
        if tuple(int(w) for w in out) != _pcg64_words(PCG64(ss).state):
            return False
    return True


class RunStreams:
    """Fills chunk rows with the runs' numbers: row j is what ``draw_noise(seeds[j], …)`` draws.

    ``fast`` is False when the seeding or the memory layout check fails; each run then gets the
    public ``bit_generator.state`` setter, one by one.
    """

    def __init__(self, max_runs: int = 64):
        self.rng = Generator(PCG64(0))
        self._views = _pcg64_state_views(self.rng.bit_generator)
        self.fast = self._views is not None and _seeding_matches_numpy()
        self._seed_words = np.empty((max_runs, 8), np.uint32)

    def fill(self, seeds, out_sense: np.ndarray, out_motor: np.ndarray) -> None:
        """Rows 0 … len(seeds)−1 of ``out_sense``, ``out_motor`` (2-D, each row contiguous) for ``seeds``."""
        if not self.fast:
            for j, ss in enumerate(seeds):
                self.rng.bit_generator.state = PCG64(ss).state
                fill_standard_normal(self.rng, out_sense[j], out_motor[j])
            return
        if len(seeds) > len(self._seed_words):
            self._seed_words = np.empty((len(seeds), 8), np.uint32)
        sw = self._seed_words
        for j, ss in enumerate(seeds):
            sw[j] = ss.generate_state(8)
        _fill_runs(self.rng, *self._views, sw, out_sense, out_motor, len(seeds))
