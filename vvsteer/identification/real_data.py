"""Reproduce ``docs/real_data.md``: ``python -m vvsteer.identification.real_data [--data DIR] [--out DIR]``.

Reversal rates of ``steering_reversal/TestSequences.mat`` at both standard settings, the shifted-Wald fits to
``steering_onsets/magnitudedata.csv`` (pooled and per participant) and the model's own accumulator with the
``TrackSim*.csv`` inputs (pooled; per participant with ``--per-participant``, about 10 min). Writes
``results.json`` and the figures into ``--out`` (default ``docs/figures``) and prints the numbers.
"""
from __future__ import annotations

import argparse
import json
import logging
import math
import os
from pathlib import Path

import numpy as np

log = logging.getLogger(__name__)

__all__ = ["SEQUENCES", "SETTINGS", "find_data", "main", "onset_fits", "reversal_rates"]

#: The three steering recordings of ``steering_reversal/TestSequences.mat`` (angles in degrees).
SEQUENCES = ("TestSequence_CurvedRoadBaseline_deg", "TestSequence_CurvedRoadVisualTask_deg",
             "TestSequence_CurvedRoadCognitiveTask_deg")
#: The two standard reversal settings: (gap [deg], low-pass cut-off [Hz]).
SETTINGS = ((3.0, 0.6), (0.1, 2.0))


def find_data(explicit: str | None = None) -> Path:
    """The real-data folder: ``explicit``, else $VVSTEER_DATA, else ../shared/data beside the repository.

    Parameters
    ----------
    explicit : str, optional
        A folder to use first.

    Returns
    -------
    pathlib.Path
        The first of these that is a folder.

    Raises
    ------
    ValueError
        If none is.
    """
    candidates = [Path(explicit)] if explicit else []
    if os.environ.get("VVSTEER_DATA"):
        candidates.append(Path(os.environ["VVSTEER_DATA"]))
    candidates.append(Path(__file__).resolve().parents[2].parent / "shared" / "data")
    for c in candidates:
        if c.is_dir():
            return c
    raise ValueError("real data folder not found: pass --data or set VVSTEER_DATA")


def reversal_rates(data: Path) -> list[dict]:
    """Reversal rates of the three recordings at both standard settings.

    Parameters
    ----------
    data : pathlib.Path
        The real-data folder (see :func:`find_data`).

    Returns
    -------
    list of dict
        One row per recording and setting: name, gap, cut-off, counts and rate per minute.
    """
    from .logs import read_mat_vectors
    from .metrics import reversal_rate

    m = read_mat_vectors(data / "steering_reversal" / "TestSequences.mat")
    fs = float(m["SampleRate_Hz"])
    out = []
    for name in SEQUENCES:
        for gap, cut in SETTINGS:
            r = reversal_rate(np.radians(m[name]), fs, math.radians(gap), cut)
            out.append({"name": name, "gap_deg": gap, "cutoff_hz": cut, "n_reversals": r.n_reversals,
                        "n_upward": r.n_upward, "n_downward": r.n_downward,
                        "reversal_rate_per_min": r.reversal_rate_per_min})
    return out


def onset_fits(data: Path, out: Path, per_participant_accumulator: bool = False) -> dict:
    """Shifted-Wald and accumulator fits to the steering-onset data, with their figures.

    Parameters
    ----------
    data : pathlib.Path
        The real-data folder (see :func:`find_data`).
    out : pathlib.Path
        Folder of the figures ``onset_fit.png`` and ``onset_accumulators.png``.
    per_participant_accumulator : bool, optional
        Also fit the egocentric-angle accumulator per participant (about 10 min).

    Returns
    -------
    dict
        The fits as JSON-ready data.
    """
    from . import onsets as O

    d = O.load_onsets(data / "steering_onsets" / "magnitudedata.csv")
    pooled, per = O.fit_all(d)
    O.plot_fit(d, pooled, per, out / "onset_fit.png")
    t_in, ego = O.load_tracksim(data / "steering_onsets" / "TrackSimEgoVisAngle.csv")
    _, cor = O.load_tracksim(data / "steering_onsets" / "TrackSimVisAngleCorrected.csv")
    const = {h: np.full(t_in.size, math.radians(h)) for h in ego}
    acc = {name: O.fit_accumulator(d, t_in, inp) for name, inp in
           (("constant", const), ("egocentric_angle", ego), ("corrected_angle", cor))}
    curves = {"Wald, drift k·h (continuous)":
              lambda h, t: O.wald_distribution(*pooled.values.values(), math.radians(h)).cdf(t)}
    labels = {"constant": "input = heading offset h", "egocentric_angle": "input = egocentric visual angle θ(t)",
              "corrected_angle": "input = corrected visual angle"}
    for name, f in acc.items():
        curves[f"model's accumulator, {labels[name]}"] = (lambda f_: lambda h, t: O.accumulator_cdf(f_, h, t))(f)
    O.plot_cdf_comparison(d, curves, out / "onset_accumulators.png",
                          "Accumulator models of steering onset (pooled fits), Goodridge et al. (2022) data")
    result = {"notes": list(d.notes), "n_trials": int(d.onset_s.size), "wald_pooled": pooled.to_dict(),
              "wald_per_participant": [f.to_dict() for f in per],
              "accumulator_pooled": {k: v.to_dict() for k, v in acc.items()}}
    if per_participant_accumulator:
        rows = []
        for pid in np.unique(d.participant):
            m = d.participant == pid
            sub = O.OnsetData(heading_rad=d.heading_rad[m], onset_s=d.onset_s[m], participant=d.participant[m])
            v = acc["egocentric_angle"].values
            x0 = np.array([math.log(v["k_per_rad_s"]), math.log(v["sigma_per_sqrt_s"]),
                           min(v["t0_s"], float(sub.onset_s.min()) - 0.02)])
            rows.append(O.fit_accumulator(sub, t_in, ego, group=f"participant {int(pid)}", x0=x0).to_dict())
        result["accumulator_egocentric_per_participant"] = rows
    return result


def main(argv=None) -> int:
    """Command line of the module (see the module docstring); returns the exit status 0."""
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--data", default=None)
    p.add_argument("--out", default="docs/figures")
    p.add_argument("--per-participant", action="store_true")
    args = p.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    data = find_data(args.data)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    res = {"reversal_rates": reversal_rates(data)}
    for r in res["reversal_rates"]:
        log.info(f"{r['name']}  gap {r['gap_deg']:g} deg, {r['cutoff_hz']:g} Hz: {r['n_reversals']} reversals "
                 f"({r['n_upward']} up + {r['n_downward']} down), {r['reversal_rate_per_min']:.1f} /min")
    res["onsets"] = onset_fits(data, out, args.per_participant)
    for name, f in res["onsets"]["accumulator_pooled"].items():
        log.info("%s %s %s", name, f["neg_log_likelihood"], {k: v["value"] for k, v in f["parameters"].items()})
    from ..io import atomic_write_json

    def clean(x):
        if isinstance(x, float) and not math.isfinite(x):
            return None
        if isinstance(x, dict):
            return {k: clean(v) for k, v in x.items()}
        if isinstance(x, list):
            return [clean(v) for v in x]
        return x

    atomic_write_json(out / "real_data_results.json", clean(res))
    log.info(json.dumps(res["onsets"]["wald_pooled"], indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
