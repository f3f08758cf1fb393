"""The LQG driver's compiled loop (``vvsteer.model.lqg``): one run, the engine's slot table and noise streams.

The run's parameters are rows of the engine's ``prm``/``iprm`` (``slots``), written by the engine's
packing; its numbers are the run's sensory block, drawn from the run's own stream as for the other
drivers (``streams.RunStreams``), two per step in the order ν_vis, ν_ves. A run of ``I_NMAX`` steps
reads 2·``I_NMAX`` numbers, so one block of that length serves every run.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from ..perception import vestibular_cue
from ..task import PATH_SINE, path_y
from ..vehicle import kinematics_step, vehicle_step
from .scalar import (
    _linear_filter_step,
    accumulate_run_sums,
    left_track,
    record_common,
    write_run_outputs,
)
from .slots import *  # noqa: F401,F403  the slot constants (P_*, I_*, O_*), KERNEL_CACHE

__all__ = ["LQG_SIGNALS", "lqg_kernel"]

#: Recorded columns of the LQG loop.
LQG_SIGNALS = ("t_s", "x_m", "y_m", "y_target_m", "psi_rad", "yaw_rate_rad_s", "omega_vis_rad_s",
               "omega_ves_rad_s", "omega_hat_rad_s", "steering_wheel_angle_rad", "steering_rate_rad_s", "v_y_m_s")


@njit(cache=KERNEL_CACHE)
def lqg_kernel(prm, iprm, n_delay, noise_sense, table, vesA, vesB, vesC, vesD, estF, estG, estH, estK, est_x0,
               Kx, Kb, Kp, Kp_sine, record, out):
    """One run of the LQG driver: ``prm``/``iprm`` rows of the engine's slot table, ``n_delay`` the control delay
    (steps), ``noise_sense`` the run's sensory block (ν_vis, ν_ves per step); fills ``out`` (the O_* slots N,
    SUM_E2, STEER = Σδ̇², DIVERGED, SSQ_VIS, SSQ_VES, SUM_R2, PEAK_R) and ``record`` (``LQG_SIGNALS``).

    For the sine path the preview term Σ_j Kp_j A sin(k(X + j v Δt)) is A[sin(kX) C + cos(kX) S] with
    ``Kp_sine`` = (C, S) = (Σ Kp_j cos(k j v Δt), Σ Kp_j sin(k j v Δt)); other paths sum the points.
    """
    dt = prm[P_DT]
    v = prm[P_V]
    alpha = prm[P_ALPHA]
    n_max = iprm[I_NMAX]
    d = n_delay
    kind = iprm[I_PATHKIND]
    pA, pD, pdx = prm[P_PATHA], prm[P_PATHD], prm[P_PATHDX]
    Np1 = Kp.size
    ves_state = np.zeros(vesA.shape[0])
    est_x = est_x0.copy()
    buf = np.zeros(d + 1)
    X, Y, psi = prm[P_X0], prm[P_Y0], prm[P_PSI0]
    vy = r = delta = delta_prev = 0.0  # the vehicle at rest, wheel centred
    rate = 0.0
    sum_e2 = steer = ssq_vis = ssq_ves = sum_r2 = peak_r = 0.0
    diverged = 0
    n = n_max
    do_record = iprm[I_RECORD] != 0
    for i in range(n_max):
        if i > 0:
            X, Y, psi = kinematics_step(X, Y, psi, math.cos(psi), math.sin(psi), v, vy, r, dt,
                                        iprm[I_SIDESLIP] != 0, iprm[I_SMALLANGLE] != 0)
            delta_prev = delta
            vy, r = vehicle_step(vy, r, delta, prm[P_A11], prm[P_A12], prm[P_A21], prm[P_A22],
                                 prm[P_B1], prm[P_B2], dt)
            delta = delta + rate * dt
        if X >= prm[P_LENGTH]:
            n = i
            break
        y_star = path_y(X, kind, pA, pD, pdx, table)
        e = Y - y_star
        if left_track(e, prm[P_EMAX], math.cos(psi), delta):
            diverged = 1
            n = i
            break
        # --- perception (as the engine): noisy cues, Kalman filter with the efference copy ---------
        nu_vis = prm[P_SIGVIS] * noise_sense[2 * i]  # the run's stream, in the order it was drawn: ν_vis, ν_ves
        nu_ves = prm[P_SIGVES] * noise_sense[2 * i + 1]
        om_body = _linear_filter_step(ves_state, r, vesA, vesB, vesC, vesD[0])
        om_vis = r + nu_vis
        om_ves = vestibular_cue(om_body, alpha, nu_ves, False)
        if i > 0:
            est_x[:] = estF @ est_x + estG * delta_prev
        z0 = om_vis - (estH[0] @ est_x)
        z1 = om_ves - (estH[1] @ est_x)
        est_x[:] = est_x + estK[:, 0] * z0 + estK[:, 1] * z1
        # --- optimal control: u = −K s with s = [v̂_y, r̂, ψ, Y, δ, pending u, previewed path] ---------
        u = -(Kx[0] * est_x[0] + Kx[1] * est_x[1] + Kx[2] * psi + Kx[3] * Y + Kx[4] * delta)
        for j in range(d):
            u -= Kb[j] * buf[j]
        if kind == PATH_SINE:
            ph = math.pi * X / pD
            u -= pA * (math.sin(ph) * Kp_sine[0] + math.cos(ph) * Kp_sine[1])
        else:
            for j in range(Np1):
                u -= Kp[j] * path_y(X + j * v * dt, kind, pA, pD, pdx, table)
        if d > 0:
            rate = buf[d - 1]
            for j in range(d - 1, 0, -1):
                buf[j] = buf[j - 1]
            buf[0] = u
        else:
            rate = u
        steer += rate * rate
        sum_e2, ssq_vis, ssq_ves, sum_r2, peak_r = accumulate_run_sums(sum_e2, ssq_vis, ssq_ves, sum_r2, peak_r,
                                                                       e, om_vis, om_ves, r)
        if do_record:
            record_common(record[i], i, dt, X, Y, y_star, psi, r, om_vis, om_ves, (est_x[1], delta, rate, vy))
    if not diverged and n == n_max:
        diverged = 1
    write_run_outputs(out, n, sum_e2, steer, diverged, ssq_vis, ssq_ves, sum_r2, peak_r)
