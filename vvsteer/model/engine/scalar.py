"""The scalar kernel: task → vehicle → perception → controller → costs, run by run (paper §2.1, docs/model.md).

``run_kernel`` only composes the small compiled functions of the model modules; each equation lives
in its own module. It implements every option. One call simulates a chunk of up to
``lockstep.CHUNK`` runs, one after the other (so the per-call overhead is shared); every run has its
own parameters (rows of ``prm``/``iprm``, columns named in ``slots``), its own buffers and its own
standard-normal numbers, drawn beforehand from the run's numpy ``Generator`` (see
``streams.draw_noise``): a sensory block consumed in a fixed order (per step ν_vis, ν_ves, [ν_star],
[ν_oto], [n_acc]) and a motor block (one number per adjustment). A run's numbers are therefore the
same whichever chunk or batch it is simulated in. A run that would need more numbers than its blocks
hold (a step draws at most ``N_STEP_MAX``) stops with ``O_EXHAUSTED`` set, and the caller repeats it
with larger blocks.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from ..controllers import accumulator_step, continuous_rate, needed_adjustment
from ..perception import integrate_cues, vestibular_cue
from ..task import PATH_SINE, course_angle, course_direction, desired_yaw_rate, path_y
from ..vehicle import kinematics_step, vehicle_step
from .slots import *  # noqa: F401,F403  the slot constants (P_*, I_*, L_*, O_*), N_STEP_MAX, KERNEL_CACHE

__all__ = ["ROTATE_SERIES_MAX", "accumulate_run_sums", "filter_series", "left_track", "record_common",
           "recorded_vestibular_cue", "row_prefixes", "run_flags", "run_kernel", "superpose", "tilt_command",
           "tilt_step_limited", "write_run_outputs"]


@njit(cache=KERNEL_CACHE)
def _linear_filter_step(x, u, A, B, C, D):
    """One step of a discrete LTI filter x⁺ = A x + B u, y = C x + D u (returns y; x updated)."""
    y = D * u
    for j in range(x.size):
        y += C[j] * x[j]
    if x.size:
        xn = A @ x + B * u
        x[:] = xn
    return y


@njit(cache=KERNEL_CACHE)
def filter_series(u, A, B, C, D0):
    """The kernel's discrete filter (``_linear_filter_step``, from rest) over a whole input series u.

    Gives, bit for bit, the values the kernel computes step by step (e.g. the built-in washout's
    output, ``vvsteer.model.motion.cued_motion``).
    """
    x = np.zeros(A.shape[0])
    y = np.empty(u.size)
    for i in range(u.size):
        y[i] = u[i] if x.size == 0 else _linear_filter_step(x, u[i], A, B, C, D0)
    return y


@njit(cache=KERNEL_CACHE)
def accumulate_run_sums(sum_e2, ssq_vis, ssq_ves, sum_r2, peak_r, e, om_vis, om_ves, r):
    """Per-step sums behind J_path (Σe²), Eq. 4's reliabilities (Σ(ω̂_cue − ω)²), Σω² and the peak |ω|."""
    return (sum_e2 + e * e, ssq_vis + (om_vis - r) * (om_vis - r), ssq_ves + (om_ves - r) * (om_ves - r),
            sum_r2 + r * r, max(peak_r, abs(r)))


@njit(cache=KERNEL_CACHE, inline="always")
def run_flags(prm, iprm):
    """A run's yes/no options from its ``prm``/``iprm`` rows: (intermittent driver, noise on ω̂*,
    accumulator noise σ_n > 0, sideslip, small-angle kinematics, ω̂* from the course, H persisting
    (``scaled_K_Gss_persist``), planned steering cost)."""
    return (iprm[I_DRIVER] == 0, iprm[I_STARNOISE] != 0, prm[P_SIGN] > 0.0, iprm[I_SIDESLIP] != 0,
            iprm[I_SMALLANGLE] != 0, iprm[I_OMEGAREF] != 0, iprm[I_HPERSIST] != 0, iprm[I_PLANNED] != 0)


