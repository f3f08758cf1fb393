"""Batched simulation front end: ``simulate(config, n_runs, seed, **per_run) -> SimulationResult``.

Each run draws its noise from the PCG64 stream of its own ``SeedSequence`` (a sensory block, then a
motor block: ``draw_noise``), so a run gives the same numbers alone or in a batch of any size or
order. Parameters that may differ per run (``PER_RUN``) are passed as scalars or arrays of length
``n_runs``.
"""
from __future__ import annotations

import math
import threading
from functools import lru_cache
from dataclasses import dataclass, field

import numpy as np
from numpy.random import SeedSequence

from . import engine as E
from .lockstep import CHUNK, run_lockstep
from .streams import RunStreams, run_generator
from .config import SteeringConfig
from .costs import J_tot
from .perception import per_sample_std, reliabilities
from .primitives import motor_primitive_rate, prediction_primitive
from .task import OMEGA_STAR_MODES, path_from_config
from .vehicle import discretise, steady_state_yaw_gain, vehicle_from_config

#: Parameters that may vary from run to run within one batch.
PER_RUN = ("alpha", "W_vis", "K_s", "k", "T_P_s", "sigma_vis_rad_s", "sigma_ves_rad_s",
           "vestibular_rescaling")


def run_seeds(seed: int | SeedSequence, n_runs: int, offset: int = 0) -> list[SeedSequence]:
    """The SeedSequences of runs ``offset … offset+n_runs−1`` of an experiment with root ``seed``.

    Run i is ``SeedSequence(entropy, spawn_key=root_key + (i,))``, i.e. the i-th child of ``spawn()``,
    whatever the batch it is simulated in.
    """
    root = seed if isinstance(seed, SeedSequence) else SeedSequence(seed)
    return [SeedSequence(root.entropy, spawn_key=tuple(root.spawn_key) + (offset + i,))
            for i in range(n_runs)]


def run_generators(ss: SeedSequence):
    """(generator, None): for stand-alone loops (e.g. the LQG driver) that draw from the run's stream."""
    return run_generator(ss), None


#: Motor numbers per intermittent run (one per adjustment): the default driver makes about 120
#: adjustments on the 10-cone slalom, 180 at k = 500 and 280 at k = 1000 (the reproduction's grids
#: reach k = 2000). A run that needs more is repeated with the large blocks
#: (``noise_block_sizes(..., extra=True)``).
MOTOR_BLOCK = 512
#: Motor numbers drawn at first: the first ones of the run's MOTOR_BLOCK. A run that makes more
#: adjustments is repeated with the whole block, which gives it the same numbers it would have had.
MOTOR_FIRST = 256


def noise_block_sizes(prep, extra: bool = False) -> tuple[int, int]:
    """(sensory, motor) numbers of a run's stream: enough for a nominal run, or (``extra``) for the longest.

    The continuous driver has no motor noise; it still gets one motor number (never used).
    """
    c = prep.config
    per_step = 2 + int(c.omega_star_noise) + int(c.sigma_n > 0) + int(prep.lat_prm[E.L_ON] != 0)
    n_steps = int(prep.iprm[E.I_NMAX]) if extra else prep.n_nominal + 64
    if c.driver == "continuous":
        return per_step * n_steps, 1
    return per_step * n_steps, (n_steps if extra else MOTOR_BLOCK)


def noise_block_tiers(prep) -> list[tuple[int, int]]:
    """The block sizes a run is tried with in turn, each a prefix-preserving extension of the one before
    (same sensory block, longer motor block) until the last, ``noise_block_sizes(prep, extra=True)``.

    The last tier holds the numbers of a run of the step limit n_max, so no run exhausts it: a run that
    reaches n_max ends there as diverged (its sensory buffer gets ``E.N_STEP_MAX`` more slots, never
    drawn nor read, so that the kernels' check for the next step's numbers passes up to n_max).
    """
    s, m = noise_block_sizes(prep)
    tiers = [(s, MOTOR_FIRST), (s, m)] if m > MOTOR_FIRST else [(s, m)]
    return tiers + [noise_block_sizes(prep, extra=True)]


