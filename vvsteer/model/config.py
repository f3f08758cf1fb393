"""One frozen configuration object holding every option of the model (``docs/model.md``).

Every field of ``SteeringConfig`` carries its metadata in one place, an ``Option`` in the field's
``metadata``: bounds or choices, unit, whether it may vary per run, its ``vvsteer simulate`` flag, a
help text and which kernels support it. Generated from ``OPTIONS`` (name → ``Option``):

- the validation in ``SteeringConfig.__post_init__``;
- ``PER_RUN`` and ``per_run_values`` (the parameters that may differ from run to run in one batch);
- the command-line arguments (``vvsteer.cli.options``);
- the options table ``docs/options.md`` (``options_table``);
- the lock-step kernel's eligibility (``lockstep_supported``, ``lockstep_unsupported``).

Adding an option is the field with its ``opt(...)`` metadata, plus the kernel line that uses it.
Defaults follow the recommended choices of ``docs/model.md``. ``SteeringConfig`` validates on
construction, is hashable, round-trips through JSON and is stored in every result file.
"""
from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass, field, fields
from typing import Any

import numpy as np

from .cueing import CueingOptions
from .drivers import DRIVER_NAMES
from .kalman.options import KalmanOptions
from .lqg.options import LQGOptions
from .manoeuvres import MANOEUVRES
from .task import OMEGA_STAR_MODES, START_STATES

__all__ = ["DEG", "OPTIONS", "Option", "PER_RUN", "SteeringConfig", "lockstep_supported", "lockstep_unsupported",
           "opt", "options_table", "per_run_values"]

DEG = math.pi / 180.0


@dataclass(frozen=True)
class Option:
    """Metadata of one ``SteeringConfig`` field (see ``opt``).

    Attributes
    ----------
    help : str
        One-line description with the paper's symbol.
    unit : str
        SI unit of the field ("" when dimensionless).
    lower, upper : float or None
        Bounds of a numeric field; ``strict`` makes ``lower`` exclusive (``upper`` is inclusive).
    strict : bool
        The lower bound is exclusive.
    plausible : float or None
        Largest physically sensible magnitude of a field without an ``upper`` bound: larger values
        (which overflow later, e.g. α = 1e100) are refused with the range in the message.
    choices : tuple or None
        The allowed values of a string field.
    none_ok : bool
        ``None`` is allowed (a numeric field's "use the default rule").
    whole : bool
        The value must be a whole number.
    steps : bool
        The value must be a whole number of time steps ``dt_s``.
    per_run : int
        Position among the per-run parameters (1 = first; 0: not per run).
    cli : tuple of str or None
        Flags of ``vvsteer simulate``; ``()`` means the default ``--field-name``, None no flag.
    cli_unit : str
        Unit of the flag's value when it differs from the field's; the field is value·``cli_scale``.
    cli_scale : float
        Factor from the flag's unit to the field's.
    lockstep : True, tuple or callable
        Support by the lock-step kernel: True for every value, a tuple of the supported values, or a
        predicate ``f(value) -> bool``.
    lockstep_note : str
        The supported values in words, for a predicate (options table).
    section : str
        Heading of the options table.
    """

    help: str
    unit: str = ""
    lower: float | None = None
    upper: float | None = None
    strict: bool = False
    plausible: float | None = None
    choices: tuple | None = None
    none_ok: bool = False
    whole: bool = False
    steps: bool = False
    per_run: int = 0
    cli: tuple | None = ()
    cli_unit: str = ""
    cli_scale: float = 1.0
    lockstep: Any = True
    lockstep_note: str = ""
    section: str = ""
    name: str = ""
    kind: str = ""  # "number", "bool", "choice", "sub": set from the field's default

    def lockstep_supports(self, value) -> bool:
        """Whether the lock-step kernel supports ``value`` of this option."""
        if self.lockstep is True:
            return True
        if callable(self.lockstep):
            return bool(self.lockstep(value))
        return value in self.lockstep

    @property
    def flags(self) -> tuple:
        """The command-line flags (empty when the option has none)."""
        if self.cli is None:
            return ()
        return tuple(self.cli) or ("--" + self.name.lower().replace("_", "-"),)

    def bound_text(self) -> str:
        """The allowed values in words, e.g. "> 0", "in [0, 1]", "one of ('a', 'b')"."""
        if self.kind == "choice":
            return f"one of {self.choices}"
        if self.kind == "bool":
            return "True or False"
        if self.kind == "sub":
            return "options (see below)"
        if self.upper is not None:
            return f"in [{_num(self.lower)}, {_num(self.upper)}]"
        if self.lower is None:
            return "finite"
        return f"{'>' if self.strict else '>='} {_num(self.lower)}"


