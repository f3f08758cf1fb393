"""Property-based tests (hypothesis): valid options build a ``SteeringConfig`` that round-trips through
JSON; invalid ones raise a ValueError naming the field, never another exception; the lab-log readers
turn any bytes or any table into a ``LabLog`` or a ValueError."""
from __future__ import annotations

import io
import math
import tempfile
import warnings
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

hypothesis = pytest.importorskip("hypothesis")
from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from vvsteer.identification.logs import CANONICAL_COLUMNS, LabLog, log_from_columns, read_log  # noqa: E402
from vvsteer.model.config import OPTIONS, SteeringConfig  # noqa: E402

SETTINGS = settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
NUMBERS = [o for o in OPTIONS.values() if o.kind == "number" and not o.steps and o.name != "dt_s"]
STEPS = [o for o in OPTIONS.values() if o.steps]
BOOLS = [o for o in OPTIONS.values() if o.kind == "bool"]
CHOICES = [o for o in OPTIONS.values() if o.kind == "choice"]


def _number(o):
    """A valid value of a numeric option (whole numbers for whole options), sometimes a numpy scalar."""
    lo = 0.0 if o.lower is None else float(o.lower)
    hi = float(o.upper if o.upper is not None else min(o.plausible or 1e6, 1e6))
    if o.whole:
        base = st.integers(int(math.ceil(lo + (1 if o.strict else 0))), int(min(hi, 10_000)))
        return st.one_of(base, base.map(np.int64))
    base = st.floats(lo, hi, exclude_min=o.strict, allow_nan=False, allow_infinity=False)
    return st.one_of(base, base.map(np.float64), base.map(lambda x: np.float32(x)).filter(
        lambda x: (float(x) > lo if o.strict else float(x) >= lo) and float(x) <= hi))


@st.composite
def valid_options(draw):
    kw = {}
    for o in draw(st.lists(st.sampled_from(NUMBERS), unique_by=lambda o: o.name, max_size=8)):
        kw[o.name] = draw(_number(o))
    for o in draw(st.lists(st.sampled_from(BOOLS), unique_by=lambda o: o.name, max_size=3)):
        kw[o.name] = draw(st.one_of(st.booleans(), st.booleans().map(np.bool_)))
    for o in draw(st.lists(st.sampled_from(CHOICES), unique_by=lambda o: o.name, max_size=5)):
        kw[o.name] = draw(st.sampled_from(o.choices))
    dt = draw(st.sampled_from([0.005, 0.01, 0.02]))
    kw["dt_s"] = dt
    # whole steps of dt_s; ΔT/2 whole steps too
    kw["delta_T_s"] = 2 * dt * draw(st.integers(1, 50))
    kw["H_duration_s"] = dt * draw(st.integers(1, 400))
    for name in ("refractory_s", "tau_s", "tau_m"):
        kw[name] = dt * draw(st.integers(0, 30))
    if kw.get("start_state") == "apex" and (kw.get("manoeuvre", "slalom") != "slalom"
                                            or kw.get("path_start", "inflection_aligned") != "inflection_aligned"):
        kw["start_state"] = "tangent"
    return kw


@SETTINGS
@given(valid_options())
def test_valid_options_build_and_round_trip(kw):
    c = SteeringConfig(**kw)
    back = SteeringConfig.from_json(c.to_json())
    assert back == c and hash(back) == hash(c)
    for name, value in kw.items():
        stored = getattr(c, name)
        assert type(stored) in (int, float, bool, str)  # numpy scalars are stored as Python values
        assert stored == value or (isinstance(value, np.floating) and stored == float(value))


def _bad_values(o):
    """Values an option must refuse."""
    common = [st.just(float("nan")), st.just(float("inf")), st.just(-float("inf")), st.text(max_size=5),
              st.lists(st.floats(0, 1), min_size=2, max_size=3), st.complex_numbers(allow_nan=False).filter(
                  lambda z: z.imag != 0), st.just(np.ones((2, 2)))]
    if o.kind == "bool":
        return st.one_of(st.integers(), st.floats(allow_nan=False), st.text(max_size=5), st.none())
    if o.kind == "choice":
        return st.one_of(st.text(max_size=8).filter(lambda s: s not in o.choices), st.integers(), st.none(),
                         st.floats(allow_nan=False))
    out = common + [st.booleans()]
    if not o.none_ok:
        out.append(st.none())
    if o.lower is not None:
        out.append(st.floats(-1e9, float(o.lower), exclude_max=not o.strict, allow_nan=False))
    if o.upper is not None:
        out.append(st.floats(float(o.upper), 1e9, exclude_min=True, allow_nan=False))
    if o.plausible is not None:
        out.append(st.floats(float(o.plausible), 1e300, exclude_min=True, allow_nan=False))
    if o.whole:
        out.append(st.floats(o.lower + 0.01, 1e4, allow_nan=False).filter(lambda x: not float(x).is_integer()))
    return st.one_of(*out)


