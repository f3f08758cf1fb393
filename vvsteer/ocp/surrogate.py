"""Intermittent driver: a differentiable surrogate optimised with ipopt.

The threshold-and-reset accumulator makes J_tot(k, K, W_vis) of one noise realisation piecewise
constant/discontinuous, so its pathwise gradient is useless. The route taken here is a
trust-region response-surface method (Box & Wilson's RSM inside a classical trust-region loop):

1. **Warm start** from the continuous driver: W_vis from the ipopt optimum of the continuous
   driver's exact expected cost at the same α (no simulated runs); k, K from the config.
2. **Local surrogate**: around the centre c (normalised coordinates u ∈ [−1, 1]^d, log k for k), a
   central-composite design of 2d + 1 (+ 2^d corners for d ≥ 2) points is simulated with
   ``n_runs_per_point`` runs each, all points using the *same* seeds (common random numbers, fresh
   seeds in each iteration); a full quadratic m(u) = a + gᵀ(u−c) + ½(u−c)ᵀH(u−c) is fitted by least
   squares. m is a casadi expression, so its gradient and Hessian are exact.
3. **Step**: ipopt minimises m over the trust region |u − c|_∞ ≤ ρ within the box; the candidate is
   simulated with the iteration's seeds; the step is accepted if the paired (CRN) decrease is at
   least 10 % of the predicted one, and ρ is doubled (good agreement, step at the boundary) or halved
   (poor agreement). Stop when ρ < ``radius_min`` or after ``max_iter`` iterations.

Each simulated run is counted in ``n_simulated_runs``. A failing ipopt sub-problem raises
``OptimisationError``.
"""
from __future__ import annotations

import itertools
import math
import time

import casadi as ca
import numpy as np

from ..model import SteeringConfig, per_run_values, prepare, run_prepared, run_seeds
from .optimise import GRID_K, GRID_W, GRID_k, OptimisationError, OptimisationResult, optimise_continuous, solve_ipopt

__all__ = ["BOX", "design_points", "fit_quadratic", "quadratic_features", "surrogate_optimise"]

#: The search box of each parameter (the reproduction's grid ranges) and whether it is searched in log.
BOX = {"k": (min(GRID_k), max(GRID_k), True), "K_s": (min(GRID_K), max(GRID_K), False),
       "W_vis": (min(GRID_W), max(GRID_W), False)}


def _to_value(name, u, box):
    lo, hi, log = box[name]
    if log:
        return float(math.exp(math.log(lo) + (u + 1) / 2 * (math.log(hi) - math.log(lo))))
    return float(lo + (u + 1) / 2 * (hi - lo))


def _to_unit(name, value, box):
    lo, hi, log = box[name]
    if log:
        return 2 * (math.log(value) - math.log(lo)) / (math.log(hi) - math.log(lo)) - 1
    return 2 * (value - lo) / (hi - lo) - 1


def design_points(centre: np.ndarray, radius: float) -> np.ndarray:
    """Central composite design: centre, ±ρ axial points, ±ρ/√d corners for d ≥ 2 (±ρ/2 extra for d = 1).

    Parameters
    ----------
    centre : numpy.ndarray
        Centre c in normalised coordinates, shape (d,).
    radius : float
        Trust-region radius ρ.

    Returns
    -------
    numpy.ndarray
        Design points, one per row, the centre first.
    """
    d = centre.size
    pts = [np.zeros(d)]
    for j in range(d):
        for s in (-1.0, 1.0):
            e = np.zeros(d)
            e[j] = s
            pts.append(e)
    if d == 1:
        pts += [np.array([-0.5]), np.array([0.5])]
    else:
        pts += [np.array(c) / math.sqrt(d) for c in itertools.product((-1.0, 1.0), repeat=d)]
    return centre + radius * np.array(pts)


def quadratic_features(du: np.ndarray) -> np.ndarray:
    """Features of a full quadratic: [1, du_j, ½du_j², du_i du_j (i < j)] per row.

    Parameters
    ----------
    du : numpy.ndarray
        Offsets from the centre, shape (n, d).

    Returns
    -------
    numpy.ndarray
        Shape (n, 1 + 2d + d(d−1)/2).
    """
    n, d = du.shape
    cols = [np.ones(n)] + [du[:, j] for j in range(d)] + [0.5 * du[:, j] ** 2 for j in range(d)]
    cols += [du[:, i] * du[:, j] for i in range(d) for j in range(i + 1, d)]
    return np.column_stack(cols)


