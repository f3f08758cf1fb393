"""The one table of the kernels' parameter slots, outputs and recorded signals.

Every compiled kernel of the engine reads its per-run parameters from two rows, ``prm`` (floats)
and ``iprm`` (integers), and writes its results into a row ``out``; the lateral (otolith) channel
has a row ``lat_prm`` of its own. Which quantity sits in which column is declared here once, as a
table of ``(constant, source)`` pairs; the named constants (``P_DT``, ``I_NMAX``, ``O_N``, …) are
generated from it, in the table's order. ``source`` says where ``packing`` takes the value from:

* the name of a ``SteeringConfig`` field (or property): the config's value, or, for a per-run
  parameter, the run's value (bools become 0/1);
* the name of a quantity derived by ``packing`` (a key of ``packing.SHARED`` or ``packing.PER_RUN_DERIVED``);
* ``None``: written by the dispatcher chunk by chunk (``I_RECORD``).

Adding an option to the kernels is therefore: the config field, a line in ``FLOAT_SLOTS`` or
``INT_SLOTS`` naming it, and the kernel line that reads ``prm[P_…]``.

**Numba's cache.** ``njit(cache=True)`` keys a cached kernel on the modification time and size of
the kernel's own source file only, and freezes the module globals it reads (the slot constants) into
the compiled code: a changed table imported from this module would leave the cached kernels reading
stale columns. So the engine's kernel modules get a cache whose freshness stamp is their file's
stamp *and* ``TABLE_DIGEST``, a hash of every table below: ``_install_cache_locator`` puts, in front
of numba's own cache locators, a subclass of each that answers for the files of this package only
and adds the digest to their stamp. A changed table thus recompiles every kernel of the package. If
numba's caching internals are not the expected ones, ``KERNEL_CACHE`` is False and the kernels are
compiled without a cache (correct, only slower to start). The kernel modules import this module
before any of their ``njit`` decorators run (the locator is chosen when a kernel is decorated).
"""
from __future__ import annotations

import hashlib
import os

__all__ = ["FLOAT_SLOTS", "INT_SLOTS", "LATERAL_SLOTS", "OUTPUTS", "SIGNALS", "N_PRM", "N_IPRM", "N_LAT", "N_OUT",
           "N_SIG", "N_STEP_MAX", "SCALAR_ONLY", "TABLE_DIGEST", "KERNEL_CACHE", "slot_sources"]

#: Float parameter slots (row ``prm``): (constant, source).
FLOAT_SLOTS = (
    ("P_DT", "dt_s"),  # Δt (s)
    ("P_V", "speed_m_s"),  # v (m/s)
    ("P_TP", "T_P_s"),  # preview time T_P (s), per run
    ("P_ALPHA", "alpha"),  # motion scaling α, per run
    ("P_WVIS", "W_vis_used"),  # W_vis as used (1 at α = 0 under rescaling, B_alpha0="vis_only"), per run
    ("P_WVES", "W_ves_used"),  # 1 − W_vis as used, per run
    ("P_K", "K_gain"),  # the K of P = Δδ = −K(ω̂ − ω̂*) (1 under k_acts_on="yaw_rate_error"), per run
    ("P_KACC", "k"),  # accumulator gain k, per run
    ("P_SIGVIS", "sigma_vis_step"),  # per-sample σ_vis (noise_mode), per run
    ("P_SIGVES", "sigma_ves_step"),  # per-sample σ_ves, per run
    ("P_SIGSTAR", "sigma_star_step"),  # per-sample σ of ω̂* noise
    ("P_SIGM", "sigma_m"),  # motor noise σ_m
    ("P_SIGN", "sigma_n"),  # accumulator noise σ_n
    ("P_LEAK", "leak"),  # λ
    ("P_GATE", "gating"),  # ε₀
    ("P_REFR", "refractory_s"),  # Δ_min (s)
    ("P_DELTAT", "delta_T_s"),  # ΔT (s)
    ("P_THRESH", "threshold"),  # accumulator threshold
    ("P_KCODE", "K_code"),  # gain applied to ε̃ at an adjustment (K under k_acts_on="yaw_rate_error"), per run
    ("P_EMAX", "max_lateral_error_m"),  # divergence bound |y − y*| (m)
    ("P_LENGTH", "path_length_m"),  # end of the track X (m)
    ("P_X0", "X0"),  # start state (m, m, rad)
    ("P_Y0", "Y0"),
    ("P_PSI0", "psi0"),
    ("P_A11", "a11"),  # vehicle ẋ = A x + b δ, x = (v_y, r)
    ("P_A12", "a12"),
    ("P_A21", "a21"),
    ("P_A22", "a22"),
    ("P_B1", "b1"),
    ("P_B2", "b2"),
    ("P_PATHA", "path_a"),  # path arguments of ``task.path_y``
    ("P_PATHD", "path_d"),
    ("P_PATHDX", "path_dx"),
    ("P_STEERFAC", "steer_factor"),  # J_steer's unit and time-average factor
)

