"""Benchmark of the entropy-relaxed NLP planner on seeded starts of each bundled object.

The protocol, and what each printed column means, is drake_prepush.experiments.nlp_speed.bench (its module docstring).

Examples:
  python scripts/bench_nlp.py                 # 20 starts, N = 3 (all variable sets), N = 10 and 30
  python scripts/bench_nlp.py --quick         # 5 starts, N = 3, xi-p-P-T only
  python scripts/bench_nlp.py --steps 30 --variables xi-p-P-T --starts 10
  python scripts/bench_nlp.py --steps 3 --variables xi-p-P-T --random-goals --region sigmoid
"""

from __future__ import annotations

import argparse
import time

from drake_prepush import nlp
from drake_prepush.experiments.common import OBJECTS
from drake_prepush.experiments.nlp_speed import bench


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--quick", action="store_true", help="5 starts, N = 3, xi-p-P-T only")
    parser.add_argument("--starts", type=int, default=20, help="start states per object (default 20)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--steps", type=int, nargs="*", help="N values (default: 3 10 30)")
    parser.add_argument("--variables", nargs="*", choices=nlp.VARIABLE_SETS,
                        help="variable sets for N = 3 (default: all four; larger N use xi-p-P-T)")
    parser.add_argument("--objects", nargs="*", default=list(OBJECTS))
    parser.add_argument("--solver", default="snopt", choices=nlp.SOLVERS)
    parser.add_argument("--region", default="cover", choices=("cover", "sigmoid"),
                        help="containment of the T and L (nlp.Options.region; default cover)")
    parser.add_argument("--random-goals", action="store_true",
                        help="a seeded random goal per start (drawn like the starts, seed + 1) instead of the "
                        "object's fixed goal")
    args = parser.parse_args()
    starts = 5 if args.quick else args.starts
    steps_list = [3] if args.quick else (args.steps or [3, 10, 30])
    print(f"{'object':8} {'N':>3} {'variables':9} {'median s':>9} {'worst s':>8} {'med cpu s':>9} {'build s':>8} "
          f"{'reached':>8} {'median d':>9} {'med max p':>9} {'attempts':>8} {'eq10 only':>9}")
    began = time.perf_counter()
    for steps in steps_list:
        if args.variables:
            sets = args.variables
        elif args.quick or steps != 3:
            sets = ["xi-p-P-T"]
        else:
            sets = list(nlp.VARIABLE_SETS)
        for variables in sets:
            for name in args.objects:
                row = bench(name, steps, variables, starts, args.seed, args.solver, args.region, args.random_goals)
                print(f"{row['object']:8} {row['N']:>3} {row['variables']:9} {row['median_s']:>9.3f} "
                      f"{row['worst_s']:>8.3f} {row['median_cpu_s']:>9.3f} {row['build_s']:>8.3f} "
                      f"{row['reached'] * 100:>7.0f}% {row['median_d']:>9.2e} {row['median_max_p']:>9.4f} "
                      f"{row['mean_attempts']:>8.2f} {row['eq10'] * 100:>8.0f}%"
                      + (f"  ({row['failed_solves']} failed solves)" if row["failed_solves"] else ""),
                      flush=True)
    print(f"total wall time {time.perf_counter() - began:.1f} s ({args.solver}, seed {args.seed}, "
          f"{starts} starts per object, region {args.region}, "
          f"{'random goals' if args.random_goals else 'fixed goal per object'})")


if __name__ == "__main__":
    main()
