"""Vectorised-numpy peers of the engine: all runs of a batch advance together, one time step at a time.

The benchmark's strongest plain-numpy alternative to the compiled engine (``vvsteer bench``). The
peers simulate a whole batch with the per-step equations of ``vvsteer.bench.plain_run`` (docs/model.md,
"One time step"; the engine's reference), but every quantity of the model is an array over the runs (shape
``(n_runs,)``, or ``(k, n_runs)`` for quantities stacked to share a numpy call) and a step is about
fifty numpy operations on those arrays, written into preallocated buffers; no Python loop over runs
inside the step loop:

* vehicle: explicit Euler, the states of all runs as one ``(2, n_runs)`` array, ``q ← F q + g δ``;
  cos ψ as √(1 − sin²ψ) (ψ stays within ±π/2 on the track);
* perception: the noise part of ω̂ for blocks of 256 steps, from the runs' noise blocks;
* ends of runs: one ``|·| ≤ limit`` test of (X, e, ψ, δ) against per-run limits; an ended run's
  row is parked (no steering, no evidence, limits at infinity), and the parked rows are dropped once
  they are half of all rows;
* intermittent driver: a boolean mask of the runs whose accumulator crosses the threshold at the
  step; the superposed motor primitives Ġ and prediction primitives H live in per-run buffers over
  the coming steps (``_Window``), and the runs that adjust add their primitives with one
  fancy-index add over the window each;
* continuous driver: the delay ΔT/2 as a ring buffer of the last d + 1 Δδ of all runs.

The runs' random numbers are the engine's: the standard normals of ``Generator(PCG64(seed))`` of
each run's ``SeedSequence``, a sensory block then a motor block of the sizes of
``simulator.noise_block_tiers``, drawn here with numpy's public ``Generator`` (one call per run,
before the step loop). A run that uses up a block is repeated with the next, larger one, as the
engine does, so the peers and the engine give the same runs, number for number up to rounding
(tests/test_numpy_peers.py).

Options: both drivers with the defaults of ``SteeringConfig()``, ``kinematics="small_angle"``,
every ``omega_star_mode``, per-run values of ``simulator.PER_RUN`` (including the vestibular
rescaling), and any value of the options in ``HANDLED_OPTIONS`` (they enter through the engine's
parameter rows: vehicle model, noise mode, ``k_acts_on``, steering-cost options, task geometry, …).
Any other option away from its default raises ``NotImplementedError`` naming it.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np
from numpy.random import PCG64, Generator, SeedSequence

from .model import SteeringConfig, per_run_values, prepare
from .model.costs import J_tot as _J_tot
from .model.engine import slots as E
from .model.engine.dispatch import noise_block_tiers
from .model.engine.packing import batch_params as _batch_params
from .model.result import RunCosts
from .model.task import OMEGA_STAR_MODES, PATH_SINE

__all__ = ["NumpyPeerResult", "draw_noise_numpy", "run_prepared_numpy", "simulate_continuous_numpy",
           "simulate_intermittent_numpy", "simulate_numpy"]

#: Steps of perception noise prepared at a time (a block of the runs' noise blocks, step-major).
NOISE_BLOCK_STEPS = 256
#: Most sensory numbers a step may draw; a run stops as exhausted when fewer are left (engine.py).
_N_STEP_MAX = getattr(E, "N_STEP_MAX", 5)


@dataclass
class NumpyPeerResult(RunCosts):
    """Per-run results of a numpy peer, as ``SimulationResult`` has them (the fields of ``RunCosts``)."""


def draw_noise_numpy(seeds, n_sense: int, n_motor: int) -> tuple[np.ndarray, np.ndarray]:
    """Each run's standard normals with numpy's public API: row j of (sense, motor) is run j's.

    Parameters
    ----------
    seeds : sequence of SeedSequence
        One per run.
    n_sense, n_motor : int
        Numbers of the sensory block and of the motor block, drawn in that order from the run's
        ``Generator(PCG64(seed))`` (as ``streams.draw_noise``).

    Returns
    -------
    sense : ndarray, shape (n_runs, n_sense)
    motor : ndarray, shape (n_runs, n_motor)
        Views of one C-contiguous ``(n_runs, n_sense + n_motor)`` array.
    """
    buf = np.empty((len(seeds), n_sense + n_motor))
    for j, ss in enumerate(seeds):
        Generator(PCG64(ss)).standard_normal(out=buf[j])
    return buf[:, :n_sense], buf[:, n_sense:]


#: Options the peers implement with any value (through the engine's parameter rows or in the step
#: loop, or not used in a simulation); every other option must keep its default.
HANDLED_OPTIONS = frozenset((
    "driver", "dt_s", "speed_m_s", "path_amplitude_m", "cone_spacing_m", "n_cones", "lead_in_m", "T_P_s",
    "omega_star_mode", "sigma_star_rad_s", "vehicle_model", "kinematics", "steering_ratio", "alpha",
    "sigma_vis_rad_s", "sigma_ves_rad_s", "W_vis", "vestibular_rescaling", "noise_mode", "K_s", "k", "delta_T_s",
    "threshold", "k_acts_on", "H_duration_s", "sigma_m", "k_path", "k_steer", "steer_cost_amplitude",
    "steer_cost_units", "steer_cost_cont_sum", "max_lateral_error_m", "reliability_inputs",
    "reweight_during_report", "n_convergence_runs", "mechanism_labels", "B_alpha0", "K_continuous", "E_search"))


def _check_supported(config: SteeringConfig, prep) -> None:
    """Raise ``NotImplementedError`` naming the first option of ``config`` the peers do not implement."""
    default = SteeringConfig()
    for f in dataclasses.fields(config):
        value = getattr(config, f.name)
        if f.name not in HANDLED_OPTIONS and value != getattr(default, f.name):
            raise NotImplementedError(f"the numpy peers do not implement {f.name}={value!r} "
                                      f"(only {f.name}={getattr(default, f.name)!r})")
    if int(prep.iprm[E.I_PATHKIND]) != PATH_SINE or prep.ves_filter[0].shape[0] or prep.lat_prm[E.L_ON]:
        raise NotImplementedError("the numpy peers implement the analytic slalom with cue integration only")


def simulate_numpy(config: SteeringConfig | None, seeds, **per_run) -> NumpyPeerResult:
    """Simulate the runs ``seeds`` with the vectorised-numpy peer of ``config.driver``.

    Parameters
    ----------
    config : SteeringConfig or None
        The model (``SteeringConfig()`` if None); options outside the peers' set raise
        ``NotImplementedError``.
    seeds : sequence of SeedSequence or int
        One per run, e.g. ``simulator.run_seeds(seed, n_runs)``; run j gets the same numbers as in
        ``simulate(config, seeds=seeds)``.
    **per_run
        Any of ``simulator.PER_RUN`` as a scalar or an array of length ``n_runs``.

    Returns
    -------
    NumpyPeerResult
    """
    c = config or SteeringConfig()
    seeds = [s if isinstance(s, SeedSequence) else SeedSequence(s) for s in seeds]
    return run_prepared_numpy(prepare(c), seeds, per_run_values(c, len(seeds), per_run))


def run_prepared_numpy(prep, seeds, values: dict) -> NumpyPeerResult:
    """``simulator.run_prepared`` of the numpy peers: the runs ``seeds`` with per-run ``values``.

    Parameters
    ----------
    prep : simulator.Prepared
        ``prepare(config)``; the config's options must be among the peers' (else
        ``NotImplementedError``).
    seeds : sequence of SeedSequence
        One per run.
    values : dict
        ``per_run_values(config, len(seeds), overrides)``.

    Returns
    -------
    NumpyPeerResult
    """
    c = prep.config
    _check_supported(c, prep)
    n_runs = len(seeds)
    if n_runs < 1:
        raise ValueError("no runs: seeds is empty")
    prm, iprm, _ = _batch_params(prep, values)
    resc = iprm[:, E.I_RESCALE] != 0
    tiers = noise_block_tiers(prep)
    res = {key: np.zeros(n_runs) for key in ("n", "sum_e2", "steer", "n_adj", "diverged")}
    todo = np.arange(n_runs)
    for tier, blocks in enumerate(tiers):
        if todo.size == 0:
            break
        last = tier + 1 == len(tiers)
        sense, motor = draw_noise_numpy([seeds[j] for j in todo], *blocks)
        out = _simulate_block(prep, prm[todo], resc[todo], sense, motor, last)
        done = out["exhausted"] == 0
        for key, arr in res.items():
            arr[todo[done]] = out[key][done]
        todo = todo[~done]  # the engine repeats these with the next blocks (same numbers, more of them)
    n = res["n"]
    div = res["diverged"] > 0
    n_cost = np.where(div, np.maximum(n, prep.n_nominal), n)
    sum_e2 = res["sum_e2"] + np.where(div, (n_cost - n) * c.max_lateral_error_m ** 2, 0.0)
    with np.errstate(invalid="ignore", divide="ignore"):
        Jp = sum_e2 / n_cost
        Js = res["steer"] * prep.prm[E.P_STEERFAC] / (n_cost * c.dt_s)
    return NumpyPeerResult(J_path=Jp, J_steer=Js, J_tot=_J_tot(Jp, Js, c.k_path, c.k_steer_effective),
                           n_adjustments=res["n_adj"].astype(int), diverged=div, n_samples=n.astype(int))


def simulate_intermittent_numpy(seeds, config: SteeringConfig | None = None, **per_run) -> NumpyPeerResult:
    """The intermittent driver's runs ``seeds`` as numpy arrays (see ``simulate_numpy``).

    Parameters
    ----------
    seeds : sequence of SeedSequence or int
        One per run.
    config : SteeringConfig, optional
        Must have ``driver="intermittent"``; default ``SteeringConfig()``.
    **per_run
        Per-run values of ``simulator.PER_RUN``.

    Returns
    -------
    NumpyPeerResult
    """
    config = config or SteeringConfig(driver="intermittent")
    if config.driver != "intermittent":
        raise ValueError(f"config.driver={config.driver!r}; simulate_intermittent_numpy needs 'intermittent'")
    return simulate_numpy(config, seeds, **per_run)


def simulate_continuous_numpy(seeds, config: SteeringConfig | None = None, **per_run) -> NumpyPeerResult:
    """The continuous driver's runs ``seeds`` as numpy arrays (see ``simulate_numpy``).

    Parameters
    ----------
    seeds : sequence of SeedSequence or int
        One per run.
    config : SteeringConfig, optional
        Must have ``driver="continuous"``; default ``SteeringConfig(driver="continuous")``.
    **per_run
        Per-run values of ``simulator.PER_RUN``.

    Returns
    -------
    NumpyPeerResult
    """
    config = config or SteeringConfig(driver="continuous")
    if config.driver != "continuous":
        raise ValueError(f"config.driver={config.driver!r}; simulate_continuous_numpy needs 'continuous'")
    return simulate_numpy(config, seeds, **per_run)


class _Window:
    """The superposed primitive of every run over the coming steps: one row per run.

    Column ``t − base`` holds step t. An onset at step i adds ``amp·kernel`` to the columns of steps
    i … i+len(kernel)−1 of the firing runs: a single fancy-index add over a contiguous window. When
    the window would pass the end of the buffer, the columns still ahead are moved to its front
    (every ``SPAN`` steps), so a read needs no wrap-around and no slot has to be cleared after use.
    """

    SPAN = 256

    def __init__(self, n_runs: int, kernel: np.ndarray):
        self.kernel = kernel
        self.buf = np.zeros((n_runs, self.SPAN + kernel.size + 1))
        self.base = 0
        self.upd = np.empty((n_runs, kernel.size))

    def column(self, t: int) -> np.ndarray:
        """The runs' value at step t (a strided view)."""
        return self.buf[:, t - self.base]

    def keep_from(self, t: int) -> None:
        """Drop the steps before t if the window of an onset at step t + 1 would not fit otherwise."""
        W, nk = self.buf.shape[1], self.kernel.size
        if t + 1 - self.base + nk <= W:
            return
        sh = t - self.base
        self.buf[:, :W - sh] = self.buf[:, sh:]
        self.buf[:, W - sh:] = 0.0
        self.base = t

    def add(self, runs: np.ndarray, start: int, amp: np.ndarray) -> None:
        """``buf[runs, steps start … start+len(kernel)−1] += amp[:, None]·kernel``."""
        upd = np.multiply.outer(amp, self.kernel, out=self.upd[:amp.size])
        s = start - self.base
        self.buf[runs, s:s + self.kernel.size] += upd

    def take(self, keep: np.ndarray) -> None:
        self.buf = self.buf[keep]
        self.upd = self.upd[:keep.size]

    def clear(self, runs: np.ndarray) -> None:
        self.buf[runs] = 0.0


