"""Conventions shared by every ``vvsteer`` sub-command: exit codes, the one error handler, logging
(``--quiet``/``-v``), ``--json`` output, progress bars, ``--jobs`` and ``--seed`` values, and the checks
made before any computing (``--out``, input files, memory).

Exit codes (also in the README, "Exit codes and conventions"):

- 0: success;
- 1: an unexpected failure (disk full, an internal error; ``-v`` shows the traceback);
- 2: bad input (an option, a file, a column or row), named in the message;
- 3: the optimiser did not converge, or a fit failed its quality checks (a parameter at a bound, an
  undefined VAF); the result files are still written so the fit can be inspected;
- 130: interrupted (Ctrl-C); no worker process is left running.

``--jobs`` above the usable CPUs is capped with a warning when the workers start
(``vvsteer.model.sweep.resolve_jobs``).
"""
from __future__ import annotations

import argparse
import json
import logging
import math
import os
import sys
from pathlib import Path

__all__ = ["EXIT_BAD_INPUT", "EXIT_FAILURE", "EXIT_INTERRUPTED", "EXIT_NOT_CONVERGED", "QualityError",
           "add_common_arguments", "available_memory_bytes", "check_input_file", "check_memory", "check_out_dir",
           "check_out_file", "check_values", "emit_json", "estimate_memory_bytes", "fit_problems", "handle_error",
           "in_output_set", "json_enabled", "output_set", "progress_enabled", "restore_logging", "save_study", "say", "setup_logging"]

EXIT_FAILURE = 1
EXIT_BAD_INPUT = 2
EXIT_NOT_CONVERGED = 3
EXIT_INTERRUPTED = 130

log = logging.getLogger("vvsteer.cli")

#: State of the running command (set by ``cli.main``): name, quiet, json, the command line.
_STATE = {"command": None, "quiet": False, "json": False, "argv": None}


class QualityError(Exception):
    """A computation finished but its result must not be reported as a success (exit code 3): the
    optimiser did not converge, or a fit has a parameter at a bound or an undefined VAF."""


# -------------------------------------------------------------------------------------------- arguments
def add_common_arguments(parser: argparse.ArgumentParser) -> None:
    """Add ``--quiet``/``-q``, ``-v``/``--verbose`` and ``--no-progress`` to a (sub-)parser unless it has them.

    The verbosity flags default to ``argparse.SUPPRESS`` so that the top-level and the sub-command's
    flags can both be given (``vvsteer -q simulate`` or ``vvsteer simulate -q``).
    """
    have = parser._option_string_actions  # noqa: SLF001 - argparse has no public lookup
    group = parser.add_argument_group("output conventions")
    if "--quiet" not in have and "-q" not in have:
        group.add_argument("-q", "--quiet", action="store_true", default=argparse.SUPPRESS,
                           help="only errors on stderr; no summary text on stdout")
    if "-v" not in have:
        flags = ["-v"] if "--verbose" in have else ["-v", "--verbose"]
        group.add_argument(*flags, dest="verbose", action="count", default=argparse.SUPPRESS,
                           help="more log output (-vv: debug; unexpected errors show their traceback)")
    if "--no-progress" not in have:
        group.add_argument("--no-progress", action="store_true", default=False,
                           help="no progress bars (also off when stderr is not a terminal)")


def check_values(args) -> None:
    """Check the common values of any sub-command before any work: ``--seed`` a whole number >= 0,
    ``--jobs`` >= 1 or -1 (then capped at the usable CPUs, -1 becoming their number). A bad value is a
    ValueError naming the flag (exit code 2)."""
    seed = getattr(args, "seed", None)
    if seed is not None and not isinstance(seed, bool) and isinstance(seed, int) and seed < 0:
        raise ValueError(f"--seed must be a whole number >= 0, got {seed}")
    jobs = getattr(args, "jobs", None)
    if jobs is not None and isinstance(jobs, int) and not isinstance(jobs, bool):
        if jobs == 0 or jobs < -1:
            raise ValueError(f"--jobs must be >= 1 or -1 (all cores), got {jobs}")
        from ..model.sweep import resolve_jobs

        args.jobs = resolve_jobs(jobs, "--jobs")  # capped at the usable CPUs, with one warning