@njit(cache=KERNEL_CACHE, inline="always")
def left_track(e, e_max, cos_psi, delta):
    """Divergence test of a step (docs/model.md): |e| > e_max (or e NaN), the heading turned back
    (cos ψ ≤ 0) or a non-finite steering angle δ."""
    return not (abs(e) <= e_max) or cos_psi <= 0.0 or not math.isfinite(delta)


@njit(cache=KERNEL_CACHE, inline="always")
def record_common(rec, i, dt, X, Y, y_star, psi, r, om_vis, om_ves, rest):
    """One recorded row: the columns every driver shares, 0–7 (t = iΔt [s], X, Y, y* [m], ψ [rad], ω,
    ω̂_vis, ω̂_ves [rad/s]), then the driver's own values ``rest`` (a tuple of floats) from column 8 on
    (``model.result.SIGNALS``, ``lqg.LQG_SIGNALS``)."""
    rec[0] = i * dt
    rec[1] = X
    rec[2] = Y
    rec[3] = y_star
    rec[4] = psi
    rec[5] = r
    rec[6] = om_vis
    rec[7] = om_ves
    for q in range(len(rest)):
        rec[8 + q] = rest[q]


@njit(cache=KERNEL_CACHE, inline="always")
def write_run_outputs(out, n, sum_e2, steer, diverged, ssq_vis, ssq_ves, sum_r2, peak_r):
    """The O_* slots every driver fills: steps n, Σe², the steering sum, diverged, the cue sums
    Σ(ω̂_vis − ω)², Σ(ω̂_ves − ω)², Σω² and the peak |ω| (``accumulate_run_sums``)."""
    out[O_N] = n
    out[O_SUM_E2] = sum_e2
    out[O_STEER] = steer
    out[O_DIVERGED] = diverged
    out[O_SSQ_VIS] = ssq_vis
    out[O_SSQ_VES] = ssq_ves
    out[O_SUM_R2] = sum_r2
    out[O_PEAK_R] = peak_r


@njit(cache=KERNEL_CACHE)
def recorded_vestibular_cue(omega_platform, alpha, nu_ves, rescale):
    """ω̂_ves from a recorded platform yaw rate ω_p, which holds the motion gain α already: ω_p + ν_ves;
    with rescaling (mechanism B) (ω_p + ν_ves)/α (0 at α = 0), as ``perception.vestibular_cue``."""
    z = omega_platform + nu_ves
    if rescale:
        return z / alpha if alpha > 0.0 else 0.0
    return z


@njit(cache=KERNEL_CACHE)
def tilt_command(a_lowpass, g_acc):
    """Tilt-coordination command θ_cmd = asin(G_a L(s) a_y / g), clipped to ±90°."""
    x = a_lowpass / g_acc
    return math.asin(min(1.0, max(-1.0, x)))


@njit(cache=KERNEL_CACHE)
def tilt_step_limited(theta, theta_cmd, max_step):
    """Cab tilt following its command with |θ̇| ≤ θ̇_max (max_step = θ̇_max Δt)."""
    return theta + min(max_step, max(-max_step, theta_cmd - theta))


ROTATE_SERIES_MAX = 0.05  # |h| below which _rotate uses the Taylor series


@njit(cache=KERNEL_CACHE, inline="always")
def _rotate_series(c, s, h):
    """(cos(θ+h), sin(θ+h)) from (cos θ, sin θ) with the Taylor series of sin h, cos h (|h| < 0.05)."""
    h2 = h * h
    sh = h * (1.0 - h2 * (1.0 / 6.0) * (1.0 - h2 * (1.0 / 20.0) * (1.0 - h2 * (1.0 / 42.0))))
    ch = 1.0 - h2 * 0.5 * (1.0 - h2 * (1.0 / 12.0) * (1.0 - h2 * (1.0 / 30.0) * (1.0 - h2 * (1.0 / 56.0))))
    return c * ch - s * sh, s * ch + c * sh


