"""ipopt optimisation of the continuous driver's gains and cue weights on the exact expected cost,
and the reference grid search over simulations.

``optimise_continuous(config, ("K_s",), alpha)`` minimises E[J_tot] (``ExpectedCost``) with ipopt
(exact Hessian from casadi). Mechanism (C) frees K, (F) frees W_vis, and both together give the joint
optimum. With ``reweighting=True`` W_vis is tied to K by the expected reliability fixed point
(mechanism A inside E): W_vis = r_vis/(r_vis + r_ves) with the Eq. 4 reliabilities in expectation.

An ipopt run that does not converge raises ``OptimisationError``: a silent wrong optimum is never
returned.
"""
from __future__ import annotations

import itertools
import math
import time
from dataclasses import asdict, dataclass, field

import casadi as ca
import numpy as np

from ..model import SteeringConfig, per_run_values, prepare, run_prepared, run_seeds
from .expected_cost import PARAMS, ExpectedCost, expected_cost_for

__all__ = ["BOUNDS", "CONVERGED", "GRID_K", "GRID_TP", "GRID_W", "GRID_k", "GridResult", "OptimisationError",
           "OptimisationResult", "default_grid", "expected_reweighted_W_vis", "grid_search", "n_evaluations",
           "optimise_continuous", "run_solver", "solve_ipopt"]

#: Default search boxes of the free parameters.
BOUNDS = {"K_s": (0.1, 10.0), "W_vis": (0.0, 1.0), "T_P_s": (0.2, 6.0), "alpha": (0.0, 2.0),
          "sigma_vis_rad_s": (0.0, 1.0), "sigma_ves_rad_s": (0.0, 1.0), "k": (5.0, 5000.0)}
#: Grids of the reproduction's mechanisms (paper §2.1.5), recorded in every result that uses them.
#: K_s [s] from 1 to 3 in steps of 0.04 (mechanisms C, E).
GRID_K = tuple(float(x) for x in np.round(np.arange(1.0, 3.0 + 1e-9, 0.04), 2))
#: W_vis from 0 to 1 in steps of 0.05 (mechanism F).
GRID_W = tuple(float(x) for x in np.round(np.arange(0.0, 1.0 + 1e-9, 0.05), 2))
#: Accumulator gain k [1/(rad·s)] from 50 to 1000 in steps of 50, then 1200, 1600, 2000 (mechanisms D, E).
GRID_k = tuple(float(x) for x in np.r_[np.arange(50.0, 1000.0 + 1, 50.0), [1200.0, 1600.0, 2000.0]])
#: Preview-time grid for T_P (not a mechanism of the paper; for ``vvsteer optimise --params T_P``).
GRID_TP = tuple(float(x) for x in np.round(np.arange(1.0, 3.0 + 1e-9, 0.05), 2))
#: ipopt return statuses accepted as converged.
CONVERGED = ("Solve_Succeeded", "Solved_To_Acceptable_Level")


class OptimisationError(RuntimeError):
    """ipopt (or a surrogate search) did not converge; the message names the status."""


@dataclass
class OptimisationResult:
    """Optimum and cost accounting of one optimisation.

    Parameters
    ----------
    optimum : dict
        Parameter name -> optimal value.
    J_tot, J_path, J_steer : float or None
        Costs at the optimum (Eqs. 5-6): exact expected costs, or the surrogate's prediction of J_tot
        (then J_path and J_steer are None).
    n_iterations : int
        Optimiser iterations.
    n_cost_evaluations : int
        Objective + gradient + Hessian evaluations of the cost model (simulated runs for the surrogate).
    n_simulated_runs : int
        Simulator runs used (0 for the exact expected cost).
    wall_s : float
        Wall time [s].
    status : str
        The optimiser's final status.
    method : str
        What was optimised, in words.
    alpha : float
        Motion scaling α.
    config : dict
        The ``SteeringConfig``, as a dict.
    details : dict, optional
        Method-specific details (evaluation counts, bounds, start, history).
    """

    optimum: dict
    J_tot: float
    J_path: float
    J_steer: float
    n_iterations: int
    n_cost_evaluations: int
    n_simulated_runs: int
    wall_s: float
    status: str
    method: str
    alpha: float
    config: dict
    details: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        """The result as a dict (``dataclasses.asdict``)."""
        return asdict(self)


