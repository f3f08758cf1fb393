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

from .model import SteeringConfig, per_run_values, prepare, run_prepared, run_seeds, simulate
from .model.drivers import ENGINE_DRIVERS
from .model.engine.dispatch import CHUNK, ChunkBuffers, fill_chunk, noise_block_sizes, noise_block_tiers
from .model.engine.lockstep import run_lockstep
from .model.engine.packing import batch_params
from .model.engine.streams import RunStreams, draw_noise
from .model.primitives import motor_primitive_rate, prediction_primitive
from .model.vehicle import discretise, steady_state_yaw_gain, vehicle_from_config

__all__ = ["DRIVERS", "SMALL_ANGLE", "SPEED_ROUNDS", "benchmark", "control_run", "engine_breakdown", "format_benchmark",
           "plain_run"]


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


def _control_setup(config: SteeringConfig) -> tuple:
    """What ``control_run`` builds once per configuration: (ContinuousLoop, its StateSpace, the run's noise
    block sizes)."""
    from .model.linear import continuous_loop

    loop = continuous_loop(config)
    return loop, loop.state_space(), noise_block_sizes(prepare(config))


def control_run(config: SteeringConfig, seed_sequence, setup=None) -> dict:
    """One continuous-driver run as python-control's ``forced_response`` of the discrete closed loop.

    The peer a control engineer would write: ``linear.continuous_loop(config).state_space()`` (the
    small-angle loop of the continuous driver, so ``kinematics="small_angle"`` and
    ``omega_star_mode="arc_small_angle"``) driven by the preview target y*(X_i + vT_P) and the cue noise on
    Δδ_i, w_i = −K(W_vis σ_vis ν_vis,i + W_ves σ_ves ν_ves,i), with the engine's noise numbers. Step 0, which
    the state-space form (state z_{i−1}) does not reach, is written out. ``setup`` reuses what
    ``_control_setup(config)`` built (the loop, its state space and the noise block sizes).
    """
    import control as ct

    from .model.linear import small_angle_positions

    c = config
    needed = {"driver": "continuous", "kinematics": "small_angle", "omega_star_mode": "arc_small_angle",
              "manoeuvre": "slalom", "start_state": "tangent", "vestibular_rescaling": False,
              "omega_star_noise": False}
    wrong = {k: getattr(c, k) for k, v in needed.items() if getattr(c, k) != v}
    if c.cueing.yaw_filter:
        wrong["cueing"] = c.cueing.kind
    if wrong:
        raise ValueError(f"control_run covers {needed} without a yaw washout; got {wrong}")
    loop, sys, (n_sense, n_motor) = _control_setup(c) if setup is None else setup
    sense, _ = draw_noise(seed_sequence, n_sense, n_motor)
    v, T_P, A_p, D, dt = c.speed_m_s, c.T_P_s, c.path_amplitude_m, c.cone_spacing_m, c.dt_s
    X = small_angle_positions(c.n_cones * D, v, dt)
    n = X.size
    y_star = A_p * np.sin(np.pi * X / D)
    y_target = A_p * np.sin(np.pi * (X + v * T_P) / D)
    sig = loop.noise_factor
    w = -loop.K_s * sig * (c.W_vis * c.sigma_vis_rad_s * sense[0:2 * n:2]
                           + (1.0 - c.W_vis) * c.sigma_ves_rad_s * sense[1:2 * n:2])
    z0 = np.zeros(loop.n_states)
    z0[0], z0[1] = 0.0, math.atan(A_p * math.pi / D)  # start_state "tangent"
    om_star0 = loop.preview_gain * ((y_target[0] - z0[0]) - v * T_P * z0[1]) / (v * T_P ** 2)
    z0[loop.index_delta_error] = loop.K_s * om_star0 + w[0]
    resp = ct.forced_response(sys, U=np.vstack([y_target[1:], w[1:]]), X0=z0)
    Y = np.concatenate([[z0[0]], resp.outputs[0]])
    ddot = np.concatenate([[0.0], resp.outputs[1]])
    J_path = float(np.mean((Y - y_star) ** 2))
    J_steer = float(np.sum(ddot ** 2) * loop.steer_cost_factor / (n * dt))
    return {"J_path": J_path, "J_steer": J_steer, "J_tot": c.k_path * J_path + c.k_steer_effective * J_steer,
            "n_samples": n}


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


