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
    from pathlib import Path

    from ..model import SteeringConfig

    fields = {}
    if path:
        path = Path(path)
        if not path.is_file():
            raise ValueError(f"--config {str(path)!r} does not exist")
        try:
            fields = json.loads(path.read_text())
        except json.JSONDecodeError as exc:
            raise ValueError(f"--config {str(path)!r} is not valid JSON: {exc}") from None
        if not isinstance(fields, dict):
            raise ValueError(f"--config {str(path)!r} must hold a JSON object of SteeringConfig fields")
        fields = dict(fields.get("config", fields))
    try:
        return SteeringConfig.from_dict({**fields, **changes})
    except ValueError as exc:
        try:
            SteeringConfig.from_dict(fields)
        except ValueError as file_exc:  # the file itself is at fault: name it
            raise ValueError(f"--config {str(path)!r}: {file_exc}") from None
        raise exc from None


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="vvsteer", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    for name in COMMANDS:
        importlib.import_module(f"vvsteer.cli.{name}").register(sub)
    return parser


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except ValueError as exc:  # bad input: a clear message, no traceback
        print(f"vvsteer {args.command}: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    raise SystemExit(main())