def opt(help: str, **kw) -> dict:
    """Field metadata ``{"option": Option(help, **kw)}`` for ``dataclasses.field(metadata=...)``."""
    return {"option": Option(help, **kw)}


def _num(x) -> str:
    return f"{x:g}" if isinstance(x, float) else str(x)


def _cueing_lockstep(cueing) -> bool:
    """Lock-step support of ``cueing``: the kernel has no vestibular filter, so no yaw washout."""
    return not CueingOptions.coerce(cueing).yaw_filter


def _kalman_lockstep(kalman) -> bool:
    """Lock-step support of ``kalman``: canal dynamics (``scc``) would filter the vestibular channel."""
    return not KalmanOptions.coerce(kalman).canal_dynamics


def _field(default, help, **kw):
    """A dataclass field with its ``Option`` (a class as ``default`` is the default factory)."""
    if isinstance(default, type):
        return field(default_factory=default, metadata=opt(help, **kw))
    return field(default=default, metadata=opt(help, **kw))


_S = "s"
_RATE = "rad/s"


@dataclass(frozen=True)
class SteeringConfig:
    """Every parameter and option of the driver–vehicle model.

    Symbols follow the paper; SI units and radians (``*_rad_s`` is rad/s). ``k_steer=None``
    means the paper's default for the driver: 10 (intermittent), 0.1 (continuous). Each field's
    bounds, unit and help are in its metadata (``OPTIONS``; table in ``docs/options.md``); the
    Parameters section below is generated from it.

    Examples
    --------
    >>> from vvsteer import SteeringConfig
    >>> cfg = SteeringConfig(driver="continuous", alpha=0.5)
    >>> cfg.alpha, cfg.k_steer_effective
    (0.5, 0.1)
    >>> cfg.replace(alpha=1.0) == SteeringConfig(driver="continuous")
    True
    >>> SteeringConfig.from_json(cfg.to_json()) == cfg, hash(cfg) == hash(cfg.replace())
    (True, True)
    >>> SteeringConfig(alpha=-1.0)
    Traceback (most recent call last):
    ...
    ValueError: alpha must be >= 0, got -1.0
    """

    # --- driver and time base -------------------------------------------------------------
    driver: str = _field("intermittent", "driver model (vvsteer.model.drivers): intermittent, continuous or lqg",
                         choices=DRIVER_NAMES, cli=("--driver", "--model"), lockstep=("intermittent", "continuous"),
                         section="driver")
    dt_s: float = _field(0.01, "time step Δt", unit=_S, lower=0.0, strict=True, plausible=1.0, section="driver")
    # --- task (paper §2.1.1, §2.1.3) ------------------------------------------------------
    manoeuvre: str = _field("slalom", "desired path (docs/motion_cueing.md)", choices=MANOEUVRES, section="task")
    speed_m_s: float = _field(70.0 / 3.6, "forward speed v", unit="m/s", lower=0.0, strict=True, plausible=200.0, section="task")
    path_amplitude_m: float = _field(3.0, "slalom amplitude A", unit="m", lower=0.0, plausible=1e3, section="task")
    cone_spacing_m: float = _field(62.5, "slalom cone spacing D (half wavelength)", unit="m", lower=0.0, plausible=1e4,
                                   strict=True, section="task")
    n_cones: int = _field(10, "number of cones (half wavelengths) of the slalom", lower=1, whole=True, plausible=1e4, section="task")
    path_start: str = _field("inflection_aligned", "slalom start: at an inflection, or after a straight lead-in",
                             choices=("inflection_aligned", "lead_in"), section="task")
    lead_in_m: float = _field(50.0, "straight lead-in before the first cone phase (path_start='lead_in')", unit="m",
                              lower=0.0, plausible=1e5, section="task")
    # (X0, Y0, ψ0): "tangent" (0, y*(0), atan y*'(0)); "straight" (0, y*(0), 0); "apex" (D/2, A, 0), the
    # slalom's first apex (the run still ends at X = n_cones·D, so it is D/2 shorter); v_y0 = r0 = δ0 = 0
    start_state: str = _field("tangent", "start (X0, Y0, ψ0): on the path along its tangent, on it heading 0, "
                                         "or at the slalom's first apex", choices=START_STATES, section="task")
    T_P_s: float = _field(1.8, "preview time T_P", unit=_S, lower=0.0, strict=True, plausible=60.0, per_run=5, section="task")
    omega_star_mode: str = _field("arc", "desired yaw rate ω̂* rule (paper §2.1.3, Eq. 1)", choices=tuple(OMEGA_STAR_MODES),
                                  section="task")
    # ψ in ω̂*: "heading", or "course" χ = ψ + atan2(v_y, v), the direction of the velocity (v_y of the
    # vehicle model also when sideslip=False, where the position still moves along ψ)
    omega_star_reference: str = _field("heading", "direction ω̂* is measured from: heading ψ or course χ",
                                       choices=("heading", "course"), section="task")
    omega_star_noise: bool = _field(False, "noise on the desired yaw rate ω̂*", section="task")
    sigma_star_rad_s: float = _field(0.5 * DEG, "noise σ* of ω̂* (used only when omega_star_noise)", unit=_RATE,
                                     lower=0.0, plausible=10.0, cli=("--sigma-star-deg-s",), cli_unit="deg/s", cli_scale=DEG,
                                     section="task")
    # --- vehicle (paper §2.2) -------------------------------------------------------------
    vehicle_model: str = _field("fitted_2state", "vehicle model", choices=("fitted_2state", "single_track"),
                                section="vehicle")
    sideslip: bool = _field(False, "position moves along the velocity (ψ + β) instead of the heading ψ",
                            section="vehicle")
    kinematics: str = _field("exact", "position kinematics; small_angle: Ẋ = v, Ẏ = vψ (+ v_y), for linear "
                                      "analysis", choices=("exact", "small_angle"), section="vehicle")
    steering_ratio: float = _field(12.0, "steering ratio i_s (single_track only)", lower=0.0, strict=True, plausible=1e3,
                                   section="vehicle")
    # --- perception (paper §2.1.4, Eqs. 2–3) ----------------------------------------------
    perception: str = _field("cue_integration", "yaw-rate perception: static cue integration (Eqs. 2–3) or a "
                                                "Kalman filter", choices=("cue_integration", "kalman"),
                             lockstep=("cue_integration",), section="perception")
    alpha: float = _field(1.0, "motion scaling α (the cueing gain)", lower=0.0, plausible=100.0, per_run=1, section="perception")
    sigma_vis_rad_s: float = _field(0.5 * DEG, "visual noise σ_vis", unit=_RATE, lower=0.0, plausible=10.0, per_run=6,
                                    cli=("--sigma-vis-deg-s",), cli_unit="deg/s", cli_scale=DEG,
                                    section="perception")
    sigma_ves_rad_s: float = _field(0.5 * DEG, "vestibular noise σ_ves", unit=_RATE, lower=0.0, plausible=10.0, per_run=7,
                                    cli=("--sigma-ves-deg-s",), cli_unit="deg/s", cli_scale=DEG,
                                    section="perception")
    W_vis: float = _field(0.5, "visual cue weight W_vis (W_ves = 1 − W_vis)", lower=0.0, upper=1.0, per_run=2,
                          cli=("--w-vis",), section="perception")
    vestibular_rescaling: bool = _field(False, "mechanism (B) input side: ω̂_ves = (αω + ν)/α", per_run=8,
                                        section="perception")
    noise_mode: str = _field("per_sample", "how σ maps to the per-sample noise (docs/model.md)",
                             choices=("per_sample", "density", "evidence_step"), section="perception")
    # --- control (paper §2.1.2–2.1.3, Eq. 1; continuous driver §2.2) ----------------------
    K_s: float = _field(2.04, "steering response gain K", unit=_S, lower=0.0, strict=True, plausible=1e3, per_run=3,
                        cli=("--K",), section="control")
    k: float = _field(300.0, "accumulator gain k (k_ψ under k_acts_on='yaw_rate_error')", lower=0.0, strict=True,
                      plausible=1e7,
                      per_run=4, cli=("--k",), section="control")
    delta_T_s: float = _field(0.4, "motor primitive duration ΔT", unit=_S, lower=0.0, strict=True, plausible=60.0, steps=True,
                              section="control")
    threshold: float = _field(1.0, "accumulator threshold", lower=0.0, strict=True, plausible=1e7, section="control")
    k_acts_on: str = _field("delta_error", "what the accumulator gain multiplies",
                            choices=("delta_error", "yaw_rate_error"), section="control")
    H_scaling: str = _field("normalised", "prediction primitive H; scaled_K_Gss_persist: H(t > T_H) = 1 − K·G_ss",
                            choices=("normalised", "scaled_K_Gss", "scaled_K_Gss_persist"), section="control")
    H_duration_s: float = _field(2.0, "duration T_H of the prediction primitive H", unit=_S, lower=0.0, strict=True,
                                 plausible=600.0,
                                 steps=True, section="control")
    sigma_m: float = _field(0.1, "signal-dependent motor noise σ_m", lower=0.0, plausible=100.0, section="control")
    sigma_n: float = _field(0.0, "accumulator noise σ_n (Wiener increment σ_n √Δt)", lower=0.0, plausible=1e7, section="control")
    leak: float = _field(0.0, "accumulator leak λ", unit="1/s", lower=0.0, plausible=1e4, section="control")
    gating: float = _field(0.0, "accumulator gating ε₀", lower=0.0, plausible=1e7, section="control")
    refractory_s: float = _field(0.0, "refractory period Δ_min between adjustments", unit=_S, lower=0.0, plausible=60.0, steps=True,
                                 section="control")
    tau_s: float = _field(0.0, "sensory delay", unit=_S, lower=0.0, plausible=60.0, steps=True, section="control")
    tau_m: float = _field(0.0, "motor delay", unit=_S, lower=0.0, plausible=60.0, steps=True, section="control")
    # --- costs (paper Eqs. 5–6) -----------------------------------------------------------
    k_path: float = _field(1.0, "path cost weight k_path", lower=0.0, plausible=1e12, section="costs")
    k_steer: float | None = _field(None, "steering cost weight k_steer (None: 10 intermittent, 0.1 continuous)",
                                   lower=0.0, plausible=1e12, none_ok=True, section="costs")
    steer_cost_amplitude: str = _field("executed", "steering cost of the executed or the planned adjustments",
                                       choices=("executed", "planned"), section="costs")
    steer_cost_units: str = _field("rad", "angle unit of the steering cost", choices=("rad", "deg"),
                                   section="costs")
    steer_cost_cont_sum: str = _field("samples", "continuous driver's steering cost: sum over samples or time "
                                                 "average", choices=("samples", "time_average"), section="costs")
    max_lateral_error_m: float = _field(10.0, "divergence bound on |y − y*|", unit="m", lower=0.0, strict=True,
                                        plausible=1e4,
                                        section="costs")
    # --- adaptation protocol (paper §2.1.5, §2.2) -----------------------------------------
    reliability_inputs: str = _field("perceived", "Eq. 4 reliabilities from the perceived cues or the literal "
                                                  "formula", choices=("perceived", "literal"), section="adaptation")
    reweight_during_report: bool = _field(True, "mechanism (A) goes on reweighting during the reported runs",
                                          section="adaptation")
    n_convergence_runs: int = _field(2, "runs before the reported ones in mechanisms (A), (B), (E)", lower=0,
                                     whole=True, plausible=1e4, section="adaptation")
    mechanism_labels: str = _field("corrected", "labels of the mechanisms", choices=("corrected", "literal"),
                                   section="adaptation")
    B_alpha0: str = _field("vis_only", "mechanism (B) at α = 0: vision only, or skip",
                           choices=("vis_only", "skip"), section="adaptation")
    K_continuous: str = _field("reoptimise", "continuous driver's K: re-optimised or the intermittent 2.04",
                               choices=("reoptimise", "reuse_2.04"), section="adaptation")
    E_search: str = _field("nested", "mechanism (E) search order", choices=("nested", "sequential"),
                           section="adaptation")
    # --- extensions ------------------------------------------------------------------------
    kalman: KalmanOptions = _field(KalmanOptions, "options of the Kalman perception strategy (KalmanOptions)",
                                   cli=None, lockstep=_kalman_lockstep, lockstep_note="no canal dynamics (`scc` off)",
                                   section="extensions")
    cueing: CueingOptions = _field(CueingOptions, "options of the motion-cueing block (CueingOptions)",
                                   cli=None, lockstep=_cueing_lockstep,
                                   lockstep_note="no yaw washout (`kind` 'scaling' or `washout_break_hz` 0)",
                                   section="extensions")
    lqg: LQGOptions = _field(LQGOptions, "options of the LQG driver (LQGOptions; driver='lqg')", cli=None,
                             section="extensions")

    def __post_init__(self):
        for name in ("kalman", "cueing", "lqg"):  # typed, frozen sub-options (dicts of old files accepted)
            cls = {"kalman": KalmanOptions, "cueing": CueingOptions, "lqg": LQGOptions}[name]
            object.__setattr__(self, name, cls.coerce(getattr(self, name)))
        for o in OPTIONS.values():
            value = getattr(self, o.name)
            checked = _check_value(o, value)
            if checked is not value:  # numpy scalars and 0-d arrays stored as Python numbers, bools, strings
                object.__setattr__(self, o.name, checked)
        for o in OPTIONS.values():
            if o.steps:
                steps = getattr(self, o.name) / self.dt_s
                if abs(steps - round(steps)) > 1e-6:
                    raise ValueError(
                        f"dt_s={self.dt_s} must divide {o.name}={getattr(self, o.name)} into a whole "
                        f"number of steps (got {steps:.4f})")
        if round(self.delta_T_s / self.dt_s) % 2:
            raise ValueError(f"dt_s={self.dt_s} must divide delta_T_s/2={self.delta_T_s / 2} "
                             "(the continuous driver's delay) into whole steps")
        if self.start_state == "apex" and (self.manoeuvre != "slalom" or self.path_start != "inflection_aligned"):
            raise ValueError(f"start_state='apex' (the first apex of the slalom) needs manoeuvre='slalom' and "
                             f"path_start='inflection_aligned', got manoeuvre={self.manoeuvre!r}, "
                             f"path_start={self.path_start!r}")
        self.kalman.check_steps(self.dt_s)

    # ------------------------------------------------------------------ derived quantities
    @property
    def W_ves(self) -> float:
        """Vestibular cue weight W_ves = 1 − W_vis (Eq. 2)."""
        return 1.0 - self.W_vis

    @property
    def k_steer_effective(self) -> float:
        """k_steer, or the paper's default for the driver: 10 (intermittent), 0.1 (continuous)."""
        if self.k_steer is not None:
            return float(self.k_steer)
        return 10.0 if self.driver == "intermittent" else 0.1

    @property
    def n_delay_steps(self) -> int:
        """Continuous-driver delay ΔT/2 in steps."""
        return int(round(self.delta_T_s / 2 / self.dt_s))

    @property
    def track_length_m(self) -> float:
        """Slalom length n_cones·D (m)."""
        return self.n_cones * self.cone_spacing_m

    def replace(self, **changes) -> "SteeringConfig":
        """A copy with some fields changed (validated).

        Parameters
        ----------
        **changes
            Field values; ``kalman``/``cueing`` may be dicts or options objects.

        Returns
        -------
        SteeringConfig
        """
        unknown = set(changes) - {f.name for f in fields(self)}
        if unknown:
            raise ValueError(f"unknown option(s) {sorted(unknown)}; see SteeringConfig fields")
        return dataclasses.replace(self, **changes)

    # ------------------------------------------------------------------ serialisation
    def to_dict(self) -> dict:
        """The fields as a JSON-ready dict (``kalman``/``cueing``: the options as given)."""
        out = {}
        for f in fields(self):
            v = getattr(self, f.name)
            if f.name == "lqg" and v == LQGOptions():
                continue  # at its defaults: left out, so result files of the other drivers stay as they were
            out[f.name] = v.to_dict() if f.name in ("kalman", "cueing", "lqg") else v
        return out

    def to_json(self, **kw) -> str:
        """``to_dict`` as JSON text (``kw`` passed to ``json.dumps``)."""
        return json.dumps(self.to_dict(), **kw)

    @classmethod
    def from_dict(cls, data: dict) -> "SteeringConfig":
        """A config from ``to_dict`` output (unknown fields are a ValueError)."""
        known = {f.name for f in fields(cls)}
        unknown = set(data) - known
        if unknown:
            raise ValueError(f"unknown option(s) {sorted(unknown)} in configuration")
        return cls(**data)

    @classmethod
    def from_json(cls, text: str) -> "SteeringConfig":
        """A config from ``to_json`` text."""
        return cls.from_dict(json.loads(text))


