"""Options of the LQG driver (``LQGOptions``), in a light module the configuration can import."""
from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass, fields
__all__ = ["LQGOptions"]


def _check_number(name: str, v, strict: bool, optional: bool = False) -> None:
    if optional and v is None:
        return
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v < 0 or (strict and v == 0):
        raise ValueError(f"LQG {name} must be a finite number {'>' if strict else '>='} 0, got {v!r}")


@dataclass(frozen=True)
class LQGOptions:
    """Options of the LQG driver (frozen, validated, hashable; JSON round-trip with ``to_dict``/``from_dict``).

    Parameters
    ----------
    preview_s : float
        Preview horizon N_p Δt (s); the optimal preview gains have decayed long before the default 12 s.
    delay_s : float or None
        Control delay (s); None: ΔT/2 of the continuous driver (0.2 s by default).
    k_steer : float or None
        Weight of J_steer,cont in the LQR cost (Eq. 6); None: the config's ``k_steer``, else the continuous
        driver's 0.1.
    """

    preview_s: float = 12.0
    delay_s: float | None = None
    k_steer: float | None = None

    def __post_init__(self):
        _check_number("preview_s", self.preview_s, strict=True)
        _check_number("delay_s", self.delay_s, strict=False, optional=True)
        _check_number("k_steer", self.k_steer, strict=True, optional=True)

    def replace(self, **changes) -> "LQGOptions":
        """A copy with some options changed (validated); unknown names raise ``ValueError``."""
        unknown = set(changes) - {f.name for f in fields(self)}
        if unknown:
            raise ValueError(f"unknown LQG option(s) {sorted(unknown)}; known: {sorted(f.name for f in fields(self))}")
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict:
        """The options as a JSON-ready dict."""
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, data) -> "LQGOptions":
        """Options from a dict (unknown names raise ``ValueError``); an ``LQGOptions`` is returned as is."""
        if isinstance(data, cls):
            return data
        if not isinstance(data, dict):
            raise ValueError(f"LQG options must be a dict or LQGOptions, got {data!r}")
        return cls().replace(**data)

    @classmethod
    def coerce(cls, value) -> "LQGOptions":
        """``value`` as ``LQGOptions`` (a dict is read with ``from_dict``; None: the defaults)."""
        return cls() if value is None else cls.from_dict(value)

    @classmethod
    def describe(cls) -> list:
        """(key, default, help) of every option, for the options table."""
        return [("preview_s", 12.0, "preview horizon N_p Δt (s)"),
                ("delay_s", None, "control delay (s); None: ΔT/2"),
                ("k_steer", None, "weight of J_steer,cont in the LQR cost; None: the config's k_steer, else 0.1")]

    def to_json(self, **kw) -> str:
        """``to_dict`` as JSON text."""
        return json.dumps(self.to_dict(), **kw)

    @classmethod
    def from_json(cls, text: str) -> "LQGOptions":
        """Options from ``to_json`` text."""
        return cls.from_dict(json.loads(text))

    def resolve(self, config) -> dict:
        """The options for ``config``: ``delay_s`` and ``k_steer`` as numbers, ``n_preview``/``n_delay`` in steps.

        Parameters
        ----------
        config : SteeringConfig
            The model (Δt, ΔT, k_steer).

        Returns
        -------
        dict
            preview_s, delay_s (s), k_steer, n_preview, n_delay (steps).
        """
        o = self.to_dict()
        if o["delay_s"] is None:
            o["delay_s"] = config.delta_T_s / 2
        if o["k_steer"] is None:
            o["k_steer"] = config.k_steer if config.k_steer is not None else 0.1
        for key in ("preview_s", "delay_s"):
            n = o[key] / config.dt_s
            if abs(n - round(n)) > 1e-6:
                raise ValueError(f"LQG {key}={o[key]} must be a whole number of dt_s={config.dt_s} steps")
        o["n_preview"] = int(round(o["preview_s"] / config.dt_s))
        o["n_delay"] = int(round(o["delay_s"] / config.dt_s))
        return o