def seed_record(ss: SeedSequence) -> dict:
    return {"entropy": int(ss.entropy) if isinstance(ss.entropy, int) else list(ss.entropy),
            "spawn_key": list(ss.spawn_key)}


@dataclass
class Prepared:
    """Everything the kernel needs that is shared by all runs of a batch (built once)."""

    config: SteeringConfig
    prm: np.ndarray
    iprm: np.ndarray
    Gdot: np.ndarray
    H_normalised: np.ndarray
    G_ss: float
    table: np.ndarray
    ves_filter: tuple
    n_nominal: int
    path: object
    F: np.ndarray
    g: np.ndarray
    lateral: tuple = ()
    lat_prm: np.ndarray = None  # type: ignore[assignment]
    estimators: dict = field(default_factory=dict)  # perception matrices per alpha (Kalman)
    lockstep: bool = False  # runs may go through lockstep.run_lockstep (no filters, estimator, lateral channel)


def prepare(config: SteeringConfig, path=None) -> Prepared:
    """Build the shared kernel inputs; ``path`` (a ``task.DesiredPath``) replaces the config's path."""
    c = config
    path = path_from_config(c) if path is None else path
    veh = vehicle_from_config(c)
    A = np.asarray(veh.A)
    b = np.asarray(veh.B)[:, 0]
    F, g = discretise(veh, c.dt_s, "euler")
    X0, Y0, psi0 = path.start_state(c.start_state)
    kind, pA, pD, pdx, table = path.numba_args()
    n_nominal = int(math.ceil((path.length_m - X0) / (c.speed_m_s * c.dt_s)))  # steps from X0 to the end
    prm = np.zeros(E.N_PRM)
    prm[[E.P_DT, E.P_V, E.P_SIGSTAR, E.P_SIGM, E.P_SIGN, E.P_LEAK, E.P_GATE, E.P_REFR,
         E.P_DELTAT, E.P_THRESH, E.P_EMAX, E.P_LENGTH, E.P_X0, E.P_Y0, E.P_PSI0]] = [
        c.dt_s, c.speed_m_s, per_sample_std(c.sigma_star_rad_s, c.dt_s, c.noise_mode), c.sigma_m,
        c.sigma_n, c.leak, c.gating, c.refractory_s, c.delta_T_s, c.threshold,
        c.max_lateral_error_m, path.length_m, X0, Y0, psi0]
    prm[[E.P_A11, E.P_A12, E.P_A21, E.P_A22, E.P_B1, E.P_B2]] = [A[0, 0], A[0, 1], A[1, 0], A[1, 1], b[0], b[1]]
    prm[[E.P_PATHA, E.P_PATHD, E.P_PATHDX]] = [pA, pD, pdx]
    unit = (180.0 / math.pi) ** 2 if c.steer_cost_units == "deg" else 1.0
    cont_avg = c.driver == "continuous" and c.steer_cost_cont_sum == "time_average"
    prm[E.P_STEERFAC] = unit * (c.dt_s if cont_avg else 1.0)
    iprm = np.zeros(E.N_IPRM, dtype=np.int64)
    iprm[E.I_DRIVER] = 0 if c.driver == "intermittent" else 1
    iprm[E.I_OMODE] = OMEGA_STAR_MODES[c.omega_star_mode]
    iprm[E.I_OMEGAREF] = int(c.omega_star_reference == "course")
    iprm[E.I_HPERSIST] = int(c.H_scaling == "scaled_K_Gss_persist")
    iprm[E.I_STARNOISE] = int(c.omega_star_noise)
    iprm[E.I_SIDESLIP] = int(c.sideslip)
    iprm[E.I_SMALLANGLE] = int(c.kinematics == "small_angle")
    iprm[E.I_NDELAY] = c.n_delay_steps
    iprm[E.I_NS] = int(round(c.tau_s / c.dt_s))
    iprm[E.I_NM] = int(round(c.tau_m / c.dt_s))
    iprm[E.I_PATHKIND] = kind
    iprm[E.I_NMAX] = int(1.5 * n_nominal) + 200
    iprm[E.I_PLANNED] = int(c.steer_cost_amplitude == "planned")
    iprm[E.I_ESTIMATOR] = 0 if c.perception == "cue_integration" else 1
    Gdot = motor_primitive_rate(c.delta_T_s, c.dt_s)
    Hn = prediction_primitive(F, g, c.delta_T_s, c.dt_s, c.H_duration_s)
    if c.cueing or c.kalman.get("scc"):
        from .cueing import vestibular_channel  # motion cueing (washout) and canal dynamics

        ves = vestibular_channel(c)
    else:
        ves = (np.zeros((0, 0)), np.zeros(0), np.zeros(0), np.ones(1))
    if c.perception == "kalman":
        from .cueing import lateral_channel  # the otolith measurement of the Kalman estimator

        lateral, lat_prm = lateral_channel(c, c.speed_m_s)
    else:
        lateral, lat_prm = _NO_LATERAL
    lockstep = c.perception == "cue_integration" and ves[0].shape[0] == 0 and lat_prm[E.L_ON] == 0
    return Prepared(c, prm, iprm, Gdot, Hn, steady_state_yaw_gain(veh), table, ves, n_nominal, path, F, g,
                    lateral, lat_prm, lockstep=lockstep)


