"""Running a prepared batch: noise blocks and their retries, buffers, chunks, the choice of kernel.

``run_prepared`` simulates the runs chunk by chunk (``CHUNK`` runs per kernel call). Each run draws
its numbers from its own stream (``streams.RunStreams``): a sensory block, then a motor block. A run
that uses up a block is repeated with the next, longer tier of blocks (``noise_block_tiers``), which
begins with the same numbers, so a run gives the same numbers in any batch. Chunks of at least
``LOCKSTEP_MIN_RUNS`` runs whose options the lock-step kernel covers (``Prepared.lockstep``) go
through ``lockstep.run_lockstep``, the rest through ``scalar.run_kernel``; both give the same numbers.

**Recorded motion.** ``with_motion`` (or ``run_prepared(..., motion=...)``) makes the runs take a
recorded platform yaw rate and lateral specific force (``vvsteer.model.motion.RecordedMotion``) as
their vestibular stimulus instead of the built-in cueing's. The recording is indexed by the step
(step i reads the sample at t = iΔt, resampled onto that grid when needed), whatever the driver
steers in the run, so it is open-loop: the same recording can drive any number of runs and be
compared with the built-in cueing. Such runs always go through the scalar kernel (``slots.SCALAR_ONLY``).
A recording shorter than the nominal run is refused before any run; a run that goes on past its end
(e.g. one that weaves and takes longer) makes ``run_prepared`` refuse the batch, naming the run.
"""
from __future__ import annotations

import dataclasses
import math
import threading
from functools import lru_cache

import numpy as np
from numpy.random import SeedSequence

from ..costs import J_tot
from ..result import SimulationResult
from . import slots as E
from .lockstep import CHUNK, run_lockstep
from .packing import NO_ESTIMATOR, Prepared, batch_params, estimator_for, scaled_H
from .scalar import row_prefixes, run_kernel
from .streams import RunStreams

__all__ = ["CHUNK", "LOCKSTEP_MIN_RUNS", "MOTOR_BLOCK", "MOTOR_BLOCK_STEPS", "MOTOR_FIRST", "ChunkBuffers",
           "STEPS_PER_ADJUSTMENT", "block_steps", "expected_adjustments", "fill_chunk", "motor_block_size",
           "noise_block_sizes", "noise_block_tiers", "run_chunk", "run_prepared", "seed_record", "with_motion"]


def seed_record(ss: SeedSequence) -> dict:
    """A run's SeedSequence as JSON-ready ``{"entropy", "spawn_key"}``."""
    return {"entropy": int(ss.entropy) if isinstance(ss.entropy, int) else list(ss.entropy),
            "spawn_key": list(ss.spawn_key)}


#: Motor numbers per intermittent run (one per adjustment) for each started MOTOR_BLOCK_STEPS steps of
#: its nominal length: the default driver makes about 120 adjustments on the 10-cone slalom (3 290 steps),
#: 180 at k = 500, 260 at k = 1000 and 470 at k = 2000. A run that needs more is repeated with the
#: large blocks (``noise_block_sizes(..., extra=True)``).
MOTOR_BLOCK = 512
MOTOR_BLOCK_STEPS = 4096
#: Motor numbers drawn at first (per MOTOR_BLOCK_STEPS steps, as MOTOR_BLOCK): the first ones of the run's
#: motor block. A run that makes more adjustments is repeated with the whole block, which gives it the
#: same numbers it would have had; so does drawing the whole block at once, which ``run_prepared`` does for
#: runs expected to need it (``expected_adjustments``) and for the rest of a batch whose first chunks
#: mostly needed it.
MOTOR_FIRST = 256


#: Steps per intermittent adjustment of the default driver on the slalom (about 120 in 3215 steps at k = 300).
STEPS_PER_ADJUSTMENT = 26.0


def expected_adjustments(n_steps, k):
    """Rough adjustments of an intermittent run of ``n_steps`` steps at accumulator gain k (1/s):
    n_steps/26 · max(1, k/300)^0.7 (measured 122, 258 and 473 at k = 300, 1000 and 2000 on the slalom)."""
    return n_steps / STEPS_PER_ADJUSTMENT * np.maximum(1.0, np.asarray(k, float) / 300.0) ** 0.7


