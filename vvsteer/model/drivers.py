"""The registry of drivers: one name → one implementation, the list every other module uses.

* ``intermittent``: the paper's model (§2.1.2): evidence accumulation, intermittent motor
  primitives G and predictions H (the engine's kernels, ``I_DRIVER`` 0);
* ``continuous``: the continuous proportional driver (paper §2.2, Eq. 6) (the engine's kernels, ``I_DRIVER`` 1);
* ``lqg``: preview LQR with the Kalman (or static) yaw-rate estimator (``vvsteer.model.lqg``): a
  kernel of its own, on the same per-run noise streams.

``DRIVER_NAMES`` is importable without importing any implementation (the config's choices use it).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Optional  # noqa: UP035

__all__ = ["DRIVERS", "DRIVER_NAMES", "ENGINE_DRIVERS", "Driver", "get_driver", "kernel_code"]


@dataclass(frozen=True)
class Driver:
    """A driver model.

    Parameters
    ----------
    name : str
        The ``SteeringConfig.driver`` value.
    description : str
        One line for help texts.
    kernel_code : int or None
        ``I_DRIVER`` of the engine's kernels; None for a driver with a simulation of its own.
    simulate : str or None
        ``"module:function"`` of that simulation, ``f(config, seeds, values, record, path)`` returning a
        ``SimulationResult`` (imported when first used).
    """

    name: str
    description: str
    kernel_code: Optional[int] = None
    simulate: Optional[str] = None

    def simulation(self) -> Callable:
        """The driver's own simulation function (for drivers outside the engine's kernels)."""
        if self.simulate is None:
            raise ValueError(f"the {self.name} driver runs in the engine's kernels")
        import importlib

        module, _, name = self.simulate.partition(":")
        return getattr(importlib.import_module(module, __package__), name)


#: The drivers, by name.
DRIVERS = {d.name: d for d in (
    Driver("intermittent", "intermittent motor primitives, evidence accumulation (the paper's model)", 0),
    Driver("continuous", "continuous proportional steering after the delay ΔT/2", 1),
    Driver("lqg", "preview LQR with the Kalman yaw-rate estimator (optimal control)",
           simulate=".lqg:simulate_config"),
)}
#: Names of the drivers, in the registry's order.
DRIVER_NAMES = tuple(DRIVERS)
#: The drivers simulated by the engine's kernels (scalar and lock-step).
ENGINE_DRIVERS = tuple(n for n, d in DRIVERS.items() if d.kernel_code is not None)


def get_driver(name: str) -> Driver:
    """The driver called ``name``.

    Parameters
    ----------
    name : str
        One of ``DRIVER_NAMES``.

    Returns
    -------
    Driver
    """
    try:
        return DRIVERS[name]
    except KeyError:
        raise ValueError(f"driver={name!r} is not a known driver; expected one of {DRIVER_NAMES}") from None


def kernel_code(name: str) -> int:
    """``I_DRIVER`` of driver ``name`` in the engine's kernels (−1 for a driver with its own kernel)."""
    code = get_driver(name).kernel_code
    return -1 if code is None else code
