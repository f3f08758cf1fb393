"""Which yaw-washout settings give behaviour closest to full motion? (issue 8; docs/motion_cueing.md)

    python comparisons/motion_cueing.py [--quick] [--out DIR] [--yaw-limit-deg 3] [--order 2]
"""
import argparse

from vvsteer.comparisons.motion_cueing import run_study


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="small grid, few runs (about a minute)")
    ap.add_argument("--out", default="results/motion_cueing", help="output folder")
    ap.add_argument("--yaw-limit-deg", type=float, default=3.0, help="platform yaw envelope ± (deg)")
    ap.add_argument("--order", type=int, default=2, choices=(1, 2, 3), help="washout order")
    ap.add_argument("--n-runs", type=int, default=20, help="runs per grid point")
    ap.add_argument("--n-confirm", type=int, default=50, help="runs per confirmation")
    ap.add_argument("--seed", type=int, default=2018)
    a = ap.parse_args(argv)
    result = run_study(order=a.order, yaw_limit_deg=a.yaw_limit_deg, n_runs=a.n_runs, n_confirm=a.n_confirm,
                       seed=a.seed, quick=a.quick)
    paths = result.save(a.out)
    print(result.table_md())
    print("wrote", ", ".join(str(p) for p in paths.values()))


if __name__ == "__main__":
    main()