def per_run_values(config: SteeringConfig, n_runs: int, overrides: dict) -> dict:
    unknown = set(overrides) - set(PER_RUN)
    if unknown:
        raise ValueError(f"unknown per-run parameter(s) {sorted(unknown)}; per-run parameters are {PER_RUN}")
    values = {}
    for name in PER_RUN:
        v = overrides.get(name, getattr(config, name))
        arr = np.broadcast_to(np.asarray(v, dtype=bool if name == "vestibular_rescaling" else float), (n_runs,)) \
            if np.ndim(v) == 0 else np.asarray(v)
        if arr.shape != (n_runs,):
            raise ValueError(f"{name} has {arr.shape[0] if arr.ndim else 1} values; expected 1 or n_runs={n_runs}")
        if name != "vestibular_rescaling":
            arr = arr.astype(float)
            if not np.all(np.isfinite(arr)):
                i = int(np.flatnonzero(~np.isfinite(arr))[0])
                raise ValueError(f"{name} must be finite; run {i} has {arr[i]!r}")
            strict = name in ("K_s", "k", "T_P_s")
            bad = arr <= 0 if strict else arr < 0
            if name == "W_vis":
                bad |= arr > 1
            if np.any(bad):
                i = int(np.flatnonzero(bad)[0])
                want = "> 0" if strict else ("in [0, 1]" if name == "W_vis" else ">= 0")
                raise ValueError(f"{name} must be {want}; run {i} has {arr[i]!r}")
        values[name] = arr
    return values