@njit(cache=KERNEL_CACHE)
def _rotate(c, s, h):
    """(cos(θ+h), sin(θ+h)) from (cos θ, sin θ): angle addition, with a Taylor series for small h.

    The loop keeps cos/sin of the heading and of the slalom phase πX/D up to date this way
    instead of calling sin/cos several times per step (the series is exact to ~1e-18 for |h| < 0.05).
    """
    if abs(h) < ROTATE_SERIES_MAX:
        return _rotate_series(c, s, h)
    sh, ch = math.sin(h), math.cos(h)
    return c * ch - s * sh, s * ch + c * sh


@njit(cache=KERNEL_CACHE)
def superpose(out, start, amp, kernel):
    """out[start + q] += amp·kernel[q]: one primitive added to a buffer from its onset ``start``.

    The indices are unsigned, which spares numba's negative-index wrap-around and lets LLVM
    vectorise the loop.
    """
    s = np.uint64(start)
    for q in range(np.uint64(kernel.size)):
        out[s + q] += amp * kernel[q]


@njit(cache=KERNEL_CACHE)
def row_prefixes(a, b, n):
    """(2, Σn): the first n[j] entries of each row j of ``a`` (row 0) and ``b`` (row 1), run after run."""
    out = np.empty((2, n.sum()))
    s = 0
    for j in range(n.size):
        for q in range(n[j]):
            out[0, s + q] = a[j, q]
            out[1, s + q] = b[j, q]
        s += n[j]
    return out


@njit(cache=KERNEL_CACHE, error_model="numpy")
def run_kernel(prm, iprm, n_active, noise_sense, noise_motor, Gdot, H, table, vesA, vesB, vesC, vesD,
               lateral, lat_prm, motion_yaw, motion_fy, estF, estG, estH, estK, est_x0, record, adj_t, adj_amp,
               out):
    """Simulate runs 0 … n_active−1 of a chunk; row j of every array belongs to run j.

    ``motion_yaw``, ``motion_fy``: the recorded platform yaw rate (rad/s) and lateral specific force
    (m/s²) at steps 0, 1, … (shared by the runs; read when ``iprm[I_MOTION]``, else empty).
    """
    for j in range(n_active):
        _run_one(prm[j], iprm[j], noise_sense[j], noise_motor[j], Gdot, H[j], table, vesA, vesB, vesC,
                 vesD, lateral, lat_prm, motion_yaw, motion_fy, estF[j], estG[j], estH[j], estK[j], est_x0[j],
                 record[j], adj_t[j], adj_amp[j], out[j])


