"""The manoeuvres: a registry of their names and path builders (``config.manoeuvre``), the ISO 3888-1
single and double lane change and a curve; the slalom's builders live in ``vvsteer.model.task``.

``MANOEUVRES`` (the names, in order) and ``path_from_config`` are the one place the names live: the
configuration's choices, the CLI and the options table read them from here. To add a manoeuvre,
write its builder ``f(config) -> DesiredPath`` and add it to ``_BUILDERS``.

Geometry (ISO 3888-1:1999, "Passenger cars — Test track for a severe lane-change manoeuvre —
Part 1: Double lane-change"): the track is a sequence of cone-lined sections

    section   1 (entry lane)   2 (gap)   3 (side lane)   4 (gap)   5+6 (exit lane)
    length    15 m             30 m      25 m            25 m      30 m (15 + 15)
    lane y    0                —         3.5 m           —         0
    width     1.1 b + 0.25 m   —         1.2 b + 0.25 m  —         1.3 b + 0.25 m

with b the vehicle width, and a lateral offset of 3.5 m between the entry and the side lane (125 m
in all). The lengths and the offset are the standard's; the lane widths (used only for plotting the
cones, never by the model) are as recalled from the 1999 edition and not checked against the text.
The standard defines cones, not a path. The desired path y*(x) used here is the lane centreline
(the 3.5 m offset taken centre to centre; the lanes' different widths would shift the centres by
less than 0.15 m), joined across each gap section by a quintic ("minimum-jerk") transition
y = y0 + (y1 − y0)(10s³ − 15s⁴ + 6s⁵), s = (x − x0)/L, whose slope and curvature are continuous and
whose peak curvature is 5.774·|y1 − y0|/L² (0.0225 1/m for 3.5 m over 30 m; 0.0323 1/m over 25 m).
The single lane change is the first half: entry lane, 30 m transition, then the side lane.

**Curve** (not an ISO manoeuvre; the case washout exists for): a net heading change Δψ (default 20°)
with the heading ψ(x) = Δψ·(10s³ − 15s⁴ + 6s⁵), s = (x − x0)/L over L = 60 m, and y*(x) = ∫ tan ψ dx;
then straight on at heading Δψ. Peak dψ/dx = 1.875·Δψ/L (0.0109 1/m: radius ≈ 92 m, ≈ 4 m/s² at
70 km/h). The lateral error stays the vertical offset y − y*(X) (``docs/model.md``), which on the new heading is
1/cos Δψ (6 % at 20°) larger than the perpendicular distance.

Both paths get a straight lead-in (the driver starts on the path with zero yaw rate) of
``LEAD_IN_M`` and a lead-out of ``LEAD_OUT_M`` so the response has settled by the end of the run;
the run ends at the end of the lead-out. At the paper's 70 km/h the double lane change asks for up
to 0.0323·19.44² ≈ 12 m/s² of lateral acceleration on the path itself — beyond a real car's linear
range; the linear vehicle models follow it anyway and the driver's preview (v·T_P ≈ 35 m) cuts it.
"""
from __future__ import annotations

import numpy as np

from .task import DesiredPath, slalom_path, slalom_with_lead_in, table_path

__all__ = ["CURVE", "ISO3888_1", "ISO_MANOEUVRES", "LEAD_IN_M", "LEAD_OUT_M", "MANOEUVRES",
           "QUINTIC_PEAK_CURVATURE", "centreline", "curve_heading_rad", "curve_path", "lane_boundaries",
           "manoeuvre_path", "manoeuvre_sections", "path_from_config", "peak_curvature_1_m",
           "quintic_transition", "slalom_from_config"]

#: ISO 3888-1 section lengths (m) and the lateral offset of the side lane (m).
ISO3888_1 = {"entry_m": 15.0, "gap1_m": 30.0, "side_m": 25.0, "gap2_m": 25.0, "exit_m": 30.0,
             "offset_m": 3.5}
