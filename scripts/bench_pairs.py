"""Benchmark of the default planner on pairs drawn over each object's pad region (issue 17, item 4); the
protocol is drake_prepush.experiments.pairs. Progress goes to stderr, the table to stdout.

Examples:
  python scripts/bench_pairs.py                       # 4 pairs per object, one N = 30 vs N = 3 pair each
  python scripts/bench_pairs.py --pairs 20 --long-pairs 3
  python scripts/bench_pairs.py --objects u_shape zigzag --long-pairs 0
"""

from __future__ import annotations

import argparse
import time

from drake_prepush.experiments.pairs import PAIR_OBJECTS, run_pairs, table


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--pairs", type=int, default=4, help="start/goal pairs per object (default 4)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--objects", nargs="*", default=list(PAIR_OBJECTS))
    parser.add_argument("--long-pairs", type=int, default=1,
                        help="pairs per object also planned as one forced plan at N = --long-steps and "
                        "N = --short-steps (default 1)")
    parser.add_argument("--long-steps", type=int, default=30)
    parser.add_argument("--short-steps", type=int, default=3)
    args = parser.parse_args()
    began = time.perf_counter()
    results, main_cpu = run_pairs(args.objects, args.pairs, args.seed, args.long_pairs, args.long_steps,
                                  args.short_steps)
    for line in table(results, main_cpu, args.long_steps, args.short_steps):
        print(line)
    print(f"({args.pairs} pairs per object, seed {args.seed}; wall {time.perf_counter() - began:.0f} s)")


if __name__ == "__main__":
    main()