def motor_block_size(n_steps: int) -> int:
    """Motor numbers of a run of ``n_steps`` nominal steps: MOTOR_BLOCK per started MOTOR_BLOCK_STEPS."""
    return MOTOR_BLOCK * max(1, -(-n_steps // MOTOR_BLOCK_STEPS))


#: Steps a run's blocks hold beyond its nominal length n_nominal (the steps at full speed straight along
#: the track): at least 64, and 1.5 % of n_nominal. A run takes longer than n_nominal by about the mean
#: of 1 − cos ψ along it, 0.33 % on the default slalom (11 steps of 3 215; 83 over 80 cones), so a long run
#: would otherwise outlast its blocks and be simulated again with the large ones.
BLOCK_SLACK_STEPS, BLOCK_SLACK_FRACTION = 64, 0.015


def block_steps(n_nominal: int) -> int:
    """Steps of a run's nominal noise blocks: n_nominal + max(BLOCK_SLACK_STEPS, ⌈1.5 % n_nominal⌉)."""
    return n_nominal + max(BLOCK_SLACK_STEPS, math.ceil(BLOCK_SLACK_FRACTION * n_nominal))


def noise_block_sizes(prep, extra: bool = False) -> tuple[int, int]:
    """(sensory, motor) numbers of a run's stream: enough for a nominal run, or (``extra``) for the longest.

    The continuous driver has no motor noise; it still gets one motor number (never used).
    """
    c = prep.config
    per_step = 2 + int(c.omega_star_noise) + int(c.sigma_n > 0) + int(prep.lat_prm[E.L_ON] != 0)
    n_steps = int(prep.iprm[E.I_NMAX]) if extra else block_steps(prep.n_nominal)
    if c.driver == "continuous":
        return per_step * n_steps, 1
    return per_step * n_steps, (n_steps if extra else motor_block_size(n_steps))


def noise_block_tiers(prep) -> list[tuple[int, int]]:
    """The block sizes a run is tried with in turn, each a prefix-preserving extension of the one before
    (same sensory block, longer motor block) until the last, ``noise_block_sizes(prep, extra=True)``.

    The last tier holds the numbers of a run of the step limit n_max, so no run exhausts it: a run that
    reaches n_max ends there as diverged (its sensory buffer gets ``E.N_STEP_MAX`` more slots, never
    drawn nor read, so that the kernels' check for the next step's numbers passes up to n_max).
    """
    s, m = noise_block_sizes(prep)
    first = MOTOR_FIRST * (m // MOTOR_BLOCK)
    tiers = [(s, first), (s, m)] if 0 < first < m else [(s, m)]
    return tiers + [noise_block_sizes(prep, extra=True)]


#: Fewest runs a chunk sends through the lock-step kernel, which always steps all CHUNK rows; the scalar
#: kernel is faster below this (measured on the AMD EPYC host, 2026-12-17: the lock-step chunk costs as much
#: as about 11 intermittent or 9 continuous runs in the scalar kernel). Both give the same numbers.
LOCKSTEP_MIN_RUNS = 12


class ChunkBuffers:
    """Kernel inputs and outputs of one chunk, allocated once per batch and reused chunk after chunk."""

    def __init__(self, prep: Prepared, blocks, rows: int = CHUNK):
        L, n_max = rows, int(prep.iprm[E.I_NMAX])
        self.blocks = blocks
        # blocks for the longest run: slack slots, left unused (see noise_block_tiers)
        pad = E.N_STEP_MAX if blocks[0] >= noise_block_sizes(prep, extra=True)[0] else 0
        self.prm = np.tile(prep.prm, (L, 1))
        self.iprm = np.tile(prep.iprm, (L, 1))
        self.H = np.tile(prep.H_normalised, (L, 1))
        self.out = np.zeros((L, E.N_OUT))
        # the large buffers (a few MB): those of this size a batch of this thread ``release``d, if
        # any; every row a chunk uses is overwritten before it is read
        self._key = (L, blocks, n_max, pad)
        spare = _spare_buffers().pop(self._key, None)
        if spare is None:
            spare = (np.zeros((L, blocks[0] + pad)), np.zeros((L, blocks[1])), np.empty((L, n_max)),
                     np.empty((L, n_max)), RunStreams())
        self.noise_s, self.noise_m, self.adj_t, self.adj_amp, self.streams = spare
        self.noise_s_drawn = self.noise_s[:, :blocks[0]]  # the part filled from the runs' streams

    def release(self) -> None:
        """Hand the large buffers to the thread's next batch (do not use this object afterwards)."""
        pool = _spare_buffers()
        pool[self._key] = (self.noise_s, self.noise_m, self.adj_t, self.adj_amp, self.streams)
        while len(pool) > _SPARE_SIZES:
            del pool[next(iter(pool))]  # the longest unused


_spare = threading.local()
_SPARE_SIZES = 4  # buffer sizes kept per thread (about 4 MB each)


def _spare_buffers() -> dict:
    """This thread's released large buffers, by size."""
    if not hasattr(_spare, "pool"):
        _spare.pool = {}
    return _spare.pool


def fill_chunk(prep: Prepared, seeds, values: dict, idx: list, n_rec: int, buf: ChunkBuffers, batch):
    """Kernel inputs of the runs ``idx`` into ``buf``: parameter rows, H, noise; returns the recorded rows."""
    m = len(idx)
    buf.prm[:m], buf.iprm[:m] = batch[0][idx], batch[1][idx]
    buf.prm[m:], buf.iprm[m:] = buf.prm[0], buf.iprm[0]  # the lock-step kernel also steps unused rows
    if prep.config.H_scaling != "normalised":
        for j, i in enumerate(idx):
            buf.H[j] = scaled_H(prep, float(values["K_s"][i]))
    record_rows = np.asarray(idx) < n_rec
    buf.iprm[:m, E.I_RECORD] = record_rows
    buf.streams.fill([seeds[i] for i in idx], buf.noise_s_drawn, buf.noise_m)
    buf.out[:] = 0.0
    return record_rows


@lru_cache(maxsize=64)
def _no_estimators(m: int) -> tuple:
    """The scalar kernel's estimator inputs for m runs without an estimator, and its (unwritten) record
    array: built once per m (zero-size or never written arrays)."""
    est = tuple(np.zeros((m,) + e.shape) for e in NO_ESTIMATOR)
    return est + (np.zeros((m, 1, E.N_SIG)),)


_NO_MOTION = (np.zeros(0), np.zeros(0))


def with_motion(prep: Prepared, motion) -> Prepared:
    """A copy of ``prep`` whose runs take the recorded platform motion as their vestibular stimulus.

    Parameters
    ----------
    prep : Prepared
        ``prepare(config)``.
    motion : vvsteer.model.motion.RecordedMotion
        Platform yaw rate ω_p (rad/s, the motion gain α included) and felt lateral specific force
        f_y (m/s²) against time t (s from the start of the run).

    Returns
    -------
    Prepared
        The same batch inputs, with the recording on the simulation's grid t = iΔt (``motion``),
        the canal dynamics alone as the yaw filter (``motion_ves``), ``iprm[I_MOTION]`` set and the
        lock-step kernel off.

    Raises
    ------
    ValueError
        When the recording does not cover a nominal run (n_nominal Δt) from t = 0.
    """
    from ..motion import canal_channel

    c = prep.config
    yaw, f_y = motion.on_grid(c.dt_s)
    if yaw.size < prep.n_nominal:
        raise ValueError(
            f"recorded motion{motion.where}: lasts {yaw.size} samples at dt_s={c.dt_s:g} s "
            f"(t = 0 … {(yaw.size - 1) * c.dt_s:.4g} s) but a run of this track takes at least {prep.n_nominal} "
            f"steps ({prep.n_nominal * c.dt_s:.4g} s); record a longer run or shorten the track")
    if prep.lat_prm[E.L_ON] != 0 and motion.f_y_m_s2 is None:
        raise ValueError(f"recorded motion{motion.where} has no lateral specific force f_y_m_s2, which the otolith "
                         "channel of this configuration senses; record it, or turn the otolith channel off")
    new = dataclasses.replace(prep, iprm=prep.iprm.copy(), lockstep=False)
    new.iprm[E.I_MOTION] = 1
    new.motion = (np.ascontiguousarray(yaw, float), np.ascontiguousarray(f_y, float))
    new.motion_ves = canal_channel(c)
    new.motion_where = motion.where
    return new


def run_chunk(prep: Prepared, seeds, values: dict, idx: list, n_rec: int, blocks, buf=None, batch=None):
    """Run up to CHUNK runs in one kernel call; returns per-run outputs, adjustments, time series.

    ``batch``: ``batch_params(prep, values)``, ``buf``: ``ChunkBuffers``, built here when not given.
    """
    buf = ChunkBuffers(prep, blocks) if buf is None or buf.blocks != blocks else buf
    batch = batch_params(prep, values) if batch is None else batch
    m = len(idx)
    cap = n_max = int(prep.iprm[E.I_NMAX])
    record_rows = fill_chunk(prep, seeds, values, idx, n_rec, buf, batch)
    recording = bool(record_rows.any())
    prm, iprm, H, noise_s, noise_m = buf.prm, buf.iprm, buf.H, buf.noise_s, buf.noise_m
    adj_t, adj_amp, out = buf.adj_t, buf.adj_amp, buf.out
    rec = None
    motion = getattr(prep, "motion", None)
    ves, mot = (prep.ves_filter, _NO_MOTION) if motion is None else (prep.motion_ves, motion)
    if prep.lockstep and motion is None and not recording and m >= LOCKSTEP_MIN_RUNS and len(buf.out) == CHUNK:
        run_lockstep(prm, iprm, m, noise_s, noise_m, prep.Gdot, H, prep.table, adj_t, adj_amp, out)
    elif prep.config.perception == "cue_integration" and not recording:  # no estimator, no time series
        run_kernel(prm, iprm, m, noise_s, noise_m, prep.Gdot, H, prep.table, *ves, prep.lateral, prep.lat_prm,
                   *mot, *_no_estimators(m), adj_t, adj_amp, out)
    else:
        ests = [estimator_for(prep, float(values["alpha"][i])) for i in idx]
        est = [np.ascontiguousarray(np.stack([e[q] for e in ests])) for q in range(5)]
        rec = np.zeros((m, n_max if recording else 1, E.N_SIG))
        run_kernel(prm, iprm, m, noise_s, noise_m, prep.Gdot, H, prep.table, *ves, prep.lateral, prep.lat_prm,
                   *mot, *est, rec, adj_t, adj_amp, out)
    n_adj = np.minimum(out[:m, E.O_NADJ].astype(np.int64), cap)
    ends = np.cumsum(n_adj).tolist()
    flat_t, flat_amp = row_prefixes(adj_t, adj_amp, n_adj)
    adj = [(flat_t[e - k:e], flat_amp[e - k:e]) for e, k in zip(ends, n_adj.tolist())]
    ts = [None] * m
    for j in np.flatnonzero(record_rows):
        n = int(out[j, E.O_N])
        series = rec[j, :n].T.copy()  # one copy, a contiguous row per signal
        ts[j] = dict(zip(E.SIGNALS, series))
    return out[:m].copy(), adj, ts


def run_prepared(prep: Prepared, seeds, values: dict, record: bool | int = False, motion=None) -> SimulationResult:
    """Simulate the runs ``seeds`` with per-run ``values``, ``CHUNK`` runs per kernel call.

    Parameters
    ----------
    prep : Prepared
        ``prepare(config)`` (a driver of the engine's kernels).
    seeds : sequence of SeedSequence
        One per run; run j draws its numbers from ``Generator(PCG64(seeds[j]))``.
    values : dict
        ``per_run_values(config, len(seeds), overrides)``.
    record : bool or int
        Keep the time series (``slots.SIGNALS``) of all runs (True) or of the first ``record`` runs.
    motion : vvsteer.model.motion.RecordedMotion, optional
        Recorded platform motion as the vestibular stimulus of every run (``with_motion``).

    Returns
    -------
    SimulationResult
        J_path (m²), J_steer and J_tot (paper Eqs. 5–6) and the diagnostics of every run.
    """
    c = prep.config
    if prep.iprm[E.I_DRIVER] < 0:
        raise ValueError(f"driver={c.driver!r} has no engine kernel; use simulate()")
    if motion is not None:
        prep = with_motion(prep, motion)
    n_runs = len(seeds)
    n_rec = n_runs if record is True else int(record)
    outs = np.zeros((n_runs, E.N_OUT))
    adjustments: list = [None] * n_runs
    timeseries: list = [None] * n_rec
    tiers = noise_block_tiers(prep)
    queue = [list(range(n_runs))] + [[] for _ in tiers[1:]]  # runs to simulate with each tier's blocks
    if len(tiers) > 2:  # runs likely to need more than the first motor numbers take the whole block at once
        likely = expected_adjustments(prep.n_nominal, np.asarray(values["k"], float)) > 0.75 * tiers[0][1]
        queue[:2] = [np.flatnonzero(~likely).tolist(), np.flatnonzero(likely).tolist()]
    batch = batch_params(prep, values)
    W_vis_used = batch[2]
    for tier, blocks in enumerate(tiers):
        if not queue[tier]:
            continue
        n = len(queue[tier])  # a batch too small for the lock-step kernel needs only n rows
        buf = ChunkBuffers(prep, blocks, CHUNK if n >= LOCKSTEP_MIN_RUNS else n)
        n_motor_only = 0  # runs of this tier that need the next tier's longer motor block
        for start in range(0, n, CHUNK):
            if tier == 0 and len(tiers) > 2 and 2 * n_motor_only > start:
                # most runs so far needed the whole motor block: the rest go straight to it (same numbers)
                queue[1] += queue[0][start:]
                break
            idx = queue[tier][start:start + CHUNK]
            out, adj, ts = run_chunk(prep, seeds, values, idx, n_rec, blocks, buf, batch)
            done = out[:, E.O_EXHAUSTED] == 0
            if tier + 1 == len(tiers):  # (not expected: the last blocks last to n_max) ends as diverged
                out[~done, E.O_DIVERGED] = 1.0
                out[~done, E.O_DIVERGED_AT] = out[~done, E.O_N]
                done[:] = True
            sel = np.asarray(idx)[done]
            outs[sel] = out[done]
            for j in np.flatnonzero(done):
                adjustments[idx[j]] = adj[j]
                if idx[j] < n_rec:
                    timeseries[idx[j]] = ts[j]
            for j in np.flatnonzero(~done):
                motor_only = out[j, E.O_NADJ] >= blocks[1] and tiers[tier + 1][0] == blocks[0]
                n_motor_only += motor_only
                queue[tier + 1 if motor_only else -1].append(idx[j])
        buf.release()
    ended = np.flatnonzero(outs[:, E.O_MOTION_ENDED] > 0)
    if ended.size:
        j = int(ended[0])
        raise ValueError(f"recorded motion{_motion_where(prep)}: run {j} (of {n_runs}; {ended.size} in all) "
                         f"goes on past the end of the recording at t = {outs[j, E.O_N] * c.dt_s:.4g} s; "
                         "record a longer run (the recording must cover every step of every run)")
    timeseries = [t for t in timeseries if t is not None]
    n = outs[:, E.O_N]
    div = outs[:, E.O_DIVERGED] > 0
    n_cost = np.where(div, np.maximum(n, prep.n_nominal), n)
    sum_e2 = outs[:, E.O_SUM_E2] + np.where(div, (n_cost - n) * c.max_lateral_error_m ** 2, 0.0)
    with np.errstate(invalid="ignore", divide="ignore"):
        Jp = sum_e2 / n_cost
        Js = outs[:, E.O_STEER] / (n_cost * c.dt_s)
    params = {k: np.asarray(v, float) for k, v in values.items()}
    params["W_vis"] = W_vis_used
    return SimulationResult(
        config=c, seeds=[seed_record(s) for s in seeds], params=params,
        J_path=Jp, J_steer=Js, J_tot=J_tot(Jp, Js, c.k_path, c.k_steer_effective),
        n_adjustments=outs[:, E.O_NADJ].astype(int), diverged=div, n_samples=n.astype(int),
        peak_yaw_rate_rad_s=outs[:, E.O_PEAK_R], ssq_vis=outs[:, E.O_SSQ_VIS],
        ssq_ves=outs[:, E.O_SSQ_VES], sum_r2=outs[:, E.O_SUM_R2],
        adjustments=adjustments, timeseries=timeseries)


def _motion_where(prep: Prepared) -> str:
    """`` (file)`` of the recording attached by ``with_motion``, for messages."""
    return getattr(prep, "motion_where", "")
