"""The public API: top-level imports, ``__all__`` of the public modules, numpydoc docstrings of the entry points.

Which modules are public: every module under ``vvsteer`` whose dotted name has no component starting with
``_`` (``vvsteer.model.engine._x`` and ``__main__`` are private), except the command modules of the command
line, ``vvsteer.cli.<command>`` (their public surface is ``vvsteer <command> --help``); the package
``vvsteer.cli`` itself (``main``, ``load_config``) is public. ``PUBLIC_MODULES`` lists the public modules whose
``__all__`` is checked; it grows as modules gain ``__all__`` until it equals ``discover_public_modules()``.

``ENTRY_POINTS`` are the documented entry points: each needs a numpydoc docstring with a Parameters section
naming exactly the parameters of its signature, in order (``*args``/``**kwargs`` documented as ``*args``/
``**kwargs``; ``self`` not documented), a Returns (or Yields) section unless it is a class or annotated
``-> None``, and, for the first ``N_EXAMPLES`` entries, an Examples section. Entries in ``PENDING`` are skipped
("docstring pending"); every other entry must pass.
"""
from __future__ import annotations

import importlib
import inspect
import os
import pkgutil
import subprocess
import sys
import warnings
from pathlib import Path

import pytest
from numpydoc.docscrape import NumpyDocString

import vvsteer

REPO = Path(__file__).resolve().parents[1]

TOP_LEVEL = ("SteeringConfig", "simulate", "run_mechanism", "reproduce", "fit")

#: Public modules whose ``__all__`` is checked (extend as modules gain ``__all__``).
PUBLIC_MODULES = [
    "vvsteer",
    "vvsteer.io",
    "vvsteer.identification",
    "vvsteer.identification.continuous",
    "vvsteer.identification.intermittent",
    "vvsteer.identification.logs",
    "vvsteer.identification.metrics",
    "vvsteer.identification.onsets",
    "vvsteer.identification.real_data",
    "vvsteer.model",
    "vvsteer.ocp",
    "vvsteer.ocp.mechanisms",
    "vvsteer.ocp.optimal_steering",
    "vvsteer.ocp.optimise",
    "vvsteer.ocp.study",
    "vvsteer.ocp.surrogate",
]

#: The entry points whose docstrings are checked; the first N_EXAMPLES also need an Examples section.
ENTRY_POINTS = [
    "vvsteer.model.simulate",
    "vvsteer.model.SteeringConfig",
    "vvsteer.model.adaptation.run_mechanism",
    "vvsteer.comparisons.reproduce.reproduce",
    "vvsteer.identification.fit",
    "vvsteer.identification.logs.read_log",
    "vvsteer.identification.metrics.reversal_rate",
    "vvsteer.ocp.optimise.optimise_continuous",
    "vvsteer.ocp.mechanisms.optimise_mechanism",
    "vvsteer.ocp.optimal_steering.optimal_steering",
    # ---- Parameters and Returns only
    "vvsteer.model.prepare",
    "vvsteer.model.run_prepared",
    "vvsteer.model.run_seeds",
    "vvsteer.model.per_run_values",
    "vvsteer.model.sweep.grid_sweep",
    "vvsteer.model.linear.loop_margins",
    "vvsteer.comparisons.frequency.frequency_study",
    "vvsteer.comparisons.kalman_vs_cue.run_study",
    "vvsteer.comparisons.motion_cueing.run_study",
    "vvsteer.identification.continuous.fit_continuous",
    "vvsteer.identification.intermittent.fit_intermittent",
    "vvsteer.identification.intermittent.decompose_adjustments",
    "vvsteer.identification.logs.write_log",
    "vvsteer.identification.metrics.high_frequency_fraction",
    "vvsteer.identification.onsets.fit_wald",
    "vvsteer.identification.onsets.fit_accumulator",
    "vvsteer.ocp.optimise.grid_search",
    "vvsteer.ocp.surrogate.surrogate_optimise",
    "vvsteer.ocp.expected_cost.evaluate_expected_cost",
    "vvsteer.ocp.study.run_study",
    "vvsteer.io.atomic_write_json",
    "vvsteer.io.save_simulation",
]
N_EXAMPLES = 10

