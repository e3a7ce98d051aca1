"""Benchmark of the default planner on held-out shapes: seeded random stars, blobs, circles, combs, triangles,
convex and star-shaped polygons, tilted bars, finely sampled beans and plates with sharp V notches that no
bundled file holds, pairs drawn over each pad region; the protocol is drake_prepush.experiments.shapes.

Examples:
  python scripts/bench_shapes.py                      # seeds 0 1, 3 pairs per shape, 60 CPU s budget per plan
  python scripts/bench_shapes.py --seeds 5 6 7 --pairs 5
  python scripts/bench_shapes.py --witness 60           # a missed pair: does RRT-MC or N = 30 reach it?
  python scripts/bench_shapes.py --families bar circle  # only these families
  python scripts/bench_shapes.py --methods nlp rrt minlp --budget 10   # the planners side by side, same pairs
"""

from __future__ import annotations

import argparse
import sys
import time

from drake_prepush.experiments.shapes import FAMILIES, METHODS, run_shapes, summary


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seeds", type=int, nargs="*", default=[0, 1])
    parser.add_argument("--pairs", type=int, default=3, help="start/goal pairs per shape (default 3)")
    parser.add_argument("--budget", type=float, default=60.0, help="CPU seconds per plan (default 60)")
    parser.add_argument("--witness", type=float, default=0.0, metavar="SECONDS",
                        help="plan each missed pair again with RRT-MC and at N = 30, SECONDS of CPU each (default 0: no)")
    parser.add_argument("--families", nargs="*", default=list(FAMILIES), choices=FAMILIES, metavar="FAMILY",
                        help=f"shape families (default: all of {' '.join(FAMILIES)})")
    parser.add_argument("--methods", nargs="*", default=["nlp"], choices=METHODS, metavar="METHOD",
                        help=f"planners, each on every pair with the same budget (default nlp; any of {' '.join(METHODS)})")
    args = parser.parse_args()
    began = time.perf_counter()
    rows = run_shapes(args.seeds, args.pairs, args.budget, progress=lambda line: print(line, file=sys.stderr, flush=True),
                      witness_s=args.witness, families=args.families, methods=args.methods)
    for line in summary(rows):
        print(line)
    witness = f", witness {args.witness:g} s" if args.witness else ""
    print(f"(seeds {args.seeds}, {args.pairs} pairs per shape, budget {args.budget:g} CPU s{witness}; "
          f"wall {time.perf_counter() - began:.0f} s)")


if __name__ == "__main__":
    main()
