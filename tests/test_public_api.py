"""The public API: top-level imports, ``__all__`` of the public modules, numpydoc docstrings of the entry points.

Which modules are public: every module under ``vvsteer`` whose dotted name has no component starting with
``_`` (``vvsteer.model.engine._x`` and ``__main__`` are private), except the command modules of the command
line, ``vvsteer.cli.<command>`` for each name in ``vvsteer.cli.COMMANDS`` (their public surface is
``vvsteer <command> --help``); the package ``vvsteer.cli`` itself (``main``, ``load_config``) and its helper
modules (``vvsteer.cli.options``) are public. ``PUBLIC_MODULES`` is that discovery; every public module needs
an ``__all__`` whose names exist, and ``docs/api/`` documents every one of them.

``ENTRY_POINTS`` are the documented entry points: each needs a numpydoc docstring with a Parameters section
naming exactly the parameters of its signature, in order (``*args``/``**kwargs`` documented as ``*args``/
``**kwargs``; ``self`` not documented), a Returns (or Yields) section unless it is a class or annotated
``-> None``, and, for the first ``N_EXAMPLES`` entries, an Examples section. The Examples of every entry point
run as doctests (lines marked ``# doctest: +SKIP`` need files or minutes and are not run). Entries in
``PENDING`` would be skipped ("docstring pending"); it is empty and stays so.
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

#: Entry points whose docstrings are still being written (skipped); empty: every entry point is checked.
PENDING: set = set()


def discover_public_modules() -> list[str]:
    """Every public module under vvsteer, by the rule of the module docstring."""
    from vvsteer.cli import COMMANDS

    commands = {f"vvsteer.cli.{name}" for name in COMMANDS}
    names = ["vvsteer"]
    for info in pkgutil.walk_packages(vvsteer.__path__, "vvsteer."):
        parts = info.name.split(".")
        if any(p.startswith("_") for p in parts) or info.name in commands:
            continue
        names.append(info.name)
    return sorted(names)


#: Every public module (each needs an ``__all__`` and a page in ``docs/api/``).
PUBLIC_MODULES = discover_public_modules()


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

def test_public_module_discovery():
    found = set(PUBLIC_MODULES)
    assert {"vvsteer", "vvsteer.model", "vvsteer.model.engine", "vvsteer.cli", "vvsteer.cli.options",
            "vvsteer.comparisons.reproduce", "vvsteer.identification", "vvsteer.ocp", "vvsteer.io"} <= found
    assert not {"vvsteer.cli.simulate", "vvsteer.cli.__main__"} & found  # a command module; a private one
    assert not [m for m in found if any(p.startswith("_") for p in m.split("."))]
    assert len(found) == len(PUBLIC_MODULES)


def documented_modules() -> set[str]:
    """The modules the API reference (``docs/api/*.rst``) documents with ``automodule``."""
    import re

    pattern = re.compile(r"^\.\. automodule:: *(\S+)", re.M)
    return {m for page in (REPO / "docs" / "api").glob("*.rst") for m in pattern.findall(page.read_text())}


def test_api_reference_covers_every_public_module():
    documented = documented_modules()
    regenerate = "; run python docs/api/generate.py"
    assert sorted(set(PUBLIC_MODULES) - documented) == [], "public modules without a docs/api/ page" + regenerate
    assert sorted(documented - set(PUBLIC_MODULES)) == [], "docs/api/ documents modules that are not public" + regenerate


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
    assert not PENDING, f"docstrings pending: {sorted(PENDING)}"


def example_problems(obj, name: str, globs: dict | None = None) -> list[str]:
    """Failures of the docstring's ``>>>`` Examples of ``obj`` run as a doctest (empty when they pass).

    The Examples start from empty globals (``globs`` aside): they import what they use, as a reader would.
    """
    import doctest
    import io

    text = inspect.getdoc(obj) or ""
    test = doctest.DocTestParser().get_doctest(text, {"__name__": "__doctest__", **(globs or {})}, name, None, 0)
    out = io.StringIO()
    runner = doctest.DocTestRunner(optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE, verbose=False)
    runner.run(test, out=out.write)
    return [out.getvalue()] if runner.failures else []


@pytest.mark.parametrize("index", range(len(ENTRY_POINTS)), ids=ENTRY_POINTS)
def test_entry_point_examples_run(index):
    name = ENTRY_POINTS[index]
    problems = example_problems(resolve(name), name)
    assert problems == [], f"{name}: the Examples fail\n{problems[0] if problems else ''}"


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
    assert example_problems(documented, "documented", {"documented": documented}) == []
    documented.__doc__ = documented.__doc__.replace(">>> documented(1)", ">>> documented(2)")
    assert example_problems(documented, "documented", {"documented": documented}) != []  # a wrong output fails
    assert set(docstring_problems(undocumented, examples=True)) == {
        "no Parameters section", "no Returns section", "no Examples section"}
    assert docstring_problems(wrong_order, examples=False) == ["Parameters ['b', 'a'] != signature ['a', 'b']"]
