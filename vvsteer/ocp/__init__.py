"""vvsteer.ocp: casadi/ipopt optimisation of the driver model.

- ``ExpectedCost``, ``evaluate_expected_cost``: exact E[J_path], E[J_steer], E[J_tot] of the continuous driver
  (symbolic, differentiable in K, W_vis, T_P, α and the noise levels).
- ``optimise_continuous``: ipopt on the expected cost (mechanisms C, F, joint, E with reweighting).
- ``surrogate_optimise``: the intermittent driver via a trust-region response-surface surrogate.
- ``optimal_steering``: the perfect-knowledge multiple-shooting lower bound.
- ``optimise_mechanism``: the entry point of ``vvsteer reproduce --optimiser casadi``.
- ``grid_search``: the reference exhaustive search over simulations.
- ``study``: the optimisation study of ``docs/optimisation.md`` (``python -m vvsteer.ocp.study``).
"""
from .expected_cost import PARAMS, ExpectedCost, evaluate_expected_cost, expected_cost_for
from .mechanisms import MECHANISM_PARAMS, optimise_mechanism
from .optimal_steering import OptimalSteering, optimal_steering
from .optimise import (GridResult, OptimisationError, OptimisationResult, default_grid, grid_search,
                       optimise_continuous)
from .surrogate import surrogate_optimise

__all__ = ["PARAMS", "ExpectedCost", "evaluate_expected_cost", "expected_cost_for", "MECHANISM_PARAMS", "optimise_mechanism",
           "OptimalSteering", "optimal_steering", "GridResult", "OptimisationError", "OptimisationResult",
           "default_grid", "grid_search", "optimise_continuous", "surrogate_optimise"]
