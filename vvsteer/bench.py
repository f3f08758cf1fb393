"""``vvsteer bench``: speed of the compiled engine against a plain per-step Python loop.

``plain_run`` is an independent, straightforward transcription of the model's per-step algorithm
(docs/model.md), written the way a one-off research script would be (numpy state vectors, slices
for the primitive superposition). It lives here, not in the library: it is the reference the
engine is checked against (tests/model/test_engine.py::test_engine_equals_plain_loop) and the
baseline of the speed-up. It supports the slalom with exact kinematics, per-sample noise,
``k_acts_on="delta_error"``, no leak/gating/accumulator noise/delays, and the options ``sideslip``,
``omega_star_mode``, ``omega_star_reference``, ``start_state`` and ``H_scaling`` (a persisting H as
a slice to the end of the run).
"""
from __future__ import annotations

import math
import time

import numpy as np

from .model import SteeringConfig, prepare, run_prepared, run_seeds, per_run_values
from .model.drivers import ENGINE_DRIVERS
from .model.engine.dispatch import CHUNK, ChunkBuffers, fill_chunk, noise_block_sizes, noise_block_tiers
from .model.engine.lockstep import run_lockstep
from .model.engine.packing import batch_params
from .model.engine.streams import RunStreams, draw_noise
from .model.primitives import motor_primitive_rate, prediction_primitive
from .model.vehicle import discretise, steady_state_yaw_gain, vehicle_from_config

__all__ = ["DRIVERS", "SPEED_ROUNDS", "benchmark", "engine_breakdown", "format_benchmark", "plain_run"]


def plain_run(config: SteeringConfig, seed_sequence) -> dict:
    """One run of the model as a plain Python loop; same noise streams as the engine."""
    c = config
    n_sense, n_motor = noise_block_sizes(prepare(config))
    sense, motor = draw_noise(seed_sequence, n_sense, n_motor)
    sense, motor = iter(sense), iter(motor)
    veh = vehicle_from_config(c)
    A_veh, b_veh = np.asarray(veh.A), np.asarray(veh.B)[:, 0]
    F, g = discretise(veh, c.dt_s)
    Gdot = motor_primitive_rate(c.delta_T_s, c.dt_s)
    scale = 1.0 if c.H_scaling == "normalised" else c.K_s * steady_state_yaw_gain(veh)
    H = prediction_primitive(F, g, c.delta_T_s, c.dt_s, c.H_duration_s, scale=scale)
    persist = c.H_scaling == "scaled_K_Gss_persist"  # H = 1 − K·G_ss from T_H on
    if persist:
        H[-1] = 1.0 - scale
    dt, v, T_P, A_p, D = c.dt_s, c.speed_m_s, c.T_P_s, c.path_amplitude_m, c.cone_spacing_m
    L = c.n_cones * D
    intermittent = c.driver == "intermittent"
    sideslip, course, omode = c.sideslip, c.omega_star_reference == "course", c.omega_star_mode
    d = int(round(c.delta_T_s / 2 / dt))
    X, Y, psi = {"tangent": (0.0, 0.0, math.atan(A_p * math.pi / D)), "straight": (0.0, 0.0, 0.0),
                 "apex": (D / 2, A_p, 0.0)}[c.start_state]
    n_max = int(1.5 * math.ceil((L - X) / (v * dt))) + 200
    q = np.zeros(2)
    delta = 0.0
    acc = 0.0
    ddot = np.zeros(n_max + Gdot.size + 1)
    Pp = np.zeros(n_max + H.size + 1)
    P = []
    err2, steer, adjustments, delta_log, Pp_log = [], 0.0, [], [], []
    for i in range(n_max):
        if i > 0:
            if sideslip:
                X, Y = (X + (v * math.cos(psi) - q[0] * math.sin(psi)) * dt,
                        Y + (v * math.sin(psi) + q[0] * math.cos(psi)) * dt)
            else:
                X, Y = X + v * math.cos(psi) * dt, Y + v * math.sin(psi) * dt
            psi = psi + q[1] * dt
            q = q + (A_veh @ q + b_veh * delta) * dt
            delta = delta + ddot[i - 1] * dt
        if X >= L:
            break
        y_star = A_p * math.sin(math.pi * X / D)
        # desired yaw rate: arc through the path point v*T_P ahead, tangent to the heading or the course
        ref = psi + math.atan2(q[0], v) if course else psi
        xt = X + v * T_P
        yt = A_p * math.sin(math.pi * xt / D)
        dx = math.cos(ref) * (xt - X) + math.sin(ref) * (yt - Y)
        dy = -math.sin(ref) * (xt - X) + math.cos(ref) * (yt - Y)
        if omode == "arc":
            om_star = 2 * v * dy / (dx ** 2 + dy ** 2)
        elif omode == "arc_small_angle":
            om_star = 2 * ((yt - Y) - v * T_P * ref) / (v * T_P ** 2)
        else:
            om_star = math.atan2(dy, dx) / T_P
        r = q[1]
        om_vis = r + c.sigma_vis_rad_s * next(sense)
        om_ves = c.alpha * r + c.sigma_ves_rad_s * next(sense)
        om_hat = c.W_vis * om_vis + (1 - c.W_vis) * om_ves
        P.append(-c.K_s * (om_hat - om_star))
        if intermittent:
            if i > 0:
                eps = P[i] - Pp[i]
                acc += c.k * eps * dt
                if abs(acc) >= c.threshold:
                    acc = 0.0
                    eps_t = (1 + c.sigma_m * next(motor)) * eps
                    adjustments.append((i * dt, eps_t))
                    steer += eps_t ** 2
                    ddot[i:i + Gdot.size] += eps_t * Gdot
                    Pp[i:i + H.size] += eps_t * H
                    if persist:
                        Pp[i + H.size:] += eps_t * H[-1]
        else:
            ddot[i] = P[i - d] / c.delta_T_s if i >= d else 0.0
            steer += ddot[i] ** 2
        err2.append((Y - y_star) ** 2)
        delta_log.append(delta)
        Pp_log.append(Pp[i] if intermittent else 0.0)
    n = len(err2)
    J_path = sum(err2) / n
    J_steer = steer / (n * dt)
    k_steer = c.k_steer_effective
    return {"J_path": J_path, "J_steer": J_steer, "J_tot": c.k_path * J_path + k_steer * J_steer,
            "n_samples": n, "adjustments": adjustments, "delta": np.array(delta_log),
            "predicted": np.array(Pp_log)}


