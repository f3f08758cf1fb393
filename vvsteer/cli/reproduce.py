"""``vvsteer reproduce``: run the paper's whole simulation study and say which of its claims hold.

Writes ``fig03_yaw_rate_estimation.png`` … ``fig10_continuous_model.png`` (plus two supplementary
figures), ``results.json``, ``claims.json`` and ``report.md`` into ``--out``.
"""
from __future__ import annotations

import time


def register(subparsers) -> None:
    p = subparsers.add_parser("reproduce", help="reproduce the paper's figures 3-10 and check claims C1-C16",
                              description=__doc__)
    p.add_argument("--quick", action="store_true",
                   help="reduced protocol (5 runs per condition, coarser grids; about 20-60 s)")
    p.add_argument("--jobs", type=int, default=1, help="parallel joblib workers (default 1; -1 = all cores)")
    p.add_argument("--out", default="reproduction", help="output folder (default ./reproduction)")
    p.add_argument("--optimiser", choices=("grid", "casadi"), default="grid",
                   help="grid: exhaustive grids over simulations (the paper's method); casadi: vvsteer.ocp — "
                        "ipopt on the exact expected cost for the continuous driver's K searches, the "
                        "trust-region surrogate for the intermittent mechanisms C, D, E, F (the alpha=1 "
                        "initial gains stay a grid)")
    p.add_argument("--seed", type=int, default=2018, help="root seed of the experiment (default 2018)")
    p.add_argument("--no-progress", action="store_true", help="no progress bars")
    p.set_defaults(func=run)


def run(args) -> int:
    from vvsteer.comparisons.reproduce import ReproduceSettings, default_config, reproduce

    if args.jobs == 0 or args.jobs < -1:
        raise ValueError(f"--jobs must be >= 1 or -1 (all cores), got {args.jobs}")
    if args.optimiser == "casadi":
        try:
            from vvsteer.ocp.mechanisms import optimise_mechanism  # noqa: F401
            from vvsteer.ocp.optimise import optimise_continuous  # noqa: F401
        except ImportError as exc:
            raise ValueError("--optimiser casadi needs vvsteer.ocp.optimise.optimise_continuous, which is not "
                             f"available ({exc}); use --optimiser grid") from exc
    make = ReproduceSettings.quick if args.quick else ReproduceSettings.full
    settings = make(seed=args.seed, optimiser=args.optimiser)
    t = time.perf_counter()
    rep = reproduce(default_config(), settings, n_jobs=args.jobs, progress=not args.no_progress)
    paths = rep.save(args.out)
    print(f"vvsteer reproduce ({settings.name}): {rep.n_holding}/{len(rep.claims)} claims hold; "
          f"alpha=1 optimum k={rep.results['initial']['k']:g}, K={rep.results['initial']['K_s']:.2f} s; "
          f"{time.perf_counter() - t:.1f} s")
    for c in rep.claims:
        print(f"  {c['id']:>4} {'holds' if c['holds'] else 'FAILS'}  {c['statement']}")
    print(f"results in {paths['report'].rsplit('/', 1)[0]}/ (report.md, claims.json, results.json, figures)")
    return 0
