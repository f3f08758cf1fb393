"""Gradient-based adaptation mechanisms for the protocol.

``vvsteer reproduce --optimiser casadi`` calls ``optimise_mechanism`` instead of a grid search.
"""
from __future__ import annotations

from ..model import SteeringConfig
from .optimise import OptimisationResult, optimise_continuous
from .surrogate import surrogate_optimise

__all__ = ["MECHANISM_PARAMS", "optimise_mechanism"]

#: The parameters each grid-search mechanism adapts, per driver (paper §2.1.5; D is intermittent only).
MECHANISM_PARAMS = {
    "continuous": {"C": ("K_s",), "E": ("K_s",), "F": ("W_vis",)},
    "intermittent": {"C": ("K_s",), "D": ("k",), "E": ("k", "K_s"), "F": ("W_vis",)},
}


def optimise_mechanism(config: SteeringConfig, mechanism: str, alpha: float, *, seed: int = 12345,
                       n_runs_per_point: int = 20, max_iter: int = 20, verbose: bool = False,
                       return_result: bool = False, **options):
    """Adapted parameters of mechanism C, D, E or F (paper §2.1.5) at motion scaling α, by casadi/ipopt.

    Continuous driver: ipopt on the exact expected cost (:func:`~vvsteer.ocp.optimise.optimise_continuous`;
    for E the weight is the expected Eq. 3-4 fixed point, a constraint of the NLP); no simulated runs.
    Intermittent driver: the trust-region response-surface surrogate
    (:func:`~vvsteer.ocp.surrogate.surrogate_optimise`) with ``n_runs_per_point`` common-random-number
    runs per design point.

    Parameters
    ----------
    config : SteeringConfig
        The pre-exposure driver (``driver``, ``k``, ``K_s``, ``W_vis``, noise, task ...).
    mechanism : {"C", "D", "E", "F"}
        "C" adapts K_s (k fixed); "D" k (K_s fixed; intermittent only); "E" K_s, and k for the
        intermittent driver, with W_vis set by reliability reweighting (mechanism A); "F" W_vis
        (W_ves = 1 − W_vis).
    alpha : float
        Motion scaling α.
    seed : int, optional
        Root seed of the surrogate's runs (default 12345).
    n_runs_per_point : int, optional
        Surrogate runs per design point (default 20).
    max_iter : int, optional
        Surrogate iterations at most (default 20).
    verbose : bool, optional
        Print ipopt's progress.
    return_result : bool, optional
        Also return the :class:`~vvsteer.ocp.optimise.OptimisationResult`.
    **options
        Passed to the optimiser (e.g. ``bounds`` or ``box``, ``ipopt_options``).

    Returns
    -------
    dict or (dict, OptimisationResult)
        Parameter -> adapted value, with the keys of ``MECHANISM_PARAMS[driver][mechanism]`` (plus
        "W_vis" for E: the converged reweighted weight); with ``return_result=True`` also the
        result (iterations, evaluations, simulated runs, wall time).

    Raises
    ------
    ValueError
        For an unknown or not applicable mechanism or driver.
    OptimisationError
        When ipopt fails.

    Examples
    --------
    >>> from vvsteer import SteeringConfig
    >>> from vvsteer.ocp import optimise_mechanism
    >>> best = optimise_mechanism(SteeringConfig(driver="continuous", n_cones=4), "C", alpha=0.4)
    >>> {name: round(value, 2) for name, value in best.items()}
    {'K_s': 2.07}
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