LEAD_IN_M = 60.0
LEAD_OUT_M = 80.0
#: peak |d²/ds²| of the quintic smoothstep 10s³ − 15s⁴ + 6s⁵ (at s = ½ ± √3/6)
QUINTIC_PEAK_CURVATURE = 10.0 / np.sqrt(3.0)
#: The ISO 3888-1 manoeuvres (cone lanes, ``manoeuvre_sections``).
ISO_MANOEUVRES = ("lane_change", "double_lane_change")
CURVE = {"heading_change_deg": 20.0, "transition_m": 60.0, "lead_out_m": 150.0}


def quintic_transition(x_m, x0_m: float, length_m: float, y0_m: float, y1_m: float):
    """y(x) moving from y0 to y1 over [x0, x0 + L] by 10s³ − 15s⁴ + 6s⁵ (C² smooth), constant outside."""
    if not length_m > 0:
        raise ValueError(f"length_m must be > 0, got {length_m!r}")
    s = np.clip((np.asarray(x_m, float) - x0_m) / length_m, 0.0, 1.0)
    return y0_m + (y1_m - y0_m) * s ** 3 * (10.0 - 15.0 * s + 6.0 * s * s)


def manoeuvre_sections(name: str, lead_in_m: float = LEAD_IN_M, lead_out_m: float = LEAD_OUT_M):
    """The manoeuvre as straight and transition pieces: list of (kind, x_start_m, length_m, y_start_m, y_end_m)."""
    if name not in ISO_MANOEUVRES:
        raise ValueError(f"manoeuvre={name!r}; expected one of {ISO_MANOEUVRES}")
    g, h = ISO3888_1, ISO3888_1["offset_m"]
    pieces = [("straight", lead_in_m + g["entry_m"], 0.0, 0.0), ("transition", g["gap1_m"], 0.0, h),
              ("straight", g["side_m"], h, h)]
    if name == "double_lane_change":
        pieces += [("transition", g["gap2_m"], h, 0.0), ("straight", g["exit_m"], 0.0, 0.0)]
    pieces.append(("straight", lead_out_m, pieces[-1][3], pieces[-1][3]))
    out, x = [], 0.0
    for kind, length, y0, y1 in pieces:
        out.append((kind, x, length, y0, y1))
        x += length
    return out


def centreline(x_m, sections):
    """Desired lateral position y*(x) (m) of a manoeuvre given by ``manoeuvre_sections``."""
    x = np.asarray(x_m, float)
    y = np.full(x.shape, sections[0][3])
    for kind, x0, length, y0, y1 in sections:
        if kind == "transition":
            inside = x >= x0
            y = np.where(inside, quintic_transition(x, x0, length, y0, y1), y)
    return y


def peak_curvature_1_m(name: str) -> float:
    """Analytic bound of |y*''| (1/m) of a manoeuvre's path (the curvature bound, small slopes)."""
    return max(QUINTIC_PEAK_CURVATURE * abs(y1 - y0) / length ** 2
               for kind, _, length, y0, y1 in manoeuvre_sections(name) if kind == "transition")


def curve_heading_rad(x_m, heading_change_deg: float = CURVE["heading_change_deg"], x0_m: float = LEAD_IN_M,
                      transition_m: float = CURVE["transition_m"]):
    """Desired heading ψ*(x) (rad) of the curve: 0 → Δψ by the quintic smoothstep over [x0, x0 + L]."""
    if not -80.0 < heading_change_deg < 80.0:
        raise ValueError(f"heading_change_deg must be in (-80, 80), got {heading_change_deg!r}")
    return quintic_transition(x_m, x0_m, transition_m, 0.0, np.radians(heading_change_deg))


