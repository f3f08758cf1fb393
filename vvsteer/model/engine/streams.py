"""Each run's random numbers: the standard normals of ``Generator(PCG64(SeedSequence))``, run by run.

A run draws one stream: its sensory block, then its motor block (``draw_noise``). ``RunStreams``
draws the same numbers for all runs of a chunk in one compiled call, ``_fill_runs_inline``: it derives
each run's ``SeedSequence.generate_state(8)`` words from the SeedSequence's entropy pool, seeds PCG64
from them as numpy does, and draws with a compiled copy of PCG64's step and output and of numba's
ziggurat for ``standard_normal`` (numba's own implementation of numpy's), with no call through the bit
generator's function pointers. Every part is checked against numpy when a ``RunStreams`` is built (the
words, the seeding, and 16 runs' first 4000 numbers); if a check fails (another numpy or numba), the
numbers come from one container ``Generator`` whose PCG64 state memory each run's state is written into,
and if numpy's state layout is not the expected one either, from numpy's public state setter: the same
numbers each time, drawn more slowly (docs/benchmarks.md).
"""
from __future__ import annotations

import ctypes
from functools import lru_cache

import llvmlite.ir as llvm_ir
import numpy as np
from numba import njit, types
from numba.extending import intrinsic
from numpy.random import Generator, PCG64, SeedSequence

__all__ = ["RunStreams", "draw_noise", "fill_standard_normal", "pcg64_seeded_state", "run_generator",
           "seed_words_from_pool"]

try:  # the ziggurat tables of numba's (and numpy's) standard normal
    from numba.np.random._constants import fi_double, ki_double, wi_double, ziggurat_nor_inv_r, ziggurat_nor_r
except ImportError:  # another numba: the compiled copy below is not used (RunStreams.inline is False)
    fi_double = ki_double = wi_double = np.zeros(256)
    ki_double = np.zeros(256, np.uint64)
    ziggurat_nor_inv_r = ziggurat_nor_r = 0.0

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


@intrinsic
def _mul_128(typingctx, a, b):
    """(high, low) 64-bit words of the 128-bit product of the uint64s a and b (one 64×64→128 multiply)."""
    def codegen(context, builder, sig, args):
        i128, i64 = llvm_ir.IntType(128), llvm_ir.IntType(64)
        prod = builder.mul(builder.zext(args[0], i128), builder.zext(args[1], i128))
        hi = builder.trunc(builder.lshr(prod, llvm_ir.Constant(i128, 64)), i64)
        return context.make_tuple(builder, sig.return_type, [hi, builder.trunc(prod, i64)])
    return types.UniTuple(types.uint64, 2)(types.uint64, types.uint64), codegen


@njit(cache=True, inline="always")
def _lcg_step(s_hi, s_lo, inc_hi, inc_lo):
    """One step of PCG's 128-bit LCG, state·MULT + inc mod 2¹²⁸, on (high, low) words."""
    hi, lo = _mul_128(s_lo, np.uint64(_MULT_LO))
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


_SIGNS = np.array([1.0, -1.0])
#: SeedSequence's constants for ``generate_state`` (numpy/random/bit_generator.pyx).
_INIT_B, _MULT_B, _XSHIFT = 0x8B51F9DD, 0x58F38DED, 16


@njit(cache=True)
def seed_words_from_pool(pool, out):
    """``SeedSequence.generate_state(out.size)`` (uint32) from the SeedSequence's entropy ``pool``."""
    m32 = np.uint64(0xFFFFFFFF)
    h = np.uint64(_INIT_B)
    for q in range(out.size):
        x = np.uint64(pool[q % pool.size]) ^ h
        h = (h * np.uint64(_MULT_B)) & m32
        x = (x * h) & m32
        x ^= x >> np.uint64(_XSHIFT)
        out[q] = np.uint32(x)


@njit(cache=True, inline="always")
def _pcg64_next64(lo, hi, inc_lo, inc_hi):
    """numpy's ``PCG64`` next 64-bit output (XSL-RR of the stepped state): (output, state lo, state hi)."""
    hi, lo = _lcg_step(hi, lo, inc_hi, inc_lo)
    x = hi ^ lo
    rot = hi >> np.uint64(58)
    return (x >> rot) | (x << ((np.uint64(64) - rot) & np.uint64(63))), lo, hi