#: Rounds of the engine/peer comparison; in each, every case's engine batch and peers run in turn, so the
#: rounds spread over several seconds and a slow phase of a shared host is unlikely to cover all of them.
SPEED_ROUNDS = 5
DRIVERS = ENGINE_DRIVERS
#: The small-angle options (linearised kinematics and ω̂*) of the frequency and OCP views.
SMALL_ANGLE = {"kinematics": "small_angle", "omega_star_mode": "arc_small_angle"}


def _cases() -> dict:
    """Benchmark cases: each driver with the default options, and with the small-angle ones."""
    cases = {drv: SteeringConfig(driver=drv) for drv in DRIVERS}
    cases.update({f"{drv}_small_angle": SteeringConfig(driver=drv, **SMALL_ANGLE) for drv in DRIVERS})
    return cases


def _control_batch(config: SteeringConfig, n_runs: int):
    """A function simulating ``n_runs`` continuous runs with python-control (``control_run``, one call a run)."""
    setup = _control_setup(config)
    seeds = run_seeds(12345, n_runs)
    return lambda: [control_run(config, s, setup) for s in seeds]


def benchmark(n_runs: int = 1000, n_plain: int = 10, scaling=(1, 4, 16), progress: bool = True) -> dict:
    """Runs per second of the engine and of its peers, in this process (best round of ``SPEED_ROUNDS``).

    Cases: each driver with the default options (engine, plain loop ``plain_run``, numpy peer) and with the
    small-angle options (engine, numpy peer; for the continuous driver also python-control's
    ``forced_response``, ``control_run``, over ``n_plain`` runs). ``speedup_<case>`` is against the plain
    loop, ``speedup_vs_numpy_<case>`` against the numpy peer, ``speedup_vs_control_continuous_small_angle``
    against python-control. ``<driver>_noise_us_per_run`` / ``_loop_us_per_run`` split the engine's time
    per run (``engine_breakdown``); ``numpy_<driver>_noise_us_per_run`` is the numpy peer's time drawing
    its numbers. ``scaling`` reports the engine's wall time for ``m × 100`` runs
    (``<driver>_scaling_wall_s``) and for runs ``m`` times as long (``m × 5`` cones, 100 runs;
    ``<driver>_step_scaling_wall_s``, with the steps per run in ``<driver>_step_scaling_steps``), to check
    that the cost is linear in runs and in steps.
    """
    from tqdm import tqdm

    out: dict = {"n_runs": n_runs, "n_plain_runs": n_plain, "n_numpy_runs": n_runs, "n_control_runs": n_plain,
                 "speed_rounds": SPEED_ROUNDS, "noise_fast_path": RunStreams().fast, "noise_path": RunStreams().path}
    plain_seeds = run_seeds(12345, n_plain)
    fns = {}
    for name, cfg in _cases().items():
        fns[name] = _engine_batch(cfg, n_runs)
        fns[f"numpy_{name}"] = _numpy_batch(cfg, n_runs)
        if name in DRIVERS:
            fns[f"plain_{name}"] = lambda cfg=cfg: [plain_run(cfg, s) for s in plain_seeds]
    fns["control_continuous_small_angle"] = _control_batch(_cases()["continuous_small_angle"], n_plain)
    keys = list(fns)
    with tqdm(total=SPEED_ROUNDS + 2 * len(DRIVERS), desc="bench", disable=not progress) as bar:
        times = dict(zip(keys, _best_times([fns[k] for k in keys], SPEED_ROUNDS, after_round=bar.update)))
        for k, t in times.items():
            n = n_plain if k.startswith(("plain_", "control_")) else n_runs
            out[f"{k}_runs_per_s"] = n / t
        for drv in DRIVERS:
            cfg = SteeringConfig(driver=drv)
            for key, us in engine_breakdown(cfg, min(n_runs, 256), repeat=SPEED_ROUNDS).items():
                out[f"{drv}_{key}"] = us
            out[f"numpy_{drv}_noise_us_per_run"] = 1e6 / n_runs * _best_times([_numpy_noise(cfg, n_runs)])[0]
            bar.update()
            sizes = [100 * m for m in scaling]
            wall = _best_times([_engine_batch(cfg, n) for n in sizes], repeat=2)
            out[f"{drv}_scaling_wall_s"] = {str(n): t for n, t in zip(sizes, wall)}
            longer = [cfg.replace(n_cones=5 * m) for m in scaling]
            wall = _best_times([_engine_batch(c, 100) for c in longer], repeat=2)
            out[f"{drv}_step_scaling_wall_s"] = {str(m): t for m, t in zip(scaling, wall)}
            out[f"{drv}_step_scaling_steps"] = {str(m): int(simulate(c, n_runs=1, seed=0).n_samples[0])
                                                for m, c in zip(scaling, longer)}
            bar.update()
    for name in _cases():
        if name in DRIVERS:
            out[f"speedup_{name}"] = out[f"{name}_runs_per_s"] / out[f"plain_{name}_runs_per_s"]
        out[f"speedup_vs_numpy_{name}"] = out[f"{name}_runs_per_s"] / out[f"numpy_{name}_runs_per_s"]
    out["speedup_vs_control_continuous_small_angle"] = (out["continuous_small_angle_runs_per_s"]
                                                        / out["control_continuous_small_angle_runs_per_s"])
    return out