def _best_times(fns, repeat: int = 3, after_round=None) -> list[float]:
    """Best wall time of each function over ``repeat`` rounds, the functions taking turns in each round
    (so a change in the machine's load affects them alike)."""
    best = [math.inf] * len(fns)
    for _ in range(repeat):
        for q, fn in enumerate(fns):
            t0 = time.perf_counter()
            fn()
            best[q] = min(best[q], time.perf_counter() - t0)
        if after_round is not None:
            after_round()
    return best


def _engine_batch(config: SteeringConfig, n_runs: int):
    """A function simulating ``n_runs`` runs through the engine (compiled and warmed up here)."""
    prep = prepare(config)
    seeds = run_seeds(12345, n_runs)
    values = per_run_values(config, n_runs, {})
    run_prepared(prep, seeds[:2], per_run_values(config, 2, {}))
    return lambda: run_prepared(prep, seeds, values)


def _numpy_batch(config: SteeringConfig, n_runs: int):
    """A function simulating ``n_runs`` runs with the vectorised-numpy peer, all runs as arrays in one call
    (``numpy_peers.run_prepared_numpy``: the same seeds and noise numbers as the engine batch).

    One core: numpy's ufuncs are single-threaded, and the peer's only BLAS call (2×2 @ 2×n) is far below
    OpenBLAS's threading threshold.
    """
    from .numpy_peers import run_prepared_numpy

    prep = prepare(config)
    seeds = run_seeds(12345, n_runs)
    values = per_run_values(config, n_runs, {})
    return lambda: run_prepared_numpy(prep, seeds, values)


def _numpy_noise(config: SteeringConfig, n_runs: int):
    """A function drawing the numbers of ``n_runs`` runs as the numpy peer does (numpy's ``Generator``)."""
    from .numpy_peers import draw_noise_numpy

    seeds = run_seeds(12345, n_runs)
    blocks = noise_block_tiers(prepare(config))[0]
    return lambda: draw_noise_numpy(seeds, *blocks)


def engine_breakdown(config: SteeringConfig, n_runs: int = 256, repeat: int = 3) -> dict:
    """µs per run spent filling the chunks' inputs (the runs' noise, parameter rows) and in the compiled
    loop, timed chunk by chunk in one pass as ``run_prepared`` makes it; best pass of ``repeat``.

    The rest of an engine run (results, Python) is the engine's time per run minus these.
    """
    prep = prepare(config)
    seeds = run_seeds(12345, n_runs)
    values = per_run_values(config, n_runs, {})
    buf = ChunkBuffers(prep, noise_block_tiers(prep)[0])
    batch = batch_params(prep, values)
    chunks = [list(range(s, min(s + CHUNK, n_runs))) for s in range(0, n_runs, CHUNK)]
    best = (math.inf, math.inf)
    for _ in range(repeat + 1):  # the first pass compiles / warms up
        t_fill = t_loop = 0.0
        for idx in chunks:
            t0 = time.perf_counter()
            fill_chunk(prep, seeds, values, idx, 0, buf, batch)
            t1 = time.perf_counter()
            run_lockstep(buf.prm, buf.iprm, len(idx), buf.noise_s, buf.noise_m, prep.Gdot, buf.H, prep.table,
                         buf.adj_t, buf.adj_amp, buf.out)
            t_fill, t_loop = t_fill + t1 - t0, t_loop + time.perf_counter() - t1
        best = min(best, (t_fill, t_loop), key=sum)
    return {"noise_us_per_run": 1e6 * best[0] / n_runs, "loop_us_per_run": 1e6 * best[1] / n_runs}


