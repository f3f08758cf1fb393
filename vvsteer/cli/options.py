"""Command-line arguments generated from the options of ``SteeringConfig`` (``vvsteer.model.config.OPTIONS``).

``add_config_arguments(parser)`` adds one flag per option that has one (``Option.flags``), with its
``choices``, type, help and unit; ``config_changes(args)`` returns the ``SteeringConfig`` changes of
the flags given (converted from the flag's unit, e.g. ``--sigma-ves-deg-s`` in deg/s to rad/s).
Every flag defaults to None, so options not given keep the value of the ``--config`` file.
"""
from __future__ import annotations

import argparse

from ..model.config import OPTIONS, SteeringConfig

__all__ = ["add_config_arguments", "config_changes", "option_help"]


def option_help(o) -> str:
    """The help text of an option's flag: description, unit and default (in the flag's unit)."""
    default = getattr(_DEFAULTS, o.name)
    unit = o.cli_unit or o.unit
    if isinstance(default, float):
        default = f"{default / o.cli_scale:g}"
    text = o.help.replace("%", "%%")
    return f"{text}{f' ({unit})' if unit else ''} (default {default})"


_DEFAULTS = SteeringConfig()


def add_config_arguments(parser: argparse.ArgumentParser, exclude=()) -> list:
    """Add a flag for every option with one (except the names in ``exclude``).

    Parameters
    ----------
    parser : argparse.ArgumentParser
    exclude : iterable of str
        Option names to leave out.

    Returns
    -------
    list of str
        The option names added (the ``dest`` of each flag is the option's name).
    """
    added = []
    group = parser.add_argument_group("model options (SteeringConfig fields; docs/options.md)")
    for o in OPTIONS.values():
        if not o.flags or o.name in exclude:
            continue
        kw = dict(dest=o.name, default=None, help=option_help(o))
        if o.kind == "bool":
            kw["action"] = argparse.BooleanOptionalAction
        elif o.kind == "choice":
            kw["choices"] = list(o.choices)
        else:
            kw["type"] = int if o.whole else float
            kw["metavar"] = o.flags[0].lstrip("-").upper().replace("-", "_")
        group.add_argument(*o.flags, **kw)
        added.append(o.name)
    return added


def config_changes(args, names=None) -> dict:
    """The ``SteeringConfig`` changes of the option flags given on the command line.

    Parameters
    ----------
    args : argparse.Namespace
        Parsed by a parser with ``add_config_arguments``.
    names : iterable of str, optional
        The option names to read (default every option with a flag).

    Returns
    -------
    dict
        ``{name: value}`` for the flags given, in the field's unit (the flag's value times ``cli_scale``).
    """
    names = [o.name for o in OPTIONS.values() if o.flags] if names is None else names
    out = {}
    for name in names:
        value = getattr(args, name, None)
        if value is None:
            continue
        o = OPTIONS[name]
        out[name] = value * o.cli_scale if o.cli_scale != 1.0 else value
    return out