def _build_options() -> dict:
    out = {}
    for f in fields(SteeringConfig):
        o = f.metadata["option"]
        default = f.default_factory() if f.default is dataclasses.MISSING else f.default
        if isinstance(default, (KalmanOptions, CueingOptions, LQGOptions)):
            kind = "sub"
        elif isinstance(default, bool):
            kind = "bool"
        elif o.choices is not None:
            kind = "choice"
        else:
            kind = "number"
        out[f.name] = dataclasses.replace(o, name=f.name, kind=kind)
    return out


#: Metadata of every ``SteeringConfig`` field, in field order.
OPTIONS: dict[str, Option] = _build_options()
#: Parameters that may vary from run to run within one batch (``simulate(**per_run)``).
PER_RUN: tuple = tuple(sorted((o.name for o in OPTIONS.values() if o.per_run), key=lambda n: OPTIONS[n].per_run))


def _scalar(o: Option, value):
    """``value`` without numpy wrapping: a 0-d array's item, a numpy scalar as the Python one.

    ValueError naming the field for an array or sequence of another shape (its shape given).
    """
    if isinstance(value, np.ndarray):
        if value.ndim:
            raise ValueError(f"{o.name} has shape {value.shape}; expected a scalar")
        value = value[()]
    elif isinstance(value, (list, tuple)) and o.kind != "sub":
        raise ValueError(f"{o.name} has shape {np.shape(value)}; expected a scalar")
    if isinstance(value, np.bool_):
        return bool(value)
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, np.floating):
        return float(value)
    if isinstance(value, np.str_):
        return str(value)
    return value


