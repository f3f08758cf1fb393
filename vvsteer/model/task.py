"""Task: the desired path y*(x), the start state and the desired yaw rate ω̂* (paper §2.1.1, §2.1.3).

The path is a small numba-friendly description: ``kind = 0`` is the analytic slalom
y*(x) = A sin(πx/D); ``kind = 1`` is a table sampled at ``dx`` (other manoeuvres). The path of a
configuration is ``vvsteer.model.manoeuvres.path_from_config``, which holds the manoeuvre names.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

__all__ = ["DesiredPath", "OMEGA_STAR_MODES", "PATH_SINE", "PATH_TABLE", "START_STATES", "arc_small_angle_yaw_rate",
           "arc_yaw_rate", "course_angle", "course_direction", "desired_yaw_rate", "path_y", "preview_offset",
           "slalom_path", "slalom_with_lead_in", "table_path"]

PATH_SINE, PATH_TABLE = 0, 1
OMEGA_STAR_MODES = {"arc": 0, "arc_small_angle": 1, "bearing": 2}
START_STATES = ("tangent", "straight", "apex")


@dataclass(frozen=True)
class DesiredPath:
    """Desired lateral position y*(x) in m as a function of longitudinal position x in m."""

    kind: int
    amplitude_m: float = 0.0
    half_wavelength_m: float = 1.0
    dx_m: float = 1.0
    table_y_m: np.ndarray = None  # type: ignore[assignment]
    length_m: float = 0.0  # the run ends when X >= length_m
    name: str = "slalom"

    def y(self, x_m):
        """y*(x), vectorised."""
        x = np.asarray(x_m, dtype=float)
        if self.kind == PATH_SINE:
            return self.amplitude_m * np.sin(np.pi * x / self.half_wavelength_m)
        return np.interp(x / self.dx_m, np.arange(self.table_y_m.size), self.table_y_m)

    def slope(self, x_m):
        """dy*/dx."""
        x = np.asarray(x_m, dtype=float)
        if self.kind == PATH_SINE:
            k = np.pi / self.half_wavelength_m
            return self.amplitude_m * k * np.cos(k * x)
        return np.interp(x / self.dx_m, np.arange(self.table_y_m.size), np.gradient(self.table_y_m, self.dx_m))

    def start_state(self, mode: str = "tangent"):
        """(X0, Y0, ψ0) of ``config.start_state``: on the path at x = 0 heading along its tangent,
        "straight" there with ψ0 = 0, or "apex" at the slalom's first apex (D/2, A) with ψ0 = 0."""
        if mode == "tangent":
            return 0.0, float(self.y(0.0)), float(np.arctan(self.slope(0.0)))
        if mode == "straight":
            return 0.0, float(self.y(0.0)), 0.0
        if mode == "apex":
            if self.kind != PATH_SINE:
                raise ValueError(f"start_state='apex' needs the analytic slalom path; path {self.name!r} has no apex")
            return 0.5 * self.half_wavelength_m, float(self.amplitude_m), 0.0
        raise ValueError(f"start_state={mode!r}; expected one of {START_STATES}")

    def numba_args(self):
        table = self.table_y_m if self.table_y_m is not None else np.zeros(1)
        return self.kind, self.amplitude_m, self.half_wavelength_m, self.dx_m, np.ascontiguousarray(table, float)


def slalom_path(amplitude_m: float = 3.0, cone_spacing_m: float = 62.5, n_cones: int = 10) -> DesiredPath:
    """y*(x) = A sin(πx/D): cone spacing D is half the wavelength; cones (apexes) at x = D(n + ½)."""
    return DesiredPath(PATH_SINE, amplitude_m, cone_spacing_m, length_m=n_cones * cone_spacing_m, name="slalom")


def table_path(x_m, y_m, length_m: float, name: str, dx_m: float = 0.05) -> DesiredPath:
    """A path from samples, re-tabulated at a uniform ``dx_m`` starting at x = 0."""
    x_m, y_m = np.asarray(x_m, float), np.asarray(y_m, float)
    if x_m[0] > 0 or np.any(np.diff(x_m) <= 0):
        raise ValueError("path x_m must start at or before 0 and increase strictly")
    grid = np.arange(0.0, x_m[-1] + dx_m / 2, dx_m)
    return DesiredPath(PATH_TABLE, dx_m=dx_m, table_y_m=np.interp(grid, x_m, y_m), length_m=length_m, name=name)


