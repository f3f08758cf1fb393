"""Command-line interface: ``vvsteer <command>``; each command lives in its own module."""
from __future__ import annotations

import argparse
import importlib
import sys

__all__ = ["COMMANDS", "build_parser", "load_config", "main"]

# Each module defines ``register(subparsers)`` which adds its sub-command and sets ``func``.
COMMANDS = [
    "simulate",
    "bench",
    "srr",
    "fit",
    "freq",
    "reproduce",
    "optimise",
    "kalman",
    "cueing",
    "onsets",
]


def load_config(path, **changes):
    """``SteeringConfig`` from a ``--config`` JSON file, with ``changes`` applied.

    Parameters
    ----------
    path : str or Path or None
        A JSON object of ``SteeringConfig`` fields, or a result file (its ``"config"``); ``kalman`` and
        ``cueing`` as dicts of options (``docs/options.md``). None: the defaults.
    **changes
        Fields to set on top of the file's.

    Returns
    -------
    SteeringConfig
        A missing file, bad JSON, an unknown field or option, or a bad value is a ValueError naming
        --config.
    """
    import json

    from ..model import SteeringConfig

    fields = {}
    if path:
        from .common import check_input_file

        path = check_input_file(path, "--config")
        try:
            fields = json.loads(path.read_text(encoding="utf-8"))
        except UnicodeDecodeError:
            raise ValueError(f"--config {str(path)!r} is not a text (JSON) file") from None
        except json.JSONDecodeError as exc:
            raise ValueError(f"--config {str(path)!r} is not valid JSON: {exc}") from None
        if not isinstance(fields, dict):
            raise ValueError(f"--config {str(path)!r} must hold a JSON object of SteeringConfig fields")
        fields = fields.get("config", fields)
        if not isinstance(fields, dict):
            raise ValueError(f"--config {str(path)!r}: \"config\" must be a JSON object of SteeringConfig fields, "
                             f"got {type(fields).__name__}")
        fields = dict(fields)
    try:
        return SteeringConfig.from_dict({**fields, **changes})
    except ValueError as exc:
        try:
            SteeringConfig.from_dict(fields)
        except ValueError as file_exc:  # the file itself is at fault: name it
            raise ValueError(f"--config {str(path)!r}: {file_exc}") from None
        raise exc from None


def build_parser() -> argparse.ArgumentParser:
    """The ``vvsteer`` parser: ``--version``, the verbosity flags and one sub-parser per command.

    Every sub-command gets ``--quiet``/``-v``/``--no-progress`` (``cli.common``), and its ``--seed`` and
    ``--jobs`` are checked before the command runs.

    Returns
    -------
    argparse.ArgumentParser
    """
    from .. import __version__
    from .common import add_common_arguments

    parser = argparse.ArgumentParser(prog="vvsteer", description=__doc__,
                                     epilog="exit codes: 0 success, 1 unexpected failure, 2 bad input, 3 did not "
                                            "converge or failed the fit's quality checks, 130 interrupted")
    parser.add_argument("--version", action="version", version=f"vvsteer {__version__}")
    parser.add_argument("-q", "--quiet", action="store_true", default=argparse.SUPPRESS,
                        help="only errors on stderr; no summary text on stdout")
    parser.add_argument("-v", "--verbose", dest="verbose", action="count", default=argparse.SUPPRESS,
                        help="more log output (-vv: debug)")
    sub = parser.add_subparsers(dest="command", required=True)
    for name in COMMANDS:
        importlib.import_module(f"vvsteer.cli.{name}").register(sub)
    for sp in sub.choices.values():
        add_common_arguments(sp)
    return parser


def _sub_parser(parser, command):
    for action in parser._actions:  # noqa: SLF001 - argparse has no public lookup of sub-parsers
        if isinstance(action, argparse._SubParsersAction):  # noqa: SLF001
            return action.choices.get(command)
    return None