def curve_path(heading_change_deg: float = CURVE["heading_change_deg"], transition_m: float = CURVE["transition_m"],
               lead_in_m: float = LEAD_IN_M, lead_out_m: float = CURVE["lead_out_m"], dx_m: float = 0.05) -> DesiredPath:
    """A curve with a net heading change: y*(x) = ∫₀ˣ tan ψ*(ξ) dξ (trapezoid on the dx grid)."""
    length = lead_in_m + transition_m + lead_out_m
    x = np.arange(0.0, length + 4 * dx_m, dx_m)
    slope = np.tan(curve_heading_rad(x, heading_change_deg, lead_in_m, transition_m))
    y = np.concatenate([[0.0], np.cumsum(0.5 * (slope[1:] + slope[:-1]) * dx_m)])
    return table_path(x, y, length_m=length, name="curve", dx_m=dx_m)


def manoeuvre_path(config, dx_m: float = 0.05) -> DesiredPath:
    """Tabulated ``DesiredPath`` of a lane change or the curve.

    Parameters
    ----------
    config : SteeringConfig
        ``config.manoeuvre`` in {"lane_change", "double_lane_change", "curve"}.
    dx_m : float
        Table spacing (m).

    Returns
    -------
    DesiredPath
        y*(x) in m, tabulated at ``dx_m``.
    """
    if config.manoeuvre == "curve":
        return curve_path(dx_m=dx_m)
    sections = manoeuvre_sections(config.manoeuvre)
    length = sections[-1][1] + sections[-1][2]
    x = np.arange(0.0, length + 4 * dx_m, dx_m)
    return table_path(x, centreline(x, sections), length_m=length, name=config.manoeuvre, dx_m=dx_m)


def lane_boundaries(name: str, vehicle_width_m: float = 1.9):
    """ISO 3888-1 cone lanes for plotting: list of (x_start_m, x_end_m, y_centre_m, width_m)."""
    if name not in ISO_MANOEUVRES:
        raise ValueError(f"manoeuvre={name!r} has no ISO 3888-1 lanes; expected one of {ISO_MANOEUVRES}")
    if not vehicle_width_m > 0:
        raise ValueError(f"vehicle_width_m must be > 0, got {vehicle_width_m!r}")
    b = vehicle_width_m
    widths = {"entry": 1.1 * b + 0.25, "side": 1.2 * b + 0.25, "exit": 1.3 * b + 0.25}
    g, x0 = ISO3888_1, LEAD_IN_M
    lanes = [(x0, x0 + g["entry_m"], 0.0, widths["entry"])]
    xs = x0 + g["entry_m"] + g["gap1_m"]
    lanes.append((xs, xs + g["side_m"], g["offset_m"], widths["side"]))
    if name == "double_lane_change":
        xe = xs + g["side_m"] + g["gap2_m"]
        lanes.append((xe, xe + g["exit_m"], 0.0, widths["exit"]))
    return lanes


def slalom_from_config(config) -> DesiredPath:
    """The slalom y*(x) = A sin(πx/D) of ``config`` (paper §2.1.1), with a straight lead-in under
    ``path_start="lead_in"``."""
    if config.path_start == "lead_in":
        return slalom_with_lead_in(config.path_amplitude_m, config.cone_spacing_m, config.n_cones, config.lead_in_m)
    return slalom_path(config.path_amplitude_m, config.cone_spacing_m, config.n_cones)


#: Path builder of each manoeuvre name, ``f(config) -> DesiredPath``; the order is that of ``MANOEUVRES``.
_BUILDERS = {
    "slalom": slalom_from_config,
    "lane_change": manoeuvre_path,
    "double_lane_change": manoeuvre_path,
    "curve": manoeuvre_path,
}
#: The manoeuvre names (``config.manoeuvre`` choices).
MANOEUVRES = tuple(_BUILDERS)


def path_from_config(config) -> DesiredPath:
    """The desired path of ``config.manoeuvre``.

    Parameters
    ----------
    config : SteeringConfig
        Uses ``manoeuvre`` and the path fields (A, D, number of cones, path start).

    Returns
    -------
    DesiredPath
        y*(x) in m.
    """
    try:
        build = _BUILDERS[config.manoeuvre]
    except KeyError:
        raise ValueError(f"manoeuvre={config.manoeuvre!r}; expected one of {MANOEUVRES}") from None
    return build(config)