@dataclass
class GridResult:
    """Grid search over simulations: mean J_tot of ``n_runs`` common-random-number runs per point.

    Parameters
    ----------
    names : tuple
        Names of the searched parameters.
    axes : dict
        Name -> grid values.
    J_tot, J_path, J_steer : numpy.ndarray
        Mean costs, shape ``tuple(len(axis) for axis in axes)``.
    optimum : dict
        Name -> value at the smallest mean J_tot.
    J_opt : float
        That mean J_tot (in-sample).
    n_points, n_runs_per_point, n_simulated_runs : int
        Grid points, runs per point, and their product.
    wall_s : float
        Wall time [s].
    alpha : float
        Motion scaling α.
    seed : int
        Root seed of the runs.
    config : dict
        The ``SteeringConfig``, as a dict.
    """

    names: tuple
    axes: dict
    J_tot: np.ndarray  # shape = tuple(len(axis) for axis in axes)
    J_path: np.ndarray
    J_steer: np.ndarray
    optimum: dict
    J_opt: float
    n_points: int
    n_runs_per_point: int
    n_simulated_runs: int
    wall_s: float
    alpha: float
    seed: int
    config: dict

    def to_dict(self) -> dict:
        """The result as JSON-ready data (arrays as nested lists)."""
        d = asdict(self)
        for k in ("J_tot", "J_path", "J_steer"):
            d[k] = np.asarray(getattr(self, k)).tolist()
        return d


def _check_params(params, allowed=PARAMS) -> tuple:
    params = tuple(params)
    if not params:
        raise ValueError("params must name at least one parameter to optimise")
    bad = [p for p in params if p not in allowed]
    if bad:
        raise ValueError(f"params {bad} cannot be optimised here; expected some of {allowed}")
    if len(set(params)) != len(params):
        raise ValueError(f"params {params} repeats a name")
    return params


def _ipopt_opts(verbose=False, extra=None) -> dict:
    """casadi nlpsol options: quiet ipopt (print_level 0) unless ``verbose``; ``extra`` ipopt options."""
    opts = {"ipopt.print_level": 5 if verbose else 0, "print_time": bool(verbose),
            "ipopt.sb": "yes", "ipopt.tol": 1e-7, "ipopt.mu_strategy": "adaptive",
            "ipopt.max_iter": 100}
    for key, val in (extra or {}).items():
        opts[key if key.startswith("ipopt.") or key in ("print_time",) else f"ipopt.{key}"] = val
    return opts


def run_solver(solver, x0, lbx, ubx, lbg=None, ubg=None, p=None):
    """Call a casadi ipopt solver and check that it converged.

    Parameters
    ----------
    solver : casadi.Function
        An ``nlpsol`` solver.
    x0, lbx, ubx : array_like
        Start point and bounds of x.
    lbg, ubg : array_like, optional
        Bounds of the constraints g(x).
    p : array_like, optional
        Values of the NLP parameters.

    Returns
    -------
    x_opt : numpy.ndarray
        The solution.
    f_opt : float
        The objective there.
    stats : dict
        ``solver.stats()``.
    wall_s : float
        Solve time [s].

    Raises
    ------
    OptimisationError
        When ipopt does not converge or returns a non-finite point.
    """
    args = {"x0": x0, "lbx": lbx, "ubx": ubx}
    if lbg is not None:
        args.update(lbg=lbg, ubg=ubg)
    if p is not None:
        args["p"] = p
    t0 = time.perf_counter()
    sol = solver(**args)
    wall = time.perf_counter() - t0
    stats = solver.stats()
    status = stats.get("return_status", "unknown")
    x_opt = np.array(sol["x"]).ravel()
    f_opt = float(sol["f"])
    if status not in CONVERGED or not stats.get("success", False):
        raise OptimisationError(f"ipopt did not converge: status {status!r} after {stats.get('iter_count')} "
                                f"iterations (x = {x_opt.tolist()}, f = {f_opt})")
    if not (np.all(np.isfinite(x_opt)) and math.isfinite(f_opt)):
        raise OptimisationError(f"ipopt returned a non-finite point x = {x_opt.tolist()}, f = {f_opt}")
    return x_opt, f_opt, stats, wall