@dataclass
class SimulationResult:
    """Per-run costs and diagnostics of a batch; optional time series; the config and seeds.

    J_path [m²], J_steer [rad²/s intermittent, rad²/s³ continuous], J_tot; ``diverged`` runs are
    stopped when |y − y*| > ``max_lateral_error_m`` (or the heading turns back, or the steering is
    non-finite), and the rest of the nominal run is charged at the bound (see ``docs/model.md``).
    """

    config: SteeringConfig
    seeds: list
    params: dict
    J_path: np.ndarray
    J_steer: np.ndarray
    J_tot: np.ndarray
    n_adjustments: np.ndarray
    diverged: np.ndarray
    n_samples: np.ndarray
    peak_yaw_rate_rad_s: np.ndarray
    ssq_vis: np.ndarray
    ssq_ves: np.ndarray
    sum_r2: np.ndarray
    adjustments: list = field(default_factory=list)  # per run: (t_s, amplitude_rad) arrays
    timeseries: list = field(default_factory=list)  # per recorded run: {signal: array}

    @property
    def n_runs(self) -> int:
        return int(self.J_tot.size)

    def reliabilities(self):
        """Eq. 4 reliabilities (r_vis, r_ves) per run from the perceived cues (or literal, per config)."""
        if self.config.reliability_inputs == "literal":
            alpha = self.params["alpha"]
            ssq_ves = (1.0 - alpha) ** 2 * self.sum_r2
            with np.errstate(divide="ignore"):
                return np.full(self.n_runs, np.inf), (self.n_samples - 1.0) / ssq_ves
        return reliabilities(self.ssq_vis, self.ssq_ves, self.n_samples)

    def summary(self) -> dict:
        """Means plus per-run lists, the config and seeds (JSON-ready)."""
        out = {"n_runs": self.n_runs}
        for name in ("J_path", "J_steer", "J_tot", "n_adjustments"):
            arr = getattr(self, name)
            out[name] = float(np.mean(arr))
            out[f"{name}_runs"] = [float(x) for x in arr]
        out["diverged"] = bool(np.any(self.diverged))
        out["diverged_runs"] = [bool(x) for x in self.diverged]
        out["peak_yaw_rate_deg_s"] = float(np.degrees(np.mean(self.peak_yaw_rate_rad_s)))
        out["params"] = {k: [float(x) for x in v] for k, v in self.params.items()}
        out["config"] = self.config.to_dict()
        out["seeds"] = self.seeds
        return out

    def plot(self, kind: str = "both", run: int = 0, t_max_s: float | None = None, fig=None):
        """Fig. 3 style (yaw-rate estimates) and/or Fig. 4 style (path, steering) panels."""
        from .plotting import plot_simulation

        return plot_simulation(self, kind=kind, run=run, t_max_s=t_max_s, fig=fig)

    def save(self, out_dir, csv_run: int = 0):
        """Write results.json, timeseries.csv (first recorded run) and simulation.png atomically."""
        from ..io import save_simulation

        return save_simulation(self, out_dir, csv_run=csv_run)


def simulate(config: SteeringConfig | None = None, n_runs: int | None = None, seed=0, seeds=None,
             record: bool | int = False, path=None, **per_run) -> SimulationResult:
    """Simulate ``n_runs`` independent runs of the driver–vehicle model.

    config: the model (default ``SteeringConfig()``); seed: root of the experiment (run i uses
    ``run_seeds(seed, n)[i]``), or ``seeds``: explicit SeedSequences/ints, one per run;
    record: keep the time series of all runs (True) or of the first ``record`` runs;
    path: optional ``task.DesiredPath`` used instead of the config's manoeuvre (e.g. ``task.table_path``);
    per_run: any of ``PER_RUN`` as a scalar or an array of length n_runs.
    """
    config = config or SteeringConfig()
    if seeds is None:
        n_runs = 1 if n_runs is None else n_runs
        if not isinstance(n_runs, (int, np.integer)) or n_runs < 1:
            raise ValueError(f"n_runs must be a whole number >= 1, got {n_runs!r}")
        seeds = run_seeds(seed, int(n_runs))
    else:
        seeds = [s if isinstance(s, SeedSequence) else SeedSequence(s) for s in seeds]
        if n_runs is not None and n_runs != len(seeds):
            raise ValueError(f"n_runs={n_runs} disagrees with len(seeds)={len(seeds)}")
        n_runs = len(seeds)
    values = per_run_values(config, n_runs, per_run)
    prep = prepare(config, path)
    return run_prepared(prep, seeds, values, record)


def _estimator_for(prep: Prepared, alpha: float):
    if prep.config.perception == "cue_integration":
        return _NO_ESTIMATOR
    if alpha not in prep.estimators:
        from .kalman import estimator_matrices

        prep.estimators[alpha] = estimator_matrices(prep.config, alpha, prep)
    return prep.estimators[alpha]


_NO_LATERAL = ((np.zeros((0, 0)), np.zeros(0), np.zeros(0), np.ones(1)) * 3, np.zeros(6))
_NO_ESTIMATOR = (np.zeros((0, 0)), np.zeros(0), np.zeros((2, 0)), np.zeros((0, 2)), np.zeros(0))