# --------------------------------------------------------------------------------------------- logging
class _Formatter(logging.Formatter):
    def format(self, record):
        cmd = _STATE["command"]
        head = f"vvsteer {cmd}" if cmd else "vvsteer"
        text = f"{head}: {record.levelname.lower()}: {record.getMessage()}"
        if record.exc_info and _verbosity() >= 1:
            text += "\n" + self.formatException(record.exc_info)
        return text


class _StderrHandler(logging.StreamHandler):
    """A handler writing to whatever ``sys.stderr`` is when a record is emitted."""

    def __init__(self):
        super().__init__(sys.stderr)

    @property
    def stream(self):
        return sys.stderr

    @stream.setter
    def stream(self, value):
        pass


_HANDLER: logging.Handler | None = None


def _verbosity() -> int:
    return _STATE.get("verbose", 0)


def setup_logging(quiet: bool = False, verbose: int = 0) -> None:
    """Route the ``vvsteer`` loggers to stderr: warnings by default, errors only with ``quiet``, info
    with ``-v``, debug with ``-vv``; Python warnings too. :func:`restore_logging` undoes it."""
    global _HANDLER, _SAVED
    restore_logging()
    _STATE["verbose"] = verbose
    root = logging.getLogger("vvsteer")
    pyw = logging.getLogger("py.warnings")
    _SAVED = (root.level, pyw.level, pyw.propagate)
    _HANDLER = _StderrHandler()
    _HANDLER.setFormatter(_Formatter())
    root.addHandler(_HANDLER)
    root.setLevel(logging.ERROR if quiet else (logging.DEBUG if verbose >= 2 else
                                               logging.INFO if verbose == 1 else logging.WARNING))
    logging.captureWarnings(True)
    pyw.addHandler(_HANDLER)
    pyw.setLevel(logging.ERROR if quiet else logging.WARNING)
    pyw.propagate = False


_SAVED = None


def restore_logging() -> None:
    """Remove the handler :func:`setup_logging` added and restore the levels it changed."""
    global _HANDLER, _SAVED
    if _HANDLER is None:
        return
    root, pyw = logging.getLogger("vvsteer"), logging.getLogger("py.warnings")
    root.removeHandler(_HANDLER)
    pyw.removeHandler(_HANDLER)
    if _SAVED is not None:
        root.setLevel(_SAVED[0])
        pyw.setLevel(_SAVED[1])
        pyw.propagate = _SAVED[2]
    logging.captureWarnings(False)
    _HANDLER, _SAVED = None, None


def say(*parts, sep: str = " ", file=None) -> None:
    """Print the command's human-readable text (stdout), unless ``--quiet`` or ``--json`` is given."""
    if _STATE["quiet"] or _STATE["json"]:
        return
    rename = _STATE.get("rename")
    if rename:  # inside ``in_output_set``: name the set's final folder
        parts = [str(p).replace(rename[0], rename[1]) for p in parts]
    print(*parts, sep=sep, file=file if file is not None else sys.stdout)


def json_enabled(args) -> bool:
    """Whether ``--json`` was given."""
    return bool(getattr(args, "json", False))


def emit_json(doc) -> None:
    """Print ``doc`` as JSON on stdout (numpy types converted, non-finite numbers as null)."""
    from ..io import _json_default, json_ready

    print(json.dumps(json_ready(doc), indent=2, default=_json_default, allow_nan=False))


def progress_enabled(args) -> bool:
    """Progress bars: on unless ``--no-progress``, ``--quiet`` or stderr is not a terminal."""
    if getattr(args, "no_progress", False) or _STATE["quiet"]:
        return False
    try:
        return sys.stderr.isatty()
    except (AttributeError, ValueError):
        return False


# ------------------------------------------------------------------------------------ checks before work
def _nearest_existing(path: Path) -> Path:
    p = path.absolute()
    while not p.exists() and p != p.parent:
        p = p.parent
    return p


