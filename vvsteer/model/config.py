"""One frozen configuration object holding every option of the model (spec model.md §12).

Defaults follow the spec's recommended choices. ``SteeringConfig`` validates on construction,
round-trips through JSON and is stored in every result file.
"""
from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass, field, fields

DEG = math.pi / 180.0

_CHOICES = {
    "driver": ("intermittent", "continuous"),
    "manoeuvre": ("slalom", "lane_change", "double_lane_change", "curve"),
    "path_start": ("inflection_aligned", "lead_in"),
    "start_state": ("tangent", "straight", "apex"),
    "vehicle_model": ("fitted_2state", "single_track"),
    "omega_star_mode": ("arc", "arc_small_angle", "bearing"),
    "omega_star_reference": ("heading", "course"),
    "noise_mode": ("per_sample", "density", "evidence_step"),
    "k_acts_on": ("delta_error", "yaw_rate_error"),
    "H_scaling": ("normalised", "scaled_K_Gss", "scaled_K_Gss_persist"),
    "steer_cost_amplitude": ("executed", "planned"),
    "steer_cost_units": ("rad", "deg"),
    "steer_cost_cont_sum": ("samples", "time_average"),
    "reliability_inputs": ("perceived", "literal"),
    "mechanism_labels": ("corrected", "literal"),
    "B_alpha0": ("vis_only", "skip"),
    "K_continuous": ("reoptimise", "reuse_2.04"),
    "E_search": ("nested", "sequential"),
    "perception": ("cue_integration", "kalman"),
    "kinematics": ("exact", "small_angle"),
}

# (name, lower bound, strict) for numeric fields; None means no bound beyond finiteness.
_BOUNDS = {
    "dt_s": (0.0, True),
    "speed_m_s": (0.0, True),
    "path_amplitude_m": (0.0, False),
    "lead_in_m": (0.0, False),
    "cone_spacing_m": (0.0, True),
    "n_cones": (1, False),
    "T_P_s": (0.0, True),
    "alpha": (0.0, False),
    "sigma_vis_rad_s": (0.0, False),
    "sigma_ves_rad_s": (0.0, False),
    "sigma_star_rad_s": (0.0, False),
    "W_vis": (0.0, False),
    "K_s": (0.0, True),
    "k": (0.0, True),
    "delta_T_s": (0.0, True),
    "threshold": (0.0, True),
    "sigma_m": (0.0, False),
    "sigma_n": (0.0, False),
    "leak": (0.0, False),
    "gating": (0.0, False),
    "refractory_s": (0.0, False),
    "tau_s": (0.0, False),
    "tau_m": (0.0, False),
    "H_duration_s": (0.0, True),
    "k_path": (0.0, False),
    "k_steer": (0.0, False),
    "n_convergence_runs": (0, False),
    "steering_ratio": (0.0, True),
    "max_lateral_error_m": (0.0, True),
}