def _batch_params(prep: Prepared, values: dict):
    """Kernel parameter rows (prm, iprm) of every run of a batch, and the W_vis each run uses."""
    c = prep.config
    n = len(values["alpha"])
    alpha = values["alpha"]
    W_vis = np.array(values["W_vis"], float)
    rescale = np.asarray(values["vestibular_rescaling"], bool)
    at_zero = rescale & (alpha == 0.0)
    if np.any(at_zero):
        if c.B_alpha0 == "skip":
            raise ValueError("vestibular_rescaling at alpha=0 is undefined (B_alpha0='skip')")
        W_vis[at_zero] = 1.0  # B_alpha0 = "vis_only": W_ves = 0
    K = values["K_s"]
    delta_error = c.k_acts_on == "delta_error" or c.driver == "continuous"
    prm = np.tile(prep.prm, (n, 1))
    iprm = np.tile(prep.iprm, (n, 1))
    prm[:, E.P_ALPHA], prm[:, E.P_WVIS], prm[:, E.P_WVES] = alpha, W_vis, 1.0 - W_vis
    prm[:, E.P_K] = K if delta_error else 1.0  # P = Δδ = −K(ω̂ − ω̂*), or −(ω̂ − ω̂*) for yaw_rate_error
    prm[:, E.P_KCODE] = 1.0 if delta_error else K
    prm[:, E.P_KACC] = values["k"]
    prm[:, E.P_TP] = values["T_P_s"]
    prm[:, E.P_SIGVIS] = per_sample_std(values["sigma_vis_rad_s"], c.dt_s, c.noise_mode)
    prm[:, E.P_SIGVES] = per_sample_std(values["sigma_ves_rad_s"], c.dt_s, c.noise_mode)
    iprm[:, E.I_RESCALE] = rescale
    return prm, iprm, W_vis


#: Fewest runs a chunk sends through the lock-step kernel, which always steps all CHUNK rows; the scalar
#: kernel is faster below this (measured on the AMD EPYC host, 2026-12-17: the lock-step chunk costs as much
#: as about 11 intermittent or 9 continuous runs in the scalar kernel). Both give the same numbers.
LOCKSTEP_MIN_RUNS = 12


class _ChunkBuffers:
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


def _fill_chunk(prep: Prepared, seeds, values: dict, idx: list, n_rec: int, buf: _ChunkBuffers, batch):
    """Kernel inputs of the runs ``idx`` into ``buf``: parameter rows, H, noise; returns the recorded rows."""
    m = len(idx)
    buf.prm[:m], buf.iprm[:m] = batch[0][idx], batch[1][idx]
    buf.prm[m:], buf.iprm[m:] = buf.prm[0], buf.iprm[0]  # the lock-step kernel also steps unused rows
    if prep.config.H_scaling != "normalised":
        for j, i in enumerate(idx):
            buf.H[j] = _scaled_H(prep, float(values["K_s"][i]))
    record_rows = np.asarray(idx) < n_rec
    buf.iprm[:m, E.I_RECORD] = record_rows
    buf.streams.fill([seeds[i] for i in idx], buf.noise_s_drawn, buf.noise_m)
    buf.out[:] = 0.0
    return record_rows


@lru_cache(maxsize=64)
def _no_estimators(m: int) -> tuple:
    """The scalar kernel's estimator inputs for m runs without an estimator, and its (unwritten) record
    array: built once per m (zero-size or never written arrays)."""
    est = tuple(np.zeros((m,) + e.shape) for e in _NO_ESTIMATOR)
    return est + (np.zeros((m, 1, E.N_SIG)),)