#: Integer parameter slots (row ``iprm``): (constant, source).
INT_SLOTS = (
    ("I_DRIVER", "driver_code"),  # 0 intermittent, 1 continuous (``drivers``)
    ("I_OMODE", "omega_star_mode_code"),  # ``task.OMEGA_STAR_MODES``
    ("I_STARNOISE", "omega_star_noise"),
    ("I_SIDESLIP", "sideslip"),
    ("I_RESCALE", "vestibular_rescaling"),  # per run
    ("I_NDELAY", "n_delay_steps"),  # continuous driver's delay ΔT/2 (steps)
    ("I_NS", "n_sensory_delay"),  # τ_s (steps)
    ("I_NM", "n_motor_delay"),  # τ_m (steps)
    ("I_PATHKIND", "path_kind"),
    ("I_NMAX", "n_max"),  # step limit 1.5·n_nominal + 200
    ("I_PLANNED", "planned_amplitude"),  # steer_cost_amplitude="planned"
    ("I_ESTIMATOR", "estimator"),  # perception="kalman": the linear estimator
    ("I_RECORD", None),  # record this run's time series (set chunk by chunk)
    ("I_SMALLANGLE", "small_angle"),  # kinematics="small_angle"
    ("I_OMEGAREF", "course_reference"),  # omega_star_reference="course"
    ("I_HPERSIST", "H_persist"),  # H_scaling="scaled_K_Gss_persist"
    ("I_MOTION", None),  # recorded platform motion replaces the cued stimulus (set by ``dispatch.with_motion``)
)

#: Lateral (otolith) channel slots (row ``lat_prm``, built by ``cueing.lateral_channel``).
LATERAL_SLOTS = ("L_ON", "L_GAIN", "L_TILT", "L_RATE_STEP", "L_G", "L_SIGOTO")

#: Kernel outputs (row ``out``).
OUTPUTS = ("O_N", "O_SUM_E2", "O_STEER", "O_NADJ", "O_DIVERGED", "O_SSQ_VIS", "O_SSQ_VES", "O_SUM_R2", "O_PEAK_R",
           "O_DIVERGED_AT", "O_EXHAUSTED", "O_MOTION_ENDED")

#: Columns of the recorded time series (``record`` array), in order.
SIGNALS = ("t_s", "x_m", "y_m", "y_target_m", "psi_rad", "yaw_rate_rad_s", "omega_vis_rad_s",
           "omega_ves_rad_s", "omega_hat_rad_s", "omega_star_rad_s", "steering_wheel_angle_rad",
           "steering_rate_rad_s", "delta_error_rad", "accumulator", "v_y_m_s", "a_y_m_s2",
           "f_y_cued_m_s2", "tilt_rad", "otolith_m_s2", "predicted_delta_rad")

#: Slots only the scalar kernel reads: a run that sets any of them is never sent to the lock-step kernel
#: (``dispatch.run_chunk``). ``I_MOTION``: the recorded platform motion (``vvsteer.model.motion``), an input
#: table indexed by the step, which ``O_MOTION_ENDED`` reports as too short.
SCALAR_ONLY = ("I_MOTION", "O_MOTION_ENDED")

#: Most sensory numbers one step draws (ν_vis, ν_ves, ν_star, ν_oto, n_acc): a run stops as exhausted
#: when fewer are left in its block.
N_STEP_MAX = 5

N_PRM, N_IPRM, N_LAT, N_OUT, N_SIG = len(FLOAT_SLOTS), len(INT_SLOTS), len(LATERAL_SLOTS), len(OUTPUTS), len(SIGNALS)


def _generate() -> dict:
    names = {}
    for table in ([c for c, _ in FLOAT_SLOTS], [c for c, _ in INT_SLOTS], LATERAL_SLOTS, OUTPUTS):
        for index, name in enumerate(table):
            if name in names:
                raise ValueError(f"slot {name} declared twice")
            names[name] = index
    return names


_CONSTANTS = _generate()
globals().update(_CONSTANTS)
__all__ += sorted(_CONSTANTS)

#: Hash of every table of this module: part of the numba cache stamp of the engine's kernels.
TABLE_DIGEST = hashlib.sha256(repr((FLOAT_SLOTS, INT_SLOTS, LATERAL_SLOTS, OUTPUTS, SIGNALS, N_STEP_MAX)).encode()
                              ).hexdigest()[:16]


def slot_sources(table) -> dict:
    """``{constant index: source}`` of ``FLOAT_SLOTS`` or ``INT_SLOTS``.

    Parameters
    ----------
    table : tuple of (str, str or None)
        ``FLOAT_SLOTS`` or ``INT_SLOTS``.

    Returns
    -------
    dict
        Column index → source name (None: filled by the dispatcher).
    """
    return {i: src for i, (_, src) in enumerate(table)}


_PACKAGE_DIR = os.path.dirname(os.path.abspath(__file__))


def _install_cache_locator() -> bool:
    """Put slot-table-aware variants of numba's cache locators first (see the module docstring)."""
    try:
        from numba.core import caching

        impl = getattr(caching, "CacheImpl", None) or getattr(caching, "_CacheImpl")
        classes = impl._locator_classes
        if any(getattr(k, "_vvsteer_slots", False) for k in classes):
            return True

        class _WithSlotTable:
            _vvsteer_slots = True

            @classmethod
            def from_function(cls, py_func, py_file):
                if os.path.dirname(os.path.abspath(py_file)) != _PACKAGE_DIR:
                    return None
                return super().from_function(py_func, py_file)

            def get_source_stamp(self):
                return super().get_source_stamp(), TABLE_DIGEST

        wrapped = [type(f"SlotTable{k.__name__}", (_WithSlotTable, k), {}) for k in classes]
        classes[:0] = wrapped
        return True
    except (ImportError, AttributeError, TypeError):
        return False


#: Whether the engine's kernels use numba's cache (with the slot table in its stamp).
KERNEL_CACHE = _install_cache_locator()