def solve_ipopt(f, x, x0, lbx, ubx, g=None, lbg=None, ubg=None, verbose=False, ipopt_options=None):
    """Minimise f(x) subject to lbx ≤ x ≤ ubx (and lbg ≤ g(x) ≤ ubg) with ipopt, exact casadi derivatives.

    Parameters
    ----------
    f : casadi.SX or casadi.MX
        Objective, a scalar expression of ``x``.
    x : casadi.SX or casadi.MX
        Decision variables (a column symbol).
    x0, lbx, ubx : array_like
        Start point and bounds of x.
    g : casadi.SX or casadi.MX, optional
        Constraint expressions.
    lbg, ubg : array_like, optional
        Their bounds.
    verbose : bool, optional
        Print ipopt's progress.
    ipopt_options : dict, optional
        Further ipopt options (with or without the ``ipopt.`` prefix).

    Returns
    -------
    tuple
        ``(x_opt, f_opt, stats, wall_s)`` of the solver built here, checked by :func:`run_solver`:
        the solution, the objective there, ``solver.stats()`` and the solve time [s].

    Raises
    ------
    OptimisationError
        When ipopt does not converge (see :func:`run_solver`).
    """
    nlp = {"x": x, "f": f}
    if g is not None:
        nlp["g"] = g
    solver = ca.nlpsol("solver", "ipopt", nlp, _ipopt_opts(verbose, ipopt_options))
    return run_solver(solver, x0, lbx, ubx, lbg if g is not None else None, ubg if g is not None else None)


def n_evaluations(stats) -> dict:
    """Objective, gradient and Hessian evaluation counts of an ipopt run.

    Parameters
    ----------
    stats : dict
        ``solver.stats()`` of a casadi ipopt solver.

    Returns
    -------
    dict
        ``n_f``, ``n_grad_f``, ``n_hess``, their ``total``, and ``n_iterations``.
    """
    n_f = int(stats.get("n_call_nlp_f", 0))
    n_g = int(stats.get("n_call_nlp_grad_f", 0))
    n_h = int(stats.get("n_call_nlp_hess_l", 0))
    return {"n_f": n_f, "n_grad_f": n_g, "n_hess": n_h, "total": n_f + n_g + n_h,
            "n_iterations": int(stats.get("iter_count", 0))}


def expected_reweighted_W_vis(ec: ExpectedCost, p, sum_r2):
    """Mechanism (A) fixed point in expectation: W_vis = r_vis/(r_vis + r_ves) (Eqs. 3-4).

    With r_vis⁻¹ = Nσ_vis²/(N−1) and r_ves⁻¹ = (Nσ_ves² + (1−α)² E[Σr²])/(N−1) (σ_ves²/α² under
    vestibular rescaling, mechanism B).

    Parameters
    ----------
    ec : ExpectedCost
        The expected-cost model (gives N, the noise factor and the rescaling option).
    p : casadi.MX
        The full parameter vector, ordered as ``PARAMS``.
    sum_r2 : casadi.MX
        E[Σ r²], the expected sum of squared yaw rates [rad²/s²].

    Returns
    -------
    casadi.MX
        W_vis.
    """
    loop = ec.loop
    N = loop.N
    s_vis = loop.noise_factor * p[4]
    s_ves = loop.noise_factor * p[5]
    inv_vis = N * s_vis ** 2 / (N - 1)
    if loop.rescale:
        inv_ves = N * s_ves ** 2 / p[3] ** 2 / (N - 1)
    else:
        inv_ves = (N * s_ves ** 2 + (1 - p[3]) ** 2 * sum_r2) / (N - 1)
    return inv_ves / (inv_vis + inv_ves)


def _continuous_solver(ec: ExpectedCost, key):
    """The ipopt solver of (free params, reweighting) on ``ec``, built once and cached on it.

    The NLP parameter vector is the full p (``PARAMS``); the free entries are replaced by x, so one
    solver serves every α and every fixed value. Returns (solver, build seconds of this call).
    """
    cache = ec._solvers
    if key in cache:
        return cache[key], 0.0
    params, reweighting, verbose, extra = key
    t0 = time.perf_counter()
    x = ca.MX.sym("x", len(params) + (1 if reweighting else 0))  # calls the SX function (fast derivatives)
    pp = ca.MX.sym("p", len(PARAMS))
    pe = [pp[j] for j in range(len(PARAMS))]
    for j, name in enumerate(params):
        pe[PARAMS.index(name)] = x[j]
    if reweighting:
        pe[PARAMS.index("W_vis")] = x[len(params)]
    pvec = ca.vertcat(*pe)
    out = ec.sx_function(pvec)
    nlp = {"x": x, "p": pp, "f": out[2]}
    if reweighting:
        nlp["g"] = x[len(params)] - expected_reweighted_W_vis(ec, pvec, out[3])
    solver = ca.nlpsol("continuous_driver", "ipopt", nlp, _ipopt_opts(verbose, dict(extra)))
    cache[key] = solver
    return solver, time.perf_counter() - t0