def slalom_with_lead_in(amplitude_m: float, cone_spacing_m: float, n_cones: int, lead_in_m: float) -> DesiredPath:
    """Straight lead-in of ``lead_in_m`` (y* = 0, heading 0), then the slalom starting at its inflection.

    The path's heading jumps by atan(Aπ/D) at x = lead_in_m (the preview smooths it); the run covers
    the lead-in plus the ``n_cones`` half-wavelengths.
    """
    D = cone_spacing_m
    length = lead_in_m + n_cones * D
    x = np.arange(0.0, length + 200.0, 0.05)
    y = np.where(x < lead_in_m, 0.0, amplitude_m * np.sin(np.pi * (x - lead_in_m) / D))
    path = table_path(x, y, length, "slalom_lead_in")
    return path


@njit(cache=True, error_model="numpy")
def path_y(x, kind, amplitude, half_wavelength, dx, table):
    """y*(x) in m (compiled)."""
    if kind == PATH_SINE:
        return amplitude * math.sin(math.pi * x / half_wavelength)
    u = x / dx
    if u <= 0.0:
        return table[0]
    i = int(u)
    if i >= table.size - 1:
        return table[table.size - 1]
    f = u - i
    return table[i] * (1.0 - f) + table[i + 1] * f


@njit(cache=True, error_model="numpy")
def desired_yaw_rate(X, Y, psi, cos_psi, sin_psi, y_target, v, T_P, mode):
    """ω̂* (rad/s): the yaw rate that takes the vehicle back to the path in preview time T_P.

    ``y_target`` = y*(X + vT_P).  mode 0 "arc": the circular arc tangent to the heading through
    the target, ω* = 2vΔy/(Δx²+Δy²); 1 "arc_small_angle": 2[(y_t − Y) − vT_P ψ]/(vT_P²);
    2 "bearing": atan2(Δy, Δx)/T_P (paper §2.1.1). ``psi`` (rad) is the heading ψ and (cos_psi, sin_psi)
    its cos and sin, or all three the course χ's (``course_direction``, ``course_angle``) under
    ``omega_star_reference="course"``, which puts χ for ψ in all three forms. Mode 1 uses the angle,
    the others its cos and sin.
    """
    if mode == 0:
        dx, dy = preview_offset(Y, cos_psi, sin_psi, y_target, v, T_P)
        return arc_yaw_rate(dx, dy, v)
    if mode == 1:
        return arc_small_angle_yaw_rate(Y, psi, y_target, v, T_P)
    dx, dy = preview_offset(Y, cos_psi, sin_psi, y_target, v, T_P)
    return math.atan2(dy, dx) / T_P


@njit(cache=True, error_model="numpy")
def arc_small_angle_yaw_rate(Y, psi, y_target, v, T_P):
    """ω* of "arc_small_angle" at heading ψ: 2[(y_t − Y) − vT_P ψ]/(vT_P²)."""
    dxw = v * T_P
    dyw = y_target - Y
    return 2.0 * (dyw - dxw * psi) / (v * T_P * T_P)


@njit(cache=True)
def course_angle(psi, v, v_y):
    """The course χ = ψ + β (rad), β = atan2(v_y, v): the angle of ``course_direction``."""
    return psi + math.atan2(v_y, v)


@njit(cache=True)
def course_direction(cos_psi, sin_psi, v, v_y):
    """(cos χ, sin χ) of the course χ = ψ + β, β = atan2(v_y, v): the direction of the velocity.

    Passed to ``desired_yaw_rate`` in place of the heading's (``omega_star_reference="course"``);
    at v_y = 0 it returns (cos ψ, sin ψ) exactly.
    """
    t = v_y / v
    cb = 1.0 / math.sqrt(1.0 + t * t)
    sb = t * cb
    return cos_psi * cb - sin_psi * sb, sin_psi * cb + cos_psi * sb


@njit(cache=True)
def preview_offset(Y, cos_psi, sin_psi, y_target, v, T_P):
    """(Δx, Δy): the preview target (X + vT_P, y*(X + vT_P)) in the vehicle's frame (m)."""
    dxw = v * T_P
    dyw = y_target - Y
    return cos_psi * dxw + sin_psi * dyw, -sin_psi * dxw + cos_psi * dyw


@njit(cache=True, error_model="numpy")
def arc_yaw_rate(dx, dy, v):
    """ω* of the circular arc tangent to the heading through the target (Δx, Δy): 2vΔy/(Δx²+Δy²)."""
    return 2.0 * v * dy / (dx * dx + dy * dy)
