"""Reproduce the paper's simulation study (figures 3-10, claims C1-C16); optionally the calibration study.

    python comparisons/reproduce.py --quick --out out/quick
    python comparisons/reproduce.py --calibrate --out out/calibration   # option combinations, docs/reproduction.md
"""
import argparse
import json

from vvsteer.comparisons.reproduce import (CALIBRATION_COMBINATIONS, ReproduceSettings, calibration_settings,
                                           calibration_study, default_config, reproduce)

if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--jobs", type=int, default=1)
    ap.add_argument("--out", default="reproduction")
    ap.add_argument("--calibrate", action="store_true", help="run the calibration study instead")
    a = ap.parse_args()
    if a.calibrate:
        rows = calibration_study(CALIBRATION_COMBINATIONS, calibration_settings(), n_jobs=a.jobs,
                                 out_path=f"{a.out}/calibration.json")
        print(json.dumps([{k: r.get(k) for k in ("options", "k0", "K0", "n_holding")} for r in rows], indent=1))
    else:
        s = ReproduceSettings.quick() if a.quick else ReproduceSettings.full()
        rep = reproduce(default_config(), s, n_jobs=a.jobs)
        rep.save(a.out)
        print(f"{rep.n_holding}/{len(rep.claims)} claims hold; see {a.out}/report.md")