@njit(cache=True, inline="always")
def _pcg64_next_double(lo, hi, inc_lo, inc_hi):
    """numpy's ``PCG64`` next double in [0, 1): (output, state lo, state hi)."""
    u, lo, hi = _pcg64_next64(lo, hi, inc_lo, inc_hi)
    return (u >> np.uint64(11)) * (1.0 / 9007199254740992.0), lo, hi


@njit(cache=True)
def _ziggurat_rest(lo, hi, inc_lo, inc_hi, idx, rabs, x):
    """The rest of a standard normal whose first draw fell outside rectangle ``idx`` of the ziggurat (about 1 in
    80): the tail (idx 0) or the wedge test, and when that rejects, new draws; numba's
    ``random_standard_normal`` step by step (see ``_pcg64_standard_normal``). (number, state lo, state hi)."""
    while 1:
        if idx == 0:
            while 1:
                d1, lo, hi = _pcg64_next_double(lo, hi, inc_lo, inc_hi)
                xx = -ziggurat_nor_inv_r * np.log1p(-d1)
                d2, lo, hi = _pcg64_next_double(lo, hi, inc_lo, inc_hi)
                yy = -np.log1p(-d2)
                if (yy + yy > xx * xx):
                    if ((rabs >> np.uint64(8)) & np.uint64(1)):
                        return -(ziggurat_nor_r + xx), lo, hi
                    else:
                        return ziggurat_nor_r + xx, lo, hi
        else:
            d, lo, hi = _pcg64_next_double(lo, hi, inc_lo, inc_hi)
            if (((fi_double[idx - 1] - fi_double[idx]) * d + fi_double[idx]) < np.exp(-0.5 * x * x)):
                return x, lo, hi
        x, rabs, idx, lo, hi = _ziggurat_draw(lo, hi, inc_lo, inc_hi)
        if rabs < ki_double[idx]:
            return x, lo, hi


@njit(cache=True, inline="always")
def _ziggurat_draw(lo, hi, inc_lo, inc_hi):
    """One 64-bit draw of the ziggurat: (x, rabs, rectangle idx, state lo, state hi); x is the number when
    rabs < ki[idx]."""
    r, lo, hi = _pcg64_next64(lo, hi, inc_lo, inc_hi)
    idx = r & np.uint64(0xff)
    r >>= np.uint64(8)
    # rabs < 2⁵² and the tables' ki < 2⁵², so this integer comparison agrees with numba's (in floats); the
    # sign as a factor ±1 (exact: x·(−1) is −x, also for 0) rather than a branch taken half the time
    rabs = (r >> np.uint64(1)) & np.uint64(0x000fffffffffffff)
    return rabs * wi_double[idx] * _SIGNS[r & np.uint64(1)], rabs, idx, lo, hi


@njit(cache=True, inline="always")
def _pcg64_standard_normal(lo, hi, inc_lo, inc_hi):
    """``Generator.standard_normal()`` of numpy: numba's ``random_standard_normal`` (the same ziggurat, tables
    and steps) on an inline PCG64 instead of the bit generator's function pointers. (number, state lo, hi)."""
    x, rabs, idx, lo, hi = _ziggurat_draw(lo, hi, inc_lo, inc_hi)
    if rabs < ki_double[idx]:
        return x, lo, hi
    return _ziggurat_rest(lo, hi, inc_lo, inc_hi, idx, rabs, x)


@njit(cache=True, inline="always")
def _fill_row_inline(row, lo, hi, inc_lo, inc_hi):
    """``row`` filled with the next standard normals of the PCG64 state (lo, hi); returns the new (lo, hi).
    Two numbers per turn of the loop (about 12 % faster than one)."""
    n = row.size
    q = 0
    while q + 1 < n:
        x0, lo, hi = _pcg64_standard_normal(lo, hi, inc_lo, inc_hi)
        x1, lo, hi = _pcg64_standard_normal(lo, hi, inc_lo, inc_hi)
        row[q] = x0
        row[q + 1] = x1
        q += 2
    if q < n:
        row[q], lo, hi = _pcg64_standard_normal(lo, hi, inc_lo, inc_hi)
    return lo, hi