#: Entry points in modules whose docstrings are still being rewritten (skipped; to be emptied).
PENDING = {
    "vvsteer.model.simulate",                             # Examples
    "vvsteer.model.SteeringConfig",                       # Parameters (the fields), Examples
    "vvsteer.model.adaptation.run_mechanism",
    "vvsteer.comparisons.reproduce.reproduce",            # Examples
    "vvsteer.model.run_prepared",
    "vvsteer.model.run_seeds",
    "vvsteer.model.sweep.grid_sweep",
    "vvsteer.model.linear.loop_margins",
    "vvsteer.comparisons.frequency.frequency_study",
    "vvsteer.comparisons.kalman_vs_cue.run_study",
    "vvsteer.ocp.expected_cost.evaluate_expected_cost",
}


def discover_public_modules() -> list[str]:
    """Every public module under vvsteer, by the rule of the module docstring."""
    names = ["vvsteer"]
    for info in pkgutil.walk_packages(vvsteer.__path__, "vvsteer."):
        parts = info.name.split(".")
        if any(p.startswith("_") for p in parts):
            continue
        if parts[:2] == ["vvsteer", "cli"] and len(parts) > 2:
            continue
        names.append(info.name)
    return sorted(names)


def resolve(dotted: str):
    """The object a dotted name refers to: the longest importable module prefix, then attributes."""
    parts = dotted.split(".")
    for i in range(len(parts), 0, -1):
        try:
            obj = importlib.import_module(".".join(parts[:i]))
        except ModuleNotFoundError:
            continue
        for attr in parts[i:]:
            obj = getattr(obj, attr)
        return obj
    raise ImportError(dotted)


# ------------------------------------------------------------------------------------------------ (a)

def test_top_level_imports():
    from vvsteer import SteeringConfig, fit, reproduce, run_mechanism, simulate  # noqa: F401

    from vvsteer.comparisons.reproduce import reproduce as reproduce_src
    from vvsteer.identification import fit as fit_src
    from vvsteer.model import SteeringConfig as config_src
    from vvsteer.model import simulate as simulate_src
    from vvsteer.model.adaptation import run_mechanism as mechanism_src

    assert SteeringConfig is config_src and simulate is simulate_src and run_mechanism is mechanism_src
    assert reproduce is reproduce_src and fit is fit_src
    assert set(TOP_LEVEL) == set(vvsteer.__all__)
    assert set(TOP_LEVEL) <= set(dir(vvsteer))
    assert isinstance(vvsteer.__version__, str) and vvsteer.__version__
    with pytest.raises(AttributeError):
        vvsteer.no_such_name  # noqa: B018


def test_import_vvsteer_is_light():
    code = ("import sys, vvsteer; heavy = [m for m in ('vvsteer.model', 'numba', 'casadi', 'matplotlib', 'scipy') "
            "if m in sys.modules]; print(','.join(heavy))")
    env = dict(os.environ, PYTHONPATH=str(REPO) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, check=True)
    assert out.stdout.strip() == "", f"import vvsteer loaded {out.stdout.strip()}"


def test_fit_dispatches_to_the_model_fitters(tmp_path):
    from vvsteer import SteeringConfig, fit, simulate
    from vvsteer.identification.continuous import fit_continuous
    from vvsteer.identification.logs import read_log
    from vvsteer.io import TIMESERIES_COLUMNS, atomic_write_csv

    cfg = SteeringConfig(driver="continuous", alpha=0.6, n_cones=4)
    ts = simulate(cfg, n_runs=1, seed=3, record=True).timeseries[0]
    path = atomic_write_csv(tmp_path / "log.csv", {c: ts[c] for c in TIMESERIES_COLUMNS})
    res = fit(path, config=cfg)  # a path, the continuous model and its default free parameters
    ref = fit_continuous(read_log(path), ("K", "T_P", "c"), config=cfg)
    assert res.model == "continuous" and res.free == ("K", "T_P", "c")
    assert res.values == ref.values
    res = fit(read_log(path), "continuous", "K", config=SteeringConfig(alpha=0.6, n_cones=4))
    assert res.free == ("K",) and res.config["driver"] == "continuous"
    with pytest.raises(ValueError, match="model="):
        fit(path, model="lqg")