def _check_value(o: Option, value):
    """``value`` checked against the option (ValueError naming the field, what was expected and what
    was given); numpy scalars and 0-d arrays come back as the Python number, bool or string."""
    if o.kind == "sub":
        return value
    value = _scalar(o, value)
    if o.kind == "choice":
        if not isinstance(value, str) or value not in o.choices:
            raise ValueError(f"{o.name}={value!r} is not a known option; expected one of {o.choices}")
    elif o.kind == "bool":
        if not isinstance(value, bool):
            raise ValueError(f"{o.name} must be True or False, got {value!r} ({_kind_of(value)})")
    elif value is None and o.none_ok:
        pass
    else:
        _check_number(o, value)
    return value


def _kind_of(value) -> str:
    return type(value).__name__


def _check_number(o: Option, value) -> None:
    """ValueError naming the field unless ``value`` is a finite real number within the option's bounds."""
    if isinstance(value, bool):
        raise ValueError(f"{o.name} must be a number, not a bool ({value!r})")
    if isinstance(value, complex):
        raise ValueError(f"{o.name} must be a real number, got complex {value!r}")
    if not isinstance(value, (int, float)):
        raise ValueError(f"{o.name} must be a number, got {value!r} ({_kind_of(value)})")
    if not math.isfinite(value):
        raise ValueError(f"{o.name} must be finite, got {value!r}")
    bad_low = o.lower is not None and ((o.strict and value <= o.lower) or (not o.strict and value < o.lower))
    if bad_low or (o.upper is not None and value > o.upper):
        raise ValueError(f"{o.name} must be {o.bound_text()}, got {value!r}")
    if o.plausible is not None and abs(value) > o.plausible:
        raise ValueError(f"{o.name}={value!r} is implausibly large; expected {o.bound_text()} and at most "
                         f"{_num(o.plausible)}{' ' + o.unit if o.unit else ''}")
    if o.whole and not float(value).is_integer():
        raise ValueError(f"{o.name} must be a whole number, got {value!r}")


