"""vvsteer: visual-vestibular steering models for driving-simulator research.

Implements Markkula, Romano, Waldram, Giles, Mole & Wilkie, "Modelling visual-vestibular
integration and behavioural adaptation in the driving simulator" (DSC 2018; TRF 66, 2019).

The main entry points are importable from the top level; each is loaded on first use, so
``import vvsteer`` itself stays light (no numba, casadi or matplotlib):

- :class:`~vvsteer.model.SteeringConfig`: every option of the model, validated and frozen
  (``vvsteer.model``);
- :func:`~vvsteer.model.simulate`: a batch of seeded runs of the driver-vehicle model
  (``vvsteer.model``);
- :func:`~vvsteer.model.adaptation.run_mechanism`: one adaptation mechanism, none or A-F, at a
  motion scaling α (``vvsteer.model.adaptation``);
- :func:`~vvsteer.comparisons.reproduce.reproduce`: the paper's protocol, figures and claims
  (``vvsteer.comparisons.reproduce``);
- :func:`~vvsteer.identification.fit`: driver-model parameters from a lab log
  (``vvsteer.identification``).

Examples
--------
>>> import vvsteer
>>> res = vvsteer.simulate(vvsteer.SteeringConfig(alpha=0.5), n_runs=4, seed=1)  # doctest: +SKIP
>>> res.J_tot.shape  # doctest: +SKIP
(4,)
"""
from __future__ import annotations

import importlib
from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("vvsteer")
except PackageNotFoundError:  # running from a source tree that is not installed
    __version__ = "0+unknown"

#: public name -> module it is imported from on first use (the stable public paths)
_LAZY = {
    "SteeringConfig": "vvsteer.model",
    "simulate": "vvsteer.model",
    "run_mechanism": "vvsteer.model.adaptation",
    "reproduce": "vvsteer.comparisons.reproduce",
    "fit": "vvsteer.identification",
}

__all__ = ["SteeringConfig", "fit", "reproduce", "run_mechanism", "simulate"]


def __getattr__(name: str):
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'vvsteer' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value  # later look-ups skip __getattr__
    return value


def __dir__():
    return sorted(set(globals()) | set(_LAZY))