# ------------------------------------------------------------------------------------------------ (b)

def test_public_modules_are_public_and_exist():
    found = set(discover_public_modules())
    assert sorted(set(PUBLIC_MODULES) - found) == []
    assert len(set(PUBLIC_MODULES)) == len(PUBLIC_MODULES)


@pytest.mark.parametrize("name", PUBLIC_MODULES)
def test_module_all(name):
    module = importlib.import_module(name)
    assert hasattr(module, "__all__"), f"{name} has no __all__"
    names = list(module.__all__)
    assert all(isinstance(n, str) for n in names)
    assert len(set(names)) == len(names), f"{name}.__all__ repeats a name"
    missing = [n for n in names if not hasattr(module, n)]
    assert missing == [], f"{name}.__all__ names {missing}, which do not exist"


# ------------------------------------------------------------------------------------------------ (c)

def _documented_names(doc: NumpyDocString, section: str) -> list[str]:
    names = []
    for p in doc[section]:
        names += [n.strip() for n in p.name.split(",") if n.strip()]
    return names


def _signature_names(obj) -> list[str]:
    sig = inspect.signature(obj)
    out = []
    for p in sig.parameters.values():
        if p.name in ("self", "cls"):
            continue
        if p.kind is p.VAR_POSITIONAL:
            out.append("*" + p.name)
        elif p.kind is p.VAR_KEYWORD:
            out.append("**" + p.name)
        else:
            out.append(p.name)
    return out


def docstring_problems(obj, examples: bool) -> list[str]:
    """What the docstring of ``obj`` lacks (empty when it passes)."""
    text = inspect.getdoc(obj)
    if not text:
        return ["no docstring"]
    with warnings.catch_warnings():  # numpydoc warns about unknown sections; the checks below report what matters
        warnings.simplefilter("ignore")
        doc = NumpyDocString(text)
    problems = []
    if not doc["Summary"]:
        problems.append("no summary line")
    documented = _documented_names(doc, "Parameters") + _documented_names(doc, "Other Parameters")
    expected = _signature_names(obj)
    if expected and not doc["Parameters"]:
        problems.append("no Parameters section")
    elif documented != expected:
        problems.append(f"Parameters {documented} != signature {expected}")
    if not inspect.isclass(obj):
        ret = inspect.signature(obj).return_annotation
        if ret not in (None, "None") and not (doc["Returns"] or doc["Yields"]):
            problems.append("no Returns section")
    if examples and not doc["Examples"]:
        problems.append("no Examples section")
    return problems


@pytest.mark.parametrize("index", range(len(ENTRY_POINTS)), ids=ENTRY_POINTS)
def test_entry_point_docstring(index):
    name = ENTRY_POINTS[index]
    if name in PENDING:
        pytest.skip("docstring pending")
    obj = resolve(name)
    problems = docstring_problems(obj, examples=index < N_EXAMPLES)
    assert problems == [], f"{name}: {'; '.join(problems)}"


def test_entry_point_lists():
    assert len(set(ENTRY_POINTS)) == len(ENTRY_POINTS)
    assert set(PENDING) <= set(ENTRY_POINTS)


def test_docstring_check_can_fail():
    def undocumented(a, b=1, *rest, **options):
        """Only a summary."""
        return a

    def documented(a, b=1, *rest, **options):
        """Summary.

        Parameters
        ----------
        a, b : int
            Numbers.
        *rest
            More.
        **options
            Options.

        Returns
        -------
        int
            ``a``.

        Examples
        --------
        >>> documented(1)
        1
        """
        return a

    def wrong_order(a, b):
        """Summary.

        Parameters
        ----------
        b : int
        a : int

        Returns
        -------
        int
        """
        return a

    assert docstring_problems(documented, examples=True) == []
    assert set(docstring_problems(undocumented, examples=True)) == {
        "no Parameters section", "no Returns section", "no Examples section"}
    assert docstring_problems(wrong_order, examples=False) == ["Parameters ['b', 'a'] != signature ['a', 'b']"]