#: Rounds of the engine/plain-loop comparison; in each, both drivers' engine batch and plain loop run
#: in turn, so the rounds spread over several seconds and a slow phase of a shared host is unlikely to
#: cover all of them.
SPEED_ROUNDS = 5
DRIVERS = ENGINE_DRIVERS


def benchmark(n_runs: int = 1000, n_plain: int = 10, scaling=(1, 4, 16), progress: bool = True) -> dict:
    """Runs per second of the engine, the plain loop and the numpy peer, both drivers, in this process (best
    round); ``numpy_{driver}_noise_us_per_run`` is the part of a numpy-peer run spent drawing its numbers.

    ``scaling`` reports the engine's wall time for ``n × 100`` runs to check linear cost.
    """
    from tqdm import tqdm

    out: dict = {"n_runs": n_runs, "n_plain_runs": n_plain, "n_numpy_runs": n_runs, "speed_rounds": SPEED_ROUNDS,
                 "noise_fast_path": RunStreams().fast, "noise_path": RunStreams().path}
    plain_seeds = run_seeds(12345, n_plain)
    fns = []
    for drv in DRIVERS:
        cfg = SteeringConfig(driver=drv)
        fns += [_engine_batch(cfg, n_runs), lambda cfg=cfg: [plain_run(cfg, s) for s in plain_seeds],
                _numpy_batch(cfg, n_runs)]
    with tqdm(total=SPEED_ROUNDS + 2 * len(DRIVERS), desc="bench", disable=not progress) as bar:
        times = _best_times(fns, SPEED_ROUNDS, after_round=bar.update)
        for q, drv in enumerate(DRIVERS):
            out[f"{drv}_runs_per_s"] = n_runs / times[3 * q]
            out[f"plain_{drv}_runs_per_s"] = n_plain / times[3 * q + 1]
            out[f"numpy_{drv}_runs_per_s"] = n_runs / times[3 * q + 2]
        for drv in DRIVERS:
            cfg = SteeringConfig(driver=drv)
            for key, us in engine_breakdown(cfg, min(n_runs, 256)).items():
                out[f"{drv}_{key}"] = us
            out[f"numpy_{drv}_noise_us_per_run"] = 1e6 / n_runs * _best_times([_numpy_noise(cfg, n_runs)])[0]
            bar.update()
            sizes = [100 * m for m in scaling]
            wall = _best_times([_engine_batch(cfg, n) for n in sizes], repeat=2)
            out[f"{drv}_scaling_wall_s"] = {str(n): t for n, t in zip(sizes, wall)}
            bar.update()
    for drv in DRIVERS:
        out[f"speedup_{drv}"] = out[f"{drv}_runs_per_s"] / out[f"plain_{drv}_runs_per_s"]
        out[f"speedup_vs_numpy_{drv}"] = out[f"{drv}_runs_per_s"] / out[f"numpy_{drv}_runs_per_s"]
    return out


def format_benchmark(b: dict) -> str:
    lines = [f"{'driver':<14}{'engine runs/s':>15}{'plain runs/s':>14}{'speed-up':>10}"]
    for drv in DRIVERS:
        lines.append(f"{drv:<14}{b[f'{drv}_runs_per_s']:>15.0f}{b[f'plain_{drv}_runs_per_s']:>14.1f}"
                     f"{b[f'speedup_{drv}']:>9.0f}x")
    for drv in DRIVERS:
        lines.append(f"numpy peer ({b['n_numpy_runs']} runs as arrays), {drv}: {b[f'numpy_{drv}_runs_per_s']:.0f} "
                     f"runs/s ({1e6 / b[f'numpy_{drv}_runs_per_s']:.0f} us per run, of which drawing the numbers "
                     f"{b[f'numpy_{drv}_noise_us_per_run']:.0f}); the engine is "
                     f"{b[f'speedup_vs_numpy_{drv}']:.1f}x faster")
    for drv in DRIVERS:
        total = 1e6 / b[f"{drv}_runs_per_s"]
        noise, loop = b[f"{drv}_noise_us_per_run"], b[f"{drv}_loop_us_per_run"]
        lines.append(f"per {drv} run: {total:.0f} us = noise and inputs {noise:.0f} + compiled loop {loop:.0f} "
                     f"+ rest {total - noise - loop:.0f}")
    for drv in DRIVERS:
        sc = b[f"{drv}_scaling_wall_s"]
        base_t = next(iter(sc.values()))
        ratios = ", ".join(f"{n} runs: {t:.3f} s ({t / base_t:.1f}x)" for n, t in sc.items())
        lines.append(f"linear cost, {drv}: {ratios}")
    if not b["noise_fast_path"]:
        lines.append("noise: numpy's PCG64 seeding or state layout was not recognised; each run used the "
                     "public (slower) state setter")
    elif b.get("noise_path") == "container":
        lines.append("noise: the compiled PCG64/ziggurat did not reproduce numpy's numbers here; the runs' numbers "
                     "came from numba's Generator (slower)")
    return "\n".join(lines)