def _per_run_array(o: Option, value, n_runs: int) -> np.ndarray:
    """One per-run parameter as an array (n_runs,): a scalar or a length-1 array broadcast, else n_runs values.

    ValueError naming the parameter for another shape (given as a shape), complex, bool (for a number),
    text or other non-numeric values.
    """
    try:
        raw = np.asarray(value)
    except (TypeError, ValueError):  # ragged sequences
        raise ValueError(f"{o.name} must be a scalar or an array of shape (n_runs,)=({n_runs},), "
                         f"got {_kind_of(value)}") from None
    kind = raw.dtype.kind
    if o.kind == "bool":
        if kind != "b":
            raise ValueError(f"{o.name} must be True or False per run, got {raw.dtype} values")
    elif kind == "c":
        raise ValueError(f"{o.name} must be real, got complex values")
    elif kind == "b":
        raise ValueError(f"{o.name} must be numbers, not booleans")
    elif kind not in "iuf":
        raise ValueError(f"{o.name} must be numbers, got {raw.dtype} values")
    if raw.ndim == 0 or raw.shape == (1,):
        return np.broadcast_to(raw.reshape(()).astype(bool if o.kind == "bool" else float), (n_runs,))
    if raw.shape != (n_runs,):
        raise ValueError(f"{o.name} has shape {raw.shape}; expected a scalar, shape (1,) or (n_runs,)=({n_runs},)")
    return raw


