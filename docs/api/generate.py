"""Write the API reference pages ``docs/api/*.rst``: one section per public module of vvsteer.

Run ``python docs/api/generate.py`` after adding or removing a public module (``tests/test_public_api.py``
fails until every public module has its section). Public modules are those of
``tests/test_public_api.py::discover_public_modules``: no ``_`` component, not a command module of the CLI.

Each module's section documents the names of its ``__all__`` (``automodule``; a name with no docstring or
``#:`` comment is left out) except those it re-exports from another public module that documents them:
those are rows of a summary table (``autosummary``) linking to that module, so every object is described
once, where it is defined. A name added to a module's ``__all__`` appears without regenerating; a new
module, or a new re-export, needs a run of this script.
"""
from __future__ import annotations

import importlib
import inspect
import pkgutil
import re
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
REPO = HERE.parents[1]
sys.path.insert(0, str(REPO))

import vvsteer  # noqa: E402
from vvsteer.cli import COMMANDS  # noqa: E402

#: Pages: file stem → (title, introduction, module prefix); a module goes to the page of its longest prefix.
PAGES = {
    "vvsteer": ("vvsteer", "The top-level package, file formats, the benchmark and its numpy peers.", "vvsteer"),
    "model": ("vvsteer.model", "The driver–vehicle model: configuration, simulation, linear analysis, "
              "adaptation (``docs/model.md``).", "vvsteer.model"),
    "model_engine": ("vvsteer.model.engine", "The compiled engine: slot table, packing, kernels, noise "
                     "streams, dispatch.", "vvsteer.model.engine"),
    "model_kalman": ("vvsteer.model.kalman", "The Kalman perception strategy (``docs/kalman_vs_cue.md``).",
                     "vvsteer.model.kalman"),
    "model_lqg": ("vvsteer.model.lqg", "The LQG driver (``driver=\"lqg\"``).", "vvsteer.model.lqg"),
    "identification": ("vvsteer.identification", "Fitting the models to logged drives (``docs/lab_logs.md``, "
                       "``docs/real_data.md``).", "vvsteer.identification"),
    "ocp": ("vvsteer.ocp", "Optimisation with casadi/ipopt (``docs/optimisation.md``).", "vvsteer.ocp"),
    "comparisons": ("vvsteer.comparisons", "The studies: frequency response, Kalman versus cue integration, "
                    "motion cueing.", "vvsteer.comparisons"),
    "comparisons_reproduce": ("vvsteer.comparisons.reproduce", "The reproduction of the paper's results "
                              "(``docs/reproduction.md``).", "vvsteer.comparisons.reproduce"),
    "cli": ("vvsteer.cli", "The command line ``vvsteer <command>``; each command's options are in "
            "``vvsteer <command> --help`` (the command modules are not part of the Python API).", "vvsteer.cli"),
}


def public_modules() -> list[str]:
    """Every public module under vvsteer (the rule of ``tests/test_public_api.py``)."""
    commands = {f"vvsteer.cli.{name}" for name in COMMANDS}
    names = ["vvsteer"]
    for info in pkgutil.walk_packages(vvsteer.__path__, "vvsteer."):
        if any(p.startswith("_") for p in info.name.split(".")) or info.name in commands:
            continue
        names.append(info.name)
    return sorted(names)


def _assigns(module, name: str) -> bool:
    """Whether the module's source assigns ``name`` at the top level."""
    try:
        source = inspect.getsource(module)
    except (OSError, TypeError):
        return False
    return re.search(rf"^{re.escape(name)}\s*(:[^=\n]*)?=", source, re.M) is not None


def home(module, name: str, public: set) -> str:
    """The public module that defines ``name`` of ``module`` and lists it in its ``__all__``."""
    obj = getattr(module, name)
    if inspect.isclass(obj) or inspect.isfunction(obj) or hasattr(obj, "py_func"):
        candidates = [getattr(obj, "__module__", None)]
    else:  # data: the public modules whose source assigns it, that object
        candidates = [m for m in sorted(public) if m != module.__name__
                      and getattr(sys.modules[m], name, None) is obj and _assigns(sys.modules[m], name)]
        if _assigns(module, name):
            candidates = [module.__name__]
    for m in candidates:
        if m in public and name in getattr(sys.modules[m], "__all__", ()):
            return m
    return module.__name__


def section(name: str, public: set, level: str) -> str:
    module = importlib.import_module(name)
    own, elsewhere = [], []
    for n in module.__all__:
        h = home(module, n, public)
        (own if h == name else elsewhere).append(f"~{h}.{n}")
    lines = [name, level * len(name), "", f".. automodule:: {name}"]
    if not own:
        lines.append("   :no-members:")
    elif elsewhere:  # the members follow __all__, less what is described elsewhere
        lines.append("   :exclude-members: " + ", ".join(n.rsplit(".", 1)[1] for n in elsewhere))
    if elsewhere:
        lines += ["", f"Re-exported by ``{name}``:", "", ".. py:currentmodule:: None", "", ".. autosummary::",
                  "   :nosignatures:", ""]
        lines += [f"   {n}" for n in elsewhere]
    return "\n".join(lines) + "\n"


def page_of(module: str) -> str:
    best = max((stem for stem, (_, _, prefix) in PAGES.items()
                if module == prefix or module.startswith(prefix + ".")), key=lambda s: len(PAGES[s][2]))
    return best


def main() -> None:
    modules = public_modules()
    for m in modules:
        importlib.import_module(m)
    public = set(modules)
    by_page = {stem: [m for m in modules if page_of(m) == stem] for stem in PAGES}
    for stem, (title, intro, prefix) in PAGES.items():
        mods = sorted(by_page[stem], key=lambda m: (m != prefix, m))
        text = [f"{title}\n{'=' * len(title)}\n", f"{intro}\n"]
        for m in mods:
            text.append(section(m, public, "-" if m != prefix else "~").replace(
                f"{m}\n{'~' * len(m)}\n\n", "", 1) if m == prefix else section(m, public, "-"))
        (HERE / f"{stem}.rst").write_text("\n".join(text))
    index = ["API reference", "=============", "",
             f"Generated from the docstrings by ``docs/api/generate.py``: all {len(modules)} public modules of "
             "vvsteer (no ``_`` in the dotted name; the command modules of ``vvsteer.cli`` are documented by "
             "``vvsteer <command> --help``). Each object is described in the module that defines it; a package "
             "lists what it re-exports with links. The top-level package exports the main entry points.", "",
             ".. toctree::", "   :maxdepth: 1", ""] + [f"   {stem}" for stem in PAGES]
    (HERE / "index.rst").write_text("\n".join(index) + "\n")
    print(f"{len(modules)} modules on {len(PAGES)} pages")


if __name__ == "__main__":
    main()
