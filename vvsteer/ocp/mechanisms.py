"""Gradient-based adaptation mechanisms for the protocol (issue 4, item 5):
``vvsteer reproduce --optimiser casadi`` calls ``optimise_mechanism`` instead of a grid search.
"""
from __future__ import annotations

from ..model import SteeringConfig
from .optimise import OptimisationResult, optimise_continuous
from .surrogate import surrogate_optimise

#: The parameters each grid-search mechanism adapts, per driver (spec §9; D is intermittent only).
MECHANISM_PARAMS = {
    "continuous": {"C": ("K_s",), "E": ("K_s",), "F": ("W_vis",)},
    "intermittent": {"C": ("K_s",), "D": ("k",), "E": ("k", "K_s"), "F": ("W_vis",)},
}


def optimise_mechanism(config: SteeringConfig, mechanism: str, alpha: float, *, seed: int = 12345,
                       n_runs_per_point: int = 20, max_iter: int = 20, verbose: bool = False,
                       return_result: bool = False, **options):
    """Adapted parameters of mechanism C, D, E or F at motion scaling ``alpha``, found with casadi/ipopt.

    Signature: ``optimise_mechanism(config, mechanism, alpha, *, seed=12345, n_runs_per_point=20,
    max_iter=20, verbose=False, return_result=False, **options) -> dict`` (or ``(dict, result)``).

    config: the pre-exposure driver (``driver``, ``k``, ``K_s``, ``W_vis``, noise, task …);
    mechanism: "C" (K_s; k fixed), "D" (k; K_s fixed; intermittent only), "E" (K_s, and k for the
    intermittent driver, with W_vis set by reliability reweighting, mechanism A), "F" (W_vis;
    W_ves = 1 − W_vis); alpha: motion scaling α.

    Continuous driver: ipopt on the exact expected cost (``optimise_continuous``; for E the weight is
    the expected Eq. 3/4 fixed point, a constraint of the NLP); no simulated runs.
    Intermittent driver: the trust-region response-surface surrogate (``surrogate_optimise``) with
    ``n_runs_per_point`` common-random-number runs per design point, seeds from ``seed``.
    ``options`` are passed to the optimiser (e.g. ``bounds``/``box``, ``ipopt_options``).

    Returns {parameter: value} with the keys of ``MECHANISM_PARAMS[driver][mechanism]`` (plus
    "W_vis" for E: the converged reweighted weight); with ``return_result=True`` also the
    ``OptimisationResult`` (iterations, evaluations, simulated runs, wall time).
    Raises ValueError for an unknown/not applicable mechanism, OptimisationError when ipopt fails.
    """
    table = MECHANISM_PARAMS.get(config.driver)
    if table is None:
        raise ValueError(f"driver={config.driver!r}; expected 'continuous' or 'intermittent'")
    if mechanism not in table:
        hint = " (D is not applicable to the continuous driver)" if mechanism == "D" else ""
        raise ValueError(f"mechanism={mechanism!r}; expected one of {sorted(table)} for the "
                         f"{config.driver} driver{hint}")
    params = table[mechanism]
    reweighting = mechanism == "E"
    if config.driver == "continuous":
        result: OptimisationResult = optimise_continuous(config, params, alpha=alpha, reweighting=reweighting,
                                                         verbose=verbose, **options)
    else:
        result = surrogate_optimise(config, params, alpha=alpha, reweighting=reweighting, seed=seed,
                                    n_runs_per_point=n_runs_per_point, max_iter=max_iter, verbose=verbose,
                                    warm_start=mechanism == "F", **options)
    adapted = dict(result.optimum)
    return (adapted, result) if return_result else adapted