def per_run_values(config: SteeringConfig, n_runs: int, overrides: dict) -> dict:
    """The per-run parameters of a batch, each an array of length ``n_runs``.

    Parameters
    ----------
    config : SteeringConfig
        Gives the value of every parameter not in ``overrides``.
    n_runs : int
        Runs in the batch.
    overrides : dict
        Any of ``PER_RUN`` as a scalar, a length-1 array (both broadcast) or an array of length ``n_runs``.

    Returns
    -------
    dict
        ``{name: array (n_runs,)}`` for every name of ``PER_RUN``, in that order (float arrays, bool for
        ``vestibular_rescaling``); checked against the options' bounds (ValueError naming the run).
    """
    unknown = set(overrides) - set(PER_RUN)
    if unknown:
        raise ValueError(f"unknown per-run parameter(s) {sorted(unknown)}; per-run parameters are {PER_RUN}")
    values = {}
    for name in PER_RUN:
        o = OPTIONS[name]
        if name not in overrides:  # the config's own value, checked when the config was built
            values[name] = np.full(n_runs, getattr(config, name), bool if o.kind == "bool" else float)
            continue
        arr = _per_run_array(o, overrides[name], n_runs)
        if o.kind != "bool":
            arr = arr.astype(float)
            if not np.all(np.isfinite(arr)):
                i = int(np.flatnonzero(~np.isfinite(arr))[0])
                raise ValueError(f"{name} must be finite; run {i} has {arr[i]!r}")
            bad = np.zeros(n_runs, bool)
            if o.lower is not None:
                bad |= arr <= o.lower if o.strict else arr < o.lower
            if o.upper is not None:
                bad |= arr > o.upper
            if np.any(bad):
                i = int(np.flatnonzero(bad)[0])
                raise ValueError(f"{name} must be {o.bound_text()}; run {i} has {arr[i]!r}")
            if o.plausible is not None and np.any(np.abs(arr) > o.plausible):
                i = int(np.flatnonzero(np.abs(arr) > o.plausible)[0])
                raise ValueError(f"{name} is implausibly large in run {i} ({float(arr[i])!r}); expected at most "
                                 f"{_num(o.plausible)}{' ' + o.unit if o.unit else ''}")
        values[name] = arr
    return values