def main(argv=None, program: bool | None = None) -> int:
    """Run ``vvsteer`` with ``argv`` (default ``sys.argv[1:]``); returns the exit code.

    Every error goes through one handler (``cli.common.handle_error``): one line naming the problem,
    exit code 2 for bad input, 3 for a solver that did not converge or a fit that failed its quality
    checks, 130 for Ctrl-C (no worker left running), 1 otherwise.

    Parameters
    ----------
    argv : list of str, optional
        The arguments after ``vvsteer``.
    program : bool, optional
        Whether this call is the whole program (default: when ``argv`` is None). A program ends at once
        after Ctrl-C, also when a native solver swallowed the interrupt; a call from Python returns 130
        and leaves the caller's logging as it was. Scripts that wrap ``main`` pass True.

    Returns
    -------
    int
    """
    from . import common

    program = argv is None if program is None else bool(program)  # the program itself, not a call from Python
    argv = list(sys.argv[1:] if argv is None else argv)
    command = next((a for a in argv if a in _command_names()), None)
    try:
        parser = build_parser()
        args, extra = parser.parse_known_args(argv)
    except KeyboardInterrupt as exc:  # Ctrl-C while the modules load
        return _interrupted(common.handle_error(exc, command), program)
    if program:
        _watch_interrupts(args.command)
    if extra:  # unknown flags: the sub-command's usage, not the top-level one
        (_sub_parser(parser, args.command) or parser).error(f"unrecognized arguments: {' '.join(extra)}")
    quiet, verbose = bool(getattr(args, "quiet", False)), int(getattr(args, "verbose", 0) or 0)
    common._STATE.update(command=args.command, quiet=quiet, json=bool(getattr(args, "json", False)), argv=argv,
                         interrupt_reported=False)
    common.setup_logging(quiet=quiet, verbose=verbose)
    try:
        common.check_values(args)
        return int(args.func(args) or 0)
    except (Exception, KeyboardInterrupt) as exc:  # noqa: BLE001 - the one handler: a line, an exit code
        return _interrupted(common.handle_error(exc, args.command), program)
    finally:
        sys.stdout.flush()
        if not program:  # called from Python: leave the caller's logging as it was
            common.restore_logging()
            common._STATE.update(command=None, quiet=False, json=False, argv=None, verbose=0,
                                 interrupt_reported=False)


#: Seconds the program waits after Ctrl-C for the interrupt to end the command before stopping it.
INTERRUPT_GRACE_S = 3.0


def _watch_interrupts(command) -> None:
    """Ctrl-C raises KeyboardInterrupt as usual, and also starts a timer that ends the program if the
    interrupt has not done so within ``INTERRUPT_GRACE_S`` (a native solver may swallow it: casadi
    turns it into a stop of the one solve and the study goes on). The timer stops the workers, removes
    the partial output set and exits with 130."""
    import signal
    import threading

    if threading.current_thread() is not threading.main_thread():
        return
    import os

    # after a stop, loky's resource tracker (started later, with this environment) frees the workers'
    # locks as it should, without warning about them
    quiet_tracker = "ignore:resource_tracker:UserWarning"
    os.environ["PYTHONWARNINGS"] = ",".join(filter(None, [os.environ.get("PYTHONWARNINGS"), quiet_tracker]))
    fired = []

    def hard_stop():
        import os

        from . import common
        from ..io import _remove_partial_sets

        common._stop_loky_workers()
        _remove_partial_sets()
        if not common._STATE.get("interrupt_reported"):
            print(f"vvsteer {command}: interrupted", file=sys.stderr)
        for stream in (sys.stdout, sys.stderr):
            try:
                stream.flush()
            except (OSError, ValueError):
                pass
        os._exit(130)

    def on_sigint(signum, frame):
        if not fired:
            fired.append(True)
            timer = threading.Timer(INTERRUPT_GRACE_S, hard_stop)
            timer.daemon = True
            timer.start()
        raise KeyboardInterrupt

    signal.signal(signal.SIGINT, on_sigint)


def _interrupted(code: int, program: bool) -> int:
    """After Ctrl-C the program ends at once (its workers are already stopped and any partial output
    set removed): freeing a large batch at interpreter exit can take seconds."""
    if program and code == 130:
        import logging
        import os

        logging.shutdown()
        for stream in (sys.stdout, sys.stderr):
            try:
                stream.flush()
            except (OSError, ValueError):
                pass
        os._exit(code)
    return code


def _command_names() -> set:
    """Sub-command names as typed (``kalman`` is ``kalman-vs-cue``, ``cueing`` is ``motion-cueing``)."""
    return set(COMMANDS) | {"kalman-vs-cue", "motion-cueing"}


if __name__ == "__main__":
    raise SystemExit(main())