@njit(cache=KERNEL_CACHE, error_model="numpy")
def _run_one(prm, iprm, noise_sense, noise_motor, Gdot, H, table, vesA, vesB, vesC, vesD,
             lateral, lat_prm, motion_yaw, motion_fy, estF, estG, estH, estK, est_x0, record, adj_t, adj_amp,
             out):
    """One run; fills ``out`` (O_* slots), ``record`` (when ``iprm[I_RECORD]``) and the adjustments.

    With ``iprm[I_MOTION]`` the vestibular stimulus is the recording, read at step i: the platform yaw
    rate ω_p,i (already scaled: ω̂_ves = S(ω_p) + ν_ves, divided by α under rescaling; ``ves*`` then
    hold only the canal dynamics S) and the felt lateral specific force f_y,i (no built-in lateral
    cueing, so no cab tilt: θ is NaN where tilt coordination would run). A run that needs a step
    beyond the recording stops with ``O_MOTION_ENDED`` set.
    """
    dt = prm[P_DT]
    v = prm[P_V]
    T_P = prm[P_TP]
    alpha = prm[P_ALPHA]
    W_vis = prm[P_WVIS]
    W_ves = prm[P_WVES]
    K = prm[P_K]  # the K in P = Δδ = −K(ω̂ − ω̂*): K, or 1 under k_acts_on="yaw_rate_error"
    k = prm[P_KACC]
    K_code = prm[P_KCODE]
    sig_vis, sig_ves, sig_star = prm[P_SIGVIS], prm[P_SIGVES], prm[P_SIGSTAR]
    sig_m, sig_n_step = prm[P_SIGM], prm[P_SIGN] * math.sqrt(dt)
    leak, gating, thresh, delta_T = prm[P_LEAK], prm[P_GATE], prm[P_THRESH], prm[P_DELTAT]
    intermittent, star_noise, acc_noise, sideslip, small_angle, course, persist, planned = run_flags(prm, iprm)
    rescale = iprm[I_RESCALE] != 0
    omode = iprm[I_OMODE]
    estimator = iprm[I_ESTIMATOR] != 0
    a11, a12, a21, a22, b1, b2 = prm[P_A11], prm[P_A12], prm[P_A21], prm[P_A22], prm[P_B1], prm[P_B2]
    n_max = iprm[I_NMAX]
    n_s = iprm[I_NS]
    n_m = iprm[I_NM]
    d = iprm[I_NDELAY]
    nG = Gdot.size
    nH = H.size
    nv = vesA.shape[0]
    path_kind = iprm[I_PATHKIND]
    sine_path = path_kind == PATH_SINE
    pA, pD, pdx = prm[P_PATHA], prm[P_PATHD], prm[P_PATHDX]
    length = prm[P_LENGTH]
    e_max = prm[P_EMAX]
    refractory_steps = int(round(prm[P_REFR] / dt))
    cap = adj_t.size
    do_record = iprm[I_RECORD] != 0
    n_sense, n_motor = noise_sense.size, noise_motor.size
    recorded = iprm[I_MOTION] != 0
    n_motion = motion_yaw.size
    motion_ended = 0

    P = np.zeros(n_max)  # Δδ as seen by the controller (after the sensory delay)
    ddot = np.zeros(n_max + nG + n_m + 1)
    Pp = np.zeros(n_max + nH + n_s + n_m + 1)
    # H_scaling="scaled_K_Gss_persist": ε̃_j·H(T_H) from T_H after adjustment j on, as steps of a running sum R
    Rp = np.zeros(Pp.size if persist else 0)
    R = 0.0
    pred = 0.0  # P̂ = P_p, the predicted Δδ
    P_raw = np.zeros(n_s + 1)  # ring buffer for the sensory delay
    ves_state = np.zeros(nv)
    est_x = est_x0.copy()
    # lateral channel: translational washout, tilt coordination, otolith (cueing.lateral_channel)
    hpA, hpB, hpC, hpD, lpA, lpB, lpC, lpD, oA, oB, oC, oD = lateral
    lat_on = lat_prm[L_ON] != 0.0
    G_a, tilt_on, tilt_step, g_acc, sig_oto = (lat_prm[L_GAIN], lat_prm[L_TILT] != 0.0, lat_prm[L_RATE_STEP],
                                              lat_prm[L_G], lat_prm[L_SIGOTO])
    hp_state = np.zeros(hpA.shape[0])
    lp_state = np.zeros(lpA.shape[0])
    oto_state = np.zeros(oA.shape[0])
    theta = 0.0
    if recorded and lat_on and tilt_on:
        theta = math.nan  # the recording's f_y holds whatever tilt the platform made
    a_y = 0.0
    f_y = 0.0
    z_oto = 0.0
    n_meas = estH.shape[0]
    z = np.zeros(max(n_meas, 3))

    X, Y, psi = prm[P_X0], prm[P_Y0], prm[P_PSI0]
    cps, sps = math.cos(psi), math.sin(psi)
    kp = math.pi / pD
    cX, sX = math.cos(kp * X), math.sin(kp * X)  # phase of the slalom at X
    cP, sP = math.cos(kp * v * T_P), math.sin(kp * v * T_P)  # phase advance of the preview point
    vy = r = delta = delta_prev = 0.0  # the vehicle at rest, wheel centred
    A = 0.0
    last_adj = -(10 ** 9)
    n_adj = 0
    ks = 0  # next unused sensory / motor number
    km = 0
    sum_e2 = steer = ssq_vis = ssq_ves = sum_r2 = peak_r = 0.0  # the sums of write_run_outputs
    diverged = 0
    diverged_at = -1
    exhausted = 0
    n = n_max
    for i in range(n_max):
        # --- vehicle: explicit Euler, inputs from step i-1 -----------------------------------------
        if i > 0:
            X_new, Y, psi_new = kinematics_step(X, Y, psi, cps, sps, v, vy, r, dt, sideslip, small_angle)
            if sine_path:
                cX, sX = _rotate(cX, sX, kp * (X_new - X))
            cps, sps = _rotate(cps, sps, psi_new - psi)
            if (i & 255) == 0:  # remove the rounding drift of the recurrences
                nrm = math.sqrt(cps * cps + sps * sps)
                cps, sps = cps / nrm, sps / nrm
                nrm = math.sqrt(cX * cX + sX * sX)
                cX, sX = cX / nrm, sX / nrm
            X, psi = X_new, psi_new
            delta_prev = delta
            vy, r = vehicle_step(vy, r, delta_prev, a11, a12, a21, a22, b1, b2, dt)
            delta = delta_prev + ddot[i - 1] * dt
        if X >= length:
            n = i
            break
        if sine_path:
            y_star = pA * sX
            y_t = pA * (sX * cP + cX * sP)  # y*(X + v T_P)
        else:
            y_star = path_y(X, path_kind, pA, pD, pdx, table)
            y_t = path_y(X + v * T_P, path_kind, pA, pD, pdx, table)
        e = Y - y_star
        if left_track(e, e_max, cps, delta):
            diverged = 1
            diverged_at = i
            n = i
            break
        if ks + N_STEP_MAX > n_sense or km >= n_motor:  # noise blocks used up: the caller repeats the run
            exhausted = 1
            n = i
            break
        if recorded and i >= n_motion:  # the recording ends before the run: the caller refuses the batch
            motion_ended = 1
            n = i
            break
        # --- task: desired yaw rate ----------------------------------------------------------------
        if course:  # ω̂* with the course χ = ψ + atan2(v_y, v) for ψ (the angle itself only in mode 1)
            c_ref, s_ref = course_direction(cps, sps, v, vy)
            chi = course_angle(psi, v, vy) if omode == 1 else psi
            om_star = desired_yaw_rate(X, Y, chi, c_ref, s_ref, y_t, v, T_P, omode)
        else:
            om_star = desired_yaw_rate(X, Y, psi, cps, sps, y_t, v, T_P, omode)
        # --- perception ----------------------------------------------------------------------------
        nu_vis = sig_vis * noise_sense[ks]
        nu_ves = sig_ves * noise_sense[ks + 1]
        ks += 2
        if star_noise:
            om_star += sig_star * noise_sense[ks]
            ks += 1
        om_vis = r + nu_vis
        if not recorded:
            om_body = r if nv == 0 else _linear_filter_step(ves_state, r, vesA, vesB, vesC, vesD[0])
            om_ves = vestibular_cue(om_body, alpha, nu_ves, rescale)
        else:  # recorded platform yaw rate (scaled by its α already), through the canals only
            om_p = motion_yaw[i]
            om_body = om_p if nv == 0 else _linear_filter_step(ves_state, om_p, vesA, vesB, vesC, vesD[0])
            om_ves = recorded_vestibular_cue(om_body, alpha, nu_ves, rescale)
            f_y = motion_fy[i]
        if lat_on:  # lateral specific force of the vehicle, as cued in the cab, through the otoliths
            a_y = a11 * vy + a12 * r + b1 * delta + v * r  # a_y = v̇_y + u r
            if not recorded:
                a_p = G_a * _linear_filter_step(hp_state, a_y, hpA, hpB, hpC, hpD[0])
                if tilt_on:
                    lp = G_a * _linear_filter_step(lp_state, a_y, lpA, lpB, lpC, lpD[0])
                    theta = tilt_step_limited(theta, tilt_command(lp, g_acc), tilt_step)
                f_y = a_p + g_acc * math.sin(theta)
            z_oto = _linear_filter_step(oto_state, f_y, oA, oB, oC, oD[0]) + sig_oto * noise_sense[ks]
            ks += 1
        if not estimator:
            om_hat = integrate_cues(om_vis, om_ves, W_vis, W_ves)
        else:  # linear (steady-state Kalman) estimator driven by the efference copy δ_{i-1}
            if i > 0:
                est_x[:] = estF @ est_x + estG * delta_prev
            z[0], z[1], z[2] = om_vis, om_ves, z_oto
            innov = z[:n_meas] - estH @ est_x
            est_x[:] = est_x + estK @ innov
            om_hat = est_x[1]
        # --- controller ----------------------------------------------------------------------------
        dd_now = needed_adjustment(om_hat, om_star, K)
        if n_s == 0:
            Pi = dd_now
        else:  # sensory delay: the controller sees Δδ of n_s steps ago
            P_raw[i % (n_s + 1)] = dd_now
            Pi = P_raw[(i - n_s) % (n_s + 1)] if i >= n_s else 0.0
        P[i] = Pi
        if intermittent:
            pred = Pp[i]
            if persist:
                R += Rp[i]
                pred += R
            if i > 0:
                eps = Pi - pred
                noise = 0.0
                if acc_noise:
                    noise = sig_n_step * noise_sense[ks]
                    ks += 1
                A = accumulator_step(A, eps, k, leak, gating, noise, dt)
                if abs(A) >= thresh and i - last_adj >= refractory_steps:
                    A = 0.0
                    last_adj = i
                    eps_t = (1.0 + sig_m * noise_motor[km]) * eps
                    km += 1
                    g = K_code * eps_t
                    if n_adj < cap:
                        adj_t[n_adj] = i * dt
                        adj_amp[n_adj] = g
                    n_adj += 1
                    amp = K_code * eps if planned else g
                    steer += amp * amp
                    superpose(ddot, i + n_m, g, Gdot)
                    superpose(Pp, i + n_s + n_m, eps_t, H)
                    if persist:
                        Rp[i + n_s + n_m + nH] += eps_t * H[nH - 1]
        else:
            idx = i - d - n_m
            ddot[i] = continuous_rate(P[idx], delta_T) if idx >= 0 else 0.0
            steer += ddot[i] * ddot[i]
        # --- bookkeeping for costs and reweighting -------------------------------------------------
        sum_e2, ssq_vis, ssq_ves, sum_r2, peak_r = accumulate_run_sums(sum_e2, ssq_vis, ssq_ves, sum_r2, peak_r,
                                                                       e, om_vis, om_ves, r)
        if do_record:
            record_common(record[i], i, dt, X, Y, y_star, psi, r, om_vis, om_ves,
                          (om_hat, om_star, delta, ddot[i], Pi, A, vy, a_y, f_y, theta, z_oto, pred))
    if not diverged and not exhausted and n == n_max:
        diverged = 1  # never reached the end of the track
        diverged_at = n_max
    write_run_outputs(out, n, sum_e2, steer * prm[P_STEERFAC], diverged, ssq_vis, ssq_ves, sum_r2, peak_r)
    out[O_NADJ] = n_adj
    out[O_DIVERGED_AT] = diverged_at
    out[O_EXHAUSTED] = exhausted
    out[O_MOTION_ENDED] = motion_ended