def lockstep_unsupported(config: SteeringConfig) -> list:
    """The options of ``config`` the lock-step kernel does not support.

    Parameters
    ----------
    config : SteeringConfig

    Returns
    -------
    list of str
        ``"name=value"`` of each such option (empty: the lock-step kernel may run the config).
    """
    out = []
    for o in OPTIONS.values():
        value = getattr(config, o.name)
        if not o.lockstep_supports(value):
            out.append(f"{o.name}={value.to_dict() if o.kind == 'sub' else value!r}")
    return out


def lockstep_supported(config: SteeringConfig) -> bool:
    """Whether the lock-step kernel supports every option of ``config`` (``lockstep_unsupported`` is empty)."""
    return not lockstep_unsupported(config)


def options_table() -> str:
    """The options table of ``docs/options.md`` (Markdown), generated from ``OPTIONS``.

    Returns
    -------
    str
        One table per section: option, default, allowed values, unit, per run, flag, lock-step, help;
        then the keys of ``KalmanOptions`` and ``CueingOptions``.
    """
    defaults = SteeringConfig()
    lines = ["# Options", "",
             "Generated by `vvsteer.model.config.options_table()` from the metadata of the `SteeringConfig`",
             "fields; do not edit by hand (`tests/test_options_doc.py` checks it). Units are SI with angles in",
             "radians; a flag's own unit is given with it. *Per run*: may differ from run to run in one",
             "batch (`simulate(config, n, alpha=[...])`). *Lock-step*: values the lock-step kernel supports",
             "(others run in the scalar kernel, with the same numbers).", ""]
    section = None
    for o in OPTIONS.values():
        if o.section != section:
            section = o.section
            lines += [f"## {section}", "",
                      "| option | default | allowed | unit | per run | flag | lock-step | description |",
                      "|---|---|---|---|---|---|---|---|"]
        default = getattr(defaults, o.name)
        shown = "(none set)" if o.kind == "sub" else _cell(default)
        flags = ", ".join(f"`{f}`" + (f" ({o.cli_unit})" if o.cli_unit else "") for f in o.flags)
        if o.kind == "bool" and o.flags:
            flags += ", " + ", ".join(f"`--no-{f[2:]}`" for f in o.flags)
        if o.lockstep is True:
            ls = "all"
        elif callable(o.lockstep):
            ls = o.lockstep_note
        else:
            ls = ", ".join(f"`{v}`" for v in o.lockstep)
        allowed = ", ".join(f"`{c}`" for c in o.choices) if o.kind == "choice" else o.bound_text()
        if o.whole:
            allowed += ", whole"
        if o.steps:
            allowed += ", whole steps of dt_s"
        if o.none_ok:
            allowed += ", or None"
        if o.plausible is not None:
            allowed += f", at most {_num(o.plausible)} (plausible)"
        lines.append(f"| `{o.name}` | {shown} | {allowed} | {o.unit} | {'yes' if o.per_run else ''} | {flags} | "
                     f"{ls} | {o.help} |")
    for title, cls in (("kalman: KalmanOptions", KalmanOptions), ("cueing: CueingOptions", CueingOptions)):
        lines += ["", f"## {title}", "", "| key | default | description |", "|---|---|---|"]
        for key, default, text in cls.describe():
            lines.append(f"| `{key}` | {_cell(default)} | {text} |")
    return "\n".join(_blank_before_headings(lines)) + "\n"