#: Per-run arrays of the step loop, in the order ``_simulate_block`` unpacks them, each indexed by run
#: on its last axis.
_STATE = ("row", "c_r", "c_vis", "c_ves", "K", "K_code", "kdt", "dxw", "phase_P", "den_sa", "T_P", "ST", "LIM",
          "SC", "q", "q_new", "acc", "km", "sum_e2", "steer", "ddot", "ring_P", "Nz", "Nz_tmp", "pA", "kp", "dt",
          "dT", "one", "vdt", "twov", "thresh", "A4", "B4", "T2", "PH", "YS", "M1", "M2", "D", "D2", "t1", "b1",
          "om_star", "om_hat", "eps", "P", "dyw", "den")


def _simulate_block(prep, prm, resc, sense, motor, last_tier: bool) -> dict:
    """All runs of ``prm`` (the engine's parameter rows) on the noise blocks ``sense``, ``motor``.

    The loop steps every row; a run that ends has its sums copied out and its row parked (no
    steering, no evidence, limits at infinity), so the step needs no masks. The parked rows are
    dropped once they are half of all rows.

    Parameters
    ----------
    prep : simulator.Prepared
    prm : ndarray, shape (n_runs, engine.N_PRM)
    resc : ndarray of bool, shape (n_runs,)
        Runs with the vestibular rescaling.
    sense, motor : ndarray, shape (n_runs, n_sense), (n_runs, n_motor)
        The runs' sensory and motor numbers (``draw_noise_numpy``).
    last_tier : bool
        The blocks are the largest (``noise_block_tiers(prep)[-1]``): they last to the step limit.

    Returns
    -------
    dict of ndarray, shape (n_runs,)
        n (steps), sum_e2 (Σe²), steer (Σ of the squared adjustments or rates, before the cost
        factor), n_adj, diverged, exhausted (the run needs larger blocks).
    """
    p, ip = prep.prm, prep.iprm
    n = n_runs = prm.shape[0]
    dt, v = float(p[E.P_DT]), float(p[E.P_V])
    intermittent = int(ip[E.I_DRIVER]) == 0
    small_angle = int(ip[E.I_SMALLANGLE]) != 0
    omode = int(ip[E.I_OMODE])
    planned = int(ip[E.I_PLANNED]) != 0
    trig = not small_angle or omode != OMEGA_STAR_MODES["arc_small_angle"]  # sin/cos ψ needed
    n_max, d = int(ip[E.I_NMAX]), int(ip[E.I_NDELAY])
    pA, kp = float(p[E.P_PATHA]), math.pi / float(p[E.P_PATHD])
    length, sig_m = float(p[E.P_LENGTH]), float(p[E.P_SIGM])
    F = np.array([[1.0 + p[E.P_A11] * dt, p[E.P_A12] * dt], [p[E.P_A21] * dt, 1.0 + p[E.P_A22] * dt]])
    g = np.array([p[E.P_B1] * dt, p[E.P_B2] * dt])
    n_sense, n_motor = sense.shape[1], motor.shape[1]
    # first step whose numbers (2 per step here) no longer fit the block; the last blocks last to n_max
    i_dry = n_max if last_tier else min(n_max, max(0, (n_sense - _N_STEP_MAX) // 2 + 1))
    B = NOISE_BLOCK_STEPS

    # --- per-run parameters. Constants are vectors too: a ufunc on two arrays is faster than on an
    # array and a Python float.
    alpha, W_vis, W_ves = prm[:, E.P_ALPHA], prm[:, E.P_WVIS], prm[:, E.P_WVES]
    T_P = prm[:, E.P_TP].copy()
    # ω̂ = W_vis (r + σ_vis ν_vis) + W_ves ω̂_ves with ω̂_ves = α r + σ_ves ν_ves, or with the rescaling
    # (α r + σ_ves ν_ves)/α (0 at α = 0):  ω̂ = c_r r + (c_vis ν_vis + c_ves ν_ves)
    pos = alpha > 0
    a_eff = np.where(resc, np.where(pos, 1.0, 0.0), alpha)
    s_ves = np.where(resc, np.where(pos, prm[:, E.P_SIGVES] / np.where(pos, alpha, 1.0), 0.0), prm[:, E.P_SIGVES])

    def full(x, dtype=float):
        return np.full(n, x, dtype)

    # ST rows: Y, X, e = Y − y*(X), ψ, δ. The last four pass the end test together: each |·| ≤ its row
    # of LIM (X < L, |e| ≤ e_max, |ψ| < π/2 i.e. cos ψ > 0, δ finite).
    ST = np.zeros((5, n))
    ST[0], ST[1], ST[3] = p[E.P_Y0], p[E.P_X0], p[E.P_PSI0]
    LIM = np.array([full(np.nextafter(length, -np.inf)), full(p[E.P_EMAX]), full(np.nextafter(math.pi / 2, 0.0)),
                    full(np.finfo(float).max)])
    S = dict(
        row=np.arange(n), c_r=W_vis + W_ves * a_eff, c_vis=W_vis * prm[:, E.P_SIGVIS], c_ves=W_ves * s_ves,
        K=prm[:, E.P_K].copy(), K_code=prm[:, E.P_KCODE].copy(), kdt=prm[:, E.P_KACC] * dt,
        dxw=v * T_P, phase_P=kp * v * T_P, den_sa=v * T_P * T_P, T_P=T_P, ST=ST, LIM=LIM,
        SC=np.array([full(math.sin(p[E.P_PSI0])), full(math.cos(p[E.P_PSI0]))]),  # sin ψ, cos ψ
        q=np.zeros((2, n)), q_new=np.zeros((2, n)),  # v_y, r
        acc=full(0.0), km=np.zeros(n, np.int64), sum_e2=full(0.0), steer=full(0.0), ddot=full(0.0),
        ring_P=np.zeros((d + 1, n)),  # continuous driver: Δδ of the last d + 1 steps, row = step mod (d+1)
        Nz=np.zeros((B, n)), Nz_tmp=np.zeros((B, n)),  # noise part of ω̂ at steps i0 … i0+B−1
        pA=full(pA), kp=full(kp), dt=full(dt), dT=full(p[E.P_DELTAT]), one=full(1.0), vdt=full(v * dt),
        twov=full(2.0 * v), thresh=full(p[E.P_THRESH]), A4=np.zeros((4, n)), B4=np.zeros((4, n), bool),
        b1=full(False, bool),
        **{name: np.zeros((2, n)) for name in ("T2", "PH", "YS", "M1", "M2", "D", "D2")},
        **{name: full(0.0) for name in ("t1", "om_star", "om_hat", "eps", "P", "dyw", "den")})
    win_G = _Window(n, prep.Gdot)  # δ̇ of the coming steps (intermittent driver)
    win_H = _Window(n, prep.H_normalised)  # predicted Δδ of the coming steps

    out = {key: np.zeros(n_runs) for key in ("n", "sum_e2", "steer", "n_adj", "diverged", "exhausted")}
    fired_rows, fired_amp2 = [], []  # per step: the (batch) rows that adjusted and their squared amplitudes
    X_s = float(p[E.P_X0])  # small-angle kinematics: X advances by vΔt at every step, alike for all runs
    uniform_TP = bool(np.all(T_P == T_P[0]))
    K_one = bool(np.all(S["K_code"] == 1.0))
    alive = np.ones(n, bool)
    n_parked = 0
    compacted = False
    pending = None  # runs that used their last motor number at the step before
    i0 = 0  # first step of the noise block in Nz
    mul, add, sub = np.multiply, np.add, np.subtract
    (row, c_r, c_vis, c_ves, K, K_code, kdt, dxw, phase_P, den_sa, T_P, ST, LIM, SC, q, q_new, acc, km, sum_e2,
     steer, ddot, ring_P, Nz, Nz_tmp, pAv, kpv, dtv, dT, one, vdt, twov, thresh, A4, B4, T2, PH, YS, M1, M2, D, D2,
     t1, b1, om_star, om_hat, eps, P, dyw, den) = (S[k] for k in _STATE)
    YX, CHK = ST[0:2], ST[1:5]
    Y, X, e, psi, delta = ST
    sps, cps = SC
    r = q[1]
    with np.errstate(all="ignore"):  # (a run's numbers can overflow as it diverges; it stops then)
        for i in range(n_max):
            # --- vehicle: explicit Euler, inputs from step i−1 -------------------------------------
            if i > 0:
                if small_angle:
                    X_s = X_s + v * dt
                    mul(psi, vdt, t1)
                    add(Y, t1, Y)
                else:  # (Y, X) += vΔt (sin ψ, cos ψ)
                    mul(SC, vdt, T2)
                    add(YX, T2, YX)
                mul(r, dtv, t1)
                add(psi, t1, psi)
                if trig:  # cos ψ = +√(1 − sin²ψ): |ψ| < π/2 on the track (a run stops otherwise)
                    np.sin(psi, sps)
                    mul(sps, sps, t1)
                    sub(one, t1, t1)
                    np.sqrt(t1, cps)
                np.matmul(F, q, q_new)  # q_i = F q_{i−1} + g δ_{i−1}
                mul.outer(g, delta, out=T2)
                add(q_new, T2, q)
                if intermittent:  # δ̇ of step i−1; the windows drop the steps before it
                    win_G.keep_from(i - 1)
                    win_H.keep_from(i - 1)
                    mul(win_G.column(i - 1), dtv, t1)
                else:
                    mul(ddot, dtv, t1)
                add(delta, t1, delta)
            # --- task: the path at X and at the preview point X + vT_P -----------------------------
            if small_angle:
                ys = pA * math.sin(kp * X_s)
                if uniform_TP:
                    yt = pA * math.sin(kp * X_s + float(phase_P[0]))
                else:
                    add(phase_P, kp * X_s, t1)
                    np.sin(t1, YS[1])
                    mul(YS[1], pAv, YS[1])
                    yt = YS[1]
                sub(Y, ys, e)
            else:
                mul(X, kpv, PH[0])
                add(PH[0], phase_P, PH[1])
                np.sin(PH, YS)
                mul(YS, pAv, YS)
                sub(Y, YS[0], e)
                yt = YS[1]
            # --- ends: track finished, diverged, noise used up (in this order of priority) ----------
            np.abs(CHK, A4)
            np.less_equal(A4, LIM, B4)
            track_done = small_angle and X_s >= length
            if track_done or i >= i_dry or pending is not None or np.count_nonzero(B4) < B4.size:
                stop = ~np.logical_and.reduce(B4, axis=0)
                if track_done or i >= i_dry:
                    stop |= alive
                if pending is not None:
                    stop[pending] = True
                sel = np.flatnonzero(stop)
                done = np.full(sel.size, track_done) if small_angle else X[sel] >= length
                bad = ~(np.abs(e[sel]) <= LIM[1, sel]) | ~(np.abs(psi[sel]) < math.pi / 2) | ~np.isfinite(delta[sel])
                rows = row[sel]
                out["n"][rows] = i
                out["sum_e2"][rows] = sum_e2[sel]
                out["steer"][rows] = steer[sel]
                out["n_adj"][rows] = km[sel]
                out["diverged"][rows] = ~done & bad
                out["exhausted"][rows] = ~done & ~bad
                pending = None
                alive[sel] = False
                n_parked += sel.size
                if n_parked == n:
                    break
                # park the rows: no steering, no evidence, nothing to stop them again
                for a in (K, kdt, acc, ddot, sps):
                    a[sel] = 0.0
                cps[sel] = 1.0
                ST[:, sel] = 0.0
                LIM[:2, sel] = np.inf
                q[:, sel] = 0.0
                ring_P[:, sel] = 0.0
                win_G.clear(sel)
                win_H.clear(sel)
                if n_parked * 2 >= n >= 64:  # drop the parked rows
                    keep = np.flatnonzero(alive)
                    for key in _STATE:
                        S[key] = S[key][..., keep]
                    win_G.take(keep)
                    win_H.take(keep)
                    n = keep.size
                    alive = np.ones(n, bool)
                    n_parked = 0
                    compacted = True
                    (row, c_r, c_vis, c_ves, K, K_code, kdt, dxw, phase_P, den_sa, T_P, ST, LIM, SC, q, q_new, acc,
                     km, sum_e2, steer, ddot, ring_P, Nz, Nz_tmp, pAv, kpv, dtv, dT, one, vdt, twov, thresh, A4, B4,
                     T2, PH, YS, M1, M2, D, D2, t1, b1, om_star, om_hat, eps, P, dyw, den) = (S[k] for k in _STATE)
                    YX, CHK = ST[0:2], ST[1:5]
                    Y, X, e, psi, delta = ST
                    sps, cps = SC
                    r = q[1]
                    if not (small_angle and uniform_TP):
                        yt = YS[1]
            # --- this step's noise: the part of ω̂ it makes, B steps at a time -------------------------
            if i == 0 or i == i0 + B:
                i0 = i
                nb = min(i0 + B, i_dry, n_max) - i0
                src = sense[row, 2 * i0:2 * (i0 + nb)] if compacted else sense[:, 2 * i0:2 * (i0 + nb)]
                mul(src[:, 0::2].T, c_vis, Nz[:nb])
                mul(src[:, 1::2].T, c_ves, Nz_tmp[:nb])
                add(Nz[:nb], Nz_tmp[:nb], Nz[:nb])
            # --- task: desired yaw rate ω̂* --------------------------------------------------------
            sub(yt, Y, dyw)
            if omode == 1:  # arc_small_angle: 2[(y_t − Y) − vT_P ψ]/(vT_P²)
                mul(dxw, psi, t1)
                sub(dyw, t1, dyw)
                add(dyw, dyw, dyw)
                np.divide(dyw, den_sa, om_star)
            else:  # the preview point in the vehicle's frame: Δx = cos ψ vT_P + sin ψ Δy_w, Δy = cos ψ Δy_w − sin ψ vT_P
                mul(SC, dyw, M1)
                mul(SC, dxw, M2)
                add(M2[1], M1[0], D[0])
                sub(M1[1], M2[0], D[1])
                if omode == 0:  # arc: 2vΔy/(Δx² + Δy²)
                    mul(D, D, D2)
                    add(D2[0], D2[1], den)
                    mul(twov, D[1], om_star)
                    np.divide(om_star, den, om_star)
                else:  # bearing: atan2(Δy, Δx)/T_P
                    np.arctan2(D[1], D[0], om_star)
                    np.divide(om_star, T_P, om_star)
            # --- perception and Eq. 1: Δδ = −K(ω̂ − ω̂*) ----------------------------------------------
            mul(c_r, r, om_hat)
            add(om_hat, Nz[i - i0], om_hat)
            sub(om_star, om_hat, t1)
            mul(K, t1, P if intermittent else ring_P[i % (d + 1)])
            # --- controller ------------------------------------------------------------------------
            if intermittent:
                if i > 0:
                    sub(P, win_H.column(i), eps)  # ε = Δδ − predicted Δδ
                    mul(kdt, eps, t1)  # A_i = A_{i−1} + k ε Δt
                    add(acc, t1, acc)
                    np.abs(acc, t1)
                    np.greater_equal(t1, thresh, b1)
                    fire = b1.nonzero()[0]
                    if fire.size:
                        acc[fire] = 0.0
                        eps_f = eps[fire]
                        kf = km[fire]
                        runs = row[fire] if compacted else fire  # rows of the batch
                        eps_t = motor[runs, kf]
                        eps_t *= sig_m
                        eps_t += 1.0
                        eps_t *= eps_f  # ε̃ = (1 + σ_m n) ε
                        km[fire] = kf + 1
                        gk = eps_t if K_one else K_code[fire] * eps_t
                        amp = (eps_f if K_one else K_code[fire] * eps_f) if planned else gk
                        fired_rows.append(runs)
                        fired_amp2.append(amp * amp)
                        win_G.add(fire, i, gk)
                        win_H.add(fire, i, eps_t)
                        if kf.max() + 1 >= n_motor:
                            pending = fire[kf + 1 >= n_motor]
            elif i >= d:  # continuous driver: δ̇(t) = Δδ(t − ΔT/2)/ΔT
                np.divide(ring_P[(i - d) % (d + 1)], dT, ddot)
                mul(ddot, ddot, t1)
                add(steer, t1, steer)
            # --- the sums behind the costs -------------------------------------------------------
            mul(e, e, t1)
            add(sum_e2, t1, sum_e2)
        else:  # the runs still going at n_max never reached the end of the track
            sel = np.flatnonzero(alive)
            rows = row[sel]
            out["n"][rows] = n_max
            out["sum_e2"][rows] = sum_e2[sel]
            out["steer"][rows] = steer[sel]
            out["n_adj"][rows] = km[sel]
            out["diverged"][rows] = 1.0
    if intermittent:  # Σ of each run's squared amplitudes, in the order they were made
        rows = np.concatenate(fired_rows) if fired_rows else np.zeros(0, np.int64)
        amp2 = np.concatenate(fired_amp2) if fired_amp2 else np.zeros(0)
        out["steer"] = np.bincount(rows, amp2, minlength=n_runs)
    return out
