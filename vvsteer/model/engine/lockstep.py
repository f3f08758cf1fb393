"""The compiled loop in lock-step: all runs of a chunk advance one time step together.

``run_lockstep`` computes exactly what ``scalar.run_kernel`` computes (same functions, same order of
floating-point operations, so the same numbers to the last bit), but turned inside out: each step
is a handful of loops over the runs of the chunk. Without branches in those loops LLVM vectorises
them across runs, which is where the speed comes from (docs/benchmarks.md). What happens rarely, an
adjustment onset (the superposition of G and H) and the end of a run, is done run by run after the
vectorised part of the step. A run that has ended keeps being stepped (its numbers are unused) and
contributes nothing more to its sums.

It covers the configurations the studies run in bulk: cue integration (``perception=
"cue_integration"``) without a motion-cueing/canal filter or lateral channel, and no time series.
Which option values it supports is declared with the options (``config.OPTIONS[name].lockstep``,
read by ``packing.lockstep_eligible``; ``tests/model/test_lockstep.py`` compares both kernels for
every option); ``dispatch`` sends everything else to ``scalar.run_kernel``.

Buffers are per run: the sensory noise block is a row of ``noise_sense`` (read one column per step),
the primitive superpositions live in rings of a power-of-two length per run.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from ..controllers import accumulator_step, continuous_rate, needed_adjustment
from ..perception import integrate_cues, vestibular_cue
from ..task import (PATH_SINE, arc_small_angle_yaw_rate, arc_yaw_rate, course_angle, course_direction,
                    desired_yaw_rate, path_y, preview_offset)
from ..vehicle import kinematics_step, vehicle_step
from .scalar import ROTATE_SERIES_MAX, _rotate, _rotate_series, run_flags, write_run_outputs
from .slots import *  # noqa: F401,F403  the slot constants (P_*, I_*, O_*), N_STEP_MAX, KERNEL_CACHE

__all__ = ["CHUNK", "run_lockstep"]

#: Runs per chunk (per kernel call). A compile-time constant here, in the module that compiles the
#: loops over it: numba's cache does not see changes to globals imported from other modules.
CHUNK = 32
_N_ROWS = 57  # rows of W named in run_lockstep


@njit(cache=KERNEL_CACHE)
def _ring_add(ring, j, R, start, amp, kernel, jk):
    """ring[j, (start + q) mod R] += amp·kernel[jk, q] (R a power of two), as two contiguous loops.

    Unsigned indices (see ``scalar.superpose``) let LLVM vectorise both loops.
    """
    ju, jku = np.uint64(j), np.uint64(jk)
    s = np.uint64(start & (R - 1))
    n = np.uint64(kernel.shape[1])
    n1 = min(n, np.uint64(R) - s)
    for q in range(n1):
        ring[ju, s + q] += amp * kernel[jku, q]
    for q in range(n1, n):
        ring[ju, q - n1] += amp * kernel[jku, q]


@njit(cache=KERNEL_CACHE, error_model="numpy")
def run_lockstep(prm, iprm, n_active, noise_sense, noise_motor, Gdot, H, table, adj_t, adj_amp, out):
    """Simulate runs 0 … n_active−1 of a chunk in lock-step (arguments as in ``scalar.run_kernel``)."""
    L = CHUNK  # every loop runs over the whole chunk (a constant trip count vectorises best)
    p, ip = prm[0], iprm[0]  # options shared by all runs of a chunk
    dt, v = p[P_DT], p[P_V]
    sig_star, sig_m, sig_n_step = p[P_SIGSTAR], p[P_SIGM], p[P_SIGN] * math.sqrt(dt)
    leak, gating, thresh, delta_T = p[P_LEAK], p[P_GATE], p[P_THRESH], p[P_DELTAT]
    intermittent, star_noise, acc_noise, sideslip, small_angle, course, persist, planned = run_flags(p, ip)
    omode = ip[I_OMODE]
    a11, a12, a21, a22, b1, b2 = p[P_A11], p[P_A12], p[P_A21], p[P_A22], p[P_B1], p[P_B2]
    n_max, n_s, n_m, d = ip[I_NMAX], ip[I_NS], ip[I_NM], ip[I_NDELAY]
    nG, nH = Gdot.size, H.shape[1]
    sine_path = ip[I_PATHKIND] == PATH_SINE
    path_kind = ip[I_PATHKIND]
    pA, pD, pdx = p[P_PATHA], p[P_PATHD], p[P_PATHDX]
    length, e_max = p[P_LENGTH], p[P_EMAX]
    refractory_steps = int(round(p[P_REFR] / dt))
    cap = adj_t.shape[1]
    n_sense, n_motor = noise_sense.shape[1], noise_motor.shape[1]
    kp = math.pi / pD

    # Every per-run number the vectorised loops touch is a row of one array, W: LLVM vectorises a
    # loop over runs only when it can rule out overlap between the arrays written, which it can for
    # rows of one array but not for two dozen separate arrays.
    n_ring_s, n_ring_d = n_s + 1, d + n_m + 1
    W = np.zeros((_N_ROWS + n_ring_s + n_ring_d, L))
    (X, Y, psi, cps, sps, cX, sX, cX_old, sX_old, cps_old, sps_old, h_X, h_psi, vy, r, delta, ddot_prev, A,
     eps_now, Pp_now, nu_vis, nu_ves, nu_star, nu_acc, last_adj, km, fire, alive, n_end, diverged, diverged_at,
     exhausted, sum_e2, steer, ssq_vis, ssq_ves, sum_r2, peak_r, alpha, W_vis, W_ves, K, k, K_code, T_P, sig_vis,
     sig_ves, rescale, cP, sP, y_star, y_t, om_star, om_vis, om_ves, P_now, R_res) = W[:_N_ROWS]
    for j in range(L):
        alpha[j], W_vis[j], W_ves[j] = prm[j, P_ALPHA], prm[j, P_WVIS], prm[j, P_WVES]
        K[j], k[j], K_code[j], T_P[j] = prm[j, P_K], prm[j, P_KACC], prm[j, P_KCODE], prm[j, P_TP]
        sig_vis[j], sig_ves[j] = prm[j, P_SIGVIS], prm[j, P_SIGVES]
        rescale[j] = 1.0 if iprm[j, I_RESCALE] != 0 else 0.0
        cP[j], sP[j] = math.cos(kp * v * T_P[j]), math.sin(kp * v * T_P[j])
        X[j], Y[j], psi[j] = p[P_X0], p[P_Y0], p[P_PSI0]
        cps[j], sps[j] = math.cos(p[P_PSI0]), math.sin(p[P_PSI0])
        cX[j], sX[j] = math.cos(kp * p[P_X0]), math.sin(kp * p[P_X0])
        last_adj[j] = -1e9
        alive[j] = 1.0 if j < n_active else 0.0  # rows past n_active are unused
        n_end[j] = n_max
        diverged_at[j] = -1.0
    n_adj = np.zeros(L, np.int64)
    any_rescale = False
    for j in range(n_active):
        any_rescale |= rescale[j] != 0.0
    fired = np.zeros(L + 1, np.int64)

    # rings per run for the superpositions of G (δ̇) and H (predicted Δδ): at least as long as the
    # span of steps a primitive reaches ahead; the sensory and continuous delays are rows of W
    RG = 1
    while RG < nG + n_m + 2:
        RG *= 2
    RH = 1
    while RH < nH + n_s + n_m + 2:
        RH *= 2
    Gdot2 = Gdot.reshape((1, nG))
    ddot_ring = np.zeros((L, RG + 8))  # padded: rows 2^n doubles apart would share L1 cache sets
    Pp_ring = np.zeros((L, RH + 8))
    # H_scaling="scaled_K_Gss_persist": steps ε̃·H(T_H) of the running residual sum R_res (scalar._run_one)
    Rp_ring = np.zeros((L, RH + 8 if persist else 1))
    ks = 0
    n_alive = n_active
    for i in range(n_max):
        # --- vehicle: explicit Euler, inputs from step i-1 -----------------------------------------
        if i > 0:
            if intermittent:  # ddot of step i−1 from the ring; its slot is free from now on
                slot = (i - 1) & (RG - 1)
                for j in range(L):
                    ddot_prev[j] = ddot_ring[j, slot]
                    ddot_ring[j, slot] = 0.0
            n_big = 0
            if sine_path and not sideslip and not small_angle:  # the default model: the loop below with these
                # options as constants (LLVM does not take the tests out of the loop itself)
                for j in range(L):
                    cX_old[j], sX_old[j], cps_old[j], sps_old[j] = cX[j], sX[j], cps[j], sps[j]
                    X_n, Y[j], psi_n = kinematics_step(X[j], Y[j], psi[j], cps[j], sps[j], v, vy[j], r[j], dt,
                                                       False, False)
                    hX = kp * (X_n - X[j])
                    hP = psi_n - psi[j]
                    n_big += (abs(hX) >= ROTATE_SERIES_MAX) + (abs(hP) >= ROTATE_SERIES_MAX)
                    cX[j], sX[j] = _rotate_series(cX[j], sX[j], hX)
                    cps[j], sps[j] = _rotate_series(cps[j], sps[j], hP)
                    h_X[j], h_psi[j] = hX, hP
                    X[j], psi[j] = X_n, psi_n
                    d_prev = delta[j]
                    vy[j], r[j] = vehicle_step(vy[j], r[j], d_prev, a11, a12, a21, a22, b1, b2, dt)
                    delta[j] = d_prev + ddot_prev[j] * dt
            else:
                for j in range(L):  # position, heading and their cos/sin, then the vehicle's states
                    cX_old[j], sX_old[j], cps_old[j], sps_old[j] = cX[j], sX[j], cps[j], sps[j]
                    X_n, Y[j], psi_n = kinematics_step(X[j], Y[j], psi[j], cps[j], sps[j], v, vy[j], r[j], dt,
                                                       sideslip, small_angle)
                    hX = kp * (X_n - X[j]) if sine_path else 0.0
                    hP = psi_n - psi[j]
                    n_big += (abs(hX) >= ROTATE_SERIES_MAX) + (abs(hP) >= ROTATE_SERIES_MAX)
                    cX[j], sX[j] = _rotate_series(cX[j], sX[j], hX)
                    cps[j], sps[j] = _rotate_series(cps[j], sps[j], hP)
                    h_X[j], h_psi[j] = hX, hP
                    X[j], psi[j] = X_n, psi_n
                    d_prev = delta[j]
                    vy[j], r[j] = vehicle_step(vy[j], r[j], d_prev, a11, a12, a21, a22, b1, b2, dt)
                    delta[j] = d_prev + ddot_prev[j] * dt
            if n_big:  # a step too large for the series somewhere: those runs again, exactly
                for j in range(L):
                    if sine_path:
                        cX[j], sX[j] = _rotate(cX_old[j], sX_old[j], h_X[j])
                    cps[j], sps[j] = _rotate(cps_old[j], sps_old[j], h_psi[j])
            if (i & 255) == 0:  # remove the rounding drift of the recurrences
                for j in range(L):
                    nrm = math.sqrt(cps[j] * cps[j] + sps[j] * sps[j])
                    cps[j], sps[j] = cps[j] / nrm, sps[j] / nrm
                    nrm = math.sqrt(cX[j] * cX[j] + sX[j] * sX[j])
                    cX[j], sX[j] = cX[j] / nrm, sX[j] / nrm
        # --- task: the path at X and at the preview point X + vT_P ---------------------------------
        if sine_path:
            for j in range(L):
                y_star[j] = pA * sX[j]
                y_t[j] = pA * (sX[j] * cP[j] + cX[j] * sP[j])
        else:
            for j in range(L):
                y_star[j] = path_y(X[j], path_kind, pA, pD, pdx, table)
                y_t[j] = path_y(X[j] + v * T_P[j], path_kind, pA, pD, pdx, table)
        # --- ends: track finished, diverged, noise used up (in this order of priority) --------------
        out_of_noise = ks + N_STEP_MAX > n_sense
        n_stop = 0
        for j in range(L):  # a branch-free test; the bookkeeping below only in the (rare) steps where runs stop
            bad = (not abs(Y[j] - y_star[j]) <= e_max) | (cps[j] <= 0.0) | (not abs(delta[j]) < math.inf)
            n_stop += (alive[j] != 0.0) & ((X[j] >= length) | bad | out_of_noise | (km[j] >= n_motor))
        if n_stop:
            for j in range(L):
                if alive[j] == 0.0:
                    continue
                done = X[j] >= length
                bad = (not abs(Y[j] - y_star[j]) <= e_max) | (cps[j] <= 0.0) | (not math.isfinite(delta[j]))
                dry = out_of_noise | (km[j] >= n_motor)
                if done | bad | dry:
                    n_end[j] = i
                    alive[j] = 0.0
                    n_alive -= 1
                    if not done:
                        if bad:
                            diverged[j] = 1.0
                            diverged_at[j] = i
                        else:
                            exhausted[j] = 1.0
        if n_alive == 0:
            break
        # --- this step's noise (the same positions of every run's block) ---------------------------
        for j in range(L):
            nu_vis[j] = noise_sense[j, ks]
            nu_ves[j] = noise_sense[j, ks + 1]
        ks += 2
        if star_noise:
            for j in range(L):
                nu_star[j] = noise_sense[j, ks]
            ks += 1
        if intermittent and i > 0:
            if acc_noise:
                for j in range(L):
                    nu_acc[j] = noise_sense[j, ks]
                ks += 1
            slot = i & (RH - 1)  # predicted Δδ at step i; the slot of step i−1 is free
            for j in range(L):
                Pp_now[j] = Pp_ring[j, slot]
                Pp_ring[j, (i - 1) & (RH - 1)] = 0.0
            if persist:
                for j in range(L):
                    R_res[j] += Rp_ring[j, slot]
                    Rp_ring[j, (i - 1) & (RH - 1)] = 0.0
                    Pp_now[j] += R_res[j]
        # --- task: desired yaw rate ----------------------------------------------------------------
        if course:  # ω̂* with the course χ = ψ + atan2(v_y, v) for ψ (the angle itself only in mode 1)
            for j in range(L):
                c_ref, s_ref = course_direction(cps[j], sps[j], v, vy[j])
                chi = course_angle(psi[j], v, vy[j]) if omode == 1 else psi[j]
                om_star[j] = desired_yaw_rate(X[j], Y[j], chi, c_ref, s_ref, y_t[j], v, T_P[j], omode)
        elif omode == 0:
            for j in range(L):
                dx, dy = preview_offset(Y[j], cps[j], sps[j], y_t[j], v, T_P[j])
                om_star[j] = arc_yaw_rate(dx, dy, v)
        elif omode == 1:
            for j in range(L):
                om_star[j] = arc_small_angle_yaw_rate(Y[j], psi[j], y_t[j], v, T_P[j])
        else:
            for j in range(L):
                om_star[j] = desired_yaw_rate(X[j], Y[j], psi[j], cps[j], sps[j], y_t[j], v, T_P[j], omode)
        if star_noise:
            for j in range(L):
                om_star[j] += sig_star * nu_star[j]
        # --- perception and Eq. 1 ------------------------------------------------------------------
        for j in range(L):  # (without the division of the rescaling when no run of the chunk uses it)
            om_vis[j] = r[j] + sig_vis[j] * nu_vis[j]
            om_ves[j] = vestibular_cue(r[j], alpha[j], sig_ves[j] * nu_ves[j], any_rescale and rescale[j] != 0.0)
            om_hat = integrate_cues(om_vis[j], om_ves[j], W_vis[j], W_ves[j])
            P_now[j] = needed_adjustment(om_hat, om_star[j], K[j])
        if n_s > 0:  # sensory delay: the controller sees Δδ of n_s steps ago
            P_raw_w, P_raw_r = W[_N_ROWS + i % n_ring_s], W[_N_ROWS + (i - n_s) % n_ring_s]
            for j in range(L):
                P_raw_w[j] = P_now[j]
                P_now[j] = P_raw_r[j] if i >= n_s else 0.0
        # --- controller ----------------------------------------------------------------------------
        n_fire = 0
        if intermittent:
            if i > 0:
                for j in range(L):
                    eps = P_now[j] - Pp_now[j]
                    noise = sig_n_step * nu_acc[j] if acc_noise else 0.0
                    A_j = accumulator_step(A[j], eps, k[j], leak, gating, noise, dt)
                    f = (alive[j] != 0.0) & (abs(A_j) >= thresh) & (i - last_adj[j] >= refractory_steps)
                    A[j] = A_j
                    eps_now[j] = eps
                    fire[j] = 1.0 if f else 0.0
                    n_fire += f
        else:
            P_del_w = W[_N_ROWS + n_ring_s + i % n_ring_d]
            P_del_r = W[_N_ROWS + n_ring_s + (i - d - n_m) % n_ring_d]
            started = i >= d + n_m
            for j in range(L):
                P_del_w[j] = P_now[j]
                rate = continuous_rate(P_del_r[j], delta_T) if started else 0.0
                ddot_prev[j] = rate
                steer[j] += rate * rate if alive[j] != 0.0 else 0.0
        # --- sums behind the costs and the reliabilities -------------------------------------------
        for j in range(L):  # scalar.accumulate_run_sums; an ended run adds +0.0 (its sums are never −0.0)
            on = alive[j] != 0.0
            e, r_j = Y[j] - y_star[j], r[j]
            d_vis, d_ves = om_vis[j] - r_j, om_ves[j] - r_j
            sum_e2[j] += e * e if on else 0.0
            ssq_vis[j] += d_vis * d_vis if on else 0.0
            ssq_ves[j] += d_ves * d_ves if on else 0.0
            sum_r2[j] += r_j * r_j if on else 0.0
            # peak_r ≥ +0 (numba's max(a, b) keeps a unless b > a, so a NaN |ω| never enters), so max(peak_r, 0)
            # and peak_r + 0 are peak_r; the + 0.0 keeps LLVM from storing the max as a masked store
            peak_r[j] = max(peak_r[j], abs(r_j) if on else 0.0) + 0.0
        # --- adjustment onsets, run by run ---------------------------------------------------------
        if n_fire:
            n_fire = 0
            for j in range(L):  # indices of the runs that fire, without a branch per run
                fired[n_fire] = j
                n_fire += fire[j] != 0.0
            for f in range(n_fire):
                j = fired[f]
                A[j] = 0.0
                last_adj[j] = i
                eps = eps_now[j]
                eps_t = (1.0 + sig_m * noise_motor[j, int(km[j])]) * eps
                km[j] += 1.0
                g = K_code[j] * eps_t
                if n_adj[j] < cap:
                    adj_t[j, n_adj[j]] = i * dt
                    adj_amp[j, n_adj[j]] = g
                n_adj[j] += 1
                amp = K_code[j] * eps if planned else g
                steer[j] += amp * amp
                _ring_add(ddot_ring, j, RG, i + n_m, g, Gdot2, 0)
                _ring_add(Pp_ring, j, RH, i + n_s + n_m, eps_t, H, j)
                if persist:
                    Rp_ring[j, (i + n_s + n_m + nH) & (RH - 1)] += eps_t * H[j, nH - 1]
    for j in range(n_active):
        o = out[j]
        if alive[j] != 0.0:
            n_end[j] = n_max
            diverged[j] = 1.0  # never reached the end of the track
            diverged_at[j] = n_max
        write_run_outputs(o, n_end[j], sum_e2[j], steer[j] * prm[j, P_STEERFAC], diverged[j], ssq_vis[j],
                          ssq_ves[j], sum_r2[j], peak_r[j])
        o[O_NADJ] = n_adj[j]
        o[O_DIVERGED_AT] = diverged_at[j]
        o[O_EXHAUSTED] = exhausted[j]