@dataclass(frozen=True)
class SteeringConfig:
    """Every parameter and option of the driver–vehicle model.

    Symbols follow the paper; SI units and radians (``*_rad_s`` is rad/s). ``k_steer=None``
    means the paper's default for the driver: 10 (intermittent), 0.1 (continuous).
    """

    # --- driver and time base -------------------------------------------------------------
    driver: str = "intermittent"
    dt_s: float = 0.01  # Δt [F c_timeStep]
    # --- task (§2) ------------------------------------------------------------------------
    manoeuvre: str = "slalom"
    speed_m_s: float = 70.0 / 3.6  # v
    path_amplitude_m: float = 3.0  # A
    cone_spacing_m: float = 62.5  # D (half wavelength)
    n_cones: int = 10
    path_start: str = "inflection_aligned"
    lead_in_m: float = 50.0  # straight lead-in before the first cone phase (path_start="lead_in")
    # (X0, Y0, ψ0): "tangent" (0, y*(0), atan y*'(0)); "straight" (0, y*(0), 0); "apex" (D/2, A, 0), the
    # slalom's first apex (the run still ends at X = n_cones·D, so it is D/2 shorter); v_y0 = r0 = δ0 = 0
    start_state: str = "tangent"
    T_P_s: float = 1.8  # preview time T_P
    omega_star_mode: str = "arc"
    # ψ in ω̂*: "heading", or "course" χ = ψ + atan2(v_y, v), the direction of the velocity (v_y of the
    # vehicle model also when sideslip=False, where the position still moves along ψ)
    omega_star_reference: str = "heading"
    omega_star_noise: bool = False
    sigma_star_rad_s: float = 0.5 * DEG  # used only when omega_star_noise
    # --- vehicle (§3) ---------------------------------------------------------------------
    vehicle_model: str = "fitted_2state"
    sideslip: bool = False
    kinematics: str = "exact"  # "small_angle": Ẋ = v, Ẏ = vψ (+ v_y), for linear analysis
    steering_ratio: float = 12.0  # i_s, single-track model only
    # --- perception (§5) ------------------------------------------------------------------
    perception: str = "cue_integration"
    alpha: float = 1.0  # motion scaling α
    sigma_vis_rad_s: float = 0.5 * DEG  # σ_vis
    sigma_ves_rad_s: float = 0.5 * DEG  # σ_ves
    W_vis: float = 0.5  # W_ves = 1 − W_vis
    vestibular_rescaling: bool = False  # mechanism (B) input side: ω̂_ves = (αω + ν)/α
    noise_mode: str = "per_sample"
    # --- control (§6, §7) -----------------------------------------------------------------
    K_s: float = 2.04  # steering response gain K
    k: float = 300.0  # accumulator gain k (k_ψ under k_acts_on="yaw_rate_error")
    delta_T_s: float = 0.4  # motor primitive duration ΔT
    threshold: float = 1.0
    k_acts_on: str = "delta_error"
    H_scaling: str = "normalised"  # "scaled_K_Gss_persist": H(t > T_H) = 1 − K·G_ss instead of 0
    H_duration_s: float = 2.0
    sigma_m: float = 0.1  # signal-dependent motor noise
    sigma_n: float = 0.0  # accumulator noise (Wiener increment σ_n √Δt)
    leak: float = 0.0  # λ
    gating: float = 0.0  # ε₀
    refractory_s: float = 0.0  # Δ_min
    tau_s: float = 0.0  # sensory delay
    tau_m: float = 0.0  # motor delay
    # --- costs (§8) -----------------------------------------------------------------------
    k_path: float = 1.0
    k_steer: float | None = None
    steer_cost_amplitude: str = "executed"
    steer_cost_units: str = "rad"
    steer_cost_cont_sum: str = "samples"
    max_lateral_error_m: float = 10.0  # divergence bound |y − y*|
    # --- adaptation protocol (§9, §10) ----------------------------------------------------
    reliability_inputs: str = "perceived"
    reweight_during_report: bool = True
    n_convergence_runs: int = 2
    mechanism_labels: str = "corrected"
    B_alpha0: str = "vis_only"
    K_continuous: str = "reoptimise"
    E_search: str = "nested"
    # --- extensions ------------------------------------------------------------------------
    kalman: dict = field(default_factory=dict)  # options of the Kalman perception strategy
    cueing: dict = field(default_factory=dict)  # options of the motion-cueing block

    def __post_init__(self):
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name in _CHOICES and value not in _CHOICES[f.name]:
                raise ValueError(
                    f"{f.name}={value!r} is not a known option; expected one of {_CHOICES[f.name]}")
            if f.name in ("omega_star_noise", "sideslip", "vestibular_rescaling",
                          "reweight_during_report") and not isinstance(value, bool):
                raise ValueError(f"{f.name} must be True or False, got {value!r}")
            if f.name in _BOUNDS or f.name == "k_steer":
                if f.name == "k_steer" and value is None:
                    continue
                if isinstance(value, bool) or not isinstance(value, (int, float)):
                    raise ValueError(f"{f.name} must be a number, got {value!r}")
                if not math.isfinite(value):
                    raise ValueError(f"{f.name} must be finite, got {value!r}")
                lo, strict = _BOUNDS.get(f.name, (0.0, False))
                if (strict and value <= lo) or (not strict and value < lo):
                    rel = ">" if strict else ">="
                    raise ValueError(f"{f.name} must be {rel} {lo}, got {value!r}")
        if self.W_vis > 1.0:
            raise ValueError(f"W_vis must be in [0, 1] (W_ves = 1 - W_vis), got {self.W_vis!r}")
        if not float(self.n_cones).is_integer() or not float(self.n_convergence_runs).is_integer():
            raise ValueError("n_cones and n_convergence_runs must be whole numbers")
        for name in ("delta_T_s", "H_duration_s", "tau_s", "tau_m", "refractory_s"):
            steps = getattr(self, name) / self.dt_s
            if abs(steps - round(steps)) > 1e-6:
                raise ValueError(
                    f"dt_s={self.dt_s} must divide {name}={getattr(self, name)} into a whole "
                    f"number of steps (got {steps:.4f})")
        if round(self.delta_T_s / self.dt_s) % 2:
            raise ValueError(f"dt_s={self.dt_s} must divide delta_T_s/2={self.delta_T_s / 2} "
                             "(the continuous driver's delay) into whole steps")
        if self.start_state == "apex" and (self.manoeuvre != "slalom" or self.path_start != "inflection_aligned"):
            raise ValueError(f"start_state='apex' (the first apex of the slalom) needs manoeuvre='slalom' and "
                             f"path_start='inflection_aligned', got manoeuvre={self.manoeuvre!r}, "
                             f"path_start={self.path_start!r}")
        for name in ("kalman", "cueing"):
            if not isinstance(getattr(self, name), dict):
                raise ValueError(f"{name} must be a dict of options")

    # ------------------------------------------------------------------ derived quantities
    @property
    def W_ves(self) -> float:
        return 1.0 - self.W_vis

    @property
    def k_steer_effective(self) -> float:
        if self.k_steer is not None:
            return float(self.k_steer)
        return 10.0 if self.driver == "intermittent" else 0.1

    @property
    def n_delay_steps(self) -> int:
        """Continuous-driver delay ΔT/2 in steps."""
        return int(round(self.delta_T_s / 2 / self.dt_s))

    @property
    def track_length_m(self) -> float:
        return self.n_cones * self.cone_spacing_m

    def replace(self, **changes) -> "SteeringConfig":
        """A copy with some fields changed (validated)."""
        unknown = set(changes) - {f.name for f in fields(self)}
        if unknown:
            raise ValueError(f"unknown option(s) {sorted(unknown)}; see SteeringConfig fields")
        return dataclasses.replace(self, **changes)

    # ------------------------------------------------------------------ serialisation
    def to_dict(self) -> dict:
        return dataclasses.asdict(self)

    def to_json(self, **kw) -> str:
        return json.dumps(self.to_dict(), **kw)

    @classmethod
    def from_dict(cls, data: dict) -> "SteeringConfig":
        known = {f.name for f in fields(cls)}
        unknown = set(data) - known
        if unknown:
            raise ValueError(f"unknown option(s) {sorted(unknown)} in configuration")
        return cls(**data)

    @classmethod
    def from_json(cls, text: str) -> "SteeringConfig":
        return cls.from_dict(json.loads(text))
