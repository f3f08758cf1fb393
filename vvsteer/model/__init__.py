"""The paper's model: task, vehicle, perception, controllers, costs, engine, adaptation."""
from .config import DEG, SteeringConfig
from .simulator import PER_RUN, SimulationResult, per_run_values, prepare, run_prepared, run_seeds, simulate

__all__ = ["DEG", "PER_RUN", "SimulationResult", "SteeringConfig", "per_run_values", "prepare",
           "run_prepared", "run_seeds", "simulate"]