def _check_creatable(path: Path, flag: str) -> None:
    anchor = _nearest_existing(path.parent)
    if not anchor.is_dir():
        raise ValueError(f"{flag} {str(path)!r}: {str(anchor)!r} is a file, not a folder")
    if not os.access(anchor, os.W_OK | os.X_OK):
        raise ValueError(f"{flag} {str(path)!r}: folder {str(anchor)!r} is not writable")


def check_out_dir(path, flag: str = "--out") -> Path:
    """Refuse an output folder before any computing: an existing non-folder, the current folder (or one
    containing it), or a place that cannot be written.

    Parameters
    ----------
    path : str or os.PathLike
        The ``--out`` folder (it need not exist; nothing is created).
    flag : str
        The option named in messages.

    Returns
    -------
    pathlib.Path
    """
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise ValueError(f"{flag} {str(path)!r} exists and is not a folder; name a new or existing folder")
    here = Path.cwd().resolve()
    if path.exists() and (path.resolve() == here or path.resolve() in here.parents):
        raise ValueError(f"{flag} {str(path)!r} is the current folder or contains it; name a folder of its own")
    _check_creatable(path, flag)
    if path.is_dir() and not os.access(path, os.W_OK | os.X_OK):
        raise ValueError(f"{flag} {str(path)!r}: folder is not writable")
    return path


def check_out_file(path, flag: str = "--out") -> Path:
    """Refuse an output file before any computing: an existing folder, or a place that cannot be written.

    Parameters
    ----------
    path : str or os.PathLike
        The output file (it need not exist).
    flag : str
        The option named in messages.

    Returns
    -------
    pathlib.Path
    """
    path = Path(path)
    if path.is_dir():
        raise ValueError(f"{flag} {str(path)!r} is a folder; name a file, e.g. {str(path / 'result.json')!r}")
    _check_creatable(path, flag)
    if path.exists() and not os.access(path, os.W_OK):
        raise ValueError(f"{flag} {str(path)!r} is not writable")
    return path


def check_input_file(path, flag: str = "file") -> Path:
    """Refuse an input file before any computing: missing, a folder, or unreadable.

    Parameters
    ----------
    path : str or os.PathLike
        The file.
    flag : str
        The option or argument named in messages (e.g. ``--config``, ``LOG``).

    Returns
    -------
    pathlib.Path
    """
    path = Path(path)
    if not path.exists():
        raise ValueError(f"{flag} {str(path)!r} does not exist")
    if path.is_dir():
        raise ValueError(f"{flag} {str(path)!r} is a folder, not a file")
    if not path.is_file():
        raise ValueError(f"{flag} {str(path)!r} is not a regular file")
    try:
        with open(path, "rb") as fh:
            fh.read(1)
    except PermissionError:
        raise ValueError(f"{flag} {str(path)!r} is not readable (permission denied)") from None
    except OSError as exc:
        raise ValueError(f"{flag} {str(path)!r} cannot be read: {exc.strerror or exc}") from None
    return path