def optimise_continuous(config: SteeringConfig, params=("K_s",), alpha: float | None = None, x0=None,
                        bounds: dict | None = None, reweighting: bool = False, verbose: bool = False,
                        ipopt_options: dict | None = None, expected_cost: ExpectedCost | None = None
                        ) -> OptimisationResult:
    """Minimise the exact expected J_tot of the continuous driver over ``params`` with ipopt.

    Mechanism (C) frees K_s, (F) W_vis; both together give the joint optimum (paper §2.1.5).

    Parameters
    ----------
    config : SteeringConfig
        A continuous-driver config: exact when ``kinematics="small_angle"`` and
        ``omega_star_mode="arc_small_angle"``, otherwise optimised on the small-angle surrogate.
    params : sequence of str, optional
        Free parameters, names from ``PARAMS`` (default ``("K_s",)``).
    alpha : float, optional
        Motion scaling α (default ``config.alpha``).
    x0 : array_like, optional
        Start values, one per parameter (default the config's).
    bounds : dict, optional
        Name -> (lower, upper), overriding :data:`BOUNDS`.
    reweighting : bool, optional
        Tie W_vis to the expected reliability fixed point (mechanism A, Eqs. 3-4); W_vis must then not
        be in ``params``.
    verbose : bool, optional
        Print ipopt's progress.
    ipopt_options : dict, optional
        Further ipopt options.
    expected_cost : ExpectedCost, optional
        A model built for ``config`` to reuse (its solvers are cached on it).

    Returns
    -------
    OptimisationResult
        The optimum, its expected J_tot, J_path, J_steer, and evaluation counts
        (``n_simulated_runs`` = 0).

    Raises
    ------
    ValueError
        For a driver other than continuous, bad ``params`` or ``x0``.
    OptimisationError
        If ipopt does not converge.

    Examples
    --------
    >>> from vvsteer import SteeringConfig
    >>> from vvsteer.ocp import optimise_continuous
    >>> cfg = SteeringConfig(driver="continuous", kinematics="small_angle", omega_star_mode="arc_small_angle",
    ...                      n_cones=4)
    >>> res = optimise_continuous(cfg, ("K_s", "W_vis"), alpha=0.4)
    >>> {name: round(value, 2) for name, value in res.optimum.items()}
    {'K_s': 1.68, 'W_vis': 0.87}
    """
    params = _check_params(params)
    if config.driver != "continuous":
        raise ValueError(f"driver={config.driver!r}; optimise_continuous needs driver='continuous'")
    if reweighting and "W_vis" in params:
        raise ValueError("reweighting=True sets W_vis by the reliability fixed point; drop W_vis from params")
    t_start = time.perf_counter()
    if alpha is not None:
        config = config.replace(alpha=float(alpha))
    ec = expected_cost or expected_cost_for(config)
    box = dict(BOUNDS, **(bounds or {}))
    base = ec.p(**{n: getattr(config, n) for n in PARAMS})  # the config's values (incl. alpha)
    key = (params, reweighting, bool(verbose), tuple(sorted((ipopt_options or {}).items())))
    solver, build_s = _continuous_solver(ec, key)
    start = [float(getattr(config, n)) for n in params] if x0 is None else [float(v) for v in np.ravel(x0)]
    if len(start) != len(params):
        raise ValueError(f"x0 has {len(start)} values; expected {len(params)} for {params}")
    lbx = [box[n][0] for n in params]
    ubx = [box[n][1] for n in params]
    if reweighting:
        start.append(float(config.W_vis))
        lbx.append(0.0)
        ubx.append(1.0)
    start = [min(max(s, lo), hi) for s, lo, hi in zip(start, lbx, ubx)]
    lbg = ubg = 0.0 if reweighting else None
    x_opt, f_opt, stats, solve_s = run_solver(solver, start, lbx, ubx, lbg, ubg, base)
    wall = time.perf_counter() - t_start  # model build/expansion/NLP build (when not cached) + ipopt
    opt = {n: float(x_opt[j]) for j, n in enumerate(params)}
    if reweighting:
        opt["W_vis"] = float(x_opt[-1])
    costs = ec(**dict({n: getattr(config, n) for n in PARAMS}, **opt))
    ev = n_evaluations(stats)
    return OptimisationResult(
        optimum=opt, J_tot=costs["J_tot"], J_path=costs["J_path"], J_steer=costs["J_steer"],
        n_iterations=ev["n_iterations"], n_cost_evaluations=ev["total"], n_simulated_runs=0, wall_s=wall,
        status=stats["return_status"], method="ipopt on the exact expected cost" if ec.exact else
        "ipopt on the small-angle expected cost (surrogate for this config)", alpha=float(config.alpha),
        config=config.to_dict(), details={"evaluations": ev, "ipopt_solve_s": solve_s, "nlp_build_s": build_s, "bounds": {n: box[n] for n in params},
                                          "x0": start, "reweighting": reweighting, "exact_model": ec.exact})