def _run_chunk(prep: Prepared, seeds, values: dict, idx: list, n_rec: int, blocks, buf=None, batch=None):
    """Run up to CHUNK runs in one kernel call; returns per-run outputs, adjustments, time series.

    ``batch``: ``_batch_params(prep, values)``, ``buf``: ``_ChunkBuffers``, built here when not given.
    """
    buf = _ChunkBuffers(prep, blocks) if buf is None or buf.blocks != blocks else buf
    batch = _batch_params(prep, values) if batch is None else batch
    m = len(idx)
    cap = n_max = int(prep.iprm[E.I_NMAX])
    record_rows = _fill_chunk(prep, seeds, values, idx, n_rec, buf, batch)
    recording = bool(record_rows.any())
    prm, iprm, H, noise_s, noise_m = buf.prm, buf.iprm, buf.H, buf.noise_s, buf.noise_m
    adj_t, adj_amp, out = buf.adj_t, buf.adj_amp, buf.out
    rec = None
    if prep.lockstep and not recording and m >= LOCKSTEP_MIN_RUNS and len(buf.out) == CHUNK:
        run_lockstep(prm, iprm, m, noise_s, noise_m, prep.Gdot, H, prep.table, adj_t, adj_amp, out)
    elif prep.config.perception == "cue_integration" and not recording:  # no estimator, no time series
        E.run_kernel(prm, iprm, m, noise_s, noise_m, prep.Gdot, H, prep.table, *prep.ves_filter,
                     prep.lateral, prep.lat_prm, *_no_estimators(m), adj_t, adj_amp, out)
    else:
        ests = [_estimator_for(prep, float(values["alpha"][i])) for i in idx]
        est = [np.ascontiguousarray(np.stack([e[q] for e in ests])) for q in range(5)]
        rec = np.zeros((m, n_max if recording else 1, E.N_SIG))
        E.run_kernel(prm, iprm, m, noise_s, noise_m, prep.Gdot, H, prep.table, *prep.ves_filter,
                     prep.lateral, prep.lat_prm, *est, rec, adj_t, adj_amp, out)
    n_adj = np.minimum(out[:m, E.O_NADJ].astype(np.int64), cap)
    ends = np.cumsum(n_adj).tolist()
    flat_t, flat_amp = E.row_prefixes(adj_t, adj_amp, n_adj)
    adj = [(flat_t[e - k:e], flat_amp[e - k:e]) for e, k in zip(ends, n_adj.tolist())]
    ts = [None] * m
    for j in np.flatnonzero(record_rows):
        n = int(out[j, E.O_N])
        ts[j] = {name: rec[j, :n, q].copy() for q, name in enumerate(E.SIGNALS)}
    return out[:m].copy(), adj, ts


@lru_cache(maxsize=None)
def _scaled_H_cached(F_bytes, g_bytes, shape, delta_T_s, dt_s, H_duration_s, scale, persist):
    F = np.frombuffer(F_bytes).reshape(shape)
    g = np.frombuffer(g_bytes)
    return prediction_primitive(F, g, delta_T_s, dt_s, H_duration_s, scale=scale, persist=persist)


def _scaled_H(prep: Prepared, K: float):
    """H under H_scaling="scaled_K_Gss": H = 1 − K·G_ss·r_G/r_G(T_H); under "scaled_K_Gss_persist" with
    H(T_H) = 1 − K·G_ss kept (the kernels add it for t > T_H)."""
    c = prep.config
    return _scaled_H_cached(prep.F.tobytes(), prep.g.tobytes(), prep.F.shape, c.delta_T_s, c.dt_s,
                            c.H_duration_s, K * prep.G_ss, c.H_scaling == "scaled_K_Gss_persist")


def run_prepared(prep: Prepared, seeds, values: dict, record: bool | int = False) -> SimulationResult:
    """Simulate the runs ``seeds`` with per-run ``values`` (see ``per_run_values``), CHUNK at a time."""
    c = prep.config
    n_runs = len(seeds)
    n_rec = n_runs if record is True else int(record)
    outs = np.zeros((n_runs, E.N_OUT))
    adjustments: list = [None] * n_runs
    timeseries: list = [None] * n_rec
    tiers = noise_block_tiers(prep)
    queue = [list(range(n_runs))] + [[] for _ in tiers[1:]]  # runs to simulate with each tier's blocks
    batch = _batch_params(prep, values)
    W_vis_used = batch[2]
    for tier, blocks in enumerate(tiers):
        if not queue[tier]:
            continue
        n = len(queue[tier])  # a batch too small for the lock-step kernel needs only n rows
        buf = _ChunkBuffers(prep, blocks, CHUNK if n >= LOCKSTEP_MIN_RUNS else n)
        for start in range(0, n, CHUNK):
            idx = queue[tier][start:start + CHUNK]
            out, adj, ts = _run_chunk(prep, seeds, values, idx, n_rec, blocks, buf, batch)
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
                queue[tier + 1 if motor_only else -1].append(idx[j])
        buf.release()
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