def _blank_before_headings(lines: list) -> list:
    out = []
    for line in lines:
        if line.startswith("## ") and out and out[-1] != "":
            out.append("")
        out.append(line)
    return out


def _cell(value) -> str:
    if isinstance(value, float):
        return f"`{value:.6g}`"
    return f"`{value!r}`"


def _parameters_doc(indent: str = "    ") -> str:
    """The numpydoc Parameters section of ``SteeringConfig``: name, type, default, unit, help and allowed values."""
    defaults = SteeringConfig()
    types = {f.name: str(f.type).replace(" | ", " or ") for f in fields(SteeringConfig)}
    lines = ["Parameters", "----------"]
    for o in OPTIONS.values():
        value = getattr(defaults, o.name)
        default = "its defaults" if o.kind == "sub" else repr(float(f"{value:.6g}") if isinstance(value, float)
                                                             else value)
        unit = f" [{o.unit}]" if o.unit else ""
        allowed = (f"a {types[o.name]} or a dict of its options (docs/options.md)" if o.kind == "sub" else
                   o.bound_text() + (", whole" if o.whole else "") + (", whole steps of dt_s" if o.steps else "")
                   + (", or None" if o.none_ok else ""))
        lines += [f"{o.name} : {types[o.name]}, default {default}",
                  f"    {o.help[0].upper()}{o.help[1:]}{unit}. Allowed: {allowed}." + (" Per run." if o.per_run else "")]
    return "\n".join(indent + line for line in lines)


if SteeringConfig.__doc__:  # the Parameters section comes from OPTIONS (absent under python -OO)
    _head, _examples, _tail = SteeringConfig.__doc__.partition("\n    Examples\n")
    SteeringConfig.__doc__ = f"{_head.rstrip()}\n\n{_parameters_doc()}\n{_examples}{_tail}"
    del _head, _examples, _tail