def grid_search(config: SteeringConfig, grids: dict, alpha: float | None = None, n_runs: int = 10,
                seed: int = 0, progress: bool = True, fixed: dict | None = None) -> GridResult:
    """Exhaustive search: mean J_tot over ``n_runs`` runs at every point of the product of ``grids``.

    Every point uses the same seeds, ``run_seeds(seed, n_runs)`` (common random numbers).

    Parameters
    ----------
    config : SteeringConfig
        The driver and task.
    grids : dict
        Per-run parameter name -> grid values (e.g. ``{"K_s": GRID_K}``).
    alpha : float, optional
        Motion scaling α (default ``config.alpha``).
    n_runs : int, optional
        Runs per point (default 10).
    seed : int, optional
        Root seed (default 0).
    progress : bool, optional
        Show a progress bar.
    fixed : dict, optional
        Other per-run parameters held at a value.

    Returns
    -------
    GridResult
        Mean costs on the grid and the optimum.

    Examples
    --------
    >>> from vvsteer import SteeringConfig
    >>> from vvsteer.ocp import grid_search, default_grid
    >>> g = grid_search(SteeringConfig(alpha=0.4), {"K_s": default_grid("K_s")}, n_runs=10)  # doctest: +SKIP
    >>> g.optimum, g.J_opt  # doctest: +SKIP
    """
    from tqdm import tqdm

    if not grids:
        raise ValueError("grids must name at least one parameter")
    if alpha is not None:
        config = config.replace(alpha=float(alpha))
    names = tuple(grids)
    axes = {n: [float(v) for v in grids[n]] for n in names}
    for n in names:
        if not axes[n]:
            raise ValueError(f"grid for {n} is empty")
    points = list(itertools.product(*(axes[n] for n in names)))
    seeds = run_seeds(seed, n_runs)
    prep = prepare(config)
    shape = tuple(len(axes[n]) for n in names)
    Jt = np.empty(len(points))
    Jp = np.empty(len(points))
    Js = np.empty(len(points))
    chunk = max(1, 2000 // n_runs)
    t0 = time.perf_counter()
    bar = tqdm(total=len(points), desc=f"grid {','.join(names)} α={config.alpha:g}", disable=not progress,
               leave=False)
    for start in range(0, len(points), chunk):
        block = points[start:start + chunk]
        over = dict(fixed or {})
        for j, n in enumerate(names):
            over[n] = np.repeat([pt[j] for pt in block], n_runs)
        vals = per_run_values(config, len(block) * n_runs, over)
        res = run_prepared(prep, seeds * len(block), vals)
        Jt[start:start + len(block)] = res.J_tot.reshape(len(block), n_runs).mean(axis=1)
        Jp[start:start + len(block)] = res.J_path.reshape(len(block), n_runs).mean(axis=1)
        Js[start:start + len(block)] = res.J_steer.reshape(len(block), n_runs).mean(axis=1)
        bar.update(len(block))
    bar.close()
    wall = time.perf_counter() - t0
    best = int(np.argmin(Jt))
    return GridResult(names=names, axes=axes, J_tot=Jt.reshape(shape), J_path=Jp.reshape(shape),
                      J_steer=Js.reshape(shape), optimum={n: points[best][j] for j, n in enumerate(names)},
                      J_opt=float(Jt[best]), n_points=len(points), n_runs_per_point=n_runs,
                      n_simulated_runs=len(points) * n_runs, wall_s=wall, alpha=float(config.alpha),
                      seed=int(seed), config=config.to_dict())


def default_grid(name: str) -> tuple:
    """The reproduction's grid for a parameter (the mechanisms' grids, paper §2.1.5).

    Parameters
    ----------
    name : {"K_s", "W_vis", "k", "T_P_s"}
        A per-run parameter.

    Returns
    -------
    tuple of float
        :data:`GRID_K`, :data:`GRID_W`, :data:`GRID_k` or :data:`GRID_TP`.

    Raises
    ------
    ValueError
        For a parameter without a default grid.
    """
    grids = {"K_s": GRID_K, "W_vis": GRID_W, "k": GRID_k, "T_P_s": GRID_TP}
    if name not in grids:
        raise ValueError(f"no default grid for {name!r}; expected one of {sorted(grids)}")
    return grids[name]