@njit(cache=True)
def _fill_runs_inline(pools, out_a, out_b, m):
    """Rows 0 … m−1 of ``out_a``/``out_b``: the standard normals of ``Generator(PCG64(SeedSequence))`` for the
    SeedSequence whose entropy pool is ``pools[r]``, drawn by the compiled PCG64 and ziggurat above."""
    words = np.empty(8, np.uint32)
    st = np.empty(4, np.uint64)
    for r in range(m):
        seed_words_from_pool(pools[r], words)
        pcg64_seeded_state(words, st)
        lo, hi, inc_lo, inc_hi = st[0], st[1], st[2], st[3]
        lo, hi = _fill_row_inline(out_a[r], lo, hi, inc_lo, inc_hi)
        _fill_row_inline(out_b[r], lo, hi, inc_lo, inc_hi)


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


@lru_cache(maxsize=1)
def _inline_matches_numpy(n: int = 16, n_numbers: int = 4000) -> bool:
    """The compiled seed words and normals (``_fill_runs_inline``) equal numpy's for n test SeedSequences:
    ``generate_state(8)`` from the pool, and ``n_numbers`` numbers of ``Generator(PCG64(ss)).standard_normal``
    (each run about 50 through the ziggurat's wedges and one through its tail, on average)."""
    if not np.any(wi_double):
        return False
    seeds = SeedSequence(20261217).spawn(n // 2) + [SeedSequence(i) for i in range(n - n // 2)]
    words = np.empty(8, np.uint32)
    for ss in seeds:
        if ss.pool.size != 4:
            return False
        seed_words_from_pool(ss.pool, words)
        if not np.array_equal(words, ss.generate_state(8)):
            return False
    a, b = np.empty((n, n_numbers - 3)), np.empty((n, 3))
    _fill_runs_inline(np.array([ss.pool for ss in seeds]), a, b, n)
    return all(np.array_equal(np.concatenate([a[j], b[j]]), Generator(PCG64(ss)).standard_normal(n_numbers))
               for j, ss in enumerate(seeds))


class RunStreams:
    """Fills chunk rows with the runs' numbers: row j is what ``draw_noise(seeds[j], …)`` draws.

    ``inline``: the numbers come from the compiled PCG64 and ziggurat (``_fill_runs_inline``), checked against
    numpy's own on construction; otherwise from the container ``Generator`` (``fast``). ``fast`` is False when
    the seeding or the memory layout check fails; each run then gets the public ``bit_generator.state``
    setter, one by one (and ``inline`` is not used either).
    """

    def __init__(self, max_runs: int = 64):
        self.rng = Generator(PCG64(0))
        self._views = _pcg64_state_views(self.rng.bit_generator)
        self.fast = self._views is not None and _seeding_matches_numpy()
        self.inline = self.fast and _inline_matches_numpy()
        self._seed_words = np.empty((max_runs, 8), np.uint32)

    @property
    def path(self) -> str:
        """Which way ``fill`` draws: "inline", "container" or "public"."""
        return "public" if not self.fast else ("inline" if self.inline else "container")

    def fill(self, seeds, out_sense: np.ndarray, out_motor: np.ndarray) -> None:
        """Rows 0 … len(seeds)−1 of ``out_sense``, ``out_motor`` (2-D, each row contiguous) for ``seeds``."""
        if not self.fast:
            for j, ss in enumerate(seeds):
                self.rng.bit_generator.state = PCG64(ss).state
                fill_standard_normal(self.rng, out_sense[j], out_motor[j])
            return
        if self.inline:
            try:
                pools = np.array([ss.pool for ss in seeds], np.uint32)
            except (AttributeError, ValueError):  # not SeedSequences with the usual 4-word pool
                pools = None
            if pools is not None and pools.ndim == 2 and pools.shape[1] == 4:
                _fill_runs_inline(pools, out_sense, out_motor, len(seeds))
                return
        if len(seeds) > len(self._seed_words):
            self._seed_words = np.empty((len(seeds), 8), np.uint32)
        sw = self._seed_words
        for j, ss in enumerate(seeds):
            sw[j] = ss.generate_state(8)
        _fill_runs(self.rng, *self._views, sw, out_sense, out_motor, len(seeds))
