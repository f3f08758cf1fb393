"""``KalmanOptions``: the typed, frozen options of the Kalman perception strategy (``config.kalman``).

Validated on construction, hashable, and JSON round-trip through ``to_dict``/``from_dict``. The options
remember which keys were given: ``to_dict()`` returns exactly those (so result files hold the same
``"kalman"`` dict as the configuration that made them), while attributes give the effective values.
For code written against the old dict, ``opts["key"]``, ``opts.get("key")``, ``keys()``, ``in``, ``len``
and ``dict(opts)`` behave as on the dict of the given keys (item access also gives defaults).

This module imports only ``vvsteer.model.suboptions`` (the configuration imports it).
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

from ..suboptions import SubOptions

__all__ = ["KALMAN_OPTIONS", "KalmanOptions"]

#: Options of ``config.kalman`` with their defaults.
KALMAN_OPTIONS = {
    "sigma_u_deg": 1.0,  # σ_u, steering-equivalent process noise per step (deg); math.inf = flat prior
    "alpha_hat": 1.0,  # α̂, internal vestibular gain: a number >= 0, or "alpha" (the mechanism-B analogue)
    "scc": False,  # semicircular-canal dynamics in the internal model: False, True, "sensory_dynamics", "threshold_fit"
    "delays": None,  # {"vis_s": d_vis, "ves_s": d_ves}: sensory delays (s), whole multiples of dt_s
    "R_adaptation": "none",  # "none" | "paper" (use sigma_*_hat from adapt_R; the mechanism-A analogue)
    "sigma_vis_hat_rad_s": None,  # internal per-sample σ_vis in R (None: from config.sigma_vis_rad_s)
    "sigma_ves_hat_rad_s": None,  # internal per-sample σ_ves in R (None: from config.sigma_ves_rad_s)
    "otolith": False,  # otolith measurement of lateral specific force: False, True, "sensory_dynamics", "threshold_fit"
    "sigma_oto_m_s2": None,  # otolith noise (m/s², noise_mode as the cues); None: u·σ_ves (sensors.otolith_noise_std)
    "backend": "numpy",  # steady-state gain from the DARE ("numpy", scipy) or by iterating filterpy ("filterpy")
    "internal_model": "plant",  # "plant": the simulator's Euler (F, g); "zoh": exact ZOH of the ODE
}
_HELP = {
    "sigma_u_deg": "σ_u, steering-equivalent process noise per step (deg); `inf`: flat prior (Eqs. 2–3)",
    "alpha_hat": "α̂, internal vestibular gain: a number >= 0, or 'alpha' (the mechanism-B analogue)",
    "scc": "semicircular-canal dynamics: False, True (= 'sensory_dynamics'), 'sensory_dynamics', 'threshold_fit'",
    "delays": "sensory delays {'vis_s': d_vis, 'ves_s': d_ves} (s), whole multiples of dt_s",
    "R_adaptation": "'none' or 'paper': R from the last run's residuals (the mechanism-A analogue)",
    "sigma_vis_hat_rad_s": "internal per-sample σ_vis in R (None: from sigma_vis_rad_s)",
    "sigma_ves_hat_rad_s": "internal per-sample σ_ves in R (None: from sigma_ves_rad_s)",
    "otolith": "otolith measurement of lateral specific force: False, True, 'sensory_dynamics', 'threshold_fit'",
    "sigma_oto_m_s2": "otolith noise (m/s²); None: u·σ_ves",
    "backend": "steady-state gain from the DARE ('numpy') or by iterating filterpy ('filterpy')",
    "internal_model": "'plant': the simulator's Euler (F, g); 'zoh': exact ZOH of the vehicle ODE",
}
_SENSOR_KINDS = (False, None, "sensory_dynamics", "threshold_fit")


def _is_number(v) -> bool:
    return not isinstance(v, bool) and isinstance(v, (int, float))


@dataclass(frozen=True, eq=False)
class KalmanOptions(SubOptions):
    """Options of the Kalman yaw-rate estimator (``SteeringConfig.kalman``); see ``KALMAN_OPTIONS``.

    Parameters
    ----------
    sigma_u_deg : float
        σ_u, steering-equivalent process noise per step (deg), > 0; ``math.inf`` is the flat prior.
    alpha_hat : float or "alpha"
        α̂, the internal vestibular gain (>= 0), or "alpha" for α̂ = α.
    scc, otolith : bool or str
        Canal dynamics / otolith measurement: False, True (= "sensory_dynamics"), "sensory_dynamics",
        "threshold_fit".
    delays : dict or None
        ``{"vis_s": d_vis, "ves_s": d_ves}`` sensory delays (s); stored as a tuple of pairs.
    R_adaptation : str
        "none" or "paper".
    sigma_vis_hat_rad_s, sigma_ves_hat_rad_s, sigma_oto_m_s2 : float or None
        Internal per-sample noise in R (None: from the configuration), > 0.
    backend : str
        "numpy" (DARE) or "filterpy" (iteration).
    internal_model : str
        "plant" or "zoh".
    given : tuple or None
        Names set explicitly (``to_dict`` returns these); None: those that differ from the defaults.
    """

    sigma_u_deg: float = 1.0
    alpha_hat: float | str = 1.0
    scc: bool | str = False
    delays: tuple | None = None
    R_adaptation: str = "none"
    sigma_vis_hat_rad_s: float | None = None
    sigma_ves_hat_rad_s: float | None = None
    otolith: bool | str = False
    sigma_oto_m_s2: float | None = None
    backend: str = "numpy"
    internal_model: str = "plant"
    given: tuple | None = dataclasses.field(default=None, repr=False)

    _DEFAULTS = KALMAN_OPTIONS
    _HELP = _HELP
    _LABEL = "kalman"

    def __post_init__(self):
        d = self.delays
        if isinstance(d, dict):
            if set(d) - {"vis_s", "ves_s"}:
                raise ValueError(f"kalman delays must be a dict with keys 'vis_s', 'ves_s', got {d!r}")
            object.__setattr__(self, "delays", tuple(d.items()))
        elif d is not None and not (isinstance(d, tuple) and all(isinstance(p, tuple) and len(p) == 2 for p in d)):
            raise ValueError(f"kalman delays must be a dict with keys 'vis_s', 'ves_s', got {d!r}")
        self._set_given()
        self._validate()

    def _validate(self):
        s = self.sigma_u_deg
        if not _is_number(s) or not s > 0:
            raise ValueError(f"kalman sigma_u_deg must be a number > 0 (math.inf for a flat prior), got {s!r}")
        a = self.alpha_hat
        if a != "alpha" and (not _is_number(a) or not math.isfinite(a) or a < 0):
            raise ValueError(f"kalman alpha_hat must be a number >= 0 or 'alpha', got {a!r}")
        if self.scc is not True and self.scc not in _SENSOR_KINDS:
            raise ValueError(f"kalman scc must be False, True, 'sensory_dynamics' or 'threshold_fit', got {self.scc!r}")
        if self.otolith is not True and self.otolith not in _SENSOR_KINDS:
            raise ValueError(f"kalman otolith must be False, True, 'sensory_dynamics' or 'threshold_fit', "
                             f"got {self.otolith!r}")
        so = self.sigma_oto_m_s2
        if so is not None and (not _is_number(so) or not so > 0):
            raise ValueError(f"kalman sigma_oto_m_s2 must be None or a number > 0, got {so!r}")
        for key, v in self.delay_s.items():
            if not _is_number(v) or not math.isfinite(v) or v < 0:
                raise ValueError(f"kalman delays[{key!r}] must be a number >= 0 (s), got {v!r}")
        if self.R_adaptation not in ("none", "paper"):
            raise ValueError(f"kalman R_adaptation must be 'none' or 'paper', got {self.R_adaptation!r}")
        for key in ("sigma_vis_hat_rad_s", "sigma_ves_hat_rad_s"):
            v = getattr(self, key)
            if v is not None and (not _is_number(v) or not v > 0):
                raise ValueError(f"kalman {key} must be None or a number > 0, got {v!r}")
        if self.backend not in ("numpy", "filterpy"):
            raise ValueError(f"kalman backend must be 'numpy' or 'filterpy', got {self.backend!r}")
        if self.internal_model not in ("plant", "zoh"):
            raise ValueError(f"kalman internal_model must be 'plant' or 'zoh', got {self.internal_model!r}")
        has_delay = any(v for v in self.delay_s.values())
        if math.isinf(self.sigma_u_deg) and (self.scc or self.otolith or has_delay):
            raise ValueError("kalman sigma_u_deg=inf (flat prior) is defined only for the 2-state model "
                             "(scc=False, otolith=False, no delays); use a large finite value instead")
        if self.otolith and has_delay:
            raise ValueError("kalman otolith is not supported together with sensory delays")

    # ------------------------------------------------------------------ derived values
    @property
    def delay_s(self) -> dict:
        """Sensory delays ``{"vis_s": d_vis, "ves_s": d_ves}`` in s (0 when not given)."""
        d = dict(self.delays or ())
        return {"vis_s": d.get("vis_s", 0.0), "ves_s": d.get("ves_s", 0.0)}

    def delay_steps(self, dt_s: float) -> dict:
        """The sensory delays in whole steps of ``dt_s`` (ValueError if one is not a whole number)."""
        steps = {}
        for key, v in self.delay_s.items():
            n = v / dt_s
            if abs(n - round(n)) > 1e-6:
                raise ValueError(f"kalman delays[{key!r}]={v} must be a whole number of dt_s={dt_s} steps")
            steps[key] = int(round(n))
        return steps

    def check_steps(self, dt_s: float) -> None:
        """ValueError unless the delays are whole numbers of steps of ``dt_s``."""
        self.delay_steps(dt_s)

    @property
    def canal_dynamics(self):
        """The semicircular-canal model in use ("sensory_dynamics", "threshold_fit") or None."""
        return "sensory_dynamics" if self.scc is True else (self.scc or None)

    @property
    def otolith_kind(self):
        """The otolith model in use ("sensory_dynamics", "threshold_fit") or None."""
        return "sensory_dynamics" if self.otolith is True else (self.otolith or None)

    def resolved(self) -> dict:
        """Every option with its effective value (``scc``/``otolith`` True → "sensory_dynamics",
        ``delays`` as a dict or None), the form of ``KALMAN_OPTIONS``."""
        out = {k: getattr(self, k) for k in KALMAN_OPTIONS}
        out["delays"] = None if self.delays is None else dict(self.delays)
        out["scc"] = self.canal_dynamics or self.scc
        out["otolith"] = self.otolith_kind or self.otolith
        return out

    # ------------------------------------------------------------------ serialisation
    @classmethod
    def from_dict(cls, data: dict) -> "KalmanOptions":
        """Options from a dict of given keys (unknown key: ValueError naming it and the known ones)."""
        if not isinstance(data, dict):
            raise ValueError(f"kalman must be a dict of options, got {type(data).__name__}")
        unknown = set(data) - set(KALMAN_OPTIONS)
        if unknown:
            raise ValueError(f"unknown kalman option(s) {sorted(unknown)}; known: {sorted(KALMAN_OPTIONS)}")
        return cls(**data, given=tuple(data))

    def __getitem__(self, key):
        if key == "delays":
            return None if self.delays is None else dict(self.delays)
        return super().__getitem__(key)