def fit_quadratic(du: np.ndarray, J: np.ndarray):
    """Least-squares quadratic surrogate m(du) = a + gᵀdu + ½duᵀH du.

    Parameters
    ----------
    du : numpy.ndarray
        Offsets of the design points from the centre, shape (n, d).
    J : numpy.ndarray
        Mean J_tot at the design points, shape (n,).

    Returns
    -------
    a : float
        Value at the centre.
    g : numpy.ndarray
        Gradient, shape (d,).
    H : numpy.ndarray
        Hessian, shape (d, d).
    """
    d = du.shape[1]
    coef, *_ = np.linalg.lstsq(quadratic_features(du), J, rcond=None)
    a, g = coef[0], coef[1:1 + d]
    H = np.diag(coef[1 + d:1 + 2 * d]).astype(float)
    k = 1 + 2 * d
    for i in range(d):
        for j in range(i + 1, d):
            H[i, j] = H[j, i] = coef[k]
            k += 1
    return float(a), g, H


class _Simulator:
    """Mean J_tot of CRN runs at many parameter points, counting the runs."""

    def __init__(self, config, names, box, fixed):
        self.prep = prepare(config)
        self.config = config
        self.names = names
        self.box = box
        self.fixed = dict(fixed or {})
        self.n_runs = 0

    def values(self, u):
        return {n: _to_value(n, float(u[j]), self.box) for j, n in enumerate(self.names)}

    def mean_J(self, U, seeds, extra=None):
        U = np.atleast_2d(U)
        n = len(seeds)
        over = dict(self.fixed)
        for j, name in enumerate(self.names):
            over[name] = np.repeat([_to_value(name, float(u[j]), self.box) for u in U], n)
        for key, val in (extra or {}).items():
            over[key] = val
        vals = per_run_values(self.config, len(U) * n, over)
        res = run_prepared(self.prep, list(seeds) * len(U), vals)
        self.n_runs += len(U) * n
        return res.J_tot.reshape(len(U), n).mean(axis=1), res


def _trust_region_step(a, g, H, centre, radius, verbose):
    d = centre.size
    x = ca.SX.sym("du", d)
    m = a + ca.dot(ca.DM(g), x) + 0.5 * ca.mtimes([x.T, ca.DM(H), x])
    lb = np.maximum(-1.0 - centre, -radius)
    ub = np.minimum(1.0 - centre, radius)
    x_opt, m_opt, _, _ = solve_ipopt(m, x, np.zeros(d), lb, ub, verbose=verbose,
                                     ipopt_options={"max_iter": 200})
    return x_opt, m_opt, lb, ub


