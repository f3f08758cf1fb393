"""The kernels' inputs: ``prepare`` (what all runs of a batch share) and the per-run parameter rows.

One packing path, driven by the slot table (``slots.FLOAT_SLOTS``, ``slots.INT_SLOTS``): every
column's value is looked up by the slot's source, first among the run's per-run values
(``per_run_values``), then among the quantities derived here (``SHARED``, ``PER_RUN_DERIVED``), then
as a ``SteeringConfig`` field or property. ``prepare`` writes the shared columns once
(``Prepared.prm``/``iprm``); ``batch_params`` writes the whole rows of every run of a batch.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np

from ..config import PER_RUN, SteeringConfig, lockstep_supported, per_run_values
from ..manoeuvres import path_from_config
from ..perception import per_sample_std
from ..primitives import motor_primitive_rate, prediction_primitive
from ..task import OMEGA_STAR_MODES
from ..vehicle import (discretise, has_internal_state, steady_state_yaw_gain, system_record,
                       vehicle_from_config, vehicle_from_system)
from . import slots as S

__all__ = ["PER_RUN", "PER_RUN_DERIVED", "Prepared", "SHARED", "batch_params", "estimator_for", "lockstep_eligible",
           "per_run_values", "prepare", "scaled_H"]


@dataclass
class Prepared:
    """Everything the kernels need that is shared by all runs of a batch (built once by ``prepare``)."""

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
    lockstep: bool = False  # runs may go through lockstep.run_lockstep (``lockstep_eligible``)
    vehicle: object = None  # the continuous [v_y, r] vehicle (control.StateSpace) the rows were built from
    systems: dict = field(default_factory=dict)  # user-supplied systems: {"vehicle"/"washout": system_record}


def _driver_code(c: SteeringConfig) -> int:
    from ..drivers import kernel_code

    return kernel_code(c.driver)


#: Quantities of the shared slots derived from the config, the path and the vehicle:
#: name → function(ctx) with ctx a dict holding ``config``, ``path``, ``A``, ``b``, ``start``, ``path_args``,
#: ``n_nominal``.
SHARED = {
    "sigma_star_step": lambda x: per_sample_std(x["config"].sigma_star_rad_s, x["config"].dt_s,
                                                x["config"].noise_mode),
    "path_length_m": lambda x: x["path"].length_m,
    "X0": lambda x: x["start"][0],
    "Y0": lambda x: x["start"][1],
    "psi0": lambda x: x["start"][2],
    "a11": lambda x: x["A"][0, 0],
    "a12": lambda x: x["A"][0, 1],
    "a21": lambda x: x["A"][1, 0],
    "a22": lambda x: x["A"][1, 1],
    "b1": lambda x: x["b"][0],
    "b2": lambda x: x["b"][1],
    "path_a": lambda x: x["path_args"][1],
    "path_d": lambda x: x["path_args"][2],
    "path_dx": lambda x: x["path_args"][3],
    "steer_factor": lambda x: _steer_factor(x["config"]),
    "driver_code": lambda x: _driver_code(x["config"]),
    "omega_star_mode_code": lambda x: OMEGA_STAR_MODES[x["config"].omega_star_mode],
    "n_sensory_delay": lambda x: int(round(x["config"].tau_s / x["config"].dt_s)),
    "n_motor_delay": lambda x: int(round(x["config"].tau_m / x["config"].dt_s)),
    "path_kind": lambda x: x["path_args"][0],
    "n_max": lambda x: int(1.5 * x["n_nominal"]) + 200,
    "planned_amplitude": lambda x: int(x["config"].steer_cost_amplitude == "planned"),
    "estimator": lambda x: 0 if x["config"].perception == "cue_integration" else 1,
    "small_angle": lambda x: int(x["config"].kinematics == "small_angle"),
    "course_reference": lambda x: int(x["config"].omega_star_reference == "course"),
    "H_persist": lambda x: int(x["config"].H_scaling == "scaled_K_Gss_persist"),
}


def _steer_factor(c: SteeringConfig) -> float:
    """J_steer's factor: (180/π)² under steer_cost_units="deg", times Δt for the continuous time average."""
    unit = (180.0 / math.pi) ** 2 if c.steer_cost_units == "deg" else 1.0
    cont_avg = c.driver == "continuous" and c.steer_cost_cont_sum == "time_average"
    return unit * (c.dt_s if cont_avg else 1.0)


def _W_vis_used(c: SteeringConfig, v: dict) -> np.ndarray:
    """W_vis per run; at α = 0 under vestibular rescaling (undefined cue) B_alpha0="vis_only" gives W_ves = 0."""
    W_vis = np.array(v["W_vis"], float)
    at_zero = np.asarray(v["vestibular_rescaling"], bool) & (v["alpha"] == 0.0)
    if np.any(at_zero):
        if c.B_alpha0 == "skip":
            raise ValueError("vestibular_rescaling at alpha=0 is undefined (B_alpha0='skip')")
        W_vis[at_zero] = 1.0
    return W_vis


