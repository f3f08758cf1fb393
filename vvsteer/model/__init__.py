"""The paper's model: task, vehicle, perception, controllers, costs, engine, adaptation."""
from .config import DEG, SteeringConfig
from .simulate import PER_RUN, SimulationResult, run_seeds, simulate

__all__ = ["DEG", "PER_RUN", "SimulationResult", "SteeringConfig", "run_seeds", "simulate"]