FIELDS = [o for o in OPTIONS.values() if o.kind != "sub"]


@st.composite
def invalid_option(draw):
    o = draw(st.sampled_from(FIELDS))
    return o.name, draw(_bad_values(o))


@SETTINGS
@given(invalid_option())
def test_invalid_options_raise_value_error_naming_the_field(case):
    name, value = case
    with pytest.raises(ValueError) as err:
        SteeringConfig(**{name: value})
    assert name in str(err.value)


@SETTINGS
@given(invalid_option())
def test_invalid_options_in_from_dict_too(case):
    name, value = case
    if isinstance(value, np.ndarray):
        value = value.tolist()
    with pytest.raises(ValueError) as err:
        SteeringConfig.from_dict({name: value})
    assert name in str(err.value)


# ---------------------------------------------------------------- log readers
def _read_bytes(data: bytes, suffix: str):
    with tempfile.TemporaryDirectory() as d:
        p = Path(d) / f"log{suffix}"
        p.write_bytes(data)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            return read_log(p)


@SETTINGS
@given(st.binary(max_size=400), st.sampled_from([".csv", ".mat", ".parquet"]))
def test_random_bytes_give_a_log_or_a_value_error(data, suffix):
    try:
        out = _read_bytes(data, suffix)
    except ValueError:
        return
    assert isinstance(out, LabLog)


_CSV_CELL = st.one_of(st.floats(allow_nan=True, allow_infinity=True).map(repr), st.integers(-10**6, 10**6).map(str),
                      st.sampled_from(["", "nan", "inf", "x", "1e400", "-0", '"1,2"']))


@st.composite
def csv_text(draw):
    cols = draw(st.lists(st.sampled_from(list(CANONICAL_COLUMNS) + ["SWA_deg", "x_cm", "t_ms", "junk"]),
                         min_size=0, max_size=9, unique=True))
    rows = draw(st.lists(st.lists(_CSV_CELL, min_size=len(cols), max_size=len(cols)), max_size=12))
    return ",".join(cols) + "\n" + "\n".join(",".join(r) for r in rows)


@SETTINGS
@given(csv_text())
def test_random_csv_text_gives_a_log_or_a_value_error(text):
    try:
        out = _read_bytes(text.encode(), ".csv")
    except ValueError:
        return
    assert isinstance(out, LabLog)


@st.composite
def table(draw):
    n = draw(st.integers(0, 60))
    dt = draw(st.sampled_from([0.01, 0.02, 1.0, 10.0, -0.01]))
    cols = {"t_s": np.arange(n) * dt}
    for c in CANONICAL_COLUMNS[1:]:
        if draw(st.booleans()) or c in ("x_m", "y_m", "psi_rad", "yaw_rate_rad_s", "steering_wheel_angle_rad"):
            scale = draw(st.sampled_from([0.0, 0.01, 1.0, 100.0, 1e6]))
            cols[c] = draw(st.sampled_from(["sine", "ramp", "noise", "const"]))
            t = cols["t_s"]
            cols[c] = {"sine": np.sin(t), "ramp": t, "const": np.ones(n),
                       "noise": np.random.default_rng(n).normal(size=n)}[cols[c]] * scale
    if draw(st.booleans()) and n:
        c = draw(st.sampled_from(sorted(cols)))
        cols[c] = cols[c].copy()
        cols[c][draw(st.integers(0, n - 1))] = draw(st.sampled_from([np.nan, np.inf, 1e308]))
    return cols


@SETTINGS
@given(table(), st.one_of(st.none(), st.floats(-10, 1000)))
def test_random_tables_give_a_log_or_a_value_error(cols, rate):
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            out = log_from_columns(cols, rate_hz=rate)
    except ValueError:
        return
    assert isinstance(out, LabLog)
    buf = io.StringIO()
    pd.DataFrame(out.columns).to_csv(buf, index=False)  # a log that was accepted is a plain table of numbers