def surrogate_optimise(config: SteeringConfig, params=("k", "K_s", "W_vis"), alpha: float | None = None,
                       x0: dict | None = None, n_runs_per_point: int = 20, max_iter: int = 20,
                       radius0: float = 0.3, radius_min: float = 0.02, radius_max: float = 0.5,
                       seed: int = 12345,
                       warm_start: bool = True, box: dict | None = None, reweighting: bool = False,
                       verbose: bool = False) -> OptimisationResult:
    """Trust-region response-surface optimisation of the intermittent simulator's mean J_tot.

    Parameters
    ----------
    config : SteeringConfig
        An intermittent-driver config.
    params : sequence of str, optional
        Some of ("k", "K_s", "W_vis") (default all three).
    alpha : float, optional
        Motion scaling α (default ``config.alpha``).
    x0 : dict, optional
        Start values (default the config's, with W_vis from the continuous warm start).
    n_runs_per_point : int, optional
        Common-random-number runs per design point, at least 2 (default 20).
    max_iter : int, optional
        Iterations at most (default 20).
    radius0, radius_min, radius_max : float, optional
        Initial, stopping and largest trust-region radius ρ in normalised coordinates.
    seed : int, optional
        Root of the search's seeds; iteration j uses child j (default 12345).
    warm_start : bool, optional
        Start W_vis at the continuous driver's expected-cost optimum (default True).
    box : dict, optional
        Name -> (lower, upper, log), overriding :data:`BOX`.
    reweighting : bool, optional
        Before each iteration set W_vis by ``config.n_convergence_runs`` reliability reweighting runs
        at the centre (mechanism E); W_vis must then not be in ``params``.
    verbose : bool, optional
        Print ipopt's progress.

    Returns
    -------
    OptimisationResult
        The optimum; J_tot is the surrogate's prediction there (evaluate on fresh runs to judge it);
        ``n_simulated_runs`` counts every run; ``details["history"]`` the iterations.

    Raises
    ------
    ValueError
        For bad ``params``, too few runs per point, or a driver other than intermittent.
    OptimisationError
        If an ipopt sub-problem fails.

    Examples
    --------
    >>> from vvsteer import SteeringConfig
    >>> from vvsteer.ocp import surrogate_optimise
    >>> res = surrogate_optimise(SteeringConfig(), ("k", "K_s"), alpha=0.4, seed=1)  # doctest: +SKIP
    >>> res.optimum, res.n_simulated_runs  # doctest: +SKIP
    """
    from numpy.random import SeedSequence

    from ..model.perception import optimal_weights

    t0 = time.perf_counter()
    names = tuple(params)
    if not names or any(n not in BOX for n in names) or len(set(names)) != len(names):
        raise ValueError(f"params {names} must be distinct names from {tuple(BOX)}")
    if reweighting and "W_vis" in names:
        raise ValueError("reweighting=True sets W_vis by reliability reweighting; drop W_vis from params")
    if n_runs_per_point < 2:
        raise ValueError(f"n_runs_per_point must be >= 2, got {n_runs_per_point}")
    if config.driver != "intermittent":
        raise ValueError(f"driver={config.driver!r}; the surrogate is for driver='intermittent'")
    if alpha is not None:
        config = config.replace(alpha=float(alpha))
    bx = dict(BOX, **(box or {}))
    start = {n: float(getattr(config, n)) for n in names}
    warm = None
    if warm_start and "W_vis" in names and (x0 is None or "W_vis" not in x0):
        cont = config.replace(driver="continuous", k_steer=None, kinematics="small_angle",
                              omega_star_mode="arc_small_angle", sideslip=False)
        warm = optimise_continuous(cont, ("W_vis",), alpha=config.alpha)
        start["W_vis"] = warm.optimum["W_vis"]
    start.update({k: float(v) for k, v in (x0 or {}).items() if k in names})
    sim = _Simulator(config, names, bx, None)
    centre = np.array([np.clip(_to_unit(n, start[n], bx), -1, 1) for n in names])
    radius = radius0
    root = SeedSequence(seed)
    history = []
    W_current = float(config.W_vis)
    status = "max_iter"
    for it in range(max_iter):
        it_seed = SeedSequence(root.entropy, spawn_key=(it,))
        seeds = run_seeds(it_seed, n_runs_per_point)
        extra = None
        if reweighting:  # converge the cue weights at the centre (Eq. 3/4), then hold them this iteration
            conv = run_seeds(SeedSequence(it_seed.entropy, spawn_key=(it, 999)), max(1, config.n_convergence_runs))
            for ss in conv:
                _, res = sim.mean_J(centre, [ss], {"W_vis": W_current})
                r_vis, r_ves = res.reliabilities()
                W_current = float(optimal_weights(r_vis, r_ves)[0][0])
            extra = {"W_vis": W_current}
        # design centred inside the box so the stencil never leaves it
        dc = np.clip(centre, -1 + radius, 1 - radius) if radius < 1 else np.zeros_like(centre)
        U = design_points(dc, radius)
        J, _ = sim.mean_J(U, seeds, extra)
        a, g, H = fit_quadratic(U - centre, J)
        J_centre = float(J[0]) if np.allclose(dc, centre) else float(sim.mean_J(centre, seeds, extra)[0][0])
        step, m_opt, lb, ub = _trust_region_step(a, g, H, centre, radius, verbose)
        cand = centre + step
        J_cand = float(sim.mean_J(cand, seeds, extra)[0][0])
        predicted = a - m_opt
        actual = J_centre - J_cand
        ratio = actual / predicted if predicted > 1e-15 else (1.0 if actual > 0 else -1.0)
        accepted = actual > 0 and ratio > 0.1
        at_edge = bool(np.any(np.isclose(np.abs(step), radius, rtol=1e-3) & (np.abs(step) > 0)))
        history.append({"iteration": it, "centre": sim.values(centre), "radius": radius,
                        "J_centre": J_centre, "candidate": sim.values(cand), "J_candidate": J_cand,
                        "predicted_decrease": float(predicted), "ratio": float(ratio), "accepted": accepted,
                        "W_vis_reweighted": W_current if reweighting else None, "n_runs_so_far": sim.n_runs})
        if accepted:
            centre = cand
            if ratio > 0.75 and at_edge:
                radius = min(2 * radius, radius_max)
        if not accepted or ratio < 0.25:
            radius /= 2
        if radius < radius_min:
            status = "radius_below_min"
            break
    optimum = sim.values(centre)
    if reweighting:
        optimum["W_vis"] = W_current
    if not all(math.isfinite(v) for v in optimum.values()):
        raise OptimisationError(f"surrogate search produced a non-finite optimum {optimum}")
    last = history[-1]
    return OptimisationResult(
        optimum=optimum, J_tot=float(last["J_centre"] if not last["accepted"] else last["J_candidate"]),
        J_path=None, J_steer=None, n_iterations=len(history),
        n_cost_evaluations=sim.n_runs, n_simulated_runs=sim.n_runs, wall_s=time.perf_counter() - t0,
        status=status, method="trust-region quadratic response surface on CRN simulations (ipopt steps)",
        alpha=float(config.alpha), config=config.to_dict(),
        details={"history": history, "n_runs_per_point": n_runs_per_point, "seed": seed,
                 "box": {n: bx[n] for n in names}, "start": start,
                 "warm_start": None if warm is None else warm.to_dict()["optimum"]})
