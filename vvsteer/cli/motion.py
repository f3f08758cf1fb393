"""The ``--motion`` flags of ``vvsteer simulate``: recorded platform motion as the vestibular stimulus.

``vvsteer simulate --motion platform.csv --motion-columns yaw_rate_rad_s=yaw_deg_s,f_y_m_s2=ay:g`` reads
the recording with ``vvsteer.model.motion.read_motion`` and simulates every run with it instead of the
built-in cueing (docs/motion_cueing.md).
"""
from __future__ import annotations

from pathlib import Path

__all__ = ["add_motion_arguments", "motion_from_args"]


def add_motion_arguments(parser) -> None:
    """Add ``--motion FILE``, ``--motion-columns MAP``, ``--motion-units MAP`` and ``--motion-start-s T``."""
    g = parser.add_argument_group("recorded motion (instead of the built-in cueing; docs/motion_cueing.md)")
    g.add_argument("--motion", type=Path, default=None, metavar="FILE",
                   help="recorded platform yaw rate and lateral specific force (CSV, parquet or .mat), read by "
                        "time from the start of the run; the run must not outlast the recording")
    g.add_argument("--motion-columns", default=None, metavar="MAP",
                   help="column map TARGET=SOURCE[:unit],... for t_s, yaw_rate_rad_s, f_y_m_s2 "
                        "(e.g. yaw_rate_rad_s=yaw_deg_s,f_y_m_s2=ay:g)")
    g.add_argument("--motion-units", default=None, metavar="MAP",
                   help="units of source columns whose names carry none, TARGET=UNIT,... (e.g. f_y_m_s2=g)")
    g.add_argument("--motion-start-s", type=float, default=None, metavar="T",
                   help="recording time of the run's start (s; default the first sample)")


def motion_from_args(args):
    """The ``RecordedMotion`` of ``--motion`` (None without it); ValueError for flags that need it or clash.

    Parameters
    ----------
    args : argparse.Namespace
        Parsed with ``add_motion_arguments``.

    Returns
    -------
    vvsteer.model.motion.RecordedMotion or None
    """
    path = getattr(args, "motion", None)
    if path is None:
        if any(getattr(args, n, None) is not None for n in ("motion_columns", "motion_units", "motion_start_s")):
            raise ValueError("--motion-columns/--motion-units/--motion-start-s need --motion FILE")
        return None
    if getattr(args, "mechanism", "none") != "none":
        raise ValueError("--motion replays a recording open-loop; it does not combine with --mechanism")
    from ..model.motion import read_motion

    return read_motion(path, args.motion_columns, args.motion_units, time_offset_s=args.motion_start_s)