def available_memory_bytes() -> int | None:
    """Memory available to a new computation (psutil, else /proc/meminfo's MemAvailable); None if unknown."""
    try:
        import psutil

        return int(psutil.virtual_memory().available)
    except Exception:  # noqa: BLE001 - psutil missing or unsupported platform
        pass
    try:
        with open("/proc/meminfo", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    return None


#: Rough bytes per simulated run kept until the end (seed object, per-run arrays and parameters, summary
#: lists) and bytes per recorded sample of one signal, for the fallback estimate.
_BYTES_PER_RUN = 8_000
_BYTES_PER_SAMPLE = 8 * 16


def estimate_memory_bytes(config, n_runs: int, record=False) -> int:
    """Peak memory of ``simulate(config, n_runs, record=record)`` and its files, in bytes.

    Uses ``vvsteer.model.simulator.estimate_memory_bytes`` when the model provides it; otherwise a
    rough bound: about 8 kB per run plus, per recorded run, 16 signals of 8 bytes at every time step
    ``dt_s`` of a 120 s drive.

    Parameters
    ----------
    config : SteeringConfig
    n_runs : int
    record : bool or int
        Runs whose time series are kept (True: all).

    Returns
    -------
    int
    """
    try:
        from ..model.simulator import estimate_memory_bytes as model_estimate
    except ImportError:
        model_estimate = None
    if model_estimate is not None:
        return int(model_estimate(config, n_runs, record))
    n_rec = n_runs if record is True else int(record or 0)
    n_steps = int(math.ceil(120.0 / float(getattr(config, "dt_s", 0.01))))
    return int(n_runs) * _BYTES_PER_RUN + min(n_rec, int(n_runs)) * n_steps * _BYTES_PER_SAMPLE


def check_memory(config, n_runs: int, record=False, force: bool = False, flag: str = "--runs") -> int:
    """Refuse a run whose memory estimate exceeds the available memory, unless ``force``.

    Returns
    -------
    int
        The estimate in bytes.
    """
    need = estimate_memory_bytes(config, n_runs, record)
    have = available_memory_bytes()
    if have is not None and need > have:
        if force:
            log.warning("%s %d needs about %.2f GB of memory, more than the %.2f GB available (--force given)",
                        flag, n_runs, need / 1e9, have / 1e9)
        else:
            raise ValueError(f"{flag} {n_runs}: the run needs about {need / 1e9:.2f} GB of memory, more than the "
                             f"{have / 1e9:.2f} GB available; use fewer runs (batches with different --seed), or "
                             "pass --force")
    return need


def output_set(out_dir, config=None, commit_on=()):
    """The :class:`vvsteer.io.OutputSet` of a command: its command line recorded in the manifest."""
    from ..io import OutputSet

    argv = _STATE.get("argv")
    command = "vvsteer " + " ".join(argv) if argv is not None else " ".join(sys.argv)
    return OutputSet(out_dir, command=command, config=config, commit_on=commit_on)


def save_study(args, result, summary: str, prefix: str = "") -> int:
    """Save a study's ``result.save(dir)`` files as a whole output set in ``args.out``, then report them.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line (``out``, ``json``, ``quiet``).
    result : object
        A study result with ``save(out_dir) -> dict`` of written paths (``"results"`` among them).
    summary : str
        Text printed before the list of written files (unless ``--json`` or ``-q``).
    prefix : str, optional
        Text put in front of that list (e.g. the run time).

    Returns
    -------
    int
        The exit code, 0.
    """
    with output_set(args.out, config=getattr(result, "config", None)) as files:
        paths = files.finals(result.save(files.path))
    if args.json:
        emit_json(json.loads(Path(paths["results"]).read_text()))
        return 0
    say(summary)
    say(prefix + "wrote " + ", ".join(str(p) for p in paths.values()))
    return 0


def in_output_set(args, run, attr: str = "out", config=None) -> int:
    """Run a command's ``run(args)`` with ``args.<attr>`` pointing into a whole output set.

    The folder is checked first (:func:`check_out_dir`); ``run`` writes into the set's temporary
    folder, and the set is put in place when ``run`` returns, or raises :class:`QualityError` (the
    files of a failed fit are complete and meant to be inspected). Paths printed with :func:`say`
    name the final folder. Lets a command adopt whole sets without changing its save calls.

    Parameters
    ----------
    args : argparse.Namespace
    run : callable
        ``run(args) -> int``.
    attr : str
        The name of the output-folder argument.
    config : SteeringConfig, optional
        Recorded in the manifest as its hash.

    Returns
    -------
    int
        ``run``'s exit code.
    """
    final = check_out_dir(getattr(args, attr))
    with output_set(final, config=config, commit_on=(QualityError,)) as files:
        setattr(args, attr, str(files.path))
        _STATE["rename"] = (str(files.path), str(final))
        try:
            return run(args)
        finally:
            setattr(args, attr, str(final))
            _STATE["rename"] = None


# ----------------------------------------------------------------------------------------- the handler
_SOLVER_WORDS = ("ipopt", "casadi", "solver", "nlpsol", "converge")


def _os_message(exc: OSError) -> str:
    what = exc.strerror or str(exc)
    names = [n for n in (exc.filename, getattr(exc, "filename2", None)) if n]
    return f"{what}: {' -> '.join(repr(str(n)) for n in names)}" if names else what


def _stop_loky_workers() -> None:
    """Kill joblib's reusable loky workers, if any were started (after Ctrl-C)."""
    sweep = sys.modules.get("vvsteer.model.sweep")  # where the workers are started (run_tasks)
    if sweep is not None and "joblib.externals.loky" in sys.modules:
        sweep._stop_workers()


def handle_error(exc: BaseException, command: str | None) -> int:
    """One line on stderr for ``exc`` and the exit code (see the module docstring).

    Imports nothing new (an interrupt may have left a module half-loaded): the workers are stopped
    only if joblib's loky was loaded, and ``OptimisationError`` is recognised only if ``vvsteer.ocp``
    was.
    """
    head = f"vvsteer {command}" if command else "vvsteer"
    trace = _verbosity() >= 1
    if isinstance(exc, KeyboardInterrupt):
        _stop_loky_workers()
        if not _STATE.get("interrupt_reported"):
            _STATE["interrupt_reported"] = True
            print(f"{head}: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    code, text = EXIT_FAILURE, None
    ocp = sys.modules.get("vvsteer.ocp.optimise")
    OptimisationError = getattr(ocp, "OptimisationError", ())  # noqa: N806
    if isinstance(exc, QualityError):
        code, text, trace = EXIT_NOT_CONVERGED, str(exc), False
    elif OptimisationError and isinstance(exc, OptimisationError):
        code, text = EXIT_NOT_CONVERGED, f"the optimiser did not converge: {exc}"
    elif isinstance(exc, (FileNotFoundError, PermissionError, IsADirectoryError, NotADirectoryError,
                          FileExistsError)):
        code, text = EXIT_BAD_INPUT, _os_message(exc)
    elif isinstance(exc, MemoryError):
        text = "out of memory; use fewer runs (or smaller batches)"
    elif isinstance(exc, OSError):
        text = _os_message(exc)
    elif isinstance(exc, ValueError):
        code, text, trace = EXIT_BAD_INPUT, str(exc), trace and _verbosity() >= 2
    elif isinstance(exc, RuntimeError) and any(w in str(exc).lower() for w in _SOLVER_WORDS):
        code, text = EXIT_NOT_CONVERGED, f"the solver failed: {str(exc).strip().splitlines()[-1]}"
    else:
        text = f"unexpected {type(exc).__name__}: {exc} (run with -v for the traceback)"
    text = " ".join(str(text).split()) if "\n" in str(text) else text
    print(f"{head}: error: {text}", file=sys.stderr)
    if trace:
        import traceback

        traceback.print_exception(type(exc), exc, exc.__traceback__, file=sys.stderr)
    return code


def fit_problems(fit) -> list:
    """Why a fit must not be reported as a plain success: the optimiser's failure, parameters at their
    bounds, an undefined VAF, and any plausibility flag the fit carries (exit code 3).

    Parameters
    ----------
    fit : FitResult
        A continuous or intermittent fit (``notes``, ``quality``, ``vaf``).

    Returns
    -------
    list of str
        Empty when the fit passed its checks.
    """
    problems = []
    for note in getattr(fit, "notes", ()) or ():
        text = str(note)
        if text.startswith("optimizer:"):
            problems.append(f"the optimiser did not converge ({text.split(':', 1)[1].strip()})")
        elif "at its bound" in text:
            problems.append(text.split(":", 1)[0])
    for name in getattr(fit, "at_bound", None) or ():
        if not any(str(name) in p and "bound" in p for p in problems):
            problems.append(f"{name} at its bound")
    vaf = getattr(fit, "vaf", None)
    if vaf is None or not (isinstance(vaf, (int, float)) or hasattr(vaf, "__float__")) or not math.isfinite(float(vaf)):
        problems.append("the VAF is undefined (the steering signal has no variance to explain)")
    for key in ("flags", "problems"):
        for flag in getattr(fit, key, None) or ():
            if str(flag) not in problems:
                problems.append(str(flag))
    return problems