def _delta_error(c: SteeringConfig) -> bool:
    return c.k_acts_on == "delta_error" or c.driver == "continuous"


#: Quantities of the per-run slots derived from the runs' values: name → function(config, values) with
#: ``values`` the ``per_run_values`` (plus ``W_vis_used``, computed first).
PER_RUN_DERIVED = {
    "W_ves_used": lambda c, v: 1.0 - v["W_vis_used"],
    # P = Δδ = −K(ω̂ − ω̂*), or −(ω̂ − ω̂*) for k_acts_on="yaw_rate_error" (then K multiplies ε̃)
    "K_gain": lambda c, v: v["K_s"] if _delta_error(c) else 1.0,
    "K_code": lambda c, v: 1.0 if _delta_error(c) else v["K_s"],
    "sigma_vis_step": lambda c, v: per_sample_std(v["sigma_vis_rad_s"], c.dt_s, c.noise_mode),
    "sigma_ves_step": lambda c, v: per_sample_std(v["sigma_ves_rad_s"], c.dt_s, c.noise_mode),
}


def _pack(table, row: np.ndarray, lookup) -> None:
    """Write every column of ``row`` (1-D or 2-D, runs × slots) whose source ``lookup`` knows."""
    for index, (_, source) in enumerate(table):
        if source is None:
            continue
        found, value = lookup(source)
        if found:
            row[..., index] = value


def _config_value(config: SteeringConfig, source: str):
    if not hasattr(config, source):
        raise AttributeError(f"slot source {source!r} is neither a derived quantity nor a SteeringConfig field")
    value = getattr(config, source)
    return int(value) if isinstance(value, bool) else value


def prepare(config: SteeringConfig, path=None, vehicle=None, washout=None) -> Prepared:
    """Build the kernel inputs shared by all runs of a batch.

    Parameters
    ----------
    config : SteeringConfig
        The model.
    path : task.DesiredPath, optional
        Replaces the config's manoeuvre (e.g. ``task.table_path``).
    vehicle : control.StateSpace or control.TransferFunction, optional
        A user-supplied continuous vehicle instead of ``config.vehicle_model``: a 2-state [v_y, r]
        StateSpace or a SISO δ → r system of order <= 2 (``vehicle.vehicle_from_system``).
    washout : control.StateSpace or control.TransferFunction, optional
        A user-supplied yaw washout W (r → ω_body) instead of ``config.cueing``'s
        (``cueing.washout_system``; continuous filters are discretised with ``ct.c2d``).

    Returns
    -------
    Prepared
        Shared parameter rows (per-run columns left 0), primitives, filters and the path; ``systems``
        records the user-supplied systems' matrices.
    """
    c = config
    path = path_from_config(c) if path is None else path
    systems = {}
    if vehicle is None:
        veh = vehicle_from_config(c)
    else:
        veh = _user_vehicle(c, vehicle)
        systems["vehicle"] = system_record(vehicle)
        systems["vehicle"]["engine_form"] = system_record(veh)
    A = np.asarray(veh.A)
    b = np.asarray(veh.B)[:, 0]
    F, g = discretise(veh, c.dt_s, "euler")
    start = path.start_state(c.start_state)
    path_args = path.numba_args()
    n_nominal = int(math.ceil((path.length_m - start[0]) / (c.speed_m_s * c.dt_s)))  # steps from X0 to the end
    ctx = {"config": c, "path": path, "A": A, "b": b, "start": start, "path_args": path_args,
           "n_nominal": n_nominal}

    def shared(source):
        if source in PER_RUN or source in PER_RUN_DERIVED or source == "W_vis_used":
            return False, None  # per-run columns: written by batch_params
        if source in SHARED:
            return True, SHARED[source](ctx)
        return True, _config_value(c, source)

    prm = np.zeros(S.N_PRM)
    iprm = np.zeros(S.N_IPRM, dtype=np.int64)
    _pack(S.FLOAT_SLOTS, prm, shared)
    _pack(S.INT_SLOTS, iprm, shared)
    Gdot = motor_primitive_rate(c.delta_T_s, c.dt_s)
    Hn = prediction_primitive(F, g, c.delta_T_s, c.dt_s, c.H_duration_s)
    if c.cueing or c.kalman.get("scc") or washout is not None:
        from ..cueing import vestibular_channel, washout_system  # motion cueing (washout) and canal dynamics

        ves = vestibular_channel(c, washout)
        if washout is not None:
            systems["washout"] = system_record(washout)
            systems["washout"]["engine_form"] = system_record(washout_system(washout, c.dt_s))
    else:
        ves = (np.zeros((0, 0)), np.zeros(0), np.zeros(0), np.ones(1))
    if c.perception == "kalman":
        from ..cueing import lateral_channel  # the otolith measurement of the Kalman estimator

        lateral, lat_prm = lateral_channel(c, c.speed_m_s)
    else:
        lateral, lat_prm = NO_LATERAL
    lockstep = lockstep_eligible(c) and ves[0].shape[0] == 0 and lat_prm[S.L_ON] == 0
    return Prepared(c, prm, iprm, Gdot, Hn, steady_state_yaw_gain(veh), path_args[4], ves, n_nominal, path, F, g,
                    lateral, lat_prm, lockstep=lockstep, vehicle=veh, systems=systems)