def format_benchmark(b: dict) -> str:
    """The benchmark as text: one row per case and peer, then where an engine run's time goes."""
    lines = [f"{'case':<28}{'engine runs/s':>14}{'numpy peer':>12}{'engine/numpy':>14}{'plain loop':>12}"
             f"{'engine/plain':>14}"]
    for name in _cases():
        plain = (f"{b[f'plain_{name}_runs_per_s']:>12.1f}{b[f'speedup_{name}']:>13.0f}x" if name in DRIVERS
                 else f"{'':>12}{'':>14}")
        lines.append(f"{name:<28}{b[f'{name}_runs_per_s']:>14.0f}{b[f'numpy_{name}_runs_per_s']:>12.0f}"
                     f"{b[f'speedup_vs_numpy_{name}']:>13.1f}x{plain}")
    lines.append(f"python-control forced_response, continuous_small_angle: "
                 f"{b['control_continuous_small_angle_runs_per_s']:.1f} runs/s; the engine is "
                 f"{b['speedup_vs_control_continuous_small_angle']:.0f}x faster")
    for drv in DRIVERS:
        total = 1e6 / b[f"{drv}_runs_per_s"]
        noise, loop = b[f"{drv}_noise_us_per_run"], b[f"{drv}_loop_us_per_run"]
        lines.append(f"per {drv} run: {total:.0f} us = noise and inputs {noise:.0f} + compiled loop {loop:.0f} "
                     f"+ rest {total - noise - loop:.0f}; the numpy peer draws its numbers in "
                     f"{b[f'numpy_{drv}_noise_us_per_run']:.0f} us per run")
    for drv in DRIVERS:
        sc = b[f"{drv}_scaling_wall_s"]
        base_t = next(iter(sc.values()))
        ratios = ", ".join(f"{n} runs: {t:.3f} s ({t / base_t:.1f}x)" for n, t in sc.items())
        lines.append(f"linear cost in runs, {drv}: {ratios}")
        sc, steps = b[f"{drv}_step_scaling_wall_s"], b[f"{drv}_step_scaling_steps"]
        base_t = next(iter(sc.values()))
        ratios = ", ".join(f"{steps[m]} steps: {t:.3f} s ({t / base_t:.1f}x)" for m, t in sc.items())
        lines.append(f"linear cost in steps (100 runs), {drv}: {ratios}")
    for key in ("cpu_model", "load_average_1min"):
        if key in b:
            lines.append(f"{key}: {b[key]}")
    if not b["noise_fast_path"]:
        lines.append("noise: numpy's PCG64 seeding or state layout was not recognised; each run used the "
                     "public (slower) state setter")
    elif b.get("noise_path") == "container":
        lines.append("noise: the compiled PCG64/ziggurat did not reproduce numpy's numbers here; the runs' numbers "
                     "came from numba's Generator (slower)")
    return "\n".join(lines)