def _user_vehicle(c: SteeringConfig, vehicle):
    """The user's vehicle in the engine's [v_y, r] form, refusing the options it cannot serve."""
    veh = vehicle_from_system(vehicle, c.speed_m_s)
    if has_internal_state(veh):
        if c.sideslip:
            raise ValueError("sideslip=True needs the lateral velocity v_y: a SISO δ → r vehicle has none "
                             "(pass a 2-state StateSpace with states named ['v_y', 'r'])")
        if c.perception == "kalman" and c.kalman.get("otolith"):
            raise ValueError("the otolith channel needs a_y = v̇_y + u r: a SISO δ → r vehicle has no v_y "
                             "(pass a 2-state StateSpace with states named ['v_y', 'r'])")
    if c.perception == "kalman":
        from ..kalman import kalman_options

        opts = kalman_options(c)
        if opts["internal_model"] != "plant" or opts["otolith"]:
            raise ValueError("a user-supplied vehicle with perception='kalman' needs kalman internal_model='plant' "
                             "and no otolith measurement (the other internal models are built from "
                             "config.vehicle_model)")
    return veh


def lockstep_eligible(config: SteeringConfig) -> bool:
    """Whether the lock-step kernel implements every option of ``config``.

    Generated from the options' metadata (``config.OPTIONS[name].lockstep``, via
    ``config.lockstep_supported``); ``prepare`` also requires the built channels to be empty (no
    vestibular filter, no lateral channel).

    Parameters
    ----------
    config : SteeringConfig
        The model.

    Returns
    -------
    bool
    """
    return lockstep_supported(config)


def batch_params(prep: Prepared, values: dict):
    """Parameter rows of every run of a batch.

    Parameters
    ----------
    prep : Prepared
        ``prepare(config)``.
    values : dict
        ``per_run_values(config, n_runs, overrides)``.

    Returns
    -------
    prm : ndarray, shape (n_runs, slots.N_PRM)
    iprm : ndarray, shape (n_runs, slots.N_IPRM)
    W_vis : ndarray, shape (n_runs,)
        The W_vis each run uses.
    """
    c = prep.config
    n = len(values["alpha"])
    v = dict(values)
    v["W_vis_used"] = _W_vis_used(c, values)

    def per_run(source):
        if source in PER_RUN_DERIVED:
            return True, PER_RUN_DERIVED[source](c, v)
        if source in v:
            return True, v[source]
        return False, None

    prm = np.tile(prep.prm, (n, 1))
    iprm = np.tile(prep.iprm, (n, 1))
    _pack(S.FLOAT_SLOTS, prm, per_run)
    _pack(S.INT_SLOTS, iprm, per_run)
    return prm, iprm, v["W_vis_used"]


NO_LATERAL = ((np.zeros((0, 0)), np.zeros(0), np.zeros(0), np.ones(1)) * 3, np.zeros(S.N_LAT))
NO_ESTIMATOR = (np.zeros((0, 0)), np.zeros(0), np.zeros((2, 0)), np.zeros((0, 2)), np.zeros(0))


def estimator_for(prep: Prepared, alpha: float):
    """The perception matrices (F, G, H, K, x0) of the estimator at motion scaling ``alpha`` (cached in ``prep``)."""
    if prep.config.perception == "cue_integration":
        return NO_ESTIMATOR
    if alpha not in prep.estimators:
        from ..kalman import estimator_matrices

        prep.estimators[alpha] = estimator_matrices(prep.config, alpha, prep)
    return prep.estimators[alpha]


@lru_cache(maxsize=None)
def _scaled_H_cached(F_bytes, g_bytes, shape, delta_T_s, dt_s, H_duration_s, scale, persist):
    F = np.frombuffer(F_bytes).reshape(shape)
    g = np.frombuffer(g_bytes)
    return prediction_primitive(F, g, delta_T_s, dt_s, H_duration_s, scale=scale, persist=persist)


def scaled_H(prep: Prepared, K: float):
    """H under H_scaling="scaled_K_Gss": H = 1 − K·G_ss·r_G/r_G(T_H); under "scaled_K_Gss_persist" with
    H(T_H) = 1 − K·G_ss kept (the kernels add it for t > T_H)."""
    c = prep.config
    return _scaled_H_cached(prep.F.tobytes(), prep.g.tobytes(), prep.F.shape, c.delta_T_s, c.dt_s,
                            c.H_duration_s, K * prep.G_ss, c.H_scaling == "scaled_K_Gss_persist")
